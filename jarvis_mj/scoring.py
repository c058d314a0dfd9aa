"""Scoring from ground truth: outcomes (after HandoverSim, Chao et al. 2022) and metrics.

Outcomes:

* ``success``: handover scenarios: the person let go, the board sits between both pads, the
  robot brought it to its hold pose and held it there for ``hold_duration_s``, within the time
  limit. Keep scenarios ("mine!", no release): the board and the person were left untouched
  (no release, no tug of war) until the time limit.
* ``hand_contact``: any robot-human contact, at any time (ends the episode).
* ``drop``: after release, the board is not between both pads and falls.
* ``took_withheld``: the robot touched a withheld board, or pulled on a board the person would
  not let go of.
* ``timeout``: none of the above by the time limit.

The release rule lives here too: the person lets go when both finger pads have touched the
board for ``release_contact_s`` (0.1 s).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np

from jarvis_mj.scenario import EpisodeSpec
from jarvis_mj.scene import SceneNames

__all__ = ["OUTCOMES", "EpisodeResult", "Scorer", "percentiles"]

OUTCOMES = ("success", "hand_contact", "drop", "timeout", "took_withheld")
TUG_LIMIT_N = 25.0


def percentiles(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p99": None}
    arr = np.asarray(values, dtype=float)
    return {"p50": float(np.percentile(arr, 50)), "p99": float(np.percentile(arr, 99))}


@dataclass(frozen=True)
class EpisodeResult:
    """One episode's JSON record (``to_json``); wall-clock fields are the only non-seeded ones."""

    scenario: str
    seed: int
    outcome: str
    success: bool
    expect: str
    time_to_handover_s: float | None
    min_clearance_m: float
    grasp_error_m: float | None
    hold_drift_m: float | None
    perception_ms: dict[str, float | None]
    ik_ms: dict[str, float | None]
    sim_s: float
    wall_s: float
    final_phase: str
    reason: str
    faults_injected: dict[str, int] = field(default_factory=dict)
    cycles: int = 0

    WALL_CLOCK_FIELDS = ("perception_ms", "ik_ms", "wall_s")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    def seeded_part(self) -> dict[str, Any]:
        """The record without wall-clock fields: equal for equal scenario + seed."""
        d = self.to_dict()
        for k in self.WALL_CLOCK_FIELDS:
            d.pop(k)
        return d


def _board_samples(model: mujoco.MjModel, body_id: int, step_m: float = 0.002) -> np.ndarray:
    """(N, 3) points on the board's top surface in its body frame (any shape of its geoms)."""
    pts = []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != body_id:
            continue
        size, pos = model.geom_size[g], model.geom_pos[g]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
            xs = np.arange(-size[0], size[0] + 1e-9, step_m)
            ys = np.arange(-size[1], size[1] + 1e-9, step_m)
            gx, gy = np.meshgrid(xs, ys)
            local = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, size[2])])
        else:  # cylinder (round board)
            r = size[0]
            xs = np.arange(-r, r + 1e-9, step_m)
            gx, gy = np.meshgrid(xs, xs)
            keep = gx**2 + gy**2 <= r * r
            local = np.column_stack([gx[keep], gy[keep], np.full(keep.sum(), size[1])])
        pts.append(local + pos)
    return np.vstack(pts)


