"""One skeleton per group: clips with the same joints and tree but other bone lengths (another subject) are
retargeted onto the group skeleton.

Two CMU subjects with the same names and tree still differ in bone lengths by up to ~15 % (METHOD.md §5). A group
keeps one skeleton so that every frame of its database, walks, blends, viewer and exports has the same bones.
Retargeting keeps each clip's local rotations and scales its root translation by the ratio of leg lengths
(group / clip; a leg is the rest pose's root height above its lowest joint): stride length and hip height scale
with the leg, so the feet keep their plants.

Offsets are `[J, 3]` in metres, in the group's joint order; the root's own offset is ignored (the root position is
absolute).
"""

from __future__ import annotations

import numpy as np

from mgcore.motion.kinematics import rest_pose_positions

# Two clips share a bone-length set when every bone agrees within 1 % or 1 mm (CMU subjects differ by ≥ 5 %).
SAME_BONE_REL = 0.01
SAME_BONE_ABS_M = 1e-3


def bone_lengths_m(offsets_m: np.ndarray) -> np.ndarray:
    """`[..., J]` length of the bone ending at each joint; 0 at the root."""
    lengths = np.linalg.norm(np.asarray(offsets_m, dtype=np.float64), axis=-1)
    lengths[..., 0] = 0.0
    return lengths


def leg_length_m(parents: np.ndarray, offsets_m: np.ndarray) -> float:
    """Height of the root above the lowest joint of the rest pose (y up): the leg that carries the root, as the
    standing hip height does. Falls back to the rest pose's largest extent when no joint is below the root."""
    offsets = np.array(offsets_m, dtype=np.float64, copy=True)
    offsets[0] = 0.0
    rest = rest_pose_positions(parents, offsets)
    drop = -float(rest[:, 1].min())
    if drop <= 0.0:
        return float(np.max(rest.max(axis=0) - rest.min(axis=0)))
    return drop


def bone_length_sets(offsets_m: np.ndarray) -> np.ndarray:
    """`[C]` int: the bone-length set of each clip's offsets `[C, J, 3]`, numbered in order of first appearance.
    A clip joins the first set whose first member has every bone within SAME_BONE_REL / SAME_BONE_ABS_M."""
    lengths = bone_lengths_m(offsets_m)  # [C, J]
    labels = np.full(len(lengths), -1, dtype=np.int64)
    reps: list[int] = []
    for c in range(len(lengths)):  # loop over clips (tens), vectorised over bones
        for s, r in enumerate(reps):
            diff = np.abs(lengths[c] - lengths[r])
            if np.all((diff <= SAME_BONE_ABS_M) | (diff <= SAME_BONE_REL * lengths[r])):
                labels[c] = s
                break
        else:
            labels[c] = len(reps)
            reps.append(c)
    return labels


def max_bone_length_diff(offsets_m: np.ndarray, reference_m: np.ndarray) -> float:
    """Largest |length − reference| / reference over clips `[C, J, 3]` and bones longer than 1 cm (a fraction)."""
    lengths = bone_lengths_m(offsets_m)
    ref = bone_lengths_m(reference_m)
    bones = ref > 0.01
    if not bones.any() or len(lengths) == 0:
        return 0.0
    return float(np.max(np.abs(lengths[:, bones] - ref[bones]) / ref[bones]))


def root_scale(parents: np.ndarray, clip_offsets_m: np.ndarray, group_offsets_m: np.ndarray) -> float:
    """Factor for a clip's root translation on the group skeleton: group leg length / clip leg length."""
    clip_leg = leg_length_m(parents, clip_offsets_m)
    group_leg = leg_length_m(parents, group_offsets_m)
    if not (clip_leg > 0 and group_leg > 0):
        return 1.0
    return group_leg / clip_leg


def retarget_root(root_pos_m: np.ndarray, parents: np.ndarray, clip_offsets_m: np.ndarray,
                  group_offsets_m: np.ndarray) -> tuple[np.ndarray, float]:
    """(root positions `[F, 3]` for the group skeleton, the factor used). Local rotations need no change."""
    factor = root_scale(parents, clip_offsets_m, group_offsets_m)
    return np.asarray(root_pos_m, dtype=np.float64) * factor, factor
