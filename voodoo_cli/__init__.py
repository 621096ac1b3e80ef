"""voodoo: 3D human body tracking on recorded robot sensor sessions.

A re-implementation of the VooDoo tracker (Knoop, Vacek, Dillmann, ICRA 2006). The data flow is
the architecture: recording -> frames -> measurements -> tracker step -> posture -> writers.
"""

__version__ = "0.1.0"
