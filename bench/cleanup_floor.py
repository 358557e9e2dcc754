"""Foot skate on a fixed floor (METHOD.md §7): source clips raw and after footskate cleanup, and 5 walks of 60 s of the
default graph raw and cleaned, per data set; every frame scored on the floor of the source clip it came from.

    python bench/cleanup_floor.py [--data ../shared/data/bvh] [--sets cmu-walks,games105,cmu131,builtin]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mgcore.study.writeup import _cleanup_numbers


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default="../shared/data/bvh")
    p.add_argument("--sets", default="cmu-walks,games105,cmu131,builtin")
    a = p.parse_args()
    for name, c in _cleanup_numbers(Path(a.data), [s for s in a.sets.split(",") if s]).items():
        print(f"{name:10s} source {c['source']:.4f} m/s, source cleaned {c['source_clean']:.4f} m/s, walks raw "
              f"{c['raw']:.4f} m/s, walks cleaned {c['clean']:.4f} m/s ({100 * (c['clean'] / c['raw'] - 1):+.0f} %)")


if __name__ == "__main__":
    main()
