"""`mg distance DIR --a CLIP:FRAME --b CLIP:FRAME`: one pair's distance, alignment and momentum distances."""

from __future__ import annotations

import argparse

from mgcore.cli.common import CLIError, load, print_json
from mgcore.cli.options import add_command


def register(sub) -> None:
    p = add_command(sub, "distance", help="one pair's point-cloud and momentum distances (for checking numbers)",
                    options=("data", "database-inputs"), run=run, description="""
        Compute, directly from the two windows, D (weighted mean squared distance after the optimal rotation
        about y and xz translation, m^2), theta (rad), x0, z0 (m) and the linear/angular momentum, force and
        torque distances of the transition A_i -> B_j. FRAME is a frame index within the clip at the working
        fps; CLIP is a clip name, file stem or index.""")
    p.add_argument("--a", required=True, metavar="CLIP:FRAME", help="the A frame i (window i..i+k-1)")
    p.add_argument("--b", required=True, metavar="CLIP:FRAME", help="the B frame j (window j-k+1..j)")
    p.add_argument("--json", action="store_true", help="print JSON")


def parse_ref(text: str) -> tuple[str, int]:
    clip, sep, frame = text.rpartition(":")
    if not sep or not clip:
        raise CLIError(f"expected CLIP:FRAME, got {text!r}")
    try:
        return clip, int(frame)
    except ValueError:
        raise CLIError(f"frame must be an integer in {text!r}") from None


def find_clip(result, clip: str):
    """(group, clip index) of a clip name, file stem, or integer index (over all groups, in load order)."""
    for g in result.groups:
        try:
            return g, g.clip_by_name(clip)
        except KeyError:
            pass
    if clip.isdigit():
        idx = int(clip)
        for g in result.groups:
            if idx < g.n_clips:
                return g, idx
            idx -= g.n_clips
    names = [n for g in result.groups for n in g.clip_names]
    raise CLIError(f"no clip {clip!r}; clips are: {', '.join(names)}")


def run(args: argparse.Namespace) -> int:
    from mgcore.database.distance import default_window, pair_distance, point_cloud_weights

    pipe = load(args)
    result = pipe.result
    (ca_name, fa), (cb_name, fb) = parse_ref(args.a), parse_ref(args.b)
    ga, ca = find_clip(result, ca_name)
    gb, cb = find_clip(result, cb_name)
    if ga is not gb:
        raise CLIError(f"clips {ga.clip_names[ca]!r} and {gb.clip_names[cb]!r} have different skeletons "
                       f"(groups {ga.id} and {gb.id}): no distance between them")
    g = ga
    k = default_window(g.fps) if args.window is None else args.window
    if k < 1:
        raise CLIError(f"--window must be >= 1, got {k}")
    refs = []
    for c, f, label in ((ca, fa, "--a"), (cb, fb, "--b")):
        start, stop = (int(x) for x in g.clip_ranges[c])
        if not 0 <= f < stop - start:
            raise CLIError(f"{label}: frame {f} outside clip {g.clip_names[c]!r} "
                           f"(0..{stop - start - 1} at {g.fps:g} fps)")
        refs.append(start + f)
    i, j = refs
    body, mom = pipe.body(g), pipe.momentum(g)
    try:
        weights = point_cloud_weights(g, args.weights, body)
    except ValueError as exc:
        raise CLIError(str(exc)) from None
    pairing = getattr(args, "momentum_pairing", "corresponding")
    res = pair_distance(g.world_pos_m[:, g.joint_mask], weights, g.clip_ranges, k, mom.linear, mom.angular, i, j,
                        force=mom.grf_n, torque=mom.torque_n_m, pairing=pairing)
    out = {
        "a": {"clip": g.clip_names[ca], "frame": fa, "group_frame": i},
        "b": {"clip": g.clip_names[cb], "frame": fb, "group_frame": j},
        "group": g.id, "fps": g.fps, "window": k, "weights": args.weights, "momentum_pairing": pairing,
        "scale_to_m": {"a": float(g.scale_to_m[ca]), "b": float(g.scale_to_m[cb])},
        "valid": res is not None,
    }
    if res is None:
        out["reason"] = (f"the A window {fa}..{fa + k - 1} or the B window {fb - k + 1}..{fb} runs past its clip "
                         f"(window {k} frames)")
        res = dict.fromkeys(("D", "theta", "x0", "z0", "lin", "ang", "force", "torque"))
    out.update({"D": res["D"], "theta": res["theta"], "x0": res["x0"], "z0": res["z0"],
                "linear_momentum_distance": res["lin"], "angular_momentum_distance": res["ang"],
                "force_distance": res["force"], "torque_distance": res["torque"]})
    if args.json:
        print_json(out)
        return 0
    if not out["valid"]:
        print(f"invalid pair: {out['reason']}")
        return 0
    print(f"{out['a']['clip']}:{fa} -> {out['b']['clip']}:{fb} (window {k}, {g.fps:g} fps, {args.weights} weights)")
    print(f"  D = {out['D']:.6g} m^2, theta = {out['theta']:.6g} rad, x0 = {out['x0']:.6g} m, z0 = {out['z0']:.6g} m")
    print(f"  linear momentum distance = {out['linear_momentum_distance']:.6g} kg m/s, "
          f"angular = {out['angular_momentum_distance']:.6g} kg m^2/s ({pairing} frames)")
    print(f"  force distance = {out['force_distance']:.6g} N, torque distance = {out['torque_distance']:.6g} N m")
    return 0
