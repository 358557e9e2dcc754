"""The house keeps its layers (docs/architecture.md): no module imports from a layer above its own, the core never
imports GL, and every mgcore module belongs to a layer."""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Bottom to top. A module may import its own layer and the layers before it.
LAYERS = ("mgcore.base", "mgcore.motion", "mgcore.physics", "mgcore.database", "mgcore.synthesis", "mgcore.pipeline",
          "mgcore.study", "app", "mgcore.cli")
# Outside the layers: the lazy top-level API (it names every layer's public functions, importing none until asked)
# and the build backend (it compiles the database layer's kernel at install time).
OUTSIDE = {"mgcore", "mgcore._install"}
GL = ("moderngl", "glfw", "imgui_bundle", "OpenGL")


def layer_of(module: str) -> int | None:
    for rank, layer in enumerate(LAYERS):
        if module == layer or module.startswith(layer + "."):
            return rank
    return None


@functools.cache
def modules() -> dict[str, Path]:
    found = {}
    for path in sorted((ROOT / "mgcore").rglob("*.py")) + sorted((ROOT / "app").rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def imports(path: Path, module: str) -> set[str]:
    """Every module `path` imports, at the top or inside functions, relative imports resolved."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)   # `from mgcore import pipeline`
    return out


def test_every_module_belongs_to_a_layer():
    strays = [m for m in modules() if m not in OUTSIDE and layer_of(m) is None]
    assert not strays, f"modules outside every layer (add them to a layer's package): {strays}"


@pytest.mark.parametrize("module", [m for m in modules() if m not in OUTSIDE])
def test_no_module_imports_a_layer_above_its_own(module):
    rank = layer_of(module)
    above = sorted(i for i in imports(modules()[module], module)
                   if (r := layer_of(i)) is not None and r > rank)
    assert not above, f"{module} ({LAYERS[rank]}) imports from a layer above it: {above}"


def test_the_core_never_imports_gl():
    for module, path in modules().items():
        if module.startswith("mgcore.cli") or module.startswith("app"):
            continue
        gl = sorted(i for i in imports(path, module) if i.split(".")[0] in GL)
        assert not gl, f"{module} imports GL: {gl}"


def test_the_check_can_fail(tmp_path):
    """The checker itself sees an upward import, also one inside a function."""
    bad = tmp_path / "bvh.py"
    bad.write_text("def f():\n    from mgcore.synthesis.graph import build_graph\n    from . import dataset\n")
    found = imports(bad, "mgcore.motion.bvh")
    assert "mgcore.synthesis.graph" in found and "mgcore.motion.dataset" in found
    assert layer_of("mgcore.synthesis.graph") > layer_of("mgcore.motion.bvh")
