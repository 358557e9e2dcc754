"""The physics body: one solid cylinder per bone, and the whole-body linear and angular momentum per frame.

Conventions and units (the frame conventions are those of mgcore/motion/kinematics.py: y up, metres, seconds, rotation
matrices on column vectors):

- A **bone** `b` runs from its proximal joint `parent_joint[b]` to its distal joint `child_joint[b]`; there is one bone
  per non-root joint (End Sites included), so `B = J − 1`, in joint order. Its length `length_m[b]` is the norm of the
  child's OFFSET.
- Each bone is a solid cylinder of mass `mass_kg[b]`, length `length_m[b]` and radius `radius_m[b]`. In **cylinder
  axes** the long axis is z, and `inertia_local[b] = diag(m(3r²+h²)/12, m(3r²+h²)/12, m r²/2)` (kg·m², about the
  bone's COM). `bone_rest_rot[b]` is the fixed rotation taking +z to the child OFFSET direction, so the bone's world
  orientation is `world_rot[parent] @ bone_rest_rot[b]` and its world angular velocity is the parent joint's.
- The bone COM lies at `com_fraction[b]` along the bone from the proximal joint:
  `c_b = x_parent + com_fraction[b] · (x_child − x_parent)`.
- Masses come from Plagenhoef, Evans & Abdelnour 1983 (table in /work/shared/reference/METHOD.md §3), as a share of
  the total body mass; radii use METHOD.md estimate **(a)**, r = sqrt(m / (ρ π h)) with Dempster densities ρ.
- Momentum (METHOD.md §2): `p = Σ m_i v_i` (kg·m/s) and
  `L = Σ [R_i I_i R_iᵀ ω_i + m_i (c_i − c) × (v_i − v_c)]` (kg·m²/s) about the whole-body COM `c`, in world axes.
  Velocities are central differences inside each clip (one-sided at the clip ends, never across clips); the world
  angular velocity is `log(R_{t+1} R_{t−1}ᵀ)^∨ / (2Δt)`. `method="report"` reproduces the report (§3.1): backward
  differences and `L = Σ R_i I_i R_iᵀ ω_i` about each bone's own COM (no COM/orbital term).

Segment classification (`classify_bones`) works on the joint names (CMU, GAMES-105, Mixamo, LAFAN, CMU ASF,
Unreal-like), mostly by the distal joint: a bone ending at an elbow is an upper arm, at a wrist/hand a forearm, at a
knee a thigh, at an ankle/foot a shank; a bone leaving an ankle/foot is a foot, leaving a wrist/hand a hand. A spine
bone whose proximal joint names its trunk part (lowerback, Chest, torso, pelvis) takes it; the others (Spine,
Spine1...) are placed by where their midpoint lies along the chain from the trunk base (the joint the hip bones
leave) to the neck: below 20 % pelvis, below 50 % abdomen, above thorax (our estimate of Plagenhoef's
hip–iliac crest–xiphoid–C7 boundaries).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

# --- Anthropometric constants (all from /work/shared/reference/METHOD.md §3) --------------------------------------

# Plagenhoef et al. 1983 segment mass, % of total body mass, per segment (limbs: per side). "average" is the mean of
# the male and female columns (head+neck 8.23 is METHOD.md's own average). With both sides the male column sums to
# 99.98, the female to 100.22 (METHOD.md: its trunk parts exceed its 45.00 trunk), the average to 100.10; each table is
# renormalised over the segments a skeleton has, so only the ratios matter.
PLAGENHOEF_MASS_PCT: dict[str, dict[str, float]] = {
    "male": {"head_neck": 8.26, "thorax": 20.10, "abdomen": 13.06, "pelvis": 13.66, "upper_arm": 3.25,
             "forearm": 1.87, "hand": 0.65, "thigh": 10.50, "shank": 4.75, "foot": 1.43},
    "female": {"head_neck": 8.20, "thorax": 17.02, "abdomen": 12.24, "pelvis": 15.96, "upper_arm": 2.90,
               "forearm": 1.57, "hand": 0.50, "thigh": 11.75, "shank": 5.35, "foot": 1.33},
    "average": {"head_neck": 8.23, "thorax": 18.56, "abdomen": 12.65, "pelvis": 14.81, "upper_arm": 3.075,
                "forearm": 1.72, "hand": 0.575, "thigh": 11.125, "shank": 5.05, "foot": 1.38},
}

# Plagenhoef COM position, fraction of segment length from the proximal end (METHOD.md §3, M / F columns; "average"
# is their mean). Used for limb segments that are a single bone. Trunk parts and head+neck use 0.5: their COM
# reference ends are unknown in METHOD.md, and they are usually spread over several bones.
PLAGENHOEF_COM_FRACTION: dict[str, dict[str, float]] = {
    "male": {"upper_arm": 0.436, "forearm": 0.430, "hand": 0.468, "thigh": 0.433, "shank": 0.434, "foot": 0.500},
    "female": {"upper_arm": 0.458, "forearm": 0.434, "hand": 0.468, "thigh": 0.428, "shank": 0.419, "foot": 0.500},
}
PLAGENHOEF_COM_FRACTION["average"] = {
    k: 0.5 * (PLAGENHOEF_COM_FRACTION["male"][k] + PLAGENHOEF_COM_FRACTION["female"][k])
    for k in PLAGENHOEF_COM_FRACTION["male"]
}

# Dempster segment densities via Yeadon (METHOD.md §3, kg/L → kg/m³), for radius estimate (a). Clavicles use the
# "shoulders" density, toes the foot's, fingers the hand's; other unknown bones 1.05 kg/L (our choice).
DEMPSTER_DENSITY_KG_M3: dict[str, float] = {
    "head_neck": 1110.0, "thorax": 920.0, "abdomen": 1010.0, "pelvis": 1010.0, "upper_arm": 1070.0,
    "forearm": 1130.0, "hand": 1160.0, "thigh": 1050.0, "shank": 1090.0, "foot": 1100.0,
    "clavicle": 1040.0, "toe": 1100.0, "finger": 1160.0, "other": 1050.0,
}

LIMB_SEGMENTS = ("upper_arm", "forearm", "hand", "thigh", "shank", "foot")
TRUNK_SEGMENTS = ("head_neck", "thorax", "abdomen", "pelvis")
KNOWN_SEGMENTS = TRUNK_SEGMENTS + LIMB_SEGMENTS
# Bones outside Plagenhoef's segments. Each gets a small mass: UNKNOWN_SHARE_PER_M of the body mass per metre of bone
# (1 %/m, i.e. a 1.5 cm-radius cylinder for 75 kg), at most UNKNOWN_SHARE_MAX of the body mass in all.
UNKNOWN_SEGMENTS = ("clavicle", "toe", "finger", "other")
UNKNOWN_SHARE_PER_M = 0.01
UNKNOWN_SHARE_MAX = 0.05

# Where a segment's mass goes when the skeleton lacks it (e.g. no hand bone: the forearm takes the hand's share).
SEGMENT_FALLBACK = {"hand": "forearm", "forearm": "upper_arm", "upper_arm": "thorax", "foot": "shank",
                    "shank": "thigh", "thigh": "pelvis", "pelvis": "abdomen", "abdomen": "thorax",
                    "thorax": "abdomen", "head_neck": "thorax"}

TRUNK_PELVIS_END = 0.20  # fraction of the trunk base→neck chain length below which a spine bone is pelvis
TRUNK_ABDOMEN_END = 0.50  # ... and below which it is abdomen (thorax above)

MIN_BONE_LENGTH_M = 1e-6  # shorter bones are zero-length: no mass, no radius


# --- Data structures -----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Body:
    """Per-bone cylinder model of one skeleton (arrays are `[B]` unless stated; B = J − 1 bones in joint order)."""

    parent_joint: np.ndarray  # [B] int64, proximal joint
    child_joint: np.ndarray  # [B] int64, distal joint
    bone_names: list[str]  # "parent->child"
    segment: list[str]  # a KNOWN_SEGMENTS or UNKNOWN_SEGMENTS name
    side: list[str]  # "L", "R" or "" (unknown / midline)
    mass_kg: np.ndarray  # [B] float64, sums to total_mass_kg
    length_m: np.ndarray  # [B]
    radius_m: np.ndarray  # [B]
    com_fraction: np.ndarray  # [B], from the proximal joint
    density_kg_m3: np.ndarray  # [B], used for the radius
    inertia_local: np.ndarray  # [B, 3, 3] kg·m² about the bone COM, cylinder axes (long axis z)
    bone_rest_rot: np.ndarray  # [B, 3, 3], takes +z to the child OFFSET direction (identity for zero length)
    total_mass_kg: float
    table: str
    n_joints: int  # J of the skeleton this body was built for

    @property
    def n_bones(self) -> int:
        return len(self.parent_joint)


@dataclass(frozen=True, eq=False)
class Momentum:
    """Whole-body momenta per frame, world axes."""

    com_m: np.ndarray  # [F, 3] whole-body centre of mass
    com_vel_m_s: np.ndarray  # [F, 3] = linear / total mass
    linear: np.ndarray  # [F, 3] kg·m/s
    angular: np.ndarray  # [F, 3] kg·m²/s (about the COM; about each bone's COM for method="report")
    method: str
    grf_n: np.ndarray  # [F, 3] N, ground reaction force F_grf = dp/dt − M g (METHOD.md §8)
    torque_n_m: np.ndarray  # [F, 3] N·m, net external torque about the COM, dL/dt


# --- Name heuristics -----------------------------------------------------------------------------------------------

_SIDE_WORD = {"l": "L", "left": "L", "r": "R", "right": "R"}
# Lower-case CMU-ASF-style names glue the side letter to the word: "lhand", "rfemur".
_GLUED_SIDE = re.compile(
    r"^([lr])(hand|foot|femur|tibia|toes?|humerus|radius|wrist|fingers?|thumb|clavicle|collar|hipjoint|hip|"
    r"shoulder|elbow|knee|ankle|arm|forearm|leg|upleg)$"
)


def _split_name(name: str) -> tuple[str, list[str]]:
    """Joint name → (side "L"/"R"/"", lower-case parts). Drops namespace prefixes ("mixamorig:"), "_End" suffixes,
    numeric parts and Bip01-style prefixes."""
    n = name.rsplit(":", 1)[-1]
    n = re.sub(r"_end\d*$", "", n, flags=re.IGNORECASE) or n
    raw = [p for p in re.split(r"[\s_.\-|]+", n) if p]
    side = ""
    parts: list[str] = []
    for i, p in enumerate(raw):
        low = p.lower()
        if low in _SIDE_WORD:
            side = side or _SIDE_WORD[low]
            continue
        if re.fullmatch(r"bip\d*", low) or low.isdigit():
            continue
        if i == 0 or not parts:
            m = re.match(r"^(Left|left|LEFT|Right|right|RIGHT)(?=[A-Z_0-9]|$)", p) or re.match(r"^([lLrR])(?=[A-Z])", p)
            if m:
                side = side or _SIDE_WORD[m.group(1).lower()]
                p = p[m.end():]
                low = p.lower()
            else:
                g = _GLUED_SIDE.match(low)
                if g:
                    side = side or _SIDE_WORD[g.group(1)]
                    low = g.group(2)
        m = re.search(r"(Left|Right)$", p)
        if m and len(p) > len(m.group(1)):  # Kinect style "HandLeft"
            side = side or _SIDE_WORD[m.group(1).lower()]
            low = p[: m.start()].lower()
        low = re.sub(r"\d+$", "", low)
        if low:
            parts.append(low)
    return side, parts


def _is_finger(k: str) -> bool:
    return any(w in k for w in ("thumb", "index", "middle", "ring", "pinky", "finger", "little", "digit"))


def _is_hand(k: str) -> bool:
    return ("hand" in k or "wrist" in k or "palm" in k) and not _is_finger(k)


def _is_toe(k: str) -> bool:
    return "toe" in k or k == "ball"


def _is_elbow(k: str) -> bool:
    return "elbow" in k or "forearm" in k or "lowerarm" in k or k in ("radius", "ulna")


def _is_arm(k: str) -> bool:
    return k in ("arm", "upperarm", "upper_arm", "humerus")


def _is_collar(k: str) -> bool:
    return "collar" in k or "clavicle" in k


def _is_shoulder(k: str) -> bool:
    return "shoulder" in k


def _is_knee(k: str) -> bool:
    return "knee" in k or k in ("leg", "lowerleg", "lower_leg", "shin", "calf", "tibia", "crus")


def _is_ankle(k: str) -> bool:
    return "ankle" in k or "foot" in k


def _is_hip(k: str) -> bool:
    return k.startswith("hip") and k != "hips" or "upleg" in k or "thigh" in k or "upperleg" in k or "femur" in k


def _is_head(k: str) -> bool:
    return "head" in k or "skull" in k


def _is_neck(k: str) -> bool:
    return "neck" in k


def _is_face(k: str) -> bool:
    return any(w in k for w in ("eye", "jaw", "tongue", "teeth", "lip", "brow", "cheek", "nose"))


def _is_twist(k: str) -> bool:
    return "twist" in k or "roll" in k


def _is_trunk_word(k: str) -> bool:
    return any(w in k for w in ("pelvis", "spine", "chest", "torso", "thorax", "abdomen", "back", "waist", "belly"))


_PREDICATES = (_is_finger, _is_hand, _is_toe, _is_elbow, _is_arm, _is_collar, _is_shoulder, _is_knee, _is_ankle,
               _is_hip, _is_head, _is_neck, _is_face, _is_twist, _is_trunk_word)


def _recognised(k: str) -> bool:
    return any(f(k) for f in _PREDICATES)


def _keys(parts: list[str]) -> tuple[str, str, str]:
    """(full, proximal, distal) keys. GAMES-105 names a joint after the two segments it joins ("torso_head":
    torso below, head above), so as a bone's distal joint it names the segment below (its first part) and as a
    bone's proximal joint the segment above (its last part). Parts that mean nothing alone fall back to the full key."""
    full = "_".join(parts)
    if len(parts) < 2:
        return full, full, full
    prox = parts[0] if _recognised(parts[0]) else full
    dist = parts[-1] if _recognised(parts[-1]) else full
    return full, prox, dist


