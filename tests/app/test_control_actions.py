"""app/control_actions.py: the control callbacks (modes, goals, paths, steering, walker options) and the checks of
their recorder script actions."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from app import control_actions as ca
from app.record import RecordError, load_script
from app.state import AppState


def test_goal_path_and_steer_switch_the_mode_and_bump_the_version():
    s = AppState()
    assert s.control_mode == "random"
    ca.set_goal(s, [3.0, -2.0])
    assert (s.control_mode, s.goal_xz, s.control_version) == ("goal", [3.0, -2.0], 1)
    ca.set_path(s, [[0, 0], [2, 0], [2, 2]])
    assert s.control_mode == "path" and s.path_xz == [[0, 0], [2, 0], [2, 2]] and s.control_version == 2
    ca.set_steer(s, [3.0, 4.0], 1.0)
    assert s.control_mode == "steer" and s.steer_xz == pytest.approx([0.6, 0.8]) and s.steer_speed_m_s == 1.0
    assert s.control_version == 3
    ca.set_steer(s, [0.6, 0.8], 1.0)   # held keys ask every frame: the same request changes nothing
    assert s.control_version == 3
    ca.set_control_mode(s, "random")
    assert s.control_mode == "random" and s.control_version == 4 and s.goal_xz == [3.0, -2.0]


def test_setting_a_path_ends_the_stroke_being_drawn():
    s = AppState(drawing_xz=[[0, 0], [1, 0]])
    ca.set_path(s, s.drawing_xz)
    assert s.drawing_xz is None and s.control_mode == "path"


@pytest.mark.parametrize("call, message", [
    (lambda s: ca.set_goal(s, [1.0]), "expected [x, z]"),
    (lambda s: ca.set_goal(s, [1.0, float("nan")]), "expected [x, z]"),
    (lambda s: ca.set_path(s, [[0, 0]]), "at least two"),
    (lambda s: ca.set_path(s, [[1, 1], [1, 1]]), "needs some length"),
    (lambda s: ca.set_path(s, "0,0 1,1"), "at least two"),
    (lambda s: ca.set_steer(s, [0.0, 0.0]), "must not be zero"),
    (lambda s: ca.set_control_mode(s, "fly"), "unknown control mode"),
])
def test_bad_requests_are_refused_and_change_nothing(call, message):
    s = AppState()
    with pytest.raises(ValueError, match=re.escape(message)):
        call(s)
    assert s.control_version == 0 and s.control_mode == "random"


def test_walker_options_are_clamped_and_versioned():
    s = AppState()
    assert s.cleanup is True and s.min_transition_s == 1.0
    ca.set_min_transition(s, 99.0)
    assert s.min_transition_s == 10.0 and s.walker_options_version == 1
    ca.set_min_transition(s, 10.0)
    assert s.walker_options_version == 1
    ca.set_cleanup(s, False)
    assert s.cleanup is False and s.walker_options_version == 2


def test_script_actions_apply_through_the_callbacks():
    s = AppState()
    ca.apply_script_action(s, "steer", {"direction": [0, 2], "speed_m_s": 0.8})
    assert s.control_mode == "steer" and s.steer_xz == [0.0, 1.0] and s.steer_speed_m_s == 0.8
    ca.apply_script_action(s, "goal", [1, 2])
    ca.apply_script_action(s, "cleanup", False)
    ca.apply_script_action(s, "min_transition_s", 2)
    assert (s.control_mode, s.goal_xz, s.cleanup, s.min_transition_s) == ("goal", [1.0, 2.0], False, 2.0)


@pytest.mark.parametrize("action, message", [
    ({"frame": 3, "goal": [1]}, "action 1: goal: expected [x, z]"),
    ({"frame": 3, "goal": "here"}, "action 1: goal:"),
    ({"frame": 3, "path": [[0, 0]]}, "action 1: path: a path is a list of at least two"),
    ({"frame": 3, "path": [[0, 0], [1, None]]}, "action 1: path:"),
    ({"frame": 3, "steer": [0, 0]}, "action 1: steer: a steering direction"),
    ({"frame": 3, "steer": {"direction": [1, 0], "speed_m_s": -1}}, "speed_m_s must be a number > 0"),
    ({"frame": 3, "steer": {"dir": [1, 0]}}, "steer is [dx, dz] or"),
    ({"frame": 3, "control": "fly"}, "control must be one of random, path, goal, steer"),
    ({"frame": 3, "min_transition_s": -1}, "min_transition_s must be a number of seconds from 0 to 10"),
    ({"frame": 3, "cleanup": "yes"}, "cleanup must be true or false"),
])
def test_bad_control_actions_fail_before_the_first_frame_with_one_line(tmp_path, action, message):
    path = tmp_path / "script.json"
    path.write_text(json.dumps([{"frame": 0, "goal": [1, 1]}, action]))
    with pytest.raises(RecordError) as err:
        load_script(str(path))
    text = str(err.value)
    assert message in text and str(path) in text and "\n" not in text


def test_good_control_actions_load():
    import tempfile
    from pathlib import Path

    actions = [{"frame": 0, "goal": [2.5, -1]}, {"time_s": 1.0, "path": [[0, 0], [3, 0], [3, 3]]},
               {"frame": 60, "steer": [1, 0]}, {"frame": 61, "steer": {"direction": [0, 1], "speed_m_s": 1.5}},
               {"frame": 70, "control": "random"}, {"frame": 71, "min_transition_s": 0.5},
               {"frame": 72, "cleanup": False}]
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "s.json"
        p.write_text(json.dumps(actions))
        assert load_script(str(p)) == actions
    assert np.isfinite(actions[0]["goal"]).all()


@pytest.mark.parametrize("command", ["record", "view"])
def test_a_bad_min_transition_is_a_one_line_error(tmp_path, capsys, command):
    from mgcore.cli import main

    extra = ["--out", str(tmp_path / "o")] if command == "record" else []
    assert main([command, str(tmp_path), "--min-transition-s", "-1", *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert "--min-transition-s" in err and "\n" not in err
