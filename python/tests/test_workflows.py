"""flocktune.verify, flocktune.optimize and flocktune.Blob as a user meets
them: the same results as the command line's `verify --json`, `optimize`
and `inspect --json`, bit for bit; errors as exceptions; a stopped job
that resumes to the same gains; blobs that read, pack and write back
the same bytes, never over a key."""

import json
import math

import numpy as np
import pytest

import flocktune
from conftest import interrupted

VERIFY = dict(agents=20, steps=200, trials=6, seed=5, start="apart")
# A job small enough for a test, certified on the fewest trials a
# certificate may rest on (a blob certified on fewer is not certified).
OPTIMIZE = dict(agents=20, population=4, generations=2, layouts=1, certify_trials=20, seed=3)


def flags_of(options):
    flags = []
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        flags += [flag] if value is True else [flag, value]
    return flags


def same(a, b):
    """Equal as JSON gives them, NaN for None."""
    if b is None:
        return isinstance(a, float) and math.isnan(a)
    return a == b


def test_verify_gives_the_command_lines_trials_bit_for_bit(cli):
    v = flocktune.verify(**VERIFY)
    printed = json.loads(cli("verify", *flags_of(VERIFY), "--json").stdout)
    first = printed["sets"][0]
    assert v.summary == first["summary"]
    assert v.gains == first["values"] and v.seed == printed["seed"]
    rows = first["trials"]
    assert list(v.trials) == list(rows[0])
    for key, column in v.trials.items():
        if key == "faults":
            assert column == [r[key] for r in rows]
            continue
        assert len(column) == VERIFY["trials"]
        for got, want in zip(column.tolist(), (r[key] for r in rows)):
            assert same(got, want), (key, got, want)
    assert v.trials["contacts"].dtype == np.int64 and v.trials["cost_f"].dtype == np.float64
    assert v.trials["diverged"].dtype == np.bool_


def test_verify_reports_progress_and_refuses_what_the_command_refuses(tmp_path):
    seen = []
    flocktune.verify(**VERIFY, progress=lambda k, n: seen.append((k, n)))
    assert seen and seen[-1] == (6, 6)
    with pytest.raises(flocktune.OptionsError, match="0 is not in 1"):
        flocktune.verify(agents=20, trials=0)
    start = tmp_path / "start.csv"
    start.write_text("".join(f"{3 * i},{i % 4}\n" for i in range(20)))
    with pytest.raises(flocktune.OptionsError, match="random start per trial"):
        flocktune.verify(agents=20, trials=2, initial_positions=start)
    with pytest.raises(TypeError, match=r"verify\(\) got an unexpected keyword argument 'record_every'"):
        flocktune.verify(agents=20, record_every=2)


def test_verify_results_do_not_depend_on_threads():
    one = flocktune.verify(**VERIFY, threads=1)
    two = flocktune.verify(**VERIFY, threads=2)
    assert one.summary == two.summary
    assert all(np.array_equal(one.trials[k], two.trials[k], equal_nan=True) for k in one.trials if k != "faults")


def test_verify_stops_on_ctrl_c():
    stopped, took = interrupted("flocktune.verify(agents=115, steps=2000, trials=400, threads=1)")
    # Each running trial stops within a step.
    assert stopped and took < 5


