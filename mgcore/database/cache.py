"""On-disk cache of distance databases, keyed by file contents and every parameter that affects the result.

Layout, per skeleton group: `db-<key>.bin` (every array's raw bytes, 64-byte aligned) and `db-<key>.json` (the
manifest: parameters, caps, each array's offset/dtype/shape, the data file's size and checksum). The manifest is
written last, so it is the commit marker; both are written to a temp file and `os.replace`d. Loading checks format,
key, size and checksum before trusting anything; a truncated or corrupt entry is reported with one warning line and
rebuilt.

What is stored: the candidate tables (int32 frame indices; every field as float32, which is exact because the kernel
rounds each field through float32) and the per-frame inputs (`distance.FrameInputs`: point cloud, weights, p, L,
F_grf, τ in float64), from which `GroupDatabase.fields` recomputes any block of dense fields on demand. Dense
matrices are never stored: they cost 32 bytes per pair (268 MB for cmu131 at 120 fps) and more time to write than to
compute.

A folder manifest `folder-<key>.json` (key: the folder's BVH file bytes + parameters) lists its groups' keys, so
`mg build` on an unchanged folder loads the databases without parsing any BVH file.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from mgcore.base.atomic import atomic_write, atomic_write_text
from mgcore.database.distance import (
    CANDIDATE_KINDS,
    DEFAULT_CAPS,
    DEFAULT_PAIRING,
    FIELDS,
    CandidateTable,
    FrameInputs,
    GroupDatabase,
    build_database,
    check_pairing,
    default_window,
)
from mgcore.motion.bvh import find_bvh_files
from mgcore.motion.filtering import DEFAULT_CUTOFF_HZ

# mgcore.motion.dataset.load_motions's keyword defaults (the first of TRIM_MODES, ROOT_OFFSET_MODES, GROUP_BY_MODES,
# and the filter's default cutoff)
LOAD_DEFAULTS = {"trim": "auto", "root_offset": "replace", "group_by": "names", "filter_hz": DEFAULT_CUTOFF_HZ}
FORMAT_VERSION = 5  # bump when the kernel or the stored layout changes results
_ALIGN = 64
_CHUNK = 8 << 20


@dataclass(frozen=True)
class DatabaseParams:
    """Everything besides the BVH bytes that changes a database (all of it goes into the cache key)."""

    fps: float = 30.0
    scale: float | None = None
    window: int | None = None  # None: the frame count nearest 1/3 s at the group's fps
    weights: str = "uniform"
    body_table: str = "male"
    mass_kg: float = 75.0
    momentum_method: str = "central"
    max_memory_bytes: float = 2e9
    caps: dict = field(default_factory=lambda: dict(DEFAULT_CAPS))
    momentum_pairing: str = DEFAULT_PAIRING  # "corresponding" (METHOD.md §6) or "endpoints" (the report's)
    # How the loader shaped the frames (mgcore.motion.dataset.load_motions keywords: trim, root_offset, group_by).
    load: dict = field(default_factory=dict)

    def __post_init__(self):
        check_pairing(self.momentum_pairing)

    def key_dict(self) -> dict:
        d = asdict(self)
        d["caps"] = {k: float(v) for k, v in sorted(self.caps.items())}
        # The loader's defaults filled in: `mg build` passes them explicitly, the API leaves them out; the same
        # data with the same options is one cache entry either way.
        d["load"] = {k: str(v) for k, v in sorted({**LOAD_DEFAULTS, **self.load}.items())}
        d["format"] = FORMAT_VERSION
        d["code"] = code_hash()
        return d


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """`cache_dir`, else $MG_CACHE_DIR, else the user cache dir (platformdirs), never the data folder."""
    if cache_dir:
        return Path(cache_dir)
    env = os.environ.get("MG_CACHE_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("mg", appauthor=False)) / "distance"


def file_sha256(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            h.update(chunk)
    return h.hexdigest()


# The modules whose code decides a database's numbers: a change to any of them invalidates the cache.
_CODE_MODULES = ("motion/bvh.py", "motion/kinematics.py", "motion/dataset.py", "motion/trim.py", "motion/retarget.py",
                 "motion/filtering.py", "physics/body.py", "database/distance.py", "database/tiling.py")
_code_hash_memo: list[str] = []


def code_hash() -> str:
    """sha256 of the source of the modules that compute databases (loader, kinematics, body, kernel)."""
    if not _code_hash_memo:
        h = hashlib.sha256()
        pkg = Path(__file__).resolve().parents[1]  # mgcore/: the modules live in its layer packages
        for name in _CODE_MODULES:
            try:
                h.update(name.encode() + b"\0" + (pkg / name).read_bytes())
            except OSError:
                h.update(name.encode() + b"\0missing")
        _code_hash_memo.append(h.hexdigest())
    return _code_hash_memo[0]


_SUM_CHUNK = 8 << 20


def data_checksum(path: str | os.PathLike) -> str:
    """sha256 over the CRC-32 of each 8 MiB piece of the file, the pieces checked on parallel threads (zlib releases
    the GIL). It detects truncation and accidental corruption (what a cache must catch) at several GB/s, so verifying
    a few hundred MB of dense matrices stays a fraction of a second."""
    import threading
    from concurrent.futures import ThreadPoolExecutor

    size = os.path.getsize(path)
    fd = os.open(path, os.O_RDONLY)
    local = threading.local()  # one reused buffer per thread: fresh memory is slow to fault in

    def piece(offset: int) -> bytes:
        if not hasattr(local, "buf"):
            local.buf = bytearray(_SUM_CHUNK)
        n = min(_SUM_CHUNK, size - offset)
        view = memoryview(local.buf)[:n]
        got = 0
        while got < n:
            r = os.preadv(fd, [view[got:]], offset + got)
            if r <= 0:
                raise OSError(f"{path}: short read")
            got += r
        return zlib.crc32(view).to_bytes(4, "little")

    try:
        with ThreadPoolExecutor(max_workers=max(1, min(4, os.cpu_count() or 1))) as pool:
            digests = list(pool.map(piece, range(0, size, _SUM_CHUNK)))
    finally:
        os.close(fd)
    return hashlib.sha256(b"".join(digests) + str(size).encode()).hexdigest()


def _digest(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:32]


def group_key(group, params: DatabaseParams, file_hashes: dict[str, str] | None = None) -> str:
    """Key of one group's database: its files' bytes (in clip order), how they were cut, and the parameters."""
    file_hashes = {} if file_hashes is None else file_hashes
    hashes = []
    for path in group.clip_files:
        if path not in file_hashes:
            file_hashes[path] = file_sha256(path)
        hashes.append(file_hashes[path])
    window = default_window(group.fps) if params.window is None else int(params.window)
    load = {k: str(v) for k, v in sorted(getattr(group, "load_options", {}).items())}
    # max_memory_bytes is in key_dict: the budget bounds (and may cut) the candidates and decides the tiles
    return _digest({"files": hashes, "clip_ranges": np.asarray(group.clip_ranges).tolist(),
                    "fps": float(group.fps), "scale_to_m": np.asarray(group.scale_to_m, float).tolist(),
                    "n_frames": int(group.n_frames), "window": window, "group_load": load, **params.key_dict()})


# ----------------------------------------------------------------------------------------------------------------
# One group's entry


def _db_arrays(db: GroupDatabase) -> dict[str, np.ndarray]:
    """What an entry stores: clip ranges, the candidates (int32 indices, float32 fields: exact, see the module
    docstring) and the per-frame inputs."""
    arrays = {"clip_ranges": np.asarray(db.clip_ranges, np.int64)}
    for kind, table in db.candidates.items():
        for name, arr in table.arrays().items():
            arrays[f"cand/{kind}/{name}"] = arr.astype(np.int32 if name in ("a", "b") else np.float32)
    if db.frame_inputs is not None:
        fi = db.frame_inputs
        arrays.update({"frames/positions_m": fi.positions_m, "frames/weights": fi.weights,
                       "frames/vectors": fi.vectors})
    return arrays


def save_database(cache_dir: Path, key: str, db: GroupDatabase, extra: dict | None = None) -> Path:
    """Write one group's entry atomically (data file first, then the manifest that commits it)."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    arrays = _db_arrays(db)
    layout = {}
    offset = 0
    for name, arr in arrays.items():
        offset = -(-offset // _ALIGN) * _ALIGN
        layout[name] = {"offset": offset, "dtype": arr.dtype.str, "shape": list(arr.shape)}
        offset += arr.nbytes

    def write(f):
        pos = 0
        for name, arr in arrays.items():
            gap = layout[name]["offset"] - pos
            if gap:
                f.write(b"\0" * gap)
            f.write(memoryview(np.ascontiguousarray(arr)).cast("B"))
            pos = layout[name]["offset"] + arr.nbytes

    data_path = cache_dir / f"db-{key}.bin"
    atomic_write(data_path, write, "wb")  # no fsync: a torn file fails its checksum and is rebuilt
    manifest = {
        "format": FORMAT_VERSION, "key": key, "data": data_path.name, "size": data_path.stat().st_size,
        "checksum": data_checksum(data_path), "arrays": layout, "window": db.window, "n_frames": db.n_frames,
        "mode": "candidates", "weights": db.weights, "caps": db.caps, "group_id": db.group_id,
        "momentum_pairing": db.momentum_pairing,
        "seconds": db.seconds, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), **(extra or {}),
    }
    text = json.dumps(manifest, indent=1, allow_nan=False)
    atomic_write_text(cache_dir / f"db-{key}.json", text)
    return data_path


