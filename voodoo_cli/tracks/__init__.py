"""Posture tracks out: tracks.mcap (Foxglove, ROS 2), tracks.csv (pandas), BVH (Blender), read-back."""
