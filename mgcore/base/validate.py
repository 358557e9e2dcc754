"""One validation layer for every `mg` command and the viewer/recorder: each check returns the clean value or
raises ValidationError with one line that names the option, what it got and what it accepts.

Pure stdlib + numpy (no GL, no loading): `app/` and `mgcore/cli/` call the same functions, so `mg walk --seed -1`,
`mg record --seed -1` and `mg view --seed -1` answer the same line. Resource guards (`check_memory`,
`check_frames`) estimate memory before large work and refuse naming the option that lowers it.
Imports only the base layer (mgcore.base.outputs: which files mg wrote); the check that needs loaded skeletons,
`--scale` giving a plausible human, is `mgcore.motion.dataset.check_scale`.

The output rule, one for every command that writes (walk, path, synth, record, sweep, export-sqlite, graphml,
screenshot): a file of another kind is never replaced without --force (a BVH by another kind never); a BVH is
replaced only when it is the same command's own earlier output, byte for byte (mgcore.base.outputs), else only with
--force; a folder is written only when new, empty or holding nothing but the command's own earlier output.
"""

from __future__ import annotations

import fnmatch
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

SEED_MAX = 2**63  # numpy's SeedSequence accepts any int >= 0; Python's hash/JSON round-trip stays exact below 2**63
FPS_MAX = 1000.0
SECONDS_MAX = 3600.0  # one hour of motion: a walk, a recording or a sweep walk
WINDOW_MIN = 2  # a one-frame window compares poses only: no velocity, and alignment of a single frame
MASS_KG = (1.0, 500.0)
MEMORY_FRACTION = 0.8  # refuse work whose estimate exceeds this share of the memory available now
FLOOR_EXTENT_M = 10_000.0  # path points and goals: |x|, |z| within 10 km of the origin (the floor mg plans on)
SPEED_M_S = (0.05, 20.0)  # a pace asked of the planner: a slow shuffle to a sprint


class ValidationError(ValueError):
    """A user-facing error: one line, no traceback (the CLI prints it as `mg CMD: error: ...`, exit 2)."""


# ----------------------------------------------------------------------------------------------------------------
# Numbers