class CacheError(Exception):
    """A cache entry that cannot be trusted (missing, truncated, corrupt, stale format)."""


def load_database(cache_dir: Path, key: str) -> GroupDatabase:
    """Load and verify one entry; raises CacheError (never returns unverified data)."""
    mpath = cache_dir / f"db-{key}.json"
    try:
        manifest = json.loads(mpath.read_text())
    except FileNotFoundError:
        raise CacheError("missing") from None
    except (OSError, ValueError) as exc:
        raise CacheError(f"unreadable manifest {mpath.name}: {exc}") from None
    try:
        if manifest.get("format") != FORMAT_VERSION or manifest.get("key") != key:
            raise CacheError(f"{mpath.name}: stale format or key")
        dpath = cache_dir / manifest["data"]
        size = dpath.stat().st_size
        if size != manifest["size"]:
            raise CacheError(f"{dpath.name}: size {size} != {manifest['size']} (truncated?)")
        if data_checksum(dpath) != manifest["checksum"]:
            raise CacheError(f"{dpath.name}: checksum mismatch (corrupt)")
        arrays = {}
        for name, spec in manifest["arrays"].items():
            dtype = np.dtype(spec["dtype"])
            shape = tuple(int(s) for s in spec["shape"])
            count = int(np.prod(shape)) if shape else 1
            if spec["offset"] + count * dtype.itemsize > size:
                raise CacheError(f"{dpath.name}: array {name} past the end of the file")
            if count == 0:
                arrays[name] = np.zeros(shape, dtype)
            else:
                arrays[name] = np.memmap(dpath, dtype=dtype, mode="r", offset=spec["offset"], shape=shape)
        n = int(manifest["n_frames"])
        candidates = {}
        for kind in CANDIDATE_KINDS:
            cols = {name: np.array(arrays[f"cand/{kind}/{name}"], np.int64 if name in ("a", "b") else np.float64)
                    for name in ("a", "b", *FIELDS)}
            if len({c.shape for c in cols.values()}) != 1:
                raise CacheError(f"{dpath.name}: candidate columns of unequal length")
            candidates[kind] = CandidateTable(**cols)
        frame_inputs = None
        if "frames/positions_m" in arrays:
            frame_inputs = FrameInputs(np.array(arrays["frames/positions_m"]), np.array(arrays["frames/weights"]),
                                       np.array(arrays["frames/vectors"]))
            if frame_inputs.positions_m.shape[0] != n or frame_inputs.vectors.shape != (4, n, 3):
                raise CacheError(f"{dpath.name}: per-frame inputs of the wrong shape")
        return GroupDatabase(window=int(manifest["window"]), n_frames=n, clip_ranges=np.array(arrays["clip_ranges"]),
                             dense=None, candidates=candidates, weights=manifest["weights"],
                             caps=dict(manifest["caps"]), seconds=float(manifest["seconds"]),
                             group_id=int(manifest["group_id"]), momentum_pairing=manifest["momentum_pairing"],
                             frame_inputs=frame_inputs)
    except CacheError:
        raise
    except (KeyError, TypeError, ValueError, OSError) as exc:
        raise CacheError(f"{mpath.name}: invalid entry ({type(exc).__name__}: {exc})") from None