def _classify_one(pname: str, cname: str, child_is_end: bool) -> str | None:
    """Segment of the bone pname→cname from names alone; None for a possible spine bone (decided by geometry)."""
    _, pparts = _split_name(pname)
    _, cparts = _split_name(cname)
    pfull, _, p = _keys(pparts)
    cfull, c, _ = _keys(cparts)
    if child_is_end:
        cfull = c = ""
    if _is_twist(cfull) or _is_face(cfull) or _is_face(pfull) or (child_is_end and _is_twist(pfull)):
        return "other"
    if _is_finger(p):
        return "finger"
    if _is_hand(p):
        return "hand"
    if _is_toe(p):
        return "toe"
    if c:
        if _is_hand(c):
            return "forearm"
        if _is_elbow(c):
            return "upper_arm"
        if _is_collar(p) or (_is_shoulder(p) and _is_arm(c)):
            return "clavicle"
        if _is_collar(cfull) or _is_shoulder(cfull) or _is_arm(cfull):
            return "thorax"  # spine → shoulder girdle: inside the thorax
        if _is_ankle(c):
            return "shank"
        if _is_knee(c):
            return "thigh"
    if _is_ankle(p):
        return "foot"
    if c and _is_hip(c):
        return "_hip"  # root/pelvis → hip joint: the lateral part of the pelvis
    if _is_head(p) or _is_neck(p) or (c and _is_head(c)):
        return "head_neck"
    if _is_collar(p):
        return "clavicle"
    if child_is_end:  # a limb that stops early: the segment that starts at its last joint
        if _is_knee(p):
            return "shank"
        if _is_elbow(p):
            return "forearm"
        if _is_shoulder(p) or _is_arm(p):
            return "upper_arm"
        if _is_hip(p):
            return "thigh"
    part = _trunk_part(p)
    if part is not None:
        return "_spine:" + part  # a spine bone whose proximal joint names its trunk part
    return None


