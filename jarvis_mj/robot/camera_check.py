"""The camera check: the robot's own arm, always in view, against where its model says it is.

The robot knows its geometry (:class:`jarvis_mj.robot.self_filter.RobotBody`, at the measured joint
state) and believes it knows where its camera is (the calibration). Each check:

1. samples the robot's seen surface (collision geometry) with outward normals;
2. projects it with the current camera estimate and picks the pixels around it (dilated by
   the largest error the check corrects, ``search_px``), a sparse grid;
3. reads the measured depth there (a full frame has it; a window sensor casts those rays too:
   :meth:`jarvis_mj.sim.sensors.DepthCamera.measure_pixels`);
4. aligns the measured points to the model's surface by trimmed point-to-plane ICP, a 6-DoF
   least squares about the camera's optical centre, the trimming distance shrinking each
   round (outliers: the bench, the person, the board);
5. judges the fit (enough inliers, small residual, a converged update) and returns the
   corrected world-from-camera pose.

:class:`CameraMonitor` runs the checks over an episode: until a check has passed it reports
``calibrated = False`` (the loop holds perception back, so the robot stays still rather than
grasp with a wrong calibration); a pass corrects the believed pose; later checks verify it.
Nothing here reads the true camera pose: scoring compares the corrected pose with it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.self_filter import RobotBody
from perception import Box, CameraIntrinsics
from perception.checks import Range, check_ranges

__all__ = [
    "CameraCheck",
    "CameraCheckConfig",
    "CameraCheckResult",
    "CameraMonitor",
    "RobotSurface",
    "pose_error",
]

EXCLUDE_MARGIN_M = 0.05  # the excluded box is grown by this [m] (the pose may be off)
NOISE_M = 0.003  # the depth noise the least squares weighs the prior against [m]
# Measures the depth at pixel (rows, cols) arrays: returns z-depth [m] (0 = no return).
DepthReader = Callable[[np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, kw_only=True)
class CameraCheckConfig:
    """Tunables of the camera check [m, px, s].

    Attributes:
        sample_spacing_m: spacing of the model's surface samples.
        cell_px: the pixel grid the check measures (one pixel per cell).
        search_px: the largest image shift the coarse search tries (64 px is about 7 deg at
            fy = 525 px).
        fine_search_px: how far around the model's projection (at the coarse pose) the ICP's
            pixels are measured.
        max_pixels: at most this many pixels measured per check (an even subset).
        trim_m: the ICP rounds' trimming distances, largest first.
        recheck_pixels, recheck_trim_m: the same for a verification of a calibrated camera
            (it starts close: fewer pixels, only the fine rounds).
        rounds_per_trim: ICP rounds at each trimming distance.
        translation_prior_m: the prior's standard deviation of the camera's translation
            error (a knock turns the camera on its mount more than it moves it); 0 = none.
        min_inliers: a check needs this many points within the last trimming distance.
        max_rms_m: ... and their point-to-plane RMS at most this.
        max_step_deg, max_step_m: ... and its last round's update at most this.
        recheck_s: a passed calibration is verified this often.
        recheck_tolerance_deg, recheck_tolerance_m: a verification within this of the
            calibration confirms it unchanged.
        retry_s: a failed check is retried this often.
    """

    sample_spacing_m: float = 0.004
    cell_px: int = 4
    search_px: int = 64
    fine_search_px: int = 12
    max_pixels: int = 1500
    trim_m: tuple[float, ...] = (0.06, 0.03, 0.015, 0.01)
    recheck_pixels: int = 600
    recheck_trim_m: tuple[float, ...] = (0.02, 0.01)
    rounds_per_trim: int = 3
    translation_prior_m: float = 0.003
    min_inliers: int = 150
    max_rms_m: float = 0.006
    max_step_deg: float = 0.15
    max_step_m: float = 0.003
    recheck_s: float = 3.0
    recheck_tolerance_deg: float = 0.6
    recheck_tolerance_m: float = 0.015
    retry_s: float = 0.2

    def __post_init__(self) -> None:
        check_ranges(
            self,
            {
                "sample_spacing_m": Range(0.001, 0.05),
                "cell_px": Range(1, 32, integer=True),
                "search_px": Range(0, 200, integer=True),
                "fine_search_px": Range(0, 100, integer=True),
                "max_pixels": Range(50, 100000, integer=True),
                "recheck_pixels": Range(50, 100000, integer=True),
                "rounds_per_trim": Range(1, 20, integer=True),
                "translation_prior_m": Range(0.0, 1.0),
                "min_inliers": Range(6, 100000, integer=True),
                "max_rms_m": Range(0.0, 0.1, lo_open=True),
                "max_step_deg": Range(0.0, 10.0, lo_open=True),
                "max_step_m": Range(0.0, 0.1, lo_open=True),
                "recheck_s": Range(0.0, 60.0, lo_open=True),
                "recheck_tolerance_deg": Range(0.0, 10.0),
                "recheck_tolerance_m": Range(0.0, 0.5),
                "retry_s": Range(0.0, 60.0, lo_open=True),
            },
            ConfigError,
            "camera_check",
        )
        for name in ("trim_m", "recheck_trim_m"):
            trims = tuple(float(v) for v in getattr(self, name))
            if not trims or any(not 0.001 <= v <= 1.0 for v in trims):
                raise ConfigError(
                    f"camera_check.{name} must be distances in [0.001, 1] m; got {trims}"
                )
            object.__setattr__(self, name, trims)


@dataclass(frozen=True)
class CameraCheckResult:
    """One check.

    Attributes:
        ok: the fit passed (enough inliers, small residual, converged).
        world_from_camera: (4, 4) the pose the fit ended at (trust it only when ``ok``; with
            enough inliers and a small residual it is a better start for the next check).
        correction_deg, correction_m: how far the corrected pose is from the starting one.
        rms_m: point-to-plane RMS of the inliers [m].
        inliers: points within the last trimming distance.
        pixels: pixels measured.
        why: what failed ("" when ok).
    """

    ok: bool
    world_from_camera: np.ndarray
    correction_deg: float
    correction_m: float
    rms_m: float
    inliers: int
    pixels: int
    why: str = ""


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Rotation angle [deg] and translation distance [m] between two (4, 4) poses."""
    r = a[:3, :3].T @ b[:3, :3]
    cos = max(-1.0, min(1.0, (float(np.trace(r)) - 1.0) / 2.0))
    return math.degrees(math.acos(cos)), float(np.linalg.norm(a[:3, 3] - b[:3, 3]))


