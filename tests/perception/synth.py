"""Synthetic depth frames for perception tests and benchmarks (pure numpy).

A pinhole camera (640×480, fx = fy = 525, cx = 319.5, cy = 239.5; OpenCV optical frame)
about 1.5 m from a rectangular board held at the end of a forearm, ray-cast to z-depth,
with optional hand spheres at the board's near edge, a background wall, flying-pixel
outliers, Gaussian depth noise and dropped pixels. Everything is world frame, z up; the
robot reference is the world origin and the human stands on the +y side.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception import CameraIntrinsics, DepthFrame, Skeleton

INTRINSICS = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
ROBOT_REFERENCE = np.zeros(3)


_Z_UP = np.array([0.0, 0.0, 1.0])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = _Z_UP) -> np.ndarray:
    """(4, 4) world_from_camera of an optical-frame camera at ``eye`` looking at ``target``."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, y, z])
    t[:3, 3] = eye
    return t


def rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues rotation matrix (3, 3) about unit ``axis``."""
    a = axis / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle_rad) * k + (1 - np.cos(angle_rad)) * k @ k


@dataclass
class Board:
    """Rectangle: ``center`` (3,), in-plane unit axes ``a``, ``b`` and half sizes [m]."""

    center: np.ndarray
    a: np.ndarray
    b: np.ndarray
    half_a: float
    half_b: float

    @property
    def normal(self) -> np.ndarray:
        return np.cross(self.a, self.b)

    def corners(self) -> np.ndarray:
        """(4, 3) corners [m]."""
        sa, sb = self.half_a * self.a, self.half_b * self.b
        return self.center + np.array([sa + sb, sa - sb, -sa + sb, -sa - sb])

    def nearest_point(self, query: np.ndarray) -> np.ndarray:
        """Nearest point of the (filled) rectangle to ``query`` (3,) [m]."""
        q = query - self.center
        s = np.clip(q @ self.a, -self.half_a, self.half_a)
        t = np.clip(q @ self.b, -self.half_b, self.half_b)
        return self.center + s * self.a + t * self.b


@dataclass
class Scene:
    frame: DepthFrame
    skeleton: Skeleton
    board: Board
    spheres: list[tuple[np.ndarray, float]] = field(default_factory=list)

    def true_grasp_point(self, extension_factor: float = 1.5, margin_m: float = 0.01):
        """Analytic grasp: the board point nearest the true-plane projection of
        ``elbow + k (hand − elbow)``, the query first moved ``margin_m`` beyond the board
        along the in-plane forearm direction if it did not reach past it [m]."""
        e, h = self.skeleton.elbow, self.skeleton.hand
        n = self.board.normal
        q = e + extension_factor * (h - e)
        q = q - ((q - self.board.center) @ n) * n
        z = (h - e) - ((h - e) @ n) * n
        z /= np.linalg.norm(z)
        beyond = float(np.max((self.board.corners() - q) @ z))
        if beyond > -margin_m:
            q = q + (beyond + margin_m) * z
        return self.board.nearest_point(q)


def pixel_rays(intr: CameraIntrinsics = INTRINSICS) -> np.ndarray:
    """(H, W, 3) optical-frame ray directions with z = 1 (so ray parameter = z-depth)."""
    cols, rows = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    return np.stack(
        [(cols - intr.cx) / intr.fx, (rows - intr.cy) / intr.fy, np.ones(cols.shape)], axis=-1
    )


def render(
    world_from_camera: np.ndarray,
    boards: list[Board],
    spheres: list[tuple[np.ndarray, float]] = (),
    walls: list[tuple[np.ndarray, np.ndarray]] = (),
    intr: CameraIntrinsics = INTRINSICS,
) -> np.ndarray:
    """Ray-cast z-depth (H, W) float64 [m]; inf where nothing is hit."""
    rays = pixel_rays(intr) @ world_from_camera[:3, :3].T  # world directions, z-depth scale
    o = world_from_camera[:3, 3]
    depth = np.full(rays.shape[:2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for bd in boards:
            n = bd.normal
            t = ((bd.center - o) @ n) / (rays @ n)
            p = o + t[..., None] * rays - bd.center
            hit = (t > 0) & (np.abs(p @ bd.a) <= bd.half_a) & (np.abs(p @ bd.b) <= bd.half_b)
            depth = np.where(hit & (t < depth), t, depth)
        for point, n in walls:
            t = ((point - o) @ n) / (rays @ n)
            depth = np.where((t > 0) & (t < depth), t, depth)
        for c, r in spheres:
            oc = o - c
            a = np.einsum("ijk,ijk->ij", rays, rays)
            b = rays @ oc
            disc = b * b - a * (oc @ oc - r * r)
            t = (-b - np.sqrt(disc)) / a
            depth = np.where((disc >= 0) & (t > 0) & (t < depth), t, depth)
    return depth


def make_scene(
    seed: int = 0,
    *,
    roll_deg: float | None = None,
    pitch_deg: float | None = None,
    board_size_m: tuple[float, float] = (0.1, 0.08),
    noise_m: float = 0.0015,
    dropout: float = 0.0,
    flying_pixels: float = 0.0,
    hand: bool = True,
    wall: bool = True,
    camera_distance_m: float = 1.5,
    offered: bool = True,
    stamp_s: float = 0.0,
) -> Scene:
    """A random handoff scene; ``roll_deg``/``pitch_deg`` tilt the board (random ±30°/±20°).

    ``flying_pixels`` is the fraction of pixels replaced by a random depth spread around
    the board's depth (±0.15 m); ``dropout`` the fraction set to 0 (no return).
    """
    rng = np.random.default_rng(seed)
    elbow = np.array([rng.uniform(-0.1, 0.1), 0.8, 1.0])
    u = np.array([rng.uniform(-0.15, 0.15), -1.0, rng.uniform(-0.1, 0.2)])
    u /= np.linalg.norm(u)
    forearm_len = rng.uniform(0.25, 0.3)
    hand_pt = elbow + forearm_len * u
    side = np.cross(u, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    roll = np.deg2rad(rng.uniform(-30, 30) if roll_deg is None else roll_deg)
    pitch = np.deg2rad(rng.uniform(-20, 20) if pitch_deg is None else pitch_deg)
    yaw = np.deg2rad(rng.uniform(-5, 5))
    rot = rotation(side, pitch) @ rotation(u, roll)
    normal0 = np.cross(u, side)
    a = rotation(normal0, yaw) @ u
    b = rotation(normal0, yaw) @ side
    a, b = rot @ a, rot @ b
    half_a, half_b = board_size_m[0] / 2, board_size_m[1] / 2
    center = hand_pt + (0.015 + half_a) * a + rng.uniform(-0.005, 0.005) * b
    board = Board(center=center, a=a, b=b, half_a=half_a, half_b=half_b)
    spheres: list[tuple[np.ndarray, float]] = []
    if hand:
        n = board.normal
        spheres.append((hand_pt - 0.02 * u, 0.035))  # palm under the near edge
        for k in (-1.5, -0.5, 0.5, 1.5):  # fingers over the near edge
            spheres.append((hand_pt + 0.03 * a + k * 0.018 * b + 0.012 * n, 0.01))
        spheres.append((hand_pt + 0.02 * a - 0.05 * b - 0.01 * n, 0.012))  # thumb
    up_normal = board.normal if board.normal[2] > 0 else -board.normal
    view = up_normal / np.linalg.norm(up_normal) + np.array([*rng.uniform(-0.4, 0.4, 2), 0.0])
    view = view + np.array([0.0, -0.3, 0.0])  # from the robot's side
    eye = center + camera_distance_m * view / np.linalg.norm(view)
    wfc = look_at(eye, center)
    walls = [(center - 0.8 * view / np.linalg.norm(view), view / np.linalg.norm(view))]
    depth = render(wfc, [board], spheres, walls if wall else [])
    if noise_m > 0:
        depth = depth + rng.normal(0.0, noise_m, depth.shape)
    z0 = (center - eye) @ wfc[:3, 2]
    if flying_pixels > 0:
        fly = rng.random(depth.shape) < flying_pixels
        depth[fly] = z0 + rng.uniform(-0.15, 0.15, int(fly.sum()))
    if dropout > 0:
        depth[rng.random(depth.shape) < dropout] = 0.0
    depth[~np.isfinite(depth)] = 0.0
    if not offered:  # "mine!": arm pulled back, hand nearer the body than the elbow
        elbow, hand_pt = hand_pt, elbow
    frame = DepthFrame(
        depth_m=depth.astype(np.float32),
        intrinsics=INTRINSICS,
        world_from_camera=wfc,
        stamp_s=stamp_s,
    )
    skel = Skeleton(elbow=elbow, hand=hand_pt, stamp_s=stamp_s)
    return Scene(frame=frame, skeleton=skel, board=board, spheres=spheres)


def angle_deg(n1: np.ndarray, n2: np.ndarray) -> float:
    """Unsigned angle [deg] between two lines with directions ``n1``, ``n2``."""
    c = abs(float(n1 @ n2)) / (np.linalg.norm(n1) * np.linalg.norm(n2))
    return float(np.degrees(np.arccos(min(1.0, c))))
