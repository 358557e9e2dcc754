"""Physics that means the same at any frame rate and under capture noise (issue 22, METHOD.md §8, §11), on the shared
clips: the filtered momenta and forces agree across 30, 60 and native fps, survive ±0.3° jitter, and the filter
switched off (--filter-hz 0) reproduces the numbers from before it, bit for bit."""

from __future__ import annotations

import hashlib
import shutil

import numpy as np
import pytest

from mgcore.motion.dataset import load_motions
from mgcore.motion.jitter import rotation_columns, write_jittered
from mgcore.physics.body import GRAVITY_M_S2, build_body, compute_momentum

SETS = ("cmu-walks", "games105", "cmu131")
RATES = (30.0, 60.0, 0.0)  # 0: the clip's native rate (120, 60 or 100 fps)


def _stats(path, fps, filter_hz=6.0):
    g = load_motions(path, fps=fps, filter_hz=filter_hz).groups[0]
    body = build_body(g.skeleton)
    m = compute_momentum(g, body)
    grf = m.grf_n[:, 1] / (body.total_mass_kg * -GRAVITY_M_S2[1])
    return {"p": np.linalg.norm(m.linear, axis=1).mean(), "L": np.linalg.norm(m.angular, axis=1).mean(),
            "peak": grf.max(), "min": grf.min(), "grf_sum_n": m.grf_n[:, 1].sum(), "frames": g.n_frames,
            "impulse_n": (m.linear[-1, 1] - m.linear[0, 1]) * g.fps, "weight_n": body.total_mass_kg * 9.81}


@pytest.fixture(scope="module")
def per_rate(shared_bvh):
    """{"set/clip": [stats at 30, 60, native]} for every clip of SETS, each clip loaded alone."""
    return {f"{s}/{f.stem}": [_stats(f, fps) for fps in RATES]
            for s in SETS for f in sorted((shared_bvh / s).glob("*.bvh"))}


def _spread(rows, key):
    v = np.array([r[key] for r in rows])
    return (v.max() - v.min()) / v.min()


def test_momenta_and_grf_peaks_agree_across_rates(per_rate):
    assert len(per_rate) == 21
    for name, rows in per_rate.items():
        assert _spread(rows, "p") <= 0.05, name
        assert _spread(rows, "L") <= 0.05, name
        assert _spread(rows, "peak") <= 0.10, name


def test_cmu_walks_grf_is_a_walks_at_every_rate(per_rate):
    walks = {n: rows for n, rows in per_rate.items() if n.startswith("cmu-walks/")}
    assert len(walks) == 12
    for name, rows in walks.items():
        for r in rows:
            assert 1.0 <= r["peak"] <= 1.7, (name, r["peak"])
            assert r["min"] >= 0.0, (name, r["min"])


def test_mean_vertical_grf_is_body_weight(per_rate):
    # Per data set and rate, over all frames: within 1 % of M·g. Per clip the mean differs from M·g by exactly the
    # clip's vertical impulse Δp_y / T (a clip may start falling and end rising): that holds to 1 % of M·g as well.
    for s in SETS:
        for k in range(len(RATES)):
            rows = [rows[k] for n, rows in per_rate.items() if n.startswith(s + "/")]
            mean = sum(r["grf_sum_n"] for r in rows) / sum(r["frames"] for r in rows)
            assert abs(mean / rows[0]["weight_n"] - 1.0) <= 0.01, (s, RATES[k], mean / rows[0]["weight_n"])
    for name, rows in per_rate.items():
        for r in rows:
            expected = r["weight_n"] + r["impulse_n"] / r["frames"]
            assert abs(r["grf_sum_n"] / r["frames"] - expected) <= 0.01 * r["weight_n"], name


# --- ±0.3° jitter -----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def jittered_walks(shared_bvh, tmp_path_factory):
    """(clean folder, jittered folder): every cmu-walks clip, and a copy with ±0.3° uniform jitter on every
    rotation channel (seeded), both at the native 120 fps."""
    root = tmp_path_factory.mktemp("jitter")
    clean, noisy = root / "clean", root / "noisy"
    clean.mkdir()
    noisy.mkdir()
    for i, f in enumerate(sorted((shared_bvh / "cmu-walks").glob("*.bvh"))):
        shutil.copyfile(f, clean / f.name)
        write_jittered(f, noisy / f.name, 0.3, seed=i)
    return clean, noisy


