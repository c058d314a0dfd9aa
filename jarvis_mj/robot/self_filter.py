"""The robot's knowledge of its own body: its geometry at the measured joint state, and the
self-filter that masks its own pixels out of each depth frame.

A real robot knows its kinematic model, its joint encoders and (it believes) where its camera
is. :class:`RobotBody` holds the robot's own model (the planning model, or any model built from
the same Menagerie UR5e + 2F-85) and poses it at the measured joints; the geoms a depth sensor
sees (collision geometry) become :class:`Primitives`: spheres, capsules, cylinders and boxes
(a mesh by its bounding box), each inflated by a margin. :class:`SelfFilter` deprojects the
measured depth of a pixel window with the calibration the robot believes and marks the pixels
whose point lies inside an inflated primitive: an (H, W) bool mask, the ``self_mask`` of
:meth:`perception.Perceiver.update`. Nothing here reads the physics world: not the simulator's
record of which geom a ray hit, not the true camera pose (what ROS's robot_self_filter does with
a point cloud, done on the pixels perception reads).
"""

from __future__ import annotations

import copy
import hashlib
import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numba import njit

from jarvis_mj.errors import ConfigError
from jarvis_mj.window import PixelWindow, checked_window
from perception import Box, CameraIntrinsics, DepthFrame
from planner import RobotNames
from planner.ik import gripper_linkage_table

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
PRIMITIVE_KINDS = ("sphere", "capsule", "cylinder", "box")
_KIND_CODE = {name: i for i, name in enumerate(PRIMITIVE_KINDS)}
DEFAULT_MARGIN_M = 0.015
"""Inflation of every primitive [m]: depth noise at 1.5 m (3 mm sigma, 2 mm steps) and the
joint encoders' and calibration's residual errors."""


@dataclass(frozen=True, eq=False)
class Primitives:
    """Robot geometry in world, one row per primitive.

    Attributes:
        kind: (K,) int32 codes into :data:`PRIMITIVE_KINDS`.
        center: (K, 3) centre in world [m].
        rotation: (K, 3, 3) primitive frame in world (columns are its axes).
        size: (K, 3) sphere (r, -, -), capsule/cylinder (r, half-length, -), box (half x, y, z)
            [m], already inflated by ``margin_m``.
        radius: (K,) bounding-sphere radius [m] (inflated).
        geom: (K,) int geom ids in the robot's model (for diagnostics).
        margin_m: the inflation [m].
    """

    kind: np.ndarray
    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    radius: np.ndarray
    geom: np.ndarray
    margin_m: float

    def __post_init__(self) -> None:
        check_primitives(self)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def near_box(self, box: Box) -> np.ndarray:
        """(K,) bool: the primitives whose bounding sphere meets the axis-aligned ``box``."""
        gap = np.maximum(np.abs(self.center - box.center) - box.half_size, 0.0)
        return np.einsum("ij,ij->i", gap, gap) <= self.radius**2


def check_primitives(p: object) -> None:
    """Raise ConfigError naming the field unless ``p`` is a well-formed :class:`Primitives`."""
    if not isinstance(p, Primitives):
        raise ConfigError(f"primitives must be a Primitives; got {type(p).__name__}")
    kind = p.kind
    if not isinstance(kind, np.ndarray) or kind.ndim != 1 or kind.dtype != np.int32:
        raise ConfigError(
            f"primitives.kind must be a (K,) int32 array; got "
            f"{getattr(kind, 'shape', None)} {getattr(kind, 'dtype', type(kind).__name__)}"
        )
    k = kind.shape[0]
    if k and (kind.min() < 0 or kind.max() >= len(PRIMITIVE_KINDS)):
        raise ConfigError(
            f"primitives.kind must hold codes 0..{len(PRIMITIVE_KINDS) - 1} "
            f"({', '.join(PRIMITIVE_KINDS)}); got {sorted(set(kind.tolist()))}"
        )
    for name, shape in (
        ("center", (k, 3)),
        ("rotation", (k, 3, 3)),
        ("size", (k, 3)),
        ("radius", (k,)),
    ):
        arr = getattr(p, name)
        if not (
            isinstance(arr, np.ndarray)
            and arr.dtype == np.float64
            and arr.shape == shape
            and bool(np.all(np.isfinite(arr)))
        ):
            raise ConfigError(
                f"primitives.{name} must be a finite {shape} float64 array (K = {k} "
                f"primitives); got {getattr(arr, 'shape', None)} "
                f"{getattr(arr, 'dtype', type(arr).__name__)}"
            )
    if k and (p.size.min() < 0 or p.radius.min() < 0):
        raise ConfigError("primitives.size and primitives.radius must be >= 0 [m]")
    margin = p.margin_m
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not 0 <= margin < 0.2:
        raise ConfigError(f"primitives.margin_m must be a number in [0, 0.2) [m]; got {margin!r}")


