"""mg core: a pure numpy motion-graph library in layers (no GL imports; docs/architecture.md).

    base ─ motion ─ physics ─ database ─ synthesis ─ pipeline ─ study      (each layer imports only those before it)

The public API for scripts and notebooks is a handful of top-level names (docs/api.md), imported on first use so
`import mgcore` stays light (no numba, no scipy, no GL until a name is touched). The pipeline is the one way
through the stages, each computed once:

    import mgcore
    pipe = mgcore.open("clips/", fps=30)                     # mgcore.Options, checked as a whole
    group = pipe.group()                                     # the skeleton group with the most frames
    graph = pipe.graph(group, "hybrid", pc=0.015, lin=50, ang=7.5)   # body, momenta, cached database on the way
    frames = pipe.walker(graph, seed=0).take_seconds(10)
    mgcore.write_bvh("walk.bvh", group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)
    mgcore.measure_walk(frames, group, pipe.body(group), graph.window)   # foot skate, jumps at transitions

The stages stay callable one by one (load_motions, build_body, compute_momentum, build_database, build_graph,
Walker) for work the pipeline does not cover.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# name → module that defines it
_API = {
    "open": "mgcore.pipeline",
    "Options": "mgcore.pipeline",
    "Pipeline": "mgcore.pipeline",
    "load_motions": "mgcore.motion.dataset",
    "build_body": "mgcore.physics.body",
    "compute_momentum": "mgcore.physics.body",
    "build_database": "mgcore.database.distance",
    "load_or_build": "mgcore.database.cache",
    "build_graph": "mgcore.synthesis.graph",
    "Walker": "mgcore.synthesis.walk",
    "write_bvh": "mgcore.motion.bvh",
    "read_bvh": "mgcore.motion.bvh",
    "measure_walk": "mgcore.physics.quality",
    "default_data_dir": "mgcore.base.resources",
}

__all__ = ["__version__", *(name for name in _API if name != "open")]  # `import *` keeps builtins.open


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'mgcore' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
