"""What the package's tests share: the command line built from the same
library (``FLOCKTUNE_BIN``, else the workspace's debug build), to compare
the package's runs with."""

import os
import pathlib
import signal
import subprocess
import sys
import time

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


def interrupted(call):
    """Runs `call` (one line of Python using flocktune) in a child
    interpreter that takes SIGINT as an interactive one does (whatever the
    disposition the tests were started with: a shell's background job
    ignores SIGINT, and Python keeps that), sends it SIGINT 1.5 s after
    the call began, and returns whether the call raised
    KeyboardInterrupt and the seconds from the signal to the child's end."""
    script = (
        "import signal, sys, flocktune\n"
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "print('started', flush=True)\n"
        "try:\n"
        f"    {call}\n"
        "except KeyboardInterrupt:\n"
        "    print('interrupted', flush=True)\n"
        "    sys.exit(3)\n"
    )
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "started"
    time.sleep(1.5)
    sent = time.perf_counter()
    child.send_signal(signal.SIGINT)
    out, _ = child.communicate(timeout=30)
    return child.returncode == 3 and "interrupted" in out, time.perf_counter() - sent
