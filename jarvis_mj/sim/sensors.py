"""Simulated sensors: a Kinect-like depth camera and an OpenNI-like skeleton tracker.

Both hand perception exactly what a real robot would get: a metric z-depth image with its
calibration (as :class:`perception.DepthFrame`), and noisy elbow/hand points (as
:class:`perception.Skeleton`). Noise is drawn from the episode's generator only.
"""

from __future__ import annotations

import collections
import dataclasses
import math
import os
from dataclasses import dataclass

import mujoco
import numpy as np

from jarvis_mj.errors import ConfigError, RenderError
from jarvis_mj.sim.body import model_handedness
from jarvis_mj.sim.raycast import WindowCaster, ray_directions
from jarvis_mj.sim.scene import SceneNames
from jarvis_mj.window import checked_window
from perception import CameraIntrinsics, DepthFrame, Skeleton
from perception.checks import Range, check_ranges

__all__ = [
    "DEFAULT_SENSING",
    "SENSING_MODES",
    "DepthCamera",
    "DepthNoise",
    "SkeletonNoise",
    "SkeletonTracker",
    "camera_intrinsics",
    "world_from_optical",
]

# MuJoCo cameras look along -z with +y up; the optical frame looks along +z with +y down.
_OPTICAL_FROM_MUJOCO = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, kw_only=True)
class DepthNoise:
    """Kinect-like depth errors [m].

    ``sigma_at_1m_m`` is the Gaussian noise at 1 m, growing with depth squared (structured
    light, stereo); a time-of-flight camera adds ``sigma_const_m + sigma_linear_m · z`` (its
    error grows slowly with depth: ``jarvis_mj.sim.cameras``);
    ``quantization_at_1m_m`` the depth step at 1 m, also growing with depth squared (disparity
    quantisation); pixels next to a depth jump larger than ``edge_jump_m`` lose their return with
    probability ``edge_dropout``; beyond ``max_range_m`` or nearer than ``min_range_m`` there is
    no return; ``random_dropout`` of the other pixels are lost at random.
    """

    enabled: bool = True
    sigma_at_1m_m: float = 0.0015
    sigma_const_m: float = 0.0
    sigma_linear_m: float = 0.0
    quantization_at_1m_m: float = 0.001
    edge_jump_m: float = 0.05
    edge_dropout: float = 0.5
    random_dropout: float = 0.0
    min_range_m: float = 0.4
    max_range_m: float = 4.0

    def sigma_m(self, z_m: float) -> float:
        """The axial noise's standard deviation at depth ``z_m`` [m]."""
        z = float(z_m)
        return max(self.sigma_const_m + self.sigma_linear_m * z + self.sigma_at_1m_m * z * z, 0.0)

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "sigma_at_1m_m": Range(0.0, 0.05),
                "sigma_const_m": Range(0.0, 0.05),
                "sigma_linear_m": Range(-0.05, 0.05),
                "quantization_at_1m_m": Range(0.0, 0.05),
                "edge_jump_m": Range(0.001, 1.0),
                "edge_dropout": Range(0.0, 1.0),
                "random_dropout": Range(0.0, 0.9),
                "min_range_m": Range(0.0, 2.0),
                "max_range_m": Range(0.5, 20.0),
            },
            ConfigError,
            "depth_noise",
        )

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy copy of a clean z-depth image (H, W) float32; 0 marks no return."""
        z = depth.astype(np.float32, copy=True)
        valid = (z > self.min_range_m) & (z < self.max_range_m)
        if self.sigma_const_m or self.sigma_linear_m:
            sigma = self.sigma_const_m + self.sigma_linear_m * z + self.sigma_at_1m_m * z * z
            z += rng.standard_normal(z.shape).astype(np.float32) * np.maximum(sigma, 0.0)
        elif self.sigma_at_1m_m > 0:
            z += (rng.standard_normal(z.shape) * self.sigma_at_1m_m).astype(np.float32) * z * z
        if self.quantization_at_1m_m > 0:
            step = np.maximum(self.quantization_at_1m_m * z * z, 1e-6)
            # float32 at run time (NEP 50); numpy 2.4's stubs type the product float64
            z = (np.round(z / step) * step).astype(np.float32, copy=False)
        if self.edge_dropout > 0:
            gx = np.zeros_like(z, dtype=bool)
            jump_x = np.abs(np.diff(depth, axis=1)) > self.edge_jump_m
            jump_y = np.abs(np.diff(depth, axis=0)) > self.edge_jump_m
            gx[:, 1:] |= jump_x
            gx[:, :-1] |= jump_x
            gx[1:, :] |= jump_y
            gx[:-1, :] |= jump_y
            valid &= ~(gx & (rng.random(z.shape) < self.edge_dropout))
        if self.random_dropout > 0:
            valid &= rng.random(z.shape) >= self.random_dropout
        z[~valid] = 0.0
        return z.astype(np.float32, copy=False)


_PIXEL_RAYS: dict[CameraIntrinsics, np.ndarray] = {}
_PIXEL_RAYS_KEPT = 8  # camera models a process keeps the rays of (7 MB each at 640 x 480)


def pixel_rays(k: CameraIntrinsics) -> np.ndarray:
    """(H, W, 3) the ray through every pixel centre in the optical frame, unit optical z
    (read-only: computed once per process for each camera, shared by its episodes)."""
    rays = _PIXEL_RAYS.get(k)
    if rays is None:
        cols, rows = np.meshgrid(np.arange(k.width), np.arange(k.height))
        rays = np.stack(
            [(cols - k.cx) / k.fx, (rows - k.cy) / k.fy, np.ones((k.height, k.width))], axis=-1
        )
        rays.setflags(write=False)
        if len(_PIXEL_RAYS) >= _PIXEL_RAYS_KEPT:
            del _PIXEL_RAYS[next(iter(_PIXEL_RAYS))]
        _PIXEL_RAYS[k] = rays
    return rays


def camera_intrinsics(
    model: mujoco.MjModel, camera: str, width: int, height: int
) -> CameraIntrinsics:
    """Pinhole intrinsics [px] of a MuJoCo camera rendered at ``width`` x ``height``.

    MuJoCo's vertical field of view spans the image height; pixels are square and the principal
    point sits at the image centre, in the convention where pixel (u, v) has its centre at
    integer coordinates.
    """
    fovy = math.radians(float(model.cam_fovy[model.camera(camera).id]))
    fy = 0.5 * height / math.tan(0.5 * fovy)
    return CameraIntrinsics(
        fx=fy, fy=fy, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0, width=width, height=height
    )


def world_from_optical(data: mujoco.MjData, camera_id: int) -> np.ndarray:
    """(4, 4) pose of the camera's optical frame (x right, y down, z forward) in world."""
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[camera_id].reshape(3, 3) @ _OPTICAL_FROM_MUJOCO
    pose[:3, 3] = data.cam_xpos[camera_id]
    return pose


