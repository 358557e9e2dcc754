"""Load GLSL programs from shaders/NAME.glsl (one program per file, stages selected by #define)."""

from __future__ import annotations

from mgcore.base import resources

# shaders/ in the source tree, the mg_data.shaders package in a wheel (mgcore.base.resources)
SHADER_DIR = resources.shader_dir()


def shader_source(name: str, stage: str, defines: tuple[str, ...] = ()) -> str:
    """The source of one stage ("VERTEX_SHADER" or "FRAGMENT_SHADER") with defines inserted after #version."""
    text = resources.shader_source(name)
    first, _, rest = text.partition("\n")
    if not first.startswith("#version"):
        raise ValueError(f"{SHADER_DIR / name}.glsl: the first line must be #version")
    lines = [first, f"#define {stage}"] + [f"#define {d}" for d in defines]
    return "\n".join(lines) + "\n" + rest


def load_program(ctx, name: str, defines: tuple[str, ...] = ()):
    """Compile shaders/NAME.glsl into a moderngl Program."""
    return ctx.program(vertex_shader=shader_source(name, "VERTEX_SHADER", defines),
                       fragment_shader=shader_source(name, "FRAGMENT_SHADER", defines))
