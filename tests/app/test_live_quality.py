"""app/live_quality.py: the ring of walk frames and the quality numbers measured from it (in the viewer's background
thread, or in step in the recorder), against mgcore.physics.quality on the same frames."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.live_quality import RECORD_EVERY, FrameRing, LiveQuality


class _Frame:
    def __init__(self, i: int, n_j: int = 3):
        self.root_pos_m = np.full(3, float(i))
        self.local_quat = np.tile([0.0, 0.0, 0.0, 1.0], (n_j, 1)) * (i + 1)
        self.world_pos_m = np.full((n_j, 3), float(i))
        self.blending, self.clip, self.frame = bool(i % 3 == 0), i % 2, i


def test_the_ring_keeps_the_newest_frames_in_order():
    ring = FrameRing(5, 3)
    frames, first = ring.snapshot()
    assert len(frames) == 0 and first == 0
    for i in range(12):
        ring.append(_Frame(i))
    frames, first = ring.snapshot()
    assert first == 7 and len(frames) == 5
    np.testing.assert_array_equal(frames.root_pos_m[:, 0], [7, 8, 9, 10, 11])
    np.testing.assert_array_equal(frames.frame, [7, 8, 9, 10, 11])
    np.testing.assert_array_equal(frames.blending, [False, False, True, False, False])
    frames, first = ring.snapshot(2)
    assert first == 10 and frames.world_pos_m[:, 0, 0].tolist() == [10.0, 11.0]


@pytest.fixture(scope="module")
def games105(shared_bvh):
    from app.loader import load_data
    from mgcore.pipeline import Options

    return load_data(shared_bvh / "games105", Options(fps=30, use_cache=False))


def _walk(data, n: int):
    from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC, build_graph
    from mgcore.synthesis.walk import Walker

    graph = build_graph(data.db, data.group, "hybrid", DEFAULT_PC, DEFAULT_LIN, DEFAULT_ANG)
    walker = Walker(graph, seed=2)
    ring = FrameRing(n, len(data.group.skeleton.names))
    for _ in range(n):
        ring.append(walker.next_frame())
    return walker, ring, graph


def test_measure_gives_mgcore_quality_of_the_newest_frames(games105):
    from mgcore.physics.quality import measure_walk, source_reference

    walker, ring, graph = _walk(games105, 240)
    live = LiveQuality(games105, graph.window, lambda: (ring, walker.transitions), frames=150)
    q = live.measure()
    frames, first = ring.snapshot(150)
    ref = source_reference(games105.group, games105.body, momentum=games105.momentum)
    expected = measure_walk(frames, games105.group, games105.body, graph.window, reference=ref,
                            transition_frames=[t.frame - first for t in walker.transitions])
    assert q["frames"] == 150 and q["seconds"] == pytest.approx(5.0)
    for key in ("foot_skate_m_s", "foot_skate_blend_m_s", "source_foot_skate_m_s", "root_dv_transition_ratio",
                "transitions"):
        assert q[key] == expected[key], key
    assert q["transitions_per_s"] == pytest.approx(q["transitions"] / 5.0)
    assert live.result == (q, ring)
    whole = live.measure(None)
    assert whole["frames"] == 240


def test_the_sessions_background_thread_publishes_the_quality(games105):
    from app.session import LiveAverager

    walker, ring, graph = _walk(games105, 120)
    live = LiveQuality(games105, graph.window, lambda: (ring, walker.transitions))
    thread = LiveAverager(lambda: walker.transitions, interval_s=0.02, also=live.measure_safely, also_every=2)
    try:
        t0 = time.perf_counter()
        while live.result[1] is None and time.perf_counter() - t0 < 10.0:
            time.sleep(0.02)
        q, source = live.result
        assert source is ring and q["frames"] == 120 and q["foot_skate_m_s"] > 0
        assert thread.result[1] == len(walker.transitions)
    finally:
        thread.close()


def test_a_failed_measurement_is_kept_not_raised(games105):
    def broken():
        raise RuntimeError("no ring")

    live = LiveQuality(games105, 10, broken)
    live.measure_safely()
    assert live.error == "RuntimeError: no ring" and live.result == ({}, None)


def test_the_session_shows_the_walks_quality_and_forgets_it_on_restart(games105):
    from app import ui
    from app.session import WalkSession
    from app.state import AppState

    state = AppState()
    session = WalkSession(state, games105, threaded=False, smooth=False)
    try:
        for _ in range(RECORD_EVERY + 1):
            session.update(1 / 30)
        assert state.quality and state.quality["frames"] == RECORD_EVERY
        ui.restart(state, 5)
        session.update(0.0)
        assert state.quality == {}, "a new walk: its numbers come with its frames"
    finally:
        session.close()