def test_optimize_writes_the_command_lines_folder_and_returns_its_results(cli, tmp_path):
    # So small a job finds no safe gains: it says so, as the command does on stderr.
    with pytest.warns(UserWarning, match="UNSAFE: flash will refuse it"):
        ours = flocktune.optimize(**OPTIMIZE, out=tmp_path / "py")
    assert ours.gains == ours.best[20] == ours.blob.gains
    assert ours.blob.verification == "unsafe"
    cli("optimize", *flags_of(OPTIMIZE), "--out", tmp_path / "cli")
    assert ours.sizes == [20]
    # The same job: the same blob, byte for byte, and the same history.
    written = (tmp_path / "cli" / "gains-20.blob").read_bytes()
    assert bytes(ours.blob) == written == (tmp_path / "py" / "gains-20.blob").read_bytes()
    assert ours.blobs[20] == ours.blob
    history = np.genfromtxt(tmp_path / "cli" / "history.csv", delimiter=",", names=True)
    assert list(ours.history) == list(history.dtype.names)
    for name in history.dtype.names:
        assert np.array_equal(ours.history[name], history[name], equal_nan=True), name
    assert ours.history["generation"].tolist() == [0, 1, 2]
    # Typed by what each column is, not by what its values look like.
    assert all(ours.history[k].dtype == np.int64 for k in ("agents", "generation", "evaluations", "feasible"))
    assert all(ours.history[k].dtype == np.float64 for k in ("best", "mean", "least_violation"))
    assert ours.blob.certificate is not None and ours.blob.conditions["start"] == "apart"


def test_a_stopped_job_resumes_to_the_same_gains(tmp_path):
    # Long enough that the caller's first look (after 0.1 s) comes before its end.
    quick = {**OPTIMIZE, "agents": 45, "population": 6, "generations": 12, "certify_trials": 0}
    whole = flocktune.optimize(**quick, out=tmp_path / "whole")

    class Enough(Exception):
        pass

    def stop(done, total):
        if done >= 1:
            raise Enough()

    out = tmp_path / "stopped"
    with pytest.warns(UserWarning, match="stopped by its caller after generation"):
        with pytest.raises(Enough):
            flocktune.optimize(**quick, out=out, progress=stop)
    assert not out.exists()
    with pytest.raises(flocktune.RunError, match="interrupted run: pass --resume"):
        flocktune.optimize(**quick, out=out)
    resumed = flocktune.optimize(**quick, out=out, resume=True)
    assert bytes(resumed.blob) == bytes(whole.blob)


def test_optimize_takes_lists_and_refuses_bad_options(tmp_path):
    with pytest.raises(TypeError, match="needs out="):
        flocktune.optimize(agents=20)
    with pytest.raises(flocktune.OptionsError, match="--no-safety-filter: optimize runs no safety filter"):
        flocktune.optimize(no_safety_filter=True, out=tmp_path / "o")
    with pytest.raises(flocktune.OptionsError, match="bound"):
        flocktune.optimize(bound=["c1a=5:1"], out=tmp_path / "o")
    job = flocktune.optimize(agents=[20, 45], population=3, generations=0, layouts=1, certify_trials=0,
                             steps=50, out=tmp_path / "two")
    assert job.sizes == [20, 45] and set(job.blobs) == {20, 45}
    with pytest.raises(ValueError, match="2 flock sizes"):
        job.gains


def test_blob_fields_are_those_of_inspect(cli, tmp_path):
    job = flocktune.optimize(**OPTIMIZE, out=tmp_path / "o")
    path = tmp_path / "o" / "gains-20.blob"
    blob = flocktune.Blob.read(path)
    printed = json.loads(cli("inspect", path, "--json").stdout)
    assert blob.inspect() == printed
    assert blob == job.blob and blob.version == printed["format_version"]
    # The gains as the twin writes them; inspect's JSON widens each f32.
    assert {k: np.float32(v) for k, v in blob.gains.items()} == {k: np.float32(v) for k, v in printed["gains"].items()}
    assert blob.robot == printed["robot"]
    assert blob.certificate == printed["certificate"] and blob.verification == printed["verification"]
    assert blob.risk_bound == printed["risk_bound"] and blob.signed is None
    strict = json.loads(cli("inspect", path, "--json", "--min-trials", 500).stdout)
    assert blob.inspect(min_trials=500) == strict
    for bad in (0, -1, 10**9):
        with pytest.raises(flocktune.OptionsError, match="--min-trials"):
            blob.inspect(min_trials=bad)
    # Each attribute is a fresh object: the blob does not change.
    blob.certificate["scenarios"] = []
    blob.robot["radius"] = 9.0
    assert blob.certificate == printed["certificate"] and blob.robot == printed["robot"]


