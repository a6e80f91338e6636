"""Short-term intent prediction: one dynamic Bayesian network per ADL (the paper, Sec. III-C).

Each ADL's network relates the sub-task of a segment to the sub-task and the binary EMG indicator
of the segment before it (Fig. 1b), queried as ``P(subtask_t | subtask_{t-1}, indicator_{t-1})``.
The conditionals are fitted by counting transitions with numpy and additive (Dirichlet) smoothing,
then compiled into a lookup table; :meth:`IntentModel.network` wraps the very same tables into
pgmpy ``TabularCPD`` s, so the network can be printed, checked and extended with pgmpy's tools.

Notation used below: ``K`` sub-task labels of an ADL, ``e`` the indicator (1 = "the current
repetition of a recurrent sub-task is the last one"), ``i`` the previous sub-task, ``j`` the next.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.exceptions import NotFittedError

from shared_control._numbers import check_number
from shared_control.errors import UnknownLabelError
from shared_control.intent._checks import (
    DURATION_MODELS,
    MAX_SMOOTHING,
    UNKNOWN_POLICIES,
    check_indicator,
    check_indicators,
    check_sequences,
    check_vocabulary,
)
from shared_control.intent._network import build_network
from shared_control.intent._state import model_from_state, model_to_state
from shared_control.intent._tables import (
    AdlTables,
    code_trials,
    count_tables,
    prior_hazard,
    reshape_by_visits,
)

__all__ = ["IntentModel"]


class IntentModel(BaseEstimator):
    """Predict the user's next sub-task with one dynamic Bayesian network per ADL.

    The network of an ADL (the paper's Fig. 1b) has, per segment ``t``, the sub-task ``S_t`` and
    the binary EMG indicator ``E_t`` ("this repetition of a recurrent sub-task is the last one"),
    with ``S_t -> E_t`` inside a slice and ``S_{t-1} -> S_t``, ``E_{t-1} -> S_t`` across slices.
    Predictions are the query ``P(S_t | S_{t-1}, E_{t-1})``.

    Parameters
    ----------
    alpha : float, default=0.1
        Additive (symmetric Dirichlet) smoothing added to every count: each table row is
        ``(n_ij + alpha) / (n_i + K alpha)``, so a transition never seen in training keeps a small
        nonzero probability (about ``alpha / n_i``). 0.1 keeps the habitual transition dominant
        with the 4 training trials per subject of the paper (one observation gives it
        ``1.1 / (1 + 0.1 K)``, 0.5 with ``K = 12`` labels) while still letting the Bayesian filter
        of the integration layer recover from a wrong step.
    use_indicator : bool, default=True
        Condition on the EMG indicator of the previous segment. ``False`` gives the first-order
        Markov chain ``P(S_t | S_{t-1})`` (the baseline), and predictions ignore any indicator.
    duration_aware : bool, default=False
        Beyond the paper (its Sec. IV-D future work): also fit, per (ADL, sub-task), a hazard of
        going back round a loop as a function of how many times the previous sub-task has been
        done in the trial, which shifts the network's prediction (see Notes). Used by the
        ``*_history`` and ``*_sequence`` methods, which see the trial so far; the single-step
        methods and :meth:`transition_matrix` stay first-order.
    duration_model : {"logistic", "empirical"}, default="logistic"
        Form of the hazard ``P(continue | k)``: a logistic ``sigmoid(a + b (k - 1))`` (smooth, so
        it extrapolates to repeat counts never seen in training); or the continue fraction
        observed at each visit count ``k``, shrunk towards the sub-task's overall rate (a count
        never reached in training takes the rate of the one before). On the synthetic twin the
        logistic form is the more robust with a noisy indicator (``docs/intent.md``).
    duration_penalty : float, default=1.0
        Regularisation of the hazard: the pseudo-count of the shrinkage (empirical) or the L2
        strength on the slope ``b`` (logistic, keeps it finite when a user always stops after
        exactly the same number of repetitions).
    indicator_noise : float in [0, 0.5), default=0.0
        Assumed probability that a hard (0/1) indicator given at prediction time is flipped
        (the errors of layer 1's EMG indicator; training uses the true indicator). 0 is the
        paper's model; above 0 the evidence becomes ``P(E_{t-1} = 1 | observed)`` by Bayes'
        rule with the prior ``P(E = 1 | S = i)``, and :meth:`network` gains an
        ``observed_indicator`` child of each ``indicator`` node. Soft indicator values are
        taken as already calibrated probabilities and are not changed.
    unknown_subtask : {"prior", "raise"}, default="prior"
        What a previous sub-task the ADL never showed in training does: ``"prior"`` predicts the
        ADL's prior, the distribution of sub-tasks over every segment ``t >= 1`` (an unknown label
        says nothing about where in the ADL the user is, so the first-segment distribution would be
        biased towards the start); ``"raise"`` raises :class:`UnknownLabelError`.

    Attributes
    ----------
    adls_ : tuple of str
        ADLs seen in training, in order of first appearance.
    classes_ : dict of str to ndarray of str
        Per ADL, the sub-task labels (training order of first appearance, or the ``labels``
        passed to :meth:`fit`); probability arrays are ordered by them.
    n_sequences_ : dict of str to int
        Training sequences per ADL.
    initial_, prior_, indicator_prior_ : dict of str to ndarray of shape (K,)
        ``P(S_0)``, the unknown-sub-task fallback and ``P(E = 1 | S = i)``.
    conditional_ : dict of str to ndarray of shape (2, K, K)
        ``P(S_t = j | S_{t-1} = i, E_{t-1} = e)`` indexed ``[e, i, j]`` (the lookup table).
    hazard_table_ : dict of str to ndarray of shape (K, M)
        Empirical duration hazard ``P(continue | k)`` per previous sub-task and visit count
        ``k = 1 .. M`` (NaN rows where not fitted; all NaN without ``duration_aware``).
    hazard_coef_ : dict of str to ndarray of shape (K, 2)
        Logistic hazard ``[a, b]`` per previous sub-task (NaN rows where not fitted, and all NaN
        unless ``duration_model="logistic"``).

    Notes
    -----
    *Fitting.* Transitions ``i -> j`` are counted with the indicator ``e`` of segment ``i``.
    Without indicators (any corpus of plain sequences) every segment counts as ``e = 0``. A row
    ``(i, e)`` never seen backs off to the indicator-free row of ``i``; a sub-task never seen as a
    previous one (e.g. the last sub-task of the ADL) backs off to the ADL's prior. These backed-off
    rows are part of the table and of the pgmpy CPDs alike. ``P(E = 1 | S = i)`` is the smoothed
    fraction ``(n_i1 + alpha) / (n_i + 2 alpha)`` over segments with a successor.

    *Start of a trial.* Segment 0 has no previous one: ``previous=None`` gives ``P(S_0)``, the
    smoothed first-segment distribution. The paper (and :meth:`score`) evaluates from ``t = 1``.

    *Soft indicator.* A probability ``p`` in (0, 1) (e.g. the EMG indicator's output) mixes the
    two conditionals, ``(1 - p) P(. | i, 0) + p P(. | i, 1)`` (Jeffrey's rule); ``None``
    marginalises with ``P(E = 1 | S = i)``.

    *Duration-aware.* At step ``t`` the previous sub-task ``i`` has been done ``k`` times in the
    trial so far; the step *continues* (``Z = 1``) when the next sub-task was already done earlier
    in the trial (another comb stroke, another untwist) and *moves on* (``Z = 0``) otherwise. Per
    (ADL, ``i``) with both outcomes in training, a hazard ``q_k = P(Z = 1 | k)`` is fitted
    (``duration_model``). The first-order row (given the indicator, if any) puts mass ``B`` on
    the sub-tasks already done in the trial; the prediction moves that mass to
    ``sigmoid(logit B + logit q_k - logit q)``, with ``q`` the sub-task's overall continue rate
    (naive Bayes: the row carries the indicator's evidence, the hazard the repeat count's),
    keeping the proportions inside the done and not-done groups. Where ``q_k = q`` the
    first-order row is unchanged. Sub-tasks without a fitted hazard keep the first-order row.
    """

    def __init__(
        self,
        alpha: float = 0.1,
        use_indicator: bool = True,
        duration_aware: bool = False,
        duration_model: str = "logistic",
        duration_penalty: float = 1.0,
        indicator_noise: float = 0.0,
        unknown_subtask: str = "prior",
    ) -> None:
        self.alpha, self.use_indicator, self.duration_aware = alpha, use_indicator, duration_aware
        self.duration_model, self.duration_penalty = duration_model, duration_penalty
        self.indicator_noise, self.unknown_subtask = indicator_noise, unknown_subtask

    # ------------------------------------------------------------------ fitting

    def _check_params(self) -> None:
        for name in ("alpha", "duration_penalty"):
            check_number(getattr(self, name), name, low=0.0, high=MAX_SMOOTHING)
        check_number(self.indicator_noise, "indicator_noise", low=0.0, high=0.5, high_open=True)
        if self.duration_model not in DURATION_MODELS:
            raise ValueError(
                f"duration_model must be one of {DURATION_MODELS}, got {self.duration_model!r}"
            )
        if self.unknown_subtask not in UNKNOWN_POLICIES:
            raise ValueError(
                f"unknown_subtask must be one of {UNKNOWN_POLICIES}, got {self.unknown_subtask!r}"
            )

    def fit(
        self,
        sequences: Iterable[tuple[str, Sequence[str]]],
        indicators: Iterable[Sequence[int]] | None = None,
        *,
        labels: Mapping[str, Sequence[str]] | None = None,
    ) -> IntentModel:
        """Fit one network per ADL from labelled trials.

        Parameters
        ----------
        sequences : iterable of (str, sequence of str)
            One ``(adl, [sub-task of segment 0, 1, ...])`` per trial (``Dataset.sequences()``).
        indicators : iterable of sequence of {0, 1}, optional
            Parallel to ``sequences``: the EMG indicator of each segment (``Dataset.indicators()``).
            The indicator of segment ``t - 1`` is the evidence for segment ``t``. Ignored when
            ``use_indicator=False``; without it every segment counts as indicator 0.
        labels : mapping of str to sequence of str, optional
            Per ADL, the full sub-task vocabulary (e.g. ``{a: profile.subtasks(a)}``), so that
            sub-tasks absent from the training trials still get smoothed probability. A trial
            with a sub-task outside its ADL's vocabulary raises :class:`UnknownLabelError`.

        Returns
        -------
        IntentModel
            ``self``.
        """
        self._check_params()
        seqs = check_sequences(sequences)
        inds = None
        if indicators is not None:
            inds = check_indicators(indicators, seqs)
        if not self.use_indicator:
            inds = None
        vocab = check_vocabulary(labels)

        label_lists, coded = code_trials(seqs, inds, vocab)
        tables: dict[str, AdlTables] = {}
        for adl, trials in coded.items():
            tables[adl] = count_tables(tuple(label_lists[adl]), trials, self.duration_aware)
            self._compile(tables[adl])
        self._set_fitted(tables, {adl: len(trials) for adl, trials in coded.items()})
        return self

    def _compile(self, tab: AdlTables) -> None:
        tab.compile(
            float(self.alpha),
            self.duration_model,
            float(self.duration_penalty),
            float(self.indicator_noise),
        )

    def _set_fitted(self, tables: dict[str, AdlTables], n_sequences: dict[str, int]) -> None:
        self._tables = tables
        self.adls_ = tuple(tables)
        self.classes_ = {a: np.array(t.labels, dtype=object) for a, t in tables.items()}
        self.n_sequences_ = dict(n_sequences)
        self.initial_ = {a: t.initial for a, t in tables.items()}
        self.prior_ = {a: t.prior for a, t in tables.items()}
        self.indicator_prior_ = {a: t.indicator_prior for a, t in tables.items()}
        self.conditional_ = {a: t.conditional for a, t in tables.items()}
        self.hazard_table_ = {a: t.hazard_table for a, t in tables.items()}
        self.hazard_coef_ = {a: t.hazard_coef for a, t in tables.items()}

    # ------------------------------------------------------------------ lookups

    def _check_fitted(self) -> dict[str, AdlTables]:
        tables = getattr(self, "_tables", None)
        if tables is None:
            raise NotFittedError("this IntentModel is not fitted yet; call fit() first")
        return tables

    def _table(self, adl: str) -> AdlTables:
        tables = self._check_fitted()
        try:
            return tables[adl]
        except (KeyError, TypeError):
            known = list(tables)
            raise UnknownLabelError(f"unknown ADL {adl!r}; the model knows {known}") from None

    def _code(self, tab: AdlTables, adl: str, previous: Any) -> int:
        """Index of ``previous``; -1 for the start of a trial, -2 for an unknown sub-task."""
        if previous is None:
            return -1
        c = tab.index.get(previous) if isinstance(previous, str) else None
        if c is not None:
            return c
        if self.unknown_subtask == "raise":
            raise UnknownLabelError(
                f"ADL {adl!r} has no sub-task {previous!r}; known: {list(tab.labels)}"
            )
        return -2

    def _indicator(self, value: Any, where: str) -> float | None:
        v = check_indicator(value, where)
        return v if self.use_indicator else None

    def labels(self, adl: str) -> tuple[str, ...]:
        """The sub-task labels of ``adl``, in the order of every probability array."""
        return self._table(adl).labels

    # ------------------------------------------------------------------ single step

    def predict_proba_next(
        self, adl: str, previous: str | None, indicator: float | None = None
    ) -> dict[str, float]:
        """``P(S_t | S_{t-1} = previous, E_{t-1} = indicator)`` for one step.

        Parameters
        ----------
        adl : str
            The ADL (from layer 1); unknown raises :class:`UnknownLabelError`.
        previous : str or None
            The sub-task of the previous segment; ``None`` at the start of a trial (gives the
            first-segment distribution). An unknown sub-task follows ``unknown_subtask``.
        indicator : {0, 1}, float in [0, 1] or None, optional
            The EMG indicator of the previous segment. ``None`` marginalises it with its fitted
            prior given ``previous``; a float is soft evidence. Ignored by the Markov-chain model.

        Returns
        -------
        dict of str to float
            Probability of every label of the ADL (in ``labels(adl)`` order), summing to 1.
        """
        tab = self._table(adl)
        row = tab.row(self._code(tab, adl, previous), self._indicator(indicator, "indicator"))
        return dict(zip(tab.labels, row.tolist(), strict=True))

    def predict_next(
        self, adl: str, previous: str | None, indicator: float | None = None
    ) -> str:
        """The most probable next sub-task (ties go to the first label in ``labels`` order)."""
        tab = self._table(adl)
        row = tab.row(self._code(tab, adl, previous), self._indicator(indicator, "indicator"))
        return tab.labels[int(np.argmax(row))]

    # ------------------------------------------------------------------ batches

    def predict_proba_next_batch(
        self,
        adl: str,
        previous: Sequence[str | None],
        indicators: Sequence[float | None] | None = None,
    ) -> np.ndarray:
        """:meth:`predict_proba_next` for many steps of one ADL at once.

        Parameters
        ----------
        adl : str
            The ADL.
        previous : sequence of str or None
            Previous sub-task of every step.
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``previous``; ``None`` (the whole argument or an element) marginalises.

        Returns
        -------
        ndarray of shape (n_steps, K)
            Rows ordered by ``labels(adl)``.
        """
        tab = self._table(adl)
        n = len(previous)
        if indicators is not None and len(indicators) != n:
            raise ValueError(f"indicators has {len(indicators)} entries but previous has {n}")
        codes = np.array([self._code(tab, adl, p) for p in previous], dtype=np.int64)
        w = None
        if indicators is not None:
            vals = [check_indicator(v, f"indicators[{m}]") for m, v in enumerate(indicators)]
            if self.use_indicator:
                w = np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
        return tab.rows(codes, w)

    def predict_next_batch(
        self,
        adl: str,
        previous: Sequence[str | None],
        indicators: Sequence[float | None] | None = None,
    ) -> list[str]:
        """:meth:`predict_next` for many steps of one ADL at once."""
        proba = self.predict_proba_next_batch(adl, previous, indicators)
        labels = self._table(adl).labels
        return [labels[c] for c in np.argmax(proba, axis=1)] if len(proba) else []

    # ------------------------------------------------------------------ history (duration-aware)

    def predict_proba_next_history(
        self,
        adl: str,
        history: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> dict[str, float]:
        """Next-sub-task probabilities given the whole trial so far.

        Parameters
        ----------
        adl : str
            The ADL.
        history : sequence of str
            Sub-tasks of segments ``0 .. t-1`` (empty at the start of a trial).
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``history``; only the last entry (the evidence ``E_{t-1}``) is used.

        Returns
        -------
        dict of str to float
            As :meth:`predict_proba_next`. With ``duration_aware=True`` the repeat count of the
            previous sub-task and the set of sub-tasks already done reshape the row (class Notes);
            otherwise it equals ``predict_proba_next(adl, history[-1], indicators[-1])``.
        """
        tab = self._table(adl)
        if indicators is not None and len(indicators) != len(history):
            raise ValueError(
                f"indicators has {len(indicators)} entries but history has {len(history)}"
            )
        codes = [self._code(tab, adl, h) for h in history]
        ind = None
        if indicators is not None and len(indicators):
            ind = self._indicator(indicators[-1], "indicators[-1]")
        row = self._history_row(tab, codes, ind)
        return dict(zip(tab.labels, row.tolist(), strict=True))

    def predict_next_history(
        self,
        adl: str,
        history: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> str:
        """The most probable next sub-task given the trial so far."""
        proba = self.predict_proba_next_history(adl, history, indicators)
        return max(proba, key=proba.__getitem__)

    def _history_row(
        self, tab: AdlTables, codes: list[int], ind: float | None, observed: bool = True
    ) -> np.ndarray:
        """Duration-aware row; ``observed=False`` takes a 0/1 ``ind`` as the true indicator."""
        if not codes:
            return tab.initial
        prev = codes[-1]
        if not self.duration_aware or prev < 0:
            return tab.row(prev, ind)
        if ind is not None and 0.0 < ind < 1.0:
            # Soft evidence: mix the predictions given each true indicator value.
            row0 = self._history_row(tab, codes, 0.0, observed=False)
            return (1.0 - ind) * row0 + ind * self._history_row(tab, codes, 1.0, observed=False)
        base = (
            tab.row(prev, ind)
            if ind is None or observed
            else tab.conditional[int(ind), prev]
        )
        return reshape_by_visits(tab, base, codes)

    def hazard(self, adl: str, subtask: str, n_visits: int) -> float | None:
        """Fitted prior ``P(continue)`` after the ``n_visits``-th occurrence of ``subtask``.

        "Continue" means that the next sub-task is one already done in the trial (another round
        of a loop). Returns ``None`` when no hazard was fitted for it (``duration_aware=False``,
        or the sub-task always continued or always moved on in training).
        """
        tab = self._table(adl)
        c = tab.index.get(subtask)
        if c is None:
            raise UnknownLabelError(f"ADL {adl!r} has no sub-task {subtask!r}")
        n_visits = check_number(n_visits, "n_visits", low=1, integer=True)
        if not tab.hazard_fitted[c]:
            return None
        return prior_hazard(tab, c, n_visits)

    def predict_proba_sequence(
        self,
        adl: str,
        sequence: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> np.ndarray:
        """Predicted distribution of every segment ``t = 1 ..`` of a trial from its true past.

        Parameters
        ----------
        adl : str
            The ADL.
        sequence : sequence of str
            The trial's sub-tasks (ideal input: the true previous sub-tasks are the evidence).
        indicators : sequence of {0, 1, float, None}, optional
            Parallel to ``sequence``.

        Returns
        -------
        ndarray of shape (len(sequence) - 1, K)
            Row ``t - 1`` predicts ``sequence[t]``.
        """
        if indicators is not None and len(indicators) != len(sequence):
            raise ValueError(
                f"indicators has {len(indicators)} entries but sequence has {len(sequence)}"
            )
        if not self.duration_aware:
            prev_ind = None if indicators is None else list(indicators[:-1])
            return self.predict_proba_next_batch(adl, list(sequence[:-1]), prev_ind)
        tab = self._table(adl)
        codes = [self._code(tab, adl, s) for s in sequence]
        out = np.empty((max(len(codes) - 1, 0), len(tab.labels)))
        for t in range(1, len(codes)):
            ind = None
            if indicators is not None:
                ind = self._indicator(indicators[t - 1], f"indicators[{t - 1}]")
            out[t - 1] = self._history_row(tab, codes[:t], ind)
        return out

    def predict_sequence(
        self,
        adl: str,
        sequence: Sequence[str],
        indicators: Sequence[float | None] | None = None,
    ) -> list[str]:
        """Most probable sub-task of every segment ``t = 1 ..`` (:meth:`predict_proba_sequence`)."""
        proba = self.predict_proba_sequence(adl, sequence, indicators)
        labels = self._table(adl).labels
        return [labels[c] for c in np.argmax(proba, axis=1)] if len(proba) else []

    def score(
        self,
        sequences: Iterable[tuple[str, Sequence[str]]],
        indicators: Iterable[Sequence[float | None]] | None = None,
    ) -> float:
        """Accuracy of next-sub-task prediction over every step ``t >= 1`` (repetitions included).

        Returns NaN when no sequence has a second segment.
        """
        seqs = check_sequences(sequences)
        inds = None if indicators is None else check_indicators(indicators, seqs, soft=True)
        hits = total = 0
        for n, (adl, seq) in enumerate(seqs):
            pred = self.predict_sequence(adl, seq, None if inds is None else inds[n])
            hits += sum(p == s for p, s in zip(pred, seq[1:], strict=True))
            total += len(pred)
        return hits / total if total else float("nan")

    # ------------------------------------------------------------------ filtering support

    def transition_matrix(
        self, adl: str, indicator: float | None = None
    ) -> tuple[tuple[str, ...], np.ndarray]:
        """The first-order transition matrix of ``adl`` for Bayesian filtering.

        Parameters
        ----------
        adl : str
            The ADL.
        indicator : {0, 1}, float in [0, 1] or None, optional
            Evidence on the previous segment's indicator, as in :meth:`predict_proba_next`.

        Returns
        -------
        labels : tuple of str
            Row and column order.
        matrix : ndarray of shape (K, K)
            ``matrix[i, j] = P(S_t = labels[j] | S_{t-1} = labels[i], indicator)``; rows sum to 1.
            A forward step is ``belief_t = belief_{t-1} @ matrix``. The duration term is not in it.
        """
        tab = self._table(adl)
        ind = self._indicator(indicator, "indicator")
        if ind is None:
            m = tab.marginal
        else:
            m = (1.0 - ind) * tab.conditional[0] + ind * tab.conditional[1]
        return tab.labels, m.copy()

    # ------------------------------------------------------------------ pgmpy

    def network(self, adl: str):
        """The pgmpy ``DynamicBayesianNetwork`` of ``adl``, with its ``TabularCPD`` s.

        The CPDs hold exactly the model's tables: ``P(subtask_0)`` (first segment),
        ``P(indicator_t | subtask_t)`` and ``P(subtask_1 | subtask_0, indicator_0)``; nodes are
        ``("subtask", t)`` and ``("indicator", t)``, state names the sub-task labels and 0/1.
        Without the indicator it is the Markov chain ``subtask_0 -> subtask_1``. Use
        ``.get_constant_bn()`` for the two-slice ``DiscreteBayesianNetwork`` (nodes
        ``subtask_0`` ...) and pgmpy's ``VariableElimination`` or ``DBNInference`` on it. The
        returned object is a fresh copy; editing it does not change this model.
        """
        tab = self._table(adl)
        if self.use_indicator:
            return build_network(
                tab.labels,
                tab.initial,
                tab.conditional,
                tab.indicator_prior,
                indicator_noise=float(self.indicator_noise),
            )
        return build_network(tab.labels, tab.initial, tab.marginal, None)

    # ------------------------------------------------------------------ persistence

    def to_state(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """The fitted model as JSON-able ``meta`` and integer count ``arrays`` (no pickle).

        ``meta`` holds the type, version, parameters and per ADL its name, labels and number of
        training sequences; ``arrays`` the counts of every ADL (``adl{i}/first_counts``,
        ``adl{i}/transition_counts``, ``adl{i}/visit_counts``; layout in
        ``shared_control.intent._state``). The probability tables are recompiled on load, so a
        saved model cannot carry tables that disagree with its counts.
        """
        return model_to_state(self)

    @classmethod
    def from_state(cls, meta: Mapping[str, Any], arrays: Mapping[str, np.ndarray]) -> IntentModel:
        """Rebuild a model saved by :meth:`to_state`, with identical predictions.

        Raises
        ------
        ModelFormatError
            Naming the field or array for anything malformed: type or version, unknown keys,
            parameters out of range, duplicate ADLs or labels, counts that are negative, not
            integers, of the wrong shape, or inconsistent with each other or the parameters.
        """
        return model_from_state(cls, meta, arrays)
