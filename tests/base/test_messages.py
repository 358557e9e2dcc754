"""mgcore.base.messages: warning lines summarised one line per kind."""

from __future__ import annotations

from mgcore.base.messages import parse_warning, summarize_warnings


def _trim_line(name: str, n: int, jump: float) -> str:
    return (f"/data/cmu/{name}.bvh: dropped frame 0 of {n} (pose jump {jump:.1f}° mean per joint, 12× the clip's "
            "p99 step into the first captured frame) (converter artefacts; --trim none keeps them)")


def test_sixty_clips_one_line():
    lines = [_trim_line(f"{i:02d}_01", 300 + i, 15 + i / 10) for i in range(60)]
    (line,) = summarize_warnings(lines)
    assert line == ("60 clips: dropped frame 0 (converter artefacts; --trim none keeps them): 00_01, 01_01, 02_01, "
                    "03_01, ... (+56 more; --verbose lists every clip)")
    assert summarize_warnings(lines, verbose=True) == lines


def test_kinds_stay_apart_and_single_lines_stay_whole():
    a = [_trim_line("07_01", 317, 19.2), _trim_line("07_02", 330, 18.0)]
    other = ("/data/cmu/07_12.bvh: dropped frames 0-1 of 264 (all-zero frames, root jump 2.42 m into the first "
             "captured frame) (converter artefacts; --trim none keeps them)")
    group = "skeleton group 0 mixes 2 bone-length sets (bones differ by up to 14.0 %): clips are retargeted"
    out = summarize_warnings([a[0], other, a[1], group, group])
    assert out == ["2 clips: dropped frame 0 (converter artefacts; --trim none keeps them): 07_01, 07_02", other, group]


def test_numbers_of_the_clip_are_not_part_of_the_kind():
    a = parse_warning("/x/a.bvh: joint 'RThumb' translates by up to 3.1 mm; mg keeps its mean offset")
    b = parse_warning("/x/b.bvh: joint 'RThumb' translates by up to 12.7 mm; mg keeps its mean offset")
    assert a.kind == b.kind and (a.clip, b.clip) == ("a", "b")
    assert parse_warning("no path here: just words").clip == ""
