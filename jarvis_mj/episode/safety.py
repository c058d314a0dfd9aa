"""Safety figures from ground truth: how fast the robot moves near the person, how hard it hits.

Every record carries, from the physics state (never from perception):

* ``peak_speed_within_10cm_m_s`` / ``peak_speed_within_30cm_m_s``: the largest speed of a robot
  point that lies within 0.1 m / 0.3 m of the person's true geometry, sampled every control
  cycle. The point is the robot geom's witness point of its distance to the nearest human geom,
  its velocity the rigid-body velocity of that geom at the point. ``None`` when the robot never
  came that close.
* ``peak_contact_force_n``: the largest normal force of a robot-human contact (MuJoCo's contact
  solver), ``None`` when there was none. An episode ends at its first robot-human contact
  (``hand_contact``), so this is the force of the step that detected it.

``docs/benchmark.md`` compares them with the limits of ISO/TS 15066:2016, Annex A
(:data:`ISO_TS_15066_REGIONS`, :func:`transient_speed_limit_m_s`, :func:`iso_limits_table`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from jarvis_mj.sim.world import World

__all__ = [
    "ISO_TS_15066_REGIONS",
    "NEAR_DISTANCES_M",
    "BodyRegion",
    "SafetyMonitor",
    "iso_limits_table",
    "robot_effective_mass_kg",
    "transient_speed_limit_m_s",
]

# The two distances the speed figures are taken at [m]: "within reach of a contact" (0.1 m,
# about the SSM planner's near separation) and "close to the person" (0.3 m).
NEAR_DISTANCES_M = (0.10, 0.30)


class SafetyMonitor:
    """Observes the world's ground truth; never changes it."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.m, self.d = world.model, world.data
        self.robot_ids = np.flatnonzero(world.robot_geom)
        self.human_ids = np.flatnonzero(world.human_geom)
        # The bounding radii of the pairs' geoms (constant over the episode).
        self._robot_rbound = self.m.geom_rbound[self.robot_ids][:, None]
        self._human_rbound = self.m.geom_rbound[self.human_ids][None, :]
        self._human_list = self.human_ids.tolist()
        self.peak_speed: dict[float, float | None] = {r: None for r in NEAR_DISTANCES_M}
        self.peak_force_n: float | None = None
        self._fromto = np.zeros(6)
        self._vel = np.zeros(6)
        self._force = np.zeros(6)

    def on_cycle(self, clearance_m: float) -> None:
        """Sample the speeds of robot points near the person (``clearance_m``: this cycle's
        true robot-human distance; nothing is measured when it exceeds the largest range)."""
        reach = NEAR_DISTANCES_M[-1]
        if not clearance_m <= reach:
            return
        m, d = self.m, self.d
        h, r = self.human_ids, self.robot_ids
        centers = np.linalg.norm(d.geom_xpos[r][:, None, :] - d.geom_xpos[h][None, :, :], axis=2)
        bound = centers - self._robot_rbound - self._human_rbound
        hl = self._human_list
        near = np.flatnonzero(bound.min(axis=1) <= reach)
        rows = bound[near]
        # Each row's human geoms nearest bound first (a stable sort of each row, as one call).
        orders = np.argsort(rows, axis=1, kind="stable").tolist()
        for j, row, order in zip(near.tolist(), rows.tolist(), orders, strict=True):
            gid = int(r[j])
            best, point = math.inf, None
            for i in order:
                if row[i] > min(best, reach):
                    break
                dist = mujoco.mj_geomDistance(m, d, gid, hl[i], reach, self._fromto)
                # At or beyond ``reach`` MuJoCo returns ``reach`` and leaves ``fromto`` as it
                # was (another pair's witness, up to a metre away: its "speed" was the arm's
                # turn times that lever, 1.5 m/s where the geom moved at 0.1).
                if dist < min(best, reach):
                    best, point = dist, self._fromto[:3].copy()
            if point is None:
                continue
            speed = self.point_speed(gid, point)
            for radius in NEAR_DISTANCES_M:
                peak = self.peak_speed[radius]
                if best <= radius and (peak is None or speed > peak):
                    self.peak_speed[radius] = speed

    def point_speed(self, gid: int, point: np.ndarray) -> float:
        """Speed [m/s] of the world ``point`` (3,) moving rigidly with geom ``gid``."""
        mujoco.mj_objectVelocity(self.m, self.d, mujoco.mjtObj.mjOBJ_GEOM, gid, self._vel, 0)
        w0, w1, w2, v0, v1, v2 = self._vel.tolist()
        o = self.d.geom_xpos[gid]
        r0, r1, r2 = float(point[0] - o[0]), float(point[1] - o[1]), float(point[2] - o[2])
        # lin + rot x (point - origin), the operations of np.cross (a product, then a
        # difference) in Python floats; its norm as np.linalg.norm takes it (sqrt of x . x).
        x = np.array((v0 + (w1 * r2 - w2 * r1), v1 + (w2 * r0 - w0 * r2), v2 + (w0 * r1 - w1 * r0)))
        return math.sqrt(float(x.dot(x)))

    def on_contact(self) -> None:
        """Record the largest normal force of this step's robot-human contacts."""
        m, d, w = self.m, self.d, self.world
        for k in range(d.ncon):
            g1, g2 = int(d.contact.geom1[k]), int(d.contact.geom2[k])
            if (w.robot_geom[g1] and w.human_geom[g2]) or (w.robot_geom[g2] and w.human_geom[g1]):
                mujoco.mj_contactForce(m, d, k, self._force)
                f = abs(float(self._force[0]))
                if self.peak_force_n is None or f > self.peak_force_n:
                    self.peak_force_n = f

    def figures(self) -> dict[str, float | None]:
        """The record's safety fields."""
        out: dict[str, float | None] = {
            f"peak_speed_within_{round(100 * r)}cm_m_s": v for r, v in self.peak_speed.items()
        }
        out["peak_contact_force_n"] = self.peak_force_n
        return out


