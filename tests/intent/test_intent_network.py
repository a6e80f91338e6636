"""The numpy lookup tables of IntentModel equal pgmpy's inference on the same network."""

from __future__ import annotations

import numpy as np
import pytest

from shared_control.intent import IntentModel
from shared_control.intent._network import import_pgmpy

from ._corpus import corpus


@pytest.fixture(scope="module")
def pgmpy():
    return import_pgmpy()


@pytest.fixture(scope="module")
def data():
    seqs, inds = corpus(seed=4, n=6)
    # An extra trial with a sub-task seen only once, so some rows are backed off.
    seqs.append(("open_jar", ["grasp", "wipe", "untwist", "realign", "place_cap", "release"]))
    inds.append([0, 0, 1, 1, 0, 0])
    return seqs, inds


def _row(factor, labels):
    names = factor.state_names[factor.variables[0]]
    values = dict(zip(names, factor.values, strict=True))
    return np.array([values[lab] for lab in labels])


@pytest.mark.parametrize(("use_indicator", "noise"), [(True, 0.0), (False, 0.0), (True, 0.1)])
def test_lookup_table_equals_variable_elimination(data, pgmpy, use_indicator, noise):
    seqs, inds = data
    m = IntentModel(alpha=0.2, use_indicator=use_indicator, indicator_noise=noise)
    m.fit(seqs, inds)
    evidence_node = "observed_indicator_0" if noise else "indicator_0"
    for adl in m.adls_:
        labels = m.labels(adl)
        net = m.network(adl)
        assert net.check_model()
        bn = net.get_constant_bn()
        ve = pgmpy["VariableElimination"](bn)
        first = ve.query(["subtask_0"], show_progress=False)
        np.testing.assert_allclose(_row(first, labels), m.initial_[adl], atol=1e-12)
        evidences = (None, 0, 1) if use_indicator else (None,)
        for prev in labels:
            for ind in evidences:
                evidence = {"subtask_0": prev}
                if ind is not None:
                    evidence[evidence_node] = ind
                q = ve.query(["subtask_1"], evidence=evidence, show_progress=False)
                table = list(m.predict_proba_next(adl, prev, ind).values())
                np.testing.assert_allclose(_row(q, labels), table, atol=1e-12, err_msg=f"{prev}")


def test_lookup_table_equals_dbn_inference(data, pgmpy):
    seqs, inds = data
    m = IntentModel(alpha=0.2).fit(seqs, inds)
    adl = "open_jar"
    labels = m.labels(adl)
    inference = pgmpy["DBNInference"](m.network(adl))
    node = ("subtask", 1)
    for prev in labels:
        for ind in (0, 1):
            evidence = {("subtask", 0): prev, ("indicator", 0): ind}
            q = inference.forward_inference([node], evidence)[node]
            # DBNInference drops the state names: values are in label order.
            np.testing.assert_allclose(
                q.values, list(m.predict_proba_next(adl, prev, ind).values()), atol=1e-10
            )


def test_network_structure_and_cpds(data):
    seqs, inds = data
    m = IntentModel().fit(seqs, inds)
    net = m.network("comb_hair")
    edges = {(str(u[0]), u[1], str(v[0]), v[1]) for u, v in net.edges()}
    assert edges == {
        ("subtask", 0, "subtask", 1),
        ("indicator", 0, "subtask", 1),
        ("subtask", 0, "indicator", 0),
        ("subtask", 1, "indicator", 1),
    }
    cpd = net.get_cpds(("subtask", 1))
    assert cpd.state_names[("subtask", 1)] == list(m.labels("comb_hair"))
    markov = IntentModel(use_indicator=False).fit(seqs).network("comb_hair")
    assert {(str(u[0]), str(v[0])) for u, v in markov.edges()} == {("subtask", "subtask")}
