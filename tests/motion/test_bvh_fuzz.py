"""Fuzz the BVH reader with mutations of real files: every mutated file gives either a loaded clip (a consistent
BVHFile) or a BVHError with a line number inside the file, never another exception, in bounded time.

Mutations (hypothesis, shrinking to the smallest failing edit): truncation at any byte, deleted / duplicated /
replaced tokens (non-numbers, huge numbers, braces and keywords), wrong counts (Frames:, CHANNELS n), CRLF / CR /
mixed line endings, UTF-8 BOM, UTF-16, Latin-1 names, NUL and invalid bytes. The seeds are real files: the
built-in clips (always present) and, when ../shared/data/bvh exists, games105 and cmu131, each cut to its first
frames so that one example parses in milliseconds.

Budget: MG_FUZZ_EXAMPLES examples per test (default 100 in CI); e.g. `MG_FUZZ_EXAMPLES=5000 python -m pytest -q
tests/motion/test_bvh_fuzz.py` for a longer local run.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mgcore.motion.bvh import BVHError, BVHFile, read_bvh

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT.parent / "shared" / "data" / "bvh"
EXAMPLES = int(os.environ.get("MG_FUZZ_EXAMPLES", "100"))
FRAMES_KEPT = 12
DEADLINE_MS = 2000  # per example, generous for a loaded CI machine; a real parse takes milliseconds
MAX_SECONDS = 5.0  # the hard bound asserted on every example


def _cut(text: str, frames: int = FRAMES_KEPT) -> str:
    """The file's hierarchy and its first `frames` frame lines, with a matching Frames: count."""
    lines = text.splitlines()
    m = next(i for i, line in enumerate(lines) if line.strip().upper().startswith("FRAMES"))
    lines[m] = f"Frames: {frames}"
    return "\n".join(lines[: m + 2 + frames]) + "\n"


def _seeds() -> list[tuple[str, str]]:
    paths = sorted((ROOT / "assets" / "clips").glob("*.bvh"))[:3]
    for sub in ("games105", "cmu131"):
        paths += sorted((SHARED / sub).glob("*.bvh"))[:2]
    return [(p.name, _cut(p.read_text(encoding="utf-8", errors="replace"))) for p in paths]


SEEDS = _seeds()
BAD_TOKENS = ["abc", "nan", "NaN", "inf", "-inf", "1e999", "-1e999", "1e308", "9" * 400, "0x1F", "--1", "1..2",
              "", "{", "}", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame",
              "Time:", "-1", "0", "3", "6", "1e-320", "é", "\u2212" + "1", "\x00", "Xrotation", "Qrotation"]


@st.composite
def mutations(draw):
    """(seed name, original text, mutated bytes, description of the edits)."""
    name, text = draw(st.sampled_from(SEEDS))
    parts = re.split(r"(\s+)", text)  # tokens at even indices, their whitespace at odd ones
    # Positions from a seeded Random: uniform over the file (hypothesis' own integers favour the start, which would
    # spend most examples on the HIERARCHY keyword).
    rnd = draw(st.randoms(use_true_random=False))
    edits = []
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["delete", "duplicate", "replace", "frames", "channels", "truncate"]))
        tok = [i for i in range(0, len(parts), 2) if parts[i]]
        if not tok:
            break
        i = rnd.choice(tok)
        if kind == "delete":
            parts[i] = ""
        elif kind == "duplicate":
            parts[i] = parts[i] + " " + parts[i]
        elif kind == "replace":
            parts[i] = draw(st.sampled_from(BAD_TOKENS) | st.text(max_size=6)
                            | st.floats(allow_nan=True, allow_infinity=True).map(repr)
                            | st.integers(-(10**30), 10**30).map(str))
        elif kind == "frames":
            j = next((k for k in range(0, len(parts), 2) if parts[k].upper() == "FRAMES:"), None)
            if j is not None and j + 2 < len(parts):
                parts[j + 2] = str(draw(st.sampled_from([-1, 0, 1, FRAMES_KEPT - 1, FRAMES_KEPT + 1, 10**12])))
        elif kind == "channels":
            js = [k for k in range(0, len(parts), 2) if parts[k].upper() == "CHANNELS"]
            if js and (j := rnd.choice(js)) + 2 < len(parts):
                parts[j + 2] = str(draw(st.sampled_from([-1, 0, 2, 5, 7, 99])))
        edits.append(kind)
    out = "".join(parts)
    if draw(st.booleans()):
        cut = rnd.randint(0, len(out))
        out, edits = out[:cut], [*edits, f"truncate@{cut}"]
    ending = draw(st.sampled_from(["\n", "\r\n", "\r", "mixed"]))
    if ending == "mixed":
        out = "".join(line + draw(st.sampled_from(["\n", "\r\n", "\r"])) for line in out.split("\n"))
    elif ending != "\n":
        out = out.replace("\n", ending)
    encoding = draw(st.sampled_from(["utf-8"] * 5 + ["utf-8-sig", "utf-16", "latin-1", "bytes"]))
    if encoding == "bytes":
        data = out.encode("utf-8", errors="surrogatepass")
        pos = rnd.randint(0, len(data))
        data = data[:pos] + draw(st.sampled_from([b"\xff\xfe", b"\x00", b"\xc3\x28", b"\x80" * 3])) + data[pos:]
    else:
        data = out.encode(encoding, errors="replace")
    return name, text, data, [*edits, ending.encode("unicode_escape").decode(), encoding]


