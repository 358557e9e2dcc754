"""mgcore.physics.body: segment classification on four naming styles, Plagenhoef masses, cylinders, and momenta with
analytic answers (rigid translation, rigid spin, mirroring, clip boundaries) plus real walking clips."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from mgcore.motion.bvh import Skeleton
from mgcore.motion.kinematics import forward_kinematics
from mgcore.physics.body import (
    PLAGENHOEF_MASS_PCT,
    UNKNOWN_SEGMENTS,
    Body,
    body_table,
    build_body,
    classify_bones,
    compute_momentum,
    joint_weights,
)

TABLES = ("male", "female", "average")
MIRROR = np.diag([-1.0, 1.0, 1.0])


# --- Hand-made skeletons in Mixamo and LAFAN naming (metres, y up) ------------------------------------------------


def _skeleton(tree) -> Skeleton:
    """(name, offset, children) nested tuples → Skeleton in depth-first order; a child "End" is an End Site."""
    names, parents, offsets, ends = [], [], [], []

    def visit(node, parent):
        name, offset, children = node
        j = len(names)
        names.append(f"{names[parent]}_End" if name == "End" else name)
        parents.append(parent)
        offsets.append(offset)
        ends.append(name == "End")
        for c in children:
            visit(c, j)

    visit(tree, -1)
    return Skeleton(tuple(names), np.array(parents, dtype=np.int64), np.array(offsets, dtype=np.float64),
                    np.array(ends))


def _chain(specs):
    """[(name, offset), ...] → one nested chain ending in an End Site."""
    node = ("End", (0.0, 0.0, 0.0) if not specs else tuple(0.5 * np.asarray(specs[-1][1])), [])
    for name, offset in reversed(specs):
        node = (name, offset, [node])
    return node


def mixamo_skeleton() -> Skeleton:
    p = "mixamorig:"

    def leg(side, s):
        return _chain([(f"{p}{side}UpLeg", (s * 0.09, -0.06, 0.0)), (f"{p}{side}Leg", (0.0, -0.44, 0.0)),
                       (f"{p}{side}Foot", (0.0, -0.42, 0.0)), (f"{p}{side}ToeBase", (0.0, -0.06, 0.12)),
                       (f"{p}{side}Toe_End", (0.0, 0.0, 0.07))])

    def arm(side, s):
        fingers = [_chain([(f"{p}{side}Hand{f}{k}", (s * 0.03, 0.0, 0.01 * i)) for k in range(1, 5)])
                   for i, f in enumerate(("Thumb", "Index", "Middle", "Ring", "Pinky"))]
        hand = (f"{p}{side}Hand", (s * 0.26, 0.0, 0.0), fingers)
        return (f"{p}{side}Shoulder", (s * 0.06, 0.09, 0.0), [(f"{p}{side}Arm", (s * 0.12, 0.0, 0.0), [
            (f"{p}{side}ForeArm", (s * 0.28, 0.0, 0.0), [hand])])])

    head = _chain([(f"{p}Neck", (0.0, 0.16, 0.0)), (f"{p}Head", (0.0, 0.10, 0.0)),
                   (f"{p}HeadTop_End", (0.0, 0.18, 0.0))])
    spine2 = (f"{p}Spine2", (0.0, 0.14, 0.0), [head, arm("Left", 1), arm("Right", -1)])
    spine = (f"{p}Spine", (0.0, 0.10, 0.0), [(f"{p}Spine1", (0.0, 0.12, 0.0), [spine2])])
    return _skeleton((f"{p}Hips", (0.0, 1.0, 0.0), [leg("Left", 1), leg("Right", -1), spine]))


def lafan_skeleton() -> Skeleton:
    def leg(side, s):
        return _chain([(f"{side}UpLeg", (s * 0.10, -0.02, 0.0)), (f"{side}Leg", (0.0, -0.435, 0.0)),
                       (f"{side}Foot", (0.0, -0.424, 0.0)), (f"{side}Toe", (0.0, -0.05, 0.16))])

    def arm(side, s):
        return _chain([(f"{side}Shoulder", (s * 0.04, 0.08, 0.0)), (f"{side}Arm", (s * 0.13, 0.0, 0.0)),
                       (f"{side}ForeArm", (s * 0.29, 0.0, 0.0)), (f"{side}Hand", (s * 0.25, 0.0, 0.0))])

    head = _chain([("Neck", (0.0, 0.24, 0.0)), ("Head", (0.0, 0.10, 0.0))])
    spine2 = ("Spine2", (0.0, 0.12, 0.0), [head, arm("Left", 1), arm("Right", -1)])
    spine = ("Spine", (0.0, 0.074, 0.0), [("Spine1", (0.0, 0.12, 0.0), [spine2])])
    return _skeleton(("Hips", (0.0, 0.95, 0.0), [leg("Left", 1), leg("Right", -1), spine]))


def _segments_by_bone(skeleton) -> dict[str, str]:
    body = build_body(skeleton)
    return {row["bone"]: row["segment"] for row in body_table(body, skeleton)}


# Expected segment of every bone, "parent->child" (End Sites are "<parent>_End").
CMU_EXPECTED = {}
for _s, _c in (("L", "Left"), ("R", "Right")):
    _h = _c.lower()[0]
    CMU_EXPECTED.update({
        f"Hips->{_s}HipJoint": "pelvis", f"{_s}HipJoint->{_c}Hip": "pelvis", f"{_c}Hip->{_c}Knee": "thigh",
        f"{_c}Knee->{_c}Ankle": "shank", f"{_c}Ankle->{_c}Toe": "foot", f"{_c}Toe->{_c}Toe_End": "toe",
        f"Chest2->{_c}Collar": "thorax", f"{_c}Collar->{_c}Shoulder": "clavicle",
        f"{_c}Shoulder->{_c}Elbow": "upper_arm", f"{_c}Elbow->{_c}Wrist": "forearm", f"{_c}Wrist->{_h}hand": "hand",
        f"{_h}hand->{_s}Fingers": "hand", f"{_s}Fingers->{_s}Fingers_End": "finger", f"{_c}Wrist->{_s}Thumb": "hand",
        f"{_s}Thumb->{_s}Thumb_End": "finger",
    })
CMU_EXPECTED.update({
    "Hips->lowerback": "pelvis", "lowerback->Chest": "abdomen", "Chest->Chest2": "thorax",
    "Chest2->lowerneck": "thorax", "lowerneck->Neck": "head_neck", "Neck->Head": "head_neck",
    "Head->Head_End": "head_neck",
})

GAMES_EXPECTED = {
    "RootJoint->pelvis_lowerback": "pelvis", "pelvis_lowerback->lowerback_torso": "abdomen",
    "lowerback_torso->torso_head": "thorax", "torso_head->torso_head_End": "head_neck",
}
for _s in "lr":
    GAMES_EXPECTED.update({
        f"RootJoint->{_s}Hip": "pelvis", f"{_s}Hip->{_s}Knee": "thigh", f"{_s}Knee->{_s}Ankle": "shank",
        f"{_s}Ankle->{_s}ToeJoint": "foot", f"{_s}ToeJoint->{_s}ToeJoint_End": "toe",
        f"lowerback_torso->{_s}Torso_Clavicle": "thorax", f"{_s}Torso_Clavicle->{_s}Shoulder": "clavicle",
        f"{_s}Shoulder->{_s}Elbow": "upper_arm", f"{_s}Elbow->{_s}Wrist": "forearm",
        f"{_s}Wrist->{_s}Wrist_End": "hand",
    })


def test_mixamo_names_get_their_segments():
    seg = _segments_by_bone(mixamo_skeleton())
    p = "mixamorig:"
    for side in ("Left", "Right"):
        assert seg[f"{p}Hips->{p}{side}UpLeg"] == "pelvis"
        assert seg[f"{p}{side}UpLeg->{p}{side}Leg"] == "thigh"
        assert seg[f"{p}{side}Leg->{p}{side}Foot"] == "shank"
        assert seg[f"{p}{side}Foot->{p}{side}ToeBase"] == "foot"
        assert seg[f"{p}{side}ToeBase->{p}{side}Toe_End"] == "toe"
        assert seg[f"{p}Spine2->{p}{side}Shoulder"] == "thorax"
        assert seg[f"{p}{side}Shoulder->{p}{side}Arm"] == "clavicle"
        assert seg[f"{p}{side}Arm->{p}{side}ForeArm"] == "upper_arm"
        assert seg[f"{p}{side}ForeArm->{p}{side}Hand"] == "forearm"
        assert seg[f"{p}{side}Hand->{p}{side}HandIndex1"] == "hand"
        assert seg[f"{p}{side}HandIndex1->{p}{side}HandIndex2"] == "finger"
    assert seg[f"{p}Hips->{p}Spine"] == "pelvis"
    assert seg[f"{p}Spine->{p}Spine1"] == "abdomen"
    assert seg[f"{p}Spine1->{p}Spine2"] == "thorax"
    assert seg[f"{p}Spine2->{p}Neck"] == "thorax"
    assert seg[f"{p}Neck->{p}Head"] == "head_neck"
    assert seg[f"{p}Head->{p}HeadTop_End"] == "head_neck"


def test_lafan_names_get_their_segments():
    seg = _segments_by_bone(lafan_skeleton())
    for side in ("Left", "Right"):
        assert seg[f"Hips->{side}UpLeg"] == "pelvis"
        assert seg[f"{side}UpLeg->{side}Leg"] == "thigh"
        assert seg[f"{side}Leg->{side}Foot"] == "shank"
        assert seg[f"{side}Foot->{side}Toe"] == "foot"
        assert seg[f"{side}Toe->{side}Toe_End"] == "toe"
        assert seg[f"{side}Shoulder->{side}Arm"] == "clavicle"
        assert seg[f"{side}Arm->{side}ForeArm"] == "upper_arm"
        assert seg[f"{side}ForeArm->{side}Hand"] == "forearm"
        assert seg[f"{side}Hand->{side}Hand_End"] == "hand"
    assert [seg[b] for b in ("Hips->Spine", "Spine->Spine1", "Spine1->Spine2", "Spine2->Neck")] == \
        ["pelvis", "abdomen", "abdomen", "thorax"]
    assert seg["Neck->Head"] == "head_neck" and seg["Head->Head_End"] == "head_neck"


def _flat_skeleton(spec) -> Skeleton:
    """[(name, parent name or None, offset)] → Skeleton; names ending in _End are End Sites."""
    names = [n for n, _, _ in spec]
    return Skeleton(tuple(names), np.array([names.index(p) if p else -1 for _, p, _ in spec]),
                    np.array([o for _, _, o in spec], dtype=np.float64), np.array([n.endswith("_End") for n in names]))


def test_unreal_asf_and_biped_names_get_their_segments():
    # One side only; a floor-level "root" above the pelvis is no body part (Unreal).
    unreal = _flat_skeleton([
        ("root", None, (0, 0, 0)), ("pelvis", "root", (0, 1, 0)), ("spine_01", "pelvis", (0, .1, 0)),
        ("spine_02", "spine_01", (0, .15, 0)), ("spine_03", "spine_02", (0, .15, 0)),
        ("neck_01", "spine_03", (0, .15, 0)), ("head", "neck_01", (0, .1, 0)), ("head_End", "head", (0, .2, 0)),
        ("clavicle_l", "spine_03", (.05, .1, 0)),
        ("upperarm_l", "clavicle_l", (.15, 0, 0)), ("upperarm_twist_01_l", "upperarm_l", (.1, 0, 0)),
        ("upperarm_twist_01_l_End", "upperarm_twist_01_l", (.05, 0, 0)), ("lowerarm_l", "upperarm_l", (.28, 0, 0)),
        ("hand_l", "lowerarm_l", (.26, 0, 0)), ("hand_l_End", "hand_l", (.1, 0, 0)),
        ("thigh_l", "pelvis", (.1, -.05, 0)), ("calf_l", "thigh_l", (0, -.44, 0)),
        ("foot_l", "calf_l", (0, -.42, 0)), ("ball_l", "foot_l", (0, -.05, .12)),
        ("ball_l_End", "ball_l", (0, 0, .06))])
    seg = _segments_by_bone(unreal)
    assert seg["root->pelvis"] == "other"
    assert [seg[b] for b in ("pelvis->spine_01", "spine_01->spine_02", "spine_02->spine_03", "spine_03->neck_01",
                             "neck_01->head")] == ["pelvis", "abdomen", "thorax", "thorax", "head_neck"]
    assert [seg[b] for b in ("spine_03->clavicle_l", "clavicle_l->upperarm_l", "upperarm_l->upperarm_twist_01_l",
                             "upperarm_l->lowerarm_l", "lowerarm_l->hand_l", "hand_l->hand_l_End")] == \
        ["thorax", "clavicle", "other", "upper_arm", "forearm", "hand"]
    assert [seg[b] for b in ("pelvis->thigh_l", "thigh_l->calf_l", "calf_l->foot_l", "foot_l->ball_l",
                             "ball_l->ball_l_End")] == ["pelvis", "thigh", "shank", "foot", "toe"]
    asf = _flat_skeleton([
        ("root", None, (0, 0, 0)), ("lhipjoint", "root", (0, 0, 0)), ("lfemur", "lhipjoint", (.1, -.05, 0)),
        ("ltibia", "lfemur", (0, -.42, 0)), ("lfoot", "ltibia", (0, -.4, 0)), ("lfoot_End", "lfoot", (0, -.05, .12)),
        ("lowerback", "root", (0, 0, 0)), ("upperback", "lowerback", (0, .12, 0)), ("thorax", "upperback", (0, .12, 0)),
        ("lowerneck", "thorax", (0, .1, 0)), ("head", "lowerneck", (0, .08, 0)), ("head_End", "head", (0, .1, 0)),
        ("lclavicle", "thorax", (0, 0, 0)), ("lhumerus", "lclavicle", (.18, .05, 0)),
        ("lradius", "lhumerus", (.26, 0, 0)), ("lwrist", "lradius", (.2, 0, 0)),
        ("lhand", "lwrist", (.05, 0, 0)), ("lhand_End", "lhand", (.05, 0, 0))])
    seg = _segments_by_bone(asf)
    assert [seg[b] for b in ("lhipjoint->lfemur", "lfemur->ltibia", "ltibia->lfoot", "lfoot->lfoot_End")] == \
        ["pelvis", "thigh", "shank", "foot"]
    assert [seg[b] for b in ("lowerback->upperback", "upperback->thorax", "thorax->lowerneck", "lowerneck->head")] == \
        ["abdomen", "thorax", "thorax", "head_neck"]
    assert [seg[b] for b in ("lclavicle->lhumerus", "lhumerus->lradius", "lradius->lwrist", "lwrist->lhand")] == \
        ["clavicle", "upper_arm", "forearm", "hand"]
    biped = _flat_skeleton([
        ("Bip01", None, (0, 1, 0)), ("Bip01 Pelvis", "Bip01", (0, 0, 0)), ("Bip01 Spine", "Bip01 Pelvis", (0, .1, 0)),
        ("Bip01 Neck", "Bip01 Spine", (0, .4, 0)), ("Bip01 Head", "Bip01 Neck", (0, .1, 0)),
        ("Bip01 R Clavicle", "Bip01 Neck", (-.05, 0, 0)), ("Bip01 R UpperArm", "Bip01 R Clavicle", (-.15, 0, 0)),
        ("Bip01 R Forearm", "Bip01 R UpperArm", (-.28, 0, 0)), ("Bip01 R Hand", "Bip01 R Forearm", (-.26, 0, 0)),
        ("Bip01 R Finger0", "Bip01 R Hand", (-.05, 0, 0)), ("Bip01 R Finger0_End", "Bip01 R Finger0", (-.03, 0, 0)),
        ("Bip01 R Thigh", "Bip01 Pelvis", (-.1, -.05, 0)), ("Bip01 R Calf", "Bip01 R Thigh", (0, -.44, 0)),
        ("Bip01 R Foot", "Bip01 R Calf", (0, -.42, 0)), ("Bip01 R Foot_End", "Bip01 R Foot", (0, -.05, .12))])
    body = build_body(biped)
    got = dict(zip(body.bone_names, zip(body.segment, body.side, strict=True), strict=True))
    assert got["Bip01 R Clavicle->Bip01 R UpperArm"] == ("clavicle", "R")
    assert got["Bip01 R UpperArm->Bip01 R Forearm"] == ("upper_arm", "R")
    assert got["Bip01 R Hand->Bip01 R Finger0"] == ("hand", "R")
    assert got["Bip01 R Thigh->Bip01 R Calf"] == ("thigh", "R")
    assert got["Bip01 R Calf->Bip01 R Foot"] == ("shank", "R")
    assert got["Bip01 Pelvis->Bip01 Spine"] == ("pelvis", "")
    assert body.mass_kg.sum() == pytest.approx(75.0, rel=1e-13)


def test_cmu_and_games105_bones_all_get_sensible_segments(games105_30fps, cmu131_30fps):
    for group, expected in ((cmu131_30fps, CMU_EXPECTED), (games105_30fps, GAMES_EXPECTED)):
        got = _segments_by_bone(group.skeleton)
        assert got == expected


def test_sides_are_detected_for_every_limb_bone(games105_30fps, cmu131_30fps):
    for sk in (games105_30fps.skeleton, cmu131_30fps.skeleton, mixamo_skeleton(), lafan_skeleton()):
        segments, sides = classify_bones(sk)
        body = build_body(sk)
        for name, seg, side in zip(body.bone_names, segments, sides, strict=True):
            if seg in ("thigh", "shank", "foot", "upper_arm", "forearm", "hand", "clavicle"):
                child = name.split("->")[1].split(":")[-1]
                expected = "L" if child[0] in "lL" else "R"
                assert side == expected, name


# --- Masses, radii, inertia ----------------------------------------------------------------------------------------


def _all_skeletons(games105_30fps, cmu131_30fps):
    return {"cmu": cmu131_30fps.skeleton, "games105": games105_30fps.skeleton, "mixamo": mixamo_skeleton(),
            "lafan": lafan_skeleton()}


@pytest.mark.parametrize("table", TABLES)
def test_masses_sum_to_total_for_all_tables_and_styles(table, games105_30fps, cmu131_30fps):
    for style, sk in _all_skeletons(games105_30fps, cmu131_30fps).items():
        for total in (75.0, 52.3, 110.0):
            body = build_body(sk, mass_kg=total, table=table)
            assert body.mass_kg.sum() == pytest.approx(total, rel=1e-13), style
            assert math.fsum(body.mass_kg) == pytest.approx(total, rel=1e-13), style
            assert np.all(body.mass_kg >= 0)
            zero = body.length_m < 1e-6
            assert np.all(body.mass_kg[zero] == 0) and np.all(body.mass_kg[~zero] > 0), style
            assert np.all(body.radius_m[zero] == 0)
            unknown = np.isin(body.segment, UNKNOWN_SEGMENTS)
            assert body.mass_kg[unknown].sum() < 0.05 * total, style


@given(total=st.floats(30.0, 200.0), table=st.sampled_from(TABLES), style=st.sampled_from(["mixamo", "lafan"]))
@settings(max_examples=40, deadline=None)
def test_masses_sum_exactly_and_scale_with_total(total, table, style):
    sk = mixamo_skeleton() if style == "mixamo" else lafan_skeleton()
    body = build_body(sk, mass_kg=total, table=table)
    assert math.isclose(body.mass_kg.sum(), total, rel_tol=1e-13)
    ref = build_body(sk, mass_kg=75.0, table=table)
    np.testing.assert_allclose(body.mass_kg, ref.mass_kg * total / 75.0, rtol=1e-12)


@pytest.mark.parametrize("table", TABLES)
def test_segment_mass_ratios_follow_plagenhoef(table, games105_30fps):
    body = build_body(games105_30fps.skeleton, table=table)
    pct = PLAGENHOEF_MASS_PCT[table]
    seg = np.array(body.segment)
    side = np.array(body.side)

    def mass(s, sd=None):
        sel = seg == s if sd is None else (seg == s) & (side == sd)
        return body.mass_kg[sel].sum()

    for sd in "LR":
        assert mass("thigh", sd) / mass("shank", sd) == pytest.approx(pct["thigh"] / pct["shank"], rel=1e-12)
        assert mass("upper_arm", sd) / mass("hand", sd) == pytest.approx(pct["upper_arm"] / pct["hand"], rel=1e-12)
    assert mass("thorax") / mass("abdomen") == pytest.approx(pct["thorax"] / pct["abdomen"], rel=1e-12)
    assert mass("pelvis") / mass("head_neck") == pytest.approx(pct["pelvis"] / pct["head_neck"], rel=1e-12)
    # Every Plagenhoef segment is present, so the known bones share (total − unknown bones) in the table's ratios.
    known = body.total_mass_kg - body.mass_kg[np.isin(seg, UNKNOWN_SEGMENTS)].sum()
    pct_sum = sum(v * (2 if s in ("upper_arm", "forearm", "hand", "thigh", "shank", "foot") else 1)
                  for s, v in pct.items())
    assert mass("thigh", "L") == pytest.approx(known * pct["thigh"] / pct_sum, rel=1e-12)


# METHOD.md §3 (Plagenhoef 1983), typed in here independently of the module's constants: thigh, shank, upper arm,
# thorax, abdomen in % of body mass.
METHOD_TABLE = {"male": (10.50, 4.75, 3.25, 20.10, 13.06), "female": (11.75, 5.35, 2.90, 17.02, 12.24),
                "average": (11.125, 5.05, 3.075, 18.56, 12.65)}


@pytest.mark.parametrize("table", TABLES)
def test_masses_match_the_method_md_table(table, cmu131_30fps):
    body = build_body(cmu131_30fps.skeleton, table=table)
    seg, side = np.array(body.segment), np.array(body.side)
    thigh, shank, upper_arm, thorax, abdomen = METHOD_TABLE[table]
    left = side == "L"
    m = {s: body.mass_kg[(seg == s) & (left if s in ("thigh", "shank", "upper_arm") else True)].sum()
         for s in ("thigh", "shank", "upper_arm", "thorax", "abdomen")}
    assert m["shank"] / m["thigh"] == pytest.approx(shank / thigh, rel=1e-12)
    assert m["upper_arm"] / m["thigh"] == pytest.approx(upper_arm / thigh, rel=1e-12)
    assert m["thorax"] / m["abdomen"] == pytest.approx(thorax / abdomen, rel=1e-12)
    # the known segments share what the few small unknown bones (toes, fingers, clavicles) leave: ~1 % of the body
    assert m["thigh"] / 75.0 == pytest.approx(thigh / 100, rel=0.02)


def test_female_table_moves_mass_from_thorax_to_pelvis(games105_30fps):
    male, female = (build_body(games105_30fps.skeleton, table=t) for t in ("male", "female"))
    seg = np.array(male.segment)
    assert female.mass_kg[seg == "pelvis"].sum() > male.mass_kg[seg == "pelvis"].sum()
    assert female.mass_kg[seg == "thorax"].sum() < male.mass_kg[seg == "thorax"].sum()


def test_segment_split_over_bones_by_length():
    # Mixamo's thorax (Spine1, Spine2, shoulder bases) and head+neck span several bones: shares follow length.
    sk = mixamo_skeleton()
    body = build_body(sk)
    seg = np.array(body.segment)
    for s in ("head_neck", "thorax"):
        sel = seg == s
        assert sel.sum() >= 2
        np.testing.assert_allclose(body.mass_kg[sel] / body.length_m[sel],
                                   body.mass_kg[sel][0] / body.length_m[sel][0], rtol=1e-12)


def test_missing_segment_passes_its_mass_on():
    # Arms that end at the wrist have no hand bone: the forearm takes the hand's share too.
    sk = lafan_skeleton()
    keep = [j for j, n in enumerate(sk.names) if "Hand" not in n]
    remap = {old: new for new, old in enumerate(keep)}
    names = [sk.names[j] for j in keep]
    parents = [remap.get(int(sk.parents[j]), -1) for j in keep]
    offsets = list(sk.offsets[keep])
    is_end = list(sk.is_end_site[keep])
    for side, s in (("Left", 1), ("Right", -1)):  # an End Site of hand length closes each forearm
        names.append(f"{side}ForeArm_End")
        parents.append(names.index(f"{side}ForeArm"))
        offsets.append(np.array([s * 0.25, 0.0, 0.0]))
        is_end.append(True)
    handless = Skeleton(tuple(names), np.array(parents), np.array(offsets), np.array(is_end))
    full, cut = build_body(sk), build_body(handless)
    assert "hand" not in cut.segment and cut.segment[cut.bone_names.index("LeftForeArm->LeftForeArm_End")] == "forearm"
    assert cut.mass_kg.sum() == pytest.approx(75.0, rel=1e-13)

    def mass(body, bone):
        return body.mass_kg[body.bone_names.index(bone)]

    forearm_and_hand = mass(full, "LeftForeArm->LeftHand") + mass(full, "LeftHand->LeftHand_End")
    assert mass(cut, "LeftForeArm->LeftForeArm_End") == pytest.approx(forearm_and_hand, rel=1e-12)
    assert mass(cut, "LeftUpLeg->LeftLeg") == pytest.approx(mass(full, "LeftUpLeg->LeftLeg"), rel=1e-12)


def test_cylinder_radius_and_inertia(games105_30fps):
    body = build_body(games105_30fps.skeleton)
    m, h, r = body.mass_kg, body.length_m, body.radius_m
    # estimate (a): the cylinder's mass at Dempster density is the bone's mass
    np.testing.assert_allclose(body.density_kg_m3 * np.pi * r**2 * h, m, rtol=1e-12)
    i_t = m * (3 * r**2 + h**2) / 12
    np.testing.assert_allclose(body.inertia_local[:, 0, 0], i_t, rtol=1e-12)
    np.testing.assert_allclose(body.inertia_local[:, 1, 1], i_t, rtol=1e-12)
    np.testing.assert_allclose(body.inertia_local[:, 2, 2], m * r**2 / 2, rtol=1e-12)
    off_diag = body.inertia_local * (1 - np.eye(3))
    assert np.all(off_diag == 0)
    thigh = body.bone_names.index("lHip->lKnee")
    # 75 kg male: Plagenhoef's 10.5 % thigh scaled by the known-bone budget, ρ = 1.05 kg/L, h = 0.41 m.
    assert 7.5 < m[thigh] < 7.9 and 0.07 < r[thigh] < 0.08
    assert body.com_fraction[thigh] == pytest.approx(0.433)


def test_bone_rest_rotation_takes_z_to_the_bone(games105_30fps, cmu131_30fps):
    for sk in (games105_30fps.skeleton, cmu131_30fps.skeleton, mixamo_skeleton()):
        body = build_body(sk)
        rot = body.bone_rest_rot
        np.testing.assert_allclose(rot @ np.swapaxes(rot, 1, 2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
        np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
        off = np.asarray(sk.offsets)[body.child_joint]
        ok = body.length_m > 1e-6
        np.testing.assert_allclose(rot[ok, :, 2], off[ok] / body.length_m[ok, None], atol=1e-12)
    # straight down −z: the antiparallel case
    down = build_body(Skeleton(("a", "b"), np.array([-1, 0]), np.array([[0, 0, 0], [0, 0, -0.3]]),
                               np.array([False, True])))
    np.testing.assert_allclose(down.bone_rest_rot[0] @ [0, 0, 1], [0, 0, -1], atol=1e-12)


def test_joint_weights_and_table(games105_30fps):
    sk = games105_30fps.skeleton
    body = build_body(sk)
    w = joint_weights(body, sk)
    assert w.shape == (len(sk.names),)
    assert w.sum() == pytest.approx(75.0, rel=1e-13)
    assert np.all(w[sk.is_end_site] == 0)
    knee = sk.names.index("lKnee")
    assert w[knee] == body.mass_kg[body.bone_names.index("lKnee->lAnkle")]
    root = sk.names.index("RootJoint")
    assert w[root] == pytest.approx(body.mass_kg[body.parent_joint == root].sum())
    rows = body_table(body, sk)
    assert len(rows) == len(sk.names) - 1
    assert set(rows[0]) >= {"bone", "segment", "mass_kg", "length_m", "radius_m"}
    assert sum(r["mass_kg"] for r in rows) == pytest.approx(75.0)


def test_bad_arguments_are_clear_errors():
    sk = lafan_skeleton()
    with pytest.raises(ValueError, match="unknown body table"):
        build_body(sk, table="child")
    with pytest.raises(ValueError, match="must be > 0"):
        build_body(sk, mass_kg=0.0)
    body = build_body(sk)
    group = _rigid_group(sk, body, np.zeros(3), 0.0, np.zeros(3), n_frames=4)
    with pytest.raises(ValueError, match="unknown momentum method"):
        compute_momentum(group, body, method="forward")
    group.clip_ranges = np.array([[0, 3]])
    with pytest.raises(ValueError, match="do not tile"):
        compute_momentum(group, body)
    other = build_body(mixamo_skeleton())
    group.clip_ranges = np.array([[0, 4]])
    with pytest.raises(ValueError, match="joints"):
        compute_momentum(group, other)


# --- Momentum: analytic cases -------------------------------------------------------------------------------------


def _posed(sk: Skeleton, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random pose: world positions [J,3] and rotations [J,3,3]."""
    rng = np.random.default_rng(seed)
    quat = Rotation.from_rotvec(rng.normal(0, 0.6, (len(sk.names), 3))).as_quat()
    pos, rot = forward_kinematics(sk.parents, sk.offsets, quat[None], np.array([[0.3, 1.0, -0.2]]))
    return pos[0], rot[0]


