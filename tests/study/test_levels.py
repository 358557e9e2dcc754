"""Paired verdicts: lower / higher / equivalent / inconclusive with MDE, and the multiplicity corrections."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.study.levels import (
    EQUIVALENT,
    HIGHER,
    INCONCLUSIVE,
    LOWER,
    benjamini_hochberg,
    holm,
    level_verdicts,
    paired_verdict,
    summarize_levels,
)


def _walks(n, seed=0, cv=0.3):
    rng = np.random.default_rng(seed)
    return np.exp(rng.normal(0.0, cv, n))


def test_a_true_20_percent_reduction_is_lower_with_enough_walks():
    b = _walks(200, 1)
    a = 0.8 * _walks(200, 2)
    v = paired_verdict(a, b)
    assert v.kind == LOWER
    assert v.ci[0] < -0.2 < v.ci[1] or abs(v.effect + 0.2) < 0.1
    assert v.mde < 0.2


def test_the_same_arm_with_other_seeds_is_equivalent_with_many_walks_and_inconclusive_with_few():
    v = paired_verdict(_walks(400, 3), _walks(400, 4))
    assert v.kind == EQUIVALENT
    few = paired_verdict(_walks(5, 3), _walks(5, 4))
    assert few.kind == INCONCLUSIVE
    assert few.mde > 0.1
    assert "MDE" in few.words()


def test_pairing_shrinks_the_interval():
    base = _walks(50, 5, cv=0.5)
    noise = _walks(50, 6, cv=0.05)
    paired = paired_verdict(0.9 * base * noise, base)
    unpaired = paired_verdict(0.9 * base * noise, np.roll(base, 7))
    assert paired.kind == LOWER
    assert paired.mde < unpaired.mde / 3


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.5, 2.0), st.floats(0.1, 10.0))
def test_swapping_the_arms_mirrors_the_verdict_and_scaling_changes_nothing(seed, ratio, scale):
    b = _walks(30, seed)
    a = ratio * _walks(30, seed + 1)
    v = paired_verdict(a, b)
    w = paired_verdict(scale * a, scale * b)
    assert w.kind == v.kind and w.effect == pytest.approx(v.effect, rel=1e-9, abs=1e-12)
    s = paired_verdict(b, a)
    assert {v.kind, s.kind} in ({LOWER, HIGHER}, {EQUIVALENT}, {INCONCLUSIVE})
    assert np.sign(s.effect) == -np.sign(v.effect) or v.effect == 0
    assert s.p == pytest.approx(v.p) and s.mde == pytest.approx(v.mde)


def test_holm_and_bh_match_hand_computed_values():
    p = np.array([0.01, 0.04, 0.03, 0.005, np.nan])
    np.testing.assert_allclose(holm(p)[:4], [0.03, 0.06, 0.06, 0.02])
    assert np.isnan(holm(p)[4])
    np.testing.assert_allclose(benjamini_hochberg(p)[:4], [0.02, 0.04, 0.04, 0.02])


def test_level_verdicts_correct_for_many_levels():
    rng = np.random.default_rng(7)
    # 20 levels of pure noise: without a correction a few come out significant, with Holm none (nearly always)
    a = np.exp(rng.normal(0, 0.3, (20, 12)))
    b = np.exp(rng.normal(0, 0.3, (20, 12)))
    raw = sum(v.kind in (LOWER, HIGHER) for v in level_verdicts(a, b, correction="none"))
    corrected = sum(v.kind in (LOWER, HIGHER) for v in level_verdicts(a, b, correction="holm"))
    assert corrected <= raw
    assert corrected == 0
    s = summarize_levels(level_verdicts(0.7 * a[:, :] * 0 + 0.7 * b, b))  # a = 0.7 b exactly: lower everywhere
    assert s.kind == LOWER and s.counts[LOWER] == 20
    with pytest.raises(ValueError):
        level_verdicts(a, b, correction="bonferroni?")


def test_undefined_samples_are_not_measurable():
    v = paired_verdict([1.0], [1.0])
    assert v.kind == INCONCLUSIVE and np.isnan(v.effect)
    assert summarize_levels([v]).kind == "not measurable"