class RobotSurface:
    """Samples of the robot's seen surface with outward normals, in each geom's frame, posed in
    world from :class:`RobotBody` (at its last ``pose``)."""

    def __init__(self, body: RobotBody, spacing_m: float = 0.004) -> None:
        self.body = body
        m = body.model
        pts, nrm, owner = [], [], []
        for i, g in enumerate(body.geoms):
            p, n = _cached_surface(m, int(g), spacing_m)
            pts.append(p)
            nrm.append(n)
            owner.append(np.full(len(p), i))
        self.local_points = np.vstack(pts)
        self.local_normals = np.vstack(nrm)
        self.owner = np.concatenate(owner)

    def world(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) points [m] and (N, 3) unit normals in world, at the body's last pose."""
        d, g = self.body.data, self.body.geoms
        rot = d.geom_xmat[g].reshape(-1, 3, 3)[self.owner]
        pos = d.geom_xpos[g][self.owner]
        p = np.einsum("nij,nj->ni", rot, self.local_points) + pos
        n = np.einsum("nij,nj->ni", rot, self.local_normals)
        return p, n


_SURFACE_CACHE: dict[tuple[object, ...], tuple[np.ndarray, np.ndarray]] = {}


def _cached_surface(m: mujoco.MjModel, g: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_geom_surface`, remembered per process by what it depends on (the geom's type
    and size, its mesh's vertices and faces, the spacing)."""
    mesh = int(m.geom_dataid[g]) if int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_MESH else -1
    key: tuple[object, ...] = (int(m.geom_type[g]), m.geom_size[g].tobytes(), float(step))
    if mesh >= 0:
        v0, nv = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
        f0, nf = int(m.mesh_faceadr[mesh]), int(m.mesh_facenum[mesh])
        key += (m.mesh_vert[v0 : v0 + nv].tobytes(), m.mesh_face[f0 : f0 + nf].tobytes())
    if key not in _SURFACE_CACHE:
        _SURFACE_CACHE[key] = _geom_surface(m, g, step)
    return _SURFACE_CACHE[key]


def _geom_surface(m: mujoco.MjModel, g: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Surface samples and outward normals of geom ``g`` in its own frame."""
    t = int(m.geom_type[g])
    s = m.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        return _mesh_surface(m, int(m.geom_dataid[g]), step)
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        pts, nrm = [], []
        for axis in range(3):
            a, b = [k for k in range(3) if k != axis]
            ua = np.arange(-s[a], s[a] + 1e-9, step)
            ub = np.arange(-s[b], s[b] + 1e-9, step)
            ga, gb = (x.ravel() for x in np.meshgrid(ua, ub))
            for sign in (-1.0, 1.0):
                p = np.zeros((ga.size, 3))
                p[:, a], p[:, b], p[:, axis] = ga, gb, sign * s[axis]
                n = np.zeros_like(p)
                n[:, axis] = sign
                pts.append(p)
                nrm.append(n)
        return np.vstack(pts), np.vstack(nrm)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return _sphere_cap(s[0], step, 0.0, full=True)
    # capsule / cylinder: the side, then hemispheres (capsule) or discs (cylinder)
    r, h = float(s[0]), float(s[1])
    na = max(8, math.ceil(2 * math.pi * r / step))
    ang = np.arange(na) * 2 * math.pi / na
    zs = np.arange(-h, h + 1e-9, step)
    ga, gz = (x.ravel() for x in np.meshgrid(ang, zs))
    side_n = np.column_stack([np.cos(ga), np.sin(ga), np.zeros_like(ga)])
    side_p = np.column_stack([r * np.cos(ga), r * np.sin(ga), gz])
    pts, nrm = [side_p], [side_n]
    for sign in (-1.0, 1.0):
        if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            p, n = _sphere_cap(r, step, sign * h, full=False, up=sign)
        else:
            u = np.arange(-r, r + 1e-9, step)
            gx, gy = (x.ravel() for x in np.meshgrid(u, u))
            keep = gx**2 + gy**2 <= r * r
            p = np.column_stack([gx[keep], gy[keep], np.full(keep.sum(), sign * h)])
            n = np.zeros_like(p)
            n[:, 2] = sign
        pts.append(p)
        nrm.append(n)
    return np.vstack(pts), np.vstack(nrm)


def _sphere_cap(
    r: float, step: float, z0: float, full: bool, up: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """A sphere (``full``) or the hemisphere toward ``up`` (+1/-1 along z), centred at z0."""
    n_pts = max(16, math.ceil((4 if full else 2) * math.pi * r * r / (step * step)))
    i = np.arange(n_pts) + 0.5
    # Fibonacci lattice: even samples on the sphere, or on the hemisphere (z in [0, 1]).
    z = 1 - 2 * i / n_pts if full else i / n_pts
    phi = i * math.pi * (3 - math.sqrt(5))
    rho = np.sqrt(np.maximum(0.0, 1 - z * z))
    n = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), up * z if not full else z])
    return r * n + np.array([0.0, 0.0, z0]), n


def _mesh_surface(m: mujoco.MjModel, mesh: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Evenly spread samples (one per ``step`` squared of area, stratified along the faces'
    cumulative area; deterministic) and face normals of a mesh."""
    v0, nv = int(m.mesh_vertadr[mesh]), int(m.mesh_vertnum[mesh])
    f0, nf = int(m.mesh_faceadr[mesh]), int(m.mesh_facenum[mesh])
    verts = m.mesh_vert[v0 : v0 + nv].astype(float)
    faces = m.mesh_face[f0 : f0 + nf]
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(cross, axis=1)
    keep = area > 1e-12
    a, b, c, cross, area = a[keep], b[keep], c[keep], cross[keep], area[keep]
    normal = cross / (2 * area[:, None])
    total = float(area.sum())
    n = max(16, math.ceil(total / (step * step)))
    k = np.arange(n)
    face = np.minimum(np.searchsorted(np.cumsum(area), (k + 0.5) * total / n), len(area) - 1)
    # Low-discrepancy barycentric coordinates (R2 sequence), folded into the triangle.
    u = (0.5 + k * 0.7548776662466927) % 1.0
    w = (0.5 + k * 0.5698402909980532) % 1.0
    fold = u + w > 1.0
    u, w = np.where(fold, 1 - u, u), np.where(fold, 1 - w, w)
    p = a[face] + u[:, None] * (b[face] - a[face]) + w[:, None] * (c[face] - a[face])
    return p, normal[face]


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3) + _skew(w)
    k = _skew(w / theta)
    return np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * (k @ k)


class CameraCheck:
    """One check of the camera's extrinsics against the robot's own body (module docstring).

    Args:
        body: the robot's own model (posed by :meth:`run` at the measured joints).
        intrinsics: the camera's intrinsics.
        config: tunables.
    """

    def __init__(
        self,
        body: RobotBody,
        intrinsics: CameraIntrinsics,
        config: CameraCheckConfig | None = None,
    ) -> None:
        self.config = cfg = config or CameraCheckConfig()
        if not isinstance(body, RobotBody):
            raise ConfigError(f"body must be a RobotBody; got {type(body).__name__}")
        if not isinstance(intrinsics, CameraIntrinsics):
            raise ConfigError(
                f"intrinsics must be a CameraIntrinsics; got {type(intrinsics).__name__}"
            )
        self.body, self.k = body, intrinsics
        self.surface = RobotSurface(body, cfg.sample_spacing_m)
        self.rays_cast = 0  # pixels measured by the last run

    # -- the model's view ------------------------------------------------------------------
    def _facing(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The model's samples facing the camera at ``pose``: world points, normals, and their
        (u, v, z) in the image."""
        k = self.k
        p, n = self.surface.world()
        cam = pose[:3, 3]
        facing = np.einsum("ij,ij->i", n, cam - p) > 0
        p, n = p[facing], n[facing]
        pc = (p - cam) @ pose[:3, :3]
        front = pc[:, 2] > 0.05
        p, n, pc = p[front], n[front], pc[front]
        uvz = np.column_stack(
            [k.fx * pc[:, 0] / pc[:, 2] + k.cx, k.fy * pc[:, 1] / pc[:, 2] + k.cy, pc[:, 2]]
        )
        return p, n, uvz

    def _grid(self, uvz: np.ndarray, cell: int) -> np.ndarray:
        """Coarse z-buffer (cells of ``cell`` px) of projected samples: nearest z, 0 = none."""
        k = self.k
        gh, gw = (k.height + cell - 1) // cell, (k.width + cell - 1) // cell
        gi = np.floor(uvz[:, 1] / cell).astype(int)
        gj = np.floor(uvz[:, 0] / cell).astype(int)
        inside = (gi >= 0) & (gi < gh) & (gj >= 0) & (gj < gw)
        zbuf = np.full(gh * gw, np.inf)
        np.minimum.at(zbuf, gi[inside] * gw + gj[inside], uvz[inside, 2])
        zbuf[~np.isfinite(zbuf)] = 0.0
        return zbuf.reshape(gh, gw)

    def _cells_to_pixels(self, cells: np.ndarray, cell: int) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = np.nonzero(cells)
        k = self.k
        return (
            np.minimum(rows * cell + cell // 2, k.height - 1),
            np.minimum(cols * cell + cell // 2, k.width - 1),
        )

    # -- the check ---------------------------------------------------------------------------
    def coarse(self, pose: np.ndarray, read: DepthReader) -> tuple[np.ndarray, int]:
        """The camera rotation that best explains where the robot appears in the image: the
        image shift (searched within ``search_px`` on a grid of ``2 cell_px`` cells) that makes
        the most model cells agree with the measured depth, turned into a rotation about the
        optical centre. Returns the rotated pose and the pixels measured."""
        cfg, k = self.config, self.k
        cell = 2 * cfg.cell_px
        _, _, uvz = self._facing(pose)
        pred = self._grid(uvz, cell)
        r = math.ceil(cfg.search_px / cell)
        if not pred.any() or r == 0:
            return pose, 0
        region = _dilate(pred > 0, r)
        rows, cols = self._cells_to_pixels(region, cell)
        meas = np.zeros_like(pred)
        meas[rows // cell, cols // cell] = read(rows, cols)
        pi, pj = np.nonzero(pred)
        pz = pred[pi, pj]
        gh, gw = pred.shape
        best, best_shift = -1, (0, 0)
        tol = 0.05
        for di in range(-r, r + 1):
            qi = pi + di
            ok_i = (qi >= 0) & (qi < gh)
            for dj in range(-r, r + 1):
                qj = pj + dj
                ok = ok_i & (qj >= 0) & (qj < gw)
                score = int(np.count_nonzero(np.abs(meas[qi[ok], qj[ok]] - pz[ok]) < tol))
                # Ties go to the smaller shift (the search order is not symmetric).
                if score > best or (
                    score == best and di * di + dj * dj < best_shift[0] ** 2 + best_shift[1] ** 2
                ):
                    best, best_shift = score, (di, dj)
        if best_shift == (0, 0):
            return pose, int(rows.size)
        # Measured at pixel (u + du, v + dv) what the model predicts at (u, v): the ray through
        # the shifted pixel is, in the true camera, the ray the estimate puts through (u, v).
        u0, v0 = float(np.mean(uvz[:, 0])), float(np.mean(uvz[:, 1]))
        du, dv = best_shift[1] * cell, best_shift[0] * cell
        d_pred = np.array([(u0 - k.cx) / k.fx, (v0 - k.cy) / k.fy, 1.0])
        d_meas = np.array([(u0 + du - k.cx) / k.fx, (v0 + dv - k.cy) / k.fy, 1.0])
        rc = _rotation_between(d_meas, d_pred)
        out = pose.copy()
        out[:3, :3] = pose[:3, :3] @ rc
        return out, int(rows.size)

    def run(
        self,
        q_measured: np.ndarray,
        world_from_camera: np.ndarray,
        read: DepthReader,
        calibrated_position: np.ndarray | None = None,
        coarse: bool = True,
        recheck: bool = False,
        exclude: Box | None = None,
    ) -> CameraCheckResult:
        """Check (and correct) ``world_from_camera`` (4, 4): the robot's pixels are measured
        with ``read`` (rows, cols) -> z-depth [m]. ``coarse`` runs the image-shift search
        first (a large error); the translation prior (``translation_prior_m``) is centred on
        ``calibrated_position`` (3,) [m] (default: the position of ``world_from_camera``).
        ``recheck`` verifies a calibrated pose: ``recheck_pixels`` and ``recheck_trim_m``.
        Measured points inside ``exclude`` (the AoI: the person's hand, the board and the
        fingers at it) are left out."""
        cfg, k = self.config, self.k
        start = np.array(world_from_camera, dtype=float)
        self.body.pose(q_measured)
        pose, npix = self.coarse(start, read) if coarse else (start, 0)
        # Fine: the cells (cell_px) around the model's projection at the coarse pose.
        _, _, uvz = self._facing(pose)
        pred = self._grid(uvz, cfg.cell_px)
        region = _dilate(pred > 0, max(1, math.ceil(cfg.fine_search_px / cfg.cell_px)))
        rows, cols = self._cells_to_pixels(region, cfg.cell_px)
        budget = cfg.recheck_pixels if recheck else cfg.max_pixels
        if rows.size > budget:
            pick = np.linspace(0, rows.size - 1, budget).round().astype(int)
            rows, cols = rows[pick], cols[pick]
        npix += int(rows.size)
        self.rays_cast = npix
        if rows.size == 0:
            return CameraCheckResult(False, start, 0.0, 0.0, math.nan, 0, 0, "robot not in view")
        z = np.asarray(read(rows, cols), dtype=float)
        ok = (z > 0) & np.isfinite(z)
        pc = np.column_stack(
            [(cols[ok] - k.cx) / k.fx * z[ok], (rows[ok] - k.cy) / k.fy * z[ok], z[ok]]
        )
        if exclude is not None and pc.shape[0]:
            pw0 = pc @ pose[:3, :3].T + pose[:3, 3]
            margin = exclude.half_size + EXCLUDE_MARGIN_M
            pc = pc[np.any(np.abs(pw0 - exclude.center) > margin, axis=1)]
        if pc.shape[0] < cfg.min_inliers:
            return CameraCheckResult(False, start, 0.0, 0.0, math.nan, 0, npix, "too few returns")
        # The model's surface that can face the camera near this pose (a margin of normals).
        model_p, model_n = self.surface.world()
        cam0 = pose[:3, 3]
        near = np.einsum("ij,ij->i", model_n, cam0 - model_p) > -0.3 * np.linalg.norm(
            cam0 - model_p, axis=1
        )
        model_p, model_n = model_p[near], model_n[near]
        tree = cKDTree(model_p)
        anchor = start[:3, 3] if calibrated_position is None else calibrated_position
        prior = 0.0 if cfg.translation_prior_m <= 0 else 1.0 / cfg.translation_prior_m**2
        rms, inl, step_deg, step_m = math.nan, 0, math.inf, math.inf
        trims = cfg.recheck_trim_m if recheck else cfg.trim_m
        for trim in trims:
            for _ in range(cfg.rounds_per_trim):
                cam = pose[:3, 3]
                pw = pc @ pose[:3, :3].T + cam
                dist, idx = tree.query(pw, distance_upper_bound=trim)
                sel = np.isfinite(dist)
                inl = int(sel.sum())
                if inl < 6:
                    break
                p, q, n = pw[sel], model_p[idx[sel]], model_n[idx[sel]]
                r = np.einsum("ij,ij->i", n, p - q)
                # r(w, t) ~ r + ((p - cam) x n) . w + n . t: rotate about the optical centre,
                # then shift it.
                jac = np.hstack([np.cross(p - cam, n), n])
                a = jac.T @ jac / NOISE_M**2
                b = -jac.T @ r / NOISE_M**2
                if prior:
                    # MAP with a prior on the camera's translation from the calibrated one.
                    a[3:, 3:] += prior * np.eye(3)
                    b[3:] -= prior * (cam - anchor)
                x = np.linalg.solve(a + 1e-9 * np.eye(6), b)
                w, t = x[:3], x[3:]
                new = np.eye(4)
                new[:3, :3] = _rotvec_matrix(w) @ pose[:3, :3]
                new[:3, 3] = cam + t
                step_deg, step_m = math.degrees(float(np.linalg.norm(w))), float(np.linalg.norm(t))
                pose = new
        pw = pc @ pose[:3, :3].T + pose[:3, 3]
        dist, idx = tree.query(pw, distance_upper_bound=trims[-1])
        sel = np.isfinite(dist)
        inl = int(sel.sum())
        if inl:
            r = np.einsum("ij,ij->i", model_n[idx[sel]], pw[sel] - model_p[idx[sel]])
            rms = float(math.sqrt(np.mean(r * r)))
        corr_deg, corr_m = pose_error(start, pose)
        why = ""
        if inl < cfg.min_inliers:
            why = f"{inl} robot points fit (< {cfg.min_inliers})"
        elif not rms <= cfg.max_rms_m:
            why = f"residual {rms * 1e3:.1f} mm (> {cfg.max_rms_m * 1e3:.1f} mm)"
        elif step_deg > cfg.max_step_deg or step_m > cfg.max_step_m:
            why = f"not converged (last step {step_deg:.3f} deg, {step_m * 1e3:.2f} mm)"
        return CameraCheckResult(not why, pose, corr_deg, corr_m, rms, inl, npix, why)


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``a`` to direction ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-12:
        return np.eye(3)
    angle = math.atan2(s, float(a @ b))
    return _rotvec_matrix(axis / s * angle)


def _dilate(occ: np.ndarray, r: int) -> np.ndarray:
    h, w = occ.shape
    c = np.cumsum(np.pad(occ, ((0, 0), (r + 1, r)), constant_values=False), axis=1, dtype=int)
    rows = (c[:, 2 * r + 1 :] - c[:, :w]) > 0
    c = np.cumsum(np.pad(rows, ((r + 1, r), (0, 0)), constant_values=False), axis=0, dtype=int)
    return (c[2 * r + 1 :, :] - c[:h, :]) > 0


class CameraMonitor:
    """Camera checks over an episode: correct the believed pose, verify it, and say whether
    perception may be trusted (:attr:`calibrated`).

    The first check searches coarsely (a knocked camera); a check whose fit is good (enough
    inliers, small residual) is kept as the estimate even if it had not quite converged, so
    the next one (``retry_s`` later) refines it; a converged one makes the camera
    ``calibrated``, verified every ``recheck_s``. A calibrated camera whose check no longer
    fits at all (the camera moved again) is uncalibrated: the loop holds still again.

    Attributes:
        correction: (4, 4) corrected = correction @ believed (world frame).
        calibrated: the last check passed (or a verification did not fail outright).
        last: the last check's result.
        checks, failures: how many checks ran, and how many did not pass.
        check_ms: wall time of each check [ms].
        rays: pixels measured by each check.
    """

    def __init__(self, check: CameraCheck) -> None:
        self.check = check
        self.correction = np.eye(4)
        self.calibrated = False
        self.last: CameraCheckResult | None = None
        self.checks = 0
        self.failures = 0
        self.check_ms: list[float] = []
        self.rays: list[int] = []
        self._next_t = -math.inf
        self._estimated = False

    def corrected(self, believed: np.ndarray) -> np.ndarray:
        """The pose the robot uses: the believed calibration with the correction applied."""
        return self.correction @ believed

    def due(self, t: float) -> bool:
        """Whether a check is due at time ``t`` [s]."""
        return t >= self._next_t

    def update(
        self,
        t: float,
        q_measured: np.ndarray,
        believed: np.ndarray,
        read: DepthReader,
        exclude: Box | None = None,
    ) -> str | None:
        """Run a check at time ``t`` [s] on the robot at ``q_measured`` (7,), the believed
        calibration ``believed`` (4, 4) and the depth ``read``er, leaving out the points in
        ``exclude``; returns an event text when the state changes.

        A verification of a calibrated camera that agrees with it within
        ``recheck_tolerance_deg`` / ``recheck_tolerance_m`` leaves the correction as it is
        (the checks near the person see fewer of the robot's points: they verify, they do not
        re-estimate); one that fits elsewhere moves it (the camera moved again)."""
        cfg = self.check.config
        t0 = time.perf_counter()
        res = self.check.run(
            q_measured,
            self.corrected(believed),
            read,
            calibrated_position=believed[:3, 3],
            coarse=not self._estimated,
            recheck=self.calibrated,
            exclude=exclude,
        )
        self.check_ms.append((time.perf_counter() - t0) * 1e3)
        self.rays.append(res.pixels)
        self.checks += 1
        self.last = res
        was = self.calibrated
        fits = res.inliers >= cfg.min_inliers and res.rms_m <= cfg.max_rms_m
        if (
            was
            and fits
            and res.correction_deg <= cfg.recheck_tolerance_deg
            and res.correction_m <= cfg.recheck_tolerance_m
        ):
            self._next_t = t + cfg.recheck_s
            return None  # verified: the calibration stands
        if fits:
            self.correction = res.world_from_camera @ np.linalg.inv(believed)
            self._estimated = True
        if res.ok:
            self.calibrated = True
            self._next_t = t + cfg.recheck_s
            if not was:
                total_deg, total_m = pose_error(believed, self.corrected(believed))
                return (
                    f"camera check: calibrated, corrected by {total_deg:.2f} deg, "
                    f"{total_m * 1e3:.1f} mm (residual {res.rms_m * 1e3:.1f} mm, "
                    f"{res.inliers} robot points)"
                )
            return None
        self.failures += 1
        self._next_t = t + cfg.retry_s
        if was and fits:
            return None  # a verification that fits but has not settled: the estimate moved on
        self.calibrated = False
        if not fits:
            self._estimated = False  # search coarsely again
        if was or self.failures == 1:
            return f"camera check failed: {res.why}; holding still"
        return None
