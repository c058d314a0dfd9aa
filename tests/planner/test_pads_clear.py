"""Nothing but the board between a member's pads (issue 16): the person's fingers lying on
the board near its far edge make the members there no pinch."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from handoff_sim import NOMINAL_Z, make_controller, offer
from test_grasp_set import DEPTH, PAD_W, board

from jarvis_mj.sim.scene import SceneConfig, build_planning_model
from planner.grasp_set import BoardEdges, GraspMember, GraspSetConfig
from planner.gripper import PAD_CLOSED_REACH_M
from planner.names import RobotNames
from planner.types import Phase

NOMINAL = GraspMember(0.0, 0.0, 1)
# The grasp set's obstacle tuning (its defaults).
GS = GraspSetConfig()
OBSTACLE_MIN_HEIGHT_M = GS.obstacle_min_height_m
OBSTACLE_MARGIN_M = GS.obstacle_margin_m
OBSTACLE_DEPTH_MARGIN_M = GS.obstacle_depth_margin_m
OBSTACLE_MIN_POINTS = GS.obstacle_min_points


def _finger(edges: BoardEdges, member: GraspMember, height: float, inward: float) -> np.ndarray:
    """A finger's points: a 2 x 1 cm patch ``height`` off the board plane, centred
    ``inward`` from the member's pinch point along its approach, across its pads."""
    frame = edges.frame(member)
    assert frame is not None
    x, y, z = (frame.rotation[:, i] for i in range(3))
    g = np.linspace(-0.005, 0.005, 5)
    a, b = (m.ravel() for m in np.meshgrid(g, 2 * g))
    return frame.position + height * x - (inward + a)[:, None] * z + b[:, None] * y


def _edges(obstacles: np.ndarray | None) -> BoardEdges:
    grasp, pts, _ = board("rect", 0.0, 0.0)
    return BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH, obstacles=obstacles)


def test_a_finger_between_the_pads_makes_the_member_no_pinch() -> None:
    plain = _edges(None)
    assert plain.frame(NOMINAL) is not None
    finger = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)
    assert _edges(finger).frame(NOMINAL) is None


def test_board_noise_a_far_finger_or_a_stray_return_leave_it_a_pinch() -> None:
    plain = _edges(None)
    near_plane = _finger(plain, NOMINAL, 0.5 * OBSTACLE_MIN_HEIGHT_M, 0.5 * DEPTH)
    assert _edges(near_plane).frame(NOMINAL) is not None  # the board's own depth noise
    # beyond the closed pads and the margin (DEPTH + PAD_CLOSED_REACH_M + 15 mm)
    far_inside = _finger(plain, NOMINAL, 0.018, DEPTH + 0.05)
    assert _edges(far_inside).frame(NOMINAL) is not None
    above = _finger(plain, NOMINAL, 0.06, 0.5 * DEPTH)  # beyond the open fingers
    assert _edges(above).frame(NOMINAL) is not None
    few = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)[: OBSTACLE_MIN_POINTS - 1]
    assert _edges(few).frame(NOMINAL) is not None


def test_a_member_along_the_edge_clear_of_the_finger_stays_a_pinch() -> None:
    """The finger under the nominal member's pads; a member at the edge's end, or turned,
    pinches clear of it."""
    plain = _edges(None)
    finger = _finger(plain, NOMINAL, 0.018, 0.5 * DEPTH)
    edges = _edges(finger)
    side = GraspMember(0.0, 1.0, 1)
    turned = GraspMember(math.radians(30.0), 0.0, 1)
    assert edges.frame(NOMINAL) is None
    assert edges.frame(side) is not None or edges.frame(turned) is not None


def test_a_finger_where_the_closing_pads_reach_makes_the_member_no_pinch() -> None:
    """The 2F-85's pads move along the approach as they close: a finger beyond the open pads'
    reach (the insertion depth) but within the closed pads' is between them."""
    plain = _edges(None)
    inward = DEPTH + 0.5 * PAD_CLOSED_REACH_M + 0.005  # the patch is 1 cm deep
    assert inward - 0.005 > DEPTH + OBSTACLE_MARGIN_M  # clear of the open pads' footprint
    finger = _finger(plain, NOMINAL, 0.018, inward)
    assert _edges(finger).frame(NOMINAL) is None


