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


# --------------------------------------------------------------------------------------
# A rounded hand pinching a board, with a bench below and a wall behind (issue 18)
# --------------------------------------------------------------------------------------


@dataclass
class Ellipsoid:
    """``center`` (3,), ``axes`` (3, 3) columns = unit principal axes, ``radii`` (3,) [m]."""

    center: np.ndarray
    axes: np.ndarray
    radii: np.ndarray


@dataclass
class Capsule:
    """Segment ``p0`` → ``p1`` swept by a sphere of ``radius`` [m]."""

    p0: np.ndarray
    p1: np.ndarray
    radius: float


def _hit_sphere(o, rays, c, r):
    oc = o - c
    a = np.einsum("...k,...k->...", rays, rays)
    b = rays @ oc
    disc = b * b - a * (oc @ oc - r * r)
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / a
    return np.where((disc >= 0) & (t > 0), t, np.inf)


def _hit_ellipsoid(o, rays, e: Ellipsoid):
    scale = e.axes / e.radii  # maps world offsets to the unit-sphere frame: x' = scale.T x
    return _hit_sphere((o - e.center) @ scale, rays @ scale, np.zeros(3), 1.0)


def _hit_capsule(o, rays, cap: Capsule):
    """Exact ray-capsule intersection: the infinite cylinder clipped to the segment, plus the
    two end spheres."""
    axis = cap.p1 - cap.p0
    length = float(np.linalg.norm(axis))
    w = axis / length
    oc = o - cap.p0
    d_perp = rays - (rays @ w)[..., None] * w
    o_perp = oc - (oc @ w) * w
    a = np.einsum("...k,...k->...", d_perp, d_perp)
    b = d_perp @ o_perp
    c = o_perp @ o_perp - cap.radius**2
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(disc)) / a
        s = oc @ w + t * (rays @ w)
    t = np.where((disc >= 0) & (t > 0) & (s >= 0) & (s <= length), t, np.inf)
    t = np.minimum(t, _hit_sphere(o, rays, cap.p0, cap.radius))
    return np.minimum(t, _hit_sphere(o, rays, cap.p1, cap.radius))


@dataclass
class OrientedBox:
    """A box: ``center`` (3,), ``axes`` (3, 3) columns = unit axes, ``half`` (3,) sizes [m]."""

    center: np.ndarray
    axes: np.ndarray
    half: np.ndarray


def _hit_box(o, rays, box: OrientedBox):
    """Ray-box intersection (slabs in the box's frame): the entry depth, inf on a miss."""
    ol = (o - box.center) @ box.axes
    dl = rays @ box.axes
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = (-box.half - ol) / dl
        t1 = (box.half - ol) / dl
    near = np.nanmax(np.minimum(t0, t1), axis=-1)
    far = np.nanmin(np.maximum(t0, t1), axis=-1)
    return np.where((near <= far) & (near > 0), near, np.inf)


def _clip_polygon(poly: np.ndarray, g: np.ndarray, h: float) -> np.ndarray:
    """Sutherland–Hodgman: the part of the convex polygon (k, 2) with ``g · p <= h``."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        fp, fq = g @ p - h, g @ q - h
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + fp / (fp - fq) * (q - p))
    return np.array(out).reshape(-1, 2)


def _nearest_on_polygon(poly: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Nearest point (2,) of the convex polygon (k ≥ 1, 2) to ``q`` (2,) outside it."""
    best, best_d = poly[0], np.inf
    for i in range(len(poly)):
        p, r = poly[i], poly[(i + 1) % len(poly)]
        e = r - p
        t = 0.0 if not e @ e > 0 else float(np.clip((q - p) @ e / (e @ e), 0.0, 1.0))
        x = p + t * e
        if np.linalg.norm(q - x) < best_d:
            best, best_d = x, float(np.linalg.norm(q - x))
    return best


