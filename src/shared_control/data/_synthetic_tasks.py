"""How each sub-task of a profile is performed, for the synthetic twin.

Every (ADL, sub-task) gets a :class:`SubtaskModel`: movement, forearm posture, contact, grip and
the synergy mixes its EMG is made of. The profile's generator hints (``motion``, ``posture``,
``contact``, ``grip``, ``duration_s``) are used when present; otherwise the name is read for
keywords (``reach``, ``grasp``, ``twist`` ...) and whatever is still unknown is drawn from a
generator seeded by a hash of ``(adl, subtask)``. These are properties of the task, the same for
every subject and seed; subject and trial variation is added by the renderer.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from shared_control.data._synthetic_anatomy import N_SYNERGIES
from shared_control.data._vocabulary import HINT_MOTIONS, HINT_POSTURES

__all__ = [
    "ADLModel",
    "SubtaskModel",
    "build_models",
    "name_words",
    "task_rng",
]

# synergy indices (see _synthetic_anatomy.SYNERGY_NAMES)
GRIP, OPEN, PINCH, WRIST, PRONATE, SUPINATE = range(6)

#: Peak tonic activity of the gesture an ADL keeps (fraction of a full activation).
TONIC_LEVEL = 1.0

RHYTHMIC = frozenset({"twist", "sweep", "fine"})

#: posture -> (forearm pitch rad, forearm roll rad); roll 0 = palm down, pi/2 = thumb up,
#: pi = palm up; pitch > 0 = hand above the elbow.
POSTURE_ANGLES: dict[str, tuple[float, float]] = {
    "neutral": (0.0, 1.45),
    "pronated": (0.1, 0.35),
    "supinated": (0.1, 2.55),
    "raised": (0.95, 1.2),
    "low": (-0.95, 0.7),
}

# Keyword tables for profiles without hints: the first matching token wins.
_MOTION_WORDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("twist", ("twist", "untwist", "screw", "unscrew", "turn", "rotate", "realign", "wrap")),
    ("sweep", ("comb", "brush", "sweep", "wipe", "stroke", "scrub", "rub", "stir", "rinse")),
    ("tilt", ("pour", "tilt", "tip", "drink", "sip", "level")),
    ("fine", ("tie", "lace", "loop", "knot", "thread", "tuck", "cross", "fold", "button")),
    ("lift", ("lift", "raise", "pick", "bring", "up")),
    ("lower", ("lower", "place", "put", "set", "down", "bend")),
    ("reach", ("reach", "approach", "extend", "go")),
    ("retract", ("retract", "withdraw", "return", "back", "rest")),
    ("carry", ("carry", "move", "transport", "slide")),
    ("pull", ("pull", "tighten", "draw", "drag", "open")),
    ("push", ("push", "insert", "close", "shut")),
    ("press", ("press", "tap", "switch", "click", "point")),
    ("still", ("grasp", "grab", "grip", "hold", "release", "wait", "check", "swallow", "pinch")),
)
_CONTACT_WORDS: tuple[tuple[bool, tuple[str, ...]], ...] = (
    (False, ("reach", "approach", "release", "retract", "withdraw", "rest", "point", "wave")),
    (True, ("grasp", "grab", "grip", "pick", "take", "hold", "lift", "carry", "pour", "twist",
            "untwist", "screw", "comb", "brush", "pull", "tie", "pinch", "place", "tilt")),
)
_REGRIP_WORDS = frozenset({"realign", "regrip", "reposition", "readjust", "adjust", "regrasp"})
_PINCH_WORDS = ("pinch", "tripod", "key", "lateral", "precision", "tip")
_POWER_WORDS = ("power", "spherical", "hook", "cylind", "grasp", "fist")


def name_words(*parts: str) -> list[int]:
    """32-bit words of a stable hash of the joined ``parts`` (spawn keys, task generators)."""
    digest = hashlib.blake2b("\x1f".join(parts).encode("utf-8"), digest_size=8).digest()
    return [int.from_bytes(digest[i : i + 4], "little") for i in (0, 4)]


def task_rng(*parts: str) -> np.random.Generator:
    """A generator that depends only on the names ``parts`` (task properties, seed-free)."""
    return np.random.default_rng(np.random.SeedSequence([0x7A5C, *name_words(*parts)]))


@dataclass(frozen=True)
class SubtaskModel:
    """How one sub-task is performed (task-level, before subject and trial variation).

    Angles in radians, times in seconds, synergy vectors have one entry per synergy.
    """

    adl: str
    name: str
    motion: str  # one of HINT_MOTIONS
    pitch: float  # forearm pitch of the posture held (rad)
    roll: float  # forearm roll of the posture held (rad)
    contact: bool  # the hand is normally in contact with the object
    regrip: bool  # lets go and re-grasps during the sub-task (realign, regrip)
    grip: float  # grip force as a fraction of full grip, in [0, 1]
    move_s: float  # duration of the movement (discrete movements)
    freq_hz: float  # frequency of rhythmic movements
    amp: float  # movement amplitude: metres (translations) or radians (rotations)
    direction: np.ndarray  # unit 3-vector in the world frame (x forward, y left, z up)
    sign: float  # +1 supination / -1 pronation for twist and tilt
    grip_vec: np.ndarray  # synergy pattern of holding (scaled by grip and contact)
    motion_vec: np.ndarray  # synergy pattern of the movement
    preshape_vec: np.ndarray  # synergy pattern of shaping the hand before contact
    slip_prob: float  # probability of a slipping episode while gripping, per segment
    force_independent: bool


@dataclass(frozen=True)
class ADLModel:
    """An ADL: its arm-posture offset, tonic gesture pattern and sub-task models."""

    name: str
    pitch_offset: float
    roll_offset: float
    tonic_vec: np.ndarray  # tonic synergy activity held through the ADL (object in hand, arm set)
    subtasks: dict[str, SubtaskModel]
    loop_cues: tuple[np.ndarray, ...]  # per loop: the user's preparation pattern (synergy vector)


def _tokens(name: str) -> list[str]:
    return [t for t in name.split("_") if t]


def _keyword(name: str, table):
    toks = _tokens(name)
    for value, words in table:
        for tok in toks:
            if any(tok.startswith(w) for w in words):
                return value
    return None


def _rotation_sign(actuations: dict[str, str], rng: np.random.Generator) -> float:
    text = " ".join(actuations.values())
    if "supinat" in text:
        return 1.0
    if "pronat" in text:
        return -1.0
    return float(rng.choice([-1.0, 1.0]))


def _grip_pattern(actuations: dict[str, str], rng: np.random.Generator) -> np.ndarray:
    """Synergy pattern of the grip, from the grip the profile actuates on touch / gripping."""
    text = " ".join(actuations.get(k, "") for k in ("touch", "gripping"))
    vec = np.zeros(N_SYNERGIES)
    if any(w in text for w in _PINCH_WORDS):
        vec[PINCH], vec[GRIP] = 1.0, 0.35
    elif any(w in text for w in _POWER_WORDS):
        vec[GRIP], vec[WRIST], vec[PINCH] = 1.0, 0.25, 0.1
    else:
        w = rng.uniform(0.2, 1.0)
        vec[GRIP], vec[PINCH], vec[WRIST] = w, 1.2 - w, 0.2
    if "flex" in text or "extend" in text:
        vec[WRIST] += 0.3
    return vec


def _motion_pattern(motion: str, sign: float) -> np.ndarray:
    vec = np.zeros(N_SYNERGIES)
    if motion == "reach":
        vec[OPEN], vec[WRIST] = 0.55, 0.2
    elif motion == "retract":
        vec[OPEN], vec[WRIST] = 0.2, 0.15
    elif motion == "lift":
        vec[WRIST], vec[GRIP] = 0.45, 0.2
    elif motion == "lower":
        vec[WRIST] = 0.3
    elif motion == "carry":
        vec[WRIST], vec[GRIP] = 0.35, 0.1
    elif motion == "twist":
        # the power stroke's rotator dominates; the return stroke uses the antagonist
        vec[SUPINATE if sign > 0 else PRONATE] = 0.8
        vec[PRONATE if sign > 0 else SUPINATE] = 0.35
        vec[WRIST] = 0.15
    elif motion == "sweep":
        vec[WRIST], vec[GRIP] = 0.65, 0.1
    elif motion == "tilt":
        vec[SUPINATE if sign > 0 else PRONATE] = 0.6
        vec[WRIST] = 0.2
    elif motion == "pull":
        vec[WRIST], vec[GRIP] = 0.45, 0.3
    elif motion == "push":
        vec[WRIST], vec[OPEN] = 0.35, 0.2
    elif motion == "press":
        vec[OPEN], vec[GRIP] = 0.35, 0.25
    elif motion == "fine":
        vec[PINCH], vec[WRIST], vec[OPEN] = 0.45, 0.2, 0.15
    return vec


def _subtask_model(profile, adl: str, name: str, holding: bool) -> tuple[SubtaskModel, bool]:
    """The model of one sub-task and whether the hand holds the object afterwards."""
    rng = task_rng(adl, name)
    spec = None
    if hasattr(profile, "subtask_spec"):
        spec = profile.subtask_spec(adl, name)
    hints = dict(getattr(spec, "hints", {}) or {})
    actuations = dict(getattr(spec, "actuations", {}) or {})
    force_independent = bool(profile.is_force_independent(adl, name))

    motion = hints.get("motion")
    if motion not in HINT_MOTIONS:
        motion = _keyword(name, _MOTION_WORDS) or str(rng.choice(HINT_MOTIONS))
    posture = hints.get("posture")
    if posture not in HINT_POSTURES:
        posture = str(rng.choice(HINT_POSTURES))
    contact = hints.get("contact")
    if not isinstance(contact, bool):
        contact = _keyword(name, _CONTACT_WORDS)
        if contact is None:
            # unknown: keep holding what is held, otherwise a coin decides
            contact = True if holding else bool(rng.random() < 0.5)
    grip = hints.get("grip")
    if isinstance(grip, bool) or not isinstance(grip, int | float):
        grip = float(rng.uniform(0.3, 0.7)) if contact else 0.0
    grip = float(np.clip(grip, 0.0, 1.0))
    move_s = hints.get("duration_s")
    if isinstance(move_s, bool) or not isinstance(move_s, int | float) or move_s <= 0:
        move_s = float(rng.uniform(1.0, 2.0))
    move_s = float(np.clip(move_s, 0.4, 3.5))

    pitch0, roll0 = POSTURE_ANGLES[posture]
    # each sub-task is held a little differently from the nominal posture
    pitch = pitch0 + rng.uniform(-0.22, 0.22)
    roll = roll0 + rng.uniform(-0.3, 0.3)
    sign = _rotation_sign(actuations, rng)

    up = np.array([0.0, 0.0, 1.0])
    fwd = np.array([1.0, 0.0, 0.0])
    side = np.array([0.0, 1.0, 0.0])
    jitter = rng.normal(0.0, 0.25, 3)
    if motion in ("reach", "push", "press"):
        direction = fwd + 0.3 * up + 0.3 * side * rng.uniform(-1, 1)
    elif motion in ("retract", "pull"):
        direction = -fwd + 0.2 * up * rng.uniform(-1, 1)
    elif motion == "lift":
        direction = up + 0.3 * fwd
    elif motion == "lower":
        direction = -up + 0.3 * fwd
    elif motion == "carry":
        direction = side * rng.choice([-1.0, 1.0]) + 0.2 * fwd
    else:  # sweeps and fine movements: a sub-task specific stroke direction
        direction = rng.normal(0.0, 1.0, 3)
    direction = direction + 0.1 * jitter
    direction = direction / np.linalg.norm(direction)

    if motion == "twist":
        freq, amp = rng.uniform(0.7, 1.3), rng.uniform(0.45, 0.75)
    elif motion == "sweep":
        freq = rng.uniform(0.8, 2.2)
        # stroke length so that the peak acceleration is 0.2-0.4 g
        amp = rng.uniform(0.2, 0.4) * 9.81 / (2 * np.pi * freq) ** 2
    elif motion == "fine":
        freq, amp = rng.uniform(1.6, 3.0), rng.uniform(0.006, 0.012)
    elif motion == "tilt":
        freq, amp = 0.0, rng.uniform(0.7, 1.1)
    elif motion in ("reach", "retract", "carry"):
        freq, amp = 0.0, rng.uniform(0.25, 0.4)
    elif motion in ("lift", "lower"):
        freq, amp = 0.0, rng.uniform(0.18, 0.3)
    elif motion in ("push", "pull"):
        freq, amp = 0.0, rng.uniform(0.06, 0.15)
    elif motion == "press":
        freq, amp = 0.0, rng.uniform(0.03, 0.06)
    else:
        freq, amp = 0.0, 0.0

    grip_vec = _grip_pattern(actuations, rng)
    motion_vec = _motion_pattern(motion, sign)
    # individual touch: every sub-task recruits the synergies a little differently
    grip_vec = grip_vec * rng.uniform(0.8, 1.2, N_SYNERGIES)
    motion_vec = motion_vec * rng.uniform(0.8, 1.2, N_SYNERGIES) + rng.uniform(
        0.0, 0.12, N_SYNERGIES
    )
    preshape_vec = np.zeros(N_SYNERGIES)
    preshape_vec[OPEN] = 0.45
    preshape_vec[PINCH if grip_vec[PINCH] > grip_vec[GRIP] else WRIST] = 0.15

    slip_prob = {"twist": 0.35, "lift": 0.25, "tilt": 0.25, "carry": 0.2, "sweep": 0.2,
                 "pull": 0.25, "lower": 0.1}.get(motion, 0.05)
    regrip = any(t in _REGRIP_WORDS for t in _tokens(name))
    model = SubtaskModel(
        adl=adl,
        name=name,
        motion=motion,
        pitch=float(pitch),
        roll=float(roll),
        contact=bool(contact),
        regrip=regrip,
        grip=grip,
        move_s=move_s,
        freq_hz=float(freq),
        amp=float(amp),
        direction=direction,
        sign=sign,
        grip_vec=grip_vec,
        motion_vec=motion_vec,
        preshape_vec=preshape_vec,
        slip_prob=float(slip_prob),
        force_independent=force_independent,
    )
    return model, bool(contact)


def build_models(profile) -> dict[str, ADLModel]:
    """One :class:`ADLModel` per ADL of ``profile`` (depends on names and hints only)."""
    models: dict[str, ADLModel] = {}
    for adl in profile.adls:
        rng = task_rng(adl, "\x00adl")
        holding = False
        subtasks: dict[str, SubtaskModel] = {}
        for name in profile.subtasks(adl):
            subtasks[name], holding = _subtask_model(profile, adl, name, holding)
        # the arm set-up and the gesture that is kept through the whole ADL (the object in the
        # hand, how the user stands): the main thing the EMG knows about the ADL
        tonic = rng.uniform(0.0, 1.0, N_SYNERGIES) ** 2 * TONIC_LEVEL
        cues = []
        for k, _ in enumerate(profile.loops(adl)):
            crng = task_rng(adl, "\x00loop", str(k))
            cues.append(crng.uniform(0.0, 1.0, N_SYNERGIES) ** 2)
        models[adl] = ADLModel(
            name=adl,
            pitch_offset=float(rng.uniform(-0.15, 0.15)),
            roll_offset=float(rng.uniform(-0.2, 0.2)),
            tonic_vec=tonic,
            subtasks=subtasks,
            loop_cues=tuple(cues),
        )
    return models
