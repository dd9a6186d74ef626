"""Shared fixtures: reference data from tests/data, fixed-seed generators."""

from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass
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


@dataclass(frozen=True)
class DemoRun:
    argv: list  # the command line run (without the program name)
    code: int  # its exit status
    folder: Path  # the folder it wrote
    stdout: str


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory) -> DemoRun:
    """The README's opening ``tangentkit demo -o tangentkit-demo`` command, run once per test session in a
    scratch folder at ``--size 64`` (the demo's ~0.5 M-triangle scene is the cost, not the map), shared
    by every test that checks what the demo writes."""
    from readme_commands import SMALL, opening_commands
    from tangentkit.cli.main import main

    argv = opening_commands()[0] + ["--size", SMALL]
    where = tmp_path_factory.mktemp("demo_run")
    out = io.StringIO()
    previous = os.getcwd()
    os.chdir(where)
    try:
        with contextlib.redirect_stdout(out):
            code = main(argv)
    finally:
        os.chdir(previous)
    return DemoRun(argv, code, where / argv[argv.index("-o") + 1], out.getvalue())
