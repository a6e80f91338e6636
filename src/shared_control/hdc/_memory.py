"""Item, level (continuous) and associative memories of bit-packed hypervectors."""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence

import numpy as np

from shared_control._numbers import check_number
from shared_control._rng import as_generator, name_seed
from shared_control.errors import ModelFormatError
from shared_control.hdc._ops import (
    check_dim,
    check_hv,
    n_words,
    pack,
    random,
    similarity,
    tail_mask,
    unpack,
)
from shared_control.state import check_array, check_field, check_keys, check_type

__all__ = ["AssociativeMemory", "ItemMemory", "LevelMemory"]


class _Named:
    """Lookup of a memory's names (``_index``: name -> row) shared by the memories below."""

    _index: dict
    _kind = "name"

    def _names(self) -> Sequence:
        raise NotImplementedError

    def __len__(self) -> int:
        return len(self._index)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    def index(self, name: Hashable) -> int:
        """Row of ``name``; ``KeyError`` naming it when unknown."""
        try:
            return self._index[name]
        except (KeyError, TypeError):
            raise KeyError(f"unknown {self._kind} {name!r}; known: {list(self._names())}") from None


class ItemMemory(_Named):
    """Named random symbols (channels, ADLs, sub-tasks, actuations).

    Each name gets its own random stream derived from one base seed, so the same seed and name
    always give the same vector, and adding a name leaves the other vectors unchanged.

    Parameters
    ----------
    names : sequence of str
        Distinct symbol names.
    dim : int
        Dimension D in bits.
    random_state : None, int, Generator or RandomState
        Seed of the base stream.
    """

    def __init__(self, names: Sequence[str], dim: int, random_state=None) -> None:
        names = tuple(str(n) for n in names)
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"names must be distinct, repeated: {dup}")
        self.dim = check_dim(dim)
        self.names = names
        self._base = int(as_generator(random_state).integers(0, 2**63 - 1))
        self._index = {n: i for i, n in enumerate(names)}
        self.vectors = np.empty((len(names), n_words(self.dim)), dtype=np.uint64)
        for i, n in enumerate(names):
            self.vectors[i] = random(1, self.dim, np.random.default_rng(name_seed(self._base, n)))

    @classmethod
    def from_vectors(cls, names: Sequence[str], vectors: np.ndarray, dim: int) -> ItemMemory:
        """Rebuild a memory from stored vectors (for loading saved models)."""
        dim = check_dim(dim)
        vectors = check_hv(vectors, "vectors", dim, min_ndim=2)
        names = tuple(str(n) for n in names)
        if vectors.shape != (len(names), n_words(dim)):
            raise ValueError(
                f"vectors has shape {vectors.shape}, expected {(len(names), n_words(dim))}"
            )
        if len(set(names)) != len(names):
            raise ValueError("names must be distinct")
        if np.any(vectors[:, -1] & ~tail_mask(dim)):
            raise ValueError("vectors has non-zero padding bits")
        self = cls.__new__(cls)
        self.dim, self.names, self._base = dim, names, -1
        self._index = {n: i for i, n in enumerate(names)}
        self.vectors = np.ascontiguousarray(vectors)
        return self

    _kind = "symbol"

    def _names(self) -> Sequence:
        return self.names

    def __getitem__(self, name: str) -> np.ndarray:
        return self.vectors[self.index(name)]

    def get(self, names: Iterable[str]) -> np.ndarray:
        """Vectors of several names, shape ``(k, n_words)``."""
        return self.vectors[[self.index(n) for n in names]]

    def cleanup(self, query: np.ndarray) -> tuple[str, float]:
        """The nearest symbol to one query vector and its similarity."""
        q = check_hv(query, "query", self.dim)
        if q.ndim != 1:
            raise ValueError(f"query must be one vector of shape (n_words,), got {q.shape}")
        sims = similarity(q, self.vectors, self.dim)
        i = int(np.argmax(sims))
        return self.names[i], float(sims[i])

    def cleanup_batch(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the nearest symbols and the full similarity matrix ``(m, len(self))``."""
        sims = similarity(queries, self.vectors, self.dim)
        return np.argmax(sims, axis=-1), sims


class LevelMemory:
    """Continuous item memory: ``n_levels`` vectors for quantised values in ``[low, high]``.

    Level 0 is random; each next level flips ``D / 2 / (n_levels - 1)`` bits never flipped
    before, so neighbouring levels are similar, similarity falls linearly with level distance,
    and the two ends are orthogonal (D / 2 bits apart).

    Parameters
    ----------
    n_levels : int
        Number of quantisation levels (at least 2).
    dim : int
        Dimension D in bits.
    low, high : float
        Value range mapped onto the levels; values outside clip to the ends.
    random_state : None, int, Generator or RandomState
    """

    def __init__(self, n_levels: int, dim: int, low: float = 0.0, high: float = 1.0,
                 random_state=None) -> None:
        self.n_levels = check_number(n_levels, "n_levels", low=2, integer=True)
        low, high = check_number(low, "low"), check_number(high, "high")
        if not high > low:
            raise ValueError(f"need finite low < high, got low={low!r}, high={high!r}")
        self.dim = check_dim(dim)
        self.low, self.high = low, high
        gen = as_generator(random_state)
        base = random(1, self.dim, gen)[0]
        order = gen.permutation(self.dim)[: self.dim // 2]
        chunks = np.array_split(order, self.n_levels - 1)
        bits = np.zeros((self.n_levels, self.dim), dtype=bool)
        for lvl in range(1, self.n_levels):
            bits[lvl] = bits[lvl - 1]
            bits[lvl, chunks[lvl - 1]] = True

        flips = pack(bits)
        self.vectors = np.bitwise_xor(flips, base[None, :])

    def quantize(self, values, low=None, high=None) -> np.ndarray:
        """Level index of each value (clipping out-of-range values); NaN raises.

        ``low`` and ``high`` override the memory's range and broadcast against ``values``
        (per-channel ranges, for example).
        """
        v = np.asarray(values, dtype=np.float64)
        if np.isnan(v).any():
            raise ValueError("values contain NaN: cannot map NaN to a level")
        lo = self.low if low is None else np.asarray(low, dtype=np.float64)
        hi = self.high if high is None else np.asarray(high, dtype=np.float64)
        span = np.where(np.asarray(hi - lo) > 0, hi - lo, 1.0)
        frac = np.clip((v - lo) / span, 0.0, 1.0)
        return np.rint(frac * (self.n_levels - 1)).astype(np.intp)

    def encode(self, values, low=None, high=None) -> np.ndarray:
        """Level vectors of ``values``, shape ``(*values.shape, n_words)``."""
        return self.vectors[self.quantize(values, low, high)]


class AssociativeMemory(_Named):
    """Class prototypes from integer bit counts; online updates after finalising.

    Parameters
    ----------
    dim : int
        Dimension D in bits.
    random_state : None, int, Generator or RandomState
        Seeds the tie-break vector used when a bit count is exactly half the examples.

    Attributes
    ----------
    classes : list
        Class labels in insertion order (the row order of ``counts`` and ``prototypes``).
        Change them with :meth:`relabel`, never by assignment.
    counts : ndarray of int64, shape (n_classes, dim)
        Number of examples of each class with each bit set.
    n_examples : ndarray of int64, shape (n_classes,)
        Number of examples added to each class.
    """

    #: Version of the :meth:`to_state` layout.
    STATE_VERSION = 1

    def __init__(self, dim: int, random_state=None) -> None:
        self.dim = check_dim(dim)
        self.classes: list[Hashable] = []
        self._index: dict[Hashable, int] = {}
        self.counts = np.zeros((0, self.dim), dtype=np.int64)
        self.n_examples = np.zeros(0, dtype=np.int64)
        gen = as_generator(random_state)
        self._tie = random(1, self.dim, gen)[0]
        self._prototypes: np.ndarray | None = None

    _kind = "class"

    def _names(self) -> Sequence:
        return self.classes

    @property
    def tie(self) -> np.ndarray:
        """A copy of the tie-break vector ``(n_words,)``: the bit taken when a count is a tie."""
        return self._tie.copy()

    def _class_index(self, label: Hashable) -> int:
        if label not in self._index:
            self._index[label] = len(self.classes)
            self.classes.append(label)
            self.counts = np.vstack([self.counts, np.zeros((1, self.dim), dtype=np.int64)])
            self.n_examples = np.append(self.n_examples, 0)
        return self._index[label]

    def add(self, label: Hashable, vectors: np.ndarray) -> None:
        """Add one ``(n_words,)`` or several ``(k, n_words)`` example vectors to class ``label``."""
        v = check_hv(vectors, "vectors", self.dim)
        v = v.reshape(-1, v.shape[-1])
        if v.shape[0] == 0:
            raise ValueError("vectors is empty: nothing to add")

        i = self._class_index(label)
        self.counts[i] += unpack(v, self.dim).sum(axis=0, dtype=np.int64)
        self.n_examples[i] += v.shape[0]
        self._prototypes = None

    def relabel(self, mapping: Mapping[Hashable, Hashable]) -> None:
        """Rename classes in place, keeping their counts and row order.

        Parameters
        ----------
        mapping : mapping
            Old label -> new label. Labels not in ``mapping`` keep their name.

        Raises
        ------
        KeyError
            When ``mapping`` names a class the memory does not hold.
        ValueError
            When two classes would end up with the same label.
        """
        unknown = [k for k in mapping if k not in self._index]
        if unknown:
            raise KeyError(f"relabel: unknown class(es) {unknown}; known: {self.classes}")
        new = [mapping.get(c, c) for c in self.classes]
        if len(set(new)) != len(new):
            raise ValueError(f"relabel would merge classes: {new}")
        self.classes = new
        self._index = {c: i for i, c in enumerate(new)}

    def finalize(self) -> np.ndarray:
        """Binary prototypes ``(n_classes, n_words)`` by majority of each class's examples."""
        if not self.classes:
            raise ValueError("the associative memory is empty: add examples first")

        twice = 2 * self.counts
        n = self.n_examples[:, None]
        tie = unpack(self._tie, self.dim).astype(bool)[None, :]
        bits = (twice > n) | ((twice == n) & tie)
        self._prototypes = pack(bits)
        return self._prototypes

    @property
    def prototypes(self) -> np.ndarray:
        """The binary prototypes, finalised on demand after any update."""
        if self._prototypes is None:
            self.finalize()
        return self._prototypes

    def similarity(self, queries: np.ndarray) -> np.ndarray:
        """Similarity of queries ``(*, n_words)`` to every prototype, shape ``(*, n_classes)``."""
        return similarity(queries, self.prototypes, self.dim)

    def predict(self, queries: np.ndarray) -> list:
        """Label of the most similar prototype for each query ``(m, n_words)``."""
        sims = self.similarity(np.atleast_2d(queries))
        return [self.classes[i] for i in np.argmax(sims, axis=-1)]

    # -------------------------------------------------------------------------- persistence
    def to_state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The memory as JSON-able metadata and plain arrays (see :meth:`from_state`).

        Returns
        -------
        meta : dict
            ``type``, ``version``, ``dim`` and ``classes`` (each label an ``int`` or ``str``).
        arrays : dict of str to ndarray
            ``counts`` int64 ``(n_classes, dim)``, ``n_examples`` int64 ``(n_classes,)`` and
            ``tie`` uint64 ``(n_words,)``.

        Raises
        ------
        ValueError
            When a class label is neither an integer nor a string (it could not be stored).
        """
        classes = []
        for c in self.classes:
            if isinstance(c, np.generic):
                c = c.item()
            if isinstance(c, bool) or not isinstance(c, int | str):
                raise ValueError(f"class label {c!r} cannot be saved: use int or str labels")
            classes.append(c)
        meta = {"type": "AssociativeMemory", "version": self.STATE_VERSION, "dim": self.dim,
                "classes": classes}
        arrays = {"counts": self.counts.astype(np.int64, copy=True),
                  "n_examples": self.n_examples.astype(np.int64, copy=True),
                  "tie": self._tie.copy()}
        return meta, arrays

    @classmethod
    def from_state(cls, meta: dict, arrays: Mapping[str, np.ndarray]) -> AssociativeMemory:
        """Rebuild a memory from :meth:`to_state` output, checking every field.

        Raises
        ------
        ModelFormatError
            Naming the key when the type, version, dimension, labels or any array is wrong
            (dtype, shape, negative counts, counts above the number of examples, padding bits).
        """
        check_type(meta, "AssociativeMemory", (cls.STATE_VERSION,))
        where = getattr(meta, "path", "")  # the prefix of a nested state, for messages
        check_keys(meta, ["dim", "classes"])
        dim = check_field(meta, "dim", int, low=1)
        classes = check_field(meta, "classes", list)
        if any(isinstance(c, bool) or not isinstance(c, int | str) for c in classes):
            raise ModelFormatError(f"state field '{where}classes': labels must be int or str")
        if len(set(classes)) != len(classes):
            raise ModelFormatError(f"state field '{where}classes': repeated labels in {classes}")
        k = len(classes)
        n_ex = check_array(arrays, "n_examples", dtype=np.int64, shape=(k,), low=0)
        counts = check_array(arrays, "counts", dtype=np.int64, shape=(k, dim), low=0)
        tie = check_array(arrays, "tie", dtype=np.uint64, shape=(n_words(dim),))
        if (counts > n_ex[:, None]).any():
            raise ModelFormatError(f"array '{where}counts': bit counts above n_examples")
        if tie[-1] & ~tail_mask(dim):
            raise ModelFormatError(f"array '{where}tie': non-zero padding bits")
        self = cls.__new__(cls)
        self.dim = dim
        self.classes = list(classes)
        self._index = {c: i for i, c in enumerate(self.classes)}
        self.counts = np.ascontiguousarray(counts, dtype=np.int64).copy()
        self.n_examples = np.ascontiguousarray(n_ex, dtype=np.int64).copy()
        self._tie = np.ascontiguousarray(tie).copy()
        self._prototypes = None
        return self

