"""The robot's knowledge of its own body: its geometry at the measured joint state, and the
self-filter that masks its own pixels out of each depth frame.

A real robot knows its kinematic model, its joint encoders and (it believes) where its camera
is. :class:`RobotBody` holds the robot's own model (the planning model, or any model built from
the same Menagerie UR5e + 2F-85) and poses it at the measured joints; the geoms a depth sensor
sees (collision geometry) become :class:`~jarvis_mj.robot.primitives.Primitives`: spheres,
capsules, cylinders and boxes (a mesh by its bounding box), each inflated by a margin.
:class:`SelfFilter` deprojects the measured depth of a pixel window with the calibration the
robot believes and marks the pixels whose point lies inside an inflated primitive (the compiled
loop: :mod:`jarvis_mj.robot._self_filter_kernels`): an (H, W) bool mask, the ``self_mask`` of
:meth:`perception.Perceiver.update`. Nothing here reads the physics world: not the simulator's
record of which geom a ray hit, not the true camera pose (what ROS's robot_self_filter does with
a point cloud, done on the pixels perception reads).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from jarvis_mj.errors import ConfigError
from jarvis_mj.robot._self_filter_kernels import mask_window
from jarvis_mj.robot.primitives import (
    _KIND_CODE,
    PRIMITIVE_KINDS,
    Primitives,
    _trusted_primitives,
    check_primitives,
)
from jarvis_mj.window import PixelWindow, checked_window
from perception import Box, CameraIntrinsics, DepthFrame
from planner import RobotNames
from planner.gripper import gripper_linkage_table

__all__ = [
    "CAMERA_GEOM_GROUPS",
    "PRIMITIVE_KINDS",
    "Primitives",
    "RobotBody",
    "SelfFilter",
    "check_primitives",
]

CAMERA_GEOM_GROUPS = (0, 1, 3)
"""Geom groups a depth sensor sees (``jarvis_mj.sim.sensors.DepthCamera``): collision geometry."""
DEFAULT_MARGIN_M = 0.015
"""Inflation of every primitive [m]: depth noise at 1.5 m (3 mm sigma, 2 mm steps) and the
joint encoders' and calibration's residual errors."""


class RobotBody:
    """The robot's own model posed at its measured joint state.

    Args:
        model: the robot's model (the planning model, or a robot-only model from the same
            Menagerie parts); a private copy is kept, the caller's model is never written.
        names: the robot's names in ``model``.
        geom_groups: the geom groups a depth sensor sees.
        copy: False hands ``model`` over (a model nobody else holds, such as a fresh
            :func:`~jarvis_mj.sim.scene.build_planning_model`): no second copy. It is then
            never written either.

    Attributes:
        geoms: (G,) ids of the robot geoms the camera sees.
        data: the private ``MjData`` at the last :meth:`pose`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        names: RobotNames | None = None,
        geom_groups: tuple[int, ...] = CAMERA_GEOM_GROUPS,
        *,
        copy: bool = True,
    ) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise ConfigError(f"model must be a mujoco.MjModel; got {type(model).__name__}")
        self.names = n = names or RobotNames()
        self.model = m = _copy_model(model) if copy else model
        self.data = mujoco.MjData(m)
        try:
            arm = [m.joint(j).id for j in n.arm_joints]
            driver = m.joint(n.driver_joint).id
            actuator = m.actuator(n.gripper_actuator).id
        except KeyError as exc:
            raise ConfigError(f"the robot model lacks {exc}") from None
        self.arm_qpos = np.array([m.jnt_qposadr[j] for j in arm])
        grip = [
            j for j in range(m.njnt) if m.joint(j).name.startswith(n.robot_prefix) and j not in arm
        ]
        self.grip_qpos = np.array([m.jnt_qposadr[j] for j in grip], dtype=int)
        self._table_driver, self._table_rows = gripper_linkage_table(
            m, list(grip), driver, actuator
        )
        body_name = [m.body(b).name for b in range(m.nbody)]
        self.geoms = np.array(
            [
                g
                for g in range(m.ngeom)
                if body_name[m.geom_bodyid[g]].startswith(n.robot_prefix)
                and int(m.geom_group[g]) in geom_groups
                and int(m.geom_type[g]) in _SUPPORTED
            ],
            dtype=int,
        )
        types = m.geom_type[self.geoms]
        self._kind = np.array([_SUPPORTED[int(t)] for t in types], dtype=np.int32)
        size = m.geom_size[self.geoms].copy()
        aabb = m.geom_aabb[self.geoms].copy()  # geom frame: centre (3), half sizes (3)
        boxy = self._kind == _KIND_CODE["box"]
        size[boxy] = aabb[boxy, 3:]
        self._offset = np.where(boxy[:, None], aabb[:, :3], 0.0)  # box centre in the geom frame
        self._size = size
        self._mesh = types == mujoco.mjtGeom.mjGEOM_MESH
        self.qpos = np.zeros(m.nq)
        self._bounds: dict[float, np.ndarray] = {}  # margin [m] -> (G,) radii (_bound)

    def pose(self, q_measured: np.ndarray) -> None:
        """Forward kinematics at the measured state (7,): six arm angles and the gripper
        driver angle [rad] (the other gripper joints follow the linkage)."""
        q = np.asarray(q_measured, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ConfigError(
                f"q_measured must be a finite (7,) array (6 arm joints + gripper driver) [rad]; "
                f"got shape {np.shape(q_measured)}"
            )
        self.qpos[self.arm_qpos] = q[:6]
        table = self._table_driver
        d = min(max(float(q[6]), float(table[0])), float(table[-1]))
        i = min(int(np.searchsorted(table, d)), len(table) - 1)
        i0 = max(i - 1, 0)
        span = table[i] - table[i0]
        w = 0.0 if span <= 0.0 else (d - table[i0]) / span
        self.qpos[self.grip_qpos] = (1.0 - w) * self._table_rows[i0] + w * self._table_rows[i]
        self.data.qpos[:] = self.qpos
        mujoco.mj_kinematics(self.model, self.data)

    def bounds(self, margin_m: float = DEFAULT_MARGIN_M) -> tuple[np.ndarray, np.ndarray]:
        """(G, 3) centres [m] (the geoms' origins) and (G,) radii [m] of spheres bounding the
        seen geoms at the last :meth:`pose`, inflated by ``margin_m``."""
        return self.data.geom_xpos[self.geoms], self._bound(margin_m)

    def _bound(self, margin_m: float) -> np.ndarray:
        """(G,) the bounding radii [m] at ``margin_m``: they depend on the geoms' sizes only,
        so each margin's are computed once (read-only)."""
        radius = self._bounds.get(margin_m)
        if radius is None:
            radius = self._bounds[margin_m] = self._compute_bound(margin_m)
            radius.setflags(write=False)
        return radius

    def _compute_bound(self, margin_m: float) -> np.ndarray:
        size = self._size + margin_m
        kind = self._kind
        radius = np.where(
            kind == _KIND_CODE["sphere"],
            size[:, 0],
            np.where(
                kind == _KIND_CODE["box"],
                np.linalg.norm(size, axis=1),
                np.hypot(size[:, 0], size[:, 1]) + np.where(kind == 1, size[:, 0], 0.0),
            ),
        )
        return radius + np.linalg.norm(self._offset, axis=1)

    def primitives(
        self, margin_m: float = DEFAULT_MARGIN_M, which: np.ndarray | None = None
    ) -> Primitives:
        """The seen geoms at the last :meth:`pose` (those ``which`` (G,) bool selects),
        inflated by ``margin_m`` [m]."""
        sel = slice(None) if which is None else which
        d, g = self.data, self.geoms[sel]
        rot = d.geom_xmat[g].reshape(-1, 3, 3)
        center = d.geom_xpos[g] + np.einsum("kij,kj->ki", rot, self._offset[sel])
        return _trusted_primitives(
            kind=self._kind[sel],
            center=center,
            rotation=np.ascontiguousarray(rot),
            size=self._size[sel] + margin_m,
            radius=self._bound(margin_m)[sel],
            geom=g.copy(),
            margin_m=float(margin_m),
        )


_SUPPORTED = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): 0,
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): 1,
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): 2,
    int(mujoco.mjtGeom.mjGEOM_BOX): 3,
    int(mujoco.mjtGeom.mjGEOM_MESH): 3,  # by its bounding box in the geom frame
}


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    return copy.deepcopy(model)