@dataclass(frozen=True)
class BodyRegion:
    """A body region's biomechanical limits, ISO/TS 15066:2016 Annex A.

    Attributes:
        name: the region (the standard's name).
        quasi_static_force_n: maximum permissible force, quasi-static (clamping) contact
            (Table A.2) [N].
        spring_constant_n_per_m: effective spring constant (Table A.3) [N/m].
        effective_mass_kg: effective mass of the region (Table A.3) [kg].
    """

    name: str
    quasi_static_force_n: float
    spring_constant_n_per_m: float
    effective_mass_kg: float

    @property
    def transient_force_n(self) -> float:
        """Transient-contact limit: twice the quasi-static value (A.3.2) [N]."""
        return 2.0 * self.quasi_static_force_n


# The regions a handover exposes (Tables A.2 and A.3 of ISO/TS 15066:2016).
ISO_TS_15066_REGIONS = (
    BodyRegion("hands and fingers", 140.0, 75e3, 0.6),
    BodyRegion("lower arms and wrist joints", 160.0, 40e3, 2.0),
    BodyRegion("upper arms and elbow joints", 150.0, 30e3, 3.0),
)


def robot_effective_mass_kg(
    model: mujoco.MjModel, robot_prefix: str, tool_prefix: str, payload_bodies: tuple[str, ...] = ()
) -> float:
    """The robot's effective mass for a transient contact, ISO/TS 15066 A.3.5 (eq. A.5):
    ``M / 2 + m_L``, ``M`` the moving links' mass (bodies under ``robot_prefix`` except the base
    and the tool), ``m_L`` the payload: the tool (bodies under ``tool_prefix``) and
    ``payload_bodies`` (the board) [kg]."""
    links = tool = 0.0
    for b in range(model.nbody):
        name = model.body(b).name
        mass = float(model.body_mass[b])
        if name.startswith(tool_prefix) or name in payload_bodies:
            tool += mass
        elif name.startswith(robot_prefix) and model.body_parentid[b] != 0:
            links += mass
    return links / 2.0 + tool


def transient_speed_limit_m_s(region: BodyRegion, robot_mass_kg: float) -> float:
    """The largest relative speed of a transient contact that stays within the region's force
    limit, ISO/TS 15066 A.3.5 (eq. A.6): ``F / sqrt(mu k)``, ``mu`` the two-body reduced mass."""
    mu = 1.0 / (1.0 / region.effective_mass_kg + 1.0 / robot_mass_kg)
    return region.transient_force_n / math.sqrt(mu * region.spring_constant_n_per_m)


def iso_limits_table(robot_mass_kg: float) -> str:
    """A Markdown table of the regions' force limits and the transient speed limit against a
    robot of effective mass ``robot_mass_kg``."""
    rows = [
        f"Against the UR5e + 2F-85 + board (effective mass {robot_mass_kg:.1f} kg, from the "
        "model's link masses, ISO/TS 15066 eq. A.5):",
        "",
        "| body region | quasi-static force [N] | transient force [N] | k [N/mm] | "
        "effective mass [kg] | transient speed limit [m/s] |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in ISO_TS_15066_REGIONS:
        rows.append(
            f"| {r.name} | {r.quasi_static_force_n:.0f} | {r.transient_force_n:.0f} | "
            f"{r.spring_constant_n_per_m / 1e3:.0f} | {r.effective_mass_kg:.1f} | "
            f"{transient_speed_limit_m_s(r, robot_mass_kg):.2f} |"
        )
    return "\n".join(rows) + "\n"
