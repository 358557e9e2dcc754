"""The method switch (graph | matching) in the session, the Control panel's actions and scripts, and a recording made
with motion matching (app/session.py, app/control_actions.py, app/record.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gl_helpers import require_egl

from app import control_actions as ca
from app.record import RecordError, load_script
from app.state import AppState
from mgcore.cli import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    import os

    from app.loader import load_data
    from mgcore.pipeline import Options

    os.environ["MG_CACHE_DIR"] = str(tmp_path_factory.mktemp("cache"))
    yield load_data(ROOT / "assets" / "clips", Options(fps=30, use_cache=False))
    os.environ.pop("MG_CACHE_DIR", None)


def test_the_session_switches_between_the_walker_and_the_matcher(data):
    from app.session import WalkSession
    from mgcore.synthesis.matching import Matcher
    from mgcore.synthesis.walk import Walker

    s = AppState()
    sess = WalkSession(s, data, threaded=False, live_quality=False)
    for _ in range(45):
        sess.update(1 / 30)
    assert isinstance(sess.walker, Walker)
    here = sess.root_m
    ca.set_method(s, "matching")
    sess.update(1 / 30)
    assert isinstance(sess.walker, Matcher) and sess.walker.cleanup
    assert np.linalg.norm(sess.root_m[[0, 2]] - here[[0, 2]]) < 0.1   # it goes on from where the character stood
    ca.set_steer(s, [1.0, 0.0])
    roots = []
    for _ in range(150):
        sess.update(1 / 30)
        roots.append(sess.root_m[[0, 2]])
    assert np.all(np.linalg.norm(np.diff(roots, axis=0), axis=1) < 0.15)
    assert s.n_transitions > 0 and s.route_xz is not None and len(s.route_xz) == 4
    ca.set_momentum_weight(s, 1.0)
    sess.update(1 / 30)
    assert sess.walker.db.n_dims == 33 and sess.walker.options.weights.momentum == 1.0
    ca.set_method(s, "graph")
    sess.update(1 / 30)
    assert isinstance(sess.walker, Walker)
    sess.close()


def test_method_actions_are_checked():
    s = AppState()
    with pytest.raises(ValueError, match="unknown method"):
        ca.set_method(s, "ragdoll")
    v = s.method_version
    ca.set_momentum_weight(s, 2.0)   # graph method: remembered, no restart
    assert s.momentum_weight == 2.0 and s.method_version == v
    ca.set_method(s, "matching")
    ca.set_momentum_weight(s, 9.0)   # clipped to the slider's range, and restarts the matching walk
    assert s.momentum_weight == 4.0 and s.method_version == v + 2
    assert ca.SCRIPT_CHECKS["method"]("matching") is None and "method must be" in ca.SCRIPT_CHECKS["method"]("x")
    assert "momentum_weight" in ca.SCRIPT_CHECKS["momentum_weight"](-1)


def test_a_script_with_a_bad_method_is_one_line(tmp_path):
    f = tmp_path / "s.json"
    f.write_text(json.dumps([{"frame": 0, "method": "ragdoll"}]))
    with pytest.raises(RecordError, match="action 0: method: method must be one of graph, matching"):
        load_script(str(f))


def test_a_recording_with_matching(tmp_path, monkeypatch):
    """`mg record --method matching`, and a script that switches a graph walk to matching and steers it."""
    require_egl()
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    script = tmp_path / "s.json"
    script.write_text(json.dumps([{"frame": 10, "method": "matching"}, {"frame": 10, "steer": [1, 0]},
                                  {"frame": 40, "momentum_weight": 0.5}]))
    out = tmp_path / "rec"
    assert main(["record", "--seconds", "3", "--size", "160x96", "--no-ui", "--seed", "2", "--out", str(out),
                 "--script", str(script)]) == 0
    s = json.loads((out / "session.json").read_text())
    assert s["control"]["method"] == "matching" and s["control"]["momentum_weight"] == 0.5
    assert len(list(out.glob("frame_*.png"))) == 90 and s["transitions"]
    traj = np.array(s["trajectory"])
    assert np.all(np.linalg.norm(np.diff(traj[:40], axis=0), axis=1) < 0.2)
    out2 = tmp_path / "rec2"
    assert main(["record", "--method", "matching", "--momentum-weight", "1", "--seconds", "1", "--size", "96x64",
                 "--no-ui", "--out", str(out2)]) == 0
    s2 = json.loads((out2 / "session.json").read_text())
    assert s2["control"]["method"] == "matching" and s2["quality"]["frames"] == 30
