"""Load everything a walk session needs (clips, body, momenta, the distance database) with progress reports.

The stages are mgcore.pipeline's; this module only asks for them in order and reports progress as (fraction,
message).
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
    momentum_weight: float = 0.25   # matching: weight of the momentum features (mgcore.synthesis.matching default)
    trim: str = "auto"              # mgcore.motion.dataset.load_motions' trim, root_offset and group_by
    root_offset: str = "replace"
    group_by: str = "names"
    filter_hz: float | str = 6.0    # load_motions' low-pass of what the physics differentiates (0 = off)

    def pipeline_options(self, fps: float):
        """The mgcore.pipeline.Options of this session at working rate `fps` (frames/s)."""
        from mgcore.pipeline import Options

        return Options(fps=fps, scale=self.scale, trim=self.trim, root_offset=self.root_offset,
                       group_by=self.group_by, body_table=self.body, mass_kg=self.mass, window=self.window,
                       weights=self.weights, cache_dir=self.cache_dir, use_cache=self.use_cache,
                       filter_hz=self.filter_hz)


@dataclass
class LoadedData:
    """What a session is made from: the pipeline and the stages of its chosen group."""

    pipeline: object     # mgcore.pipeline.Pipeline (graphs for new thresholds come from it)
    group: object        # mgcore.motion.dataset.MotionGroup
    body: object         # mgcore.physics.body.Body
    momentum: object     # mgcore.physics.body.Momentum
    db: object           # mgcore.database.distance.GroupDatabase
    model: CharacterModel
    cache_hit: bool = False

    @property
    def folder(self) -> Path:
        return self.pipeline.path

    @property
    def result(self):   # mgcore.motion.dataset.LoadResult
        return self.pipeline.result

    def graph(self, mode: str, pc: float, lin: float, ang: float):
        return self.pipeline.graph(self.group, mode, pc, lin, ang)


def _no_progress(fraction: float, message: str) -> None:
    pass


def load_data(folder: Path, options=None, *, group_id: int | None = None, progress: Progress = _no_progress,
              build_in_child: bool = False) -> LoadedData:
    """The session's data through mgcore.pipeline: the clips of `folder` with `options` (mgcore.pipeline.Options;
    default: its defaults), the chosen skeleton group (default: most frames), its body, momenta and distance
    database, with progress as (fraction, message). `build_in_child`: build a missing database in a child process
    (the viewer: its window stays responsive)."""
    from mgcore import pipeline
    from mgcore.base.validate import ValidationError

    try:
        pipe = pipeline.open(folder, options)
        progress(0.0, f"reading {pipe.path}")
        group = pipe.group(group_id)
        progress(0.05, "body model and momenta")
        body, momentum = pipe.body(group), pipe.momentum(group)
        progress(0.1, "distance database: checking the cache" if pipe.options.use_cache
                 else "building the distance database")

        def on_pairs(done: int, total: int) -> None:
            progress(0.1 + 0.9 * done / max(total, 1), f"building the distance database: {done:,}/{total:,} pairs")

        db = pipe.database(group, progress=on_pairs, in_child=build_in_child)
    except ValidationError as exc:
        raise LoadFailure(str(exc)) from None
    progress(1.0, "ready")
    return LoadedData(pipe, group, body, momentum, db, CharacterModel.from_body(group.skeleton, body),
                      pipe.cache_hits.get(int(group.id), False))
