"""Shared fixtures. Real-data tests use ../shared/data/bvh in place and skip, with the reason, when it is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SHARED_BVH = PROJECT_ROOT.parent / "shared" / "data" / "bvh"
FIXTURES = Path(__file__).resolve().parent / "fixtures"


@pytest.fixture(scope="session")
def shared_bvh() -> Path:
    """../shared/data/bvh (games105/, cmu131/), or skip: a fresh clone has no shared data; CI has it."""
    if not (SHARED_BVH / "games105").is_dir() or not (SHARED_BVH / "cmu131").is_dir():
        pytest.skip(f"real mocap clips not found at {SHARED_BVH} (they live beside the project in ../shared)")
    return SHARED_BVH


@pytest.fixture(scope="session")
def games105_30fps(shared_bvh):
    from mgcore.dataset import load_motions

    return load_motions(shared_bvh / "games105", fps=30).groups[0]


@pytest.fixture(scope="session")
def cmu131_30fps(shared_bvh):
    from mgcore.dataset import load_motions

    return load_motions(shared_bvh / "cmu131", fps=30).groups[0]
