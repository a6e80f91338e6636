"""The HDC parts of the C library are bit-exact with Python on held-out twin trials."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shared_control import hdc
from shared_control.data import FORCE_STATES
from shared_control.device import words32


def _parts(ctl):
    rec = ctl.layers_.adl_recognizer
    return rec, rec.classifier_, int(rec.classifier_.dim)


def test_spatial_vectors_are_bit_exact(tiny_controller, host_lib, held_out):
    _, clf, dim = _parts(tiny_controller)
    for trial in held_out:
        want = words32(clf.encode_frames(trial.emg), dim)
        got = np.stack([host_lib.encode_frame(f) for f in trial.emg])
        np.testing.assert_array_equal(got, want, err_msg=trial.id)


def test_dead_channels_are_left_out_as_in_python(tiny_controller, host_lib, held_out):
    _, clf, dim = _parts(tiny_controller)
    emg = np.array(held_out[0].emg[:40], dtype=np.float64)
    emg[:, ::3] = 0.0  # the missing value: these electrodes are dead
    emg[5] = 0.0  # a frame of dead electrodes only: the tie vector
    want = words32(clf.encode_frames(emg), dim)
    got = np.stack([host_lib.encode_frame(f) for f in emg])
    np.testing.assert_array_equal(got, want)


def test_adl_window_distances_and_argmax_are_exact(tiny_controller, host_lib, held_out):
    rec, clf, dim = _parts(tiny_controller)
    protos = clf.memory_.prototypes
    window = int(tiny_controller.window_frames)
    n_checked = 0
    for trial in held_out:
        enc = clf.streaming_encoder(window)
        host_lib.reset()
        for t, frame in enumerate(trial.emg):
            enc.push(frame)
            assert host_lib.emg_push(frame) == 0
            if t + 1 < clf.ngram:
                assert host_lib.adl_vector() is None
                continue
            v = enc.partial_vector()
            np.testing.assert_array_equal(host_lib.adl_vector(), words32(v, dim))
            best, proto_d, _ = host_lib.adl_distances()
            np.testing.assert_array_equal(proto_d, hdc.hamming(v[None, :], protos))
            proba = rec.proba_encoded(v[None, :])[0]
            assert best == int(np.argmax(proba))
            # the softmax's exponentials are expf (single precision, as on the Cortex-M4)
            np.testing.assert_allclose(host_lib.adl_proba(), proba, rtol=1e-6, atol=1e-9)
            n_checked += 1
    assert n_checked > 500


def test_emg_reset_restarts_the_window(tiny_controller, host_lib, held_out):
    _, clf, dim = _parts(tiny_controller)
    emg = held_out[1].emg
    host_lib.reset()
    for f in emg[:150]:
        host_lib.emg_push(f)
    host_lib.emg_reset()
    enc = clf.streaming_encoder(int(tiny_controller.window_frames))
    for f in emg[150:230]:
        host_lib.emg_push(f)
        enc.push(f)
    np.testing.assert_array_equal(host_lib.adl_vector(), words32(enc.partial_vector(), dim))


def test_indicator_distances_and_states_match(tiny_controller, host_lib, held_out):
    rec = tiny_controller.layers_.adl_recognizer
    adls = list(tiny_controller.layers_.adls)
    n_ind = 0
    for trial in held_out:
        host_lib.reset()
        for t, frame in enumerate(trial.emg[:260]):
            host_lib.emg_push(frame)
            if t + 1 < 5 or t % 3:
                continue
            win = np.asarray(trial.emg[max(0, t + 1 - 100): t + 1]).T
            for a, adl in enumerate(adls):
                labels = tiny_controller.profile.subtasks(adl)
                d, p = host_lib.indicator(a)
                np.testing.assert_allclose(p, rec.indicator_states(win, adl, labels),
                                           rtol=1e-9, atol=1e-12)
                ind = rec.indicators_.get(adl)
                if ind is not None:
                    v = ind.encode(win[None, :, -int(rec.indicator_frames):])
                    np.testing.assert_array_equal(d, hdc.hamming(v, ind.memory_.prototypes))
                    n_ind += 1
    assert n_ind > 50


def test_recall_matches_every_query(tiny_controller, host_lib):
    layers = tiny_controller.layers_
    dim = int(layers.recall_model.dim_)
    for a, adl in enumerate(layers.adls):
        for s, sub in enumerate(tiny_controller.profile.subtasks(adl)):
            for f, fs in enumerate(FORCE_STATES):
                act, conf = layers.recall(adl, sub, fs)
                best, d1, d2 = host_lib.recall(a, s, f)
                assert layers.recall_model.actuations_[best] == act
                assert (min(d2, dim) - d1) / dim == conf


def test_bad_input_gives_error_codes(host_lib, held_out):
    host_lib.reset()
    bad = np.array(held_out[0].emg[0], dtype=np.float64)
    bad[3] = np.nan
    assert host_lib.emg_push(bad) == -1
    assert host_lib.acc_push([0.0, np.inf, 0.0]) == -1
    with pytest.raises(ValueError, match="error -2"):
        host_lib.recall(0, 99, 0)
    with pytest.raises(ValueError, match="error -2"):
        host_lib.recall(0, 0, 4)
    with pytest.raises(ValueError, match="shape"):
        host_lib.emg_push(np.zeros(3))
    r, d = host_lib.step(held_out[0].emg[0], held_out[0].acc[0], 7)
    assert r == -2 and d.safe and d.force_state == -1 and d.adl == -1


def test_state_size_is_the_printed_constant(tiny_export, host_lib):
    _, report = tiny_export
    assert host_lib.state_bytes == report.state_bytes
    header = (tiny_export[0] / "sc_model.h").read_text()
    assert f"#define SC_STATE_BYTES {report.state_bytes}\n" in header
    assert f"{report.state_bytes} bytes" in report.summary()


FLEXEMG = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "flexemg"


def test_encoding_is_bit_exact_on_a_flexemg_recording(tiny_controller, host_lib):
    """Real EMG (flexemg 001-Session1Test, trial 1, the first 59 of its 64 channels) mapped
    onto the fitted channel ranges (and 20 % beyond, so the end levels clip)."""
    if not (FLEXEMG / "001-Session1Test").is_dir():
        pytest.skip(f"no flexemg recordings at {FLEXEMG}")
    from shared_control.data import load_flexemg

    session = load_flexemg(FLEXEMG / "001-Session1Test", trials=[1])
    _, clf, dim = _parts(tiny_controller)
    emg = np.asarray(session.trials[0].emg, dtype=np.float64)[:, : clf.n_channels_]
    low, high = clf.channel_low_, clf.channel_high_
    frames = low + (emg - 0.1) * 1.2 * (high - low)
    frames[frames <= 0] = 0.0  # below the range: a dead electrode's missing value
    want = words32(clf.encode_frames(frames), dim)
    got = np.stack([host_lib.encode_frame(f) for f in frames])
    np.testing.assert_array_equal(got, want)
    enc = clf.streaming_encoder(int(tiny_controller.window_frames))
    host_lib.reset()
    for f in frames[:150]:
        enc.push(f)
        host_lib.emg_push(f)
    np.testing.assert_array_equal(host_lib.adl_vector(), words32(enc.partial_vector(), dim))


@pytest.fixture(scope="module")
def level_model(tiny_profile, tiny_twin, tmp_path_factory, host_lib):
    """The tiny controller with the paper's level encoder (channel XOR level binding);
    ``host_lib`` only for its skip without a C compiler."""
    from shared_control.control import SharedController, fit_layers
    from shared_control.device import HostLibrary, export_controller
    from shared_control.recognition import ADLRecognizer

    train = tiny_twin.select(trials=[0, 1])
    ctl = SharedController(tiny_profile, dim=1024, n_kernels=84, random_state=1)
    rec = ADLRecognizer(dim=1024, encoder="level", random_state=3).fit(train)
    layers = fit_layers(tiny_profile, train, **ctl.layer_params(), adl_recognizer=rec)
    ctl = SharedController.from_layers(tiny_profile, layers, dim=1024, n_kernels=84,
                                       random_state=1)
    out = tmp_path_factory.mktemp("level")
    export_controller(ctl, out / "c")
    return ctl, HostLibrary(out / "c", out / "host")


def test_level_encoder_is_bit_exact(level_model, held_out):
    ctl, lib = level_model
    _, clf, dim = _parts(ctl)
    assert clf.encoder == "level"
    protos = clf.memory_.prototypes
    for trial in held_out:
        np.testing.assert_array_equal(np.stack([lib.encode_frame(f) for f in trial.emg]),
                                      words32(clf.encode_frames(trial.emg), dim))
        enc = clf.streaming_encoder(int(ctl.window_frames))
        lib.reset()
        for t, f in enumerate(trial.emg[:300]):
            enc.push(f)
            lib.emg_push(f)
            if t + 1 >= clf.ngram:
                v = enc.partial_vector()
                np.testing.assert_array_equal(lib.adl_vector(), words32(v, dim))
                np.testing.assert_array_equal(lib.adl_distances()[1],
                                              hdc.hamming(v[None, :], protos))


def test_weighted_encoder_is_exact_at_the_extreme_levels(tiny_controller, host_lib):
    # the table sums reach their largest total with every channel at its top level; a frame
    # at the lowest levels leaves the anchor alone, and random frames cross the ranges
    _, clf, dim = _parts(tiny_controller)
    _, arr = clf.to_state()
    low, high = arr["channel_low"], arr["channel_high"]
    rng = np.random.default_rng(3)
    frames = np.vstack([high + 1.0, low, (low + high) / 2,
                        low + rng.random((40, low.size)) * (high - low) * 1.2])
    frames = np.maximum(frames, 1e-6)  # not the missing value (0.0)
    want = words32(clf.encode_frames(frames), dim)
    got = np.stack([host_lib.encode_frame(f) for f in frames])
    np.testing.assert_array_equal(got, want)


def test_weighted_encoder_with_32_bit_sums_is_bit_exact(tiny_profile, tiny_twin, held_out,
                                                       tmp_path, host_lib):
    """1,024 levels: the levels can sum past 32,767, so the table holds 32-bit sums and the
    bit is bit 31 of the biased sum (``host_lib`` only for its skip without a C compiler)."""
    from shared_control.control import SharedController, fit_layers
    from shared_control.device import HostLibrary, export_controller
    from shared_control.recognition import ADLRecognizer

    train = tiny_twin.select(trials=[0, 1])
    ctl = SharedController(tiny_profile, dim=1024, n_kernels=84, random_state=1)
    rec = ADLRecognizer(dim=1024, n_levels=1024, random_state=3).fit(train)
    layers = fit_layers(tiny_profile, train, **ctl.layer_params(), adl_recognizer=rec)
    ctl = SharedController.from_layers(tiny_profile, layers, dim=1024, n_kernels=84,
                                       random_state=1)
    export_controller(ctl, tmp_path / "c")
    lib = HostLibrary(tmp_path / "c", tmp_path / "host")
    assert lib.manifest["scalars"]["WB_WIDE"] == 1
    _, clf, dim = _parts(ctl)
    _, arr = clf.to_state()
    low, high = arr["channel_low"], arr["channel_high"]
    frames = np.vstack([np.maximum(high + 1.0, 1e-6), np.maximum(low, 1e-6),
                        held_out[0].emg[:200]])
    np.testing.assert_array_equal(np.stack([lib.encode_frame(f) for f in frames]),
                                  words32(clf.encode_frames(frames), dim))


@pytest.mark.parametrize("n_words", [1, 2, 3, 7, 8, 9, 15, 16, 17, 31, 32, 61, 256, 313])
def test_hamming_counts_every_bit(host_lib, n_words):
    # the carry-save tree takes eight words at a time and the words after the last eight
    # one by one
    import ctypes

    rng = np.random.default_rng(n_words)
    a = rng.integers(0, 2**32, n_words, dtype=np.uint64).astype(np.uint32)
    b = rng.integers(0, 2**32, n_words, dtype=np.uint64).astype(np.uint32)
    b[0] = ~a[0]  # a word of 32 differing bits
    fn = host_lib.lib.sc_hamming
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int32]
    fn.restype = ctypes.c_int32
    want = int(np.unpackbits((a ^ b).view(np.uint8)).sum())
    assert fn(a.ctypes.data, b.ctypes.data, n_words) == want
    ones = np.full(n_words, 0xFFFFFFFF, dtype=np.uint32)
    zeros = np.zeros(n_words, dtype=np.uint32)
    assert fn(ones.ctypes.data, zeros.ctypes.data, n_words) == 32 * n_words
