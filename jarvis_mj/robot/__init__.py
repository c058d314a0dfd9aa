"""What the robot knows of itself, from its own model at its measured joint state: the depth
self-filter (``self_filter``, testing the inflated ``primitives`` of its body) and the camera's
extrinsics check (``camera_check``: surface sampling, fit and monitor)."""
