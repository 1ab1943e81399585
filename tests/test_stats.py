"""The statistics every chapter's claims share (issue 23, ``experiments/stats.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sp

from thesis_lib.experiments import stats


def test_paired_greater():
    x = np.arange(10) + 1.0
    t = stats.paired_greater(x + 0.5, x)
    assert t.n == 10 and t.p < 0.01 and t.holds
    assert not stats.paired_greater(x, x + 0.5).holds
    same = stats.paired_greater(x, x)
    assert same.p == 1.0 and not same.holds
    t = stats.paired_greater([1.0, np.nan, 3.0], [0.0, 1.0, 2.0])
    assert t.n == 2
    none = stats.paired_greater([np.nan], [1.0])
    assert none.n == 0 and np.isnan(none.p) and not none.holds


def test_paired_test_with_no_difference_is_not_significant():
    t = stats.paired_test([0.5] * 10, [0.5] * 10)
    assert t["p"] == t["p_greater"] == t["p_less"] == 1.0
    assert t["diff"] == 0.0 and t["wins"] == t["losses"] == 0


def test_paired_test_is_the_wilcoxon_signed_rank_test_both_ways():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=12), rng.normal(size=12) - 0.4
    t = stats.paired_test(a, b)
    assert t["p"] == pytest.approx(sp.wilcoxon(a, b).pvalue)
    assert t["p_greater"] == pytest.approx(sp.wilcoxon(a, b, alternative="greater").pvalue)
    assert t["p_less"] == pytest.approx(sp.wilcoxon(a, b, alternative="less").pvalue)
    assert t["wins"] + t["losses"] == 12 and t["diff"] == pytest.approx(np.mean(a - b))
    assert t["sem"] == pytest.approx(np.std(a - b, ddof=1) / np.sqrt(12))
    # the one-sided question is the same test
    assert stats.paired_greater(a, b).p == t["p_greater"]


def test_combined_verdict():
    assert stats.combined([True, True]) == "holds"
    assert stats.combined([True, False]) == "partly"
    assert stats.combined([False, False]) == "fails"
    # with the number of tests the claim asks for
    assert stats.combined([], 2) == "not tested"
    assert stats.combined([True], 2) == "partly"
    assert stats.combined([True, True], 2) == "holds"
    assert stats.combined([False], 2) == "fails"
