"""Human bodies: the default person, or one scaled from stature by an anthropometric table.

A scaled person is built from ``models/jarvis_human/human.xml`` (its joints, actuators, sites
and names, which the rest of the code refers to) with every length set from the stature ``H``
[m] by the segment-length fractions of Drillis & Contini (1966), as tabulated in Winter,
*Biomechanics and Motor Control of Human Movement* (4th ed., 2009), Fig. 4.1
(:data:`DRILLIS_CONTINI`), and segment masses from Dempster's table in Winter's Table 4.1
(:data:`DEMPSTER_MASS`). A scaled person also has the other arm (hanging, not scripted) and a
hand with a palm, a thumb and four fingers: thumb and index pinch the board's near edge, the
middle, ring and little fingers are curled under it.

Handedness mirrors the person about its sagittal plane: the scripted (offering) arm, its pinch
and the other arm swap sides. The names stay those of the offering arm (``human/elbow`` is the
elbow of the arm that holds the board, whichever side it is on); a scaled person's other arm
is ``human/idle_*``. The model carries its handedness as the custom text ``handedness``.

A scaled person stands (the default) or sits (``posture="seated"``) on a stool at the
workbench: the upper body (torso, neck, head, both arms) is lowered by standing minus sitting
shoulder height, the legs become thighs on the seat and shanks down to the floor, and the stool
is part of the person's model (:func:`seated_dimensions`, :data:`SEATED_FRACTIONS`).

The person's frame: feet at the origin on the floor, facing +x, left +y, up +z (seated: the
origin is the floor point below the torso's centre; the feet are under the knees in front).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np

from models import human_xml

__all__ = [
    "DEMPSTER_MASS",
    "DRILLIS_CONTINI",
    "HANDEDNESS",
    "POSTURES",
    "SEATED_FRACTIONS",
    "SHOE_ALLOWANCE_M",
    "BodyDimensions",
    "SeatedDimensions",
    "body_dimensions",
    "default_seat_height_m",
    "human_spec",
    "mirror_spec",
    "model_handedness",
    "model_posture",
    "seated_dimensions",
]

HANDEDNESS = ("right", "left")
POSTURES = ("standing", "seated")

#: Segment lengths and landmark heights as fractions of stature, Drillis & Contini (1966) as
#: tabulated in Winter (2009), Fig. 4.1 "Body segment lengths expressed as a fraction of body
#: height H". Heights are above the floor, standing, arms hanging.
DRILLIS_CONTINI: dict[str, float] = {
    "head_top_height": 1.000,
    "chin_height": 0.870,
    "shoulder_height": 0.818,
    "elbow_height": 0.630,
    "hip_height": 0.530,  # greater trochanter
    "wrist_height": 0.485,
    "fingertip_height": 0.377,
    "shoulder_width": 0.259,  # biacromial
    "hip_width": 0.191,
    "upper_arm_length": 0.186,
    "forearm_length": 0.146,
    "hand_length": 0.108,
}

#: Segment mass [fraction of body mass] and centre of mass [fraction of segment length from the
#: proximal joint], Dempster (1955) via Winter (2009), Table 4.1.
DEMPSTER_MASS: dict[str, tuple[float, float]] = {
    "upper_arm": (0.028, 0.436),
    "forearm": (0.016, 0.430),
    "hand": (0.006, 0.506),
}

#: Radius of gyration about the segment's centre of mass [fraction of segment length],
#: Winter (2009), Table 4.1.
_GYRATION = {"upper_arm": 0.322, "forearm": 0.303, "hand": 0.297}

#: Body mass index [kg/m^2] used for the body mass (only the arm's masses depend on it, and the
#: arm's servos compensate gravity): about the adult mean (WHO global estimates, ~24-26).
BMI_KG_M2 = 24.0

#: Girths and depths are not in Drillis & Contini's figure. These fractions of stature are
#: approximations to adult means (arm circumferences about 30 cm and 26 cm, chest depth about
#: 24 cm at 1.72 m, as in ANSUR II, Gordon et al. 2014), chosen so that a 1.72 m person's arm
#: radii equal the default person's (0.045 m, 0.035 m).
GIRTH_FRACTIONS: dict[str, float] = {
    "upper_arm_radius": 0.026,
    "forearm_radius": 0.020,
    "torso_half_depth": 0.065,
    "legs_half_depth": 0.055,
    "neck_radius": 0.030,
}

#: The hand as fractions of hand length (wrist crease to the tip of the middle finger): palm
#: length 0.57, breadth at the metacarpals 0.45, thickness 0.15, finger radius 0.045, finger
#: segment lengths (proximal phalanx 0.25, middle + distal 0.22, thumb beyond its MCP 0.33);
#: approximations to the adult hand proportions in Buryanov & Kotiuk (2010), "Proportions of
#: hand segments", Int. J. Morphol. 28(3).
HAND_FRACTIONS: dict[str, float] = {
    "palm_length": 0.57,
    "palm_breadth": 0.45,
    "palm_thickness": 0.15,
    "finger_radius": 0.045,
    "proximal_phalanx": 0.25,
    "distal_phalanges": 0.22,
    "thumb": 0.33,
}

#: Seated dimensions as fractions of stature: the 50th-percentile British adults (19-65 years)
#: of Pheasant & Haslegrave, *Bodyspace* (3rd ed., 2006), Table 10.1 (the same ratio-scaled
#: table as in its Ch. 2 definitions), each divided by that table's 50th-percentile stature
#: (men 1740 mm, women 1610 mm) and the two sexes averaged where both are used:
#:
#: * ``sitting_shoulder_height``: seat surface to acromion, 595 / 1740 and 555 / 1610 -> 0.343;
#: * ``sitting_height``: seat surface to crown, 910 / 1740 and 850 / 1610 -> 0.525 (only a
#:   check: lowering the standing head by the shoulders' drop puts the crown within 0.1 % of H
#:   of it, since Drillis & Contini's crown-to-acromion 1 - 0.818 = 0.182 = 0.525 - 0.343);
#: * ``popliteal_height``: floor to the underside of the knee, 440 / 1740 and 400 / 1610 -> 0.251;
#: * ``thigh_thickness``: seat surface to the top of the thigh, men 160 / 1740 -> 0.092;
#: * ``buttock_knee_length``: back of the buttocks to the front of the knee, 595 / 1740 and
#:   570 / 1610 -> 0.348;
#: * ``buttock_popliteal_length``: back of the buttocks to the back of the knee, 495 / 1740 and
#:   480 / 1610 -> 0.291;
#: * ``hip_breadth_sitting``: 360 / 1740 and 370 / 1610 -> 0.218.
SEATED_FRACTIONS: dict[str, float] = {
    "sitting_shoulder_height": 0.343,
    "sitting_height": 0.525,
    "popliteal_height": 0.251,
    "thigh_thickness": 0.092,
    "buttock_knee_length": 0.348,
    "buttock_popliteal_length": 0.291,
    "hip_breadth_sitting": 0.218,
}

#: Shoe allowance [m] added to a seat height set to popliteal height, so that the feet rest
#: flat on the floor (Pheasant & Haslegrave 2006, Ch. 2 and Ch. 5: 25 mm for men's shoes).
SHOE_ALLOWANCE_M = 0.025

#: The stool's seat: a disc whose diameter is the sitter's sitting hip breadth (a round
#: workbench stool, no wider than the hips, so the hanging other arm clears it), 40 mm thick,
#: on a column of this radius [m] to the floor.
_SEAT_THICKNESS_M = 0.04
_COLUMN_RADIUS_M = 0.025

#: The board's near edge is pinched this far [m, fraction of hand length] beyond the knuckles.
_PINCH_BEYOND_KNUCKLES = 0.08


@dataclass(frozen=True)
class BodyDimensions:
    """A person's dimensions [m, kg] from stature ``stature_m`` (see :func:`body_dimensions`)."""

    stature_m: float
    mass_kg: float
    shoulder_height_m: float
    shoulder_half_width_m: float
    upper_arm_m: float
    forearm_m: float
    hand_m: float
    hip_height_m: float
    hip_half_width_m: float
    chin_height_m: float
    upper_arm_radius_m: float
    forearm_radius_m: float
    torso_half_depth_m: float
    legs_half_depth_m: float
    neck_radius_m: float

    @property
    def head_radius_m(self) -> float:
        """Half the chin-to-crown height: the head sphere's top is at the stature."""
        return 0.5 * (self.stature_m - self.chin_height_m)


