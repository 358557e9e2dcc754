"""mgcore.motion.filtering: the zero-lag low-pass of what the physics differentiates, and how the loader applies it
(per clip, at the native rate, before resampling; 0 = off)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import FIXTURES
from hypothesis import given, settings
from hypothesis import strategies as st

from mgcore.motion import filtering
from mgcore.motion.dataset import load_motions
from mgcore.motion.kinematics import euler_to_quat, quat_conj, quat_mul, rotation_angle


def _sine(n: int, fps: float, hz: float) -> np.ndarray:
    return np.sin(2 * np.pi * hz * np.arange(n) / fps)


@given(fps=st.sampled_from([30.0, 60.0, 100.0, 120.0]), hz=st.floats(0.2, 1.5), phase=st.floats(0, 6.3))
@settings(max_examples=30, deadline=None)
def test_slow_motion_passes_without_lag(fps, hz, phase):
    n = int(4 * fps)
    x = np.sin(2 * np.pi * hz * np.arange(n) / fps + phase)
    y = filtering.lowpass(x, fps, 6.0)
    inner = slice(n // 4, 3 * n // 4)
    # forward-backward: no phase lag, so the passband comes back sample for sample (gain > 0.99 below 1.5 Hz)
    assert np.max(np.abs(y[inner] - x[inner])) < 0.02
    assert abs(np.argmax(np.correlate(y[inner], x[inner], "full")) - (inner.stop - inner.start - 1)) <= 0


def test_noise_above_the_cutoff_is_removed():
    rng = np.random.default_rng(0)
    n, fps = 600, 120.0
    noise = rng.uniform(-1, 1, n)
    y = filtering.lowpass(noise, fps, 6.0)
    assert np.std(y) < 0.35 * np.std(noise)
    d_raw, d_filt = np.diff(noise) * fps, np.diff(y) * fps
    assert np.std(d_filt) < 0.05 * np.std(d_raw)  # what a derivative sees of white noise: ~(6/60)^1.5


def test_zero_cutoff_or_above_nyquist_is_a_copy():
    x = _sine(100, 30.0, 2.0)
    for cutoff in (0.0, 14.0, 20.0):  # 14 Hz ≥ 0.9 × 15 Hz Nyquist at 30 fps
        y = filtering.lowpass(x, 30.0, cutoff)
        assert y is not x and np.array_equal(y, x)
    assert not np.array_equal(filtering.lowpass(x + _sine(100, 30.0, 12.0), 30.0, 6.0), x)


def test_short_clips_are_filtered_with_a_shorter_pad():
    x = np.linspace(0, 1, 5) ** 2
    y = filtering.lowpass(x, 120.0, 6.0)
    assert y.shape == x.shape and np.all(np.isfinite(y))


def test_quaternion_sign_flips_do_not_reach_the_filter():
    n, fps = 240, 120.0
    angles = np.stack([30 * _sine(n, fps, 0.8), 10 * _sine(n, fps, 0.5), np.zeros(n)], axis=1)[:, None]
    q = euler_to_quat(angles, "ZXY")
    flipped = q.copy()
    flipped[::3] *= -1  # q and -q: the same rotations
    f = filtering.lowpass_quat(flipped, fps, 6.0)
    np.testing.assert_allclose(np.linalg.norm(f, axis=-1), 1.0, atol=1e-12)
    same = np.degrees(rotation_angle(quat_mul(quat_conj(filtering.lowpass_quat(q, fps, 6.0)), f)))
    assert same.max() < 1e-6  # the flips change nothing; a filter across them would pass through zero
    err = np.degrees(rotation_angle(quat_mul(quat_conj(q), f)))
    assert err.max() < 0.5 and np.median(err) < 0.05  # the smooth rotation comes back (padding effects at the ends)


def test_check_filter_hz():
    assert filtering.check_filter_hz("auto") == "auto" and filtering.check_filter_hz("AUTO") == "auto"
    assert filtering.check_filter_hz("6") == 6.0 and filtering.check_filter_hz(0) == 0.0
    for bad in ("-1", "x", float("nan"), float("inf")):
        with pytest.raises(ValueError, match="--filter-hz"):
            filtering.check_filter_hz(bad)


def test_residual_analysis_finds_the_signal_band():
    # Winter's residual analysis on a 1-2 Hz signal plus white noise: the cutoff lands above the signal, well below
    # the noise band (and stays within the searched grid).
    rng = np.random.default_rng(1)
    n, fps = 1200, 120.0
    t = np.arange(n) / fps
    clean = np.sin(2 * np.pi * 1.0 * t) + 0.3 * np.sin(2 * np.pi * 2.0 * t)
    cut = filtering.residual_cutoff((clean + 0.02 * rng.standard_normal(n))[:, None], fps)
    assert cut.shape == (1,) and 2.0 <= cut[0] <= 12.0


def test_loader_filters_what_is_differentiated_and_keeps_the_poses(shared_bvh):
    path = shared_bvh / "cmu-walks" / "07_01.bvh"
    raw = load_motions(path, fps=0, filter_hz=0).groups[0]
    on = load_motions(path, fps=0).groups[0]
    assert raw.filtered_pos_m is None and raw.filter_cutoff_hz.tolist() == [0.0]
    assert on.filter_cutoff_hz.tolist() == [filtering.DEFAULT_CUTOFF_HZ]
    assert on.load_options["filter_hz"] == filtering.DEFAULT_CUTOFF_HZ and raw.load_options["filter_hz"] == 0.0
    np.testing.assert_array_equal(on.world_pos_m, raw.world_pos_m)  # the poses the graph plays stay raw
    assert on.filtered_pos_m.shape == raw.world_pos_m.shape and on.filtered_rot.shape == raw.world_rot.shape
    diff = np.linalg.norm(on.filtered_pos_m - raw.world_pos_m, axis=-1)
    assert 0 < np.median(diff) < 0.01  # a low-pass, not another motion: millimetres
    auto = load_motions(path, fps=0, filter_hz="auto").groups[0]
    assert filtering.MIN_AUTO_HZ <= auto.filter_cutoff_hz[0] <= filtering.AUTO_TOP_SHARE * 120


def test_clips_are_filtered_apart_never_across(shared_bvh, tmp_path):
    # Two clips in one group: each one's filtered signals are those it has alone (filtered at its own ends).
    for name in ("07_01", "07_02"):
        (tmp_path / f"{name}.bvh").write_bytes((shared_bvh / "cmu-walks" / f"{name}.bvh").read_bytes())
    both = load_motions(tmp_path, fps=0).groups[0]
    for c, name in enumerate(both.clip_names):
        alone = load_motions(tmp_path / f"{name}.bvh", fps=0).groups[0]
        np.testing.assert_allclose(both.filtered_pos_m[both.clip_slice(c)], alone.filtered_pos_m, atol=1e-9)


def test_filtered_before_resampling(shared_bvh):
    # At 30 fps the filtered signals are the native-rate filtered ones resampled: not a filter at 30 fps.
    path = shared_bvh / "cmu-walks" / "07_01.bvh"
    native = load_motions(path, fps=0).groups[0]
    at30 = load_motions(path, fps=30).groups[0]
    np.testing.assert_allclose(at30.filtered_pos_m[:, 0], native.filtered_pos_m[::4, 0][: at30.n_frames], atol=1e-4)


def test_synthetic_fixture_loads_with_every_setting():
    for fh in (0, 6, "auto"):
        g = load_motions(FIXTURES / "real_world" / "tpose_start.bvh", fps=30, filter_hz=fh).groups[0]
        assert g.n_frames > 0 and np.all(np.isfinite(g.derivative_pos_m))
