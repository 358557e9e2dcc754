"""Warning lines summarised by kind: one line per kind with the first few clips, instead of one line per clip.

A loader warning reads "PATH: what happened (why)"; its kind is what happened with the clip's own numbers left out
("dropped frame 0 of 317" and "... of 330" are one kind: "dropped frame 0"), plus its closing explanation when
that has no numbers ("converter artefacts; --trim none keeps them"). Lines without a path prefix (a group's mixed
bone lengths) are their own kind. `summarize_warnings` turns sixty identical warnings into
"60 clips: dropped frame 0 (converter artefacts; --trim none keeps them): 07_01, 07_02, 07_03, 07_04, ...".
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import PurePath

FIRST_NAMES = 4  # clips named on a summary line
_NUMBER = re.compile(r"[-+]?\d+\.\d+")


@dataclass(frozen=True)
class Notice:
    """One warning: its kind (the same text for every clip it happens to), the clip, and the full line."""

    kind: str
    clip: str
    text: str


def _split_path(line: str) -> tuple[str, str]:
    """("PATH", "rest") of a "PATH: rest" line whose PATH is a BVH file's, else ("", line)."""
    head, sep, rest = line.partition(": ")
    if sep and head.lower().endswith(".bvh"):
        return head, rest
    return "", line


def parse_warning(line: str) -> Notice:
    """A loader warning line as a Notice (see the module docstring for the kind)."""
    path, rest = _split_path(line)
    if not path:
        return Notice(kind=line, clip="", text=line)
    what, _, detail = rest.partition(" (")
    what = re.sub(r" of \d+\b", "", _NUMBER.sub("#", what))
    why = ""
    if detail:
        last = detail.rsplit("(", 1)[-1].rstrip(")")
        if not re.search(r"\d", last):
            why = f" ({last})"
    return Notice(kind=what + why, clip=PurePath(path).stem, text=line)


def summarize_warnings(lines, *, verbose: bool = False, first: int = FIRST_NAMES) -> list[str]:
    """One line per kind of warning (in order of first appearance): "N clips: KIND: a, b, c, d, ... (+M more;
    --verbose lists every clip)"; a kind seen once keeps its full line. `verbose`: every line as it was."""
    lines = list(lines)
    if verbose:
        return lines
    kinds: dict[str, list[Notice]] = {}
    for line in lines:
        n = parse_warning(line)
        kinds.setdefault(n.kind, []).append(n)
    out = []
    for kind, notices in kinds.items():
        if len(notices) == 1 or not notices[0].clip:
            out.extend(dict.fromkeys(n.text for n in notices))  # distinct lines without a clip stay as they are
            continue
        names = [n.clip for n in notices]
        more = len(names) - first
        tail = f", ... (+{more} more; --verbose lists every clip)" if more > 0 else ""
        out.append(f"{len(names)} clips: {kind}: {', '.join(names[:first])}{tail}")
    return out
