"""The synthesis layer: what makes motion from a database — the motion graph (`graph`: thresholds, transitions,
strongly connected pruning), the walker that plays it (`walk`) and the controllers that choose where it goes
(`control`: path, goal, steer).

May import: mgcore.base, mgcore.motion, mgcore.physics, mgcore.database.
"""