@dataclass
class HandScene(Scene):
    """A :class:`Scene` whose hand is a rounded palm, a thumb and a finger (plus the wrist),
    optionally with a bench top (``bench_z``) below and a ``wall`` (point, normal) behind."""

    palm: Ellipsoid | None = None
    capsules: list[Capsule] = field(default_factory=list)
    bench_z: float | None = None
    wall: tuple[np.ndarray, np.ndarray] | None = None

    def board_in_box(self, box) -> np.ndarray:
        """The board's part inside ``box`` (a :class:`perception.Box`), as a convex polygon
        (k, 2) in the board's (a, b) coordinates about its centre [m] (k = 0: none)."""
        bd = self.board
        poly = np.array(
            [
                [bd.half_a, bd.half_b],
                [-bd.half_a, bd.half_b],
                [-bd.half_a, -bd.half_b],
                [bd.half_a, -bd.half_b],
            ]
        )
        lo, hi = box.center - box.half_size, box.center + box.half_size
        for j in range(3):
            g = np.array([bd.a[j], bd.b[j]])
            poly = _clip_polygon(poly, g, hi[j] - bd.center[j])
            if len(poly):
                poly = _clip_polygon(poly, -g, bd.center[j] - lo[j])
            if not len(poly):
                break
        return poly

    def true_grasp_point_in(
        self, box, extension_factor: float = 1.5, margin_m: float = 0.01
    ) -> np.ndarray:
        """:meth:`true_grasp_point` on the part of the board inside ``box`` (the AoI): the
        README's far-edge rule applied to what a camera can see of the board in the AoI
        (the Perceiver's grasp is always inside the AoI). The same point when the board
        lies inside the box."""
        bd = self.board
        poly = self.board_in_box(box)
        if not len(poly):
            return self.true_grasp_point(extension_factor, margin_m)
        e, h = self.skeleton.elbow, self.skeleton.hand
        n = bd.normal
        q = e + extension_factor * (h - e)
        q = q - ((q - bd.center) @ n) * n
        z = (h - e) - ((h - e) @ n) * n
        z /= np.linalg.norm(z)
        pts = bd.center + poly[:, :1] * bd.a + poly[:, 1:] * bd.b
        beyond = float(np.max((pts - q) @ z))
        if beyond > -margin_m:
            q = q + (beyond + margin_m) * z
        q2 = np.array([(q - bd.center) @ bd.a, (q - bd.center) @ bd.b])
        x = _nearest_on_polygon(poly, q2)
        return bd.center + x[0] * bd.a + x[1] * bd.b

    def inside_box(self, box) -> bool:
        """True when the whole board lies inside ``box``."""
        c = self.board.corners()
        return bool(np.all(np.abs(c - box.center) <= box.half_size))


def _tilted_frame(u: np.ndarray, roll: float, pitch: float, yaw: float):
    """Board axes (a toward the robot, b sideways, n = a × b) from the forearm direction."""
    horiz = np.array([u[0], u[1], 0.0])
    horiz /= np.linalg.norm(horiz)
    side = np.cross(_Z_UP, horiz)
    a, b = horiz.copy(), side.copy()
    rot = rotation(side, -pitch) @ rotation(horiz, roll) @ rotation(_Z_UP, yaw)
    return rot @ a, rot @ b