def _body_com(body: Body, pos: np.ndarray) -> np.ndarray:
    c = pos[body.parent_joint] + body.com_fraction[:, None] * (pos[body.child_joint] - pos[body.parent_joint])
    return (body.mass_kg[:, None] * c).sum(0) / body.mass_kg.sum()


def _rigid_group(sk, body, axis, rate, velocity, n_frames=9, dt=1 / 30, seed=0):
    """The random pose moving rigidly: spinning at `rate` rad/s about `axis` through its COM while the COM moves at
    `velocity` m/s."""
    pos0, rot0 = _posed(sk, seed)
    c0 = _body_com(body, pos0)
    t = np.arange(n_frames) * dt
    axis = np.asarray(axis, dtype=np.float64)
    spin = Rotation.from_rotvec(axis[None] * rate * t[:, None]).as_matrix()  # [F,3,3]
    pos = c0 + velocity * t[:, None, None] + np.einsum("fij,kj->fki", spin, pos0 - c0)
    rot = spin[:, None] @ rot0[None]
    return SimpleNamespace(skeleton=sk, world_pos_m=pos, world_rot=rot, clip_ranges=np.array([[0, n_frames]]),
                           dt_s=dt)


@given(vel=st.lists(st.floats(-5, 5), min_size=3, max_size=3), seed=st.integers(0, 1000),
       method=st.sampled_from(["central", "report"]))
