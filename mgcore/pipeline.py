"""One pipeline from a folder of BVH clips to motion: load → body → momenta → cached database → graph → walker.

Every front end holds a `Pipeline` — the `mg` commands, the viewer's loader (with its progress and child-process
build), the recorder, the sweep and notebooks — and none of them chains the stages itself. `Options` is everything
that shapes the data, checked as a whole where it enters (`open`), so no stage checks an option again. Each stage
is computed once per skeleton group, on first use, and kept:

    pipe = mgcore.open("clips/", fps=30)               # ValidationError (one line) for a bad option or path
    group = pipe.group()                                # the group with the most frames (or pipe.group(id))
    graph = pipe.graph(group, "hybrid", pc=0.015, lin=50, ang=7.5)
    frames = pipe.walker(graph, seed=0).take_seconds(10)

Loading is lazy: `open` checks the options and the path; the clips are read when a stage first needs them, so
`mg build` of an unchanged folder loads its databases from the cache without parsing a BVH file.
"""

from __future__ import annotations

import dataclasses
import os
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from mgcore.base import validate
from mgcore.base.validate import ValidationError

PairsProgress = Callable[[int, int], None]   # (pairs done, pairs total) of a database build
GRAPHS_KEPT = 16   # graphs kept per pipeline, newest used first (a viewer's slider asks for many)
FEATURES_KEPT = 3  # matching feature databases kept per pipeline (one per momentum weight)


def _kept(kept: OrderedDict, key, make: Callable, limit: int):
    """`kept[key]`, made by `make()` on a miss; only the `limit` most recently used entries stay."""
    value = kept.get(key)
    if value is None:
        value = kept[key] = make()
        while len(kept) > limit:
            kept.popitem(last=False)
    kept.move_to_end(key)
    return value


@dataclass(frozen=True)
class Options:
    """What shapes a pipeline's data. Units: fps in frames/s, scale in metres per file unit, mass in kg, memory in
    bytes. `checked()` validates them as a whole (the one place options are checked)."""

    fps: float = 30.0                 # working rate (0: the clips' native rate, when they agree)
    scale: float | None = None        # None: detected from the rest pose
    trim: str = "auto"                # mgcore.motion.dataset.load_motions: trim, root_offset, group_by
    root_offset: str = "replace"
    group_by: str = "names"
    filter_hz: float | str = 6.0      # low-pass of what is differentiated (mgcore.motion.filtering): Hz, "auto", 0 off
    body_table: str = "male"          # Plagenhoef 1983 table: male, female, average
    mass_kg: float = 75.0
    window: int | None = None         # database window k in frames (None: nearest 1/3 s)
    weights: str = "uniform"          # point-cloud joint weights: uniform or mass
    momentum_pairing: str = "corresponding"
    max_memory_bytes: float = 2e9     # the database build's budget
    cache_dir: str | os.PathLike | None = None   # None: $MG_CACHE_DIR, else the user cache dir
    use_cache: bool = True

    CHOICES = {"trim": ("auto", "none"), "root_offset": ("replace", "add"), "group_by": ("names", "skeleton"),
               "body_table": ("male", "female", "average"), "weights": ("uniform", "mass"),
               "momentum_pairing": ("corresponding", "endpoints")}
    OPTION_NAMES = {"fps": "--fps", "scale": "--scale", "mass_kg": "--mass", "window": "--window",
                    "max_memory_bytes": "--max-memory", "body_table": "--body", "root_offset": "--root-offset",
                    "group_by": "--group-by", "momentum_pairing": "--momentum-pairing", "trim": "--trim",
                    "weights": "--weights", "cache_dir": "--cache", "filter_hz": "--filter-hz"}

    def checked(self) -> Options:
        """These options with every value validated and normalised (ValidationError naming the option)."""
        from mgcore.database.tiling import check_window
        from mgcore.motion.filtering import check_filter_hz

        for name, allowed in self.CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                raise ValidationError(f"{self.OPTION_NAMES[name]} {value!r}: choose one of {', '.join(allowed)}")
        return dataclasses.replace(
            self, fps=validate.check_fps(self.fps), scale=validate.check_scale_value(self.scale),
            mass_kg=validate.check_mass(self.mass_kg), window=check_window(self.window),
            max_memory_bytes=validate.check_budget(self.max_memory_bytes, "--max-memory"),
            use_cache=bool(self.use_cache), filter_hz=_checked_filter(self.filter_hz, check_filter_hz))

    def load_kwargs(self) -> dict:
        """The keywords of mgcore.motion.dataset.load_motions besides path, fps and scale."""
        return {"trim": self.trim, "root_offset": self.root_offset, "group_by": self.group_by,
                "filter_hz": self.filter_hz}

    def database_params(self):
        """The mgcore.database.cache.DatabaseParams of these options (everything that goes into the cache key)."""
        from mgcore.database.cache import DatabaseParams

        return DatabaseParams(fps=self.fps, scale=self.scale, window=self.window, weights=self.weights,
                              body_table=self.body_table, mass_kg=self.mass_kg,
                              max_memory_bytes=self.max_memory_bytes, momentum_pairing=self.momentum_pairing,
                              load=self.load_kwargs())


