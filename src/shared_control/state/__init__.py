"""Estimator state: validation helpers and the one on-disk container of every fitted model.

Every estimator of the package describes its fitted state as a pair ``(meta, arrays)``:

- ``meta``: a JSON-able dict (str, int, float, bool, None, list, dict) holding at least
  ``"type"`` (the class name) and ``"version"`` (an int);
- ``arrays``: a dict of plain numeric :class:`numpy.ndarray` (no object dtype), keys without
  any prefix.

``to_state()`` produces the pair, the classmethod ``from_state(meta, arrays)`` rebuilds the
estimator and checks *every* field and array with the helpers below, so that whatever it accepts
predicts without crashing. Each helper raises :class:`~shared_control.errors.ModelFormatError`
naming the key (with the path of nested states, ``recognizer/hdc/dim``) and the problem.

Composites store their children with :func:`nest` and read them back with :func:`unnest`.

Saving and loading (one container for every estimator and for ``SharedController``):

- :func:`save_state` ``(directory, meta, arrays, *, kind, force=False, provenance=None)``
  writes a folder with a checksummed manifest, atomically replacing an earlier state (only
  with ``force``), never through a symbolic link, under a writer lock;
- :func:`load_state` ``(directory, *, kind) -> (meta, arrays)`` verifies the manifest, bounds
  every size before reading and returns :class:`StateDict` objects whose errors name the
  folder; :func:`read_provenance` returns the caller's provenance record;
- :func:`check_target` tells before any work whether :func:`save_state` may write a folder;
- :func:`atomic_writer` / :func:`atomic_write_bytes` write single files (datasets, reports) the
  same way: new temporary in the same folder (``O_EXCL | O_NOFOLLOW``), fsync, rename;
  :func:`temp_name` names such a temporary (``.{name}.{pid}.{token}.tmp``) for writers that
  make their own (the video of ``sim``), and :func:`clean_stale` removes those of killed runs;
- :func:`open_regular` / :func:`read_regular` open a user's file for reading, refusing a FIFO,
  device, socket or folder (never blocking on one), and :func:`open_hdf5` /
  :func:`hdf5_members` read an HDF5 file the same way, refusing links out of it, virtual
  datasets and external storage (every reader of the project's files uses them).

The folder layout and the caps are in ``docs/data-format.md``.

The package's private modules, one idea each: ``_checks`` (:class:`StateDict` and the
``check_*`` helpers), ``_nesting`` (:func:`nest`, :func:`unnest`), ``_codecs`` (the bounded JSON
and ``.npz`` codecs and their caps), ``_container`` (the folder: manifest, save, load,
recovery), ``_atomic`` (atomic writes, the writer lock, temporaries of killed runs) and
``_files`` (reading a user's file: regular files only, HDF5 without links out). They
import only :mod:`shared_control.errors` and one another (no layer: every layer imports them).

Example
-------
>>> import numpy as np
>>> meta = {"type": "Scaler", "version": 1, "n_channels": 2}
>>> arrays = {"mean": np.zeros(2)}
>>> check_type(meta, "Scaler")
1
>>> check_field(meta, "n_channels", int, low=1)
2
>>> check_array(arrays, "mean", dtype="f", shape=(2,), finite=True).shape
(2,)
>>> check_field(meta, "scale", float)
Traceback (most recent call last):
...
shared_control.errors.ModelFormatError: state field 'scale': missing
>>> import tempfile, pathlib
>>> folder = pathlib.Path(tempfile.mkdtemp()) / "scaler"
>>> _ = save_state(folder, meta, arrays, kind="Scaler")
>>> m, a = load_state(folder, kind="Scaler")
>>> m == meta, np.array_equal(a["mean"], arrays["mean"])
(True, True)
"""

from __future__ import annotations

from shared_control.state._atomic import (
    STALE_AGE_S,
    atomic_write_bytes,
    atomic_writer,
    clean_stale,
    dir_lock,
    temp_name,
)
from shared_control.state._checks import (
    StateDict,
    check_array,
    check_field,
    check_keys,
    check_type,
)
from shared_control.state._codecs import (
    MAX_ARRAY_BYTES,
    MAX_ARRAYS,
    MAX_ARRAYS_FILE_BYTES,
    MAX_JSON_BYTES,
    MAX_JSON_DEPTH,
    MAX_PROVENANCE_BYTES,
)
from shared_control.state._container import (
    FORMAT,
    VERSION,
    check_target,
    load_state,
    read_kind,
    read_provenance,
    save_state,
)
from shared_control.state._files import hdf5_members, open_hdf5, open_regular, read_regular
from shared_control.state._nesting import nest, unnest

__all__ = [
    "FORMAT",
    "MAX_ARRAYS",
    "MAX_ARRAYS_FILE_BYTES",
    "MAX_ARRAY_BYTES",
    "MAX_JSON_BYTES",
    "MAX_JSON_DEPTH",
    "MAX_PROVENANCE_BYTES",
    "STALE_AGE_S",
    "VERSION",
    "StateDict",
    "atomic_write_bytes",
    "atomic_writer",
    "check_array",
    "check_field",
    "check_keys",
    "check_target",
    "check_type",
    "clean_stale",
    "dir_lock",
    "hdf5_members",
    "load_state",
    "nest",
    "open_hdf5",
    "open_regular",
    "read_kind",
    "read_provenance",
    "read_regular",
    "save_state",
    "temp_name",
    "unnest",
]
