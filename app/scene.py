"""What the renderer draws, as arrays: the static character model and one frame of the scene.

The character model comes from the skeleton and the physics body (mgcore.physics.body): one cylinder per body bone with
the body's radius, one sphere per joint. The renderer never computes motion; it draws the joint positions it is given.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

LEFT, CENTRE, RIGHT = -1, 0, 1
SIDE_COLORS = {LEFT: (0.25, 0.50, 0.92), CENTRE: (0.82, 0.80, 0.76), RIGHT: (0.92, 0.42, 0.22)}
BLEND_TINT = np.array([1.0, 0.85, 0.15])
COM_COLOR = (1.0, 0.9, 0.1, 1.0)
P_COLOR = (0.15, 0.85, 0.35, 1.0)     # linear momentum arrow
L_COLOR = (0.85, 0.25, 0.85, 1.0)     # angular momentum arrow
TRAIL_COLOR = (0.15, 0.35, 0.75, 1.0)
MARKER_COLOR = (1.0, 0.55, 0.0, 1.0)
# The stick figure: every bone a thin line, every joint a dot a little wider than the lines.
STICK_BONE_RADIUS_M = 0.011
STICK_JOINT_RADIUS_M = 0.03

_LEFT_RE = re.compile(r"(^|[^A-Za-z])(l|L)([A-Z_]|$)|^L[a-z]?[A-Z]|_L(_|$)|\.L$")
_RIGHT_RE = re.compile(r"(^|[^A-Za-z])(r|R)([A-Z_]|$)|^R[a-z]?[A-Z]|_R(_|$)|\.R$")


def joint_sides(names) -> np.ndarray:
    """[J] int: LEFT, CENTRE or RIGHT from joint names ("LeftArm", "lShldr", "L_Hip", "Hand.L"...)."""
    sides = np.zeros(len(names), np.int64)
    for j, name in enumerate(names):
        low = name.lower()
        if "left" in low or _LEFT_RE.search(name):
            sides[j] = LEFT
        elif "right" in low or _RIGHT_RE.search(name):
            sides[j] = RIGHT
    return sides


@dataclass(frozen=True)
class CharacterModel:
    """Static drawing data of one skeleton: bones as (parent joint, child joint, radius), joints as spheres."""

    parents: np.ndarray          # [J] int64, -1 for the root
    bone_parent: np.ndarray      # [B] int64 joint index
    bone_child: np.ndarray       # [B] int64 joint index
    bone_radius_m: np.ndarray    # [B] float
    joint_radius_m: np.ndarray   # [J] float
    bone_color: np.ndarray       # [B, 3] float, by body side
    joint_color: np.ndarray      # [J, 3]

    @staticmethod
    def from_arrays(parents, bone_parent, bone_child, bone_radius_m, joint_side) -> CharacterModel:
        """joint_side: [J] LEFT / CENTRE / RIGHT; a bone takes the side of its child joint."""
        parents = np.asarray(parents, np.int64)
        bone_parent = np.asarray(bone_parent, np.int64)
        bone_child = np.asarray(bone_child, np.int64)
        radius = np.asarray(bone_radius_m, float)
        sides = np.asarray(joint_side, np.int64)
        n_joints = len(parents)
        # Bones are capsules; a joint sphere a little thicker than the thinnest bone it joins marks the joint.
        joint_r = np.full(n_joints, np.inf)
        np.minimum.at(joint_r, bone_parent, radius)
        np.minimum.at(joint_r, bone_child, radius)
        joint_r = np.where(np.isfinite(joint_r), joint_r * 1.15, 0.03)
        palette = np.array([SIDE_COLORS[LEFT], SIDE_COLORS[CENTRE], SIDE_COLORS[RIGHT]])
        return CharacterModel(parents, bone_parent, bone_child, radius, joint_r,
                              palette[sides[bone_child] + 1], palette[sides + 1])

    @staticmethod
    def from_body(skeleton, body) -> CharacterModel:
        """From an mgcore.motion.bvh.Skeleton and an mgcore.physics.body.Body (its cylinder radii and body sides)."""
        side = np.zeros(len(skeleton.parents), np.int64)
        code = {"L": LEFT, "R": RIGHT}
        side[np.asarray(body.child_joint)] = [code.get(s, CENTRE) for s in body.side]
        return CharacterModel.from_arrays(skeleton.parents, body.parent_joint, body.child_joint, body.radius_m, side)

    @staticmethod
    def from_skeleton(names, parents, radius_m: float = 0.04) -> CharacterModel:
        """Every parent-child link as a bone of one radius: for scenes without a body model (renderer tests)."""
        parents = np.asarray(parents, np.int64)
        child = np.flatnonzero(parents >= 0)
        return CharacterModel.from_arrays(parents, parents[child], child, np.full(len(child), radius_m),
                                          joint_sides(names))


@dataclass(frozen=True)
class GroundLine:
    """A polyline drawn flat on the floor (y of the points is ignored), as a chain of thin cylinders."""

    points_m: np.ndarray                      # [N, 3] or [N, 2] (x, z)
    color: tuple[float, float, float, float]
    radius_m: float = 0.015
    lift_m: float = 0.0                       # extra height, so crossing lines do not fight over depth


@dataclass(frozen=True)
class GroundFlag:
    """A flag on the floor: a disc, a pole and a ball, visible from any side (a goal, a target point)."""

    pos_m: np.ndarray                         # [3] or [2] (x, z)
    color: tuple[float, float, float, float]
    radius_m: float = 0.12
    height_m: float = 0.5


@dataclass
class SceneFrame:
    """One frame to draw. Positions in metres, world frame, y up."""

    joint_pos_m: np.ndarray                   # [J, 3]
    blend_weight: float = 0.0                 # 0..1: how strongly to tint the body (a transition blend is playing)
    figure: str = "body"                      # "body": the model's capsules; "stick": lines and dots
    com_m: np.ndarray | None = None           # [3] centre-of-mass marker, None hides it
    arrow_origin_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   # [A, 3]
    arrow_vector_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))   # [A, 3], already scaled
    arrow_color: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))      # [A, 4]
    trail_m: np.ndarray | None = None         # [T, 3] root trail points (drawn on the ground)
    markers_m: np.ndarray | None = None       # [M, 3] transition markers (drawn on the ground)
    ground_lines: list[GroundLine] = field(default_factory=list)   # control overlays: path, route, error
    ground_flags: list[GroundFlag] = field(default_factory=list)   # control overlays: goal, target point