def body_dimensions(stature_m: float) -> BodyDimensions:
    """Dimensions of a person ``stature_m`` tall [m], by :data:`DRILLIS_CONTINI`."""
    h = float(stature_m)
    f, g = DRILLIS_CONTINI, GIRTH_FRACTIONS
    return BodyDimensions(
        stature_m=h,
        mass_kg=BMI_KG_M2 * h * h,
        shoulder_height_m=f["shoulder_height"] * h,
        shoulder_half_width_m=0.5 * f["shoulder_width"] * h,
        upper_arm_m=f["upper_arm_length"] * h,
        forearm_m=f["forearm_length"] * h,
        hand_m=f["hand_length"] * h,
        hip_height_m=f["hip_height"] * h,
        hip_half_width_m=0.5 * f["hip_width"] * h,
        chin_height_m=f["chin_height"] * h,
        upper_arm_radius_m=g["upper_arm_radius"] * h,
        forearm_radius_m=g["forearm_radius"] * h,
        torso_half_depth_m=g["torso_half_depth"] * h,
        legs_half_depth_m=g["legs_half_depth"] * h,
        neck_radius_m=g["neck_radius"] * h,
    )


@dataclass(frozen=True)
class SeatedDimensions:
    """A seated person's dimensions [m] (see :func:`seated_dimensions`); heights above the
    floor, lengths along the person's forward axis from the back of the buttocks."""

    seat_height_m: float
    shoulder_height_m: float
    drop_m: float  # standing minus seated shoulder (acromion) height
    thigh_thickness_m: float
    buttock_knee_m: float
    buttock_popliteal_m: float
    popliteal_height_m: float
    seat_radius_m: float

    @property
    def thigh_top_m(self) -> float:
        """Height of the top of the thighs above the floor: the clearance a bench must give."""
        return self.seat_height_m + self.thigh_thickness_m


