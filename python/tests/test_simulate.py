"""flocktune.simulate as a user meets it: arrays of the right shapes and
types, the same bits as the command line, errors as exceptions, progress,
Ctrl-C, and the interpreter free while it runs."""

import csv
import json
import os
import pathlib
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import flocktune
from conftest import interrupted


def read_trajectories(path, d):
    """trajectories.csv as arrays of shape (rows, n, d): positions, velocities."""
    rows = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64)
    steps = np.unique(rows[:, 0])
    n = int(rows[:, 1].max()) + 1
    states = rows[:, 2:].reshape(len(steps), n, 2 * d)
    return steps.astype(np.int64), states[:, :, :d], states[:, :, d:]


def read_metrics(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_shapes_and_types():
    run = flocktune.simulate(agents=20, steps=50, seed=3)
    assert run.positions.shape == (51, 20, 2)
    assert run.velocities.shape == (51, 20, 2)
    assert run.target.shape == (51, 2) and run.com.shape == (51, 2)
    assert run.positions.dtype == np.float64 and run.step.dtype == np.int64
    assert list(run.step) == list(range(51))
    assert np.allclose(run.t, run.step * 0.02)
    for name, values in run.metrics.items():
        assert values.shape == (51,), name
    assert run.summary["agents"] == 20 and run.summary["steps"] == 50
    assert "positions (51, 20, 2)" in repr(run)


def test_three_dimensions(root):
    run = flocktune.simulate(scenario=root / "scenarios" / "sine-3d.toml", agents=20, steps=20)
    assert run.positions.shape == (21, 20, 3) and run.target.shape == (21, 3)


# Options that reach the robot, its sensing and the safety filter.
ROBOT = dict(
    robot="small-ground",
    disturbance="realistic",
    safety_filter=True,
    barriers="sampled",
    braking_check=True,
    integrator="exact",
    start="apart",
)


@pytest.mark.parametrize("options", [dict(agents=45, steps=60, seed=5), dict(agents=20, steps=40, seed=2, **ROBOT)])
def test_the_same_bits_as_the_command_line(cli, tmp_path, options):
    run = flocktune.simulate(**options)
    flags = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        flags += [flag] if value is True else [flag, value]
    summary = json.loads(cli("simulate", *flags, "--json").stdout)
    assert run.summary == summary
    out = tmp_path / "run"
    cli("simulate", *flags, "--out", out)
    steps, q, p = read_trajectories(out / "trajectories.csv", 2)
    assert np.array_equal(run.step, steps)
    # Bit for bit: the CSV holds each number's shortest exact text.
    assert np.array_equal(run.positions, q) and np.array_equal(run.velocities, p)
    metrics = read_metrics(out / "metrics.csv")
    assert np.array_equal(run.metrics["com_error"], np.array([float(m["com_error"]) for m in metrics]))


def test_every_kth_step_and_the_last(cli, tmp_path):
    run = flocktune.simulate(agents=20, steps=25, seed=4, record_every=7)
    assert list(run.step) == [0, 7, 14, 21, 25]
    out = tmp_path / "run"
    cli("simulate", "--agents", 20, "--steps", 25, "--seed", 4, "--out", out, "--record-every", 7)
    steps, q, _ = read_trajectories(out / "trajectories.csv", 2)
    assert np.array_equal(run.step, steps) and np.array_equal(run.positions, q)


def test_results_do_not_depend_on_threads():
    one = flocktune.simulate(agents=115, steps=30, seed=9, threads=1)
    two = flocktune.simulate(agents=115, steps=30, seed=9, threads=2)
    assert np.array_equal(one.positions, two.positions) and one.summary == two.summary


def test_errors_are_exceptions_with_the_librarys_messages(root, tmp_path):
    with pytest.raises(TypeError, match="unexpected keyword argument 'agentz'"):
        flocktune.simulate(agentz=3)
    with pytest.raises(flocktune.OptionsError, match="0 is not in 1"):
        flocktune.simulate(agents=0)
    with pytest.raises(flocktune.InputError, match="unknown scenario"):
        flocktune.simulate(scenario=root / "no-such-scenario.toml")
    with pytest.raises(flocktune.OptionsError, match="the exact motion has none"):
        flocktune.simulate(integrator="exact", substeps=3)
    with pytest.raises(flocktune.OptionsError, match="invalid robot model"):
        flocktune.simulate(robot_radius=-1.0)
    with pytest.raises(TypeError, match="expected a number"):
        flocktune.simulate(agents=[3])
    with pytest.raises(flocktune.InputError, match="Table I has no gains for 30 robots"):
        flocktune.simulate(agents=30)
    # Refused before anything is allocated: 2 x 10^5 robots x 10^4 steps of states.
    gains = tmp_path / "gains.toml"
    gains.write_text("c1a = 33.0\nc2a = 24.6\nc1b = 940.0\nc2b = 56.3\nc1t = 46.0\nc2t = 34.6\n")
    with pytest.raises(flocktune.OptionsError, match="keep fewer steps"):
        flocktune.simulate(agents=100_000, steps=10_000, gains=gains)
    for cls in (flocktune.OptionsError, flocktune.InputError, flocktune.RunError):
        assert issubclass(cls, flocktune.Error)


def test_a_registers_variable_naming_none_is_refused(monkeypatch, tmp_path):
    # FLOCKTUNE_SIMD naming no registers is refused, as on the command line.
    monkeypatch.setenv("FLOCKTUNE_SIMD", "avx512")
    said = 'FLOCKTUNE_SIMD="avx512" names no registers: use baseline, avx or avx2'
    with pytest.raises(flocktune.OptionsError, match=said):
        flocktune.simulate(steps=2)
    with pytest.raises(flocktune.OptionsError, match=said):
        flocktune.verify(steps=2, trials=1)
    with pytest.raises(flocktune.OptionsError, match=said):
        flocktune.optimize(out=tmp_path / "opt")
    assert not (tmp_path / "opt").exists()


def in_child(lines, **env):
    """Runs `lines` of Python in a fresh interpreter with `env` added,
    returning what it printed (checked to have exited 0)."""
    done = subprocess.run(
        [sys.executable, "-c", "\n".join(lines)],
        capture_output=True,
        text=True,
        env=dict(os.environ, **env),
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


CPU = pathlib.Path("/proc/cpuinfo")


@pytest.mark.skipif(
    not (CPU.exists() and "avx" in CPU.read_text().split()),
    reason="baseline and avx2 coincide without AVX",
)
def test_registers_are_fixed_by_a_processs_first_step_not_by_a_refused_call():
    # Naming other registers after the first run is refused, not ignored;
    # so is unsetting the variable. The same value again runs.
    said = in_child(
        [
            "import os, flocktune",
            "flocktune.simulate(steps=2)",
            "flocktune.simulate(steps=2)",
            "for value in ('avx2', None):",
            "    if value: os.environ['FLOCKTUNE_SIMD'] = value",
            "    else: del os.environ['FLOCKTUNE_SIMD']",
            "    try:",
            "        flocktune.simulate(steps=2)",
            "    except flocktune.OptionsError as e:",
            "        print(e)",
        ],
        FLOCKTUNE_SIMD="baseline",
    ).splitlines()
    assert len(said) == 2, said
    assert said[0].startswith("FLOCKTUNE_SIMD now names avx"), said
    assert said[1].startswith("FLOCKTUNE_SIMD is unset now (the CPU's widest registers, avx"), said
    for line in said:
        assert "steps were fixed to baseline by its first step" in line, said
    # A call refused before its run fixes nothing; empty is unset.
    said = in_child(
        [
            "import os, flocktune",
            "try:",
            "    flocktune.simulate(agents=0)",
            "except flocktune.OptionsError:",
            "    pass",
            "os.environ['FLOCKTUNE_SIMD'] = ''",
            "flocktune.simulate(steps=2)",
            "print('ran')",
        ],
        FLOCKTUNE_SIMD="baseline",
    )
    assert said == "ran\n", said


def test_progress_is_reported_and_can_stop_the_run():
    seen = []
    flocktune.simulate(agents=115, steps=400, seed=1, progress=lambda k, n: seen.append((k, n)))
    assert seen and seen[-1] == (400, 400) and all(n == 400 for _, n in seen)

    class Enough(Exception):
        pass

    def stop(k, n):
        raise Enough(k)

    with pytest.raises(Enough):
        flocktune.simulate(agents=115, steps=100_000, seed=1, progress=stop, record_every=100_000)


def test_the_interpreter_runs_while_it_simulates():
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.005)

    counter = threading.Thread(target=count)
    counter.start()
    started = time.perf_counter()
    flocktune.simulate(agents=115, steps=4000, seed=2, record_every=4000)
    took = time.perf_counter() - started
    done.set()
    counter.join()
    during = [t for t in ticks if started < t < started + took]
    # With the lock held the counter would not have run at all.
    assert len(during) > 0.3 * took / 0.005, (took, len(during))


def test_ctrl_c_stops_a_long_run_cleanly():
    stopped, took = interrupted("flocktune.simulate(agents=115, steps=100_000, seed=1, record_every=100_000)")
    assert stopped and took < 5


def test_the_stubs_name_every_option():
    import ast
    import pathlib

    stub = pathlib.Path(flocktune.__file__).with_name("__init__.pyi")
    tree = ast.parse(stub.read_text())
    function = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "simulate")
    names = [a.arg for a in function.args.kwonlyargs]
    assert names == ["progress"] + [name for name, _ in flocktune.simulate_options()]


