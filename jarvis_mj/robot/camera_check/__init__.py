"""The camera check: the robot's own arm, always in view, against where its model says it is.

The robot knows its geometry (:class:`jarvis_mj.robot.self_filter.RobotBody`, at the measured joint
state) and believes it knows where its camera is (the calibration). Each check:

1. samples the robot's seen surface (collision geometry) with outward normals
   (:mod:`.surfaces`);
2. projects it with the current camera estimate and picks the pixels around it (dilated by
   the largest error the check corrects, ``search_px``), a sparse grid;
3. reads the measured depth there (a full frame has it; a window sensor casts those rays too:
   :meth:`jarvis_mj.sim.sensors.DepthCamera.measure_pixels`);
4. aligns the measured points to the model's surface by trimmed point-to-plane ICP, a 6-DoF
   least squares about the camera's optical centre, the trimming distance shrinking each
   round (outliers: the bench, the person, the board);
5. judges the fit (enough inliers, small residual, a converged update) and returns the
   corrected world-from-camera pose (steps 2-5: :mod:`.fit`).

:class:`CameraMonitor` (:mod:`.monitor`) runs the checks over an episode: until a check has
passed it reports ``calibrated = False`` (the loop holds perception back, so the robot stays
still rather than grasp with a wrong calibration); a pass corrects the believed pose; later
checks verify it. Its tunables are :class:`CameraCheckConfig` (:mod:`.config`). Nothing here
reads the true camera pose: scoring compares the corrected pose with it.
"""

from jarvis_mj.robot.camera_check.config import CameraCheckConfig
from jarvis_mj.robot.camera_check.fit import CameraCheck, CameraCheckResult, DepthReader, pose_error
from jarvis_mj.robot.camera_check.monitor import CameraMonitor
from jarvis_mj.robot.camera_check.surfaces import RobotSurface

__all__ = [
    "CameraCheck",
    "CameraCheckConfig",
    "CameraCheckResult",
    "CameraMonitor",
    "DepthReader",
    "RobotSurface",
    "pose_error",
]