# Trunk part named by a spine bone's proximal joint ("lowerback" → abdomen); "spine", "hips", "root" say nothing.
_TRUNK_WORDS = (("pelvis", "pelvis"), ("lowerback", "abdomen"), ("abdomen", "abdomen"), ("lumbar", "abdomen"),
                ("waist", "abdomen"), ("belly", "abdomen"), ("upperback", "thorax"), ("thorax", "thorax"),
                ("chest", "thorax"), ("torso", "thorax"), ("ribcage", "thorax"))


def _trunk_part(k: str) -> str | None:
    for word, part in _TRUNK_WORDS:
        if word in k:
            return part
    return None


def _side_of(pname: str, cname: str, child_is_end: bool) -> str:
    cs = "" if child_is_end else _split_name(cname)[0]
    return cs or _split_name(pname)[0]


def classify_bones(skeleton) -> tuple[list[str], list[str]]:
    """(segment, side) of each bone (one per non-root joint, in joint order). Segments are KNOWN_SEGMENTS or
    UNKNOWN_SEGMENTS names; sides "L", "R" or "".

    Spine bones are those above the trunk base (the joint the hip bones leave: Hips, RootJoint, pelvis), in a chain
    of bones not otherwise classified. One whose proximal joint names its part (lowerback, Chest, torso, pelvis) takes
    that part; the others (Spine, Spine1, ...) are placed by their midpoint along the base→neck chain."""
    names, parents = skeleton.names, np.asarray(skeleton.parents)
    n_j = len(names)
    is_end = np.asarray(skeleton.is_end_site, dtype=bool)
    length = np.linalg.norm(np.asarray(skeleton.offsets, dtype=np.float64), axis=1)
    bones = [j for j in range(n_j) if parents[j] >= 0]
    raw = [_classify_one(names[parents[j]], names[j], bool(is_end[j])) for j in bones]
    sides = [_side_of(names[parents[j]], names[j], bool(is_end[j])) for j in bones]
    depth, level = np.zeros(n_j), np.zeros(n_j, dtype=np.int64)
    for j in range(n_j):
        if parents[j] >= 0:
            depth[j], level[j] = depth[parents[j]] + length[j], level[parents[j]] + 1
    roots = np.flatnonzero(parents < 0)
    hip_parents = [int(parents[j]) for b, j in enumerate(bones) if raw[b] == "_hip"]
    base = min(hip_parents, key=lambda k: level[k]) if hip_parents else int(roots[0])
    below_base = set()  # the base and its ancestors: bones ending there (e.g. a floor "root" → pelvis) are no body part
    k = base
    while k >= 0:
        below_base.add(k)
        k = int(parents[k])

    segments: list[str] = []
    spine_joint: set[int] = {base}  # joints reached through spine bones from the base
    for b, j in enumerate(bones):
        p, s = int(parents[j]), raw[b]
        if s == "_hip":
            s = "pelvis"
        elif s is None or s.startswith("_spine:"):
            if j in below_base or p not in spine_joint:
                s = "other" if s is None else s[len("_spine:"):]
            else:
                spine_joint.add(j)
                s = "_trunk" if s is None else s
        segments.append(s)
    spine = [b for b, j in enumerate(bones) if j in spine_joint]
    top = max((depth[bones[b]] - depth[base] for b in spine), default=0.0)
    for b in spine:
        if segments[b] == "_trunk":
            j = bones[b]
            frac = (depth[parents[j]] - depth[base] + 0.5 * length[j]) / top if top > 0 else 1.0
            segments[b] = "pelvis" if frac < TRUNK_PELVIS_END else "abdomen" if frac < TRUNK_ABDOMEN_END else "thorax"
        elif segments[b].startswith("_spine:"):
            segments[b] = segments[b][len("_spine:"):]
    for b, s in enumerate(segments):
        if s in TRUNK_SEGMENTS:
            sides[b] = ""
    return segments, sides


