"""Sensor front-ends: recorded frames to the tracker's measurements, in world coordinates."""