def default_seat_height_m(stature_m: float) -> float:
    """The seat height [m] of a chair adjusted to its sitter: popliteal height plus the shoe
    allowance (feet flat on the floor; Pheasant & Haslegrave 2006)."""
    return SEATED_FRACTIONS["popliteal_height"] * float(stature_m) + SHOE_ALLOWANCE_M


def seated_dimensions(stature_m: float, seat_height_m: float | None = None) -> SeatedDimensions:
    """Dimensions of a person ``stature_m`` tall [m] sitting on a seat ``seat_height_m`` [m]
    above the floor (None: :func:`default_seat_height_m`), by :data:`SEATED_FRACTIONS`.

    At a 0.75 m bench (top slab 40 mm thick) the default seat puts the thighs' top at
    0.343 H + 0.025 m for H = 1.55-1.95 m: 0.56-0.70 m, under the slab's 0.71 m underside.
    """
    h = float(stature_m)
    f = SEATED_FRACTIONS
    seat = default_seat_height_m(h) if seat_height_m is None else float(seat_height_m)
    shoulder = seat + f["sitting_shoulder_height"] * h
    return SeatedDimensions(
        seat_height_m=seat,
        shoulder_height_m=shoulder,
        drop_m=DRILLIS_CONTINI["shoulder_height"] * h - shoulder,
        thigh_thickness_m=f["thigh_thickness"] * h,
        buttock_knee_m=f["buttock_knee_length"] * h,
        buttock_popliteal_m=f["buttock_popliteal_length"] * h,
        popliteal_height_m=f["popliteal_height"] * h,
        seat_radius_m=0.5 * f["hip_breadth_sitting"] * h,
    )