class SelfFilter:
    """The self mask of one depth frame: pixels whose measured point lies inside the robot's
    inflated geometry (at the measured joints, seen with the believed calibration).

    Args:
        body: the robot's own model.
        margin_m: inflation of every primitive [m].

    Attributes:
        last_primitives: how many primitives the last mask tested (those near the AoI).
    """

    def __init__(self, body: RobotBody, margin_m: float = DEFAULT_MARGIN_M) -> None:
        if not isinstance(body, RobotBody):
            raise ConfigError(f"body must be a RobotBody; got {type(body).__name__}")
        if isinstance(margin_m, bool) or not isinstance(margin_m, int | float):
            raise ConfigError(f"margin_m must be a number [m]; got {margin_m!r}")
        if not 0.0 <= margin_m < 0.2:
            raise ConfigError(f"margin_m must be in [0, 0.2) [m]; got {margin_m!r}")
        self.body, self.margin_m = body, float(margin_m)
        self.last_primitives = 0

    def mask(
        self,
        frame: DepthFrame,
        q_measured: np.ndarray,
        window: PixelWindow | None,
        aoi: Box | None = None,
    ) -> np.ndarray | None:
        """The (H, W) bool self mask of ``frame`` inside ``window`` (row0, row1, col0, col1),
        or None when no robot geometry comes near (the ``aoi`` box, when given) or there is
        no window."""
        if not isinstance(frame, DepthFrame):
            raise ConfigError(f"frame must be a DepthFrame; got {type(frame).__name__}")
        if window is None:
            return None
        h, w = frame.depth_m.shape
        window = checked_window(window, h, w)
        body = self.body
        body.pose(q_measured)
        which = None
        if aoi is not None:
            center, radius = body.bounds(self.margin_m)
            gap = np.maximum(np.abs(center - aoi.center) - aoi.half_size, 0.0)
            which = np.einsum("ij,ij->i", gap, gap) <= radius * radius
            self.last_primitives = int(which.sum())
            if not self.last_primitives:
                return None
        return _mask(frame, body.primitives(self.margin_m, which), window, aoi)