def make_hand_scene(
    seed: int,
    *,
    board_size_m: tuple[float, float] | None = None,
    camera_distance_m: float | None = None,
    max_view_angle_deg: float = 60.0,
    min_view_angle_deg: float = 0.0,
    tilt_deg: float = 30.0,
    noise_at_1m_m: float = 0.0015,
    dropout: float = 0.0,
    bench_below_m: float | None = None,
    wall_behind_m: float | None = None,
    background: bool = True,
    window_only: bool = True,
    palm_roll_deg: float | None = None,
    edge_dropout: float = 0.0,
    render_palm: bool = True,
    render_fingers: bool = True,
) -> HandScene:
    """A hand pinching a board's near edge, seen by a Kinect-like camera (issue 18).

    The forearm points from the person (+y) toward the robot (the origin) and slightly down
    or up; the board (``board_size_m`` length × width, random 60–160 × 50–120 mm) is rolled,
    pitched (±``tilt_deg``) and yawed (±10°) about the pinch. The hand point (the tracker's
    "hand") is the centre of a rounded palm (an ellipsoid 90 × 80 × 30 mm, rolled
    ``palm_roll_deg`` about the forearm from parallel to the board, 0–90° at random: 0 is a
    palm face lying in the board's direction, the case that fools RANSAC) whose front
    touches the board's near edge; a thumb and a finger (capsules, 9 mm) pinch the first
    2.5 cm of the board from either face; the wrist (a 30 mm capsule) runs back to the elbow.
    The camera looks at the board from ``camera_distance_m`` (random 0.9–1.5 m), never more
    than ``max_view_angle_deg`` from the board normal (never within 30° of edge-on by
    default), from the robot's side and above. Depth noise is Kinect-like: Gaussian, σ =
    ``noise_at_1m_m`` · z² (z in m). ``bench_below_m``: a horizontal bench top that far below
    the hand point (lower where the tilted board would come within 2 cm of it); ``wall_behind_m``: a wall facing the camera, that far behind the
    hand point and the board's furthest corner. ``background``: a far wall 0.8 m behind the board. ``window_only``: ray-cast
    only a window around the hand and board (the rest of the image has no return), which
    is all the Perceiver reads; the benchmark renders full frames. ``min_view_angle_deg``:
    the camera at least this far from the board normal (near 90: the board nearly edge-on);
    ``edge_dropout``: pixels next to a depth jump of more than 5 cm lose their return with
    this probability (as ``jarvis_mj.sim.sensors.DepthNoise``); ``render_palm`` and
    ``render_fingers`` False leave the palm, or the thumb and finger, out of the image.
    """
    rng = np.random.default_rng(seed)
    length, width = (
        (rng.uniform(0.06, 0.16), rng.uniform(0.05, 0.12)) if board_size_m is None else board_size_m
    )
    elbow = np.array([rng.uniform(-0.1, 0.1), 0.8, 1.0])
    u = np.array([rng.uniform(-0.2, 0.2), -1.0, rng.uniform(-0.25, 0.15)])
    u /= np.linalg.norm(u)
    hand_pt = elbow + rng.uniform(0.25, 0.3) * u
    roll, pitch = np.deg2rad(rng.uniform(-tilt_deg, tilt_deg, 2))
    a, b = _tilted_frame(u, roll, pitch, np.deg2rad(rng.uniform(-10, 10)))
    n = np.cross(a, b)
    # palm: semi-axes 45 (along a) x 40 (across) x 15 mm (thickness), rolled about a
    phi = np.deg2rad(rng.uniform(0, 90) if palm_roll_deg is None else palm_roll_deg)
    phi *= rng.choice([-1.0, 1.0])
    palm_n = np.cos(phi) * n + np.sin(phi) * b
    palm_b = np.cross(palm_n, a)
    palm = Ellipsoid(
        center=hand_pt.copy(),
        axes=np.column_stack([a, palm_b, palm_n]),
        radii=np.array([0.045, 0.04, 0.015]),
    )
    near = 0.045 + rng.uniform(-0.003, 0.005)  # the board's near edge from the hand point
    lateral = rng.uniform(-0.01, 0.01)
    center = hand_pt + (near + length / 2) * a + lateral * b
    board = Board(center=center, a=a, b=b, half_a=length / 2, half_b=width / 2)
    side = rng.choice([-1.0, 1.0])  # which face the thumb rests on
    r = 0.009
    thumb = Capsule(
        hand_pt + 0.03 * a + 0.02 * palm_b * side + (0.0008 + r) * side * n,
        hand_pt + (near + 0.025) * a + 0.005 * b + (0.0008 + r) * side * n,
        r,
    )
    finger = Capsule(
        hand_pt + 0.035 * a - 0.01 * b - (0.0008 + r) * side * n,
        hand_pt + (near + 0.022) * a - 0.012 * b - (0.0008 + r) * side * n,
        r,
    )
    wrist = Capsule(elbow.copy(), hand_pt - 0.04 * a, 0.03)
    capsules = [thumb, finger, wrist]

    # camera: within max_view_angle_deg of the board normal, from the robot's side (-y)
    up_n = n if n[2] > 0 else -n
    for _ in range(1000):
        if min_view_angle_deg > 0.0:  # a view angle drawn directly: rare by chance near 90°
            t = rng.normal(0.0, 1.0, 3)
            t -= (t @ up_n) * up_n
            t /= np.linalg.norm(t)
            th = np.radians(rng.uniform(min_view_angle_deg, max_view_angle_deg))
            v = np.cos(th) * up_n + np.sin(th) * t
        else:
            v = up_n + rng.normal(0.0, 0.6, 3) + np.array([0.0, -0.4, 0.0])
        v /= np.linalg.norm(v)
        ok = v[1] < 0.1 and v[2] > 0.1  # from the robot's side, from above
        view = np.degrees(np.arccos(min(1.0, abs(v @ n))))
        if ok and min_view_angle_deg <= view <= max_view_angle_deg:
            break
    dist = rng.uniform(0.9, 1.5) if camera_distance_m is None else camera_distance_m
    eye = center + dist * v
    wfc = look_at(eye, center)
    walls: list[tuple[np.ndarray, np.ndarray]] = []
    if background:
        walls.append((center - 0.8 * v, v))
    wall = None
    if wall_behind_m is not None:  # behind the board's corners and the hand by that much
        back = min(float(np.min((board.corners() - center) @ v)), float((hand_pt - center) @ v))
        wall = (center + (back - wall_behind_m) * v, v)
        walls.append(wall)
    bench_z = None
    if bench_below_m is not None:
        # the bench top that far below the hand, and at least 2 cm below the board
        bench_z = float(min(hand_pt[2] - bench_below_m, board.corners()[:, 2].min() - 0.02))
        walls.append((np.array([0.0, 0.0, bench_z]), _Z_UP.copy()))

    window = None
    if window_only:  # the pixels around the AoI (the hand ± 0.3 m)
        pts = hand_pt + 0.3 * np.array(
            [[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]
        )
        pc = (pts - eye) @ wfc[:3, :3]
        uv = pc[:, :2] / pc[:, 2:] * 525.0 + np.array([319.5, 239.5])
        c0, r0 = np.clip(np.floor(uv.min(axis=0)).astype(int), 0, [640, 480])
        c1, r1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 1, 0, [640, 480])
        window = (r0, r1, c0, c1)
    shown = capsules if render_fingers else [wrist]
    depth = render_hand(wfc, board, palm if render_palm else None, shown, walls, window)
    if edge_dropout > 0:
        clean = np.where(np.isfinite(depth), depth, 100.0)
        jump = np.zeros(depth.shape, bool)
        jx = np.abs(np.diff(clean, axis=1)) > 0.05
        jy = np.abs(np.diff(clean, axis=0)) > 0.05
        jump[:, 1:] |= jx
        jump[:, :-1] |= jx
        jump[1:, :] |= jy
        jump[:-1, :] |= jy
        depth[jump & (rng.random(depth.shape) < edge_dropout)] = np.inf
    with np.errstate(invalid="ignore"):  # inf (no hit) stays non-finite
        depth = depth + rng.normal(0.0, 1.0, depth.shape) * noise_at_1m_m * depth * depth
    if dropout > 0:
        depth[rng.random(depth.shape) < dropout] = 0.0
    depth[~np.isfinite(depth)] = 0.0
    frame = DepthFrame(
        depth_m=depth.astype(np.float32), intrinsics=INTRINSICS, world_from_camera=wfc, stamp_s=0.0
    )
    skel = Skeleton(elbow=elbow, hand=hand_pt, stamp_s=0.0)
    return HandScene(
        frame=frame,
        skeleton=skel,
        board=board,
        palm=palm,
        capsules=capsules,
        bench_z=bench_z,
        wall=wall,
    )


