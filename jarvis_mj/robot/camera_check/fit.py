"""The camera check's pose fit (:class:`CameraCheck`): the robot's own arm, always in view,
against where its model says it is.

Each check projects the robot's seen surface (:class:`~.surfaces.RobotSurface`) with the current
camera estimate, searches the image shift that best explains where the arm appears (a large
error, :meth:`CameraCheck.coarse`), then aligns the measured points around the arm to the
model's surface by trimmed point-to-plane ICP about the camera's optical centre
(:meth:`CameraCheck.run`) and judges the fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from jarvis_mj.errors import ConfigError
from jarvis_mj.robot.camera_check.config import CameraCheckConfig
from jarvis_mj.robot.camera_check.surfaces import RobotSurface
from jarvis_mj.robot.self_filter import RobotBody
from perception import Box, CameraIntrinsics

__all__ = ["CameraCheck", "CameraCheckResult", "DepthReader", "pose_error"]

TRIM_MEDIANS = 4.0  # an ICP round's correspondences lie within this many median distances
AGREE_M = 0.03  # a measured depth this close to the model's agrees with it [m]
EXCLUDE_MARGIN_M = 0.05  # the excluded box is grown by this [m] (the pose may be off)
NOISE_M = 0.003  # the depth noise the least squares weighs the prior against [m]
# Measures the depth at pixel (rows, cols) arrays: returns z-depth [m] (0 = no return).
DepthReader = Callable[[np.ndarray, np.ndarray], np.ndarray]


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
        in_view: the robot's model, at the starting pose, shows at least ``min_inliers``
            cells outside the excluded box (:meth:`CameraCheck.visible_cells`); False: the
            check measured nothing, for it could not tell a good calibration from a bad one.
        visible: those cells' count (:meth:`CameraCheck.visible_cells`).
        agreement: of the measured pixels where the model, at the pose the fit ended at,
            shows the robot, the share whose depth agrees with it (:meth:`CameraCheck.agreement`).
    """

    ok: bool
    world_from_camera: np.ndarray
    correction_deg: float
    correction_m: float
    rms_m: float
    inliers: int
    pixels: int
    why: str = ""
    in_view: bool = True
    visible: int = 0
    agreement: float = math.nan


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Rotation angle [deg] and translation distance [m] between two (4, 4) poses."""
    r = a[:3, :3].T @ b[:3, :3]
    cos = max(-1.0, min(1.0, (float(np.trace(r)) - 1.0) / 2.0))
    return math.degrees(math.acos(cos)), float(np.linalg.norm(a[:3, 3] - b[:3, 3]))


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _rotvec_matrix(w: np.ndarray) -> np.ndarray:
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3) + _skew(w)
    k = _skew(w / theta)
    return np.eye(3) + math.sin(theta) * k + (1 - math.cos(theta)) * (k @ k)


class CameraCheck:
    """One check of the camera's extrinsics against the robot's own body (the steps:
    :mod:`jarvis_mj.robot.camera_check`).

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
    def _facing(self, pose: np.ndarray, surface: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """(M, 3) the (u, v, z) in the image of the model's samples facing the camera at
        ``pose``; ``surface``: the samples' world points and normals (:meth:`RobotSurface.world`,
        posed once a check)."""
        k = self.k
        p, n = surface
        cam = pose[:3, 3]
        facing = np.einsum("ij,ij->i", n, cam - p) > 0
        pc = (p[facing] - cam) @ pose[:3, :3]
        pc = pc[pc[:, 2] > 0.05]
        return np.column_stack(
            [k.fx * pc[:, 0] / pc[:, 2] + k.cx, k.fy * pc[:, 1] / pc[:, 2] + k.cy, pc[:, 2]]
        )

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

    def visible_cells(
        self,
        pose: np.ndarray,
        surface: tuple[np.ndarray, np.ndarray],
        exclude: Box | None = None,
    ) -> int:
        """How many cells (``cell_px``) of the image the model's samples facing the camera at
        ``pose`` fall in, leaving out the samples within ``EXCLUDE_MARGIN_M`` of ``exclude``:
        the most robot points a check of this pose can measure, about."""
        p, n = surface
        if exclude is not None:
            margin = exclude.half_size + EXCLUDE_MARGIN_M
            out = np.any(np.abs(p - exclude.center) > margin, axis=1)
            p, n = p[out], n[out]
        uvz = self._facing(pose, (p, n))
        return int(np.count_nonzero(self._grid(uvz, self.config.cell_px)))

    def agreement(
        self,
        pose: np.ndarray,
        surface: tuple[np.ndarray, np.ndarray],
        rows: np.ndarray,
        cols: np.ndarray,
        z: np.ndarray,
    ) -> float:
        """Of the measured pixels (``rows``, ``cols``) (P,) with z-depths ``z`` [m] that fall in
        a cell (``cell_px``) where the model's samples facing the camera at ``pose`` show the
        robot, the share whose depth lies within ``AGREE_M`` of the model's there: a fit that
        explains the robot explains most of its pixels (the rest are hidden by what is in
        front of it, or lie on its silhouette's edge). NaN: no such pixel."""
        cell = self.config.cell_px
        pred = self._grid(self._facing(pose, surface), cell)
        zp = pred[rows // cell, cols // cell]
        shown = zp > 0
        n = int(np.count_nonzero(shown))
        if n == 0:
            return math.nan
        return float(np.count_nonzero(np.abs(z[shown] - zp[shown]) < AGREE_M)) / n

    def _cells_to_pixels(self, cells: np.ndarray, cell: int) -> tuple[np.ndarray, np.ndarray]:
        rows, cols = np.nonzero(cells)
        k = self.k
        return (
            np.minimum(rows * cell + cell // 2, k.height - 1),
            np.minimum(cols * cell + cell // 2, k.width - 1),
        )

    # -- the check ---------------------------------------------------------------------------
    def coarse(
        self,
        pose: np.ndarray,
        read: DepthReader,
        surface: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, int]:
        """The camera rotation that best explains where the robot appears in the image: the
        image shift (searched within ``search_px`` on a grid of ``2 cell_px`` cells) that makes
        the most model cells agree with the measured depth, turned into a rotation about the
        optical centre. Returns the rotated pose and the pixels measured. ``surface``: the
        model's samples in world at the body's pose (default: posed now)."""
        cfg, k = self.config, self.k
        cell = 2 * cfg.cell_px
        uvz = self._facing(pose, self.surface.world() if surface is None else surface)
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
        scores = _shift_scores(meas, pi, pj, pz, r, tol=0.05)
        best, best_shift = -1, (0, 0)
        k_shift = 0
        for di in range(-r, r + 1):
            for dj in range(-r, r + 1):
                score = scores[k_shift]
                k_shift += 1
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
        surface = self.surface.world()  # the model's samples in world, at q_measured
        visible = self.visible_cells(start, surface, exclude)
        if visible < cfg.min_inliers:
            # Not even a perfect calibration would show enough of the robot: no evidence.
            self.rays_cast = 0
            return CameraCheckResult(
                False, start, 0.0, 0.0, math.nan, 0, 0, "robot not in view", False, visible
            )
        pose, npix = self.coarse(start, read, surface) if coarse else (start, 0)
        # Fine: the cells (cell_px) around the model's projection at the coarse pose.
        uvz = self._facing(pose, surface)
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
            return CameraCheckResult(
                False, start, 0.0, 0.0, math.nan, 0, 0, "robot not in view", True, visible
            )
        z = np.asarray(read(rows, cols), dtype=float)
        ok = (z > 0) & np.isfinite(z)
        pc = np.column_stack(
            [(cols[ok] - k.cx) / k.fx * z[ok], (rows[ok] - k.cy) / k.fy * z[ok], z[ok]]
        )
        keep = np.ones(pc.shape[0], dtype=bool)
        if exclude is not None and pc.shape[0]:
            pw0 = pc @ pose[:3, :3].T + pose[:3, 3]
            margin = exclude.half_size + EXCLUDE_MARGIN_M
            keep = np.any(np.abs(pw0 - exclude.center) > margin, axis=1)
            pc = pc[keep]
        if pc.shape[0] < cfg.min_inliers:
            return CameraCheckResult(
                False, start, 0.0, 0.0, math.nan, 0, npix, "too few returns", True, visible
            )
        # The model's surface that can face the camera near this pose (a margin of normals).
        model_p, model_n = surface
        cam0 = pose[:3, 3]
        to_cam = cam0 - model_p
        near = np.einsum("ij,ij->i", model_n, to_cam) > -0.3 * np.linalg.norm(to_cam, axis=1)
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
                if sel.any():
                    # No farther than TRIM_MEDIANS median distances (a pose already close
                    # leaves out what lies centimetres off the arm, the bench under the
                    # gripper), nor nearer than the last trimming distance.
                    cut = max(trims[-1], TRIM_MEDIANS * float(np.median(dist[sel])))
                    if cut < trim:
                        sel &= dist < cut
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
        agree = self.agreement(pose, surface, rows[ok][keep], cols[ok][keep], z[ok][keep])
        if not why and not agree >= cfg.min_agreement:
            why = f"{agree:.0%} of the robot's pixels agree (< {cfg.min_agreement:.0%})"
        elif not why and (step_deg > cfg.max_step_deg or step_m > cfg.max_step_m):
            why = f"not converged (last step {step_deg:.3f} deg, {step_m * 1e3:.2f} mm)"
        return CameraCheckResult(
            not why, pose, corr_deg, corr_m, rms, inl, npix, why, True, visible, agree
        )


def _shift_scores(
    meas: np.ndarray, pi: np.ndarray, pj: np.ndarray, pz: np.ndarray, r: int, tol: float
) -> list[int]:
    """For each image shift (di, dj) in [-r, r]^2 (di outer, dj inner): how many predicted
    cells (``pi``, ``pj``) (P,) at depth ``pz`` [m] land, shifted, inside the grid ``meas``
    (gh, gw) on a measured depth within ``tol`` [m] of theirs."""
    gh, gw = meas.shape
    shifts = np.arange(-r, r + 1)
    qi = pi[None, :] + shifts[:, None]  # (2r + 1, P)
    qj = pj[None, :] + shifts[:, None]
    ok_i, ok_j = (qi >= 0) & (qi < gh), (qj >= 0) & (qj < gw)
    # (di, dj, P): the measured depth each predicted cell lands on (clipped where outside).
    got = meas[np.clip(qi, 0, gh - 1)[:, None, :], np.clip(qj, 0, gw - 1)[None, :, :]]
    hit = (np.abs(got - pz) < tol) & ok_i[:, None, :] & ok_j[None, :, :]
    return [int(c) for c in np.count_nonzero(hit, axis=2).ravel()]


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
