"""What the package's tests share: the command line built from the same
library (``FLOCKTUNE_BIN``, else the workspace's debug build), to compare
the package's runs with."""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs ``flocktune ARGS...``, returning the completed process (checked)."""
    binary = os.environ.get("FLOCKTUNE_BIN", str(ROOT / "target" / "debug" / "flocktune"))
    if not os.path.exists(binary):
        pytest.fail(f"no flocktune binary at {binary} (cargo build, or set FLOCKTUNE_BIN)")

    def run(*args):
        done = subprocess.run([binary, *map(str, args)], capture_output=True, text=True, cwd=ROOT)
        assert done.returncode == 0, done.stderr
        return done

    return run


@pytest.fixture(scope="session")
def root():
    return ROOT
