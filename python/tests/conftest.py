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


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test (restored after).

    The Ctrl-C tests deliver KeyboardInterrupt with `_thread.interrupt_main`, which does nothing
    when SIGINT is ignored, and a process started in the background by a non-interactive shell
    (`cmd &`, as CI runners and nohup jobs do) inherits SIGINT ignored, so Python never
    installs its handler there (found when such a CI run failed both tests)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture(autouse=True, scope="session")
def own_cache_folder(tmp_path_factory):
    """A user cache folder of this pytest run's own: the caches of reference, converge and
    compare never read a developer's, nor leave files there (the CLI's tests do the same)."""
    previous = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    yield
    if previous is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = previous