def _warn(msg: str) -> None:
    print(f"mg cache: {msg}", file=sys.stderr)


# ----------------------------------------------------------------------------------------------------------------
# Cached builds


def _group_info(group, db: GroupDatabase, cached: bool, seconds: float) -> dict:
    return {"id": int(group.id), "frames": int(db.n_frames), "pairs": int(db.n_pairs), "seconds": seconds,
            "cached": cached, "mode": db.mode, "window": db.window,
            "candidates": {k: len(t) for k, t in db.candidates.items()}}


def _summary(groups_info: list[dict], seconds: float, cache_dir: Path) -> dict:
    pairs = sum(g["pairs"] for g in groups_info)
    computed = [g for g in groups_info if not g["cached"]]
    kernel_s = sum(g["seconds"] for g in computed)
    return {"groups": groups_info, "pairs": pairs, "seconds": seconds,
            "pairs_per_s": (sum(g["pairs"] for g in computed) / kernel_s) if computed and kernel_s > 0 else None,
            "cache_path": str(cache_dir), "cached": not computed}


def load_or_build(groups, params: DatabaseParams | None = None, *, cache_dir=None, momenta=None,
                  progress: Callable[[int, int, int], None] | None = None, warn: Callable[[str], None] = _warn,
                  file_hashes: dict[str, str] | None = None,
                  builder: Callable | None = None) -> tuple[list[GroupDatabase], dict]:
    """The databases of `groups` (MotionGroups or a LoadResult), from the cache where a valid entry exists.

    `builder` (default `distance.build_database`, same signature) computes a missing entry: `mg build --scheduler`
    and `--device` pass the Dask or GPU builder, whose results equal the default's, so they share cache entries.

    `momenta` (optional, one mgcore.physics.body.Momentum per group) skips recomputing momentum; otherwise it comes from
    build_body(skeleton, params.mass_kg, params.body_table) and compute_momentum(..., params.momentum_method).
    `progress(group_index, pairs_done, pairs_total)` during builds. Returns (databases, info) where info is what
    `mg build --json` prints (`groups`, `pairs`, `seconds`, `pairs_per_s`, `cache_path`, `cached`).
    """
    t0 = time.perf_counter()
    params = params or DatabaseParams()
    groups = list(getattr(groups, "groups", groups))
    root = cache_root(cache_dir)
    file_hashes = {} if file_hashes is None else file_hashes
    dbs, infos, keys = [], [], []
    for gi, group in enumerate(groups):
        t1 = time.perf_counter()
        key = group_key(group, params, file_hashes)
        keys.append(key)
        try:
            db = load_database(root, key)
            dbs.append(db)
            infos.append(_group_info(group, db, True, time.perf_counter() - t1))
            continue
        except CacheError as exc:
            if str(exc) != "missing":
                warn(f"{exc}; rebuilding")
        from mgcore.physics.body import build_body, compute_momentum

        body = build_body(group.skeleton, mass_kg=params.mass_kg, table=params.body_table)
        mom = momenta[gi] if momenta is not None else compute_momentum(group, body, method=params.momentum_method)
        cb = None if progress is None else (lambda done, total, gi=gi: progress(gi, done, total))
        db = (builder or build_database)(group, mom, window=params.window, weights=params.weights, body=body,
                                         max_memory_bytes=params.max_memory_bytes, progress=cb, caps=params.caps,
                                         momentum_pairing=params.momentum_pairing)
        db.seconds = time.perf_counter() - t1
        try:
            save_database(root, key, db, extra={"params": params.key_dict(), "clip_files": list(group.clip_files)})
        except OSError as exc:
            warn(f"cannot write the cache in {root}: {exc}")
        dbs.append(db)
        infos.append(_group_info(group, db, False, db.seconds))
    return dbs, {**_summary(infos, time.perf_counter() - t0, root), "keys": keys}