# --- Body construction ---------------------------------------------------------------------------------------------


def _z_to(directions: np.ndarray) -> np.ndarray:
    """Rotations `[B, 3, 3]` taking +z to each direction `[B, 3]` (identity for zero vectors)."""
    n = np.linalg.norm(directions, axis=1)
    out = np.broadcast_to(np.eye(3), (len(directions), 3, 3)).copy()
    ok = n > MIN_BONE_LENGTH_M
    if not ok.any():
        return out
    d = directions[ok] / n[ok, None]
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis, axis=1)
    angle = np.arctan2(s, d[:, 2])
    unit = np.where(s[:, None] > 1e-12, axis / np.maximum(s, 1e-300)[:, None], np.array([1.0, 0.0, 0.0]))
    out[ok] = Rotation.from_rotvec(unit * angle[:, None]).as_matrix()
    return out


def _absorb_rounding(mass: np.ndarray, total: float) -> None:
    """Nudge the heaviest bones (in place) so that `mass.sum()` is exactly `total`: first the residue itself, then ulp
    steps, trying lighter bones (finer ulps) when a step jumps over the total."""
    order = np.argsort(-mass)
    mass[order[0]] += total - mass.sum()
    for b in order[: min(len(order), 6)]:
        if mass[b] == 0.0:
            break
        for _ in range(32):
            residue = total - mass.sum()
            if residue == 0.0:
                return
            mass[b] = np.nextafter(mass[b], np.inf if residue > 0 else -np.inf)