@settings(max_examples=25, deadline=None)
def test_rigid_translation_gives_p_equal_mv_and_no_angular_momentum(vel, seed, method):
    sk = lafan_skeleton()
    body = build_body(sk)
    v = np.array(vel)
    group = _rigid_group(sk, body, [0, 1, 0], 0.0, v, seed=seed)
    mo = compute_momentum(group, body, method=method)
    np.testing.assert_allclose(mo.linear, np.broadcast_to(75.0 * v, mo.linear.shape), atol=1e-9)
    np.testing.assert_allclose(mo.com_vel_m_s, np.broadcast_to(v, mo.com_vel_m_s.shape), atol=1e-11)
    np.testing.assert_allclose(mo.angular, 0.0, atol=1e-9)
    np.testing.assert_allclose(mo.com_m[0], _body_com(body, group.world_pos_m[0]), atol=1e-12)


def _cylinder_moment_about_vertical(body, rot_frame):
    """Σ over bones of each cylinder's moment of inertia about a vertical axis through its own COM (scalar form:
    I_t sin²θ + I_z cos²θ, θ = angle between the bone and the vertical)."""
    u = (rot_frame[body.parent_joint] @ body.bone_rest_rot)[:, :, 2]  # bone axes in world
    cos2 = u[:, 1] ** 2
    i_t, i_z = body.inertia_local[:, 0, 0], body.inertia_local[:, 2, 2]
    return float((i_t * (1 - cos2) + i_z * cos2).sum())


