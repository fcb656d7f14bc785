#!/usr/bin/env bash
# Whole-command timings for docs/benchmarks.md: each command run several
# times with hyperfine (median, min, max of the wall time), and the largest
# resident memory of the 100,000-robot run.
#
# usage: scripts/bench_commands.sh [BINARY] [RUNS]
#   BINARY  the flocktune binary to time (default target/release/flocktune)
#   RUNS    runs per command (default 5)
# Needs hyperfine (apt-get install hyperfine) and GNU time (/usr/bin/time).
set -euo pipefail
bin=${1:-target/release/flocktune}
runs=${2:-5}
command -v hyperfine >/dev/null || { echo "hyperfine is not installed (apt-get install hyperfine)" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "GNU time is not installed (apt-get install time)" >&2; exit 1; }
[ -x "$bin" ] || { echo "no binary at $bin (cargo build --release -p flocktune)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

data="$(dirname "$0")/../host/benches/data"
gains="$data/table1-115.toml"     # Table I's 115-robot row, for any flock size
scenario_100k="$data/paper-density-100000.toml"  # 100,000 robots at the paper's density

sim1000="$bin simulate --agents 1000 --steps 400 --gains $gains --json"
ga115="$bin optimize --paper --agents 115 --out $work/ga"
big="$bin simulate --scenario $scenario_100k --agents 100000 --gains $gains --json"
hyperfine --style basic --runs "$runs" --warmup 1 --export-json "$work/times.json" \
    --output null --prepare "rm -rf $work/ga" \
    -n "simulate 1000 robots x 400 steps, 1 thread" "$sim1000 --threads 1" \
    -n "simulate 1000 robots x 400 steps, 2 threads" "$sim1000 --threads 2" \
    -n "optimize --paper --agents 115, 1 thread" "$ga115 --threads 1" \
    -n "optimize --paper --agents 115, 2 threads" "$ga115 --threads 2" \
    -n "simulate 100,000 robots x 100 steps, 2 threads" "$big --threads 2" >&2

python3 - "$work/times.json" <<'EOF'
import json, sys
print("| command | median | min | max |")
print("|---|---|---|---|")
for r in json.load(open(sys.argv[1]))["results"]:
    print(f"| {r['command']} | {r['median']:.3f} s | {r['min']:.3f} s | {r['max']:.3f} s |")
EOF
/usr/bin/time -f "%M" -o "$work/rss" $big --threads 2 >/dev/null 2>"$work/err"
echo
echo "100,000 robots x 100 steps: largest resident memory $(( $(cat "$work/rss") / 1024 )) MiB"
