"""mgcore.study.paired: paired t verdicts, Holm, equivalence and the calibration's nominal rates."""

from __future__ import annotations

import numpy as np
import pytest

from mgcore.study.paired import calibrate, holm, paired, verdicts


def test_holm_matches_its_definition():
    p = np.array([0.01, 0.04, 0.03, 0.5])
    np.testing.assert_allclose(holm(p), [0.04, 0.09, 0.09, 0.5])


def test_paired_interval_and_verdicts():
    rng = np.random.default_rng(0)
    base = rng.normal(10.0, 2.0, 16)
    c = paired(base - 1.0 + rng.normal(0, 0.1, 16), base)
    assert c.ci_lo < -1.0 < c.ci_hi and c.p < 1e-6
    v = verdicts({"x": base * 0.7, "y": base + rng.normal(0, 0.05, 16), "z": base + rng.normal(0, 5, 16)},
                 {"x": base, "y": base, "z": base})
    assert v["x"][2] == "lower"
    assert v["y"][2] == "equivalent within ±10 %"
    assert v["z"][2].startswith("inconclusive (MDE")
    with pytest.raises(ValueError, match="n >= 2"):
        paired([1.0], [2.0])


def test_calibration_has_the_nominal_false_positive_rate_and_power():
    """Over many simulated studies: the A/A split says lower/higher in about 5 % of them; a −20 % effect with a
    10 % spread is seen as lower nearly always with 8 pairs."""
    rng = np.random.default_rng(1)
    fp = hits = 0
    n_studies = 400
    for _ in range(n_studies):
        vals = {"m": rng.normal(1.0, 0.1, 16)}
        cal = calibrate(vals)
        fp += cal["aa"]["m"][2] in ("lower", "higher")
        hits += cal["injected"]["m"][2] == "lower"
    assert fp / n_studies < 0.09
    assert hits / n_studies > 0.9
