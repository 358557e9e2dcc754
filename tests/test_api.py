"""The public Python API (mgcore's top-level names, docs/api.md) and examples/quickstart.py, which CI runs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_mgcore_is_light_and_names_resolve_lazily():
    code = ("import sys, mgcore; heavy = [m for m in ('numpy', 'numba', 'scipy', 'moderngl', 'glfw', "
            "'mgcore.database.distance') if m in sys.modules]; w = mgcore.Walker; "
            "print(heavy, w.__module__, 'mgcore.synthesis.walk' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["[]", "mgcore.synthesis.walk", "True"]


def test_every_public_name_exists():
    import mgcore

    for name in mgcore.__all__:
        assert getattr(mgcore, name) is not None, name
    assert set(mgcore.__all__) <= set(dir(mgcore))
    with pytest.raises(AttributeError):
        mgcore.no_such_name  # noqa: B018


def test_docs_api_lists_every_public_name():
    import mgcore

    text = (ROOT / "docs" / "api.md").read_text()
    missing = [n for n in mgcore.__all__ if n != "__version__" and f"`{n}" not in text]
    assert not missing, missing


def test_quickstart_example_runs(tmp_path):
    out = tmp_path / "walk.bvh"
    env = {**os.environ, "MG_CACHE_DIR": str(tmp_path / "cache")}
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "quickstart.py"), "--seconds", "3", "--out",
                          str(out)], capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env)
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads(res.stdout)
    assert report["walk"]["frames"] == 90 and report["graph"]["nodes"] > 0
    from mgcore.motion.bvh import read_bvh

    bvh = read_bvh(out)
    assert bvh.n_frames == 90 and abs(bvh.frame_time_s - 1 / 30) < 1e-6
    assert report["quality"]["foot_skate_m_s"] >= 0
