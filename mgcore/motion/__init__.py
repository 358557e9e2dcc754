"""The motion layer: BVH read and write (`bvh`), rotations and forward kinematics (`kinematics`), trimming converter
artefacts (`trim`), the low-pass of what the physics differentiates (`filtering`), jittered copies of clips
(`jitter`), mixed subjects (`retarget`), a folder loaded into skeleton groups (`dataset`: `MotionGroup`,
struct of arrays over one frame axis) and the synthetic gait that makes the built-in clips (`synth`).

Conventions (owned by `kinematics`): y up, metres, seconds, quaternions scalar-last (x, y, z, w).
May import: mgcore.base.
"""
