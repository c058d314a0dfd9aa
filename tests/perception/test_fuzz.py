"""Fuzz test of :meth:`perception.Perceiver.update` (issue 7): a seeded generator of bad input.

Over 10,000 frames, in sequences that share one stateful :class:`Perceiver`: depth images with
holes, NaN, ±inf, negative and huge values; skeletons with NaN, inf, huge, coincident and
far-away joints; random camera poses and intrinsics (principal points off the image included);
stamps that repeat, go backwards or are NaN. About half the frames are plausible handoff scenes
(a board plane in front of the camera, inside the AoI) so the OK path is exercised too. Every
frame must return a named :class:`Status`, never raise; an OK result must carry a finite grasp
inside the AoI box with an orthonormal, right-handed rotation. Malformed inputs (shapes, dtypes)
raise ``ValueError`` by design and are tested in ``test_types.py``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from perception import (
    BoardConfig,
    CameraIntrinsics,
    DepthFrame,
    FiltersConfig,
    HandConfig,
    Perceiver,
    PerceptionConfig,
    PerceptionResult,
    RansacConfig,
    Skeleton,
    Status,
)

SMALL_SIZES = ((32, 24), (48, 36), (64, 48), (80, 60))
FRAMES_SMALL = 10_000
FRAMES_LARGE = 300
SEQUENCE = 40  # frames per Perceiver (its filters carry state across frames)
BAD_VALUES = np.array([np.nan, np.inf, -np.inf, 0.0, -1.0, -1e30, 1e30, 3.4e38, 1e-30], np.float32)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random rotation (3, 3), orthonormal to machine precision, det +1."""
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _look_at(eye: np.ndarray, target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    z = target - eye
    z /= np.linalg.norm(z)
    up = rng.normal(size=3)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _intrinsics(rng: np.random.Generator, width: int, height: int) -> CameraIntrinsics:
    fx = float(rng.uniform(0.3, 5.0) * width)
    fy = fx * float(rng.uniform(0.8, 1.25))
    if rng.random() < 0.1:  # principal point far off the image
        cx, cy = (float(v) for v in rng.uniform(-3 * width, 3 * width, 2))
    else:
        cx = (width - 1) / 2 + float(rng.normal(0, 0.05 * width))
        cy = (height - 1) / 2 + float(rng.normal(0, 0.05 * height))
    return CameraIntrinsics(fx=fx, fy=fy, cx=cx, cy=cy, width=width, height=height)


def _corrupt(depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Holes, NaN, inf, negative and huge values, in random amounts."""
    out = depth.astype(np.float32)
    if rng.random() < 0.7:
        out += rng.normal(0.0, rng.choice([0.0, 0.001, 0.01, 0.1]), out.shape).astype(np.float32)
    if rng.random() < 0.7:
        frac = float(rng.choice([0.01, 0.1, 0.5, 0.95]))
        mask = rng.random(out.shape) < frac
        out[mask] = rng.choice(BAD_VALUES, int(mask.sum()))
    if rng.random() < 0.1:  # a whole block of holes
        h, w = out.shape
        r0, c0 = int(rng.integers(h)), int(rng.integers(w))
        out[r0 : r0 + h // 2, c0 : c0 + w // 2] = rng.choice(BAD_VALUES)
    if rng.random() < 0.03:
        out[:] = rng.choice(BAD_VALUES)
    return out


def _bad_point(rng: np.random.Generator, near: np.ndarray) -> np.ndarray:
    kind = int(rng.integers(7))
    if kind == 0:
        p = near.copy()
        p[int(rng.integers(3))] = np.nan
        return p
    if kind == 1:
        return np.full(3, np.nan)
    if kind == 2:
        return near + rng.choice([np.inf, -np.inf]) * _unit(rng)
    if kind == 3:
        return rng.normal(0.0, 1e6, 3)  # far away
    if kind == 4:
        return rng.normal(0.0, 1e300, 3)  # huge: differences overflow
    if kind == 5:
        return near + rng.normal(0.0, 1e-9, 3)  # almost coincident
    return rng.normal(0.0, 0.5, 3)


def _skeleton(rng: np.random.Generator, elbow: np.ndarray, hand: np.ndarray, stamp: float):
    e, h = elbow + rng.normal(0, 0.005, 3), hand + rng.normal(0, 0.005, 3)
    r = rng.random()
    if r < 0.08:
        e = _bad_point(rng, h)
    elif r < 0.16:
        h = _bad_point(rng, e)
    elif r < 0.2:
        h = e.copy()  # coincident joints
    elif r < 0.23:
        e, h = h, e  # "mine!": hand pulled back
    return Skeleton(elbow=e, hand=h, stamp_s=stamp)


def _scene(rng: np.random.Generator, width: int, height: int, stamp: float):
    """A plausible handoff: a rectangular board through the AoI whose plane passes near the
    hand (it holds it), seen from 0.3-3 m."""
    elbow = _unit(rng) * rng.uniform(0.6, 1.2)
    u = -elbow / np.linalg.norm(elbow) + rng.normal(0, 0.3, 3)
    u /= np.linalg.norm(u)
    hand = elbow + rng.uniform(0.2, 0.35) * u
    center = hand + 0.07 * u + rng.normal(0, 0.02, 3)
    normal = _unit(rng)
    # held: the board's plane passes within about a centimetre of the hand point
    center -= ((center - hand) @ normal - rng.normal(0, 0.01)) * normal
    a = np.cross(normal, _unit(rng))
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    half = rng.uniform(0.02, 0.15, 2)
    view = _unit(rng)
    if abs(view @ normal) < 0.3:
        view = view + np.sign(view @ normal or 1.0) * normal
        view /= np.linalg.norm(view)
    eye = center + rng.uniform(0.3, 3.0) * view
    pose = _look_at(eye, center + rng.normal(0, 0.05, 3), rng)
    intr = _intrinsics(rng, width, height)
    cols, rows = np.meshgrid(np.arange(width), np.arange(height))
    rays = np.stack(
        [(cols - intr.cx) / intr.fx, (rows - intr.cy) / intr.fy, np.ones(cols.shape)], -1
    )
    dirs = rays @ pose[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((center - eye) @ normal) / (dirs @ normal)
        p = eye + t[..., None] * dirs - center
        hit = (t > 0) & (np.abs(p @ a) <= half[0]) & (np.abs(p @ b) <= half[1])
        wall = t * rng.uniform(1.3, 3.0)
    depth = np.where(hit, t, wall if rng.random() < 0.5 else np.inf)
    frame = DepthFrame(
        depth_m=_corrupt(depth, rng) if rng.random() < 0.5 else depth.astype(np.float32),
        intrinsics=intr,
        world_from_camera=pose,
        stamp_s=stamp,
    )
    return frame, _skeleton(rng, elbow, hand, stamp)


def _junk(rng: np.random.Generator, width: int, height: int, stamp: float):
    """Random depth, a random camera pose anywhere, a random (often broken) skeleton."""
    pose = np.eye(4)
    pose[:3, :3] = _rotation(rng)
    pose[:3, 3] = rng.normal(0.0, float(rng.choice([0.01, 1.0, 100.0, 1e6])), 3)
    lo, hi = sorted(rng.uniform(-5.0, 10.0, 2))
    depth = rng.uniform(lo, hi, (height, width))
    frame = DepthFrame(
        depth_m=_corrupt(depth, rng),
        intrinsics=_intrinsics(rng, width, height),
        world_from_camera=pose,
        stamp_s=stamp,
    )
    elbow = rng.normal(0.0, 1.0, 3)
    hand = elbow + rng.normal(0.0, 0.2, 3)
    return frame, _skeleton(rng, elbow, hand, stamp)


def _config(rng: np.random.Generator) -> PerceptionConfig:
    # drawn in this order (the generator's stream goes on to the frames)
    skeleton, plane, sphere = (bool(rng.random() < 0.7) for _ in range(3))
    min_target_points = int(rng.choice([10, 50]))
    min_inliers = int(rng.choice([10, 30]))
    return PerceptionConfig(
        robot_reference=(0.0, 0.0, 0.0),
        filters=FiltersConfig(skeleton=skeleton, plane=plane),
        hand=HandConfig(sphere=sphere),
        board=BoardConfig(min_target_points=min_target_points),
        ransac=RansacConfig(min_inliers=min_inliers),
    )


def _pixel_on_plane_m(frame: DepthFrame, point: np.ndarray, normal: np.ndarray) -> float:
    """Footprint [m] of one pixel at ``point`` on a plane of ``normal`` (oblique: larger)."""
    pose, k = frame.world_from_camera, frame.intrinsics
    ray = point - pose[:3, 3]
    z = abs(float(ray @ pose[:3, 2]))
    cos = abs(float(ray @ normal)) / float(np.linalg.norm(ray))
    return z / (min(k.fx, k.fy) * max(cos, 1e-3))


def _check(result: PerceptionResult, frame: DepthFrame, where: str) -> None:
    """The contract of one result; an OK grasp lies in the AoI up to half a pixel footprint.

    ``perception.grasp.grasp_point`` moves the edge point outward by half a pixel footprint
    (the mean inward offset of the outermost sample), so a board edge on the AoI's face gives
    a grasp up to that far outside the box: the tolerance is half a footprint on the board.
    """
    assert isinstance(result, PerceptionResult), where
    assert isinstance(result.status, Status), where
    if result.status is not Status.OK:
        assert result.grasp is None, where
        return
    g, box = result.grasp, result.aoi
    assert g is not None and box is not None, where
    pos = np.asarray(g.position)
    assert np.all(np.isfinite(pos)), where
    center, half = np.asarray(box.center), np.asarray(box.half_size)
    rot = np.asarray(g.rotation)
    assert np.all(np.isfinite(rot)), where
    assert np.allclose(rot.T @ rot, np.eye(3), atol=1e-6), f"{where}: not orthonormal\n{rot}"
    assert math.isclose(float(np.linalg.det(rot)), 1.0, abs_tol=1e-6), where
    assert result.plane is not None, where
    normal = np.asarray(result.plane.normal)
    tol = 0.5 * _pixel_on_plane_m(frame, pos, normal) + 1e-6
    assert np.all(np.abs(pos - center) <= half + tol), f"{where}: grasp {pos} outside {box}"


def _stamp(rng: np.random.Generator, previous: float) -> float:
    r = rng.random()
    if r < 0.85:
        return previous + 1 / 30
    if r < 0.9:
        return previous  # repeated
    if r < 0.95:
        return previous - float(rng.uniform(0.0, 2.0))  # backwards
    if r < 0.97:
        return previous + float(rng.uniform(0.5, 10.0))  # a gap
    return float(rng.choice([math.nan, math.inf, -math.inf]))


def _fuzz(seed: int, frames: int, sizes: tuple[tuple[int, int], ...]) -> dict[Status, int]:
    rng = np.random.default_rng(seed)
    counts: dict[Status, int] = {}
    perceiver: Perceiver | None = None
    stamp = 0.0
    for i in range(frames):
        if i % SEQUENCE == 0:
            perceiver = Perceiver(_config(rng), rng=np.random.default_rng(seed + i))
            stamp = 0.0
        assert perceiver is not None
        width, height = sizes[int(rng.integers(len(sizes)))]
        stamp = _stamp(rng, stamp if math.isfinite(stamp) else 0.0)
        make = _scene if rng.random() < 0.55 else _junk
        with np.errstate(all="ignore"):  # the generator itself overflows on purpose
            frame, skeleton = make(rng, width, height, stamp)
        where = f"seed {seed}, frame {i} ({make.__name__}, {width}x{height})"
        # numpy warnings inside perception are not errors here, exceptions are.
        with np.errstate(all="ignore"):
            result = perceiver.update(frame, skeleton)
        _check(result, frame, where)
        counts[result.status] = counts.get(result.status, 0) + 1
    return counts


def test_fuzz_small_frames_never_raise_and_ok_results_are_sane() -> None:
    t0 = time.perf_counter()
    counts = _fuzz(20_250_707, FRAMES_SMALL, SMALL_SIZES)
    wall = time.perf_counter() - t0
    print(
        f"\n{FRAMES_SMALL} frames in {wall:.1f} s: " + str({s.name: n for s, n in counts.items()})
    )
    assert sum(counts.values()) == FRAMES_SMALL
    # The generator reaches every stage: the OK checks ran on many frames.
    assert counts.get(Status.OK, 0) >= 500, counts
    for status in (Status.NO_SKELETON, Status.DEGENERATE_SKELETON, Status.HAND_NOT_OFFERED):
        assert counts.get(status, 0) > 0, (status, counts)


def test_fuzz_full_size_frames() -> None:
    counts = _fuzz(7, FRAMES_LARGE, ((640, 480),))
    assert sum(counts.values()) == FRAMES_LARGE
    # boards up to 30 cm span the 20 cm AoI: those are NOT_A_BOARD by design
    assert counts.get(Status.OK, 0) >= 10, counts
    assert counts.get(Status.OK, 0) + counts.get(Status.NOT_A_BOARD, 0) >= 15, counts


def test_grasp_stays_in_the_aoi_at_grazing_view() -> None:
    """A level 10 x 28 cm board seen 89.2 deg from its normal, 2 mm depth noise (seed 9)."""
    rng = np.random.default_rng(9)
    elbow, hand = np.array([0.0, 0.9, 0.0]), np.array([0.0, 0.62, 0.0])
    center = hand + 0.07 * (hand - elbow) / np.linalg.norm(hand - elbow)
    normal, a, b = np.eye(3)[2], np.eye(3)[0], np.eye(3)[1]
    ang, az = np.deg2rad(rng.uniform(85, 89.8)), rng.uniform(0, 2 * np.pi)
    view = np.array([np.sin(ang) * np.cos(az), np.sin(ang) * np.sin(az), np.cos(ang)])
    eye = center + rng.uniform(0.3, 1.0) * view
    pose = _look_at(eye, center, rng)
    intr = CameraIntrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)
    cols, rows = np.meshgrid(np.arange(640), np.arange(480))
    rays = np.stack([(cols - 319.5) / 525, (rows - 239.5) / 525, np.ones(cols.shape)], -1)
    dirs = rays @ pose[:3, :3].T
    with np.errstate(all="ignore"):
        t = ((center - eye) @ normal) / (dirs @ normal)
        p = eye + t[..., None] * dirs - center
        hit = (t > 0) & (np.abs(p @ a) <= 0.05) & (np.abs(p @ b) <= 0.14)
    depth = np.where(hit, t, 0.0) + rng.normal(0, 0.002, hit.shape) * hit
    frame = DepthFrame(
        depth_m=depth.astype(np.float32), intrinsics=intr, world_from_camera=pose, stamp_s=0.0
    )
    config = PerceptionConfig(
        robot_reference=(0.0, 0.0, 0.0),
        board=BoardConfig(min_target_points=10),
        ransac=RansacConfig(min_inliers=10),
    )
    result = Perceiver(config).update(frame, Skeleton(elbow=elbow, hand=hand, stamp_s=0.0))
    assert result.ok and result.grasp is not None and result.aoi is not None
    excess = np.abs(result.grasp.position - result.aoi.center) - result.aoi.half_size
    assert np.max(excess) < 0.005, f"grasp {1000 * np.max(excess):.1f} mm outside the AoI"
