"""BVH reading and writing.

A `BVHFile` is the file as written: the hierarchy (`Skeleton`, offsets in file units), the channel names of each
joint, and the raw MOTION block `[F, C]` (degrees and file units). Conversion to metres, quaternions and world
positions happens in `mgcore.motion.dataset` / `mgcore.motion.kinematics`, whose docstring pins the conventions.

Parsing: the hierarchy is read line by line (it is small); the MOTION block is parsed in one call to numpy's C
text reader (`np.loadtxt`), and only when that fails does a line-by-line pass run to report the exact bad line.
End Sites are kept as joints without channels, named `<parent>_End` (they give the end bones' lengths).
"""

from __future__ import annotations

import hashlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mgcore.base.atomic import atomic_write_text

# Plausible frame rates: outside them a Frame Time is a unit slip (ms), not a capture.
FPS_RANGE = (1.0, 1000.0)
FRAME_TIME_RANGE_S = (1.0 / FPS_RANGE[1], 1.0 / FPS_RANGE[0])
# The largest magnitude a BVH number may have (file units or degrees): 10 km in millimetres, 27,000 turns. Past it a
# value is garbage (1e308 overflows every square taken of it), refused like NaN, with its line.
VALUE_MAX = 1e7
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")
_CHANNEL_CANON = {c.lower(): c for c in CHANNEL_NAMES}


