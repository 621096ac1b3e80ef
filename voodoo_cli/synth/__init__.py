"""Generator of sessions with ground truth: a rendered person in a room, seen by ToF and stereo.

Data flow: subject and movement (``voodoo_cli.motion``) -> placed motion -> per frame the body
mesh (:mod:`body`) in the room (:mod:`room`) -> ray casting of the sensor head's cameras
(:mod:`cameras`, :mod:`render`, textures in :mod:`surface`) -> a :class:`render.RenderedFrame`
-> a session file (:mod:`generate`, through ``voodoo_cli.recording.writer``).
"""