def build_body(skeleton, mass_kg: float = 75.0, table: str = "male") -> Body:
    """Cylinder body for `skeleton` (offsets in metres). `table` is "male", "female" or "average" (Plagenhoef 1983).

    Mass: each Plagenhoef segment (per side for limbs) takes its share, split among its bones by length; a segment
    the skeleton lacks passes its share on (SEGMENT_FALLBACK); bones outside the table (clavicles, toes, fingers,
    twist and face bones) get UNKNOWN_SHARE_PER_M of the mass per metre; zero-length bones get nothing; the rest is
    renormalised so that the masses sum to `mass_kg`. Radius: estimate (a) of METHOD.md, r = sqrt(m/(ρπh)).
    """
    if table not in PLAGENHOEF_MASS_PCT:
        raise ValueError(f"unknown body table {table!r}; expected one of {sorted(PLAGENHOEF_MASS_PCT)}")
    if not mass_kg > 0:
        raise ValueError(f"body mass must be > 0 kg, got {mass_kg}")
    parents = np.asarray(skeleton.parents, dtype=np.int64)
    offsets = np.asarray(skeleton.offsets, dtype=np.float64)
    child = np.flatnonzero(parents >= 0)
    parent = parents[child]
    if len(child) == 0:
        raise ValueError("a body needs at least one bone; the skeleton has a single joint")
    names = list(skeleton.names)
    segments, sides = classify_bones(skeleton)
    length = np.linalg.norm(offsets[child], axis=1)
    has_len = length > MIN_BONE_LENGTH_M
    n_b = len(child)
    seg_arr = np.array(segments)
    pct = PLAGENHOEF_MASS_PCT[table]

    # Groups: (segment, side) → bones with length; limbs per side when every bone of the segment is sided.
    groups: dict[tuple[str, str], list[int]] = {}
    group_pct: dict[tuple[str, str], float] = {}
    missing: list[tuple[str, str, float]] = []
    for s in KNOWN_SEGMENTS:
        bs = [b for b in range(n_b) if segments[b] == s and has_len[b]]
        if s in LIMB_SEGMENTS:
            bsides = {sides[b] for b in bs}
            if bs and "" in bsides:
                groups[(s, "")], group_pct[(s, "")] = bs, 2.0 * pct[s]
                continue
            for sd in ("L", "R"):
                g = [b for b in bs if sides[b] == sd]
                if g:
                    groups[(s, sd)], group_pct[(s, sd)] = g, pct[s]
                else:
                    missing.append((s, sd, pct[s]))
        elif bs:
            groups[(s, "")], group_pct[(s, "")] = bs, pct[s]
        else:
            missing.append((s, "", pct[s]))
    for s, sd, share in missing:
        seen, t = {s}, SEGMENT_FALLBACK.get(s)
        while t is not None and t not in seen:
            targets = [k for k in groups if k[0] == t]
            if targets:
                same = [k for k in targets if k[1] == sd]
                targets = same or targets
                for k in targets:
                    group_pct[k] += share / len(targets)
                break
            seen.add(t)
            t = SEGMENT_FALLBACK.get(t)

    mass = np.zeros(n_b)
    unknown = np.isin(seg_arr, UNKNOWN_SEGMENTS) & has_len
    if groups:
        mass[unknown] = UNKNOWN_SHARE_PER_M * length[unknown] * mass_kg
        if mass.sum() > UNKNOWN_SHARE_MAX * mass_kg:
            mass *= UNKNOWN_SHARE_MAX * mass_kg / mass.sum()
        known_budget = mass_kg - mass.sum()
        pct_sum = sum(group_pct.values())
        for k, bs in groups.items():
            bs = np.asarray(bs)
            mass[bs] = known_budget * group_pct[k] / pct_sum * length[bs] / length[bs].sum()
    elif has_len.any():  # nothing recognisable: spread the mass by length
        mass[has_len] = mass_kg * length[has_len] / length[has_len].sum()
    else:  # every bone has zero length: equal shares (degenerate, but the masses must still sum to the total)
        mass[:] = mass_kg / n_b
    mass *= mass_kg / mass.sum()
    _absorb_rounding(mass, mass_kg)

    com_table = PLAGENHOEF_COM_FRACTION[table]
    com = np.full(n_b, 0.5)
    for (s, _), bs in groups.items():
        if s in com_table and len(bs) == 1:
            com[bs[0]] = com_table[s]

    density = np.array([DEMPSTER_DENSITY_KG_M3[s] for s in segments])
    radius = np.zeros(n_b)
    pos_len = has_len & (mass > 0)
    radius[pos_len] = np.sqrt(mass[pos_len] / (density[pos_len] * np.pi * length[pos_len]))
    zero_len = ~has_len & (mass > 0)  # only in the degenerate all-zero-length case: a sphere of the same mass
    radius[zero_len] = np.cbrt(3.0 * mass[zero_len] / (4.0 * np.pi * density[zero_len]))

    transverse = mass * (3.0 * radius**2 + length**2) / 12.0
    inertia = np.zeros((n_b, 3, 3))
    inertia[:, 0, 0] = transverse
    inertia[:, 1, 1] = transverse
    inertia[:, 2, 2] = 0.5 * mass * radius**2

    return Body(
        parent_joint=parent, child_joint=child,
        bone_names=[f"{names[p]}->{names[c]}" for p, c in zip(parent, child, strict=True)],
        segment=segments, side=sides, mass_kg=mass, length_m=length, radius_m=radius, com_fraction=com,
        density_kg_m3=density, inertia_local=inertia, bone_rest_rot=_z_to(offsets[child]),
        total_mass_kg=float(mass_kg), table=table, n_joints=len(names),
    )