SENSING_MODES = ("window", "full")
"""How the depth camera measures: ``window`` ray-casts only the pixels perception will read,
``full`` renders the whole image."""
DEFAULT_SENSING = "window"
"""The mode of an episode that names none."""


class DepthCamera:
    """Metric z-depth from a model camera as a :class:`perception.DepthFrame`.

    Only collision geometry (groups 0, 1, 3) is seen: what a depth sensor sees of the robot is
    its shape, and the visual meshes cost most of the render time on the CPU renderer.

    Two ways of measuring the same pinhole camera, with the same z-depth convention and the
    same noise model (:class:`DepthNoise`, edges included):

    * ``full``: the whole image rendered with OpenGL (``mujoco.Renderer``).
    * ``window``: one ray per pixel (``mujoco.mj_multiRay``, from the camera's optical centre
      through the pixel centre) inside a pixel ``window``, the rest of the image no return
      (0). Perception reads nothing outside the AoI's window, so this measures what it reads
      at a fraction of the cost. The ray's direction has unit optical-z, so the distance
      along it is the z-depth.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera: str = SceneNames.camera,
        noise: DepthNoise | None = None,
        geom_groups: tuple[int, ...] = (0, 1, 3),
        sensing: str = "full",
    ) -> None:
        if sensing not in SENSING_MODES:
            raise ConfigError(f"sensing must be one of {list(SENSING_MODES)}; got {sensing!r}")
        try:
            self._cam_id = model.camera(camera).id
        except KeyError:
            known = [model.camera(i).name for i in range(model.ncam)]
            raise ConfigError(
                f"camera {camera!r} not in the model; known cameras: {known}"
            ) from None
        width, height = (int(v) for v in model.cam_resolution[self._cam_id])
        if width <= 1 or height <= 1:
            width, height = 640, 480
        self.model, self.sensing = model, sensing
        self.width, self.height = width, height
        self.intrinsics = k = camera_intrinsics(model, camera, width, height)
        self.noise = noise
        self.far_m = float(model.vis.map.zfar * model.stat.extent)
        self._renderer: mujoco.Renderer | None = None
        if sensing == "full":
            self._renderer = _depth_renderer(model, width, height)
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = 0
        for g in geom_groups:
            self._option.geomgroup[g] = 1
        self._option.sitegroup[:] = 0
        self._geomgroup = np.asarray(self._option.geomgroup, dtype=np.uint8).copy()
        self._rays_optical = pixel_rays(k)
        self._caster = WindowCaster(model, self._geomgroup, self._rays_optical, k, self.far_m)

    def set_ray_cache(self, enabled: bool, compiled: bool = True) -> None:
        """Window sensing with (the default) or without the static-cell cache and the
        bounding-box culling of :class:`~jarvis_mj.sim.raycast.WindowCaster`, and with the
        moving geoms cast by the compiled ray-geom tests (the default) or by ``mj_multiRay``:
        the same depth every way, at a different cost (``bench/loop.py`` times them)."""
        self._caster = WindowCaster(
            self.model,
            self._geomgroup,
            self._rays_optical,
            self.intrinsics,
            self.far_m,
            enabled,
            compiled,
        )

    def render_clean(self, data: mujoco.MjData) -> np.ndarray:
        """Noise-free z-depth (H, W) float32 [m], rows top-down, of the whole image."""
        if self._renderer is None:
            self._renderer = _depth_renderer(self.model, self.width, self.height)
        self._renderer.update_scene(data, camera=self._cam_id, scene_option=self._option)
        depth = np.asarray(self._renderer.render(), dtype=np.float32)
        depth[depth >= 0.999 * self.far_m] = 0.0
        return depth

    def cast_clean(self, data: mujoco.MjData, window: tuple[int, int, int, int]) -> np.ndarray:
        """Noise-free z-depth [m] of the pixels in ``window`` (row0, row1, col0, col1) by ray
        casting: a (row1 - row0, col1 - col0) float32 array, 0 where a ray hits nothing
        (:class:`~jarvis_mj.sim.raycast.WindowCaster`: the static cell cast once per camera
        pose, moving geoms only where their bounding boxes project)."""
        r0, r1, c0, c1 = checked_window(window, self.height, self.width)
        dist = self._caster.distances(
            data, world_from_optical(data, self._cam_id), (r0, r1, c0, c1)
        )
        dist[(dist < 0) | (dist >= 0.999 * self.far_m)] = 0.0
        return dist.astype(np.float32)

    def measure_pixels(
        self,
        data: mujoco.MjData,
        rows: np.ndarray,
        cols: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> np.ndarray:
        """The z-depth [m] of a sparse set of pixels (``rows``, ``cols`` (N,) int), measured by
        one ray each (any sensing mode), with the noise when configured (needs ``rng``):
        Gaussian, quantisation, range and random dropout, but no edge dropout (the pixels are
        not neighbours). (N,) float32, 0 where there is no return."""
        r = np.asarray(rows)
        c = np.asarray(cols)
        if (
            r.shape != c.shape
            or r.ndim != 1
            or not (np.issubdtype(r.dtype, np.integer) and np.issubdtype(c.dtype, np.integer))
        ):
            raise ConfigError(
                f"rows and cols must be (N,) integer arrays of one shape; got {r.shape} "
                f"{r.dtype} and {c.shape} {c.dtype}"
            )
        if r.size and (
            r.min() < 0 or r.max() >= self.height or c.min() < 0 or c.max() >= self.width
        ):
            raise ConfigError(f"pixels must lie in the {self.height} x {self.width} image")
        noisy = self.noise is not None and self.noise.enabled
        if noisy and rng is None:
            raise ValueError("rng is required when depth noise is enabled")
        n = int(r.size)
        if n == 0:
            return np.zeros(0, dtype=np.float32)
        pose = world_from_optical(data, self._cam_id)
        dirs = ray_directions(self._rays_optical[r, c], pose)
        dist = np.empty(n)
        geomid = np.empty(n, dtype=np.int32)
        mujoco.mj_multiRay(
            self.model,
            data,
            pose[:3, 3].copy(),
            np.ascontiguousarray(dirs).reshape(-1),
            self._geomgroup,
            1,
            -1,
            geomid,
            dist,
            None,
            n,
            self.far_m,
        )
        dist[(geomid < 0) | (dist >= 0.999 * self.far_m)] = 0.0
        z = dist.astype(np.float32).reshape(1, n)
        if noisy:
            assert self.noise is not None and rng is not None
            z = dataclasses.replace(self.noise, edge_dropout=0.0).apply(z, rng)
        return z.reshape(n)

    def capture(
        self,
        data: mujoco.MjData,
        rng: np.random.Generator | None = None,
        window: tuple[int, int, int, int] | None = None,
    ) -> DepthFrame:
        """One depth frame at ``data.time``, with noise when configured (needs ``rng``).

        In ``window`` sensing only ``window`` (row0, row1, col0, col1) is measured; without
        one the frame has no return anywhere. ``full`` sensing ignores ``window``.
        """
        noisy = self.noise is not None and self.noise.enabled
        if noisy and rng is None:
            raise ValueError("rng is required when depth noise is enabled")
        if self.sensing == "full":
            depth = self.render_clean(data)
            if noisy:
                assert self.noise is not None and rng is not None
                depth = self.noise.apply(depth, rng)
        else:
            depth = np.zeros((self.height, self.width), dtype=np.float32)
            if window is not None:
                r0, r1, c0, c1 = checked_window(window, self.height, self.width)
                part = self.cast_clean(data, (r0, r1, c0, c1))
                if noisy:
                    assert self.noise is not None and rng is not None
                    part = self.noise.apply(part, rng)
                depth[r0:r1, c0:c1] = part
        return DepthFrame(
            depth_m=depth,
            intrinsics=self.intrinsics,
            world_from_camera=world_from_optical(data, self._cam_id),
            stamp_s=float(data.time),
        )

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _depth_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # the GL backend raises plain Exceptions of several kinds
        raise RenderError(
            "headless rendering is unavailable: MuJoCo could not create an OpenGL context "
            f"(MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}; {exc}). Install Mesa's "
            "EGL (Debian: apt-get install libegl1 libgl1-mesa-dri) and set MUJOCO_GL=egl, or "
            "use MUJOCO_GL=osmesa with libosmesa6."
        ) from exc
    renderer.enable_depth_rendering()
    return renderer


@dataclass(frozen=True, kw_only=True)
class SkeletonNoise:
    """OpenNI-like tracking errors.

    ``jitter_m``: Gaussian std per axis [m]; ``latency_frames``: how many frames old each
    report is; ``dropout_rate_hz`` / ``dropout_max_s``: lost-track episodes (NaN) starting at
    that mean rate and lasting up to that long; ``outlier_rate_hz`` / ``outlier_max_frames``:
    bursts in which one joint jumps to the head, as the paper reports.
    """

    jitter_m: float = 0.003
    latency_frames: int = 1
    dropout_rate_hz: float = 0.0
    dropout_max_s: float = 0.3
    outlier_rate_hz: float = 0.0
    outlier_max_frames: int = 3

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "jitter_m": Range(0.0, 0.1),
                "latency_frames": Range(0, 30, integer=True),
                "dropout_rate_hz": Range(0.0, 10.0),
                "dropout_max_s": Range(0.0, 5.0),
                "outlier_rate_hz": Range(0.0, 10.0),
                "outlier_max_frames": Range(1, 60, integer=True),
            },
            ConfigError,
            "skeleton_noise",
        )


class SkeletonTracker:
    """Elbow and hand points in world [m] from the human's sites, with tracker errors.

    It reports the offering arm, the one that holds the board (OpenNI tracks both arms; a
    handover system follows the arm that offers): the sites ``human/elbow`` and ``human/hand``,
    which are on the person's left for a left-hander (:mod:`jarvis_mj.sim.body` mirrors the
    person), never the other arm (``human/idle_*``). :attr:`arm` says which side it is.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        noise: SkeletonNoise | None = None,
        rate_hz: float = 30.0,
        names: SceneNames | None = None,
    ) -> None:
        names = names or SceneNames()
        self.noise = noise or SkeletonNoise(jitter_m=0.0, latency_frames=0)
        self.dt = 1.0 / rate_hz
        self._elbow = model.site(names.elbow_site).id
        self._hand = model.site(names.hand_site).id
        self._head = model.site(names.head_site).id
        self.arm = model_handedness(model, names.human_prefix)  # "right" | "left"
        self._history: collections.deque[tuple[np.ndarray, np.ndarray]] = collections.deque(
            maxlen=self.noise.latency_frames + 1
        )
        self._dropout_left_s = 0.0
        self._outlier_left = 0
        self._outlier_joint = 0
        self.outliers_injected = 0
        self.dropouts_injected = 0

    @property
    def faults_injected(self) -> dict[str, int]:
        """The tracker faults of this episode so far: ``skeleton_outlier`` bursts and
        ``skeleton_dropout`` episodes (only those that happened)."""
        counts = {"skeleton_outlier": self.outliers_injected}
        counts["skeleton_dropout"] = self.dropouts_injected
        return {k: v for k, v in counts.items() if v}

    def read(self, data: mujoco.MjData, rng: np.random.Generator) -> Skeleton:
        """The tracker's report at ``data.time``: call once per camera frame."""
        n = self.noise
        elbow = data.site_xpos[self._elbow].copy()
        hand = data.site_xpos[self._hand].copy()
        self._history.append((elbow, hand))
        elbow, hand = (p.copy() for p in self._history[0])
        if n.jitter_m > 0:
            elbow += rng.normal(0.0, n.jitter_m, 3)
            hand += rng.normal(0.0, n.jitter_m, 3)
        p_outlier = 1.0 - math.exp(-n.outlier_rate_hz * self.dt)
        if self._outlier_left == 0 and n.outlier_rate_hz > 0 and rng.random() < p_outlier:
            self._outlier_left = int(rng.integers(1, n.outlier_max_frames + 1))
            self._outlier_joint = int(rng.integers(0, 2))
            self.outliers_injected += 1
        if self._outlier_left > 0:
            self._outlier_left -= 1
            head = data.site_xpos[self._head] + rng.normal(0.0, 0.02, 3)
            if self._outlier_joint == 0:
                elbow = head
            else:
                hand = head
        p_drop = 1.0 - math.exp(-n.dropout_rate_hz * self.dt)
        if self._dropout_left_s <= 0 and n.dropout_rate_hz > 0 and rng.random() < p_drop:
            self._dropout_left_s = float(rng.uniform(self.dt, max(n.dropout_max_s, self.dt)))
            self.dropouts_injected += 1
        if self._dropout_left_s > 0:
            self._dropout_left_s -= self.dt
            elbow = np.full(3, np.nan)
            hand = np.full(3, np.nan)
        return Skeleton(elbow=elbow, hand=hand, stamp_s=float(data.time))
