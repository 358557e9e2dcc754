"""The README's figures, made by the commands their captions state: `python docs/images/readme_figures.py`
re-renders every docs/images/*.png the README shows (tests/test_readme.py renders them afresh and compares, so an
image cannot drift from its caption).

Each caption names its command in backticks (`mg record ... --out out/NAME/`) and the frame shown ("last frame" or
"frame N"); the command runs from the project root with --out pointed at a temporary folder.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Figure:
    image: Path  # docs/images/NAME.png
    argv: list[str]  # the caption's command after `mg`
    frame: int | None  # the frame shown; None: the last one


def readme_figures(readme: Path = ROOT / "README.md") -> list[Figure]:
    """Every `![...](docs/images/X.png)` of the README with the command and frame of the caption below it."""
    text = readme.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"!\[[^\]]*\]\((docs/images/[^)]+\.png)\)\s*\n\s*\n?\*(.*?)\*\s*\n\s*\n", text, re.S):
        caption = " ".join(m.group(2).split())
        cmd = re.search(r"`mg (record [^`]+)`", caption)
        if cmd is None:
            raise ValueError(f"README.md: the caption of {m.group(1)} names no `mg record ...` command")
        frame = re.search(r"`, frame (\d+)", caption)
        out.append(Figure(ROOT / m.group(1), shlex.split(cmd.group(1)), int(frame.group(1)) if frame else None))
    return out


def render(fig: Figure, workdir: Path) -> Path:
    """Run the figure's command (from the project root, --out in `workdir`); the PNG of the frame it shows."""
    argv = list(fig.argv)
    argv[argv.index("--out") + 1] = str(workdir / "rec")
    subprocess.run([sys.executable, "-m", "mgcore.cli", *argv], cwd=ROOT, check=True, capture_output=True, text=True)
    frames = sorted((workdir / "rec").glob("frame_*.png"))
    return frames[-1] if fig.frame is None else frames[fig.frame]


def main() -> int:
    for fig in readme_figures():
        with tempfile.TemporaryDirectory() as tmp:
            shutil.copyfile(render(fig, Path(tmp)), fig.image)
        print(f"wrote {fig.image.relative_to(ROOT)}: mg {shlex.join(fig.argv)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