class Scorer:
    """Watches the physics every step; decides the outcome and collects the metrics."""

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        spec: EpisodeSpec,
        seed: int,
        controller: Any,
        tracker: Any,
        names: SceneNames | None = None,
    ) -> None:
        self.m, self.d, self.spec, self.seed = model, data, spec, seed
        self.names = n = names or SceneNames()
        self.controller, self.tracker = controller, tracker
        body_name = [model.body(i).name for i in range(model.nbody)]
        geom_body = model.geom_bodyid
        collidable = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
        self.robot_geom = np.array(
            [
                body_name[geom_body[g]].startswith("robot/") and collidable[g]
                for g in range(model.ngeom)
            ]
        )
        self.human_geom = np.array(
            [body_name[geom_body[g]].startswith("human/") for g in range(model.ngeom)]
        )
        self.board_body = model.body(n.board_body).id
        self.board_geom = geom_body == self.board_body
        pads = [model.body(p).id for p in n.pads]
        self.pad_geom = [geom_body == p for p in pads]
        self.pinch = model.site(n.pinch_site).id
        self.elbow = model.site(n.elbow_site).id
        self.hand = model.site(n.hand_site).id
        self.weld = model.equality(n.board_weld).id
        self.board_local = _board_samples(model, self.board_body)
        self.robot_ids = np.flatnonzero(self.robot_geom)
        self.human_ids = np.flatnonzero(self.human_geom)
        # Arm links far from the human (base, shoulder) are skipped in clearance checks only
        # when their bounding spheres are out of range; see _clearance.
        self.outcome: str | None = None
        self.reason = ""
        self.done = False
        self.released_at: float | None = None
        self.pad_contact_s = 0.0
        self.both_pads = False
        self.min_clearance = math.inf
        self.clearance_m = math.inf
        self.grasp_error: float | None = None
        self.hold_start: float | None = None
        self.hold_ref: np.ndarray | None = None
        self.hold_drift = 0.0
        self.phase = "WAIT"
        self.faults: Counter[str] = Counter()
        self.cycles = 0
        self._g2b = math.inf
        self._fromto = np.zeros(6)
        bump = spec.faults.camera_bump_deg
        self._bump = np.eye(4)
        if bump:
            axis = np.random.default_rng(seed + 7919).normal(size=3)
            axis /= np.linalg.norm(axis)
            q = np.zeros(4)
            mujoco.mju_axisAngle2Quat(q, axis, math.radians(bump))
            mat = np.zeros(9)
            mujoco.mju_quat2Mat(mat, q)
            self._bump[:3, :3] = mat.reshape(3, 3)

    # -- helpers -------------------------------------------------------------------------
    def fault(self, name: str) -> None:
        self.faults[name] += 1

    def bumped_extrinsics(self, world_from_camera: np.ndarray) -> np.ndarray:
        """The calibration perception is given after the camera was bumped (fault)."""
        return world_from_camera @ self._bump

    def _board_points_world(self) -> np.ndarray:
        rot = self.d.xmat[self.board_body].reshape(3, 3)
        return self.board_local @ rot.T + self.d.xpos[self.board_body]

    def gripper_to_board_m(self) -> float:
        """Distance from the TCP to the nearest board point [m] (refreshed each cycle)."""
        return self._g2b

    def ideal_tcp(self) -> np.ndarray:
        """Where the TCP should be to grasp the true board per the paper's rule (ground truth)."""
        elbow, hand = self.d.site_xpos[self.elbow], self.d.site_xpos[self.hand]
        rot = self.d.xmat[self.board_body].reshape(3, 3)
        normal = rot[:, 2]
        pts = self._board_points_world()
        v = hand - elbow
        z = v - (v @ normal) * normal
        z /= np.linalg.norm(z)
        # The paper's extended point elbow + 1.5 (hand - elbow), moved out to just beyond the
        # board's far extent when the board is longer than that (the documented rule of
        # perception.grasp), then projected onto the true board plane.
        along = (pts - hand) @ z
        reach = max(0.5 * float(v @ z), float(along.max()) + 0.01)
        query = hand + reach * z
        query = query - ((query - pts[0]) @ normal) * normal
        edge = pts[np.argmin(np.linalg.norm(pts - query, axis=1))]
        depth = float(getattr(self.controller.config, "insertion_depth_m", 0.02))
        return edge - depth * z

    def _clearance(self) -> float:
        m, d = self.m, self.d
        best = math.inf
        for h in self.human_ids:
            for r in self.robot_ids:
                center = float(np.linalg.norm(d.geom_xpos[h] - d.geom_xpos[r]))
                if center - m.geom_rbound[h] - m.geom_rbound[r] > min(best, 0.5):
                    continue
                dist = mujoco.mj_geomDistance(m, d, int(r), int(h), 0.5, self._fromto)
                best = min(best, dist)
        return best

    # -- every physics step --------------------------------------------------------------
    def on_step(self, human: Any) -> str | None:
        """Check contacts, the release rule and the outcome; returns an event text or None."""
        m, d = self.m, self.d
        left = right = False
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            if (self.robot_geom[g1] and self.human_geom[g2]) or (
                self.robot_geom[g2] and self.human_geom[g1]
            ):
                self._end("hand_contact", f"robot touched {m.geom(g1).name} / {m.geom(g2).name}")
                return f"CONTACT robot-human: {m.geom(g1).name} / {m.geom(g2).name}"
            if self.board_geom[g1] or self.board_geom[g2]:
                other = g2 if self.board_geom[g1] else g1
                left |= bool(self.pad_geom[0][other])
                right |= bool(self.pad_geom[1][other])
        self.both_pads = left and right
        dt = m.opt.timestep
        self.pad_contact_s = self.pad_contact_s + dt if self.both_pads else 0.0
        event = None
        if self.spec.expect == "keep":
            if self.spec.human.withhold and (left or right):
                self._end("took_withheld", "the robot touched a withheld board")
            elif d.eq_active[self.weld] and self._weld_force() > TUG_LIMIT_N:
                self._end("took_withheld", "the robot pulled on a board the person kept")
        if (
            self.released_at is None
            and self.spec.human.releases
            and self.pad_contact_s >= self.spec.human.release_contact_s
        ):
            d.eq_active[self.weld] = 0
            human.release()
            self.released_at = float(d.time)
            event = "human released the board"
        if self.released_at is not None and not self.done:
            if (
                not self.both_pads
                and d.xpos[self.board_body][2] < d.site_xpos[self.pinch][2] - 0.05
            ):
                self._end("drop", "the board fell out of the gripper")
            elif self.phase == "HOLD" and self.both_pads:
                rel = self._board_in_pinch()
                if self.hold_start is None:
                    self.hold_start, self.hold_ref = float(d.time), rel
                else:
                    assert self.hold_ref is not None
                    self.hold_drift = max(
                        self.hold_drift, float(np.linalg.norm(rel - self.hold_ref))
                    )
                    if d.time - self.hold_start >= self.spec.hold_duration_s:
                        self._end("success", "board held at the hold pose")
            elif self.phase == "HOLD" and not self.both_pads and self.hold_start is not None:
                self.hold_start = None
        return event

    def _weld_force(self) -> float:
        d = self.d
        for i in range(d.nefc):
            if d.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY and d.efc_id[i] == self.weld:
                return float(np.linalg.norm(d.efc_force[i : i + 3]))
        return 0.0

    def _board_in_pinch(self) -> np.ndarray:
        rot = self.d.site_xmat[self.pinch].reshape(3, 3)
        return rot.T @ (self.d.xpos[self.board_body] - self.d.site_xpos[self.pinch])

    def _end(self, outcome: str, reason: str) -> None:
        if not self.done:
            self.outcome, self.reason, self.done = outcome, reason, True

    # -- every control cycle ---------------------------------------------------------------
    def on_cycle(self, command: Any, result: Any) -> None:
        self.cycles += 1
        phase = command.phase.name
        # Where the gripper actually closed: measured when CLOSE ends (the arm has caught up
        # with its command and the fingers are on the board).
        if self.phase == "CLOSE" and phase != "CLOSE" and self.grasp_error is None:
            self.grasp_error = float(
                np.linalg.norm(self.d.site_xpos[self.pinch] - self.ideal_tcp())
            )
        self.phase = phase
        self.clearance_m = self._clearance()  # this cycle's, for observers too
        self.min_clearance = min(self.min_clearance, self.clearance_m)
        pts = self._board_points_world()
        self._g2b = float(np.min(np.linalg.norm(pts - self.d.site_xpos[self.pinch], axis=1)))

    def finish(
        self, perception_ms: list[float], ik_ms: list[float], wall_s: float
    ) -> EpisodeResult:
        if not self.done:
            if self.spec.expect == "keep" and self.released_at is None and not self.both_pads:
                self._end("success", "left the board with the person")
            else:
                self._end("timeout", f"time limit {self.spec.time_limit_s} s (phase {self.phase})")
        faults = dict(self.faults)
        if getattr(self.tracker, "outliers_injected", 0):
            faults["skeleton_outlier"] = self.tracker.outliers_injected
        if getattr(self.tracker, "dropouts_injected", 0):
            faults["skeleton_dropout"] = self.tracker.dropouts_injected
        start = self.spec.human.start_delay_s
        return EpisodeResult(
            scenario=self.spec.scenario,
            seed=self.seed,
            outcome=str(self.outcome),
            success=self.outcome == "success",
            expect=self.spec.expect,
            time_to_handover_s=None if self.released_at is None else self.released_at - start,
            min_clearance_m=float(self.min_clearance),
            grasp_error_m=self.grasp_error,
            hold_drift_m=self.hold_drift if self.hold_start is not None else None,
            perception_ms=percentiles(perception_ms),
            ik_ms=percentiles(ik_ms),
            sim_s=float(self.d.time),
            wall_s=float(wall_s),
            final_phase=self.phase,
            reason=self.reason,
            faults_injected=faults,
            cycles=self.cycles,
        )
