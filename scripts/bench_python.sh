#!/usr/bin/env bash
# The Python package against the command line, for docs/benchmarks.md:
# `simulate` of 1000 robots x 400 steps from each (hyperfine, whole
# processes), the package's import time, and the call alone timed in
# Python (best of RUNS).
#
# usage: scripts/bench_python.sh PYTHON [BINARY] [RUNS]
#   PYTHON  a Python with the package installed (pip install ./python)
#   BINARY  the flocktune binary (default target/release/flocktune)
#   RUNS    runs per command (default 5)
# Needs hyperfine (apt-get install hyperfine).
set -euo pipefail
python=${1:?usage: scripts/bench_python.sh PYTHON [BINARY] [RUNS]}
bin=${2:-target/release/flocktune}
runs=${3:-5}
command -v hyperfine >/dev/null || { echo "hyperfine is not installed (apt-get install hyperfine)" >&2; exit 1; }
[ -x "$bin" ] || { echo "no binary at $bin (cargo build --release -p flocktune)" >&2; exit 1; }
gains="$(cd "$(dirname "$0")/../host/benches/data" && pwd)/table1-115.toml"

for threads in 1 2; do
    cli="$bin simulate --agents 1000 --steps 400 --gains $gains --threads $threads --json"
    py="$python -c 'import flocktune; flocktune.simulate(agents=1000, steps=400, gains=\"$gains\", threads=$threads)'"
    kept="$python -c 'import flocktune; flocktune.simulate(agents=1000, steps=400, gains=\"$gains\", threads=$threads, record_every=400)'"
    hyperfine --style basic --runs "$runs" --warmup 1 --output null \
        -n "CLI, $threads threads" "$cli" \
        -n "Python, every step kept, $threads threads" "$py" \
        -n "Python, first and last step kept, $threads threads" "$kept"
done
hyperfine --style basic --runs "$runs" --warmup 1 --output null \
    -n "python: import numpy" "$python -c 'import numpy'" \
    -n "python: import flocktune (and numpy)" "$python -c 'import flocktune'"
# The call alone against the command, interleaved (this machine's speed
# drifts between minutes): medians of RUNS each.
"$python" - "$bin" "$gains" "$runs" <<'PY'
import statistics, subprocess, sys, time, warnings
import flocktune
binary, gains, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
warnings.simplefilter("ignore")
for threads in (1, 2):
    for kept in (1, 400):
        cli, call = [], []
        for _ in range(runs):
            t = time.perf_counter()
            subprocess.run([binary, "simulate", "--agents", "1000", "--steps", "400", "--gains", gains,
                            "--threads", str(threads), "--json"], check=True, capture_output=True)
            cli.append(time.perf_counter() - t)
            t = time.perf_counter()
            flocktune.simulate(agents=1000, steps=400, gains=gains, threads=threads, record_every=kept)
            call.append(time.perf_counter() - t)
        a, b = statistics.median(cli), statistics.median(call)
        print(f"{threads} threads, every {kept}th step kept: CLI {a:.3f} s, simulate() {b:.3f} s, "
              f"{100 * (b - a) / a:+.1f} %")
PY
