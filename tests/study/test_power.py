"""mgcore.study.power: fronts scored on common evaluation walks, paired verdicts per level, and the sweep's own
calibration (A/A and an injected 0.8× effect)."""

from __future__ import annotations

import numpy as np
import pytest

from mgcore.study import power
from mgcore.study.levels import LOWER, level_verdicts, summarize_levels
from mgcore.study.sweep import FineGrids, make_grid, run_sweep


@pytest.fixture(scope="module")
def small_sweep(builtin_db):
    group, db = builtin_db
    grid = make_grid(pc=(0.01, 0.02), lin=(30.0, 60.0), ang=(6.0,))
    return run_sweep(db, group, grid, seconds=30.0, seeds=range(4), fine=FineGrids(pc=8, joint_pc=3, joint=2,
                     momentum=3), eval_walks=120)


def test_the_sweep_scores_every_front_on_common_evaluation_walks(small_sweep):
    ev = small_sweep.evaluation
    assert ev is not None and len(ev.seeds) == 120 and ev.seeds[0] == power.EVAL_SEED0  # not the selection seeds
    t = small_sweep.table
    assert {"random@1", "random@2"} <= {a for a, _ in ev.fronts}
    assert set(np.unique(t["grid"])) >= {"report", "fine", "control", "control1", "control2"}
    fr = ev.fronts[("pointcloud", "walk_mean_D")]
    rows = power.arm_rows(t, "pointcloud")
    for i, lv in enumerate(ev.levels):  # the front graph is the lowest selection value covering the level
        ok = rows[(t["coverage"][rows] >= lv) & np.isfinite(t["walk_mean_D"][rows])]
        if ok.size == 0:
            assert fr[i] == -1
        else:
            assert t["walk_mean_D"][fr[i]] == t["walk_mean_D"][ok].min()
    s = ev.samples("pointcloud", "walk_mean_D")
    assert s.shape == (len(ev.levels), 120) and np.isfinite(s[fr >= 0]).mean() > 0.9
    assert "power_s" in small_sweep.timings and small_sweep.info["power"]["eval_walks"] == 120


def test_an_injected_20_percent_reduction_comes_out_lower(small_sweep):
    ev = small_sweep.evaluation
    st = power.study(ev)
    cal = st.calibration
    # (the default design's power is measured in docs/experiment.md; this small one has half-minute walks)
    assert cal.rate("injected", "walk_mean_D") >= 0.5
    assert cal.rate("aa", "walk_mean_D") >= 0.9
    # injected straight into one arm's walks: the verdict across levels is "lower"
    x, y = power._halves(ev, "pointcloud", "walk_mean_D")
    ok = np.isfinite(x).any(axis=1)
    assert summarize_levels(level_verdicts(0.8 * x[ok], y[ok])).kind == LOWER
    assert summarize_levels(level_verdicts(x[ok], y[ok])).kind != LOWER
    c = st.get("hybrid", "pointcloud", "walk_mean_D")
    assert c is not None and len(c.verdicts) == c.levels.size > 0
    r = st.get("hybrid", "pointcloud", "walk_mean_D", robust=True)
    assert all(rv.mde >= cv.mde - 1e-12 for rv, cv in zip(r.verdicts, c.verdicts, strict=True))


def test_held_out_clips_pick_thresholds_on_one_half_and_score_them_on_the_other(small_sweep, builtin_db):
    group, db = builtin_db
    clip = np.asarray(group.clip_index)
    for h in (0, 1):
        half = power.half_database(db, group, h)
        for table in half.candidates.values():
            assert np.all(clip[np.asarray(table.a)] % 2 == h) and np.all(clip[np.asarray(table.b)] % 2 == h)
    ho = small_sweep.evaluation.held_out
    assert ho is not None and ho.graphs > 0
    c = ho.comparisons["walk_mean_D"]
    assert c.a == "hybrid" and c.b == "pointcloud" and len(c.verdicts) == c.levels.size > 0
    picked = ho.picked[("hybrid", "walk_mean_D")]
    t = small_sweep.table
    assert all(p < 0 or (t["mode"][p] == "hybrid" and t["grid"][p] in ("report", "fine")) for p in picked)
