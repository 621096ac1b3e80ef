"""Pictures like the paper's Fig. 4: colour image with the projected model and the 2D relations,
depth image with the 3D correspondences, a 3D view of model and points; PNG folder and video."""