@pytest.mark.parametrize("rate", [0.5, 3.0, -7.0])
def test_spin_about_vertical_gives_summed_inertia_times_rate(rate):
    sk = mixamo_skeleton()
    body = build_body(sk)
    dt = 1 / 30
    group = _rigid_group(sk, body, [0, 1, 0], rate, np.array([0.4, 0.0, 1.1]), n_frames=7, dt=dt, seed=3)
    mo = compute_momentum(group, body)
    for f in range(1, 6):  # interior frames: central differences
        pos, rot = group.world_pos_m[f], group.world_rot[f]
        c_i = pos[body.parent_joint] + body.com_fraction[:, None] * (pos[body.child_joint] - pos[body.parent_joint])
        d = c_i - mo.com_m[f]
        orbital = float((body.mass_kg * (d[:, 0] ** 2 + d[:, 2] ** 2)).sum())  # parallel axis: m d⊥²
        spin = _cylinder_moment_about_vertical(body, rot)
        # A central difference of a point on a circle is its velocity times sinc(ωΔt); the log map is exact.
        expected = (spin + orbital * np.sin(rate * dt) / (rate * dt)) * rate
        assert mo.angular[f, 1] == pytest.approx(expected, rel=1e-9)
        assert orbital > 5 * spin  # the parallel-axis term matters: a test without it would fail
    np.testing.assert_allclose(mo.linear, np.broadcast_to(75.0 * np.array([0.4, 0.0, 1.1]), (7, 3)), atol=1e-9)
    # The report's variant: each bone about its own COM, no orbital term, exact with backward differences.
    rep = compute_momentum(group, body, method="report")
    for f in range(7):
        assert rep.angular[f, 1] == pytest.approx(_cylinder_moment_about_vertical(body, group.world_rot[f]) * rate,
                                                  rel=1e-9)


