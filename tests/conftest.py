"""Shared fixtures. Real-data tests use ../shared/data/bvh in place and skip, with the reason, when it is absent."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
# $MG_SHARED_BVH points a worktree that has no ../shared beside it at the shared clips.
SHARED_BVH = Path(os.environ.get("MG_SHARED_BVH") or PROJECT_ROOT.parent / "shared" / "data" / "bvh")
FIXTURES = Path(__file__).resolve().parent / "fixtures"


def pytest_configure(config):
    """The tests never write into the user's cache folder: without $MG_CACHE_DIR they get a temporary one (removed
    at the end of the session); with it, they use the folder it names (README.md, "Tests")."""
    import atexit
    import os
    import shutil
    import tempfile

    if not os.environ.get("MG_CACHE_DIR"):
        tmp = tempfile.mkdtemp(prefix="mg-test-cache-")
        os.environ["MG_CACHE_DIR"] = tmp
        atexit.register(shutil.rmtree, tmp, True)


@pytest.fixture(scope="session")
def shared_bvh() -> Path:
    """../shared/data/bvh (games105/, cmu131/), or skip: a fresh clone has no shared data; CI has it."""
    if not (SHARED_BVH / "games105").is_dir() or not (SHARED_BVH / "cmu131").is_dir():
        pytest.skip(f"real mocap clips not found at {SHARED_BVH} (they live beside the project in ../shared)")
    return SHARED_BVH


@pytest.fixture(scope="session")
def games105_30fps(shared_bvh):
    from mgcore.motion.dataset import load_motions

    return load_motions(shared_bvh / "games105", fps=30).groups[0]


@pytest.fixture(scope="session")
def cmu131_30fps(shared_bvh):
    from mgcore.motion.dataset import load_motions

    return load_motions(shared_bvh / "cmu131", fps=30).groups[0]


def _group_and_db(path, cache_dir):
    from mgcore.database.cache import load_or_build
    from mgcore.motion.dataset import load_motions

    group = load_motions(path, fps=30).groups[0]
    dbs, _ = load_or_build([group], cache_dir=cache_dir, warn=lambda msg: None)
    return group, dbs[0]


@pytest.fixture(scope="session")
def builtin_db(tmp_path_factory):
    """(group, database) of the built-in clips (assets/clips) at 30 fps, built once per session in a temp cache."""
    return _group_and_db(PROJECT_ROOT / "assets" / "clips", tmp_path_factory.mktemp("builtin-cache"))


@pytest.fixture(scope="session")
def games105_db(shared_bvh, tmp_path_factory):
    """(group, database) of ../shared/data/bvh/games105 at 30 fps."""
    return _group_and_db(shared_bvh / "games105", tmp_path_factory.mktemp("games105-cache"))


def cut_bvh(src: Path, dst: Path, start_s: float, seconds: float) -> None:
    """Write frames [start_s, start_s + seconds) of the BVH file `src` to `dst` (the header as it is, `Frames:` set);
    starts after frame 1, so the converter's T-pose frame of the CMU files is never kept."""
    lines = src.read_text().splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith("Frames:"))
    dt = float(lines[i + 1].split(":")[1])
    a = 2 + int(round(start_s / dt))
    body = lines[i + 2:][a:a + int(round(seconds / dt))]
    dst.write_text("\n".join(lines[:i] + [f"Frames: {len(body)}", lines[i + 1]] + body) + "\n")


@pytest.fixture(scope="session")
def cmu_short_db(shared_bvh, tmp_path_factory):
    """(group, database) of eleven short real walks at 30 fps: cmu-walks 07_01..07_11 cut to 2.0 s from 0.8 s in.
    With the default 1 s gap, SCC pruning alone leaves loops a random walk cannot leave (issue #25)."""
    folder = tmp_path_factory.mktemp("cmu-short")
    for src in sorted((shared_bvh / "cmu-walks").glob("07_*.bvh"))[:11]:
        cut_bvh(src, folder / src.name, 0.8, 2.0)
    return _group_and_db(folder, tmp_path_factory.mktemp("cmu-short-cache"))
