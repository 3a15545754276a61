"""Shared fixtures: the command-line program (built once per session, release, from this tree)."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """The gelcollapse binary of this tree: $GELCOLLAPSE_BIN (`make test` passes the one
    `cargo test` built, optimised as the test profile is), else `cargo build --release`."""
    given = os.environ.get("GELCOLLAPSE_BIN")
    if given:
        return pathlib.Path(given)
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--bin", "gelcollapse"], cwd=ROOT, check=True
    )
    return ROOT / "target" / "release" / "gelcollapse"
