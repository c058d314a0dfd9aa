"""Compiled ray casts of the moving geoms of a pinhole camera's pixel rectangle: MuJoCo's own
ray-geom intersections (``engine_ray.c``: ``ray_map``, ``ray_quad``, ``ray_sphere``,
``ray_capsule``, ``ray_ellipsoid``, ``ray_cylinder``, ``ray_box``, ``ray_triangle``),
written again for numba so that a whole rectangle of rays is tested against one geom in one
call, and a mesh's triangles are visited once a frame rather than once a ray.

``mj_multiRay`` tests each ray against each geom whose angular bounding box holds it; a mesh
then costs a walk of its bounding-volume tree per ray (the 2F-85's collision meshes have
56,000 triangles in its base and mount: ~2 µs a ray, 85% of a window's cast once the gripper
is in it). All rays of a camera share one origin, so a triangle reaches exactly the pixels
inside its projection: :func:`cast_mesh` projects each triangle and runs MuJoCo's
``ray_triangle`` on the pixel centres inside its projection's bounding box only.

The arithmetic is MuJoCo's, in its order, on the same inputs (the world-frame ray direction of
:func:`jarvis_mj.sim.raycast.ray_directions`, ``geom_xpos``, ``geom_xmat``, ``geom_size``,
``mesh_vert``), so a distance agrees with ``mj_multiRay``'s to rounding (the compilers may
contract a multiply-add differently); ``tests/jarvis_mj/test_raycast.py`` holds them to
1e-9 m and the same hit or miss at every pixel of an approach.

Every kernel writes into ``out`` ((h, w) float64, the rectangle's nearest hit so far, -1 for
none) only where it finds a nearer hit, so geoms can be cast in any order.
"""

from __future__ import annotations

import math

import numpy as np

from perception._jit import jit, jit_inline

_MINVAL = 1e-15  # MuJoCo's mjMINVAL
# A triangle's projected bounding box is grown by this much [px] (the projection's rounding
# differs from the ray test's: a pixel centre on a projected edge is still tested).
_SLACK_PX = 1e-6

# mjtGeom values
SPHERE = 2
CAPSULE = 3
ELLIPSOID = 4
CYLINDER = 5
BOX = 6
MESH = 7
TYPES = (SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX, MESH)
"""The geom types these kernels cast (``mjtGeom``)."""


@jit_inline
def _ray_quad(a: float, b: float, c: float) -> tuple[float, float, float]:
    """MuJoCo's ``ray_quad``: the smallest non-negative root of a x² + 2 b x + c = 0 (-1 for
    none), and both roots (-1, -1 when there are none)."""
    det = b * b - a * c
    if det < 0 or a < _MINVAL:  # MuJoCo 4's test (older releases: det < mjMINVAL)
        return -1.0, -1.0, -1.0
    det = math.sqrt(det)
    x0 = (-b - det) / a
    x1 = (-b + det) / a
    if x0 >= 0:
        return x0, x0, x1
    if x1 >= 0:
        return x1, x0, x1
    return -1.0, x0, x1


@jit_inline
def _ray_sphere(
    px: float, py: float, pz: float, dsqr: float, o: np.ndarray, v: np.ndarray
) -> float:
    dx, dy, dz = o[0] - px, o[1] - py, o[2] - pz
    a = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
    b = v[0] * dx + v[1] * dy + v[2] * dz
    c = dx * dx + dy * dy + dz * dz - dsqr
    return _ray_quad(a, b, c)[0]


@jit_inline
def _ray_map(
    pos: np.ndarray, mat: np.ndarray, o: np.ndarray, v: np.ndarray, lp: np.ndarray, lv: np.ndarray
) -> None:
    d0, d1, d2 = o[0] - pos[0], o[1] - pos[1], o[2] - pos[2]
    lp[0] = mat[0] * d0 + mat[3] * d1 + mat[6] * d2
    lp[1] = mat[1] * d0 + mat[4] * d1 + mat[7] * d2
    lp[2] = mat[2] * d0 + mat[5] * d1 + mat[8] * d2
    lv[0] = mat[0] * v[0] + mat[3] * v[1] + mat[6] * v[2]
    lv[1] = mat[1] * v[0] + mat[4] * v[1] + mat[7] * v[2]
    lv[2] = mat[2] * v[0] + mat[5] * v[1] + mat[8] * v[2]