@given(axis=st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(lambda a: np.linalg.norm(a) > 0.1),
       rate=st.floats(-8, 8).filter(lambda r: abs(r) > 0.05), seed=st.integers(0, 1000))
@settings(max_examples=25, deadline=None)
def test_rigid_spin_about_any_axis_matches_inertia_tensor(axis, rate, seed):
    sk = lafan_skeleton()
    body = build_body(sk, table="female")
    dt = 1 / 60
    n = np.asarray(axis) / np.linalg.norm(axis)
    group = _rigid_group(sk, body, n, rate, np.zeros(3), n_frames=5, dt=dt, seed=seed)
    mo = compute_momentum(group, body)
    rep = compute_momentum(group, body, method="report")
    omega = n * rate
    for f in range(5):
        pos, rot = group.world_pos_m[f], group.world_rot[f]
        r_b = rot[body.parent_joint] @ body.bone_rest_rot
        i_spin = (r_b @ body.inertia_local @ np.swapaxes(r_b, 1, 2)).sum(0)
        c_i = pos[body.parent_joint] + body.com_fraction[:, None] * (pos[body.child_joint] - pos[body.parent_joint])
        d = c_i - mo.com_m[f]
        i_orb = (body.mass_kg[:, None, None] * ((d**2).sum(1)[:, None, None] * np.eye(3) - d[:, :, None] * d[:, None])
                 ).sum(0)
        np.testing.assert_allclose(rep.angular[f], i_spin @ omega, rtol=1e-9, atol=1e-12)
        if 0 < f < 4:
            expected = i_spin @ omega + np.sin(rate * dt) / (rate * dt) * (i_orb @ omega)
            np.testing.assert_allclose(mo.angular[f], expected, rtol=1e-9, atol=1e-12)
        else:  # one-sided at the clip ends: first-order accurate
            np.testing.assert_allclose(mo.angular[f], (i_spin + i_orb) @ omega,
                                       atol=abs(rate) * dt * np.linalg.norm(i_orb) * abs(rate))


