"""Load everything a walk session needs: clips, body, momenta and the distance database, with progress reports.

All motion math lives in mgcore; this module only chains its stages and reports progress as (fraction, message).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from app.scene import CharacterModel

Progress = Callable[[float, str], None]


class LoadFailure(Exception):
    """The data could not be loaded: one line for the UI and the terminal."""



@dataclass
class SessionOptions:
    """What a walk session is made from: the data, the body, the database and the graph (shared by the viewer's and
    the recorder's options, which add how the session is shown)."""

    folder: Path
    seed: int = 0
    mode: str = "hybrid"
    pc: float | None = None
    lin: float | None = None
    ang: float | None = None
    scale: float | None = None
    group: int | None = None
    body: str = "male"
    mass: float = 75.0
    use_cache: bool = True
    window: int | None = None
    weights: str = "uniform"
    cache_dir: Path | None = None
    min_transition_s: float = 1.0   # the walker's minimum time between transitions
    cleanup: bool = True            # the walker's footskate cleanup
    method: str = "graph"           # "graph" (the walker) or "matching" (mgcore.synthesis.matching)
    momentum_weight: float = 0.0    # matching: weight of the momentum features
    trim: str = "auto"              # mgcore.motion.dataset.load_motions' trim, root_offset and group_by
    root_offset: str = "replace"
    group_by: str = "names"

    def load_options(self) -> dict:
        return {"trim": self.trim, "root_offset": self.root_offset, "group_by": self.group_by}

@dataclass
class LoadedData:
    folder: Path
    result: object       # mgcore.motion.dataset.LoadResult
    group: object        # mgcore.motion.dataset.MotionGroup
    body: object         # mgcore.physics.body.Body
    momentum: object     # mgcore.physics.body.Momentum
    db: object           # mgcore.database.distance.GroupDatabase
    model: CharacterModel
    cache_hit: bool = False


def _no_progress(fraction: float, message: str) -> None:
    pass


def load_data(folder: Path, *, fps: float = 30.0, scale: float | None = None, group_id: int | None = None,
              body_table: str = "male", mass_kg: float = 75.0, window: int | None = None, weights: str = "uniform",
              cache_dir: Path | None = None, use_cache: bool = True, progress: Progress = _no_progress,
              build_in_child: bool = False, load_options: dict | None = None) -> LoadedData:
    """Clips of `folder` at `fps`, the chosen skeleton group (default: most frames), its body, momenta and
    distance database (`window`, `weights` as in `mg build`), through the cache unless `use_cache` is False.
    `build_in_child`: build a missing database in a child process (the viewer: its window stays responsive).
    `load_options`: load_motions' trim / root_offset / group_by (the child loads the same groups)."""
    from mgcore.motion.bvh import BVHError
    from mgcore.motion.dataset import load_motions
    from mgcore.physics.body import build_body, compute_momentum

    folder = Path(folder)
    if not folder.exists():
        raise LoadFailure(f"{folder}: no such file or folder")
    progress(0.0, f"reading {folder}")
    try:
        result = load_motions(folder, fps=fps, scale=scale, **(load_options or {}))
    except (BVHError, ValueError, OSError) as exc:
        raise LoadFailure(str(exc)) from None
    if not result.groups:
        bad = f" ({len(result.errors)} unreadable: {result.errors[0]})" if result.errors else ""
        raise LoadFailure(f"{folder}: no loadable BVH clip{bad}")
    try:
        group = result.select_group(group_id)
    except ValueError as exc:
        raise LoadFailure(str(exc)) from None
    progress(0.05, "body model and momenta")
    body = build_body(group.skeleton, mass_kg=mass_kg, table=body_table)
    momentum = compute_momentum(group, body)
    params = {"fps": fps, "scale": scale, "body_table": body_table, "mass_kg": mass_kg, "window": window,
              "weights": weights}
    db, hit = _database(folder, group, body, momentum, params, cache_dir, use_cache, progress, build_in_child,
                        load_options or {})
    progress(1.0, "ready")
    return LoadedData(folder, result, group, body, momentum, db, CharacterModel.from_body(group.skeleton, body), hit)


def _database(folder: Path, group, body, momentum, params: dict, cache_dir, use_cache: bool, progress: Progress,
              build_in_child: bool, load_options: dict):
    """The group's distance database: from mgcore.database.cache (built and stored on a miss), or in memory without
    it."""
    def on_pairs(done: int, total: int) -> None:
        progress(0.1 + 0.9 * done / max(total, 1), f"building the distance database: {done:,}/{total:,} pairs")

    if not use_cache:
        from mgcore.database.distance import build_database

        progress(0.1, "building the distance database")
        return build_database(group, momentum, window=params["window"], weights=params["weights"], body=body,
                              progress=on_pairs), False
    from mgcore.database.cache import CacheError, DatabaseParams, cache_root, group_key, load_database, load_or_build

    db_params = DatabaseParams(**params)
    progress(0.1, "distance database: checking the cache")
    root, key = cache_root(cache_dir), group_key(group, db_params)
    try:
        return load_database(root, key), True
    except CacheError:
        pass
    if build_in_child:
        # The kernel holds the GIL for a block at a time; in a child process it cannot stall the window.
        _build_in_child(folder, group, db_params, cache_dir, on_pairs, load_options)
        try:
            return load_database(root, key), False
        except CacheError:
            pass   # the cache folder is not writable: build here after all
    warnings: list[str] = []
    dbs, _ = load_or_build([group], db_params, cache_dir=cache_dir, momenta=[momentum],
                           progress=lambda _gi, done, total: on_pairs(done, total), warn=warnings.append)
    return dbs[0], False


def _build_in_child(folder: Path, group, db_params, cache_dir, on_pairs, load_options: dict) -> None:
    """Run load_or_build for `group` in a spawned process that loads `folder` the same way (same group id),
    forwarding its progress; the child stores the database in the cache, where the caller then finds it."""
    import multiprocessing as mp
    import queue

    ctx = mp.get_context("spawn")   # never fork a process that holds a GL context and threads
    messages = ctx.Queue()
    child = ctx.Process(target=_child_main, name="mg-db-build", daemon=True,
                        args=(str(folder), int(group.id), db_params, cache_dir, messages, load_options))
    child.start()
    while child.is_alive() or not messages.empty():
        try:
            done, total = messages.get(timeout=0.05)
            on_pairs(done, total)
        except queue.Empty:
            continue
    child.join()


def _child_main(folder: str, group_id: int, db_params, cache_dir, messages, load_options: dict) -> None:
    from mgcore.database.cache import load_or_build
    from mgcore.motion.dataset import load_motions

    loaded = load_motions(folder, fps=db_params.fps, scale=db_params.scale, **load_options)
    groups = [g for g in loaded.groups if g.id == group_id]
    if groups:
        load_or_build(groups, db_params, cache_dir=cache_dir,
                      progress=lambda _gi, done, total: messages.put((done, total)), warn=lambda _msg: None)
