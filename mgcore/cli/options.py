"""The option groups the `mg` subcommands share, declared once, and `add_command` that gives a subcommand its groups.

    p = add_command(sub, "walk", help="...", description="...", options=("data", "graph"), run=run)

Groups: "data" (DIR and the loading options), "data-required" (DIR required), "database" (what changes a distance
database, with --max-memory), "database-inputs" (the same without it: commands that read a database), "graph"
(mode and thresholds, with force and torque, plus "database-inputs"), "thresholds" (mode and thresholds only, the
viewer's and recorder's starting values), "scale" (Dask / GPU builds), "session" (a walk session's seed, cache,
figure and walker options: `mg view`, `mg record`), "json".
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Iterable


def add_command(sub, name: str, *, help: str, description: str, options: Iterable[str] = ("data",),  # noqa: A002
                run: Callable[[argparse.Namespace], int], json_help: str | None = None) -> argparse.ArgumentParser:
    """The subcommand `name` with the shared option `groups` (in that order; see the module docstring) and `run`
    as its handler; `json_help` adds --json with that help. Returns the parser for the command's own options."""
    p = sub.add_parser(name, help=help, description=description)
    for group in options:
        GROUPS[group](p)
    if json_help is not None:
        p.add_argument("--json", action="store_true", help=json_help)
    p.set_defaults(func=run)
    return p


def add_data_args(parser: argparse.ArgumentParser, *, optional_dir: bool = True) -> None:
    """DIR plus the loading options every data-reading subcommand shares."""
    if optional_dir:
        parser.add_argument("dir", nargs="?", default=None, metavar="DIR",
                            help="BVH file or folder (searched recursively); default: the built-in data set")
    else:
        parser.add_argument("dir", metavar="DIR", help="BVH file or folder (searched recursively)")
    parser.add_argument("--fps", type=float, default=30.0,
                        help="working frame rate; every clip is resampled to it (0 keeps native rates "
                        "when they all agree; default 30, as in the report)")
    parser.add_argument("--scale", type=float, default=None,
                        help="metres per file unit, overriding the detection from rest-pose height")
    parser.add_argument("--group", type=int, default=None,
                        help="skeleton group id (default: the group with the most frames)")
    parser.add_argument("--body", choices=("male", "female", "average"), default="male", nargs="?", const="male",
                        help="Plagenhoef 1983 segment table (default male)")
    parser.add_argument("--mass", type=float, default=75.0, help="total body mass in kg (default 75)")
    parser.add_argument("--trim", choices=("auto", "none"), default="auto",
                        help="auto (default): drop converter artefacts at the clip ends (a T-pose or all-zero frame "
                        "followed by a jump) and repair isolated root teleports; none: keep every frame")
    parser.add_argument("--root-offset", choices=("replace", "add"), default="replace",
                        help="how position channels combine with OFFSET: replace (default; as Blender, PyMO and "
                        "MotionBuilder read them: the root channels are the absolute position) or add (OFFSET + "
                        "channels)")
    parser.add_argument("--group-by", choices=("names", "skeleton"), default="names",
                        help="names (default): one group per joint names and tree, other subjects' bone lengths "
                        "retargeted onto the group skeleton; skeleton: one group per bone-length set")
    parser.add_argument("--filter-hz", type=filter_hz_arg, default=6.0, metavar="HZ",
                        help="zero-lag Butterworth low-pass (Hz) of what momenta, forces and torques differentiate, "
                        "per clip at its native rate (METHOD.md §11; default 6, the gait standard); auto: Winter's "
                        "residual analysis per clip; 0: off (the raw capture)")
    if "--verbose" not in parser._option_string_actions:
        parser.add_argument("--verbose", action="store_true",
                            help="list every clip's warning (default: one line per kind of warning)")
    if "--force" not in parser._option_string_actions:
        parser.add_argument("--force", action="store_true",
                            help="accept a --scale that makes an implausible person, and overwrite outputs of "
                            "another kind")



_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[0-9]+)?)\s*([kmgt]?i?b?)\s*$", re.IGNORECASE)
_UNITS = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "kib": 1024, "m": 1e6, "mb": 1e6, "mib": 1024**2,
          "g": 1e9, "gb": 1e9, "gib": 1024**3, "t": 1e12, "tb": 1e12, "tib": 1024**4}


def filter_hz_arg(text: str) -> float | str:
    """argparse type of --filter-hz: a cutoff in Hz >= 0 or "auto" (mgcore.motion.filtering.check_filter_hz)."""
    from mgcore.motion.filtering import check_filter_hz

    try:
        return check_filter_hz(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("--filter-hz ")) from None


def parse_size(text: str) -> float:
    """'2GB', '500 MiB', '1e9' → bytes."""
    m = _SIZE.match(str(text))
    if not m or m.group(2).lower() not in _UNITS:
        raise argparse.ArgumentTypeError(f"not a memory size: {text!r} (e.g. 2GB, 512MiB)")
    value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value > 0:
        raise argparse.ArgumentTypeError(f"memory size must be > 0: {text!r}")
    return value


def add_db_args(p: argparse.ArgumentParser, *, memory: bool = True) -> None:
    """The options that change a distance database (shared by build, distance, export-sqlite)."""
    p.add_argument("--window", type=int, default=None,
                   help="window k in frames (default: the frame count nearest 1/3 s at the working fps)")
    p.add_argument("--weights", choices=("uniform", "mass"), default="uniform",
                   help="point-cloud joint weights: uniform, or the body segment masses (default uniform)")
    p.add_argument("--momentum-pairing", choices=("corresponding", "endpoints"), default="corresponding",
                   help="which frames the momentum, force and torque distances compare: corresponding (default: "
                   "RMS over the k frame pairs the blend pairs, after the window's alignment) or endpoints (the "
                   "report's reading: first frame of the A window against the last of the B window)")
    if memory:
        p.add_argument("--max-memory", type=parse_size, default=2e9, metavar="SIZE",
                       help="memory budget of the build: tiles and the candidate tables stay within it "
                       "(past it only the best candidates are kept and the caps tighten; default 2GB)")
    if "--cache" not in p._option_string_actions:
        p.add_argument("--cache", default=None, metavar="DIR",
                       help="cache folder (default: $MG_CACHE_DIR, else the user cache dir)")