class BVHError(ValueError):
    """A malformed BVH file. `str(err)` is `"path:line: message"` (line omitted when not known)."""

    def __init__(self, path: str | os.PathLike, line: int | None, message: str):
        self.path = str(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy. J joints including End Sites; `parents[j] < j`, −1 for the root."""

    names: tuple[str, ...]
    parents: np.ndarray  # [J] int64
    offsets: np.ndarray  # [J, 3] float64: file units in a BVHFile, metres in a MotionGroup
    is_end_site: np.ndarray  # [J] bool

    @property
    def n_joints(self) -> int:
        return len(self.names)

    def topology_key(self) -> str:
        """Same joint names with the same parents → same key (the skeleton-group identity). Neither offsets nor the
        order of children in the file matter: clips of one group are reordered to one joint order on load."""
        h = hashlib.sha1()
        pairs = sorted((name, self.names[p] if p >= 0 else "") for name, p in zip(self.names, self.parents.tolist()))
        for name, parent in pairs:
            h.update(f"{name}\0{parent}\n".encode())
        return h.hexdigest()[:16]

    def scaled(self, factor: float) -> Skeleton:
        return Skeleton(self.names, self.parents, self.offsets * factor, self.is_end_site)


@dataclass(eq=False)
class BVHFile:
    path: str
    skeleton: Skeleton
    channels: list[tuple[str, ...]]  # per joint, in file order; () for End Sites
    motion: np.ndarray  # [F, C] float64, raw channel values
    frame_time_s: float
    motion_line: int = field(default=0)  # 1-based line number of the first frame line
    sha256: str = ""  # of the file's bytes: the cache key of everything derived from it

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    def channel_columns(self) -> list[np.ndarray]:
        """Column indices into `motion` of each joint's channels."""
        cols, start = [], 0
        for ch in self.channels:
            cols.append(np.arange(start, start + len(ch)))
            start += len(ch)
        return cols


def find_bvh_files(path: str | os.PathLike) -> list[Path]:
    """A file → [file]; a folder → every *.bvh below it (case-insensitive), sorted. Cheap (no scipy): the
    cache-hit path of `mg build` hashes these files before deciding whether anything needs loading."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return sorted(p for p in path.rglob("*") if p.suffix.lower() == ".bvh" and p.is_file())


def read_bvh(path: str | os.PathLike) -> BVHFile:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise BVHError(path, None, f"cannot read file ({exc.strerror or exc})") from None
    try:
        if raw.startswith((b"\xff\xfe", b"\xfe\xff")):  # UTF-16 with its byte-order mark (Windows tools)
            text = raw.decode("utf-16")
        else:
            text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark is not part of 'HIERARCHY'
    except UnicodeDecodeError:
        text = raw.decode("latin-1")  # names in old exporters; numbers are ASCII either way
    bvh = parse_bvh_text(text, path)
    bvh.sha256 = hashlib.sha256(raw).hexdigest()
    return bvh


def parse_bvh_text(text: str, path: str | os.PathLike = "<string>") -> BVHFile:
    lines = text.splitlines()
    header = _HierarchyParser(lines, path)
    skeleton, channels, motion_idx = header.parse()
    return _parse_motion(lines, motion_idx, skeleton, channels, path)


class _HierarchyParser:
    def __init__(self, lines: list[str], path):
        self.lines = lines
        self.path = path
        self.names: list[str] = []
        self.parents: list[int] = []
        self.offsets: list[list[float]] = []
        self.end: list[bool] = []
        self.channels: list[tuple[str, ...]] = []
        self.name_line: dict[str, int] = {}  # joint name → its 0-based line: two joints of one name are an error

    def error(self, idx: int, msg: str) -> BVHError:
        return BVHError(self.path, idx + 1, msg)

    def parse(self):
        idx = self._next_content(0)
        if idx is None or self.lines[idx].split()[0].upper() != "HIERARCHY":
            raise self.error(idx or 0, "expected 'HIERARCHY' at the start of the file")
        stack: list[int] = []  # open joints (index), with -1 marking an End Site's own block
        pending: int | None = None  # joint declared, waiting for its '{'
        idx += 1
        seen_root = False
        while True:
            idx = self._next_content(idx)
            if idx is None:
                raise self.error(len(self.lines) - 1, "unexpected end of file inside HIERARCHY (missing 'MOTION'?)")
            tokens = self.lines[idx].split()
            key = tokens[0].upper()
            if key in ("ROOT", "JOINT", "END"):
                if pending is not None:
                    raise self.error(idx, f"expected '{{' after {_show(self.names[pending])}")
                if key == "ROOT":
                    if seen_root or stack:
                        raise self.error(idx, "a second ROOT (only one skeleton per file is supported)")
                    seen_root = True
                    parent = -1
                else:
                    if not stack:
                        if seen_root:
                            raise self.error(idx, f"unbalanced braces: '{tokens[0]}' after the ROOT block was "
                                             "closed (an extra '}' before it?)")
                        raise self.error(idx, f"'{tokens[0]}' before any ROOT")
                    parent = stack[-1]
                    if self.end[parent]:
                        raise self.error(idx, "an End Site cannot have children")
                opens = tokens[-1] == "{" and len(tokens) > 1
                body = tokens[1:-1] if opens else tokens[1:]
                if key == "END":
                    name = self._end_name(parent)
                else:
                    if not body:
                        raise self.error(idx, f"{tokens[0]} without a name")
                    name = " ".join(body)  # names may contain spaces ("Bip01 Neck") or colons
                    if name in self.name_line:
                        first = self.name_line[name] + 1
                        raise self.error(idx, f"joint name {_show(name)} is used twice (line {first} and line "
                                         f"{idx + 1}); every joint needs its own name")
                    self.name_line[name] = idx
                self.names.append(name)
                self.parents.append(parent)
                self.offsets.append([np.nan] * 3)
                self.end.append(key == "END")
                self.channels.append(())
                pending = len(self.names) - 1
                if opens:
                    stack.append(pending)
                    pending = None
            elif key == "{":
                if pending is None:
                    raise self.error(idx, "'{' without a ROOT, JOINT or End Site before it")
                stack.append(pending)
                pending = None
            elif key == "}":
                if not stack:
                    raise self.error(idx, "unbalanced braces: '}' without a matching '{'")
                j = stack.pop()
                if np.isnan(self.offsets[j][0]):
                    raise self.error(idx, f"joint {_show(self.names[j])} has no OFFSET")
            elif key == "OFFSET":
                j = self._current(stack, pending, idx, "OFFSET")
                if len(tokens) != 4:
                    raise self.error(idx, f"OFFSET needs 3 numbers, got {len(tokens) - 1}")
                self.offsets[j] = [self._number(t, idx, "OFFSET") for t in tokens[1:]]
            elif key == "CHANNELS":
                j = self._current(stack, pending, idx, "CHANNELS")
                if self.end[j]:
                    raise self.error(idx, "an End Site cannot have CHANNELS")
                self.channels[j] = self._channels(tokens, idx)
            elif key == "MOTION":
                if pending is not None or stack:
                    raise self.error(idx, f"unbalanced braces: {len(stack) + (pending is not None)} block(s) "
                                     "still open at MOTION")
                break
            else:
                raise self.error(idx, f"unexpected {_show(tokens[0])} in HIERARCHY")
            idx += 1
        if not self.names:
            raise self.error(idx, "no ROOT joint in HIERARCHY")
        skeleton = Skeleton(
            names=tuple(self.names),
            parents=np.array(self.parents, dtype=np.int64),
            offsets=np.array(self.offsets, dtype=np.float64),
            is_end_site=np.array(self.end, dtype=bool),
        )
        return skeleton, self.channels, idx

    def _end_name(self, parent: int) -> str:
        base = f"{self.names[parent]}_End"
        name, k = base, 1
        while name in self.names:
            k += 1
            name = f"{base}{k}"
        return name

    def _current(self, stack, pending, idx, what) -> int:
        if pending is not None:
            raise self.error(idx, f"{what} before the '{{' of {_show(self.names[pending])}")
        if not stack:
            raise self.error(idx, f"{what} outside any joint block")
        return stack[-1]

    def _channels(self, tokens, idx) -> tuple[str, ...]:
        if len(tokens) < 2:
            raise self.error(idx, "CHANNELS without a count")
        try:
            n = int(tokens[1])
        except ValueError:
            raise self.error(idx, f"CHANNELS count {_show(tokens[1])} is not an integer") from None
        names = tokens[2:]
        if n != len(names) or n < 0:
            raise self.error(idx, f"CHANNELS says {n} but lists {len(names)} channel names")
        out = []
        for name in names:
            canon = _CHANNEL_CANON.get(name.lower())
            if canon is None:
                raise self.error(idx, f"unknown channel name {_show(name)} "
                                 f"(expected one of {', '.join(CHANNEL_NAMES)})")
            if canon in out:
                raise self.error(idx, f"channel {canon} listed twice")
            out.append(canon)
        return tuple(out)

    def _number(self, token, idx, what) -> float:
        try:
            v = float(token)
        except ValueError:
            raise self.error(idx, f"{what} value {_show(token)} is not a number") from None
        if not np.isfinite(v):
            raise self.error(idx, f"{what} value {_show(token)} is not finite")
        if abs(v) > VALUE_MAX:
            raise self.error(idx, f"{what} value {_show(token)} is out of range (|value| > {VALUE_MAX:g})")
        return v

    def _next_content(self, idx: int) -> int | None:
        while idx < len(self.lines):
            if self.lines[idx].strip():
                return idx
            idx += 1
        return None


def _parse_motion(lines, motion_idx, skeleton, channels, path) -> BVHFile:
    def err(idx, msg):
        return BVHError(path, idx + 1, msg)

    n_frames, idx = _header_value(lines, motion_idx + 1, "Frames", path)
    try:
        n_frames = int(n_frames)
    except ValueError:
        raise err(idx, f"bad 'Frames:' value {_show(n_frames)} (expected a non-negative integer)") from None
    if n_frames < 0:
        raise err(idx, f"bad 'Frames:' value {n_frames} (expected a non-negative integer)")
    frame_time, idx = _header_value(lines, idx + 1, "Frame Time", path)
    written = frame_time
    try:
        frame_time = float(frame_time)
    except ValueError:
        raise err(idx, f"bad 'Frame Time:' value {_show(frame_time)} (expected seconds per frame)") from None
    if not (np.isfinite(frame_time) and frame_time > 0):
        raise err(idx, f"bad 'Frame Time:' value {frame_time} (must be > 0 seconds)")
    if not FRAME_TIME_RANGE_S[0] <= frame_time <= FRAME_TIME_RANGE_S[1]:
        raise err(idx, _frame_time_message(frame_time, written))
    first = idx + 1
    n_channels = sum(len(c) for c in channels)
    if n_channels == 0:
        raise err(motion_idx, "the hierarchy declares no CHANNELS")
    body = "\n".join(lines[first:])
    motion = None
    if n_frames > 0:
        try:
            motion = np.loadtxt(io.StringIO(body), dtype=np.float64, ndmin=2)
        except ValueError:
            motion = None  # fall through to the line-by-line diagnosis below
        if motion is not None and (motion.shape != (n_frames, n_channels) or not np.isfinite(motion).all()
                                   or (motion.size and np.abs(motion).max() > VALUE_MAX)):
            motion = None
        if motion is None:
            _diagnose_motion(lines, first, n_frames, n_channels, path)
            raise err(first, "malformed MOTION block")  # unreachable unless the diagnosis misses a case
    else:
        motion = np.zeros((0, n_channels))
    return BVHFile(str(path), skeleton, channels, motion, frame_time, first + 1)


def _show(token, n: int = 24) -> str:
    """A token as echoed in an error: its repr, cut to `n` characters (a run of NUL bytes is not echoed 100 times)."""
    token = str(token)
    if not token.isprintable():  # NUL bytes and other binary: a glimpse, never the whole run
        n = min(n, 4)
    return repr(token) if len(token) <= n else repr(token[:n]) + f"… ({len(token)} characters)"


def _frame_time_message(frame_time: float, written: str | None = None) -> str:
    """Why a Frame Time outside FPS_RANGE is refused, with the likely cause (`written`: the value as in the file)."""
    lo, hi = FPS_RANGE
    shown = written or f"{frame_time:g}"
    msg = (f"'Frame Time: {shown}' is {1.0 / frame_time:.4g} fps, outside the plausible {lo:g}-{hi:g} fps "
           f"({FRAME_TIME_RANGE_S[0]:g}-{FRAME_TIME_RANGE_S[1]:g} seconds per frame)")
    hints = []
    for unit, short, factor in (("milliseconds", "ms", 1e-3), ("microseconds", "us", 1e-6)):
        if frame_time > 1.0 and lo <= 1.0 / (frame_time * factor) <= hi:
            hints.append(f"{unit}? ({frame_time:g} {short} = {1.0 / (frame_time * factor):.4g} fps, "
                         f"'Frame Time: {frame_time * factor:.8g}')")
    if 10.0 <= frame_time <= hi and abs(frame_time - round(frame_time)) < 1e-6:  # 24, 30, 120: a rate, not a time
        hints.append(f"a frame rate instead of a frame time? ({frame_time:g} fps is "
                     f"'Frame Time: {1.0 / frame_time:.8g}')")
    if frame_time < FRAME_TIME_RANGE_S[0]:
        hints.append("a typo, or a unit other than seconds? (120 fps is 'Frame Time: 0.0083333')")
    return msg + ": " + " or ".join(hints)


def _header_value(lines, idx, key, path):
    while idx < len(lines) and not lines[idx].strip():
        idx += 1
    if idx >= len(lines):
        raise BVHError(path, len(lines), f"missing '{key}:' line after MOTION (file truncated?)")
    line = lines[idx].strip()
    head, sep, value = line.partition(":")
    if not sep or " ".join(head.split()).lower() != key.lower():
        raise BVHError(path, idx + 1, f"expected '{key}: ...', got {line[:40]!r}")
    value = value.strip()
    if not value:
        raise BVHError(path, idx + 1, f"'{key}:' has no value")
    return value, idx


def _diagnose_motion(lines, first, n_frames, n_channels, path) -> None:
    """Slow path, only for broken files: find the first bad frame line and raise a precise BVHError."""
    frame = 0
    idx = first
    for idx in range(first, len(lines)):
        tokens = lines[idx].split()
        if not tokens:
            continue
        if frame >= n_frames:
            raise BVHError(path, idx + 1, f"more frame lines than 'Frames: {n_frames}'")
        if len(tokens) != n_channels:
            raise BVHError(path, idx + 1,
                           f"frame {frame} has {len(tokens)} values, the hierarchy declares {n_channels} channels")
        for col, tok in enumerate(tokens):
            try:
                v = float(tok)
            except ValueError:
                raise BVHError(path, idx + 1, f"frame {frame}, value {col + 1}: {_show(tok)} is not a number") from None
            if not np.isfinite(v):
                raise BVHError(path, idx + 1, f"frame {frame}, value {col + 1}: {_show(tok)} is not finite")
            if abs(v) > VALUE_MAX:
                raise BVHError(path, idx + 1, f"frame {frame}, value {col + 1}: {_show(tok)} is out of range "
                               f"(|value| > {VALUE_MAX:g})")
        frame += 1
    if frame < n_frames:
        raise BVHError(path, idx + 1,
                       f"truncated MOTION: 'Frames: {n_frames}' but only {frame} frame lines")


def write_bvh(path: str | os.PathLike, skeleton: Skeleton, root_pos_m: np.ndarray, local_quat: np.ndarray,
              frame_time_s: float, rotation_order: str = "ZXY", units_per_m: float = 1.0) -> None:
    """Write `format_bvh(...)` atomically (temp file in the target folder, then rename)."""
    atomic_write_text(path, format_bvh(skeleton, root_pos_m, local_quat, frame_time_s, rotation_order, units_per_m))


def format_bvh(
    skeleton: Skeleton,
    root_pos_m: np.ndarray,
    local_quat: np.ndarray,
    frame_time_s: float,
    rotation_order: str = "ZXY",
    units_per_m: float = 1.0,
) -> str:
    """The text of a BVH file.

    skeleton offsets are in metres; root_pos_m `[F, 3]` is the absolute root position (as in a MotionGroup);
    local_quat `[F, J, 4]` (x, y, z, w). The root gets OFFSET 0 0 0 and 6 channels holding its absolute position, so
    readers that add OFFSET + channels and readers that let channels replace the OFFSET (Blender, METHOD.md §5)
    agree; the skeleton's root offset is ignored. Other joints get 3 rotation channels in `rotation_order`, End Sites
    none. Values are written with 6 decimals; units_per_m=100 writes centimetres.
    """
    from mgcore.motion.kinematics import quat_to_euler

    order = rotation_order.upper()
    if sorted(order) != ["X", "Y", "Z"]:
        raise ValueError(f"rotation_order must be a permutation of XYZ, got {rotation_order!r}")
    root_pos_m = np.asarray(root_pos_m, dtype=np.float64)
    local_quat = np.asarray(local_quat, dtype=np.float64)
    n_frames = root_pos_m.shape[0]
    if local_quat.shape != (n_frames, skeleton.n_joints, 4):
        raise ValueError(f"local_quat shape {local_quat.shape} != ({n_frames}, {skeleton.n_joints}, 4)")
    rot_channels = " ".join(f"{a}rotation" for a in order)
    children: list[list[int]] = [[] for _ in skeleton.names]
    for j, p in enumerate(skeleton.parents.tolist()):
        if p >= 0:
            children[p].append(j)
    offsets = skeleton.offsets * units_per_m
    offsets[0] = 0.0  # root: the channels are the absolute position
    out: list[str] = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        if skeleton.is_end_site[j]:
            out.append(f"{pad}End Site")
        else:
            out.append(f"{pad}{'ROOT' if skeleton.parents[j] < 0 else 'JOINT'} {skeleton.names[j]}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET {offsets[j, 0]:.6f} {offsets[j, 1]:.6f} {offsets[j, 2]:.6f}")
        if not skeleton.is_end_site[j]:
            if skeleton.parents[j] < 0:
                out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}")
            else:
                out.append(f"{pad}\tCHANNELS 3 {rot_channels}")
        for c in children[j]:
            emit(c, depth + 1)
        out.append(f"{pad}}}")

    emit(0, 0)
    if _preorder(children) != list(range(skeleton.n_joints)):
        raise ValueError("skeleton joints must be numbered in depth-first hierarchy order (as read_bvh returns them)")
    out += ["MOTION", f"Frames: {n_frames}", f"Frame Time: {frame_time_s:.8f}"]
    joints = np.flatnonzero(~skeleton.is_end_site)  # hierarchy order == index order (parents[j] < j, depth-first)
    euler = quat_to_euler(local_quat[:, joints], order)  # [F, Jc, 3] degrees
    root_channels = root_pos_m * units_per_m
    table = np.concatenate([root_channels, euler.reshape(n_frames, -1)], axis=1)
    buf = io.StringIO()
    np.savetxt(buf, table, fmt="%.6f", delimiter=" ")
    return "\n".join(out) + "\n" + buf.getvalue()


def _preorder(children: list[list[int]]) -> list[int]:
    order, stack = [], [0]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(children[j]))
    return order
