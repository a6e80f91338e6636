"""Small duck-typed stand-ins for layers 1-3, so the controller's logic is tested alone.

The fake sensors encode the truth directly: EMG channel 0 holds the ADL index (plus a little
noise, as live electrodes never repeat a value), accelerometer axis 0 the sub-task index of the
frame; the fake classifiers read them back from the window
(the newest ``recent`` frames for the sub-task), optionally with a fixed confusion.
"""

from __future__ import annotations

import numpy as np

from shared_control.control._sensors import SensorRanges

N_CH = 4
ADLS = ("pour", "wipe")
SUBTASKS = {"pour": ("reach", "grasp", "tilt"), "wipe": ("reach", "press", "sweep")}
ACTUATIONS = ("open_hand", "power_grasp", "wrist_flex", "hold", "relax")


class FakeProfile:
    name = "fake"
    safe_actuation = "hold"
    rest_actuation = "hold"
    actuations = ACTUATIONS
    adls = ADLS

    def subtasks(self, adl):
        return SUBTASKS[adl]

    def actuation(self, adl, subtask, force_state):
        i = SUBTASKS[adl].index(subtask)
        return ACTUATIONS[i] if force_state != "gripping" else "relax"


class WindowStream:
    """An accelerometer stream that answers with a whole-window function of its newest
    ``window`` frames (what a real stream computes incrementally)."""

    def __init__(self, proba, window):
        self.proba, self.window = proba, int(window)
        self.reset()

    def reset(self):
        self.frames = []

    def fill(self, frames, next_query_in=None):
        self.frames = [np.asarray(f, dtype=np.float64) for f in frames][-self.window:]

    def push(self, frame, prepare=True):
        self.frames.append(np.asarray(frame, dtype=np.float64))
        del self.frames[:-self.window]

    def predict_proba(self):
        return np.asarray(self.proba(np.array(self.frames)), dtype=np.float64)


class FakeEmgStream:
    min_frames = 1

    def __init__(self, window):
        self.window = window
        self.reset()

    def reset(self):
        self.frames = []

    def push(self, frame):
        self.frames.append(np.asarray(frame)[0])
        self.frames = self.frames[-self.window:]

    def adl_proba(self):
        i = round(float(np.mean(self.frames)))
        p = np.full(len(ADLS), 0.1)
        p[min(max(i, 0), len(ADLS) - 1)] = 0.9
        return p / p.sum()

    def recent_adl_proba(self, frames):
        i = round(float(np.mean(self.frames[-frames:])))
        p = np.full(len(ADLS), 0.1)
        p[min(max(i, 0), len(ADLS) - 1)] = 0.9
        return p / p.sum()

    def indicator_states(self, adl, labels):
        return np.zeros(len(labels))