@jit_inline
def _ray_primitive(
    kind: int,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
    o: np.ndarray,
    v: np.ndarray,
    lp: np.ndarray,
    lv: np.ndarray,
) -> float:
    """MuJoCo's ``mju_rayGeom`` for a sphere, capsule, ellipsoid, cylinder or box."""
    if kind == SPHERE:
        return _ray_sphere(pos[0], pos[1], pos[2], size[0] * size[0], o, v)
    if kind == CAPSULE:
        ssz = size[0] + size[1]
        if _ray_sphere(pos[0], pos[1], pos[2], ssz * ssz, o, v) < 0:
            return -1.0
        _ray_map(pos, mat, o, v, lp, lv)
        x = -1.0
        a = lv[0] * lv[0] + lv[1] * lv[1]
        b = lv[0] * lp[0] + lv[1] * lp[1]
        c = lp[0] * lp[0] + lp[1] * lp[1] - size[0] * size[0]
        sol = _ray_quad(a, b, c)[0]
        if sol >= 0 and abs(lp[2] + sol * lv[2]) <= size[1]:
            x = sol
        l0, l1, l2 = lp[0], lp[1], lp[2] - size[1]
        a = lv[0] * lv[0] + lv[1] * lv[1] + lv[2] * lv[2]
        b = lv[0] * l0 + lv[1] * l1 + lv[2] * l2
        c = l0 * l0 + l1 * l1 + l2 * l2 - size[0] * size[0]
        _, x0, x1 = _ray_quad(a, b, c)
        if x0 >= 0 and lp[2] + x0 * lv[2] >= size[1] and (x < 0 or x0 < x):
            x = x0
        if x1 >= 0 and lp[2] + x1 * lv[2] >= size[1] and (x < 0 or x1 < x):
            x = x1
        l2 = lp[2] + size[1]
        b = lv[0] * l0 + lv[1] * l1 + lv[2] * l2
        c = l0 * l0 + l1 * l1 + l2 * l2 - size[0] * size[0]
        _, x0, x1 = _ray_quad(a, b, c)
        if x0 >= 0 and lp[2] + x0 * lv[2] <= -size[1] and (x < 0 or x0 < x):
            x = x0
        if x1 >= 0 and lp[2] + x1 * lv[2] <= -size[1] and (x < 0 or x1 < x):
            x = x1
        return x
    if kind == ELLIPSOID:
        _ray_map(pos, mat, o, v, lp, lv)
        s0 = 1 / (size[0] * size[0])
        s1 = 1 / (size[1] * size[1])
        s2 = 1 / (size[2] * size[2])
        a = s0 * lv[0] * lv[0] + s1 * lv[1] * lv[1] + s2 * lv[2] * lv[2]
        b = s0 * lv[0] * lp[0] + s1 * lv[1] * lp[1] + s2 * lv[2] * lp[2]
        c = s0 * lp[0] * lp[0] + s1 * lp[1] * lp[1] + s2 * lp[2] * lp[2] - 1
        return _ray_quad(a, b, c)[0]
    if kind == CYLINDER:
        ssz = size[0] * size[0] + size[1] * size[1]
        if _ray_sphere(pos[0], pos[1], pos[2], ssz, o, v) < 0:
            return -1.0
        _ray_map(pos, mat, o, v, lp, lv)
        x = -1.0
        if abs(lv[2]) > _MINVAL:
            for side in (-1.0, 1.0):
                sol = (side * size[1] - lp[2]) / lv[2]
                if sol >= 0:
                    p0 = lp[0] + sol * lv[0]
                    p1 = lp[1] + sol * lv[1]
                    if p0 * p0 + p1 * p1 <= size[0] * size[0] and (x < 0 or sol < x):
                        x = sol
        a = lv[0] * lv[0] + lv[1] * lv[1]
        b = lv[0] * lp[0] + lv[1] * lp[1]
        c = lp[0] * lp[0] + lp[1] * lp[1] - size[0] * size[0]
        sol = _ray_quad(a, b, c)[0]
        if sol >= 0 and abs(lp[2] + sol * lv[2]) <= size[1] and (x < 0 or sol < x):
            x = sol
        return x
    # BOX
    ssz = size[0] * size[0] + size[1] * size[1] + size[2] * size[2]
    if _ray_sphere(pos[0], pos[1], pos[2], ssz, o, v) < 0:
        return -1.0
    _ray_map(pos, mat, o, v, lp, lv)
    x = -1.0
    for i in range(3):
        if abs(lv[i]) > _MINVAL:
            j = 1 if i == 0 else 0
            k = 1 if i == 2 else 2
            for side in (-1.0, 1.0):
                sol = (side * size[i] - lp[i]) / lv[i]
                if sol >= 0:
                    p0 = lp[j] + sol * lv[j]
                    p1 = lp[k] + sol * lv[k]
                    if abs(p0) <= size[j] and abs(p1) <= size[k] and (x < 0 or sol < x):
                        x = sol
    return x