def _set_inertial(body: mujoco.MjsBody, segment: str, length: float, mass_kg: float) -> None:
    frac, com = DEMPSTER_MASS[segment]
    m = frac * mass_kg
    i_t = m * (_GYRATION[segment] * length) ** 2
    body.mass = m
    body.ipos = [0.0, 0.0, -com * length]
    body.inertia = [i_t, i_t, 0.2 * i_t]
    body.explicitinertial = True


def _collision(g: mujoco.MjsGeom) -> None:
    g.group, g.contype, g.conaffinity = 1, 1, 1
    g.material = "skin"


def _hand_geoms(spec: mujoco.MjSpec, hand: mujoco.MjsBody, hl: float) -> None:
    """Palm, thumb and fingers of a right hand in the hand frame: z along the forearm (distal
    is -z), x toward the thumb (up when offering), +y palmar. The board lies in the plane
    x = ``x_b``, its near edge at the knuckles, pinched at the ``grip`` site."""
    f = HAND_FRACTIONS
    pl, pb, pt = f["palm_length"] * hl, f["palm_breadth"] * hl, f["palm_thickness"] * hl
    rf = f["finger_radius"] * hl
    x_b = 0.5 * pb  # the board plane: along the palm's radial edge (the thumb-index web)
    palm = hand.add_geom(
        name="palm_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * pb - 0.5 * rf, 0.5 * pt, 0.5 * pl],
        pos=[-0.5 * rf, 0.0, -0.5 * pl],
    )
    _collision(palm)
    z_grip = -pl - _PINCH_BEYOND_KNUCKLES * hl
    grip = np.array([x_b, 0.0, z_grip])

    def cap(name: str, a: list[float], b: list[float], r: float = rf) -> None:
        g = hand.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0, 0])
        g.fromto = [*a, *b]
        _collision(g)

    # Thumb: metacarpal from the base of the palm up past the board's near edge, then the
    # phalanges lying on the board, the pad on the grip point.
    rt = 1.1 * rf
    mcp_t = [x_b + rt, 0.25 * pt, -0.55 * pl]
    cap("thumb_base_geom", [0.2 * pb, 0.45 * pt, -0.15 * pl], mcp_t, rt)
    cap("thumb_geom", mcp_t, [x_b + rt, 0.0, z_grip - 0.3 * rt], rt)
    # Index: proximal phalanx from its knuckle under the board, middle and distal phalanges
    # under the grip point (opposing the thumb) and curling down.
    pip = [x_b - rf, 0.0, z_grip - 0.5 * rf]
    cap("index_geom", [x_b - 1.2 * rf, 0.1 * pt, -pl], pip)
    dist = f["distal_phalanges"] * hl
    cap("fingers_geom", pip, [pip[0] - 0.8 * dist, 0.25 * pt, pip[2] - 0.45 * dist])
    # Middle, ring, little: knuckles below the index, curled into the palm (under the board).
    prox = f["proximal_phalanx"] * hl
    for k, (name, scale) in enumerate((("middle", 1.0), ("ring", 0.95), ("little", 0.8)), 1):
        x = x_b - rf - k * 0.28 * pb
        if x - rf < -0.5 * pb:
            x = -0.5 * pb + rf
        mcp = np.array([x, 0.1 * pt, -pl + 0.05 * (k - 1) * pl])
        p = mcp + scale * prox * np.array([0.0, 0.6, -0.8])  # proximal phalanx, flexed
        tip = p + scale * dist * np.array([0.0, 0.7, 0.7])  # middle + distal, curled back
        cap(f"{name}_geom", list(mcp), list(p), 0.95 * rf)
        cap(f"{name}_tip_geom", list(p), list(tip), 0.9 * rf)
    spec.site("hand").pos = [-0.5 * rf, 0.0, -0.5 * pl]
    spec.site("grip").pos = grip.tolist()


