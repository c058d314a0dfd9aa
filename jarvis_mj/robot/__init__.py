"""What the robot knows of itself, from its own model at its measured joint state: the depth
self-filter (``self_filter``) and the camera's extrinsics check (``camera_check``)."""
