"""Rendering of one synthetic trial: posture and movement -> accelerometer, force, EMG frames.

All times are seconds, angles radians, accelerations g, EMG MAV in millivolts. The accelerometer
is rendered at ``SUB`` sub-samples per frame (200 Hz) and reduced to 20 Hz MAV frames; the EMG is
rendered directly as 20 Hz MAV frames (the raw 1 kHz signals are made from the frames afterwards,
see :func:`raw_signals`). The formulas are in ``docs/data.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, lfilter, sosfilt

from shared_control.data._synthetic_anatomy import (
    N_POSTURAL,
    N_SOURCES,
    N_SYNERGIES,
    electrode_positions,
    source_maps,
)
from shared_control.data._synthetic_tasks import (
    PRONATE,
    RHYTHMIC,
    SUPINATE,
    ADLModel,
    SubtaskModel,
)

__all__ = [
    "FRAME_RATE_HZ",
    "RAW_RATE_HZ",
    "SUB",
    "Nuisance",
    "SegmentPlan",
    "SubjectParams",
    "draw_subject",
    "raw_signals",
    "render_rest",
    "render_trial",
    "spatial_smoother",
]

FRAME_RATE_HZ = 20.0
RAW_RATE_HZ = 1000.0
SUB = 10  # accelerometer sub-samples per frame
_RAW_PER_FRAME = 50
G = 9.81
UNIT_MV = 0.04  # MAV (mV) under the centre of a fully active source
NOISE_FLOOR_MV = 0.002  # electrode + amplifier noise, MAV (mV)
ACC_NOISE_G = 0.005  # accelerometer white noise, g rms at 1 kHz
EMG_BAND_HZ = 110.0  # effective bandwidth of the surface EMG at rest from fatigue
_REST_POSTURE = (0.0, 0.6)  # forearm on the table, slightly pronated


@dataclass(frozen=True)
class Nuisance:
    """Magnitudes of the nuisance variability at ``difficulty = 1`` (all scale linearly)."""

    electrode_shift_rad: float = 0.20
    electrode_shift_cm: float = 0.40
    trial_shift_rad: float = 0.03
    subject_gain: float = 0.30  # log-sd
    channel_gain: float = 0.20  # log-sd, per subject
    trial_channel_gain: float = 0.05  # log-sd, per trial
    trial_gain: float = 0.10  # log-sd
    style_amp: float = 0.15  # log-sd of a subject's movement amplitude
    style_speed: float = 0.08  # log-sd of a subject's speed
    subject_posture_rad: float = 0.10
    subject_task_posture_rad: float = 0.06
    subject_mix: float = 0.20  # log-sd of a subject's synergy recruitment per sub-task
    trial_posture_rad: float = 0.12  # ADL-wide arm position of a trial
    trial_tonic: float = 0.30  # log-sd of the ADL's tonic gesture in a trial
    segment_posture_rad: float = 0.06
    segment_amp: float = 0.12
    segment_freq: float = 0.06
    duration_jitter: float = 0.20  # segment length +- this fraction
    wobble_rad: float = 0.03  # slow posture wobble
    irregular_ms2: float = 0.22  # irregular arm acceleration (m/s^2)
    effort: float = 0.15  # slow fluctuation of muscle effort
    mav_fluct: float = 1.0  # the estimation noise of MAV over 50 ms (physics, x difficulty)
    acc_noise: float = 1.0  # accelerometer sensor noise (x ACC_NOISE_G)
    fatigue_amp: tuple[float, float] = (0.03, 0.10)  # amplitude gain per minute
    fatigue_freq: tuple[float, float] = (0.04, 0.12)  # relative frequency drop per minute
    cue_spread: float = 0.30  # log-sd of the last-repetition cue per trial
    consistency: tuple[float, float] = (0.85, 1.15)  # range of a subject's inconsistency factor


@dataclass
class SubjectParams:
    """One subject: electrode placement, gains, movement style."""

    index: int
    name: str
    angle_shift: float
    axial_shift: float
    gain: float
    chan_gain: np.ndarray
    floor: np.ndarray
    amp_style: float
    speed: float
    pitch_offset: float
    roll_offset: float
    consistency: float  # scales the subject's trial-to-trial inconsistency


@dataclass
class SegmentPlan:
    """One segment to render: its sub-task, whether it is in a loop's last repetition, and the
    synergy pattern of the cue the EMG carries when it is."""

    name: str
    last_rep: bool
    cue_vec: np.ndarray | None


def draw_subject(
    rng: np.random.Generator, index: int, n_channels: int, d: float, nz: Nuisance
) -> SubjectParams:
    """Draw one subject's parameters from its own stream.

    Scalars are drawn before the per-channel arrays, so a subject moves the same way whatever
    ``n_channels`` is.
    """
    angle_shift = float(rng.normal(0.0, nz.electrode_shift_rad * d))
    axial_shift = float(rng.normal(0.0, nz.electrode_shift_cm * d))
    gain = float(np.exp(rng.normal(0.0, nz.subject_gain * d)))
    amp_style = float(np.exp(rng.normal(0.0, nz.style_amp * d)))
    speed = float(np.exp(rng.normal(0.0, nz.style_speed * d)))
    pitch_offset = float(rng.normal(0.0, nz.subject_posture_rad * d))
    roll_offset = float(rng.normal(0.0, nz.subject_posture_rad * d))
    consistency = float(rng.uniform(*nz.consistency))
    chan_gain = np.exp(rng.normal(0.0, nz.channel_gain * d, n_channels))
    floor = NOISE_FLOOR_MV * np.exp(rng.normal(0.0, 0.2, n_channels))
    return SubjectParams(
        index=index,
        name=f"S{index + 1}",
        angle_shift=angle_shift,
        axial_shift=axial_shift,
        gain=gain,
        chan_gain=chan_gain,
        floor=floor,
        amp_style=amp_style,
        speed=speed,
        pitch_offset=pitch_offset,
        roll_offset=roll_offset,
        consistency=consistency,
    )


def spatial_smoother(n_channels: int) -> np.ndarray:
    """``(C, C)`` matrix turning white noise into unit-variance noise correlated between
    neighbouring electrodes (they record overlapping motor units)."""
    angle, axial = electrode_positions(n_channels)
    da = np.angle(np.exp(1j * (angle[:, None] - angle[None, :]))) * 3.8  # cm on a 3.8 cm radius
    dz = axial[:, None] - axial[None, :]
    k = np.exp(-0.5 * (da**2 + dz**2) / 1.2**2)
    return k / np.sqrt((k**2).sum(axis=0, keepdims=True))


def _lowpass_noise(rng: np.random.Generator, n: int, k: int, sigma: float, tau_s: float,
                   fs: float) -> np.ndarray:
    """Stationary first-order low-pass Gaussian noise, ``(n, k)``, standard deviation ``sigma``."""
    if sigma <= 0 or n == 0:
        return np.zeros((n, k))
    a = float(np.exp(-1.0 / (tau_s * fs)))
    w = rng.standard_normal((n, k))
    zi = a * sigma * rng.standard_normal((1, k))
    y, _ = lfilter([sigma * np.sqrt(1.0 - a * a)], [1.0, -a], w, axis=0, zi=zi)
    return y


def _mj(x: np.ndarray) -> np.ndarray:
    """Minimum-jerk position profile on [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def _mj_acc(x: np.ndarray) -> np.ndarray:
    """Second derivative of :func:`_mj` (zero outside (0, 1))."""
    inside = (x > 0.0) & (x < 1.0)
    return np.where(inside, 60.0 * x - 180.0 * x * x + 120.0 * x * x * x, 0.0)


def _window(t: np.ndarray, start: float, length: float, edge: float = 0.3) -> np.ndarray:
    """1 on [start, start + length] with raised-cosine edges of ``edge`` seconds."""
    up = np.clip((t - start) / edge, 0.0, 1.0)
    down = np.clip((start + length - t) / edge, 0.0, 1.0)
    return (0.5 - 0.5 * np.cos(np.pi * up)) * (0.5 - 0.5 * np.cos(np.pi * down))


def _ramp(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


@dataclass
class _Realisation:
    model: SubtaskModel
    n: int
    pitch: float
    roll: float
    t_tr: float
    t_on: float
    t_mv: float
    amp: float
    freq: float
    phase: float
    mix_gain: np.ndarray  # per-synergy recruitment of this subject for this sub-task


def _force_states(r: _Realisation, prev_contact: bool, rng: np.random.Generator) -> np.ndarray:
    """Per-frame force-state codes (indices into FORCE_STATES) of one segment."""
    n = r.n
    t = (np.arange(n) + 0.5) / FRAME_RATE_HZ
    code = np.zeros(n, dtype=np.int8)  # 0 no_contact, 1 touch, 2 slipping, 3 gripping
    touch_s = rng.uniform(0.15, 0.4)
    m = r.model
    if m.contact:
        if not prev_contact:
            # approach, first contact (touch), then the grip closes
            if m.motion == "reach":
                t_c = r.t_on + r.t_mv
            elif m.motion == "still":
                t_c = r.t_tr * rng.uniform(0.6, 1.0) + rng.uniform(0.1, 0.4)
            else:
                t_c = r.t_on + 0.3 * r.t_mv
            t_c = min(t_c, 0.7 * n / FRAME_RATE_HZ)
            code[t >= t_c] = 1
            code[t >= t_c + touch_s] = 3
        elif m.regrip:
            # let go, turn back, take hold again (realign a cap, regrip a bulb)
            t_a = r.t_on
            t_b = min(r.t_on + 0.6 * r.t_mv, 0.8 * n / FRAME_RATE_HZ)
            code[:] = 3
            code[(t >= t_a) & (t < t_a + touch_s)] = 1
            code[(t >= t_a + touch_s) & (t < t_b)] = 0
            code[(t >= t_b) & (t < t_b + touch_s)] = 1
        else:
            code[:] = 3
        gripping = np.flatnonzero(code == 3)
        n_slips = rng.binomial(2, m.slip_prob / 2) if gripping.size > 8 else 0
        for _ in range(n_slips):
            start = int(rng.choice(gripping[:-4]))
            length = int(rng.integers(2, 7))
            # a slip interrupts a steady grip: gripping on both sides (the grip is regained)
            if start >= 1 and start + length < n - 1 and (code[start - 1 : start + length + 1]
                                                          == 3).all():
                code[start : start + length] = 2
    else:
        if prev_contact:
            # letting go of what was held
            code[t < rng.uniform(0.1, 0.25)] = 1
        if m.motion in ("press", "push"):
            # the fingertip touches the switch / lace at the end of the movement
            t0 = r.t_on + 0.45 * r.t_mv
            code[(t >= t0) & (t < t0 + max(touch_s, 0.3 * r.t_mv))] = 1
    return code


def _acc_segment(r: _Realisation, pitch0: float, roll0: float):
    """Orientation (pitch, roll) and world acceleration (m/s^2) of one segment at SUB x 20 Hz."""
    m = r.model
    ns = r.n * SUB
    t = (np.arange(ns) + 0.5) / (FRAME_RATE_HZ * SUB)
    x = t / r.t_tr
    pitch = pitch0 + (r.pitch - pitch0) * _mj(x)
    roll = roll0 + (r.roll - roll0) * _mj(x)
    acc_w = np.zeros((ns, 3))
    # the hand rises / falls with the forearm during the posture change
    acc_w[:, 2] += 0.3 * (r.pitch - pitch0) * _mj_acc(x) / r.t_tr**2
    tm = (t - r.t_on) / r.t_mv
    if m.motion in ("reach", "retract", "lift", "lower", "carry", "push", "pull"):
        acc_w += (r.amp * _mj_acc(tm) / r.t_mv**2)[:, None] * m.direction
        if m.motion == "lift":
            pitch = pitch + 0.3 * _mj(tm)
        elif m.motion == "lower":
            pitch = pitch - 0.3 * _mj(tm)
    elif m.motion == "press":
        inside = (tm > 0) & (tm < 1)
        bump = np.where(inside, 2 * np.pi**2 * np.cos(2 * np.pi * tm), 0.0) / r.t_mv**2
        acc_w += (r.amp * bump)[:, None] * m.direction
    elif m.motion == "tilt":
        roll = roll + m.sign * r.amp * _mj(tm)
    elif m.motion in RHYTHMIC:
        win = _window(t, r.t_on, r.t_mv)
        w = 2 * np.pi * r.freq
        osc = np.sin(w * (t - r.t_on) + r.phase) * win
        if m.motion == "twist":
            roll = roll + r.amp * osc + m.sign * 0.25 * _mj(tm)
        elif m.motion == "sweep":
            acc_w += (-r.amp * w * w * osc)[:, None] * m.direction
            pitch = pitch + 0.1 * osc
        else:  # fine: two small strokes at incommensurate rates plus a little roll
            other = np.cross(m.direction, [0.0, 0.0, 1.0])
            other = other / max(np.linalg.norm(other), 1e-9)
            osc2 = np.sin(1.6 * w * (t - r.t_on) + 2.0 * r.phase) * win
            acc_w += (-r.amp * w * w * osc)[:, None] * m.direction
            acc_w += (-0.7 * r.amp * (1.6 * w) ** 2 * osc2)[:, None] * other
            roll = roll + 0.08 * np.sin(0.7 * w * (t - r.t_on)) * win
    return pitch, roll, acc_w


def _sensor_reading(pitch: np.ndarray, roll: np.ndarray, acc_w: np.ndarray) -> np.ndarray:
    """Specific force (g) along the sensor axes: x along the forearm, y radial, z dorsal."""
    f = acc_w / G
    f[:, 2] += 1.0  # at rest the accelerometer reads +1 g upwards
    sp, cp, sr, cr = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
    ax = f[:, 0] * cp + f[:, 2] * sp
    ay = -f[:, 0] * sr * sp + f[:, 1] * cr + f[:, 2] * sr * cp
    az = -f[:, 0] * cr * sp - f[:, 1] * sr + f[:, 2] * cr * cp
    return np.stack([ax, ay, az], axis=1)


def render_trial(
    rng: np.random.Generator,
    subject: SubjectParams,
    subject_task: dict[str, tuple[float, float, float, float, np.ndarray]],
    adl: ADLModel,
    plan: list[SegmentPlan],
    n_channels: int,
    segment_frames: int,
    d: float,
    nz: Nuisance,
    smoother: np.ndarray,
    cue_strength: float,
) -> dict:
    """Render one trial; returns per-frame arrays and what :func:`raw_signals` needs."""
    n_seg = len(plan)
    jit = min(nz.duration_jitter * d, 0.5)
    lengths = np.round(
        segment_frames / subject.speed * rng.uniform(1 - jit, 1 + jit, n_seg)
    ).astype(int)
    lengths = np.maximum(lengths, 20)
    cons = subject.consistency
    trial_pitch = rng.normal(0.0, nz.trial_posture_rad * d * cons)
    trial_roll = rng.normal(0.0, nz.trial_posture_rad * d * cons)
    tonic = adl.tonic_vec * np.exp(rng.normal(0.0, nz.trial_tonic * d * cons, N_SYNERGIES))
    trial_gain = subject.gain * float(np.exp(rng.normal(0.0, nz.trial_gain * d)))
    # channel-sized draws come from a child stream: the movements do not depend on n_channels
    chan_rng = np.random.default_rng(rng.integers(0, 2**63))
    chan_gain = subject.chan_gain * np.exp(
        chan_rng.normal(0.0, nz.trial_channel_gain * d, n_channels)
    )
    maps = source_maps(
        n_channels,
        subject.angle_shift + rng.normal(0.0, nz.trial_shift_rad * d),
        subject.axial_shift,
    )
    fat_amp = rng.uniform(*nz.fatigue_amp) * d
    fat_freq = rng.uniform(*nz.fatigue_freq) * d
    cue_gain = cue_strength * float(np.exp(rng.normal(0.0, nz.cue_spread * d)))

    # -- per-segment realisations -----------------------------------------------------------
    reals: list[_Realisation] = []
    for plan_i, n in zip(plan, lengths, strict=True):
        m = adl.subtasks[plan_i.name]
        dp, dr, a_s, v_s, mix_gain = subject_task[plan_i.name]
        seg_s = n / FRAME_RATE_HZ
        speed = subject.speed * v_s
        t_tr = min(0.8 / speed * rng.uniform(0.8, 1.2), 0.3 * seg_s)
        if m.motion in RHYTHMIC:
            t_on = t_tr * rng.uniform(0.5, 0.9)
            t_mv = max(seg_s - t_on - rng.uniform(0.3, 0.8), 0.3 * seg_s)
        else:
            # a discrete movement starts some time after the posture is reached, anywhere in
            # the segment's allotted time, and ends at least 0.3 s before its end
            t_mv = max(min(m.move_s / speed * rng.uniform(0.85, 1.15), seg_s - t_tr - 0.3), 0.3)
            lo = 0.6 * t_tr
            t_on = lo + rng.uniform(0.0, 1.0) * max(seg_s - 0.3 - t_mv - lo, 0.0)
        reals.append(
            _Realisation(
                model=m,
                n=int(n),
                pitch=m.pitch + adl.pitch_offset + subject.pitch_offset + dp + trial_pitch
                + rng.normal(0.0, nz.segment_posture_rad * d),
                roll=m.roll + adl.roll_offset + subject.roll_offset + dr + trial_roll
                + rng.normal(0.0, nz.segment_posture_rad * d),
                t_tr=float(t_tr),
                t_on=float(t_on),
                t_mv=float(t_mv),
                amp=m.amp * subject.amp_style * a_s
                * float(np.exp(rng.normal(0, nz.segment_amp * d))),
                freq=m.freq_hz * speed * float(np.exp(rng.normal(0, nz.segment_freq * d))),
                phase=float(rng.uniform(0.0, 2 * np.pi)),
                mix_gain=mix_gain,
            )
        )

    n_frames = int(lengths.sum())
    bounds = np.r_[0, np.cumsum(lengths)]

    # -- accelerometer and force ------------------------------------------------------------
    pitch_parts, roll_parts, accw_parts, codes = [], [], [], []
    pitch0, roll0 = _REST_POSTURE
    prev_contact = False
    for r in reals:
        p, q, a = _acc_segment(r, pitch0, roll0)
        pitch_parts.append(p)
        roll_parts.append(q)
        accw_parts.append(a)
        pitch0, roll0 = float(p[-1]), float(q[-1])
        c = _force_states(r, prev_contact, rng)
        codes.append(c)
        prev_contact = bool(c[-1] != 0)
    n_sub = n_frames * SUB
    fs_sub = FRAME_RATE_HZ * SUB
    pitch = np.concatenate(pitch_parts) + _lowpass_noise(rng, n_sub, 1, nz.wobble_rad * d, 0.8,
                                                         fs_sub)[:, 0]
    roll = np.concatenate(roll_parts) + _lowpass_noise(rng, n_sub, 1, nz.wobble_rad * d, 0.8,
                                                       fs_sub)[:, 0]
    acc_w = np.concatenate(accw_parts) + _lowpass_noise(rng, n_sub, 3, nz.irregular_ms2 * d,
                                                        0.25, fs_sub)
    acc_sub = _sensor_reading(pitch, roll, acc_w)  # (n_sub, 3) g, smooth part
    acc_noise = ACC_NOISE_G * nz.acc_noise * d
    acc = np.abs(acc_sub).reshape(n_frames, SUB, 3).mean(axis=1)
    acc = acc + rng.normal(0.0, acc_noise / np.sqrt(_RAW_PER_FRAME), acc.shape)
    acc = np.abs(acc)
    force = np.concatenate(codes)

    # -- EMG activation ---------------------------------------------------------------------
    contact_level = np.array([0.0, 0.5, 1.4, 1.0])[force]  # slipping: reflex tightening
    act = np.zeros((n_frames, N_SYNERGIES))
    for i, (r, pl) in enumerate(zip(reals, plan, strict=True)):
        a, b = bounds[i], bounds[i + 1]
        m = r.model
        t = (np.arange(r.n) + 0.5) / FRAME_RATE_HZ
        gain = r.mix_gain
        seg = act[a:b]
        seg += np.outer(contact_level[a:b] * m.grip, m.grip_vec * gain)
        if m.contact:
            approach = (force[a:b] == 0) & (np.cumsum(force[a:b] != 0) == 0)
            seg += np.outer(approach * _ramp(t / max(r.t_tr, 1e-3)), m.preshape_vec * gain)
        intensity = float(np.clip(r.amp / m.amp, 0.5, 2.0)) if m.amp > 0 else 1.0
        win = _window(t, r.t_on, r.t_mv, edge=0.25)
        mvec = np.outer(win * intensity, m.motion_vec * gain)
        if m.motion in RHYTHMIC and r.freq > 0:
            w = 2 * np.pi * r.freq
            s = np.sin(w * (t - r.t_on) + r.phase + 0.5 * np.pi)  # drive leads the rotation
            if m.motion == "twist":
                mvec[:, PRONATE] *= 0.55 - 0.45 * s * m.sign
                mvec[:, SUPINATE] *= 0.55 + 0.45 * s * m.sign
            else:
                mvec *= (0.6 + 0.4 * np.abs(s))[:, None]
        seg += mvec
        if i + 1 < n_seg:
            # coarticulation: the next sub-task's pattern starts before the boundary
            nxt = reals[i + 1].model
            nvec = (nxt.grip * nxt.grip_vec + 0.5 * nxt.motion_vec) * reals[i + 1].mix_gain
            seg += np.outer(0.3 * _ramp((t - (t[-1] - 0.4)) / 0.4), nvec)
        if pl.last_rep and pl.cue_vec is not None:
            # the user prepares the movement after the loop: a weak onset of its pattern in
            # the second half of every segment of the last repetition
            tau = t / t[-1]
            seg += np.outer(cue_gain * _ramp((tau - 0.5) / 0.5), pl.cue_vec)
    act *= np.clip(1.0 + _lowpass_noise(rng, n_frames, N_SYNERGIES, nz.effort * d, 0.6,
                                        FRAME_RATE_HZ), 0.0, None)
    act += tonic
    # muscle activation dynamics (about 0.1 s)
    act = lfilter([1 - np.exp(-0.5)], [1.0, -np.exp(-0.5)], act, axis=0,
                  zi=np.exp(-0.5) * act[:1])[0]

    # postural components from the forearm orientation actually held (same as the acc's)
    fp = pitch.reshape(n_frames, SUB).mean(axis=1)
    fr = roll.reshape(n_frames, SUB).mean(axis=1)
    load = contact_level * np.repeat([r.model.grip for r in reals], lengths)
    cp, cr, sr = np.cos(fp), np.cos(fr), np.abs(np.sin(fr))
    post = np.empty((n_frames, N_POSTURAL))
    post[:, 0] = 0.35 * np.clip(cp, 0, None) * (0.6 + 0.4 * sr) * (1 + 0.8 * load) + 0.08
    post[:, 1] = 0.3 * np.clip(cp * cr, 0, None) * (1 + load)
    post[:, 2] = 0.3 * np.clip(-cp * cr, 0, None) * (1 + load)

    x = np.concatenate([act, post], axis=1)  # (n, N_SOURCES)
    assert x.shape[1] == N_SOURCES
    time_min = (np.arange(n_frames) + 0.5) / FRAME_RATE_HZ / 60.0
    fatigue = 1.0 + fat_amp * time_min
    env = (x @ maps) * (UNIT_MV * trial_gain) * chan_gain * fatigue[:, None] + subject.floor
    band = EMG_BAND_HZ * (1.0 - np.clip(fat_freq * time_min, 0.0, 0.5))
    sigma = nz.mav_fluct * d * np.sqrt(np.pi / 2 - 1) / np.sqrt(2.0 * band * 0.05)
    eps = chan_rng.standard_normal((n_frames, n_channels)) @ smoother
    emg = env * np.exp(sigma[:, None] * eps - 0.5 * sigma[:, None] ** 2)

    return {
        "emg": emg,
        "acc": acc,
        "acc_sub": acc_sub,
        "acc_noise": acc_noise,
        "force": force,
        "lengths": lengths,
        "band": band,
    }


#: Idle movements at rest: mean rate (per s) and kinds (a posture shift held a while, a small
#: arm gesture, a short scratch-like oscillation).
IDLE_RATE_HZ = 0.2
_IDLE_KINDS = ("shift", "gesture", "scratch")


def render_rest(
    rng: np.random.Generator,
    subject: SubjectParams,
    n_frames: int,
    n_channels: int,
    d: float,
    nz: Nuisance,
    smoother: np.ndarray,
) -> dict:
    """Render ``n_frames`` of rest between activities: the forearm on the table, empty hand.

    The arm rests in the trials' start posture (plus the subject's offsets) with the slow
    wobble and irregular acceleration of the trials; idle movements arrive as a Poisson process
    (:data:`IDLE_RATE_HZ`): a posture shift of up to 0.35 rad held 1-3 s, a small arm gesture
    (5-15 cm), or a 2.5-4 Hz scratch-like oscillation for about a second. Each recruits a weak
    random mix of the muscle synergies (up to 0.3 of a full activation). The EMG adds the
    postural components of the held posture and the noise floor; MAV and sensor noise as in a
    trial. The force state is ``no_contact`` throughout.

    Returns
    -------
    dict
        ``emg`` (n, C) mV, ``acc`` (n, 3) g, ``acc_sub`` (n * SUB, 3), ``acc_noise``, ``idle``
        (n,) bool (frames inside an idle movement), ``band`` (n,) Hz.
    """
    n_sub = n_frames * SUB
    fs_sub = FRAME_RATE_HZ * SUB
    t = (np.arange(n_sub) + 0.5) / fs_sub
    pitch = np.full(n_sub, _REST_POSTURE[0] + subject.pitch_offset)
    roll = np.full(n_sub, _REST_POSTURE[1] + subject.roll_offset)
    acc_w = np.zeros((n_sub, 3))
    act = np.zeros((n_frames, N_SYNERGIES))
    tf = (np.arange(n_frames) + 0.5) / FRAME_RATE_HZ
    idle = np.zeros(n_frames, dtype=bool)
    dur_s = n_frames / FRAME_RATE_HZ
    start = float(rng.exponential(1.0 / IDLE_RATE_HZ))
    while start < dur_s - 0.5:
        kind = _IDLE_KINDS[int(rng.integers(len(_IDLE_KINDS)))]
        mix = rng.uniform(0.0, 0.3, N_SYNERGIES) * (rng.random(N_SYNERGIES) < 0.5)
        if kind == "shift":
            length = float(rng.uniform(1.0, 3.0))
            up = _mj((t - start) / 0.6) - _mj((t - start - length) / 0.6)
            pitch += rng.uniform(-0.35, 0.35) * up
            roll += rng.uniform(-0.35, 0.35) * up
            length += 0.6
        elif kind == "gesture":
            length = float(rng.uniform(0.6, 1.2))
            direction = rng.normal(0.0, 1.0, 3)
            direction /= max(float(np.linalg.norm(direction)), 1e-9)
            amp = float(rng.uniform(0.05, 0.15))
            x = (t - start) / length
            # out and back: two minimum-jerk halves of opposite sign
            a = amp * (_mj_acc(2 * x) - _mj_acc(2 * x - 1)) / (0.5 * length) ** 2
            acc_w += a[:, None] * direction
        else:
            length = float(rng.uniform(0.7, 1.4))
            freq = float(rng.uniform(2.5, 4.0))
            win = _window(t, start, length, edge=0.15)
            w = 2 * np.pi * freq
            direction = rng.normal(0.0, 1.0, 3)
            direction /= max(float(np.linalg.norm(direction)), 1e-9)
            acc_w += (-0.004 * w * w * np.sin(w * (t - start)) * win)[:, None] * direction
        inside = (tf >= start) & (tf < start + length)
        idle |= inside
        act += np.outer(_window(tf, start, length, edge=0.2), mix)
        start += length + float(rng.exponential(1.0 / IDLE_RATE_HZ))
    pitch += _lowpass_noise(rng, n_sub, 1, nz.wobble_rad * d, 0.8, fs_sub)[:, 0]
    roll += _lowpass_noise(rng, n_sub, 1, nz.wobble_rad * d, 0.8, fs_sub)[:, 0]
    acc_w += _lowpass_noise(rng, n_sub, 3, nz.irregular_ms2 * d, 0.25, fs_sub)
    acc_sub = _sensor_reading(pitch, roll, acc_w)
    acc_noise = ACC_NOISE_G * nz.acc_noise * d
    acc = np.abs(acc_sub).reshape(n_frames, SUB, 3).mean(axis=1)
    acc = np.abs(acc + rng.normal(0.0, acc_noise / np.sqrt(_RAW_PER_FRAME), acc.shape))

    act *= np.clip(1.0 + _lowpass_noise(rng, n_frames, N_SYNERGIES, nz.effort * d, 0.6,
                                        FRAME_RATE_HZ), 0.0, None)
    act = lfilter([1 - np.exp(-0.5)], [1.0, -np.exp(-0.5)], act, axis=0,
                  zi=np.exp(-0.5) * act[:1])[0]
    fp = pitch.reshape(n_frames, SUB).mean(axis=1)
    fr = roll.reshape(n_frames, SUB).mean(axis=1)
    cp, cr, sr = np.cos(fp), np.cos(fr), np.abs(np.sin(fr))
    post = np.empty((n_frames, N_POSTURAL))
    # the forearm lies on the table: the postural muscles carry a fraction of a held posture
    post[:, 0] = 0.4 * (0.35 * np.clip(cp, 0, None) * (0.6 + 0.4 * sr) + 0.08)
    post[:, 1] = 0.4 * 0.3 * np.clip(cp * cr, 0, None)
    post[:, 2] = 0.4 * 0.3 * np.clip(-cp * cr, 0, None)
    chan_rng = np.random.default_rng(rng.integers(0, 2**63))
    chan_gain = subject.chan_gain * np.exp(
        chan_rng.normal(0.0, nz.trial_channel_gain * d, n_channels))
    maps = source_maps(n_channels, subject.angle_shift, subject.axial_shift)
    x = np.concatenate([act, post], axis=1)
    env = (x @ maps) * (UNIT_MV * subject.gain) * chan_gain + subject.floor
    band = np.full(n_frames, EMG_BAND_HZ)
    sigma = nz.mav_fluct * d * np.sqrt(np.pi / 2 - 1) / np.sqrt(2.0 * band * 0.05)
    eps = chan_rng.standard_normal((n_frames, n_channels)) @ smoother
    emg = env * np.exp(sigma[:, None] * eps - 0.5 * sigma[:, None] ** 2)
    return {"emg": emg, "acc": acc, "acc_sub": acc_sub, "acc_noise": acc_noise, "idle": idle,
            "band": band}


def raw_signals(rng: np.random.Generator, out: dict, emg: np.ndarray) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """1 kHz raw EMG (mV) and accelerometer (g) consistent with the frames.

    EMG: band-limited Gaussian noise whose spectrum slides down with fatigue (a cross-fade between
    a 20-250 Hz and a 20-150 Hz band), modulated by the interpolated frame envelope and rescaled
    window by window so that ``mav(raw, 1000)`` equals the MAV frames. Accelerometer: the 200 Hz
    sub-samples interpolated to 1 kHz plus white sensor noise.
    """
    n_frames, n_ch = emg.shape
    n = n_frames * _RAW_PER_FRAME

    def band(lo: float, hi: float) -> np.ndarray:
        # 2nd-order Butterworth band-pass (4 poles) of white noise; 200 samples of warm-up so
        # the filter starts in its stationary state
        sos = butter(2, [lo, hi], btype="bandpass", fs=RAW_RATE_HZ, output="sos")
        x = sosfilt(sos, rng.standard_normal((n + 200, n_ch)), axis=0)[200:]
        return x / x.std(axis=0, keepdims=True)

    hi, lo = band(20.0, 250.0), band(20.0, 150.0)
    b = np.repeat(out["band"], _RAW_PER_FRAME)
    w = np.clip((EMG_BAND_HZ - b) / (0.5 * EMG_BAND_HZ), 0.0, 1.0)[:, None]
    carrier = np.sqrt(1.0 - w) * hi + np.sqrt(w) * lo
    t_frame = (np.arange(n_frames) + 0.5) * _RAW_PER_FRAME
    t_raw = np.arange(n) + 0.5
    env = np.empty((n, n_ch))
    for c in range(n_ch):
        env[:, c] = np.interp(t_raw, t_frame, emg[:, c])
    raw = env * carrier
    scale = emg / np.abs(raw).reshape(n_frames, _RAW_PER_FRAME, n_ch).mean(axis=1)
    raw = (raw.reshape(n_frames, _RAW_PER_FRAME, n_ch) * scale[:, None, :]).reshape(n, n_ch)

    acc_sub = out["acc_sub"]
    t_sub = (np.arange(acc_sub.shape[0]) + 0.5) * (_RAW_PER_FRAME / SUB)
    acc = np.stack([np.interp(t_raw, t_sub, acc_sub[:, k]) for k in range(3)], axis=1)
    acc = acc + rng.normal(0.0, out["acc_noise"], acc.shape)
    return raw, acc