def _smooth_motion(sk: Skeleton, n_frames=40, dt=1 / 30, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) * dt
    amp, freq, phase = rng.normal(0, 0.5, (3, len(sk.names), 3))
    rotvec = amp * np.sin(2 * np.pi * np.abs(freq) * t[:, None, None] + phase)
    quat = Rotation.from_rotvec(rotvec.reshape(-1, 3)).as_quat().reshape(n_frames, -1, 4)
    root = np.stack([1.3 * t, 1.0 + 0.05 * np.sin(6 * t), 0.2 * t**2], axis=1)
    return forward_kinematics(sk.parents, sk.offsets, quat, root)


def _mirrored(group):
    from mgcore.physics.body import derivative_kinematics

    sk = group.skeleton
    msk = Skeleton(sk.names, sk.parents, sk.offsets @ MIRROR, sk.is_end_site)
    pos, rot = derivative_kinematics(group)  # what compute_momentum differentiates (the low-passed signals)
    return SimpleNamespace(skeleton=msk, world_pos_m=pos @ MIRROR, world_rot=MIRROR @ rot @ MIRROR,
                           clip_ranges=group.clip_ranges, dt_s=group.dt_s)


def _check_mirror(group):
    body = build_body(group.skeleton)
    mg = _mirrored(group)
    mbody = build_body(mg.skeleton)
    np.testing.assert_array_equal(mbody.mass_kg, body.mass_kg)
    for method in ("central", "report"):
        a, b = compute_momentum(group, body, method), compute_momentum(mg, mbody, method)
        scale = np.abs(a.linear).max()
        np.testing.assert_allclose(b.linear, a.linear @ MIRROR, atol=1e-9 * scale)
        np.testing.assert_allclose(b.com_m, a.com_m @ MIRROR, atol=1e-12)
        # L is an axial vector: under x → −x it becomes −M L, so L_x stays and L_y, L_z flip.
        ang_scale = np.abs(a.angular).max()
        np.testing.assert_allclose(b.angular, -(a.angular @ MIRROR), atol=1e-9 * ang_scale)
        assert np.abs(a.angular[:, 1:]).max() > 1e-3 * ang_scale  # something to flip