def test_the_readme_example_runs_as_written(root, capsys):
    text = (root / "README.md").read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(block, "README.md", "exec"), {})
    printed = capsys.readouterr().out.splitlines()
    assert printed[0] == "(401, 45, 2)"


def test_gains_as_a_dict_are_those_of_a_file(cli, tmp_path):
    gains = dict(c1a=33.00721, c2a=24.65109, c1b=940.15267, c2b=56.33411, c1t=46.08719, c2t=34.66901)
    run = flocktune.simulate(agents=30, steps=40, seed=6, gains=gains)
    path = tmp_path / "gains.toml"
    path.write_text("".join(f"{k} = {v!r}\n" for k, v in gains.items()))
    assert run.summary == json.loads(cli("simulate", "--agents", 30, "--steps", 40, "--seed", 6, "--gains", path, "--json").stdout)
    with pytest.raises(TypeError, match="unknown gain 'c3a'"):
        flocktune.simulate(gains=dict(gains, c3a=1.0))
    with pytest.raises(TypeError, match="'c2t' is missing"):
        flocktune.simulate(gains={k: v for k, v in gains.items() if k != "c2t"})
    with pytest.raises(flocktune.InputError, match="the gains given"):
        flocktune.simulate(gains=dict(gains, c1a=-1.0))


