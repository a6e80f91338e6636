"""Today's decisions, frame by frame, against the recorded reference (``golden.py``)."""

from __future__ import annotations

import golden
import numpy as np
import pytest

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reference():
    with np.load(golden.PATH, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="module")
def twin():
    return golden.dataset()


@pytest.mark.parametrize("setting", sorted(golden.settings()))
def test_decisions_equal_the_recorded_reference_frame_by_frame(reference, twin, setting):
    profile, data = twin
    ctrl = golden.fit(profile, data, golden.settings()[setting])
    for key, stream in golden.streams(data).items():
        got = golden.record(ctrl, stream)
        want_text = reference[f"{setting}/{key}/text"]
        assert got["text"].shape == want_text.shape, key
        bad = np.flatnonzero((got["text"] != want_text).any(axis=1))
        assert bad.size == 0, (
            f"{setting}/{key}: {bad.size} frames differ, first {bad[0]}: "
            f"{got['text'][bad[0]]} != {want_text[bad[0]]}")
        np.testing.assert_allclose(got["num"], reference[f"{setting}/{key}/num"],
                                   rtol=1e-9, atol=1e-12, err_msg=f"{setting}/{key}")
