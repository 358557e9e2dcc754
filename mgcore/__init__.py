"""mg core: pure numpy motion-graph library (no GL imports).

Data flow: bvh → kinematics → dataset → body → distance → graph → walk (see docs/architecture.md).

The public API for scripts and notebooks is a handful of top-level names (docs/api.md), imported on first use so
`import mgcore` stays light (no numba, no scipy, no GL until a name is touched):

    import mgcore
    result = mgcore.load_motions("clips/", fps=30)          # LoadResult: .groups (MotionGroup), .errors
    group = result.select_group()                            # the group with the most frames
    body = mgcore.build_body(group.skeleton, mass_kg=75)
    db = mgcore.build_database(group, mgcore.compute_momentum(group, body))   # or mgcore.load_or_build([group])
    graph = mgcore.build_graph(db, group, "hybrid", pc=0.015, lin=50, ang=7.5)
    frames = mgcore.Walker(graph, seed=0).take_seconds(10)
    mgcore.write_bvh("walk.bvh", group.skeleton, frames.root_pos_m, frames.local_quat, group.dt_s)
    mgcore.measure_walk(frames, group, body, graph.window)  # foot skate, jumps at transitions
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

# name → module that defines it
_API = {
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

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'mgcore' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later lookups skip __getattr__
    return value


def __dir__():
    return sorted(set(globals()) | set(_API))
