"""`mg view` (app/viewer.py) in a real glfw window on Xvfb: `--frames N --screenshot out.png` test mode, the panels,
and the one-line errors without a display or data. Each test runs the viewer in a subprocess."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
from gl_helpers import character_mask, grey_mask

ROOT = Path(__file__).resolve().parents[2]
SIZE = "480x270"


def _free_display() -> int:
    for n in range(90, 200):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            return n
    raise RuntimeError("no free X display number in 90..199")


@pytest.fixture(scope="module")
def xvfb():
    """A private Xvfb server for this module; yields its DISPLAY string and stops it afterwards."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (apt-get install xvfb)")
    n = _free_display()
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "1280x720x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 10
    while not Path(f"/tmp/.X11-unix/X{n}").exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"Xvfb :{n} did not start")
        time.sleep(0.05)
    yield f":{n}"
    proc.terminate()
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()


def _view(display: str | None, tmp_path: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    env = dict(os.environ, MG_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("DISPLAY", None)
    if display is not None:
        env["DISPLAY"] = display
    return subprocess.run([sys.executable, "-m", "mgcore.cli", "view", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def screenshots(xvfb, shared_bvh, tmp_path_factory):
    """Screenshots of the same walk after 5 and 25 frames, without panels, and after 25 frames with them."""
    tmp = tmp_path_factory.mktemp("view")
    data = str(shared_bvh / "games105")
    shots = {}
    for name, frames, extra in (("f5", 5, ["--no-ui"]), ("f25", 25, ["--no-ui"]), ("ui", 25, []),
                                ("stick", 25, ["--no-ui", "--figure", "stick"])):
        out = tmp / f"{name}.png"
        proc = _view(xvfb, tmp, data, "--frames", str(frames), "--screenshot", str(out), "--size", SIZE,
                     "--no-vsync", *extra)
        assert proc.returncode == 0, proc.stderr
        shots[name] = iio.imread(out)
    return shots


def test_screenshot_has_the_window_size_and_shows_the_character_on_the_ground(screenshots):
    img = screenshots["f25"]
    assert img.shape == (270, 480, 3)
    assert character_mask(img).sum() > 150, "the body's side colours are on screen"
    assert grey_mask(img[135:]).mean() > 0.5, "the ground fills the lower half"


def test_screenshots_at_two_frame_counts_differ_where_the_character_moved(screenshots):
    a, b = screenshots["f5"], screenshots["f25"]
    moved = np.abs(a.astype(int) - b.astype(int)).sum(-1) > 40
    assert moved.sum() > 100
    body = character_mask(a) | character_mask(b)
    assert (moved & body).sum() > 50, "the differences include the character's pixels"


def test_the_panels_are_drawn_in_the_window(screenshots):
    with_ui, without = screenshots["ui"], screenshots["f25"]
    corner = (slice(12, 60), slice(12, 200))   # the Data panel
    assert (with_ui[corner].astype(int).sum(-1) < 150).mean() > 0.4
    assert (without[corner].astype(int).sum(-1) < 150).mean() < 0.05


def test_no_display_is_a_one_line_error(tmp_path, shared_bvh):
    proc = _view(None, tmp_path, str(shared_bvh / "games105"), "--frames", "2")
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no display" in lines[0], proc.stderr


def test_an_empty_folder_is_reported_in_the_terminal(xvfb, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    shot = tmp_path / "err.png"
    proc = _view(xvfb, tmp_path, str(empty), "--frames", "3", "--screenshot", str(shot), "--size", SIZE, "--no-vsync")
    assert proc.returncode == 2
    assert "no loadable BVH clip" in proc.stderr
    assert shot.exists(), "the window still ran and showed the message"


def test_screenshot_needs_frames(tmp_path):
    proc = _view(None, tmp_path, "--screenshot", str(tmp_path / "x.png"))
    assert proc.returncode == 2 and "--screenshot needs --frames" in proc.stderr


GROUP_SWITCH = """
import json, sys
from pathlib import Path
import app.viewer as viewer
seen = {}
handle = viewer._handle_input

def choose_other_group(state, camera, *rest):
    handle(state, camera, *rest)
    seen["state"] = state
    if "first" not in seen and state.group_ids and not state.loading:
        seen["first"] = state.group_id
        state.group_request = next(g for g in state.group_ids if g != state.group_id)

viewer._handle_input = choose_other_group
opts = viewer.ViewerOptions(folder=Path(sys.argv[1]), size=(320, 180), frames=30, vsync=False)
rc = viewer.run_viewer(opts)
s = seen["state"]
print(json.dumps({"rc": rc, "groups": s.group_ids, "first": seen["first"], "last": s.group_id,
                  "clip": s.current_clip, "clips": s.clip_names, "loading": s.loading}))
"""


def test_choosing_another_skeleton_group_reloads_the_walk(xvfb, shared_bvh, tmp_path):
    """The Data panel's chooser sets `group_request`; the viewer loads that group and walks it. (A subprocess: GLX
    and the tests' EGL context do not mix in one process.)"""
    import json

    env = dict(os.environ, DISPLAY=xvfb, MG_CACHE_DIR=str(tmp_path / "cache"))
    proc = subprocess.run([sys.executable, "-c", GROUP_SWITCH, str(shared_bvh)], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out["rc"] == 0 and len(out["groups"]) >= 2 and out["last"] != out["first"]
    assert out["clip"] in out["clips"] and not out["loading"]


def test_the_stick_figure_replaces_the_body(screenshots):
    body, stick = character_mask(screenshots["f25"]), character_mask(screenshots["stick"])
    assert stick.sum() > 20, "the stick figure's bones are on screen"
    assert stick.sum() < 0.5 * body.sum(), "lines and dots, not capsules"


@pytest.mark.parametrize("args, message", [
    (["--screenshot", "{tmp}"], "--screenshot {tmp}: is a folder"),
    (["--stats", "{tmp}"], "--stats {tmp}: is a folder"),
    (["--screenshot", "/sys/mg-test/x.png"], "cannot write"),
    (["--pc", "-1"], "--pc must be"),
    (["--seed", "-1"], "--seed must be an integer"),
    (["--lin", "nan"], "--lin must be a finite number"),
])
def test_bad_outputs_and_numbers_are_one_line_errors(tmp_path, args, message):
    if "/sys/" in args[-1] and os.geteuid() != 0:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
        args = [args[0], str(ro / "x.png")]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    proc = _view(None, tmp_path, "--frames", "2", *args)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message.replace("{tmp}", str(tmp_path)) in lines[0], proc.stderr


def test_the_viewer_script_player_applies_actions_at_their_walking_frames():
    from app.state import AppState
    from app.viewer import ScriptPlayer

    state = AppState()
    player = ScriptPlayer([{"frame": 2, "steer": [1, 0]}, {"time_s": 0.1, "goal": [4, 5]}, {"frame": 0, "pc": 0.02}])
    seen = []
    for _ in range(5):
        player.play(state, 30.0)
        seen.append((state.pc, state.control_mode))
    assert seen[0] == (0.02, "random") and seen[1] == (0.02, "random")
    assert seen[2] == (0.02, "steer") and seen[3] == (0.02, "goal"), "time_s 0.1 at 30 fps: frame 3"
