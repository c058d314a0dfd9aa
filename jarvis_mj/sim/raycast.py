"""Ray-cast depth of a pixel window: the numbers of one ``mujoco.mj_multiRay`` over every seen
geom, without casting again what cannot have changed.

``mj_multiRay`` tests every body's bounding sphere and every geom's angular box for every ray
(``engine_ray.c``), so a window of ~17,000 rays costs milliseconds even where it sees only the
floor and the bench. Three facts cut that without changing a single distance:

* **The static cell is cast once per camera pose.** Geoms on bodies welded to the world (the
  floor, the bench, the robot's base, a standing person's torso) do not move within an episode:
  their nearest hit along each pixel's ray is cached per pixel (cast with every moving geom
  put in a group the camera does not see for the duration) and cast again only when the camera
  moves.
* **A moving geom is cast only where it can be.** Each cycle, every moving geom's bounding box
  (``geom_aabb`` at its pose) is projected into the image; only the pixels inside one of those
  rectangles get a ray against the moving geoms (``flg_static=0``). Elsewhere no moving geom can
  be hit: the depth is the cached static one.

* **A moving geom is cast by compiled code** (:mod:`jarvis_mj.sim._raycast_kernels`):
  MuJoCo's own ray-geom tests, one call per geom over its rectangle, a mesh triangle by
  triangle over the pixels its projection covers (``mj_multiRay`` walks a mesh's bounding
  volumes once per ray: the 2F-85's 56,000-triangle base made it 85% of the cast).

The nearest hit is the smaller of the two (both are exact distances along the same ray, as
``mj_multiRay`` computes them per geom), so the result equals one cast of everything: bit for
bit on the 13 handover built-ins' approaches, and to 1e-9 m on every geom type in
``tests/jarvis_mj/test_raycast.py``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from jarvis_mj.sim import _raycast_kernels as _kernels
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
        compiled: with ``cache``, cast the moving geoms with MuJoCo's ray-geom tests compiled
            per rectangle (:mod:`jarvis_mj.sim._raycast_kernels`; the same distances to
            rounding); False: ``mj_multiRay`` at the pixels of their rectangles.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geomgroup: np.ndarray,
        rays_optical: np.ndarray,
        intrinsics: CameraIntrinsics,
        far_m: float,
        cache: bool = True,
        compiled: bool = True,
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
        # The compiled tests know the primitives and meshes; a moving geom of another type
        # (an SDF) leaves every moving geom to ``mj_multiRay``. So does a seen geom that does
        # not collide (contype = conaffinity = 0): ``mj_multiRay`` culls a body by the
        # bounding volume of its colliding geoms, and misses such a geom outside it.
        mv = self._moving  # fixed here: a geom put in a seen group later is not cast
        known = np.isin(model.geom_type[mv], _kernels.TYPES)
        visual = (model.geom_contype[mv] == 0) & (model.geom_conaffinity[mv] == 0)
        self.compiled = compiled and self.split and bool(known.all()) and not visual.any()
        # The compiled pass builds a pixel's ray from its column's x and its row's y: the rays
        # must be the pinhole's (unit optical z), as DepthCamera makes them.
        self._xn = np.ascontiguousarray(rays_optical[0, :, 0])
        self._yn = np.ascontiguousarray(rays_optical[:, 0, 1])
        pinhole = (
            np.array_equal(rays_optical[:, :, 0], np.broadcast_to(self._xn, rays_optical.shape[:2]))
            and np.array_equal(rays_optical[:, :, 1], np.broadcast_to(self._yn[:, None], rays_optical.shape[:2]))
            and bool((rays_optical[:, :, 2] == 1.0).all())
        )  # fmt: skip
        self.compiled = self.compiled and pinhole
        # mj_multiRay drops a geom whose bounding sphere lies beyond the cutoff (bodies with a
        # bounding volume)
        self._culled_by_cutoff = model.body_bvhadr[model.geom_bodyid] != -1
        # The compiled pass's meshes: each moving mesh's vertices and faces.
        self._meshes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        for g in self._moving:
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = int(model.geom_dataid[g])
                va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
                fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
                self._meshes[int(g)] = (
                    model.mesh_vert[va : va + vn],
                    model.mesh_face[fa : fa + fn],
                )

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
        if self.compiled:
            self._cast_moving_compiled(data, pose, window, out)
            return out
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

    def _moving_rects(
        self,
        data: mujoco.MjData,
        pose: np.ndarray,
        window: tuple[int, int, int, int],
        geoms: np.ndarray,
    ) -> list[tuple[int, int, int, int] | None]:
        """Per geom of ``geoms``: the window's rectangle (row0, row1, col0, col1) inside the
        image rectangle of its bounding box, None when it misses the window (a convex box
        projects inside the rectangle of its corners' projections when all lie in front of
        the camera; a box reaching behind the camera gets the whole window;
        :func:`~jarvis_mj.sim._raycast_kernels.box_rects`)."""
        if geoms.size == 0:
            return []
        k = self._k
        rects = np.empty((geoms.size, 4), dtype=np.int64)
        _kernels.box_rects(
            self.model.geom_aabb[geoms], data.geom_xpos[geoms], data.geom_xmat[geoms],
            np.ascontiguousarray(pose[:3, :3]), np.ascontiguousarray(pose[:3, 3]),
            k.fx, k.fy, k.cx, k.cy, _BOX_MARGIN_M, _NEAR_M, _RECT_MARGIN_PX, *window, rects,
        )  # fmt: skip
        return [None if r[0] < 0 else (r[0], r[1], r[2], r[3]) for r in rects.tolist()]

    def _moving_mask(
        self, data: mujoco.MjData, pose: np.ndarray, window: tuple[int, int, int, int]
    ) -> np.ndarray:
        """(h, w) bool: the window's pixels inside the image rectangle of a moving geom's
        bounding box."""
        r0, r1, c0, c1 = window
        mask = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        for rect in self._moving_rects(data, pose, window, self._moving):
            if rect is not None:
                ra, rb, ca, cb = rect
                mask[ra - r0 : rb - r0, ca - c0 : cb - c0] = True
        return mask

    def _visible(self, data: mujoco.MjData, pose: np.ndarray, geoms: np.ndarray) -> np.ndarray:
        """The geoms of ``geoms`` ``mj_multiRay`` does not skip: not transparent (the geom's
        or its material's alpha), in a group the camera sees now, and not beyond the cutoff
        (its bounding sphere)."""
        m = self.model
        mat = m.geom_matid[geoms]
        alpha = m.geom_rgba[geoms, 3].copy()
        own = mat >= 0
        if own.any():
            alpha[own] = m.mat_rgba[mat[own], 3]
        seen = self._geomgroup[np.clip(m.geom_group[geoms], 0, mujoco.mjNGROUP - 1)] != 0
        gap = data.geom_xpos[geoms] - pose[:3, 3]
        far = np.sqrt(np.einsum("ij,ij->i", gap, gap)) > self._far_m + m.geom_rbound[geoms]
        return geoms[(alpha != 0) & seen & ~(far & self._culled_by_cutoff[geoms])]

    def _cast_moving_compiled(
        self,
        data: mujoco.MjData,
        pose: np.ndarray,
        window: tuple[int, int, int, int],
        out: np.ndarray,
    ) -> None:
        """Lower ``out`` (the window's static distances) to the nearest moving geom's hit:
        each primitive cast over its rectangle, each mesh triangle by triangle
        (:mod:`jarvis_mj.sim._raycast_kernels`); a mesh reaching within ``_NEAR_M`` of the
        camera plane by ``mj_multiRay`` against it alone."""
        r0, r1, c0, c1 = window
        geoms = self._visible(data, pose, self._moving)
        if geoms.size == 0:
            return
        k = self._k
        rot = np.ascontiguousarray(pose[:3, :3])
        origin = np.ascontiguousarray(pose[:3, 3])
        types = self.model.geom_type
        for g, rect in zip(geoms, self._moving_rects(data, pose, window, geoms), strict=True):
            if rect is None:
                continue
            xpos, xmat = data.geom_xpos[g], data.geom_xmat[g]
            mesh = self._meshes.get(int(g))
            if mesh is None:
                ra, rb, ca, cb = rect
                _kernels.cast_primitive(
                    out, r0, c0, ra, rb, ca, cb, self._xn, self._yn, rot, origin,
                    int(types[g]), xpos, xmat, self.model.geom_size[g],
                )  # fmt: skip
                continue
            vert, face = mesh
            done = _kernels.cast_mesh(
                out, r0, c0, r1, c1, self._xn, self._yn, rot, origin,
                k.fx, k.fy, k.cx, k.cy, _NEAR_M, xpos, xmat, vert, face,
            )  # fmt: skip
            if not done:
                self._cast_one(data, pose, window, int(g), out)

    def _cast_one(
        self,
        data: mujoco.MjData,
        pose: np.ndarray,
        window: tuple[int, int, int, int],
        geom: int,
        out: np.ndarray,
    ) -> None:
        """Lower ``out`` to ``geom``'s hits over the window by ``mj_multiRay``, every other
        moving geom hidden for the duration (the static ones skipped by ``flg_static=0``)."""
        r0, r1, c0, c1 = window
        groups = self.model.geom_group
        saved = groups[self._moving].copy()
        groups[self._moving] = self._hide_group
        groups[geom] = saved[np.flatnonzero(self._moving == geom)[0]]
        try:
            rows, cols = np.mgrid[r0:r1, c0:c1]
            hit = self._cast(self.model, data, pose, rows.ravel(), cols.ravel(), 0)
        finally:
            groups[self._moving] = saved
        hit = hit.reshape(out.shape)
        nearer = (hit >= 0) & ((out < 0) | (hit < out))
        out[nearer] = hit[nearer]
