"""Shared fixtures: the optional real-data tier and common helpers."""
import os
import pathlib

import pytest

_REPO = pathlib.Path(__file__).resolve().parents[1]


def _data_root() -> pathlib.Path:
    return pathlib.Path(os.environ.get("JAXSTAPLE_DATA", _REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def data_root() -> pathlib.Path:
    """Root of the real data (sequences/, color_names/); skips the test with the reason when absent."""
    root = _data_root()
    if not (root / "sequences").is_dir():
        pytest.skip(f"real-data tier: {root / 'sequences'} not found (set JAXSTAPLE_DATA to the data folder)")
    return root