class FakeLayers:
    """Fake layers; ``confusion[(adl, true_index)] = reported_index`` injects classifier errors."""

    adls = ADLS
    n_emg_channels = N_CH
    min_emg_frames = 1
    subtask_window_frames = 10
    frame_rate_hz = 20.0

    def __init__(self, seg_frames=30, confusion=None, sub_conf=0.8, recall_conf=0.9):
        self.seg_frames = seg_frames
        self.confusion = confusion or {}
        self.sub_conf = sub_conf
        self.recall_conf = recall_conf
        self.profile = FakeProfile()
        self.n_subtask_calls = 0
        self.n_recall_calls = 0

    def emg_stream(self, window_frames):
        return FakeEmgStream(window_frames)

    def subtask_stream(self, adl, query_every):
        return WindowStream(lambda w: self.subtask_proba(adl, w), self.subtask_window_frames)

    def recent_subtask_stream(self, adl, query_every):
        if self.recent_window_frames is None:
            return None
        return WindowStream(lambda w: self.recent_subtask_proba(adl, w),
                            self.recent_window_frames)

    def acc_adl_stream(self, query_every):
        return None  # no accelerometer ADL classifier

    def warm_up(self):
        pass

    def subtask_proba(self, adl, acc_window):
        self.n_subtask_calls += 1
        n = len(SUBTASKS[adl])
        i = round(float(np.median(acc_window[:, 0])))
        i = self.confusion.get((adl, i), i)
        p = np.full(n, (1.0 - self.sub_conf) / (n - 1))
        p[min(max(i, 0), n - 1)] = self.sub_conf
        return p

    def class_prior(self, adl):
        n = len(SUBTASKS[adl])
        return np.full(n, 1.0 / n)

    def duration(self, adl):
        return np.full(len(SUBTASKS[adl]), float(self.seg_frames))

    def duration_std(self, adl):
        return None

    def initial(self, adl):
        p = np.full(len(SUBTASKS[adl]), 0.05)
        p[0] = 1.0
        return p / p.sum()

    def loop_hazard(self, adl):
        return None

    def indicator_prior(self, adl):
        return np.full(len(SUBTASKS[adl]), 0.1)

    def transition(self, adl, indicator):
        # The habitual order 0 -> 1 -> 2 -> 0, almost deterministic.
        n = len(SUBTASKS[adl])
        t = np.full((n, n), 0.05)
        for i in range(n):
            t[i, (i + 1) % n] = 0.9
        return t / t.sum(axis=1, keepdims=True)

    def recall(self, adl, subtask, force_state):
        self.n_recall_calls += 1
        return self.profile.actuation(adl, subtask, force_state), self.recall_conf

    def sensor_ranges(self):
        return self.ranges

    def force_likelihood(self, adl):
        return None

    #: Per ADL, ``P(hold so far | sub-task)`` ``(n, 2)`` (None: the layers have none).
    held = None

    def held_likelihood(self, adl):
        return None if self.held is None else np.asarray(self.held[adl], dtype=np.float64)

    #: Window of the fake recent-motion classifier, frames (None: the layers have none).
    recent_window_frames = None

    def recent_class_prior(self, adl):
        if self.recent_window_frames is None:
            return None
        return np.full(len(SUBTASKS[adl]), 1.0 / len(SUBTASKS[adl]))

    def recent_subtask_proba(self, adl, acc_window):
        # The newest frame's sub-task, right and confident.
        if self.recent_window_frames is None:
            return None
        n = len(SUBTASKS[adl])
        p = np.full(n, 0.1 / (n - 1))
        p[min(max(round(float(acc_window[-1, 0])), 0), n - 1)] = 0.9
        return p

    #: Frames the fake EMG sub-task evidence reads (None: the layers have none).
    emg_frames = None

    def emg_subtask_frames(self):
        return self.emg_frames

    def emg_subtask_likelihood(self, adl, emg_frames):
        # EMG channel 1 holds the true sub-task index (see ``stream(..., emg_subtask=True)``).
        if self.emg_frames is None:
            return None
        i = round(float(np.median(emg_frames[:, 1])))
        lik = np.full(len(SUBTASKS[adl]), 0.2)
        lik[min(max(i, 0), lik.size - 1)] = 3.0
        return lik

    #: What the fake trials span (EMG up to ADL index + noise, acc steps of one sub-task).
    ranges = SensorRanges(emg_max=2.1, acc_abs_max=2.0, acc_step_max=1.0)


def stream(adl_index, seg_frames=30, n_cycles=3, warm=100, emg_subtask=False):
    """EMG/acc frames of one fake trial: ``warm`` frames of sub-task 0, then cycles of 0, 1, 2.

    Returns (emg, acc, subtask index per frame).
    """
    labels = [0] * warm
    for _ in range(n_cycles):
        for s in range(3):
            labels += [s] * seg_frames
    labels = np.asarray(labels)
    noise = np.random.default_rng(adl_index).uniform(0.01, 0.05, (labels.size, N_CH))
    emg = noise.copy()
    emg[:, 0] += adl_index
    if emg_subtask:
        emg[:, 1] += labels
    acc = np.zeros((labels.size, 3))
    acc[:, 0] = labels
    return emg, acc, labels
