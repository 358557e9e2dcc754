"""The wheel is a working install: it carries the shaders, the built-in clips (package data `mg_data`) and the
streaming kernel compiled ahead of time, and the installed `mg` runs `--version`, `info` and a first `build` (no
compile) on the built-in data and a headless `record` from an unrelated folder.

The source is copied first (the build writes build/ and *.egg-info beside pyproject.toml), the wheel is built with
`pip wheel . --no-deps` and installed into a fresh venv that sees this interpreter's packages
(`--system-site-packages`: the dependencies are there, only mg itself comes from the wheel).
"""

from __future__ import annotations

import json
import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from gl_helpers import require_egl

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "mgcore", "app", "shaders", "assets")


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=240, **kw)
    assert res.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{res.stdout[-2000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv bin folder, wheel path, an unrelated working folder, environment) of a wheel installed in a venv."""
    base = tmp_path_factory.mktemp("packaging")
    src = base / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "_aot")  # the build makes _aot
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        else:
            shutil.copy2(path, src / name)
    wheels = base / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", ".", "--no-deps", "-q", "-w", str(wheels)], cwd=src)
    (wheel,) = wheels.glob("mg-*.whl")
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)])
    bin_dir = venv / ("Scripts" if os.name == "nt" else "bin")
    # --system-site-packages sees the base interpreter's packages; when the tests themselves run in a venv (the
    # README's .venv, CI) the dependencies are in that venv, so its site-packages are added too (after the new
    # venv's own: the wheel's mgcore wins; the .pth files there, like an editable mg's finder, are not run).
    purelib = _run([str(bin_dir / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]
                   ).stdout.strip()
    parents = [p for p in site.getsitepackages() if Path(p).is_dir()]
    (Path(purelib) / "_mg_test_parent_env.pth").write_text("\n".join(parents) + "\n")
    _run([str(bin_dir / "python"), "-m", "pip", "install", "-q", "--no-deps", str(wheel)])
    elsewhere = base / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "MG_CACHE_DIR": str(base / "cache"), "MPLBACKEND": "Agg"}
    env.pop("PYTHONPATH", None)
    return bin_dir, wheel, elsewhere, env


def test_wheel_holds_shaders_and_builtin_clips(installed):
    _, wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    shaders = {p.name for p in (ROOT / "shaders").glob("*.glsl")}
    clips = {p.name for p in (ROOT / "assets" / "clips").glob("*.bvh")}
    assert shaders and clips
    assert {f"mg_data/shaders/{n}" for n in shaders} <= names
    assert {f"mg_data/clips/{n}" for n in clips} <= names
    # Every module of the code packages is in it (a new subpackage must be added to pyproject's packages list).
    modules = {p.relative_to(ROOT).as_posix() for pkg in ("mgcore", "app") for p in (ROOT / pkg).rglob("*.py")
               if "__pycache__" not in p.parts}
    assert modules <= names, sorted(modules - names)
    # The build backend (mgcore/_install.py) compiled the streaming kernel into it.
    assert "mgcore/database/_aot/candidate_rows.mgk" in names


def test_installed_kernel_fits_and_the_first_build_compiles_nothing(installed):
    """The wheel's kernel is current for the installed sources, so the installed mg's first build (empty numba
    cache) saves no kernel of its own."""
    bin_dir, _, elsewhere, env = installed
    numba_cache = elsewhere / "numba-cache"
    env = {**env, "NUMBA_CACHE_DIR": str(numba_cache)}
    code = "from mgcore.database import distance; print(distance.installed_stream_kernel())"
    path = _run([str(bin_dir / "python"), "-c", code], cwd=elsewhere, env=env).stdout.strip()
    assert Path(path).resolve().is_relative_to(bin_dir.parent.resolve()), path
    _run([str(bin_dir / "mg"), "build", "--json"], cwd=elsewhere, env=env)
    assert not (numba_cache / "mg-aot").exists()


def test_installed_mg_runs_from_another_folder(installed):
    bin_dir, _, elsewhere, env = installed
    mg = str(bin_dir / "mg")
    import mgcore

    version = _run([mg, "--version"], cwd=elsewhere, env=env).stdout.strip()
    assert version == f"mg {mgcore.__version__}"
    # The installed package, not this checkout, answers; and its data comes from the wheel's mg_data.
    code = ("import mgcore, mgcore.base.resources as r, json; print(json.dumps([mgcore.__file__, "
            "str(r.default_data_dir()), str(r.shader_dir())]))")
    paths = json.loads(_run([str(bin_dir / "python"), "-c", code], cwd=elsewhere, env=env).stdout)
    venv = bin_dir.parent.resolve()
    assert all(Path(p).resolve().is_relative_to(venv) for p in paths), paths
    info = json.loads(_run([mg, "info", "--json"], cwd=elsewhere, env=env).stdout)
    assert len(info["clips"]) == len(list((ROOT / "assets" / "clips").glob("*.bvh")))
    assert Path(info["root"]).resolve().is_relative_to(venv)


def test_installed_mg_records_headless(installed):
    require_egl()
    bin_dir, _, elsewhere, env = installed
    _run([str(bin_dir / "mg"), "record", "--seconds", "0.2", "--size", "320x180", "--out", "rec"],
         cwd=elsewhere, env=env)
    session = json.loads((elsewhere / "rec" / "session.json").read_text())
    assert session["frames"] >= 1
    assert len(list((elsewhere / "rec").glob("frame_*.png"))) == session["frames"]