def test_numpy_scalars_are_numbers():
    plain = flocktune.simulate(agents=20, steps=10, dt=0.02, seed=3, safety_filter=False)
    given = flocktune.simulate(
        agents=np.int64(20), steps=np.int32(10), dt=np.float64(0.02), seed=np.uint64(3), safety_filter=np.bool_(False)
    )
    assert np.array_equal(plain.positions, given.positions)


def test_values_are_never_read_as_flags_and_types_are_checked():
    # A value starting with '-' is the value of its option, not a flag.
    with pytest.raises(flocktune.InputError, match="-g.toml"):
        flocktune.simulate(gains="-g.toml")
    with pytest.raises(flocktune.OptionsError, match="is not in"):
        flocktune.simulate(record_every=-1)
    with pytest.raises(TypeError, match="safety_filter takes True or False"):
        flocktune.simulate(safety_filter="yes")
    with pytest.raises(TypeError, match="agents takes a value"):
        flocktune.simulate(agents=True)
    with pytest.raises(TypeError, match="unexpected keyword argument 'seed=5'"):
        flocktune.simulate(**{"seed=5": True})
    with pytest.raises(TypeError, match="unexpected keyword argument '_agents'"):
        flocktune.simulate(**{"_agents": 20})
    # clap's whole message, the flag it needs named.
    with pytest.raises(flocktune.OptionsError, match="--braking-check"):
        flocktune.simulate(send_accelerations=True)


def test_a_bad_callback_is_refused_before_the_run():
    started = time.perf_counter()
    with pytest.raises(TypeError, match="progress must be callable"):
        flocktune.simulate(agents=115, steps=100_000, progress=5)
    assert time.perf_counter() - started < 1

    def nested(k, n):
        flocktune.simulate(agents=20, steps=5)

    with pytest.raises(RuntimeError, match="inside a progress callback"):
        flocktune.simulate(agents=115, steps=100_000, record_every=100_000, progress=nested)


def test_the_runs_warnings_are_python_warnings_at_the_call():
    with pytest.warns(UserWarning, match="start in contact") as caught:
        run = flocktune.simulate(agents=115, steps=5, seed=1)
    assert run.summary["warnings"]
    assert all(w.filename == __file__ for w in caught)
    counts = run.metrics["colliding_pairs"]
    assert counts.dtype == np.int64 and counts[0] > 0