def test_mirrored_synthetic_clip_mirrors_p_and_l():
    sk = mixamo_skeleton()
    pos, rot = _smooth_motion(sk)
    _check_mirror(SimpleNamespace(skeleton=sk, world_pos_m=pos, world_rot=rot, clip_ranges=np.array([[0, 40]]),
                                  dt_s=1 / 30))


def test_mirrored_real_clips_mirror_p_and_l(games105_30fps):
    _check_mirror(games105_30fps)


def test_galilean_and_yaw_invariance():
    sk = lafan_skeleton()
    body = build_body(sk)
    pos, rot = _smooth_motion(sk, seed=5)
    dt = 1 / 30
    ranges = np.array([[0, 25], [25, 40]])
    base = compute_momentum(SimpleNamespace(world_pos_m=pos, world_rot=rot, clip_ranges=ranges, dt_s=dt), body)
    u = np.array([0.7, -0.2, 2.0])
    t = np.arange(len(pos)) * dt
    moving = compute_momentum(SimpleNamespace(world_pos_m=pos + u * t[:, None, None], world_rot=rot,
                                              clip_ranges=ranges, dt_s=dt), body)
    np.testing.assert_allclose(moving.linear, base.linear + 75.0 * u, atol=1e-9)
    np.testing.assert_allclose(moving.angular, base.angular, atol=1e-9)
    yaw = Rotation.from_euler("y", 1.1).as_matrix()
    turned = compute_momentum(SimpleNamespace(world_pos_m=pos @ yaw.T, world_rot=yaw @ rot, clip_ranges=ranges,
                                              dt_s=dt), body)
    np.testing.assert_allclose(turned.linear, base.linear @ yaw.T, atol=1e-9)
    np.testing.assert_allclose(turned.angular, base.angular @ yaw.T, atol=1e-9)


@pytest.mark.parametrize("method", ["central", "report"])
def test_differences_never_cross_clip_boundaries(method):
    sk = lafan_skeleton()
    body = build_body(sk)
    v1, v2 = np.array([1.0, 0.0, 0.5]), np.array([-2.0, 0.3, 0.0])
    a = _rigid_group(sk, body, [0, 1, 0], 0.0, v1, n_frames=6, seed=1)
    b = _rigid_group(sk, body, [0, 1, 0], 0.0, v2, n_frames=5, seed=2)
    # clip 2 starts 10 m away in another pose, and a one-frame clip 3 stands still
    one = _rigid_group(sk, body, [0, 1, 0], 0.0, np.zeros(3), n_frames=1, seed=4)
    group = SimpleNamespace(
        world_pos_m=np.concatenate([a.world_pos_m, b.world_pos_m + [10.0, 0, 0], one.world_pos_m]),
        world_rot=np.concatenate([a.world_rot, b.world_rot, one.world_rot]),
        clip_ranges=np.array([[0, 6], [6, 11], [11, 12]]), dt_s=a.dt_s)
    mo = compute_momentum(group, body, method=method)
    np.testing.assert_allclose(mo.linear[:6], np.broadcast_to(75.0 * v1, (6, 3)), atol=1e-9)
    np.testing.assert_allclose(mo.linear[6:11], np.broadcast_to(75.0 * v2, (5, 3)), atol=1e-9)
    np.testing.assert_allclose(mo.linear[11], 0.0, atol=1e-12)
    np.testing.assert_allclose(mo.angular, 0.0, atol=1e-9)  # poses differ between clips: crossing would spin