def _idle_arm(spec: mujoco.MjSpec, torso: mujoco.MjsBody, d: BodyDimensions) -> None:
    """The other arm, hanging at the person's left (for a right-hander), not scripted."""
    arm = torso.add_body(name="idle_arm", pos=[0.0, d.shoulder_half_width_m, d.shoulder_height_m])
    abduct = math.radians(4.0)
    down = np.array([0.0, math.sin(abduct), -math.cos(abduct)])
    elbow = d.upper_arm_m * down
    wrist = elbow + d.forearm_m * np.array([0.0, 0.0, -1.0])
    hl = d.hand_m
    palm_c = wrist + np.array([0.0, 0.0, -0.285 * hl])
    f0, f1 = wrist + np.array([0.0, 0.0, -0.55 * hl]), wrist + np.array([0.0, 0.0, -0.85 * hl])
    for name, a, b, r in (
        ("idle_upper_arm_geom", np.zeros(3), elbow, d.upper_arm_radius_m),
        ("idle_forearm_geom", elbow, wrist, d.forearm_radius_m),
        ("idle_fingers_geom", f0, f1, 0.05 * hl),
    ):
        g = arm.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0, 0])
        g.fromto = [*map(float, a), *map(float, b)]
        _collision(g)
    f = HAND_FRACTIONS
    palm = arm.add_geom(
        name="idle_palm_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * f["palm_breadth"] * hl, 0.5 * f["palm_thickness"] * hl, 0.5 * 0.57 * hl],
        pos=palm_c.tolist(),
    )
    _collision(palm)
    arm.add_site(name="idle_elbow", pos=elbow.tolist())
    arm.add_site(name="idle_hand", pos=palm_c.tolist())
    for g in arm.geoms:
        if g.name.endswith("upper_arm_geom") or g.name.endswith("forearm_geom"):
            g.material = "shirt" if "upper" in g.name else "skin"


def _seat(spec: mujoco.MjSpec, d: BodyDimensions, s: SeatedDimensions) -> None:
    """Sit the standing scaled person ``spec`` down: lower the upper body by ``s.drop_m``, make
    the legs thighs on the seat and shanks to the floor, and add the stool under them."""
    drop = s.drop_m
    for body in ("upper_arm", "idle_arm"):
        b = spec.body(body)
        b.pos = [b.pos[0], b.pos[1], b.pos[2] - drop]
    g = spec.geom("torso_geom")
    top = g.pos[2] + g.size[2] - drop
    g.size = [g.size[0], g.size[1], 0.5 * (top - s.seat_height_m)]
    g.pos = [0.0, 0.0, 0.5 * (top + s.seat_height_m)]
    g = spec.geom("head_geom")
    g.pos = [g.pos[0], g.pos[1], g.pos[2] - drop]
    site = spec.site("head")
    site.pos = [site.pos[0], site.pos[1], site.pos[2] - drop]
    neck = spec.geom("neck_geom")
    a = np.array(neck.fromto, dtype=float)
    a[[2, 5]] -= drop
    neck.fromto = a.tolist()
    # Thighs: from the back of the buttocks (the torso's back) to the front of the knees, on
    # the seat, as thick as the thigh; shanks: from the back of the knee down to the floor.
    back = -d.torso_half_depth_m
    knee_front = back + s.buttock_knee_m
    g = spec.geom("legs_geom")
    g.size = [0.5 * s.buttock_knee_m, d.hip_half_width_m, 0.5 * s.thigh_thickness_m]
    g.pos = [back + 0.5 * s.buttock_knee_m, 0.0, s.seat_height_m + 0.5 * s.thigh_thickness_m]
    torso = spec.body("torso")
    shank_depth = knee_front - (back + s.buttock_popliteal_m)  # the knee's depth
    shanks = torso.add_geom(
        name="shanks_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * shank_depth, d.hip_half_width_m, 0.5 * s.seat_height_m],
        pos=[knee_front - 0.5 * shank_depth, 0.0, 0.5 * s.seat_height_m],
    )
    _collision(shanks)
    shanks.material = "shirt"
    # The stool: its seat's back edge under the back of the buttocks.
    spec.add_material(name="stool", rgba=[0.2, 0.2, 0.22, 1.0])
    centre_x = back + s.seat_radius_m
    seat = torso.add_geom(
        name="stool_seat_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[s.seat_radius_m, 0.5 * _SEAT_THICKNESS_M, 0],
        pos=[centre_x, 0.0, s.seat_height_m - 0.5 * _SEAT_THICKNESS_M],
    )
    column = torso.add_geom(
        name="stool_column_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[_COLUMN_RADIUS_M, 0.5 * (s.seat_height_m - _SEAT_THICKNESS_M), 0],
        pos=[centre_x, 0.0, 0.5 * (s.seat_height_m - _SEAT_THICKNESS_M)],
    )
    for g in (seat, column):
        _collision(g)
        g.material = "stool"
    spec.add_text(name="posture", data="seated")


