"""The grasp as a set: every pinch of the board's far edge the 2F-85 can make, and a choice.

A parallel gripper pinching a thin board's edge has a family of equally good grasps. A
*member* of the set is ``(angle, offset, flip)`` (:mod:`planner.grasp_set.members`):

* ``angle`` [rad]: the approach direction turned within the board plane, about the board
  normal, from the perceived grasp z (elbow → hand in the plane, from the person toward the
  robot); the member's grasp z is ``d = cos(angle) z + sin(angle) y``.
* ``offset`` in [-1, 1]: where along the edge facing ``d`` the pads go, as a fraction of the
  half-length of that edge left once the pads (``pad_half_width_m``) fit on it.
* ``flip`` (+1 / -1): the 2F-85's 180° symmetry about its approach axis (the fingers swap):
  the member's grasp x is ``flip`` times the board normal.

Three jobs, one module each:

* :class:`BoardEdges` (:mod:`~planner.grasp_set.edges`) computes a member's grasp frame from the
  perceived board points: a valid pinch only where the board's material spans the whole pad
  width at the edge and nothing else lies where the pads close;
* :class:`GraspSetSearch` (:mod:`~planner.grasp_set.search`) scores members with a short
  damped-least-squares IK on the planning model and drops those out of reach, near the person
  or inside perception's hand sphere;
* :class:`GraspChooser` (:mod:`~planner.grasp_set.chooser`) keeps the choice stable, cycle
  after cycle.

Their tuning is one config section, :class:`GraspSetConfig` (``ControllerConfig.grasp_set``);
the gripper's measured geometry is in :mod:`planner.gripper`.
"""

from planner.grasp_set.chooser import GraspChooser
from planner.grasp_set.config import GraspSetConfig
from planner.grasp_set.edges import BoardEdges
from planner.grasp_set.members import GraspMember, members_of, nearest_turns, wrist_flipped
from planner.grasp_set.search import GraspSetSearch, MemberScore

__all__ = [
    "BoardEdges",
    "GraspChooser",
    "GraspMember",
    "GraspSetConfig",
    "GraspSetSearch",
    "MemberScore",
    "members_of",
    "nearest_turns",
    "wrist_flipped",
]