def test_report_variant_differs_from_central_on_real_motion(games105_30fps):
    body = build_body(games105_30fps.skeleton)
    central = compute_momentum(games105_30fps, body)
    report = compute_momentum(games105_30fps, body, method="report")
    # Same p up to the difference scheme; L without the orbital term is much smaller.
    rel = np.linalg.norm(report.linear - central.linear, axis=1).mean() / np.linalg.norm(central.linear, axis=1).mean()
    assert rel < 0.2
    assert np.linalg.norm(report.angular, axis=1).mean() < 0.5 * np.linalg.norm(central.angular, axis=1).mean()


# --- Real clips ----------------------------------------------------------------------------------------------------


def test_walking_linear_momentum_matches_mass_times_root_speed(games105_30fps):
    g = games105_30fps
    body = build_body(g.skeleton)
    mo = compute_momentum(g, body)
    checked = 0
    for name, (a, b) in zip(g.clip_names, g.clip_ranges, strict=True):
        if "walk" not in name and "run" not in name:
            continue
        root = g.world_pos_m[a:b, 0][:, [0, 2]]
        speed = np.linalg.norm(np.gradient(root, g.dt_s, axis=0), axis=1).mean()
        p = np.linalg.norm(mo.linear[a:b], axis=1).mean()
        assert p == pytest.approx(body.total_mass_kg * speed, rel=0.10), name
        checked += 1
    assert checked >= 4
    assert np.all(np.isfinite(mo.angular))


def test_stature_from_leg_length_matches_a_known_figure_and_real_clips(cmu131_30fps, games105_30fps):
    from mgcore.motion.synth import build_skeleton
    from mgcore.physics.body import estimate_stature_m

    # The synthetic figure is built 1.75 m tall: the Drillis–Contini leg ratio must recover it.
    assert estimate_stature_m(build_body(build_skeleton())) == pytest.approx(1.75, abs=0.03)
    for group in (cmu131_30fps, games105_30fps):
        assert 1.6 <= estimate_stature_m(build_body(group.skeleton)) <= 1.8


# --- Rotation log, forces and torques (METHOD.md §8) -------------------------------------------------------------


@given(seed=st.integers(0, 2**31 - 1), scale=st.sampled_from([1e-8, 1e-3, 0.1, 1.0, 2.5, 3.14159]))
@settings(max_examples=30, deadline=None)
def test_rotation_log_matches_scipy(seed, scale):
    from mgcore.physics.body import rotation_log

    rng = np.random.default_rng(seed)
    axis = rng.normal(size=(64, 3))
    rotvec = axis / np.linalg.norm(axis, axis=1, keepdims=True) * scale * rng.uniform(0.5, 1.0, (64, 1))
    mats = Rotation.from_rotvec(rotvec).as_matrix()
    np.testing.assert_allclose(rotation_log(mats), Rotation.from_matrix(mats).as_rotvec(), atol=1e-12)
    np.testing.assert_allclose(rotation_log(mats.reshape(8, 8, 3, 3)).reshape(64, 3), rotation_log(mats))


@pytest.mark.parametrize("vy0", [0.0, 2.0])
def test_grf_is_weight_at_rest_and_zero_in_free_fall(vy0):
    from mgcore.physics.body import GRAVITY_M_S2

    sk = lafan_skeleton()
    body = build_body(sk)
    still = _rigid_group(sk, body, [0, 1, 0], 0.0, np.zeros(3), n_frames=9, seed=2)
    mo = compute_momentum(still, body)
    np.testing.assert_allclose(mo.grf_n, np.broadcast_to([0.0, 75.0 * 9.81, 0.0], (9, 3)), atol=1e-9)
    np.testing.assert_allclose(mo.torque_n_m, 0.0, atol=1e-9)
    # A body thrown up (y = vy0 t − g t²/2): no ground force at any interior frame (central differences of a
    # parabola are exact). Spinning at a constant ω about a non-principal axis, its L turns with it: the torque is
    # Euler's ω × L (central differences shrink it by sinc(ωΔt)).
    fall = _rigid_group(sk, body, [0, 1, 0], 2.0, np.array([0.5, vy0, 0.0]), n_frames=12, seed=4)
    t = np.arange(12) * fall.dt_s
    fall.world_pos_m = fall.world_pos_m + (0.5 * GRAVITY_M_S2[None, None] * (t ** 2)[:, None, None])
    mo = compute_momentum(fall, body)
    np.testing.assert_allclose(mo.grf_n[2:-2], 0.0, atol=1e-6)
    omega = np.array([0.0, 2.0, 0.0])
    dt = fall.dt_s
    np.testing.assert_allclose(mo.torque_n_m[2:-2], np.sin(2.0 * dt) / (2.0 * dt) * np.cross(omega, mo.angular[2:-2]),
                               atol=1e-6)
    assert np.abs(mo.torque_n_m[2:-2]).max() > 1.0
    assert abs(mo.linear[-3, 1] - mo.linear[2, 1]) > 1.0  # it did fall


def test_mg_info_vertical_grf_averages_body_weight_on_cmu_walks(shared_bvh, capsys):
    import json

    from mgcore.cli import main

    walks = shared_bvh / "cmu-walks"
    if not walks.is_dir():
        pytest.skip(f"{walks} not found")
    assert main(["info", str(walks), "--json"]) == 0
    clips = json.loads(capsys.readouterr().out)["clips"]
    assert len(clips) == 12
    weight = 75.0 * 9.81
    for c in clips:
        assert c["trimmed_frames"] >= 1  # the converter's T-pose is gone (mgcore.motion.trim)
        assert abs(c["mean_vertical_grf_n"] - weight) <= 0.05 * weight, c["name"]
        # METHOD.md §8: walking peaks about 1.1-1.3 body weights; fast walks here reach ~1.55.
        assert 1.1 < c["peak_vertical_grf_body_weights"] < 1.8, c["name"]
