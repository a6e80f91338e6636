"""The simulated scene: the Shadow hand on a movable arm, a table and one object per ADL.

The Shadow Dexterous Hand model (MJCF, meshes, 92 touch sensors) is the one shipped inside the
installed ``gymnasium-robotics`` wheel. We only read its XML and mesh files; we never import
``gymnasium_robotics`` (its package import prints warnings and its hand environment classes do
not work with current MuJoCo). The hand files are included into a scene of our own with
:class:`mujoco.MjSpec`, then edited:

* the hand is mounted in a "handshake" pose: fingers along world +x, palm facing world +y, thumb
  up, so upright objects standing on the table are grasped from the side;
* the forearm gets a roll hinge ``arm:roll`` (pronation/supination; the Shadow hand has no
  forearm rotation of its own) with a position actuator, which the environment treats as the 21st
  prosthesis actuator;
* the hand mount sits on two slide joints of an ``arm`` body, ``arm:reach`` (world y, toward
  the object) and ``arm:lift`` (world z), and turns about the forearm axis on ``arm:turn`` too.
  They stand for the user's own arm, moved by the episode script, not by the prosthesis.
  Every hand body is gravity-compensated (``gravcomp=1``) so the stiff arm servos only carry
  the object.

World frame: z up, the table top at :data:`TABLE_TOP_Z` metres. Objects are freejoint bodies
built from primitives, standing upright with their body origin at the centre of their base; the
objects not in use are parked on the floor far from the hand.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from shared_control.errors import SharedControlError, UnknownLabelError

__all__ = [
    "ADL_OBJECT_KEYWORDS",
    "OBJECTS",
    "TABLE_TOP_Z",
    "ObjectSpec",
    "SceneModel",
    "build_scene",
    "hand_asset_dir",
    "object_for_adl",
]

#: Height of the table top above the floor (m).
TABLE_TOP_Z = 0.40
#: Sliding friction of object-table contacts. Contact priorities (table 2 > objects 1 > hand 0)
#: make this value govern object-table contacts and the object's own friction govern
#: hand-object contacts (MuJoCo otherwise takes the larger of the two geoms' values, so an
#: object's friction below the hand's 1.0 had no effect).
TABLE_FRICTION = 1.0
#: Stiffness of the user's arm turn ``arm:turn`` (N*m/rad). It is in series with the
#: prosthesis's forearm roll (15 N*m/rad) and stands for the user's arm, which the reach and
#: lift servos hold stiff too (3000 N/m): the hand should give at the prosthesis's wrist, not
#: at the shoulder. At 40 N*m/rad the pair yielded under the grasp and contact loads and the
#: oracle lost a jar and a bulb episode that it wins without the joint.
USER_TURN_KP = 1000.0
#: Damping of ``arm:turn`` (N*m*s/rad); with :data:`USER_TURN_KP` and the hand's 0.02 kg*m^2
#: about the forearm axis the turn settles in about 0.05 s, slightly underdamped.
USER_TURN_DAMPING = 5.0
#: Height of the arm body (and palm centre, at lift 0) above the table top (m).
_ARM_BASE_Z = TABLE_TOP_Z
#: World position of the hand mount relative to the arm body; puts the palm centre near x = 0.
_MOUNT_POS = (-0.35, 0.0, 0.0)
#: Where parked (unused) objects wait on the floor: far along +x, 0.3 m apart.
_PARK_X0, _PARK_DX = 1.5, 0.3

# Handshake pose: columns are the mount's local axes in world coordinates
# (local x = thumb side -> world z, local -y = palm normal -> world +y, local z = fingers -> +x).
_MOUNT_ROT = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class ObjectSpec:
    """One graspable object, made of MuJoCo primitives.

    Attributes
    ----------
    name : str
        Body name (also the prefix of its geoms).
    geoms : tuple of dict
        Keyword arguments of each geom (``type``, ``size``, ``pos``, ``mass`` in kg,
        ``rgba``...), positions in the object frame (origin at the base centre, z up).
    grasp_height_m : float
        Height above the table of the part to grasp; the arm puts the palm centre there.
    grasp_x_m : float
        World x of the object's axis, relative to the palm centre (+x = toward the fingertips).
    near_face_m : float
        Distance from the object's axis to its surface facing the palm (m), for the reach.
    friction : float
        Sliding friction coefficient of every geom of the object.
    spin_friction_m : float
        Torsional friction of its contacts (m): the radius of the soft contact patch times the
        sliding friction. It resists the object turning about the contact normal.
    fixture : str or None
        A fixed body the activity puts the object into (``"socket"`` for the bulb), or None.
    unmodelled_parts : tuple of str
        Parts of the object the activity handles on their own but the stand-in lacks (the
        jar's cap is part of the jar). A carry stretch whose first sub-task names one of them
        carries nothing in the scene and is not scored (see :mod:`shared_control.sim.episode`).
    placed_upright : bool
        Whether putting the object down means standing it on its base (a mug, a jar); a comb,
        a toothbrush or a lace end laid on the table is put down too.
    kept_level : bool
        Whether the user carries the object as the hand took it, their own arm turning
        against the prosthesis's forearm roll while the forearm should be thumb up (a mug,
        which holds a drink; see :class:`shared_control.sim.UserArm`).
    table_rolling_m : tuple of float
        Per geom, the rolling friction of its contacts with the table (m: the lever arm of
        the normal force that resists rolling); a geom given 0 keeps the table's plain
        contact, and an empty tuple leaves all of them so. For a part rounder than the object
        it stands for (the toothbrush's capsule handle, where a real handle is flat), so that
        the object does not roll away once laid down.
    """

    name: str
    geoms: tuple[dict, ...]
    grasp_height_m: float
    grasp_x_m: float
    near_face_m: float
    friction: float = 1.0
    spin_friction_m: float = 0.01
    description: str = ""
    fixture: str | None = None
    unmodelled_parts: tuple[str, ...] = ()
    placed_upright: bool = False
    kept_level: bool = False
    table_rolling_m: tuple[float, ...] = ()


def _geom(kind: str, size, pos, mass: float, rgba) -> dict:
    """One primitive of an object: MuJoCo sizes (m), position in the object frame, mass (kg)."""
    return dict(type=kind, size=tuple(size), pos=tuple(pos), mass=mass, rgba=tuple(rgba))


def _cyl(r, hh, z, mass, rgba):
    return _geom("cylinder", (r, hh, 0), (0, 0, z), mass, rgba)


_GLASS = (0.95, 0.95, 0.7, 0.9)
_BLUE = (0.2, 0.45, 0.9, 1.0)
_GREY, _BLACK = (0.3, 0.3, 0.3, 1.0), (0.1, 0.1, 0.1, 1.0)

#: The objects, one per ADL of the paper's profile (stand-ins built from primitives).
OBJECTS: dict[str, ObjectSpec] = {
    o.name: o
    for o in (
        ObjectSpec(
            "jar",
            (
                _cyl(0.035, 0.055, 0.055, 0.08, (0.6, 0.8, 0.6, 0.9)),
                # The cap is no wider than the jar: a 2 mm lip was the first thing the open
                # thumb touched in the reach, and the closing thumb then tipped the jar over.
                _cyl(0.033, 0.012, 0.122, 0.02, (0.8, 0.2, 0.2, 1.0)),
            ),
            grasp_height_m=0.065,
            # Axis 30 mm toward the fingertips: the curled fingers then wrap the far side of
            # the jar and oppose the palm and thumb (with the axis at the palm centre only the
            # palm and thumb touched it and the jar slid out when lifted).
            grasp_x_m=0.03,
            near_face_m=0.035,
            # The palm pad and the four wrapped fingers press on the broad jar together, so
            # its contacts resist the jar pivoting about their normals far more than one soft
            # 1 cm patch. With 3 cm the lifted jar still pivoted out of the power grasp in 8 of
            # 12 whole-trial lifts (oracle, 6 trials x 2 seeds), 5 cm 5 of 12; with 6 cm 1 of
            # 24 (4 seeds).
            spin_friction_m=0.06,
            description="jar (cylinder r 35 mm, 11 cm tall, 100 g) with a red cap",
            # The cap is part of the jar: place_cap's stretch carries nothing in the scene.
            unmodelled_parts=("cap",),
            placed_upright=True,
        ),
        ObjectSpec(
            "cup",
            (
                _cyl(0.034, 0.055, 0.055, 0.12, _BLUE),
                # A large jug-style handle facing the palm (-y): a vertical bar hanging from a
                # broad top strut, 64 mm out from the wall. The curled fingers of the hook grip
                # pass between the bar and the wall, the strut rests on them (the load path of
                # a real hook grip) and the palm stops the bar from swinging in. The loop is
                # open at the bottom so that all four fingers fit under the strut.
                _geom("capsule", (0.006, 0.032, 0), (0, -0.098, 0.068), 0.01, _BLUE),
                _geom("box", (0.021, 0.034, 0.004), (0.015, -0.066, 0.104), 0.01, _BLUE),
            ),
            grasp_height_m=0.066,
            grasp_x_m=0.045,
            near_face_m=0.104,
            description="mug (cylinder r 34 mm, 11 cm tall, 140 g) with a large handle facing "
            "the palm (bar 64 mm out from the wall, broad top strut)",
            placed_upright=True,
            # A mug holds a drink: the user keeps it upright whatever the wrist's roll.
            kept_level=True,
        ),
        # Positional: name, geoms, grasp height, grasp x, near face (m).
        ObjectSpec("bulb", (_cyl(0.014, 0.016, 0.016, 0.04, (0.7, 0.7, 0.7, 1.0)),
                            _geom("sphere", (0.03, 0, 0), (0, 0, 0.058), 0.02, _GLASS)),
                   0.058, 0.035, 0.03,
                   description="light bulb (glass sphere r 30 mm on a metal base)",
                   fixture="socket"),
        ObjectSpec("comb", (_cyl(0.03, 0.004, 0.004, 0.03, _GREY),
                            _geom("box", (0.012, 0.004, 0.06), (0, 0, 0.068), 0.02, _BLACK),
                            _geom("box", (0.03, 0.003, 0.015), (0, 0, 0.143), 0.01, _BLACK)),
                   0.07, 0.045, 0.004,
                   description="comb stand-in (flat handle 24x8 mm upright on a small foot)"),
        ObjectSpec(
            "lace",
            (
                # The shoe itself is not modelled: the lace end (capsule r 5 mm) rises from a
                # small weighted foot that stands for the eyelet. Pinching it and pulling it up
                # by the lift height stands for pulling the lace tight. (A 150 g shoe box
                # lifted by its lace tilted about its far edge and slid out of the pinch.)
                _cyl(0.02, 0.004, 0.004, 0.02, (0.5, 0.3, 0.2, 1.0)),
                _geom("capsule", (0.005, 0.035, 0), (0, 0, 0.05), 0.005, (0.9, 0.9, 0.9, 1.0)),
            ),
            grasp_height_m=0.075,
            grasp_x_m=0.06,
            near_face_m=0.005,
            description="lace end (capsule r 5 mm, 7 cm) standing on a small foot (the eyelet)",
        ),
        ObjectSpec(
            "toothbrush",
            (
                _cyl(0.022, 0.004, 0.004, 0.03, _GREY),
                _geom("capsule", (0.014, 0.07, 0), (0, 0, 0.08), 0.02, (0.2, 0.8, 0.8, 1.0)),
            ),
            grasp_height_m=0.07,
            # 30 mm toward the fingertips: the handle lies in the crease of the fingers, where
            # l_grip's folded ring and little fingers clamp it against the hypothenar (the
            # little finger's metacarpal). Nearer the palm (at 15 mm the grip was lost before
            # the lift; at 20 mm with -2.4 mm of jitter, 4 of 4 users), the folding fingertips
            # push the handle along the palm out of the curl: the little fingertip's contact
            # normal turned from the palm normal to the wrist, the clamp decayed from 8 to 2 N
            # during the paste's `hold`, and the wrist flexion of raise_to_mouth threw the brush
            # out (oracle: 5 drops in 12 whole trials at 20 mm; 0 in 12 at 30 mm).
            grasp_x_m=0.03,
            near_face_m=0.014,
            description="toothbrush stand-in (built-up handle, capsule r 14 mm, on a small foot)",
            # A real handle is flat and lies still; the round capsule, laid down, rolled on
            # the table for seconds (up to 40 cm, off the edge). The foot too: lying, the
            # brush rests on its rim, which rolls like a wheel.
            table_rolling_m=(0.005, 0.005),
        ),
    )
}

#: ADL-name keywords -> object, tried in order (the first keyword found in the ADL name wins).
ADL_OBJECT_KEYWORDS: tuple[tuple[str, str], ...] = (
    ("jar", "jar"),
    ("cup", "cup"),
    ("drink", "cup"),
    ("bulb", "bulb"),
    ("light", "bulb"),
    ("comb", "comb"),
    ("hair", "comb"),
    ("lace", "lace"),
    ("shoe", "lace"),
    ("tooth", "toothbrush"),
    ("brush", "toothbrush"),
)


def object_for_adl(adl: str) -> str:
    """The object used for ``adl``: matched by keyword, else the jar (a generic cylinder).

    >>> object_for_adl("drink_from_cup"), object_for_adl("tie_shoelaces")
    ('cup', 'lace')
    """
    for key, obj in ADL_OBJECT_KEYWORDS:
        if key in adl:
            return obj
    return "jar"


def hand_asset_dir() -> Path:
    """The ``envs/assets`` directory of the installed gymnasium-robotics wheel.

    Found with :func:`importlib.util.find_spec`, which locates the package without importing it.

    Raises
    ------
    SharedControlError
        If gymnasium-robotics is not installed or its hand model files are missing.
    """
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise SharedControlError(
            "the Shadow hand model comes from the gymnasium-robotics package, which is not "
            "installed (pip install gymnasium-robotics==1.4.2)"
        )
    root = Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"
    missing = [p for p in (root / "hand" / "robot_touch_sensors_92.xml", root / "stls" / "hand")
               if not p.exists()]
    if missing:
        raise SharedControlError(f"gymnasium-robotics hand model incomplete: missing {missing}")
    return root


_INCLUDES = ("shared.xml", "shared_asset.xml", "robot_touch_sensors_92.xml",
             "shared_touch_sensors_92.xml")


def _scene_xml(root: Path) -> str:
    mesh = (root / "stls" / "hand").as_posix()
    tex = (root / "textures").as_posix()
    return f"""<mujoco model="shared_control_adl">
  <compiler angle="radian" meshdir="{mesh}" texturedir="{tex}"/>
  <option timestep="0.002" iterations="20" cone="elliptic" impratio="4"/>
  <include file="shared.xml"/>
  <include file="shared_touch_sensors_92.xml"/>
  <asset><include file="shared_asset.xml"/></asset>
  <visual><global offwidth="1280" offheight="960"/></visual>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 3" dir="-0.3 0.3 -1" diffuse="0.8 0.8 0.8"
           castshadow="false"/>
    <light name="fill" directional="true" pos="0 0 3" dir="0.3 0.5 -1" diffuse="0.3 0.3 0.3"
           castshadow="false"/>
    <geom name="floor" type="plane" size="3 3 0.1" rgba="0.35 0.35 0.38 1"/>
    <geom name="table" type="box" pos="0.05 0.2 {TABLE_TOP_Z - 0.02}" size="0.45 0.35 0.02"
          rgba="0.62 0.47 0.32 1" friction="{TABLE_FRICTION} 0.005 0.0001" priority="2"/>
    <body name="arm" pos="0 0 {_ARM_BASE_Z}" gravcomp="1">
      <joint name="arm:reach" type="slide" axis="0 1 0" range="-0.1 0.2" damping="150"/>
      <joint name="arm:lift" type="slide" axis="0 0 1" range="-0.05 0.4" damping="150"/>
      <geom type="sphere" size="0.01" contype="0" conaffinity="0" mass="1" group="3"/>
      <include file="robot_touch_sensors_92.xml"/>
      <camera name="grasp" mode="targetbody" target="robot0:palm" pos="0.23 0.29 0.15"
              fovy="45"/>
    </body>
    <camera name="front" pos="0.45 -0.45 0.72" xyaxes="0.707 0.707 0 -0.32 0.32 0.89"/>
    <camera name="side" pos="0.05 0.75 0.62" xyaxes="-1 0 0 0 -0.3 0.95"/>
    <camera name="top" pos="0.0 0.05 1.05" xyaxes="1 0 0 0 1 0"/>
  </worldbody>
</mujoco>"""


@dataclass
class SceneModel:
    """A compiled scene and the indices the environment needs.

    Attributes
    ----------
    model : mujoco.MjModel
    hand_actuators : ndarray of int
        The 20 Shadow hand actuators followed by ``arm:A_roll`` (21 prosthesis actuators).
    arm_actuators : dict
        ``{"reach": id, "lift": id, "turn": id}``: the user's-arm servos (not part of the
        action).
    object_bodies, object_qpos, object_dof : dict
        Per object name: body id, address of its 7 freejoint qpos, address of its 6 dofs.
    object_geoms : dict
        Per object name: array of its geom ids.
    hand_geoms : ndarray of int
        Collision geoms of the hand (for finger-object contacts).
    geom_finger : ndarray of int
        For every geom of the model, which hand part it belongs to (index into ``FINGERS``) or
        -1 for non-hand geoms.
    touch_sensors : ndarray of int
        Sensor ids of the 92 touch sensors, in model order.
    touch_finger : ndarray of int
        Hand part of each touch sensor (index into ``FINGERS``).
    """

    model: mujoco.MjModel
    hand_actuators: np.ndarray
    arm_actuators: dict[str, int]
    object_names: tuple[str, ...]
    object_bodies: dict[str, int]
    object_qpos: dict[str, int]
    object_dof: dict[str, int]
    object_geoms: dict[str, np.ndarray]
    hand_geoms: np.ndarray
    geom_finger: np.ndarray
    touch_sensors: np.ndarray
    touch_finger: np.ndarray
    palm_body: int
    table_geom: int
    park_pos: dict[str, np.ndarray] = field(default_factory=dict)
    socket_body: int = -1
    thread_eq: int = -1


#: Hand parts used to group contacts and touch sensors ("th" opposes the others).
FINGERS = ("ff", "mf", "rf", "lf", "th", "palm")


def _finger_of(name: str) -> int:
    n = name.removeprefix("robot0:").lower()
    for k, f in enumerate(FINGERS[:5]):
        if n.startswith(("c_" + f, "v_" + f, "ts_" + f, f)):
            return k
    return len(FINGERS) - 1  # palm, wrist, forearm, metacarpal


@lru_cache(maxsize=4)
def _compiled_spec_xml(objects: tuple[str, ...]) -> tuple[str, tuple[tuple[str, bytes], ...]]:
    root = hand_asset_dir()
    include = tuple((n, (root / "hand" / n).read_bytes()) for n in _INCLUDES)
    return _scene_xml(root), include


def build_scene(objects: tuple[str, ...] | None = None) -> SceneModel:
    """Compile the scene with the hand, the table and ``objects`` (default: all of them).

    Parameters
    ----------
    objects : tuple of str, optional
        Names in :data:`OBJECTS`; every object is in the model, parked on the floor until an
        episode places it in front of the palm.

    Returns
    -------
    SceneModel
    """
    names = tuple(OBJECTS) if objects is None else tuple(objects)
    unknown = [n for n in names if n not in OBJECTS]
    if unknown:
        raise UnknownLabelError(f"unknown scene objects {unknown}; known: {', '.join(OBJECTS)}")
    xml, include = _compiled_spec_xml(names)
    spec = mujoco.MjSpec.from_string(xml, include=dict(include))

    mount = spec.body("robot0:hand mount")
    mount.pos = list(_MOUNT_POS)

    mount.quat = Rotation.from_matrix(_MOUNT_ROT).as_quat(scalar_first=True).tolist()
    mount.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # drop the file's euler
    # Pronation/supination about the forearm axis (the mount's local z).
    mount.add_joint(name="arm:roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                    range=[-1.6, 1.6], damping=2.0, armature=0.01)
    # The user's own turn of the arm about the same axis (shoulder rotation with the elbow
    # extended), in series with the prosthesis's roll: not part of the action.
    mount.add_joint(name="arm:turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                    range=[-1.6, 1.6], damping=USER_TURN_DAMPING, armature=0.01)
    for body in spec.bodies:
        if body.name.startswith("robot0:"):
            body.gravcomp = 1.0
    # Touch-sensor boxes are drawn semi-transparent by the hand file; hide them (group 4).
    for site in spec.sites:
        if site.name.startswith("robot0:T_"):
            site.group = 4

    spec.add_actuator(name="arm:A_roll", target="arm:roll",
                      trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-1.6, 1.6], ctrllimited=1,
                      forcerange=[-6, 6], forcelimited=1, gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, gainprm=[15] + [0] * 9,
                      biasprm=[0, -15, -1.0] + [0] * 7)
    spec.add_actuator(name="arm:A_turn", target="arm:turn",
                      trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-1.6, 1.6], ctrllimited=1,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, gainprm=[USER_TURN_KP] + [0] * 9,
                      biasprm=[0, -USER_TURN_KP, 0] + [0] * 7)
    for joint, kp in (("arm:reach", 3000.0), ("arm:lift", 3000.0)):
        spec.add_actuator(name=joint.replace(":", ":A_"), target=joint,
                          trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-0.1, 0.4], ctrllimited=1,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, gainprm=[kp] + [0] * 9,
                          biasprm=[0, -kp, 0] + [0] * 7)

    park = {}
    for k, name in enumerate(names):
        o = OBJECTS[name]
        pos = np.array([_PARK_X0 + _PARK_DX * k, 0.5, 0.0])
        park[name] = pos
        body = spec.worldbody.add_body(name=name, pos=pos.tolist())
        body.add_freejoint(name=f"{name}:free")
        for g, geom in enumerate(o.geoms):
            kw = dict(geom)
            gtype = {"cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                     "box": mujoco.mjtGeom.mjGEOM_BOX,
                     "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
                     "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}[kw.pop("type")]
            size = list(kw.pop("size")) + [0] * 3
            body.add_geom(name=f"{name}:g{g}", type=gtype, size=size[:3],
                          pos=list(kw.pop("pos")), mass=kw.pop("mass"), rgba=list(kw.pop("rgba")),
                          friction=[o.friction, o.spin_friction_m, 0.001], condim=4,
                          # Object over hand (0), table (2) over object: a hand contact takes
                          # the object's friction (so a slippery object is slippery), a table
                          # contact the table's.
                          priority=1)
        body.add_site(name=f"{name}:grasp", pos=[0, 0, o.grasp_height_m], size=[0.004, 0, 0],
                      group=3)
        if any(o.table_rolling_m):
            _add_table_pairs(spec, name, o.table_rolling_m)
    if "bulb" in names:
        _add_socket(spec)
    model = spec.compile()
    return _index(model, names, park)


def _add_table_pairs(spec: mujoco.MjSpec, name: str, rolling_m: tuple[float, ...]) -> None:
    """Object-table contacts with rolling friction: explicit pairs in place of the default ones.

    The table's priority gives its contacts with the object the table's condim (3: no rolling
    friction). Explicit pairs keep the table's sliding friction, add torsional (5 mm) and
    rolling friction to the geoms given some (condim 6) and leave the object's contacts with
    the hand as they are; a geom given 0 gets the table's plain contact (condim 3). The
    object's contacts with the world body (table and floor) are excluded; one that falls off
    the table ends the episode anyway (``terminated``).
    """
    spec.add_exclude(bodyname1="world", bodyname2=name)
    for g, roll in enumerate(rolling_m):
        pair = spec.add_pair(name=f"{name}:table{g}", geomname1="table",
                             geomname2=f"{name}:g{g}")
        pair.condim = 6 if roll > 0 else 3
        pair.friction = [TABLE_FRICTION, TABLE_FRICTION, 0.005, roll or 0.0001, roll or 0.0001]


#: Drawn size of the socket's fitting around the bulb's base (m): radius, half-height.
_SOCKET_SHELL = (0.019, 0.017)


def _add_socket(spec: mujoco.MjSpec) -> None:
    """The bulb's socket: a fixed fitting and the thread that holds a bulb put into it.

    The fitting is drawn only (no contacts): its origin is the point the bulb's base must reach
    (the environment moves it above the bulb's spot at every reset). The thread is a weld
    between the fitting and the bulb, off until the environment engages it.
    """
    body = spec.worldbody.add_body(name="socket", pos=[_PARK_X0, -0.5, 0.0])
    brass, white = (0.75, 0.6, 0.3, 0.6), (0.9, 0.9, 0.85, 1.0)
    # A collar around the base and a stem down to the table behind the bulb's path (world +y,
    # beyond the glass): a desk-lamp fitting. Drawn translucent so the base stays visible.
    for kind, size, pos, rgba in (
            (mujoco.mjtGeom.mjGEOM_CYLINDER, [*_SOCKET_SHELL, 0], [0, 0, _SOCKET_SHELL[1]],
             brass),
            (mujoco.mjtGeom.mjGEOM_BOX, [0.004, 0.025, 0.004], [0, 0.04, 0.03], white),
            (mujoco.mjtGeom.mjGEOM_CYLINDER, [0.004, 0.06, 0], [0, 0.065, -0.03], white)):
        body.add_geom(type=kind, size=size, pos=pos, rgba=list(rgba), contype=0,
                      conaffinity=0, mass=0.01)
    # Stiffer than the default weld (time constant 0.02 s): a thread does not give way to the
    # twisting fingers.
    spec.add_equality(name="bulb:thread", type=mujoco.mjtEq.mjEQ_WELD, name1="socket",
                      name2="bulb", objtype=mujoco.mjtObj.mjOBJ_BODY, active=False,
                      solref=[0.005, 1.0])


def _index(model: mujoco.MjModel, names: tuple[str, ...], park: dict) -> SceneModel:
    def aid(n):
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n)

    hand_act = [i for i in range(model.nu) if model.actuator(i).name.startswith("robot0:A_")]
    hand_act.append(aid("arm:A_roll"))
    bodies, qpos, dof, geoms = {}, {}, {}, {}
    for n in names:
        b = model.body(n).id
        j = model.joint(f"{n}:free").id
        bodies[n], qpos[n], dof[n] = b, int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])
        geoms[n] = np.flatnonzero(model.geom_bodyid == b)
    geom_finger = np.full(model.ngeom, -1, dtype=np.int64)
    hand = []
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name.startswith("robot0:C_"):
            geom_finger[g] = _finger_of(name)
            hand.append(g)
    touch = [s for s in range(model.nsensor)
             if model.sensor_type[s] == mujoco.mjtSensor.mjSENS_TOUCH
             and model.sensor(s).name.startswith("robot0:TS_")]
    touch_finger = np.array([_finger_of(model.sensor(s).name) for s in touch], dtype=np.int64)
    return SceneModel(
        model=model,
        hand_actuators=np.array(hand_act, dtype=np.int64),
        arm_actuators={"reach": aid("arm:A_reach"), "lift": aid("arm:A_lift"),
                       "turn": aid("arm:A_turn")},
        object_names=names,
        object_bodies=bodies,
        object_qpos=qpos,
        object_dof=dof,
        object_geoms=geoms,
        hand_geoms=np.array(hand, dtype=np.int64),
        geom_finger=geom_finger,
        touch_sensors=np.array(touch, dtype=np.int64),
        touch_finger=touch_finger,
        palm_body=model.body("robot0:palm").id,
        table_geom=model.geom("table").id,
        park_pos=park,
        socket_body=(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "socket")),
        thread_eq=(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, "bulb:thread")),
    )
