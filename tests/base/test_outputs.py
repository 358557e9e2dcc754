"""mgcore.base.outputs: the ledger of what mg wrote, and the output rule of mgcore.base.validate that asks it."""

from __future__ import annotations

import hashlib

import pytest

from mgcore.base import outputs
from mgcore.base.validate import ValidationError, check_output_file, check_own_folder

MOCAP = "HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 3 Xposition Yposition Zposition\n}\nMOTION\n" \
        "Frames: 1\nFrame Time: 0.033333\n0 0 0\n"


@pytest.fixture(autouse=True)
def own_ledger(tmp_path, monkeypatch):
    monkeypatch.setenv("MG_CACHE_DIR", str(tmp_path / "cache"))


def test_a_foreign_bvh_is_never_replaced_without_force(tmp_path):
    mine = tmp_path / "mine.bvh"
    mine.write_text(MOCAP)
    with pytest.raises(ValidationError, match=r"mine\.bvh: is a BVH file \(not an output of mg walk\).*--force"):
        check_output_file(mine, "bvh", option="--out", command="walk")
    assert check_output_file(mine, "bvh", option="--out", command="walk", force=True) == mine
    assert mine.read_text() == MOCAP


def test_the_same_commands_own_output_is_replaced_and_another_commands_is_not(tmp_path):
    walk = tmp_path / "walk.bvh"
    walk.write_text(MOCAP)
    outputs.remember(walk, "walk")
    assert outputs.written_by(walk) == "walk"
    assert check_output_file(walk, "bvh", command="walk") == walk
    with pytest.raises(ValidationError, match=r"mg walk's output, not mg path's"):
        check_output_file(walk, "bvh", command="path")
    walk.write_text(MOCAP + "\n")  # edited by the user: theirs now
    assert outputs.written_by(walk) is None
    with pytest.raises(ValidationError, match="not an output of mg walk"):
        check_output_file(walk, "bvh", command="walk")


def test_an_empty_file_may_be_replaced(tmp_path):
    empty = tmp_path / "new.bvh"
    empty.write_bytes(b"")
    assert check_output_file(empty, "bvh", command="walk") == empty


def test_a_folder_of_foreign_files_is_refused_force_or_not(tmp_path):
    folder = tmp_path / "clips"
    folder.mkdir()
    (folder / "walk_1.2.bvh").write_text(MOCAP)
    with pytest.raises(ValidationError, match=r"holds files mg synth did not write \(walk_1\.2\.bvh\)"):
        check_own_folder(folder, "synth")
    # the same bytes as the command would write, or the command's own earlier file: accepted
    same = {"walk_1.2.bvh": hashlib.sha256(MOCAP.encode()).hexdigest()}
    assert check_own_folder(folder, "synth", new_files=same) == folder
    outputs.remember(folder / "walk_1.2.bvh", "synth")
    assert check_own_folder(folder, "synth") == folder
    (folder / "README.md").write_text("mine")
    with pytest.raises(ValidationError, match="README.md"):
        check_own_folder(folder, "synth")


def test_an_unwritable_ledger_only_means_force_is_needed(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setenv("MG_CACHE_DIR", str(blocker))  # a file: the ledger cannot be written
    walk = tmp_path / "walk.bvh"
    walk.write_text(MOCAP)
    outputs.remember(walk, "walk")  # no error
    assert outputs.written_by(walk) is None
    with pytest.raises(ValidationError, match="--force"):
        check_output_file(walk, "bvh", command="walk")


def test_the_ledger_stays_bounded(tmp_path, monkeypatch):
    monkeypatch.setattr(outputs, "LEDGER_MAX", 3)
    files = []
    for k in range(5):
        f = tmp_path / f"w{k}.bvh"
        f.write_text(MOCAP + "\n" * k)
        outputs.remember(f, "walk")
        files.append(f)
    assert [outputs.written_by(f) for f in files] == [None, None, "walk", "walk", "walk"]