def body_table(body: Body, skeleton=None) -> list[dict]:
    """One row per bone for `mg info --body`: bone, parent, child, segment, side, mass_kg, length_m, radius_m,
    com_fraction. `skeleton` (optional) supplies the joint names; the body's own bone names are used otherwise."""
    rows = []
    for b in range(body.n_bones):
        if skeleton is not None:
            parent, child = skeleton.names[body.parent_joint[b]], skeleton.names[body.child_joint[b]]
        else:
            parent, child = body.bone_names[b].split("->", 1)
        rows.append({
            "bone": f"{parent}->{child}", "parent": parent, "child": child, "segment": body.segment[b],
            "side": body.side[b], "mass_kg": float(body.mass_kg[b]), "length_m": float(body.length_m[b]),
            "radius_m": float(body.radius_m[b]), "com_fraction": float(body.com_fraction[b]),
        })
    return rows


# Segment lengths as fractions of stature (Drillis & Contini 1966, as drawn in Winter's "Biomechanics and Motor
# Control of Human Movement"): thigh 0.245 H, shank 0.246 H. Legs are the most reliably captured chain; head End Sites
# sit anywhere inside the skull, so joint extent understates stature by 5-15 %.
THIGH_PLUS_SHANK_OF_STATURE = 0.245 + 0.246


def estimate_stature_m(body: Body) -> float | None:
    """Standing height (m) from thigh + shank length (mean over the sides present), or None without recognised legs.
    A segment split over several bones (twist bones) counts with its whole length."""
    segments, sides = np.array(body.segment), np.array(body.side)
    leg = 0.0
    for seg in ("thigh", "shank"):
        here = segments == seg
        if not here.any():
            return None
        leg += body.length_m[here].sum() / len(set(sides[here]))
    return float(leg / THIGH_PLUS_SHANK_OF_STATURE)


