#!/usr/bin/env python3
"""The braking-check table of docs/results.md ("The braking check", rule
S14 of docs/robot-model.md).

Takes the blobs `scripts/tuned_results.py` writes (tuned under the
realistic preset with the sampled barriers shared and kept within sight)
and verifies each in its own conditions on trials from seed 99 (which
neither their tuning nor their certification drew from): as certified,
then with `--braking-check`, then with the braking check and one robot in
ten dying at a random step (`--dying 0.1`, rule F1), and both again with
each robot sending the acceleration it applies (`--send-accelerations`,
rule S15). Prints the markdown
rows: trials with contacts (with a live robot), obstacle entries, robots
at rest at the end (rule M5), the median F and the share of robot-steps
the filter braked in.

    cargo build --release && python3 scripts/tuned_results.py TUNED
    python3 scripts/braking_check_results.py TUNED

FLOCKTUNE_SIZES (default 20,45,115), FLOCKTUNE_SCENARIOS (default
paper-free,paper-obstacles), FLOCKTUNE_TRIALS (default 1000) and
FLOCKTUNE_RUNS (the runs' numbers from 0, in the order above; default
all) narrow it.
"""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "flocktune")
TUNED = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "tuned-results")
SIZES = os.environ.get("FLOCKTUNE_SIZES", "20,45,115").split(",")
SCENARIOS = os.environ.get("FLOCKTUNE_SCENARIOS", "paper-free,paper-obstacles").split(",")
TRIALS = os.environ.get("FLOCKTUNE_TRIALS", "1000")
RUNS = [("as certified", []), ("braking check", ["--braking-check"]),
        ("braking check, 10 % dying", ["--braking-check", "--dying", "0.1"]),
        ("accelerations sent", ["--braking-check", "--send-accelerations"]),
        ("accelerations sent, 10 % dying", ["--braking-check", "--send-accelerations", "--dying", "0.1"])]
PICKED = os.environ.get("FLOCKTUNE_RUNS")
if PICKED:
    RUNS = [RUNS[int(k)] for k in PICKED.split(",")]


def verify(blob, flags):
    args = [BIN, "verify", "--gains", blob, "--trials", TRIALS, "--seed", "99", "--json"] + flags
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["exit " + str(p.returncode)])[-1]
        raise RuntimeError(" ".join(args) + ": " + last)
    return json.loads(p.stdout)["sets"][0]


def row(scenario, n, name, s):
    trials = s["trials"]
    summary = s["summary"]
    f = sorted(t["cost_f"] for t in trials if t["cost_f"] is not None)
    braked = sum(t["safety_infeasible"] for t in trials) / (len(trials) * int(n) * 400)
    return (f"| {n} | `{scenario}` | {name} | {summary['trials_with_contacts']}"
            f" ({summary.get('trials_with_live_contacts', summary['trials_with_contacts'])})"
            f" | {summary['trials_with_obstacle_entries']} | {summary['trials_with_robots_at_rest']}"
            f" | {f[len(f) // 2]:.3f} | {100 * braked:.1f} % |")


def main():
    print(f"{TRIALS} trials each, seed 99")
    print("| robots | scenario | run | trials with contacts (a live robot's) | with obstacle entries"
          " | with robots at rest | F, median | robot-steps braking |")
    print("|---|---|---|---|---|---|---|---|")
    for scenario in SCENARIOS:
        for n in SIZES:
            blob = os.path.join(TUNED, f"{scenario}-{n}-shared-sight", f"gains-{n}.blob")
            if not os.path.exists(blob):
                print(f"| {n} | `{scenario}` | no blob at {blob} | | | | | |")
                continue
            for name, flags in RUNS:
                print(row(scenario, n, name, verify(blob, flags)), flush=True)


if __name__ == "__main__":
    main()