def _checked_filter(value, check):
    """--filter-hz checked by `check` (mgcore.motion.filtering.check_filter_hz), as a ValidationError."""
    try:
        return check(value)
    except ValueError as exc:
        raise ValidationError(str(exc)) from None


def open(path: str | os.PathLike | None = None, options: Options | None = None, **overrides) -> Pipeline:  # noqa: A001
    """The pipeline of the BVH file or folder `path` (None: the built-in data set) with `options` (default
    `Options()`), any field overridden by keyword: `open("clips/", fps=0, mass_kg=80)`. Checks the options and the
    path now; reads the clips when a stage first needs them."""
    from mgcore.base.resources import default_data_dir

    try:
        opts = dataclasses.replace(options or Options(), **overrides)
    except TypeError as exc:
        raise TypeError(f"mgcore.open: {exc}") from None
    opts = opts.checked()
    p = Path(path) if path is not None else default_data_dir()
    if not p.exists():
        if path is None:
            raise ValidationError(f"the built-in data set is missing at {p}; run `mg synth {p}` or give a folder")
        raise ValidationError(f"{p}: no such file or folder")
    if not (p.is_dir() or p.is_file()):
        raise ValidationError(f"{p}: not a BVH file or folder")
    return Pipeline(p, opts)


class Pipeline:
    """The stages of one data set, each computed once per group on first use (see the module docstring).

    `result` is the mgcore.motion.dataset.LoadResult (groups, errors, warnings); `body(group)`,
    `momentum(group)`, `database(group)` and `graph(group, mode, ...)` are kept per group id."""

    def __init__(self, path: Path, options: Options):
        self.path, self.options = Path(path), options
        self._result = None
        self._bodies: dict[int, object] = {}
        self._momenta: dict[int, object] = {}
        self._databases: dict[int, object] = {}
        self._graphs: OrderedDict[tuple, object] = OrderedDict()
        self._features: OrderedDict[tuple, object] = OrderedDict()
        self.cache_hits: dict[int, bool] = {}   # group id → its database came from the cache

    # -- motion -------------------------------------------------------------------------------------------------
    @property
    def loaded(self) -> bool:
        return self._result is not None

    @property
    def result(self):
        """The loaded clips (mgcore.motion.dataset.LoadResult), read on first access. A file that cannot be read
        is in `result.errors`; an error that stops the whole load is a ValidationError naming it."""
        if self._result is None:
            from mgcore.motion.bvh import BVHError
            from mgcore.motion.dataset import load_motions

            o = self.options
            try:
                self._result = load_motions(self.path, fps=o.fps, scale=o.scale, **o.load_kwargs())
            except (BVHError, ValueError) as exc:
                raise ValidationError(str(exc)) from None
            except OSError as exc:
                raise ValidationError(f"{exc.filename or self.path}: {exc.strerror or exc}") from None
        return self._result

    @property
    def groups(self) -> list:
        return self.result.groups

    def group(self, group_id: int | None = None):
        """Skeleton group `group_id`, or the one with the most frames. No loadable clip, or an unknown id, is a
        ValidationError (listing the groups there are)."""
        result = self.result
        if not result.groups:
            bad = f" ({len(result.errors)} bad files: {result.errors[0]})" if result.errors else ""
            raise ValidationError(f"{self.path}: no loadable BVH clip{bad}")
        return validate.check_group(result, group_id)

    # -- physics ------------------------------------------------------------------------------------------------
    def body(self, group):
        """The physics body of `group`'s skeleton (mgcore.physics.body.Body)."""
        gid = int(group.id)
        if gid not in self._bodies:
            from mgcore.physics.body import build_body

            self._bodies[gid] = build_body(group.skeleton, mass_kg=self.options.mass_kg,
                                           table=self.options.body_table)
        return self._bodies[gid]

    def momentum(self, group):
        """`group`'s per-frame momenta, forces and torques (mgcore.physics.body.Momentum)."""
        gid = int(group.id)
        if gid not in self._momenta:
            from mgcore.physics.body import compute_momentum

            self._momenta[gid] = compute_momentum(group, self.body(group))
        return self._momenta[gid]

    # -- database -----------------------------------------------------------------------------------------------
    def check_window(self, groups=None) -> None:
        """The window against the clips it must fit (the one check that needs the data)."""
        if self.options.window is not None:
            from mgcore.database.tiling import check_window

            groups = self.groups if groups is None else groups
            check_window(self.options.window, clip_frames=[int(b - a) for g in groups for a, b in g.clip_ranges])

    def database(self, group, *, progress: PairsProgress | None = None, warn: Callable[[str], None] | None = None,
                 builder: Callable | None = None, in_child: bool = False):
        """`group`'s distance database (mgcore.database.distance.GroupDatabase): from the cache when a valid entry
        exists, else built (and stored). `progress(done, total)` in pairs; `warn(msg)` for cache problems (the
        work goes on in memory); `builder` as in mgcore.database.cache.load_or_build (Dask, GPU); `in_child`
        builds a missing entry in a spawned process (the viewer's window stays responsive: the kernel holds the GIL
        a block at a time), which this process then loads from the cache."""
        gid = int(group.id)
        if gid in self._databases:
            return self._databases[gid]
        self.check_window([group])
        o = self.options
        if not o.use_cache:
            from mgcore.database.distance import build_database

            db, hit = build_database(group, self.momentum(group), window=o.window, weights=o.weights,
                                     body=self.body(group), momentum_pairing=o.momentum_pairing,
                                     progress=progress), False
        else:
            db, hit = self._cached_database(group, progress, warn, builder, in_child)
        self._databases[gid], self.cache_hits[gid] = db, hit
        return db

    def _cached_database(self, group, progress, warn, builder, in_child):
        from mgcore.database.cache import CacheError, cache_root, group_key, load_database, load_or_build

        params = self.options.database_params()
        root, key = cache_root(self.options.cache_dir), group_key(group, params)
        try:
            return load_database(root, key), True
        except CacheError:
            pass
        if in_child:
            _build_in_child(self.path, self.options, int(group.id), progress)
            try:
                return load_database(root, key), False
            except CacheError:
                pass   # the cache folder is not writable: build here after all
        on_pairs = None if progress is None else (lambda _gi, done, total: progress(done, total))
        try:
            dbs, _ = load_or_build([group], params, cache_dir=self.options.cache_dir, momenta=[self.momentum(group)],
                                   progress=on_pairs, warn=warn or (lambda _msg: None), builder=builder)
        except ValueError as exc:
            raise ValidationError(str(exc)) from None
        return dbs[0], False

    def databases(self, group_id: int | None = None, *,
                  progress: Callable[[int, int, int], None] | None = None, warn: Callable[[str], None] | None = None,
                  builder: Callable | None = None, loaded: Callable[[], None] | None = None) -> tuple[list, dict]:
        """`mg build`: the databases of every group (or of group `group_id` alone when given), with the build
        info `mg build --json` prints. An unchanged folder whose entries are valid loads without parsing BVH;
        otherwise `loaded()` is called once the clips are read (a front end reports their warnings there).
        `progress(group_index, pairs_done, pairs_total)`."""
        from mgcore.database.cache import build_folder, load_or_build

        params = self.options.database_params()
        kwargs = {"cache_dir": self.options.cache_dir, "progress": progress, "builder": builder,
                  "warn": warn or (lambda _msg: None)}

        def load():
            result = self.result
            if loaded is not None:
                loaded()
            self.check_window()
            return result

        try:
            if group_id is not None:
                groups = [self.group(group_id)]
                self.check_window(groups)
                dbs, info = load_or_build(groups, params, **kwargs)
            else:
                dbs, info = build_folder(self.path, params, load=load, **kwargs)
        except ValueError as exc:
            raise ValidationError(str(exc)) from None
        return dbs, info

    # -- synthesis ----------------------------------------------------------------------------------------------
    def graph(self, group, mode: str = "hybrid", pc: float | None = None, lin: float | None = None,
              ang: float | None = None, grf: float | None = None, torque: float | None = None, **db_kwargs):
        """The SCC-pruned motion graph of `group` for `mode` and thresholds (None: mgcore.synthesis.graph's
        defaults), kept per (group, mode, thresholds) for the last GRAPHS_KEPT asked for (safe to call from one
        background thread while the others only read). `db_kwargs` go to `database` on its first build."""
        from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC, build_graph, check_thresholds

        pc = DEFAULT_PC if pc is None else pc
        lin = DEFAULT_LIN if lin is None else lin
        ang = DEFAULT_ANG if ang is None else ang
        extra = {k: v for k, v in (("grf", grf), ("torque", torque)) if v is not None}
        validate.check_thresholds(mode, pc=pc, lin=lin, ang=ang, **extra)
        try:
            check_thresholds(mode, pc, lin, ang, grf, torque)
        except ValueError as exc:
            raise ValidationError(str(exc)) from None

        def make():
            db = self.database(group, **db_kwargs)
            try:
                return build_graph(db, group, mode, pc, lin, ang, grf, torque)
            except ValueError as exc:
                raise ValidationError(str(exc)) from None

        return _kept(self._graphs, (int(group.id), mode, pc, lin, ang, grf, torque), make, GRAPHS_KEPT)

    def features(self, group, weights):
        """The motion-matching feature database of `group` for `weights` (mgcore.synthesis.features.FeatureWeights),
        kept for the last FEATURES_KEPT weights asked for (a viewer's momentum-weight slider asks for many)."""
        from mgcore.synthesis.features import build_features

        return _kept(self._features, (int(group.id), weights),
                     lambda: build_features(group, self.momentum(group), weights), FEATURES_KEPT)

    def walker(self, graph, seed: int = 0, **walker_kwargs):
        """A mgcore.synthesis.walk.Walker on `graph` (`walker_kwargs`: policy, min_transition_s, cleanup, ...)."""
        from mgcore.synthesis.walk import Walker

        return Walker(graph, seed=validate.check_seed(seed), **walker_kwargs)


# ----------------------------------------------------------------------------------------------------------------
# A database built in a spawned child process (the viewer)

def _build_in_child(path: Path, options: Options, group_id: int, progress: PairsProgress | None) -> None:
    """Build group `group_id`'s database in a spawned process that opens `path` with the same options, forwarding
    its progress; the child stores the database in the cache, where the caller then finds it."""
    import multiprocessing as mp
    import queue

    ctx = mp.get_context("spawn")   # never fork a process that holds a GL context and threads
    messages = ctx.Queue()
    child = ctx.Process(target=_child_main, name="mg-db-build", daemon=True,
                        args=(str(path), options, group_id, messages))
    child.start()
    while child.is_alive() or not messages.empty():
        try:
            done, total = messages.get(timeout=0.05)
        except queue.Empty:
            continue
        if progress is not None:
            progress(done, total)
    child.join()


def _child_main(path: str, options: Options, group_id: int, messages) -> None:
    pipe = Pipeline(Path(path), options)
    groups = [g for g in pipe.groups if int(g.id) == group_id]
    if groups:
        pipe.database(groups[0], progress=lambda done, total: messages.put((done, total)))