@jit_inline
def _optical(
    px: float,
    py: float,
    pz: float,
    mat: np.ndarray,
    a0: float,
    a1: float,
    a2: float,
    rot: np.ndarray,
    origin: np.ndarray,
) -> tuple[float, float, float]:
    """The optical-frame coordinates of geom-frame point (a0, a1, a2) of a geom at world
    (px, py, pz) with rotation ``mat`` (9,), for a camera at ``origin`` with rotation ``rot``
    (world_from_optical's)."""
    w0 = px + mat[0] * a0 + mat[1] * a1 + mat[2] * a2 - origin[0]
    w1 = py + mat[3] * a0 + mat[4] * a1 + mat[5] * a2 - origin[1]
    w2 = pz + mat[6] * a0 + mat[7] * a1 + mat[8] * a2 - origin[2]
    x = rot[0, 0] * w0 + rot[1, 0] * w1 + rot[2, 0] * w2
    y = rot[0, 1] * w0 + rot[1, 1] * w1 + rot[2, 1] * w2
    z = rot[0, 2] * w0 + rot[1, 2] * w1 + rot[2, 2] * w2
    return x, y, z


@jit_inline
def _direction(xn: float, yn: float, rot: np.ndarray, v: np.ndarray) -> None:
    """The world direction of optical ray (xn, yn, 1): ``ray_directions``' element-by-element
    sum, in its order."""
    for i in range(3):
        v[i] = xn * rot[i, 0] + yn * rot[i, 1] + 1.0 * rot[i, 2]


@jit
def cast_primitive(
    out: np.ndarray,
    r0: int,
    c0: int,
    ra: int,
    rb: int,
    ca: int,
    cb: int,
    xn: np.ndarray,
    yn: np.ndarray,
    rot: np.ndarray,
    origin: np.ndarray,
    kind: int,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
) -> None:
    """Cast image rows [ra, rb) × columns [ca, cb) against one primitive geom (``kind``, its
    world ``pos`` (3,), ``mat`` (9,) and ``size`` (3,)), keeping the nearer hit in ``out``
    (the window's array, its pixel (0, 0) at image (r0, c0)). ``xn``, ``yn``: the optical
    ray's x and y of every image column and row; ``rot``: world_from_optical's rotation;
    ``origin``: the optical centre in world."""
    v = np.empty(3)
    lp = np.empty(3)
    lv = np.empty(3)
    for r in range(ra, rb):
        for c in range(ca, cb):
            _direction(xn[c], yn[r], rot, v)
            x = _ray_primitive(kind, pos, mat, size, origin, v, lp, lv)
            if x >= 0:
                cur = out[r - r0, c - c0]
                if cur < 0 or x < cur:
                    out[r - r0, c - c0] = x


