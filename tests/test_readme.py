"""The README's figures are what their captions' commands render today (docs/images/readme_figures.py), within a
tolerance for llvmpipe's rounding and the Live panel's background measurement; and the README's commands are the
ones .ci/readme_in_order.py runs."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
# A pixel differs when a channel moves by more than this (of 255); an image matches when few pixels differ.
PIXEL_TOLERANCE = 40
# Two renders here are identical; the stale default-scene.png of issue 24 differed from a fresh one in 1.7 %.
DIFFERENT_PIXELS_MAX = 0.005


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


figures = _load(ROOT / "docs" / "images" / "readme_figures.py", "readme_figures")


def different_pixels(a: np.ndarray, b: np.ndarray) -> float:
    """The share of pixels where some channel differs by more than PIXEL_TOLERANCE."""
    if a.shape != b.shape:
        return 1.0
    return float((np.abs(a.astype(np.int16) - b.astype(np.int16)).max(axis=-1) > PIXEL_TOLERANCE).mean())


def test_every_readme_image_has_a_caption_command():
    figs = figures.readme_figures()
    assert {f.image.name for f in figs} == {"default-scene.png", "path-following.png", "zigzag-followed.png",
                                            "goal-behind.png"}
    for f in figs:
        assert f.image.is_file() and f.argv[0] == "record" and "--out" in f.argv
        script = f.argv[f.argv.index("--script") + 1] if "--script" in f.argv else None
        assert script is None or (ROOT / script).is_file(), f"{script}: the caption's script must be a file"


@pytest.mark.parametrize("name", ["default-scene.png", "path-following.png", "zigzag-followed.png", "goal-behind.png"])
def test_readme_image_matches_a_fresh_render_of_its_caption(name, tmp_path, monkeypatch):
    import imageio.v3 as iio
    from gl_helpers import require_egl

    require_egl()
    fig = next(f for f in figures.readme_figures() if f.image.name == name)
    if any("../shared" in a for a in fig.argv) and not (ROOT.parent / "shared" / "data" / "bvh").is_dir():
        pytest.skip("the caption's data lives in ../shared, absent here")
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))
    fresh = iio.imread(figures.render(fig, tmp_path))
    share = different_pixels(iio.imread(fig.image), fresh)
    assert share <= DIFFERENT_PIXELS_MAX, (
        f"{fig.image.name} differs from a fresh render in {100 * share:.1f} % of its pixels: "
        "run `python docs/images/readme_figures.py` and commit the images")


def test_the_readme_commands_run_in_order_need_their_own_folders():
    """Every README command that writes names an output no earlier command wrote into (the order bug of issue 24:
    a screenshot in out/ made the next `mg record --out out/` refuse the folder)."""
    cmds = _load(ROOT / ".ci" / "readme_in_order.py", "readme_in_order").readme_commands(
        (ROOT / "README.md").read_text(encoding="utf-8"))
    assert len(cmds) >= 4
    folders, files = [], []
    for cmd in cmds:
        words = cmd.split()
        for opt in ("--out", "--screenshot", "--mp4"):
            if opt in words:
                target = words[words.index(opt) + 1].rstrip("/")
                (folders if opt == "--out" and "record" in words else files).append(target)
    for folder in folders:
        earlier = [f for f in files + folders if f != folder and f.startswith(folder + "/")]
        assert not earlier, f"{folder}/ would hold {earlier} before `mg record --out {folder}/`"
    assert len(set(folders)) == len(folders)