def mask_from_primitives(
    frame: DepthFrame,
    prims: Primitives,
    window: PixelWindow,
    aoi: Box | None = None,
    stats: SelfFilter | None = None,
) -> np.ndarray | None:
    """Mark the pixels of ``window`` whose measured point (deprojected with
    ``frame.world_from_camera``) lies inside one of ``prims``: an (H, W) bool mask, or None
    when no primitive meets the ``aoi`` box (when given)."""
    if not isinstance(frame, DepthFrame):
        raise ConfigError(f"frame must be a DepthFrame; got {type(frame).__name__}")
    check_primitives(prims)
    h, w = frame.depth_m.shape
    window = checked_window(window, h, w)
    use = np.ones(len(prims), dtype=bool) if aoi is None else prims.near_box(aoi)
    if stats is not None:
        stats.last_primitives = int(use.sum())
    if not use.any():
        return None
    sub = _trusted_primitives(
        kind=prims.kind[use],
        center=prims.center[use],
        rotation=prims.rotation[use],
        size=prims.size[use],
        radius=prims.radius[use],
        geom=prims.geom[use],
        margin_m=prims.margin_m,
    )
    return _mask(frame, sub, window, aoi)


def _sphere_rect(
    frame: DepthFrame, center: np.ndarray, radius: np.ndarray
) -> tuple[int, int, int, int] | None:
    """The pixel rectangle (row0, row1, col0, col1) holding the images of the spheres, or
    None when one reaches behind the camera (then the whole window is tested)."""
    wfc = frame.world_from_camera
    pc = (center - wfc[:3, 3]) @ wfc[:3, :3]
    z = pc[:, 2]
    near = z - radius
    if np.any(near <= 0.05):
        return None
    k = frame.intrinsics
    # A sphere's image lies within f r / (z - r) of its centre's projection.
    ru = k.fx * radius / near
    rv = k.fy * radius / near
    u = k.fx * pc[:, 0] / z + k.cx
    v = k.fy * pc[:, 1] / z + k.cy
    return (
        math.floor(float(np.min(v - rv))),
        math.ceil(float(np.max(v + rv))) + 1,
        math.floor(float(np.min(u - ru))),
        math.ceil(float(np.max(u + ru))) + 1,
    )


def _mask(
    frame: DepthFrame,
    p: Primitives,
    window: PixelWindow,
    aoi: Box | None = None,
) -> np.ndarray | None:
    """The mask kernel on a checked window and well-formed primitives: only the pixels that
    the primitives' bounding spheres can cover, and (with ``aoi``) only points inside it
    (perception crops the rest away)."""
    r0, r1, c0, c1 = window
    rect = _sphere_rect(frame, p.center, p.radius)
    if rect is not None:
        r0, r1 = max(r0, rect[0]), min(r1, rect[1])
        c0, c1 = max(c0, rect[2]), min(c1, rect[3])
        if r0 >= r1 or c0 >= c1:
            return None
    if aoi is None:
        lo = np.full(3, -np.inf)
        hi = np.full(3, np.inf)
    else:
        lo, hi = aoi.center - aoi.half_size, aoi.center + aoi.half_size
    k: CameraIntrinsics = frame.intrinsics
    out = np.zeros(frame.depth_m.shape, dtype=np.bool_)
    mask_window(
        frame.depth_m,
        r0,
        r1,
        c0,
        c1,
        np.array((k.fx, k.fy, k.cx, k.cy)),
        np.ascontiguousarray(frame.world_from_camera, dtype=np.float64),
        p.kind,
        np.ascontiguousarray(p.center),
        np.ascontiguousarray(p.rotation),
        np.ascontiguousarray(p.size),
        np.ascontiguousarray(p.radius),
        lo,
        hi,
        out,
    )
    return out
