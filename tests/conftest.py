"""Shared fixtures: reference data from tests/data, fixed-seed generators."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).parent / "data"


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)


def load_reference(name: str) -> dict:
    """One reference .npz from tests/data as a dict of arrays."""
    with np.load(DATA / f"{name}.npz") as data:
        return {key: data[key] for key in data.files}