def _scaled_spec(stature_m: float) -> mujoco.MjSpec:
    d = body_dimensions(stature_m)
    spec = mujoco.MjSpec.from_file(str(human_xml()))
    torso = spec.body("torso")
    half_w = d.shoulder_half_width_m - 1.15 * d.upper_arm_radius_m
    top = d.shoulder_height_m + 0.5 * d.upper_arm_radius_m
    g = spec.geom("torso_geom")
    g.size = [d.torso_half_depth_m, half_w, 0.5 * (top - d.hip_height_m)]
    g.pos = [0.0, 0.0, 0.5 * (top + d.hip_height_m)]
    g = spec.geom("legs_geom")
    g.size = [d.legs_half_depth_m, d.hip_half_width_m, 0.5 * d.hip_height_m]
    g.pos = [0.0, 0.0, 0.5 * d.hip_height_m]
    head_z = d.stature_m - d.head_radius_m
    g = spec.geom("head_geom")
    g.size = [d.head_radius_m, 0, 0]
    g.pos = [0.0, 0.0, head_z]
    spec.site("head").pos = [0.0, 0.0, head_z]
    neck = torso.add_geom(name="neck_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE)
    neck.size = [d.neck_radius_m, 0, 0]
    neck.fromto = [0.0, 0.0, top, 0.0, 0.0, d.chin_height_m]
    _collision(neck)

    upper = spec.body("upper_arm")
    upper.pos = [0.0, -d.shoulder_half_width_m, d.shoulder_height_m]
    _set_inertial(upper, "upper_arm", d.upper_arm_m, d.mass_kg)
    g = spec.geom("upper_arm_geom")
    g.size = [d.upper_arm_radius_m, 0, 0]
    g.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -d.upper_arm_m]
    fore = spec.body("forearm")
    fore.pos = [0.0, 0.0, -d.upper_arm_m]
    _set_inertial(fore, "forearm", d.forearm_m, d.mass_kg)
    g = spec.geom("forearm_geom")
    g.size = [d.forearm_radius_m, 0, 0]
    g.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, -d.forearm_m]
    hand = spec.body("hand")
    hand.pos = [0.0, 0.0, -d.forearm_m]
    _set_inertial(hand, "hand", d.hand_m, d.mass_kg)
    for name in ("palm_geom", "thumb_geom", "fingers_geom"):
        spec.delete(spec.geom(name))
    _hand_geoms(spec, hand, d.hand_m)
    _idle_arm(spec, torso, d)
    for body in ("upper_arm", "forearm", "hand"):
        exclude = spec.add_exclude()
        exclude.bodyname1, exclude.bodyname2 = "idle_arm", body
    return spec