def test_blobs_pack_write_and_read_back(cli, tmp_path):
    blob = flocktune.optimize(**OPTIMIZE, out=tmp_path / "o").blob
    twin = tmp_path / "twin.toml"
    twin.write_text(blob.to_toml())
    assert flocktune.Blob.pack(twin) == blob
    cli("pack", twin, "--output", tmp_path / "cli.blob")
    assert bytes(flocktune.Blob.pack(twin)) == (tmp_path / "cli.blob").read_bytes()
    copy = tmp_path / "copy.blob"
    blob.write(copy)
    assert flocktune.Blob.read(copy) == blob == flocktune.Blob.from_bytes(copy.read_bytes())
    # Gains changed in the twin: its certificate no longer binds them.
    changed = blob.to_toml().replace(f"\nc1a = {blob.gains['c1a']}\n", "\nc1a = 1.5\n")
    assert changed != blob.to_toml()
    with pytest.warns(UserWarning, match="unverified") as said:
        loose = flocktune.Blob.from_toml(changed)
    assert loose.certificate is None and loose.gains["c1a"] == 1.5
    assert said[0].filename == __file__, "the warning points at the call"
    edited = tmp_path / "edited.toml"
    edited.write_text(changed)
    with pytest.warns(UserWarning, match="edited.toml"):
        assert flocktune.Blob.pack(edited) == loose


def test_signed_blobs_show_their_signer_and_keys_are_never_written_over(cli, tmp_path):
    job = flocktune.optimize(**OPTIMIZE, out=tmp_path / "o")
    cli("keygen", "--output", tmp_path / "fleet")
    signed = tmp_path / "signed.blob"
    cli("sign", "--gains", tmp_path / "o" / "gains-20.blob", "--key", tmp_path / "fleet.key", "--sequence", 7,
        "--output", signed, "--allow-unverified", "--no-replay")
    blob = flocktune.Blob.read(signed)
    assert blob.signed["sequence"] == 7 and blob.signed["fleet"] == "fleet"
    assert blob.signed["signature_checked"] is False and blob.gains == job.gains
    assert blob.inspect() == json.loads(cli("inspect", signed, "--json").stdout)
    key = tmp_path / "fleet.key"
    secret = key.read_bytes()
    with pytest.raises(flocktune.OutputError, match="secret key"):
        job.blob.write(key, force=True)
    with pytest.raises(flocktune.OutputError, match="cannot write"):
        job.blob.write(tmp_path / "no-such-folder" / "x.blob")
    assert key.read_bytes() == secret
    # A signed blob is not written over a plain one's file without force, nor the reverse.
    with pytest.raises(flocktune.OutputError):
        job.blob.write(signed)
    job.blob.write(signed, force=True)
    assert flocktune.Blob.read(signed) == job.blob


def test_what_is_no_blob_is_an_input_error(root, tmp_path):
    with pytest.raises(flocktune.InputError, match="not a valid gain blob"):
        flocktune.Blob.from_bytes(b"FTGB not really")
    with pytest.raises(flocktune.InputError):
        flocktune.Blob.read(tmp_path / "absent.blob")
    scenario = next((root / "scenarios").glob("*.toml"))
    with pytest.raises(flocktune.InputError):
        flocktune.Blob.pack(scenario)
    with pytest.raises(flocktune.InputError, match="at most"):
        flocktune.Blob.from_bytes(bytes(10_000_000))


def test_the_stubs_name_every_option_of_verify_and_optimize():
    import ast
    import pathlib

    stub = pathlib.Path(flocktune.__file__).with_name("__init__.pyi")
    tree = ast.parse(stub.read_text())
    for command in ("verify", "optimize"):
        function = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == command)
        names = [a.arg for a in function.args.kwonlyargs]
        assert names == ["progress"] + [name for name, _ in flocktune.options_of(command)], command
        assert all(name in getattr(flocktune, command).__doc__ for name in names)