def folder_key(path, params: DatabaseParams, file_hashes: dict[str, str] | None = None) -> str:
    """Key of a folder: every BVH file's bytes (what load_motions would read) and the parameters."""
    file_hashes = {} if file_hashes is None else file_hashes
    entries = []
    for p in find_bvh_files(path):
        s = str(Path(p).resolve())
        if s not in file_hashes:
            file_hashes[s] = file_sha256(p)
        entries.append([s, file_hashes[s]])
    return _digest({"files": entries, **params.key_dict()})


def build_folder(path, params: DatabaseParams | None = None, *, cache_dir=None,
                 progress: Callable[[int, int, int], None] | None = None, warn: Callable[[str], None] = _warn,
                 load: Callable | None = None, builder: Callable | None = None) -> tuple[list[GroupDatabase], dict]:
    """`mg build`: the databases of every group in the BVH folder `path` (`builder` as in load_or_build).

    An unchanged folder with valid entries loads without parsing BVH. Otherwise the folder is loaded (`load()` if
    given, else load_motions(path, params.fps, params.scale)) and `load_or_build` rebuilds only the groups whose
    key changed. Returns (databases, info).
    """
    t0 = time.perf_counter()
    params = params or DatabaseParams()
    root = cache_root(cache_dir)
    hashes: dict[str, str] = {}
    fkey = folder_key(path, params, hashes)
    fpath = root / f"folder-{fkey}.json"
    try:
        entry = json.loads(fpath.read_text())
        dbs = [load_database(root, k) for k in entry["keys"]]
        infos = [{**g, "cached": True, "seconds": 0.0} for g in entry["groups"]]
        return dbs, {**_summary(infos, time.perf_counter() - t0, root), "keys": entry["keys"]}
    except FileNotFoundError:
        pass
    except CacheError as exc:
        if str(exc) != "missing":
            warn(f"{exc}; rebuilding")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        warn(f"unreadable folder manifest {fpath.name} ({exc}); rebuilding")
    if load is None:
        from mgcore.motion.dataset import load_motions

        result = load_motions(path, fps=params.fps, scale=params.scale, **params.load)
    else:
        result = load()
    dbs, info = load_or_build(result, params, cache_dir=root, progress=progress, warn=warn, file_hashes=hashes,
                               builder=builder)
    info["seconds"] = time.perf_counter() - t0
    try:
        text = json.dumps({"format": FORMAT_VERSION, "keys": info["keys"], "groups": info["groups"]},
                          allow_nan=False)
        atomic_write_text(fpath, text)
    except OSError as exc:
        warn(f"cannot write the cache in {root}: {exc}")
    return dbs, info
