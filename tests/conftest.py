"""Shared fixtures: where the real data lives, and skips with a reason when it is absent."""
from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def _data_dir(name: str) -> Path:
    folder = SHARED_DATA / name
    if not folder.is_dir():
        pytest.skip(f"real data not available: {folder} is missing (see ../shared/data/README.md)")
    return folder


@pytest.fixture(scope="session")
def casia_dir() -> Path:
    """CASIA-B subject 001, 90° view: six normal walks and the empty background clip."""
    return _data_dir("casia_b_090")


@pytest.fixture(scope="session")
def bandai_dir() -> Path:
    return _data_dir("bandai_walk")


@pytest.fixture(scope="session")
def xia_dir() -> Path:
    return _data_dir("xia_walk")


@pytest.fixture
def out_dir(tmp_path: Path) -> Path:
    """A fresh output folder whose path has a space and non-ASCII characters, as users' do."""
    folder = tmp_path / "out dir é"
    folder.mkdir()
    return folder
