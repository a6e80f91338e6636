"""Data layer: the user's profile, recordings (trials and datasets) and their file formats.

- :class:`Profile` — ADLs, sub-tasks, loops and the actuation mapping (``profiles/README.md``).
- The shared vocabulary: :data:`FORCE_STATES`, :data:`RELATIVE_ACTUATIONS`, :data:`LABEL_SEP`.
- :class:`Trial`, :class:`Dataset`, :func:`mav` — recordings as 20 Hz frames.
- :class:`Session` — a continuous stream of several activities with rest between them.
- :meth:`Dataset.save` / :meth:`Dataset.load` — the HDF5 format (``docs/data-format.md``).
- :func:`load_sequences` — sequence corpora in JSON Lines.
- :func:`load_flexemg`, :func:`flexemg_windows`, :func:`load_flexemg_arraymap` — the flexemg
  real recordings (``shared_control.data._flexemg``).

The synthetic twin lives in :mod:`shared_control.data.synthetic` (import it explicitly).
"""

from shared_control.data._dataset import Dataset, Segment, Trial, mav
from shared_control.data._flexemg import flexemg_windows, load_flexemg, load_flexemg_arraymap
from shared_control.data._io import (
    FORMAT_NAME,
    FORMAT_VERSION,
    load_sequences,
    save_sequences,
)
from shared_control.data._postures import (
    DEFAULT_POSTURES,
    ENGAGED_MIN,
    FINGERS,
    POSTURE_FIELDS,
    TIGHTEN_MAX_STEPS,
    TIGHTEN_STEP,
    HandPosture,
    HandState,
    PostureTable,
    load_postures,
    resolve_postures,
)
from shared_control.data._profile import (
    PAPER_PROFILE_PATH,
    PROFILE_LIMITS,
    Loop,
    Profile,
    SubtaskSpec,
    default_profile,
)
from shared_control.data._session import Session
from shared_control.data._vocabulary import (
    FORCE_STATES,
    HINT_MOTIONS,
    HINT_POSTURES,
    LABEL_SEP,
    RELATIVE_ACTUATIONS,
)

__all__ = [
    "DEFAULT_POSTURES",
    "ENGAGED_MIN",
    "FINGERS",
    "FORCE_STATES",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "HINT_MOTIONS",
    "HINT_POSTURES",
    "LABEL_SEP",
    "PAPER_PROFILE_PATH",
    "POSTURE_FIELDS",
    "PROFILE_LIMITS",
    "RELATIVE_ACTUATIONS",
    "TIGHTEN_MAX_STEPS",
    "TIGHTEN_STEP",
    "Dataset",
    "HandPosture",
    "HandState",
    "Loop",
    "PostureTable",
    "Profile",
    "Segment",
    "Session",
    "SubtaskSpec",
    "Trial",
    "default_profile",
    "flexemg_windows",
    "load_flexemg",
    "load_flexemg_arraymap",
    "load_postures",
    "load_sequences",
    "mav",
    "resolve_postures",
    "save_sequences",
]