def joint_weights(body: Body, skeleton=None) -> np.ndarray:
    """Per-joint mass `[J]` (kg) for `--weights mass`: each bone's mass goes to its proximal joint, so End Sites get
    zero; sums to the total mass."""
    n = body.n_joints if skeleton is None else len(skeleton.names)
    if n != body.n_joints:
        raise ValueError(f"body was built for {body.n_joints} joints, skeleton has {n}")
    return np.bincount(body.parent_joint, weights=body.mass_kg, minlength=n)


# --- Momentum ------------------------------------------------------------------------------------------------------

GRAVITY_M_S2 = np.array([0.0, -9.81, 0.0])  # y up (METHOD.md §8)


def _difference_frames(clip_ranges: np.ndarray, n_frames: int, method: str) -> tuple[np.ndarray, np.ndarray]:
    """Frame pairs (lo[t], hi[t]) whose difference estimates the derivative at t, both inside t's clip.

    central: (t−1, t+1), one-sided (t, t+1) / (t−1, t) at the clip ends. report: backward (t−1, t), and (t, t+1) at
    a clip's first frame. A one-frame clip gives lo == hi (zero velocity)."""
    ranges = np.asarray(clip_ranges, dtype=np.int64).reshape(-1, 2)
    if ranges.size == 0 or ranges[0, 0] != 0 or ranges[-1, 1] != n_frames or np.any(ranges[1:, 0] != ranges[:-1, 1]) \
            or np.any(ranges[:, 1] <= ranges[:, 0]):
        raise ValueError(f"clip_ranges {ranges.tolist()} do not tile the {n_frames} frames")
    lens = ranges[:, 1] - ranges[:, 0]
    start = np.repeat(ranges[:, 0], lens)
    last = np.repeat(ranges[:, 1] - 1, lens)
    t = np.arange(n_frames)
    if method == "central":
        lo, hi = np.maximum(t - 1, start), np.minimum(t + 1, last)
    else:
        lo, hi = np.maximum(t - 1, start), t.copy()
        first = t == start
        hi[first] = np.minimum(t[first] + 1, last[first])
    return lo, hi


def inverse_step_s(lo: np.ndarray, hi: np.ndarray, dt_s: float) -> np.ndarray:
    """`[F]` 1 / ((hi − lo) Δt) (1/s) of difference frames from _difference_frames, 0 where hi == lo."""
    steps = (hi - lo).astype(np.float64)
    return np.divide(1.0, steps * dt_s, out=np.zeros_like(steps), where=steps > 0)


def central_difference(x: np.ndarray, clip_ranges, dt_s: float) -> np.ndarray:
    """d/dt of `x [F, ...]` (units of x per second) by central differences inside each clip: one-sided at the clip
    ends, never across clips, 0 for one-frame clips."""
    lo, hi = _difference_frames(clip_ranges, x.shape[0], "central")
    return (x[hi] - x[lo]) * inverse_step_s(lo, hi, dt_s).reshape(-1, *([1] * (x.ndim - 1)))


def rotation_log(rot: np.ndarray) -> np.ndarray:
    """Rotation vectors `[..., 3]` (axis · angle, rad) of rotation matrices `[..., 3, 3]`.

    Closed form for angles up to 2 rad (the per-frame rotations of any motion): with s = vee(R − Rᵀ)/2 = sin θ · axis
    and cos θ = (tr R − 1)/2, rotvec = s · θ / sin θ. Larger angles, where the skew part loses the axis, go through
    scipy (quaternion based). Agrees with scipy's as_rotvec to ~1e-15 rad; several times faster."""
    rot = np.asarray(rot, dtype=np.float64)
    s = 0.5 * np.stack([rot[..., 2, 1] - rot[..., 1, 2], rot[..., 0, 2] - rot[..., 2, 0],
                        rot[..., 1, 0] - rot[..., 0, 1]], axis=-1)
    sin = np.linalg.norm(s, axis=-1)
    cos = 0.5 * (rot[..., 0, 0] + rot[..., 1, 1] + rot[..., 2, 2] - 1.0)
    theta = np.arctan2(sin, cos)
    factor = np.divide(theta, sin, out=np.ones_like(theta), where=sin > 1e-12)
    out = s * factor[..., None]
    big = theta > 2.0
    if big.any():
        out[big] = Rotation.from_matrix(rot[big]).as_rotvec()
    return out


def world_angular_velocity(world_rot: np.ndarray, lo: np.ndarray, hi: np.ndarray, dt_s: float) -> np.ndarray:
    """World angular velocity `[F, ..., 3]` (rad/s) of rotations `[F, ..., 3, 3]`: log(R_hi R_loᵀ)^∨ / ((hi − lo) Δt)
    (zero where hi == lo). Note the order: log(R_lo R_hiᵀ) would give −ω (METHOD.md §2)."""
    rel = world_rot[hi] @ np.swapaxes(world_rot[lo], -1, -2)
    rotvec = rotation_log(rel)
    return rotvec * inverse_step_s(lo, hi, dt_s).reshape(-1, *([1] * (rotvec.ndim - 1)))