@jit
def cast_mesh(
    out: np.ndarray,
    r0: int,
    c0: int,
    r1: int,
    c1: int,
    xn: np.ndarray,
    yn: np.ndarray,
    rot: np.ndarray,
    origin: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    near: float,
    pos: np.ndarray,
    mat: np.ndarray,
    vert: np.ndarray,
    face: np.ndarray,
) -> bool:
    """Cast window rows [r0, r1) × columns [c0, c1) against one mesh geom (world ``pos``,
    ``mat``; ``vert`` (V, 3) float32 in the geom frame, ``face`` (F, 3) int32), keeping the
    nearer hit in ``out``. Each triangle is tested (MuJoCo's ``ray_triangle``, in the geom
    frame) only at the pixel centres inside its projection's bounding box. False, with
    ``out`` untouched, when a vertex lies less than ``near`` [m] in front of the camera (the
    projection does not bound the triangle's rays: the caller casts that mesh otherwise)."""
    nv = vert.shape[0]
    us = np.empty(nv)
    vs = np.empty(nv)
    # Camera origin in the geom frame (``ray_map``'s lpnt: the same for every ray).
    lp = np.empty(3)
    d0, d1, d2 = origin[0] - pos[0], origin[1] - pos[1], origin[2] - pos[2]
    lp[0] = mat[0] * d0 + mat[3] * d1 + mat[6] * d2
    lp[1] = mat[1] * d0 + mat[4] * d1 + mat[7] * d2
    lp[2] = mat[2] * d0 + mat[5] * d1 + mat[8] * d2
    umin, umax, vmin, vmax = np.inf, -np.inf, np.inf, -np.inf
    for i in range(nv):
        a0, a1, a2 = float(vert[i, 0]), float(vert[i, 1]), float(vert[i, 2])
        x, y, z = _optical(pos[0], pos[1], pos[2], mat, a0, a1, a2, rot, origin)
        if z < near:
            return False
        us[i] = fx * x / z + cx
        vs[i] = fy * y / z + cy
        umin, umax = min(umin, us[i]), max(umax, us[i])
        vmin, vmax = min(vmin, vs[i]), max(vmax, vs[i])
    # The mesh's rectangle of the window: per pixel, the ray in the geom frame and MuJoCo's
    # basis of its normal plane.
    ra = max(r0, math.floor(vmin) - 1)
    rb = min(r1, math.ceil(vmax) + 2)
    ca = max(c0, math.floor(umin) - 1)
    cb = min(c1, math.ceil(umax) + 2)
    if ra >= rb or ca >= cb:
        return True
    h, w = rb - ra, cb - ca
    lvs = np.empty((h, w, 3))
    b0s = np.empty((h, w, 3))
    b1s = np.empty((h, w, 3))
    v = np.empty(3)
    for r in range(ra, rb):
        for c in range(ca, cb):
            _direction(xn[c], yn[r], rot, v)
            l0 = mat[0] * v[0] + mat[3] * v[1] + mat[6] * v[2]
            l1 = mat[1] * v[0] + mat[4] * v[1] + mat[7] * v[2]
            l2 = mat[2] * v[0] + mat[5] * v[1] + mat[8] * v[2]
            e0, e1, e2 = 1.0, 1.0, 1.0
            if abs(l0) >= abs(l1) and abs(l0) >= abs(l2):
                e0 = 0.0
            elif abs(l1) >= abs(l2):
                e1 = 0.0
            else:
                e2 = 0.0
            s = -(l0 * e0 + l1 * e1 + l2 * e2) / (l0 * l0 + l1 * l1 + l2 * l2)
            q0, q1, q2 = e0 + s * l0, e1 + s * l1, e2 + s * l2
            n = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
            if n < _MINVAL:  # mju_normalize3: multiplied by the norm's inverse
                q0, q1, q2 = 1.0, 0.0, 0.0
            else:
                inv = 1.0 / n
                q0, q1, q2 = q0 * inv, q1 * inv, q2 * inv
            # b0 = b1 × lvec
            p0 = q1 * l2 - q2 * l1
            p1 = q2 * l0 - q0 * l2
            p2 = q0 * l1 - q1 * l0
            n = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
            if n < _MINVAL:
                p0, p1, p2 = 1.0, 0.0, 0.0
            else:
                inv = 1.0 / n
                p0, p1, p2 = p0 * inv, p1 * inv, p2 * inv
            i, j = r - ra, c - ca
            lvs[i, j, 0], lvs[i, j, 1], lvs[i, j, 2] = l0, l1, l2
            b0s[i, j, 0], b0s[i, j, 1], b0s[i, j, 2] = p0, p1, p2
            b1s[i, j, 0], b1s[i, j, 1], b1s[i, j, 2] = q0, q1, q2
    vv = np.empty((3, 3))
    for f in range(face.shape[0]):
        i0, i1, i2 = face[f, 0], face[f, 1], face[f, 2]
        fu0 = min(us[i0], us[i1], us[i2])
        fu1 = max(us[i0], us[i1], us[i2])
        fv0 = min(vs[i0], vs[i1], vs[i2])
        fv1 = max(vs[i0], vs[i1], vs[i2])
        # pixel centres (integer coordinates) inside the box, with _SLACK_PX to spare
        pr0 = max(ra, math.ceil(fv0 - _SLACK_PX))
        pr1 = min(rb, math.floor(fv1 + _SLACK_PX) + 1)
        pc0 = max(ca, math.ceil(fu0 - _SLACK_PX))
        pc1 = min(cb, math.floor(fu1 + _SLACK_PX) + 1)
        if pr0 >= pr1 or pc0 >= pc1:
            continue
        for k in range(3):
            idx = face[f, k]
            vv[k, 0] = float(vert[idx, 0])
            vv[k, 1] = float(vert[idx, 1])
            vv[k, 2] = float(vert[idx, 2])
        # dif = v - lpnt
        a00, a01, a02 = vv[0, 0] - lp[0], vv[0, 1] - lp[1], vv[0, 2] - lp[2]
        a10, a11, a12 = vv[1, 0] - lp[0], vv[1, 1] - lp[1], vv[1, 2] - lp[2]
        a20, a21, a22 = vv[2, 0] - lp[0], vv[2, 1] - lp[1], vv[2, 2] - lp[2]
        # the triangle's normal, and lpnt relative to its third vertex
        s00, s01, s02 = vv[0, 0] - vv[2, 0], vv[0, 1] - vv[2, 1], vv[0, 2] - vv[2, 2]
        s10, s11, s12 = vv[1, 0] - vv[2, 0], vv[1, 1] - vv[2, 1], vv[1, 2] - vv[2, 2]
        t0, t1, t2 = lp[0] - vv[2, 0], lp[1] - vv[2, 1], lp[2] - vv[2, 2]
        n0 = s01 * s12 - s02 * s11
        n1 = s02 * s10 - s00 * s12
        n2 = s00 * s11 - s01 * s10
        num = -(t0 * n0 + t1 * n1 + t2 * n2)
        for r in range(pr0, pr1):
            for c in range(pc0, pc1):
                i, j = r - ra, c - ca
                b00, b01, b02 = b0s[i, j, 0], b0s[i, j, 1], b0s[i, j, 2]
                b10, b11, b12 = b1s[i, j, 0], b1s[i, j, 1], b1s[i, j, 2]
                x0 = b00 * a00 + b01 * a01 + b02 * a02
                x1 = b00 * a10 + b01 * a11 + b02 * a12
                x2 = b00 * a20 + b01 * a21 + b02 * a22
                if (x0 > 0 and x1 > 0 and x2 > 0) or (x0 < 0 and x1 < 0 and x2 < 0):
                    continue
                y0 = b10 * a00 + b11 * a01 + b12 * a02
                y1 = b10 * a10 + b11 * a11 + b12 * a12
                y2 = b10 * a20 + b11 * a21 + b12 * a22
                if (y0 > 0 and y1 > 0 and y2 > 0) or (y0 < 0 and y1 < 0 and y2 < 0):
                    continue
                m0, m1 = x0 - x2, x1 - x2
                m2, m3 = y0 - y2, y1 - y2
                det = m0 * m3 - m1 * m2
                if abs(det) < _MINVAL:
                    continue
                bb0, bb1 = -x2, -y2
                u0 = (m3 * bb0 - m1 * bb1) / det
                u1 = (-m2 * bb0 + m0 * bb1) / det
                if u0 < 0 or u1 < 0 or u0 + u1 > 1:
                    continue
                denom = lvs[i, j, 0] * n0 + lvs[i, j, 1] * n1 + lvs[i, j, 2] * n2
                if abs(denom) < _MINVAL:
                    continue
                sol = num / denom
                if sol >= 0:
                    cur = out[r - r0, c - c0]
                    if cur < 0 or sol < cur:
                        out[r - r0, c - c0] = sol
    return True