def _number(value, option: str) -> float:
    if isinstance(value, bool):
        raise ValidationError(f"{option} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{option} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValidationError(f"{option} must be a finite number, got {value!r}")
    return x


def check_number(value, option: str, *, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, unit: str = "") -> float:
    """A finite float within [lo, hi] ((lo, hi] with lo_open)."""
    x = _number(value, option)
    u = f" {unit}" if unit else ""
    if lo is not None and (x <= lo if lo_open else x < lo):
        rel = ">" if lo_open else ">="
        rng = f" and <= {hi:g}{u}" if hi is not None else u
        raise ValidationError(f"{option} must be {rel} {lo:g}{rng}, got {value!r}")
    if hi is not None and x > hi:
        raise ValidationError(f"{option} must be <= {hi:g}{u}, got {value!r}")
    return x


def check_int(value, option: str, *, lo: int | None = None, hi: int | None = None) -> int:
    """An integer (ints or integral floats/strings) within [lo, hi)."""
    if isinstance(value, bool):
        raise ValidationError(f"{option} must be an integer, got {value!r}")
    try:
        if isinstance(value, int):
            n = int(value)
        elif isinstance(value, float):
            if not value.is_integer():
                raise ValueError
            n = int(value)
        else:
            n = int(str(value).strip())
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{option} must be an integer, got {value!r}") from None
    if lo is not None and n < lo:
        raise ValidationError(f"{option} must be >= {lo}, got {n}")
    if hi is not None and n >= hi:
        raise ValidationError(f"{option} must be < {hi}, got {n}")
    return n


def check_seed(value, option: str = "--seed") -> int:
    """A random seed: an integer 0 <= seed < 2**63."""
    if isinstance(value, int) and not isinstance(value, bool) and not 0 <= value < SEED_MAX:
        raise ValidationError(f"{option} must be an integer from 0 to 2**63-1, got {value}")
    return check_int(value, option, lo=0, hi=SEED_MAX)


def check_fps(value, option: str = "--fps") -> float:
    """A working frame rate: 0 (keep the clips' native rate) or 1..1000 frames per second."""
    accepts = f"{option} must be 0 (native rate) or between 1 and {FPS_MAX:g} fps, got {value!r}"
    try:
        x = _number(value, option)
    except ValidationError:
        raise ValidationError(accepts) from None
    if x == 0:
        return 0.0
    if not 1.0 <= x <= FPS_MAX:
        raise ValidationError(accepts)
    return x


def check_seconds(value, option: str = "--seconds", *, max_s: float = SECONDS_MAX) -> float:
    """A duration: finite, > 0 and at most `max_s` (default one hour)."""
    x = _number(value, option)
    if not x > 0:
        raise ValidationError(f"{option} must be > 0 seconds, got {value!r}")
    if x > max_s:
        raise ValidationError(f"{option} must be at most {max_s:g} s ({max_s / 60:g} min), got {value!r}; "
                              "make several shorter runs")
    return x


def check_positive(value, option: str, *, unit: str = "", allow_none: bool = False) -> float | None:
    """A finite number > 0 (None passes through with allow_none)."""
    if value is None and allow_none:
        return None
    return check_number(value, option, lo=0.0, lo_open=True, unit=unit)


def check_floor_points(value, option: str) -> np.ndarray:
    """Floor points `[P, 2]` (x, z in metres; a single [x, z] gives [1, 2]): finite and within FLOOR_EXTENT_M of the
    origin, so that planning, rendering and JSON never meet an overflow (1e308 squared is inf)."""
    import numpy as np

    try:
        p = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{option} must be [x, z] numbers, got {_short(value)}") from None
    if p.ndim == 1 and p.shape[0] == 2:
        p = p.reshape(1, 2)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValidationError(f"{option} must be [[x, z], ...] pairs, got shape {list(p.shape)}")
    if not np.all(np.isfinite(p)):
        raise ValidationError(f"{option} must be finite numbers")
    if p.size and np.abs(p).max() > FLOOR_EXTENT_M:
        raise ValidationError(f"{option}: a point lies {np.abs(p).max():.3g} m from the origin; mg plans on a floor "
                              f"of ±{FLOOR_EXTENT_M:g} m")
    return p


def check_time_budget(seconds: float, option: str = "--max-seconds", *, need_s: float | None = None,
                      max_s: float = SECONDS_MAX) -> float:
    """A time budget (given, or a default computed from the work): capped at `max_s` either way; when the work
    needs more than the budget (`need_s`, e.g. a path's length at the pace), refused up front, not run for hours."""
    x = min(_number(seconds, option), max_s)
    if not x > 0:
        raise ValidationError(f"{option} must be > 0 seconds, got {seconds!r}")
    if need_s is not None and need_s > x:
        raise ValidationError(f"the work needs about {need_s:.4g} s of motion, more than the {x:g} s that "
                              f"{option} allows (at most {max_s:g} s); shorten it")
    return x


def _short(value, n: int = 60) -> str:
    """repr(value) cut to `n` characters, NUL and control bytes escaped once (never 100 echoed `\\x00`)."""
    r = repr(value)
    return r if len(r) <= n else r[:n] + f"… ({len(r)} characters)"


def check_mass(value, option: str = "--mass") -> float:
    return check_number(value, option, lo=MASS_KG[0], hi=MASS_KG[1], unit="kg")


# Which thresholds each graph mode uses (mgcore.synthesis.graph.select_candidates); engineer D's force thresholds join
# here.
MODE_THRESHOLDS = {"pointcloud": ("pc",), "momentum": ("lin", "ang"), "hybrid": ("pc", "lin", "ang")}
THRESHOLD_UNITS = {"pc": "m²", "lin": "kg·m/s", "ang": "kg·m²/s", "grf": "N", "torque": "N·m"}


def check_thresholds(mode: str, **thresholds) -> dict[str, float | None]:
    """Validate the thresholds of `mode`: each given one must be finite and >= 0, as mgcore.synthesis.graph accepts them
    (0 is a legitimate "no transitions": an empty graph, the walk plays its clips straight), the ones the mode does not
    use too (a NaN passed to an unused threshold is still a mistake). None means "not given" (the caller's default).

    check_thresholds("hybrid", pc=0.01, lin=40, ang=6) → {"pc": 0.01, "lin": 40.0, "ang": 6.0}. Extra names
    (grf=..., torque=...) are checked the same way. Returns the cleaned values.
    """
    if mode not in MODE_THRESHOLDS:
        raise ValidationError(f"--mode must be one of {', '.join(MODE_THRESHOLDS)}, got {mode!r}")
    out = {}
    for name, value in thresholds.items():
        if value is None:
            out[name] = None
            continue
        out[name] = check_number(value, f"--{name.replace('_', '-')}", lo=0.0, unit=THRESHOLD_UNITS.get(name, ""))
    return out


# ----------------------------------------------------------------------------------------------------------------
# Memory and time


def available_memory_bytes() -> float:
    """Memory available now (Linux MemAvailable; else the physical total; inf when unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def format_bytes(n: float) -> str:
    if n >= 1024**5:  # past tebibytes a size is a typo: three digits, not a 300-digit number
        return f"{n:.3g} bytes"
    for unit, size in (("TiB", 1024**4), ("GiB", 1024**3), ("MiB", 1024**2), ("KiB", 1024)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


def check_memory(need_bytes: float, what: str, hint: str, *, available: float | None = None) -> None:
    """Refuse work estimated at `need_bytes` when it exceeds MEMORY_FRACTION of the memory available.

    `what` says what needs it ("the distance kernel for --window 100000"), `hint` the option that lowers it
    ("lower --window")."""
    avail = available_memory_bytes() if available is None else float(available)
    if need_bytes > MEMORY_FRACTION * avail:
        raise ValidationError(f"{what} needs about {format_bytes(need_bytes)}, more than the "
                              f"{format_bytes(avail)} of memory available; {hint}")


def physical_memory_bytes() -> float:
    """The machine's physical memory (inf when unknown)."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_budget(budget_bytes, option: str = "--max-memory", *, physical: float | None = None) -> float:
    """A memory budget the build may really allocate (dense matrices, tiles): > 0 and no more than the machine has
    (a budget past physical memory turns "keep dense while it fits" into an out-of-memory crash)."""
    b = check_positive(budget_bytes, option, unit="bytes")
    total = physical_memory_bytes() if physical is None else float(physical)
    if b > total:
        raise ValidationError(f"{option} {format_bytes(b)} is more than this machine's {format_bytes(total)} of "
                              f"memory; lower {option}")
    return b


def check_frames(n_frames: float, bytes_per_frame: float, what: str, hint: str,
                 *, available: float | None = None) -> int:
    """Refuse producing `n_frames` frames of `bytes_per_frame` each when they would not fit in memory."""
    check_memory(float(n_frames) * float(bytes_per_frame), what, hint, available=available)
    return int(n_frames)


# ----------------------------------------------------------------------------------------------------------------
# Data: groups and scale


def check_group(result, group_id):
    """The group `group_id` of a mgcore.motion.dataset.LoadResult, or the one with the most frames when None.
    An unknown id is an error listing the groups that exist (never a silent fallback to group 0)."""
    groups = list(getattr(result, "groups", result))
    if not groups:
        raise ValidationError(f"{getattr(result, 'root', 'the data')}: no loadable BVH clip")
    if group_id is None:
        return max(groups, key=lambda g: g.n_frames)
    gid = check_int(group_id, "--group", lo=0)
    for g in groups:
        if int(g.id) == gid:
            return g
    listing = "; ".join(f"{g.id} ({g.n_clips} clip{'s' if g.n_clips != 1 else ''}, {g.n_frames} frames)"
                        for g in groups)
    raise ValidationError(f"--group {gid}: no such skeleton group; the groups are {listing}")


def check_scale_value(scale, option: str = "--scale") -> float | None:
    """The --scale number itself: None (detect) or finite > 0 metres per file unit."""
    return check_positive(scale, option, unit="m per file unit", allow_none=True)


# ----------------------------------------------------------------------------------------------------------------
# Input text files


def read_text_file(path, what: str = "file") -> str:
    """The text of a small input file (a path file, a script, a grid) as UTF-8 (a byte-order mark dropped). Every
    problem is one ValidationError line naming the file: missing, a folder, unreadable, binary or not UTF-8."""
    p = Path(path)
    if p.is_dir():
        raise ValidationError(f"{p}: is a folder, not a {what}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ValidationError(f"{p}: cannot read the {what} ({exc.strerror or exc})") from None
    if b"\x00" in raw:
        raise ValidationError(f"{p}: not a text file (it holds NUL bytes); a {what} is UTF-8 text")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ValidationError(f"{p}:{line}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
                              f"a {what} is UTF-8 text") from None


# ----------------------------------------------------------------------------------------------------------------
# Output paths

# File kinds mg writes, how to recognise an existing file of that kind, and the extensions that belong to it.
_KINDS = {
    "sqlite": ((".db", ".sqlite", ".sqlite3"), lambda head: head.startswith(b"SQLite format 3\x00")),
    "bvh": ((".bvh",), lambda head: head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"HIERARCHY")),
    "png": ((".png",), lambda head: head.startswith(b"\x89PNG\r\n\x1a\n")),
    "mp4": ((".mp4", ".m4v", ".mov"), lambda head: head[4:8] == b"ftyp"),
    "json": ((".json",), lambda head: head.lstrip()[:1] in (b"{", b"[")),
    "graphml": ((".graphml", ".xml"), lambda head: head.lstrip().startswith((b"<?xml", b"<graphml"))),
    "csv": ((".csv",), lambda head: b"\x00" not in head),
    "text": ((".md", ".txt"), lambda head: b"\x00" not in head),
}
# Input data: never replaced by another kind of file, even with --force.
_PROTECTED = ("bvh",)


def sniff_kind(path: str | os.PathLike) -> str | None:
    """The kind of an existing file by its first bytes (then its extension for text kinds), or None."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError:
        return None
    for kind in ("sqlite", "png", "mp4", "bvh", "graphml", "json"):
        if _KINDS[kind][1](head):
            return kind
    return _kind_of_suffix(Path(path).suffix)


def _kind_of_suffix(suffix: str) -> str | None:
    suffix = suffix.lower()
    for kind, (exts, _) in _KINDS.items():
        if suffix in exts:
            return kind
    return None


def _check_writable_parent(path: Path, option: str) -> None:
    parent = path.parent
    while not parent.exists():
        if parent.parent == parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise ValidationError(f"{option} {path}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValidationError(f"{option} {path}: cannot write in {parent} (permission denied)")
    # Permission bits do not tell everything (root, read-only mounts): make and remove a temp folder there.
    try:
        Path(tempfile.mkdtemp(prefix=".mg-probe-", dir=parent)).rmdir()
    except OSError as exc:
        raise ValidationError(f"{option} {path}: cannot write in {parent} ({exc.strerror or exc})") from None


def check_output_file(path, kind: str, *, force: bool = False, option: str = "output",
                      command: str | None = None) -> Path:
    """A file path mg may write a `kind` file to ("sqlite", "bvh", "png", "mp4", "json", "graphml", "csv", "text").

    Refused, one line each: a folder; something that is not a regular file; an existing file of another kind
    (unless `force`; a BVH is never replaced by another kind of file, force or not); a new path whose extension
    belongs to another kind (`out.bvh` for a database) unless `force`; a path in a folder that cannot be written.
    An empty file or one of the same kind is replaced (the writers are atomic), except a BVH: that is replaced only
    when it is `command`'s own earlier output (mgcore.base.outputs.written_by), else only with `force`.
    """
    if kind not in _KINDS:
        raise ValueError(f"unknown output kind {kind!r}")
    p = Path(path)
    if p.is_dir():
        raise ValidationError(f"{option} {p}: is a folder; give a file name (e.g. {p / ('out' + _KINDS[kind][0][0])})")
    if p.exists() or p.is_symlink():
        if not p.is_file():
            raise ValidationError(f"{option} {p}: exists and is not a regular file")
        existing = sniff_kind(p) if p.stat().st_size else kind
        if existing != kind:
            what = f"a {existing.upper()} file" if existing else "a file of another kind"
            if existing in _PROTECTED:
                raise ValidationError(f"{option} {p}: is {what}, not a {kind} file; mg never replaces input data "
                                      f"(choose another name, or delete it first)")
            if not force:
                raise ValidationError(f"{option} {p}: exists and is {what}, not a {kind} file; refusing to "
                                      "overwrite it (--force replaces it)")
        elif kind in _PROTECTED and not force and p.stat().st_size:
            from mgcore.base.outputs import written_by

            owner = written_by(p)
            if owner is None or owner != command:
                who = f"mg {owner}'s output, not mg {command}'s" if owner else f"not an output of mg {command}"
                raise ValidationError(f"{option} {p}: is a BVH file ({who}); mg replaces only its own earlier "
                                      "output (--force replaces it)")
    else:
        other = _kind_of_suffix(p.suffix)
        if other is not None and other != kind and not force:
            raise ValidationError(f"{option} {p}: a {kind} file named *{p.suffix}; choose a "
                                  f"{_KINDS[kind][0][0]} name (or --force)")
    _check_writable_parent(p, option)
    return p


def check_own_folder(path, command: str, *, new_files: dict[str, str] | None = None,
                     option: str = "OUTDIR") -> Path:
    """A folder `command` writes files into one by one (mg synth): new, empty, or holding only files that `command`
    wrote earlier (mgcore.base.outputs) or that are byte-identical to what it writes now (`new_files`: name →
    SHA-256 of the new bytes). Anything else there (the user's own clip under the same name, a README, a subfolder)
    is refused, --force or not: mg never writes into a folder of someone else's files."""
    from mgcore.base.outputs import file_sha256, written_by

    p = Path(path)
    new_files = new_files or {}
    if p.exists() or p.is_symlink():
        if not p.is_dir():
            raise ValidationError(f"{option} {p}: exists and is not a folder")
        foreign = []
        for e in sorted(p.iterdir()):
            if e.is_file() and not e.is_symlink():
                if new_files.get(e.name) is not None and file_sha256(e) == new_files[e.name]:
                    continue
                if written_by(e) == command:
                    continue
            foreign.append(e.name)
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise ValidationError(f"{option} {p}: the folder holds files mg {command} did not write ({shown}); "
                                  "choose a new or empty folder")
    _check_writable_parent(p, option)
    return p


def check_not_input(path, input_files: Iterable, option: str = "--out") -> None:
    """Refuse writing over one of the files a command has just read (`mg walk DIR --out DIR/clip.bvh`)."""
    p = Path(path).resolve()
    for f in input_files:
        if Path(f).resolve() == p:
            raise ValidationError(f"{option} {path}: is one of the input clips; mg never replaces input data "
                                  "(choose another name)")


def check_output_dir(path, patterns: Iterable[str], *, force: bool = False, option: str = "--out") -> Path:
    """A folder mg writes a multi-file output into (replaced as a whole: see mgcore.base.atomic.atomic_dir).

    `patterns` (fnmatch, e.g. ("frame_*.png", "session.json")) are the names a previous run of the same command
    leaves there. An existing folder holding anything else is refused, `force` or not (replacing the folder would
    delete files mg did not write: `--out ~` must never empty a home folder); a file in the way, or an unwritable
    place, is refused. `force` is accepted for symmetry with check_output_file and changes nothing here.
    """
    p = Path(path)
    patterns = tuple(patterns)
    if p.exists() or p.is_symlink():
        if not p.is_dir():
            raise ValidationError(f"{option} {p}: exists and is not a folder")
        foreign = sorted(e.name for e in p.iterdir()
                         if not any(fnmatch.fnmatch(e.name, pat) for pat in patterns))
        if foreign:
            shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
            raise ValidationError(f"{option} {p}: the folder holds files this command did not write ({shown}); "
                                  "it is replaced as a whole, so choose a new or empty folder")
        if not os.access(p, os.W_OK | os.X_OK):
            raise ValidationError(f"{option} {p}: cannot write in it (permission denied)")
    _check_writable_parent(p, option)
    return p
