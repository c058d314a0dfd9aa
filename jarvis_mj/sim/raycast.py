"""Ray-cast depth of a pixel window: the numbers of one ``mujoco.mj_multiRay`` over every seen
geom, without casting again what cannot have changed.

``mj_multiRay`` tests every body's bounding sphere and every geom's angular box for every ray
(``engine_ray.c``), so a window of ~17,000 rays costs milliseconds even where it sees only the
floor and the bench. Two facts cut that without changing a single distance:

* **The static cell is cast once per camera pose.** Geoms on bodies welded to the world (the
  floor, the bench, the robot's base, a standing person's torso) do not move within an episode:
  their nearest hit along each pixel's ray is cached per pixel (cast with every moving geom
  put in a group the camera does not see for the duration) and cast again only when the camera
  moves.
* **A moving geom is cast only where it can be.** Each cycle, every moving geom's bounding box
  (``geom_aabb`` at its pose) is projected into the image; only the pixels inside one of those
  rectangles get a ray against the moving geoms (``flg_static=0``). Elsewhere no moving geom can
  be hit: the depth is the cached static one.

The nearest hit is the smaller of the two (both are exact distances along the same ray, as
``mj_multiRay`` computes them per geom), so the result equals one cast of everything.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from perception import CameraIntrinsics

__all__ = ["WindowCaster", "ray_directions"]

# A pixel rectangle is grown by this many pixels on each side (rounding of the projection).
_RECT_MARGIN_PX = 2
# Corners this close to the camera plane [m] (or behind it) make a box cover the whole window.
_NEAR_M = 1e-3
# Bounding boxes are grown by this much [m] before they are projected.
_BOX_MARGIN_M = 1e-3


def ray_directions(rays_optical: np.ndarray, world_from_optical: np.ndarray) -> np.ndarray:
    """World-frame directions (N, 3) of optical-frame rays (N, 3) under the camera rotation of
    ``world_from_optical`` (4, 4): element by element, so a pixel's direction is the same bits
    whichever set of pixels it is computed with (a matrix product's rounding depends on the
    shape of the batch)."""
    rot = world_from_optical[:3, :3]
    x, y, z = rays_optical[:, 0:1], rays_optical[:, 1:2], rays_optical[:, 2:3]
    return x * rot[:, 0] + y * rot[:, 1] + z * rot[:, 2]


class WindowCaster:
    """Nearest-hit distances along the rays of pixel windows of one camera.

    Args:
        model: the physics model.
        geomgroup: (6,) uint8, the geom groups the camera sees (``mjvOption.geomgroup``).
        rays_optical: (H, W, 3) optical-frame ray of every pixel centre, unit optical z.
        intrinsics: the camera's pinhole (to project bounding boxes into the image).
        far_m: the cast's cutoff [m].
        cache: cache the static cell and cull by bounding boxes (False: every ray against
            every geom, one ``mj_multiRay``; the same distances, for comparisons).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geomgroup: np.ndarray,
        rays_optical: np.ndarray,
        intrinsics: CameraIntrinsics,
        far_m: float,
        cache: bool = True,
    ) -> None:
        self.model = model
        self._geomgroup = np.asarray(geomgroup, dtype=np.uint8).copy()
        self._rays = rays_optical
        self._k = intrinsics
        self._far_m = float(far_m)
        group = np.clip(model.geom_group, 0, mujoco.mjNGROUP - 1)
        always = np.isin(
            model.geom_type, (mujoco.mjtGeom.mjGEOM_PLANE, mujoco.mjtGeom.mjGEOM_HFIELD)
        )
        seen = (self._geomgroup[group] != 0) | always
        static = model.body_weldid[model.geom_bodyid] == 0
        moving = seen & ~static
        unseen_groups = np.flatnonzero(self._geomgroup == 0)
        # The split needs a group the camera does not see, and no moving plane or height field
        # (those are cast whatever their group); otherwise every ray is cast against everything.
        self.split = cache and bool(unseen_groups.size) and not bool((always & ~static).any())
        self._moving = np.flatnonzero(moving)
        # The static pass hides the moving geoms in a group the camera does not see, for the
        # duration of the cast only (geom groups matter to ray casts and rendering, not to
        # the physics; a model copy would cost ~40 MB and ~25 ms an episode).
        self._hide_group = int(unseen_groups[0]) if unseen_groups.size else 0
        height, width = rays_optical.shape[:2]
        self._static = np.full((height, width), np.nan)
        self._static_key = b""
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        self._corners = signs.astype(float)

    def distances(
        self, data: mujoco.MjData, pose: np.ndarray, window: tuple[int, int, int, int]
    ) -> np.ndarray:
        """(row1 - row0, col1 - col0) float64 distance [m] along each pixel's ray (unit optical
        z: the z-depth) to the nearest seen geom, -1 where none is hit within the cutoff, for
        the camera at ``pose`` (world_from_optical, (4, 4)) and ``window`` (row0, row1, col0,
        col1; already checked)."""
        r0, r1, c0, c1 = window
        if not self.split:
            rows, cols = np.mgrid[r0:r1, c0:c1]
            return self._cast(self.model, data, pose, rows.ravel(), cols.ravel(), 1).reshape(
                r1 - r0, c1 - c0
            )
        key = pose.tobytes()
        if key != self._static_key:
            self._static.fill(np.nan)
            self._static_key = key
        static = self._static[r0:r1, c0:c1]
        todo = np.isnan(static)
        if todo.any():
            rows, cols = np.nonzero(todo)
            static[todo] = self._cast_static(data, pose, rows + r0, cols + c0)
        out = static.copy()
        mask = self._moving_mask(data, pose, window)
        if mask.any():
            rows, cols = np.nonzero(mask)
            moving = self._cast(self.model, data, pose, rows + r0, cols + c0, 0)
            near = out[mask]
            hit = (moving >= 0) & ((near < 0) | (moving < near))
            near[hit] = moving[hit]
            out[mask] = near
        return out

    def _cast_static(
        self, data: mujoco.MjData, pose: np.ndarray, rows: np.ndarray, cols: np.ndarray
    ) -> np.ndarray:
        """:meth:`_cast` against the static geoms alone: the moving ones in an unseen group
        while it runs, their groups restored after."""
        groups = self.model.geom_group
        saved = groups[self._moving].copy()
        groups[self._moving] = self._hide_group
        try:
            return self._cast(self.model, data, pose, rows, cols, 1)
        finally:
            groups[self._moving] = saved

    def _cast(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        pose: np.ndarray,
        rows: np.ndarray,
        cols: np.ndarray,
        flg_static: int,
    ) -> np.ndarray:
        """Nearest-hit distance (N,) of the rays of pixels (rows, cols), -1 for none."""
        n = int(rows.size)
        dist = np.empty(n)
        if n == 0:
            return dist
        dirs = ray_directions(self._rays[rows, cols], pose)
        geomid = np.empty(n, dtype=np.int32)
        mujoco.mj_multiRay(
            model,
            data,
            pose[:3, 3].copy(),
            np.ascontiguousarray(dirs).reshape(-1),
            self._geomgroup,
            flg_static,
            -1,
            geomid,
            dist,
            None,
            n,
            self._far_m,
        )
        dist[geomid < 0] = -1.0
        return dist

    def _moving_mask(
        self, data: mujoco.MjData, pose: np.ndarray, window: tuple[int, int, int, int]
    ) -> np.ndarray:
        """(h, w) bool: the window's pixels inside the image rectangle of a moving geom's
        bounding box (a convex box projects inside the rectangle of its corners' projections
        when all lie in front of the camera)."""
        r0, r1, c0, c1 = window
        mask = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        if self._moving.size == 0:
            return mask
        g = self._moving
        m, k = self.model, self._k
        aabb = m.geom_aabb[g]
        rot = data.geom_xmat[g].reshape(-1, 3, 3)
        local = aabb[:, None, :3] + self._corners[None] * (aabb[:, None, 3:] + _BOX_MARGIN_M)
        world = data.geom_xpos[g][:, None, :] + np.einsum("gij,gcj->gci", rot, local)
        cam = (world - pose[:3, 3]) @ pose[:3, :3]  # (G, 8, 3) in the optical frame
        z = cam[..., 2]
        behind = (z <= _NEAR_M).any(axis=1)
        if behind.any():
            mask[:] = True
            return mask
        u = k.fx * cam[..., 0] / z + k.cx
        v = k.fy * cam[..., 1] / z + k.cy
        for umin, umax, vmin, vmax in zip(
            u.min(axis=1), u.max(axis=1), v.min(axis=1), v.max(axis=1), strict=True
        ):
            ra = max(r0, math.floor(vmin) - _RECT_MARGIN_PX)
            rb = min(r1, math.ceil(vmax) + _RECT_MARGIN_PX + 1)
            ca = max(c0, math.floor(umin) - _RECT_MARGIN_PX)
            cb = min(c1, math.ceil(umax) + _RECT_MARGIN_PX + 1)
            if ra < rb and ca < cb:
                mask[ra - r0 : rb - r0, ca - c0 : cb - c0] = True
        return mask