@jit
def box_rects(
    aabb: np.ndarray,
    xpos: np.ndarray,
    xmat: np.ndarray,
    rot: np.ndarray,
    origin: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    grow_m: float,
    near: float,
    margin_px: int,
    r0: int,
    r1: int,
    c0: int,
    c1: int,
    rects: np.ndarray,
) -> None:
    """Per geom g: ``rects[g]`` = (row0, row1, col0, col1), the window's part of the image
    rectangle of its bounding box (``aabb[g]`` (6,): centre and half sizes in the geom frame,
    grown by ``grow_m``, at world ``xpos[g]``, ``xmat[g]`` (9,)) grown by ``margin_px``; the
    whole window when a corner lies within ``near`` [m] of the camera plane or behind it;
    row0 = row1 = -1 when it misses the window. A convex box projects inside the rectangle of
    its corners' projections when all lie in front of the camera."""
    for g in range(aabb.shape[0]):
        umin, umax, vmin, vmax = np.inf, -np.inf, np.inf, -np.inf
        behind = False
        for k in range(8):
            a0 = aabb[g, 0] + (1.0 if k & 4 else -1.0) * (aabb[g, 3] + grow_m)
            a1 = aabb[g, 1] + (1.0 if k & 2 else -1.0) * (aabb[g, 4] + grow_m)
            a2 = aabb[g, 2] + (1.0 if k & 1 else -1.0) * (aabb[g, 5] + grow_m)
            m = xmat[g]
            x, y, z = _optical(xpos[g, 0], xpos[g, 1], xpos[g, 2], m, a0, a1, a2, rot, origin)
            if z <= near:
                behind = True
                break
            u = fx * x / z + cx
            v = fy * y / z + cy
            umin, umax = min(umin, u), max(umax, u)
            vmin, vmax = min(vmin, v), max(vmax, v)
        if behind:
            rects[g, 0], rects[g, 1], rects[g, 2], rects[g, 3] = r0, r1, c0, c1
            continue
        ra = max(r0, math.floor(vmin) - margin_px)
        rb = min(r1, math.ceil(vmax) + margin_px + 1)
        ca = max(c0, math.floor(umin) - margin_px)
        cb = min(c1, math.ceil(umax) + margin_px + 1)
        if ra < rb and ca < cb:
            rects[g, 0], rects[g, 1], rects[g, 2], rects[g, 3] = ra, rb, ca, cb
        else:
            rects[g, 0], rects[g, 1], rects[g, 2], rects[g, 3] = -1, -1, -1, -1
