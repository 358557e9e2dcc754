"""The database layer: the all-pairs windowed distance kernel and its candidate tables (`distance`), the one tiling
plan every backend consumes (`tiling`), the kernel compiled ahead of time (`aot`), the on-disk cache (`cache`),
the Dask and torch backends (`distributed`, `gpu`) and the SQLite export (`sqlite_export`).

May import: mgcore.base, mgcore.motion, mgcore.physics.
"""