class RobotBody:
    """The robot's own model posed at its measured joint state.

    Args:
        model: the robot's model (the planning model, or a robot-only model from the same
            Menagerie parts); a private copy is kept, the caller's model is never written.
        names: the robot's names in ``model``.
        geom_groups: the geom groups a depth sensor sees.

    Attributes:
        geoms: (G,) ids of the robot geoms the camera sees.
        data: the private ``MjData`` at the last :meth:`pose`.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        names: RobotNames | None = None,
        geom_groups: tuple[int, ...] = CAMERA_GEOM_GROUPS,
    ) -> None:
        if not isinstance(model, mujoco.MjModel):
            raise ConfigError(f"model must be a mujoco.MjModel; got {type(model).__name__}")
        self.names = n = names or RobotNames()
        self.model = m = _copy_model(model)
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
        self._table_driver, self._table_rows = _linkage_table(m, tuple(grip), driver, actuator)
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


def _trusted_primitives(**fields: object) -> Primitives:
    """A :class:`Primitives` built here from the model (well-formed by construction): the
    per-frame path skips the input check."""
    p = object.__new__(Primitives)
    for k, v in fields.items():
        object.__setattr__(p, k, v)
    return p


_SUPPORTED = {
    int(mujoco.mjtGeom.mjGEOM_SPHERE): 0,
    int(mujoco.mjtGeom.mjGEOM_CAPSULE): 1,
    int(mujoco.mjtGeom.mjGEOM_CYLINDER): 2,
    int(mujoco.mjtGeom.mjGEOM_BOX): 3,
    int(mujoco.mjtGeom.mjGEOM_MESH): 3,  # by its bounding box in the geom frame
}


def _copy_model(model: mujoco.MjModel) -> mujoco.MjModel:
    return copy.deepcopy(model)


_LINKAGE_CACHE: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}


def _linkage_table(
    m: mujoco.MjModel, grip: tuple[int, ...], driver: int, actuator: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`planner.ik.gripper_linkage_table`, remembered per process: it depends on the
    gripper's own kinematics and actuator only (gravity off, arm pinned), which every episode
    of a process shares; the key is the bytes of what it reads."""
    key = hashlib.sha1(
        b"".join(
            np.ascontiguousarray(a).tobytes()
            for a in (
                np.array((*grip, driver, actuator)),
                m.jnt_range,
                m.jnt_qposadr,
                m.body_quat[1:],
                m.body_ipos,
                m.body_mass,
                m.eq_data,
                m.actuator_gainprm,
                m.actuator_biasprm,
                m.dof_damping,
                m.jnt_stiffness,
                m.opt.timestep,
            )
        )
    ).digest()
    if key not in _LINKAGE_CACHE:
        _LINKAGE_CACHE[key] = gripper_linkage_table(m, list(grip), driver, actuator)
    driver_arr, rows = _LINKAGE_CACHE[key]
    return driver_arr.copy(), rows.copy()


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
    _mask_window(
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


@njit(cache=True, nogil=True)
def _mask_window(depth, r0, r1, c0, c1, intr, wfc, kind, center, rot, size, radius, lo, hi, out):  # type: ignore[no-untyped-def]
    fx, fy, cx, cy = intr[0], intr[1], intr[2], intr[3]
    n = kind.shape[0]
    for r in range(r0, r1):
        for c in range(c0, c1):
            z = depth[r, c]
            if not (z > 0.0) or math.isinf(z):
                continue
            xc = (c - cx) / fx * z
            yc = (r - cy) / fy * z
            px = wfc[0, 0] * xc + wfc[0, 1] * yc + wfc[0, 2] * z + wfc[0, 3]
            py = wfc[1, 0] * xc + wfc[1, 1] * yc + wfc[1, 2] * z + wfc[1, 3]
            pz = wfc[2, 0] * xc + wfc[2, 1] * yc + wfc[2, 2] * z + wfc[2, 3]
            if not (lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]):
                continue
            for i in range(n):
                dx = px - center[i, 0]
                dy = py - center[i, 1]
                dz = pz - center[i, 2]
                rb = radius[i]
                if dx * dx + dy * dy + dz * dz > rb * rb:
                    continue
                lx = rot[i, 0, 0] * dx + rot[i, 1, 0] * dy + rot[i, 2, 0] * dz
                ly = rot[i, 0, 1] * dx + rot[i, 1, 1] * dy + rot[i, 2, 1] * dz
                lz = rot[i, 0, 2] * dx + rot[i, 1, 2] * dy + rot[i, 2, 2] * dz
                k = kind[i]
                s0, s1, s2 = size[i, 0], size[i, 1], size[i, 2]
                inside = False
                if k == 0:
                    inside = lx * lx + ly * ly + lz * lz <= s0 * s0
                elif k == 1:
                    zc = min(max(lz, -s1), s1) - lz
                    inside = lx * lx + ly * ly + zc * zc <= s0 * s0
                elif k == 2:
                    inside = lx * lx + ly * ly <= s0 * s0 and abs(lz) <= s1
                else:
                    inside = abs(lx) <= s0 and abs(ly) <= s1 and abs(lz) <= s2
                if inside:
                    out[r, c] = True
                    break
