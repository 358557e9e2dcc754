"""mgcore.base.atomic: single files and whole folders appear complete or not at all; an interrupted write leaves the old
output intact and no temp files."""

from __future__ import annotations

import pytest

from mgcore.base.atomic import atomic_dir, atomic_path, atomic_write_text


def test_atomic_write_replaces_and_leaves_nothing_beside(tmp_path):
    target = tmp_path / "out.txt"
    atomic_write_text(target, "one")
    atomic_write_text(target, "two")
    assert target.read_text() == "two"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_atomic_path_failure_keeps_the_old_file(tmp_path):
    target = tmp_path / "out.txt"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def _fill(folder, names, text):
    for n in names:
        (folder / n).write_text(text)


def test_atomic_dir_creates_and_replaces_whole(tmp_path):
    out = tmp_path / "run"
    with atomic_dir(out) as tmp:
        assert tmp.parent == tmp_path and tmp != out and not out.exists()
        _fill(tmp, ["a.csv", "b.md"], "v1")
    assert sorted(p.name for p in out.iterdir()) == ["a.csv", "b.md"]
    with atomic_dir(out) as tmp:
        _fill(tmp, ["a.csv"], "v2")  # the new output has fewer files: none of the old ones may linger
    assert sorted(p.name for p in out.iterdir()) == ["a.csv"] and (out / "a.csv").read_text() == "v2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no temp or old folders left beside it
    assert (out.stat().st_mode & 0o777) == 0o755


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_atomic_dir_interrupted_keeps_the_old_output(tmp_path, exc):
    out = tmp_path / "run"
    out.mkdir()
    _fill(out, ["results.csv", "summary.md", "table.md"], "old")
    with pytest.raises(exc), atomic_dir(out) as tmp:
        _fill(tmp, ["results.csv"], "new, half written")
        raise exc()
    assert sorted(p.name for p in out.iterdir()) == ["results.csv", "summary.md", "table.md"]
    assert all(p.read_text() == "old" for p in out.iterdir())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_atomic_dir_interrupted_first_run_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt), atomic_dir(tmp_path / "run") as tmp:
        _fill(tmp, ["frame_00000.png"], "x")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_atomic_dir_survives_a_real_sigint(tmp_path):
    """Ctrl-C delivered as a signal to a process writing through atomic_dir: the old output is untouched."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.md").write_text("old")
    code = ("import sys, time; from mgcore.base.atomic import atomic_dir\n"
            f"with atomic_dir({str(out)!r}) as tmp:\n"
            "    (tmp / 'results.csv').write_text('new')\n"
            "    print('ready', flush=True)\n"
            "    time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=30) != 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.md"] and (out / "summary.md").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
