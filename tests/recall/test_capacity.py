"""The analytical capacity model against exact enumeration and Monte-Carlo, and the Fig. 5 sweep."""

import json
import math

import numpy as np
import pytest

from shared_control.recall import capacity


def test_bit_agreement_small_cases_and_even_rule():
    assert capacity.bit_agreement(1) == 1.0
    assert capacity.bit_agreement(2) == capacity.bit_agreement(3) == pytest.approx(0.75)
    assert capacity.bit_agreement(4) == capacity.bit_agreement(5) == pytest.approx(11 / 16)
    # 1/2 + C(N-1, (N-1)/2) / 2^N, computed with exact integers
    for n in (7, 21, 101, 211):
        exact = 0.5 + math.comb(n - 1, (n - 1) // 2) / 2**n
        assert capacity.bit_agreement(n) == pytest.approx(exact, rel=1e-12)
    # large N: the Gaussian approximation 1/2 + 1/sqrt(2 pi N)
    assert capacity.bit_agreement(100001) - 0.5 == pytest.approx(
        1 / math.sqrt(2 * math.pi * 100001), rel=1e-4)
    with pytest.raises(ValueError, match="n_items"):
        capacity.bit_agreement(0)


def _brute_force(n_items, dim, m):
    """P(correct) by explicit sums over the correct distance and the number of tied distractors."""
    p = capacity.bit_agreement(n_items)
    q = 1 - p
    total = 0.0
    pd = [math.comb(dim, k) / 2**dim for k in range(dim + 1)]
    for k in range(dim + 1):
        pc = math.comb(dim, k) * q**k * p ** (dim - k)
        more = sum(pd[k + 1:])
        tie = pd[k]
        credit = sum(math.comb(m - 1, j) * tie**j * more ** (m - 1 - j) / (j + 1)
                     for j in range(m))
        total += pc * credit
    return total


@pytest.mark.parametrize(("n", "dim", "m"), [(3, 8, 2), (5, 16, 4), (4, 12, 19), (9, 30, 7)])
def test_analytical_matches_exact_enumeration(n, dim, m):
    assert capacity.recall_accuracy(n, dim, m) == pytest.approx(_brute_force(n, dim, m), abs=1e-12)


def test_analytical_limits_and_stability():
    assert capacity.recall_accuracy(212, 10_000, 1) == 1.0
    assert capacity.recall_accuracy(1, 64, 19) == pytest.approx(1.0)
    # the brief's figure: about 99.9% for N = 212 at D = 10,000 against 19 actuations
    assert capacity.recall_accuracy(212, 10_000, 19) == pytest.approx(0.9991, abs=5e-4)
    prev = 0.0
    for d in (256, 1024, 4096, 16384, 65536, 262144):
        a = capacity.recall_accuracy(300, d, 19)
        assert prev <= a <= 1.0 and np.isfinite(a)
        prev = a
    assert prev == pytest.approx(1.0)
    # more candidates or more items can only hurt
    assert capacity.recall_accuracy(212, 4096, 19) < capacity.recall_accuracy(212, 4096, 5)
    assert capacity.recall_accuracy(300, 4096, 19) < capacity.recall_accuracy(212, 4096, 19)
    d = capacity.min_dim(212, 19, 0.99)
    assert capacity.recall_accuracy(212, d, 19) >= 0.99 > capacity.recall_accuracy(212, d - 1, 19)


@pytest.mark.parametrize(("n", "dim", "m", "seed"),
                         [(51, 256, 19, 0), (4, 64, 19, 1), (212, 2048, 19, 2), (22, 256, 19, 3)])
def test_analytical_matches_monte_carlo(n, dim, m, seed):
    mc, se = capacity.monte_carlo_accuracy(n, dim, m, n_trials=3000, random_state=seed)
    assert capacity.recall_accuracy(n, dim, m) == pytest.approx(mc, abs=4 * se + 1e-3)


def test_capacity_experiment_runs_and_plots(tmp_path):
    from shared_control.data import default_profile
    from shared_control.experiments import capacity as exp

    res = exp.run(default_profile(), dims=(512, 2048), n_seeds=2,
                  variants=("naive", "two_pv", "corrected"))
    json.dumps(res)  # plain data only
    assert res["dims"] == [512, 2048] and res["paper"]["two_pv"] == 0.984
    two = res["variants"]["two_pv"]
    assert two["n_items"] == [212, 22] and two["pv_names"] == ["pv1", "pv2"]
    assert two["n_queries"] == [212, 88]
    assert len(two["mean"]) == len(two["std"]) == len(two["analytical"]) == 2
    assert two["mean"][1] > two["mean"][0]
    assert two["per_pv"]["pv2"]["mean"][1] == 1.0
    assert abs(two["analytical"][1] - two["mean"][1]) < 0.1
    assert len(two["structured"]) == 2 and set(two["structured_per_pv"]) == {"pv1", "pv2"}
    assert abs(two["structured"][1] - two["mean"][1]) < 0.1
    assert res["variants"]["corrected"]["analytical"] is None
    assert res["summary"]["min_dim_reaching_target"]["corrected"] == 2048
    out = tmp_path / "fig5.png"
    exp.plot(res, out)
    assert out.stat().st_size > 10_000