def render_hand(
    world_from_camera: np.ndarray,
    board: Board | None,
    palm: Ellipsoid | None,
    capsules: list[Capsule],
    walls: list[tuple[np.ndarray, np.ndarray]],
    window: tuple[int, int, int, int] | None = None,
    intr: CameraIntrinsics = INTRINSICS,
    boxes: list[OrientedBox] = (),  # type: ignore[assignment]
) -> np.ndarray:
    """Ray-cast z-depth (H, W) [m] of a board, a palm, capsules, boxes and walls; inf where
    nothing is hit (and outside ``window`` (row0, row1, col0, col1), when given)."""
    full = np.full((intr.height, intr.width), np.inf)
    r0, r1, c0, c1 = window if window is not None else (0, intr.height, 0, intr.width)
    if r1 <= r0 or c1 <= c0:
        return full
    rays = pixel_rays(intr)[r0:r1, c0:c1] @ world_from_camera[:3, :3].T
    o = world_from_camera[:3, 3]
    depth = np.full(rays.shape[:2], np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        if board is not None:
            nb = board.normal
            t = ((board.center - o) @ nb) / (rays @ nb)
            p = o + t[..., None] * rays - board.center
            hit = (
                (t > 0)
                & (np.abs(p @ board.a) <= board.half_a)
                & (np.abs(p @ board.b) <= board.half_b)
            )
            depth = np.where(hit, t, depth)
        for point, nw in walls:
            t = ((point - o) @ nw) / (rays @ nw)
            depth = np.where((t > 0) & (t < depth), t, depth)
        if palm is not None:
            depth = np.minimum(depth, _hit_ellipsoid(o, rays, palm))
        for cap in capsules:
            depth = np.minimum(depth, _hit_capsule(o, rays, cap))
        for box in boxes:
            depth = np.minimum(depth, _hit_box(o, rays, box))
    full[r0:r1, c0:c1] = depth
    return full


#: Hand proportions of the adult hand model (fractions of hand length; the people issue's
#: hand, ``jarvis_mj.sim.body.HAND_FRACTIONS``, from Buryanov & Kotiuk 2010): palm length and
#: breadth, thickness, finger radius, proximal phalanx, middle + distal phalanges.
ADULT_HAND = {
    "palm": 0.57,
    "breadth": 0.45,
    "thick": 0.15,
    "finger": 0.045,
    "proximal": 0.25,
    "distal": 0.22,
}


def make_adult_hand_scene(
    seed: int,
    stature_m: float,
    *,
    left: bool = False,
    board_size_m: tuple[float, float] = (0.10, 0.08),
    camera_distance_m: float | None = None,
    noise_at_1m_m: float = 0.0015,
    bench_below_m: float | None = None,
    window_only: bool = True,
) -> HandScene:
    """An adult's hand (issue 17) pinching a board, seen by a Kinect-like camera.

    Scaled from ``stature_m`` by Drillis & Contini's fractions (Winter 2009, Fig. 4.1:
    forearm 0.146 H, hand 0.108 H): a flat palm (a box 0.57 × 0.45 × 0.15 hand lengths) whose
    centre is the tracker's hand point; the board in the thumb–index web, along the palm's
    radial edge, so its plane passes ~0.25 hand lengths (4–5 cm) from the hand point; the
    thumb on top of the board, the index under it opposing the thumb, the middle, ring and
    little fingers curled under the board (capsules); the forearm a capsule back to the
    elbow. The forearm points from the person (+y) toward the robot; the hand is rolled
    ±30° about it (thumb up at 0) and the forearm pitched −25…+10°. ``left`` mirrors the
    hand. The camera looks from the robot's side and above, 0.9–1.5 m away, within 60° of
    the board normal. The skeleton is the true elbow and hand point. ``bench_below_m``: a
    horizontal bench top that far below the hand point (lower where the board, the palm or a
    finger would come within 1 cm of it). ``window_only``: ray-cast only the pixels around
    the hand (± 0.3 m), all the Perceiver reads; False: the full frame (the benchmark's).
    """
    rng = np.random.default_rng(seed)
    f = ADULT_HAND
    hl = 0.108 * stature_m
    pl, pb, pt, rf = f["palm"] * hl, f["breadth"] * hl, f["thick"] * hl, f["finger"] * hl
    fore = 0.146 * stature_m
    u = np.array([rng.uniform(-0.2, 0.2), -1.0, 0.0])
    u /= np.linalg.norm(u)
    u = rotation(np.cross(u, _Z_UP), np.deg2rad(rng.uniform(-25.0, 10.0))) @ u
    side0 = np.cross(_Z_UP, u)
    side0 /= np.linalg.norm(side0)
    up0 = np.cross(u, side0)
    roll = np.deg2rad(rng.uniform(-30.0, 30.0))
    hx = np.cos(roll) * up0 + np.sin(roll) * side0  # toward the thumb
    hy = np.cross(-u, hx) * (-1.0 if left else 1.0)  # palmar
    hz = -u  # the hand frame's z: distal is -z
    wrist = np.array([rng.uniform(-0.1, 0.1), 0.75, 1.0])
    elbow = wrist - fore * u

    def w(p) -> np.ndarray:  # hand frame -> world
        return wrist + p[0] * hx + p[1] * hy + p[2] * hz

    hand_pt = w([-0.5 * rf, 0.0, -0.5 * pl])
    palm = OrientedBox(
        hand_pt, np.column_stack([hx, hy, hz]), np.array([0.5 * pb - 0.5 * rf, 0.5 * pt, 0.5 * pl])
    )
    x_b = 0.5 * pb
    z_grip = -pl - 0.08 * hl
    rt = 1.1 * rf
    caps = [Capsule(elbow, wrist, 0.02 * stature_m)]

    def cap(a, b, r=rf) -> None:
        caps.append(Capsule(w(a), w(b), r))

    mcp_t = [x_b + rt, 0.25 * pt, -0.55 * pl]
    cap([0.2 * pb, 0.45 * pt, -0.15 * pl], mcp_t, rt)
    cap(mcp_t, [x_b + rt, 0.0, z_grip - 0.3 * rt], rt)
    pip = [x_b - rf, 0.0, z_grip - 0.5 * rf]
    cap([x_b - 1.2 * rf, 0.1 * pt, -pl], pip)
    dist = f["distal"] * hl
    cap(pip, [pip[0] - 0.8 * dist, 0.25 * pt, pip[2] - 0.45 * dist])
    for k, scale in enumerate((1.0, 0.95, 0.8), 1):
        x = max(x_b - rf - k * 0.28 * pb, -0.5 * pb + rf)
        mcp = np.array([x, 0.1 * pt, -pl + 0.05 * (k - 1) * pl])
        p = mcp + scale * f["proximal"] * hl * np.array([0.0, 0.6, -0.8])
        tip = p + scale * dist * np.array([0.0, 0.7, 0.7])
        cap(mcp, p, 0.95 * rf)
        cap(p, tip, 0.9 * rf)
    length, width = board_size_m
    near = z_grip + 0.015  # the pinch overlaps the board's near edge by 1.5 cm
    board = Board(
        center=w([x_b + 0.0008, 0.0, near - 0.5 * length]),
        a=u,
        b=hy,
        half_a=0.5 * length,
        half_b=0.5 * width,
    )
    n = board.normal
    up_n = n if n[2] > 0 else -n
    for _ in range(1000):
        v = up_n + rng.normal(0.0, 0.6, 3) + np.array([0.0, -0.4, 0.0])
        v /= np.linalg.norm(v)
        ok = v[1] < 0.1 and v[2] > 0.1
        if ok and np.degrees(np.arccos(min(1.0, abs(v @ n)))) <= 60.0:
            break
    dist_c = rng.uniform(0.9, 1.5) if camera_distance_m is None else camera_distance_m
    eye = board.center + dist_c * v
    wfc = look_at(eye, board.center)
    pts = hand_pt + 0.3 * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
    pc = (pts - eye) @ wfc[:3, :3]
    uv = pc[:, :2] / pc[:, 2:] * 525.0 + np.array([319.5, 239.5])
    c0, r0 = np.clip(np.floor(uv.min(axis=0)).astype(int), 0, [640, 480])
    c1, r1 = np.clip(np.ceil(uv.max(axis=0)).astype(int) + 1, 0, [640, 480])
    walls = [(board.center - 0.8 * v, v)]
    bench_z = None
    if bench_below_m is not None:
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
        lowest = min(
            float(board.corners()[:, 2].min()),
            float((palm.center + (signs * palm.half) @ palm.axes.T)[:, 2].min()),
            min(min(c.p0[2], c.p1[2]) - c.radius for c in caps[1:]),
        )
        bench_z = min(float(hand_pt[2]) - bench_below_m, lowest - 0.01)
        walls.append((np.array([0.0, 0.0, bench_z]), _Z_UP.copy()))
    window = (r0, r1, c0, c1) if window_only else None
    depth = render_hand(wfc, board, None, caps, walls, window, boxes=[palm])
    with np.errstate(invalid="ignore"):
        depth = depth + rng.normal(0.0, 1.0, depth.shape) * noise_at_1m_m * depth * depth
    depth[~np.isfinite(depth)] = 0.0
    frame = DepthFrame(
        depth_m=depth.astype(np.float32), intrinsics=INTRINSICS, world_from_camera=wfc, stamp_s=0.0
    )
    return HandScene(
        frame=frame,
        skeleton=Skeleton(elbow=elbow, hand=hand_pt, stamp_s=0.0),
        board=board,
        capsules=caps,
        bench_z=bench_z,
    )
