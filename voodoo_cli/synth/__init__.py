"""Generator of sessions with ground truth: a rendered person in a room, seen by ToF and stereo."""
