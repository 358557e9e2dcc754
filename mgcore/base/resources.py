"""The files mg ships besides its code: the GLSL shaders and the built-in clips.

In the source tree they are the top-level `shaders/` and `assets/` folders; a wheel carries them as the data package
`mg_data` (assets/ → mg_data, shaders/ → mg_data.shaders; see pyproject.toml), so they are found through
importlib.resources from any working folder. A source checkout run without installing falls back to the folders
beside the package.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

_SOURCE_ROOT = Path(__file__).resolve().parents[1]


def _package_file(package: str, name: str) -> Path | None:
    """`name` inside the data package `package`, or None when the package is not installed or lacks it.

    `mg_data` has no __init__.py (its folders are the project's shaders/ and assets/), so it is a namespace
    package: importlib.resources gives a MultiplexedPath whose joinpath is a real file path. An editable install
    adds a non-folder hook entry to the namespace path, which MultiplexedPath refuses; then the spec's folders are
    searched directly."""
    import importlib.util

    try:
        path = Path(str(resources.files(package).joinpath(name)))
        if path.exists():
            return path
    except (ModuleNotFoundError, TypeError, ValueError, OSError):
        pass
    try:
        spec = importlib.util.find_spec(package)
    except (ModuleNotFoundError, ValueError):
        return None
    for folder in (spec.submodule_search_locations or []) if spec is not None else []:
        path = Path(folder) / name
        if path.exists():
            return path
    return None


def shader_dir() -> Path:
    """The folder holding NAME.glsl."""
    found = _package_file("mg_data.shaders", "mesh.glsl")
    return found.parent if found is not None else _SOURCE_ROOT / "shaders"


def shader_source(name: str) -> str:
    """The text of shaders/NAME.glsl. FileNotFoundError names the path when the shader is missing."""
    path = _package_file("mg_data.shaders", f"{name}.glsl") or shader_dir() / f"{name}.glsl"
    return path.read_text(encoding="utf-8")


def default_data_dir() -> Path:
    """The built-in synthetic clips (`mg synth` writes them; assets/README.md)."""
    return _package_file("mg_data", "clips") or _SOURCE_ROOT / "assets" / "clips"