def derivative_kinematics(group) -> tuple[np.ndarray, np.ndarray]:
    """(positions `[F, J, 3]`, rotations `[F, J, 3, 3]`) float64 that derivatives of `group` are taken of: its
    low-passed `filtered_pos_m` / `filtered_rot` where it has them (not None), else `world_pos_m` / `world_rot`."""
    pos, rot = getattr(group, "filtered_pos_m", None), getattr(group, "filtered_rot", None)
    if pos is None or rot is None:
        pos, rot = group.world_pos_m, group.world_rot
    return np.asarray(pos, dtype=np.float64), np.asarray(rot, dtype=np.float64)


def compute_momentum(group, body: Body, method: str = "central") -> Momentum:
    """Whole-body COM, COM velocity, linear momentum p and angular momentum L per frame of `group`.

    `group` needs `world_pos_m [F, J, 3]`, `world_rot [F, J, 3, 3]`, `clip_ranges [C, 2]` and `dt_s`. Where it
    has `filtered_pos_m` / `filtered_rot` (a MotionGroup loaded with a low-pass, mgcore.motion.filtering; METHOD.md
    §11) those are differentiated instead, so p, L, the GRF and τ all come from the filtered signals.
    method="central": central differences (one-sided at clip ends), L about the whole-body COM including the orbital
    term Σ m_i (c_i − c) × (v_i − v_c). method="report": the report's variant, backward differences and
    L = Σ R_i I_i R_iᵀ ω_i (each bone about its own COM).

    Vectorised over frames; the loops run over bones and joints, so memory stays O(F) beyond the inputs.
    """
    if method not in ("central", "report"):
        raise ValueError(f"unknown momentum method {method!r}; expected 'central' or 'report'")
    pos, rot = derivative_kinematics(group)
    n_f, n_j = pos.shape[:2]
    if n_j != body.n_joints:
        raise ValueError(f"body was built for {body.n_joints} joints, motion has {n_j}")
    dt = float(group.dt_s)
    lo, hi = _difference_frames(group.clip_ranges, n_f, method)
    inv_dt = inverse_step_s(lo, hi, dt)[:, None]

    # Moments about a moving reference point (the root) keep the numbers small; the identity
    # Σ m_i (c_i − c) × (v_i − v_c) = Σ m_i (c_i − x_ref) × v_i − M (c − x_ref) × v_c holds for any x_ref.
    ref = pos[:, 0]
    total = float(body.mass_kg.sum())
    first_moment = np.zeros((n_f, 3))  # Σ m (c_i − ref)
    linear = np.zeros((n_f, 3))  # Σ m v_i
    orbital = np.zeros((n_f, 3))  # Σ m (c_i − ref) × v_i
    spin = np.zeros((n_f, 3))  # Σ R_i I_i R_iᵀ ω_i
    omega: dict[int, np.ndarray] = {}  # world ω of each joint frame that carries a bone
    for b in range(body.n_bones):
        m = body.mass_kg[b]
        if m == 0.0:
            continue
        p, c, f = body.parent_joint[b], body.child_joint[b], body.com_fraction[b]
        c_i = pos[:, p] + f * (pos[:, c] - pos[:, p])
        v_i = (c_i[hi] - c_i[lo]) * inv_dt
        d = c_i - ref
        first_moment += m * d
        linear += m * v_i
        orbital += m * np.cross(d, v_i)
        if p not in omega:
            omega[p] = world_angular_velocity(rot[:, p], lo, hi, dt)  # each bone turns with its proximal frame
        r_b = rot[:, p] @ body.bone_rest_rot[b]  # [F, 3, 3] cylinder axes → world
        w_local = np.einsum("fji,fj->fi", r_b, omega[p])  # R_bᵀ ω
        spin += np.einsum("fij,fj->fi", r_b, w_local @ body.inertia_local[b].T)
    com_rel = first_moment / total
    com_vel = linear / total
    angular = spin
    if method == "central":
        angular = spin + orbital - total * np.cross(com_rel, com_vel)
    # Newton–Euler on the whole body (METHOD.md §8): dp/dt = F_grf + M g, dL/dt = τ_ext; the same central differences
    # as the velocities, so they never cross a clip boundary either.
    grf = central_difference(linear, group.clip_ranges, dt) - total * GRAVITY_M_S2
    torque = central_difference(angular, group.clip_ranges, dt)
    return Momentum(com_m=ref + com_rel, com_vel_m_s=com_vel, linear=linear, angular=angular, method=method,
                    grf_n=grf, torque_n_m=torque)
