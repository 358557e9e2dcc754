#!/usr/bin/env python3
"""Run the README's commands top to bottom in a fresh clone, as a new user would: `python .ci/readme_in_order.py`.

The clone is made from this checkout's last commit into a temporary folder, beside a link to ../shared (the README's
`../shared/data/bvh/...` paths), with a fresh $MG_CACHE_DIR. The commands are, in the README's order: every `mg ...`
line of its ```bash blocks (`a && b` split; the environment steps apt-get/venv/pip are replaced by this Python with
the clone on PYTHONPATH) and every inline `mg ...` / `xvfb-run -a mg ...` command that writes an output (--out,
--screenshot, --mp4, --graphml). Skipped: commands with placeholders (DIR, HOST, FILE, ~/mocap, ...), `mg view`
without --frames (an interactive window) and the test suite itself. Prints one line per command; exit 1 if any fails.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PLACEHOLDERS = re.compile(r"\b(DIR|OUTDIR|HOST|FILE|OUT\.db|ADDR|N|S|M|X|Y|Z|NM|DEV|KG|SIZE|BYTES|CLIP|FRAME)\b"
                          r"|~/|…|\[|\|")
WRITES = ("--out", "--screenshot", "--mp4", "--graphml")


def readme_commands(text: str) -> list[str]:
    """The README's runnable commands in document order."""
    found: list[tuple[int, str]] = []
    for block in re.finditer(r"```bash\n(.*?)```", text, re.S):
        for line in block.group(1).splitlines():
            line = line.split("  #")[0].strip()
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("mg "):
                    found.append((block.start(), part))
    prose = re.sub(r"```.*?```", lambda m: " " * len(m.group(0)), text, flags=re.S)
    for m in re.finditer(r"`((?:xvfb-run -a )?mg [^`]+)`", prose):
        cmd = " ".join(m.group(1).split())
        if any(opt in cmd.split() for opt in WRITES):
            found.append((m.start(), cmd))
    out = []
    for _, cmd in sorted(found):
        words = shlex.split(cmd)
        mg = words.index("mg")
        if PLACEHOLDERS.search(" ".join(words[mg + 1:])):
            continue
        if words[mg + 1] == "view" and "--frames" not in words:
            continue
        if words[-1] in WRITES:  # prose naming an option ("a walk from `mg walk --out`"), not a command
            continue
        out.append(cmd)
    return out


def main() -> int:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    cmds = readme_commands(text)
    with tempfile.TemporaryDirectory(prefix="mg-readme-") as tmp:
        clone = Path(tmp) / "mg"
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()  # this checkout's commit (a worktree's, not the main one's)
        subprocess.run(["git", "clone", "-q", "--no-checkout", str(ROOT), str(clone)], check=True)
        subprocess.run(["git", "checkout", "-q", head], cwd=clone, check=True)
        shared = ROOT.parent / "shared"
        if shared.is_dir():
            os.symlink(shared, Path(tmp) / "shared")
        bin_dir = Path(tmp) / "bin"
        bin_dir.mkdir()
        shim = bin_dir / "mg"
        shim.write_text(f"#!/bin/sh\nexec {shlex.quote(sys.executable)} -m mgcore.cli \"$@\"\n")
        shim.chmod(0o755)
        env = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "PYTHONPATH": str(clone),
               "MG_CACHE_DIR": str(Path(tmp) / "cache"), "MPLBACKEND": "Agg"}
        failed = 0
        for cmd in cmds:
            res = subprocess.run(["bash", "-c", cmd], cwd=clone, env=env, capture_output=True, text=True, timeout=900)
            tail = (res.stderr.strip().splitlines() or [""])[-1]
            ok = res.returncode == 0
            print(f"{'ok  ' if ok else 'FAIL'} {cmd}" + ("" if ok else f"\n     {tail}"))
            failed += res.returncode != 0
        print(f"{len(cmds) - failed} of {len(cmds)} README commands ran in order in a fresh clone")
        return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