def _check(path: Path, data: bytes, edits) -> BVHFile | None:
    path.write_bytes(data)
    t0 = time.perf_counter()
    try:
        bvh = read_bvh(path)
    except BVHError as exc:
        n_lines = max(1, len(data.decode("latin-1").splitlines()))
        assert exc.line is not None, (edits, str(exc))
        assert 1 <= exc.line <= n_lines + 1, (edits, exc.line, n_lines, str(exc))
        assert str(exc).startswith(f"{path}:{exc.line}: ") and "\n" not in exc.message, (edits, str(exc))
        bvh = None
    assert time.perf_counter() - t0 < MAX_SECONDS, edits
    if bvh is not None:  # a loaded clip is a consistent one
        n_channels = sum(len(c) for c in bvh.channels)
        assert bvh.motion.shape == (bvh.n_frames, n_channels), edits
        assert np.isfinite(bvh.motion).all() and np.isfinite(bvh.skeleton.offsets).all(), edits
        assert bvh.frame_time_s > 0 and np.all(bvh.skeleton.parents < np.arange(bvh.skeleton.n_joints)), edits
    return bvh


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz") / "clip.bvh"


def test_seeds_are_real_files_that_load(scratch):
    assert len(SEEDS) >= 3
    for name, text in SEEDS:
        bvh = _check(scratch, text.encode(), [name])
        assert bvh is not None and bvh.n_frames == FRAMES_KEPT, name


@settings(max_examples=EXAMPLES, deadline=DEADLINE_MS, suppress_health_check=[HealthCheck.too_slow,
          HealthCheck.data_too_large], derandomize=os.environ.get("CI") == "true")
@given(mutations())
def test_mutated_bvh_loads_or_fails_with_a_line(scratch, case):
    _name, _text, data, edits = case
    _check(scratch, data, edits)


@settings(max_examples=max(20, EXAMPLES // 5), deadline=DEADLINE_MS * 3,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
          derandomize=os.environ.get("CI") == "true")
@given(mutations())
def test_mutated_bvh_through_the_loader_never_raises(scratch, case):
    """load_motions turns every bad file into one LoadError line (a skipped file), never an exception."""
    from mgcore.motion.dataset import load_motions

    _name, _text, data, edits = case
    scratch.write_bytes(data)
    result = load_motions(scratch, fps=30)
    assert len(result.groups) + len(result.errors) >= 1, edits
    for err in result.errors:
        assert "\n" not in err.message and str(scratch) in err.message, (edits, err.message)


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-16", "utf-16-be"])
def test_byte_order_marks_load(scratch, encoding):
    """Found by this fuzz test: a UTF-8 byte-order mark (Windows exporters) made 'HIERARCHY' unreadable."""
    name, text = SEEDS[0]
    data = text.encode(encoding)
    if encoding == "utf-16-be":
        data = b"\xfe\xff" + data
    bvh = _check(scratch, data, [encoding])
    assert bvh is not None and bvh.n_frames == FRAMES_KEPT, name