def test_jittered_copies_carry_the_jitter_and_nothing_else(jittered_walks):
    from mgcore.motion.bvh import read_bvh

    clean, noisy = jittered_walks
    a, b = read_bvh(clean / "07_01.bvh"), read_bvh(noisy / "07_01.bvh")
    cols = rotation_columns(a)
    d = b.motion - a.motion
    assert 0.25 < np.abs(d[:, cols]).max() <= 0.3 + 1e-6 and abs(d[:, cols].mean()) < 0.01
    others = np.setdiff1d(np.arange(a.motion.shape[1]), cols)
    assert np.abs(d[:, others]).max() < 1e-5


def test_jitter_leaves_angular_momentum_and_grf_peaks(jittered_walks):
    clean, noisy = jittered_walks
    for f in sorted(clean.glob("*.bvh")):
        c, j = _stats(f, 0.0), _stats(noisy / f.name, 0.0)
        assert abs(j["L"] / c["L"] - 1) <= 0.05, f.stem
        assert abs(j["peak"] / c["peak"] - 1) <= 0.10, f.stem
    raw_c, raw_j = _stats(clean / "07_01.bvh", 0.0, 0), _stats(noisy / "07_01.bvh", 0.0, 0)
    assert raw_j["L"] / raw_c["L"] > 1.3  # the test can fail: unfiltered, the jitter raises |L| by ~60 %


def _momentum_candidates(folder, filter_hz):
    from mgcore.database.distance import build_database

    g = load_motions(folder, fps=0, filter_hz=filter_hz).groups[0]
    return len(build_database(g, compute_momentum(g, build_body(g.skeleton))).candidates["momentum"])


def test_jitter_does_not_multiply_momentum_candidates(jittered_walks, tmp_path):
    clean, noisy = jittered_walks
    for label, src in (("clean", clean), ("noisy", noisy)):
        (tmp_path / label).mkdir()
        for name in ("07_01", "07_02", "07_03", "07_04"):
            shutil.copyfile(src / f"{name}.bvh", tmp_path / label / f"{name}.bvh")
    n_clean, n_noisy = _momentum_candidates(tmp_path / "clean", 6.0), _momentum_candidates(tmp_path / "noisy", 6.0)
    assert 0 < n_noisy <= 1.5 * n_clean, (n_clean, n_noisy)


# --- Off means today's numbers ------------------------------------------------------------------------------------

# sha256 of (p, L, F_grf, τ, COM) computed by the code before the filter existed (commit 669a010).
BEFORE = {
    ("cmu-walks/07_01.bvh", 30.0): "9c93f89929d3a80fff0788eb834403ecab26f243bc304e74edf515300d41bb29",
    ("cmu-walks/07_01.bvh", 0.0): "4915f6923502249b43e22340a4ed10be10631775da72bf48645006fc8ed7a4e9",
    ("games105/walkF.bvh", 30.0): "df48a604148eb8e34f6f0effe8d755a56115bcb5f284d470874ee876415d38bb",
    ("games105/run_forward.bvh", 0.0): "cf179ff64842fa704e20f7ab97486ed3ba55132f803e5c89a7a9007e59f0c0d9",
}


def _digest(path, fps, filter_hz):
    g = load_motions(path, fps=fps, filter_hz=filter_hz).groups[0]
    m = compute_momentum(g, build_body(g.skeleton))
    h = hashlib.sha256()
    for a in (m.linear, m.angular, m.grf_n, m.torque_n_m, m.com_m):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("rel, fps", list(BEFORE))
def test_filter_off_reproduces_the_numbers_from_before_bit_for_bit(shared_bvh, rel, fps):
    assert _digest(shared_bvh / rel, fps, 0) == BEFORE[(rel, fps)]
    assert _digest(shared_bvh / rel, fps, 6.0) != BEFORE[(rel, fps)]