def _mirror_vec(v: np.ndarray) -> list[float]:
    out = np.array(v, dtype=float)
    out[1::3] *= -1.0
    return out.tolist()


def _mirror_quat(q: np.ndarray) -> list[float]:
    w, x, y, z = (float(v) for v in q)
    return [w, -x, y, -z]


def mirror_spec(spec: mujoco.MjSpec) -> None:
    """Mirror a model about its x-z plane (y -> -y) in place, keeping every frame proper.

    A reflection M = diag(1, -1, 1) maps a rotation R to M R M: quaternions (w, x, y, z)
    become (w, -x, y, -z) and joint axes (a, b, c) become (-a, b, -c), so the same joint
    angles give the mirrored pose.
    """
    for body in spec.bodies:
        if body.name == "world":
            continue
        body.pos = _mirror_vec(body.pos)
        body.quat = _mirror_quat(body.quat)
        body.ipos = _mirror_vec(body.ipos)
        body.iquat = _mirror_quat(body.iquat)
    for g in spec.geoms:
        g.pos = _mirror_vec(g.pos)
        g.quat = _mirror_quat(g.quat)
        if not np.isnan(g.fromto[0]):
            g.fromto = _mirror_vec(g.fromto)
    for s in spec.sites:
        s.pos = _mirror_vec(s.pos)
        s.quat = _mirror_quat(s.quat)
    for j in spec.joints:
        a = np.array(j.axis, dtype=float)
        j.axis = [-a[0], a[1], -a[2]]
        j.pos = _mirror_vec(j.pos)


def human_spec(
    stature_m: float | None = None,
    handedness: Literal["right", "left"] = "right",
    posture: Literal["standing", "seated"] = "standing",
    seat_height_m: float | None = None,
) -> mujoco.MjSpec:
    """The person's model: the default (``stature_m`` None: ``human.xml`` unchanged) or one
    scaled to ``stature_m`` [m], standing or seated on a stool ``seat_height_m`` [m] high
    (None: adjusted to the sitter, :func:`default_seat_height_m`); mirrored for a
    left-hander. A seated person needs a stature (the sitting fractions scale with it)."""
    if handedness not in HANDEDNESS:
        raise ValueError(f"handedness must be one of {HANDEDNESS}; got {handedness!r}")
    if posture not in POSTURES:
        raise ValueError(f"posture must be one of {POSTURES}; got {posture!r}")
    if posture == "seated" and stature_m is None:
        raise ValueError("posture 'seated' needs a stature_m [m] (the default person stands)")
    if seat_height_m is not None and posture != "seated":
        raise ValueError(f"seat_height_m is for posture 'seated' only; posture is {posture!r}")
    spec = (
        mujoco.MjSpec.from_file(str(human_xml())) if stature_m is None else _scaled_spec(stature_m)
    )
    if posture == "seated":
        assert stature_m is not None
        _seat(spec, body_dimensions(stature_m), seated_dimensions(stature_m, seat_height_m))
    if handedness == "left":
        mirror_spec(spec)
    if stature_m is not None or handedness != "right":
        spec.add_text(name="handedness", data=handedness)
    return spec


def _model_text(model: mujoco.MjModel, key: str, prefix: str, default: str) -> str:
    """The text element ``key`` (or ``prefix + key``) a compiled model's person carries."""
    for i in range(model.ntext):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_TEXT, i)
        if name in (f"{prefix}{key}", key):
            adr, size = model.text_adr[i], model.text_size[i]
            return bytes(model.text_data[adr : adr + size - 1]).decode()
    return default


def model_posture(model: mujoco.MjModel, prefix: str = "human/") -> str:
    """The posture a compiled model's person was built with (``standing`` by default)."""
    return _model_text(model, "posture", prefix, "standing")


def model_handedness(model: mujoco.MjModel, prefix: str = "human/") -> str:
    """The handedness a compiled model's person was built with (``right`` by default)."""
    return _model_text(model, "handedness", prefix, "right")