# mgcore.database.distributed.DEFAULT_CONNECT_TIMEOUT_S (not imported: keeps --help fast)
DEFAULT_CONNECT_TIMEOUT_S = 10.0


def add_scale_args(parser: argparse.ArgumentParser) -> None:
    """--scheduler, --scheduler-timeout and --device for `mg build`."""
    parser.add_argument("--scheduler", default=None, metavar="ADDR",
                        help="build on Dask: tcp://HOST:PORT of a running `dask scheduler`, or local:N for a "
                        "LocalCluster of N worker processes (default: this process). Results are identical.")
    parser.add_argument("--scheduler-timeout", type=float, default=DEFAULT_CONNECT_TIMEOUT_S, metavar="S",
                        help=f"seconds to wait for the scheduler to answer (default {DEFAULT_CONNECT_TIMEOUT_S:g})")
    parser.add_argument("--device", default="cpu", metavar="DEV",
                        help="tile kernel device: cpu (numba, the default) or cuda / cuda:N (PyTorch on a CUDA "
                        "GPU); same candidates, fields within 1e-5 relative")



def add_graph_args(p: argparse.ArgumentParser, *, forces: bool = True) -> None:
    """Mode and thresholds (`forces`: also --grf and --torque), and the database options the graph is built
    from."""
    from mgcore.synthesis.graph import DEFAULT_ANG, DEFAULT_LIN, DEFAULT_PC, MODES

    p.add_argument("--mode", choices=MODES, default="hybrid",
                   help="pointcloud: D ≤ pc; momentum: lin ≤ lin and ang ≤ ang (momentum candidates, the local "
                   "minima of lin/10 + ang/1.5); hybrid: all three on the pointcloud candidates (default)")
    p.add_argument("--pc", type=float, default=DEFAULT_PC,
                   help=f"point-cloud distance threshold D in m² (default {DEFAULT_PC})")
    p.add_argument("--lin", type=float, default=DEFAULT_LIN,
                   help=f"linear momentum distance threshold in kg·m/s (default {DEFAULT_LIN})")
    p.add_argument("--ang", type=float, default=DEFAULT_ANG,
                   help=f"angular momentum distance threshold in kg·m²/s (default {DEFAULT_ANG})")
    if not forces:
        add_db_args(p, memory=False)
        return
    p.add_argument("--grf", type=float, default=None, metavar="N",
                   help="hybrid mode: also keep only transitions whose ground-reaction-force distance is ≤ N newtons "
                   "(default: no force filter)")
    p.add_argument("--torque", type=float, default=None, metavar="NM",
                   help="hybrid mode: also keep only transitions whose torque distance (about the COM) is ≤ NM N·m "
                   "(default: no torque filter)")
    add_db_args(p, memory=False)  # --window, --weights, --cache: the database the graph is built from


def add_thresholds(p: argparse.ArgumentParser) -> None:
    """Mode and thresholds at start (the viewer's sliders and the recorder's script can change them)."""
    add_graph_args(p, forces=False)


def add_session_args(p: argparse.ArgumentParser) -> None:
    """What a walk session (`mg view`, `mg record`) is made from besides the data: seed, cache, figure, walker."""
    p.add_argument("--seed", type=int, default=0, help="random walk seed (default 0)")
    p.add_argument("--no-cache", action="store_true", help="build the distance database in memory, not cached")
    p.add_argument("--figure", choices=("body", "stick"), default="body",
                   help="draw the body's capsules (default) or a stick figure: bones as lines, joints as dots")
    p.add_argument("--blend-tint", action="store_true", help="tint the character while a transition blend plays")
    add_control_args(p)


def add_control_args(p) -> None:
    """--min-transition-s and --no-cleanup: the walker's options, shared by `mg record` and `mg view` (as `mg walk`
    names them; --min-transition, the sweep's name, works too); --method and --momentum-weight."""
    p.add_argument("--min-transition-s", "--min-transition", dest="min_transition", type=float, default=1.0,
                   metavar="S",
                   help="minimum time between transitions, s (default 1.0; 0: a transition at any node)")
    p.add_argument("--no-cleanup", action="store_true", help="turn the footskate cleanup off (to compare)")
    p.add_argument("--method", choices=("graph", "matching"), default="graph",
                   help="what makes the frames: graph (the motion-graph walker, default) or matching (motion "
                   "matching, mgcore.synthesis.matching); switchable in the Control panel and by a script's "
                   "{\"method\": ...} action")
    p.add_argument("--momentum-weight", type=float, default=0.25, metavar="W",
                   help="matching: weight of the momentum features (default 0.25, chosen in docs/matching.md; 0: "
                   "classic matching)")


GROUPS: dict[str, Callable[[argparse.ArgumentParser], None]] = {
    "data": add_data_args,
    "data-required": lambda p: add_data_args(p, optional_dir=False),
    "database": add_db_args,
    "database-inputs": lambda p: add_db_args(p, memory=False),
    "graph": add_graph_args,
    "thresholds": add_thresholds,
    "scale": add_scale_args,
    "session": add_session_args,
}
