"""The robot's seen surface for the camera check: samples with outward normals of its
collision geoms (boxes, spheres, capsules, cylinders and meshes), in each geom's frame,
remembered per process, and posed in world from :class:`~jarvis_mj.robot.self_filter.RobotBody`.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from jarvis_mj.robot.self_filter import RobotBody

__all__ = ["RobotSurface"]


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