def test_the_closed_pads_reach_is_the_menagerie_grippers() -> None:
    """PAD_CLOSED_REACH_M is how far past the pinch site the 2F-85's pad tips reach once
    closed (here on nothing: the pads meet, as on a 1.6 mm board to within a millimetre)."""
    m = build_planning_model(SceneConfig())
    d = mujoco.MjData(m)
    names = RobotNames()
    q0 = np.array(names.ik_seed_arm_q_rad)
    for i, joint in enumerate(names.arm_joints):
        d.qpos[m.joint(joint).qposadr[0]] = q0[i]
    d.ctrl[:6] = q0
    site = m.site(names.pinch_site).id

    def tips() -> float:
        """The pad tips' farthest reach along the approach past the pinch site [m]."""
        rot, out = d.site_xmat[site].reshape(3, 3), -np.inf
        for g in range(m.ngeom):
            if "pad" in m.geom(g).name:
                rel = rot.T @ (d.geom_xpos[g] - d.site_xpos[site])
                ext = np.abs(rot.T @ d.geom_xmat[g].reshape(3, 3)) @ m.geom_size[g]
                out = max(out, rel[2] + ext[2])
        return float(out)

    mujoco.mj_forward(m, d)
    open_reach = tips()
    d.ctrl[6] = 255.0  # close
    for _ in range(1500):
        mujoco.mj_step(m, d)
    closed_reach = tips()
    assert open_reach < 0.006  # open, the tips end a few millimetres past the pinch site
    assert abs(closed_reach - PAD_CLOSED_REACH_M) < 0.001, closed_reach


def test_with_fingers_between_the_pads_of_every_member_the_robot_waits() -> None:
    """No member is a pinch (the person's fingers lie along the whole far edge): the robot
    does not fall back on perception's own grasp, which would pinch them too; it waits, and
    says why. The same offer without the fingers is taken up."""
    grasp, pts, _ = board("rect", 30.0, 0.0)
    plain = BoardEdges(grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH)
    frame = plain.frame(NOMINAL)
    assert frame is not None
    x, y, z = (frame.rotation[:, i] for i in range(3))
    inward, lateral = np.meshgrid(np.linspace(0.0, 0.04, 11), np.linspace(-0.07, 0.07, 29))
    band = frame.position + 0.018 * x - inward.ravel()[:, None] * z + lateral.ravel()[:, None] * y
    base = offer(grasp=grasp.position, z=NOMINAL_Z, tilt_deg=30.0)
    controller = make_controller()
    for fingers, expect in ((band, Phase.WAIT), (np.zeros((0, 3)), Phase.APPROACH)):
        result = dataclasses.replace(base, target_points=pts, aoi_points=np.vstack([pts, fingers]))
        controller.reset(controller.ready_q)
        q = np.r_[controller.ready_q, 0.0]
        phases, waits = set(), set()
        for k in range(60):
            cmd = controller.step(q, result, k / 30.0)
            q = np.r_[cmd.arm_q_target, 0.0]
            phases.add(cmd.phase)
            waits.add(cmd.wait)
        if expect is Phase.WAIT:
            assert phases == {Phase.WAIT}, phases
            assert "grasp_set_no_pinch" in waits, waits
        else:
            assert Phase.APPROACH in phases, (phases, waits)


def test_fingers_only_the_full_depth_pads_reach_leave_a_shallower_pinch() -> None:
    """A finger the closed pads reach at the full insertion depth but not at the shallower
    one: the member is a pinch only that deep (``depth_cap``); nearer, no pinch at all."""
    shallow = 0.012
    plain = _edges(None)
    grasp, pts, _ = board("rect", 0.0, 0.0)

    def edges(obstacles: np.ndarray, shallow_depth_m: float | None) -> BoardEdges:
        return BoardEdges(
            grasp, pts, PAD_W, DEPTH, 0.5 * DEPTH, obstacles=obstacles,
            shallow_depth_m=shallow_depth_m,
        )  # fmt: skip

    reach = PAD_CLOSED_REACH_M + OBSTACLE_DEPTH_MARGIN_M
    between = _finger(plain, NOMINAL, 0.018, 0.5 * (shallow + DEPTH) + reach + 0.005)
    assert edges(between, None).frame(NOMINAL) is None
    capped = edges(between, shallow)
    assert capped.frame(NOMINAL) is not None
    assert capped.depth_cap(NOMINAL) == shallow
    near = _finger(plain, NOMINAL, 0.018, shallow + reach - 0.002)
    assert edges(near, shallow).frame(NOMINAL) is None
    far = _finger(plain, NOMINAL, 0.018, DEPTH + reach + 0.01)
    assert edges(far, shallow).frame(NOMINAL) is not None
    assert edges(far, shallow).depth_cap(NOMINAL) is None
