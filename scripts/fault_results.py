#!/usr/bin/env python3
"""The failing-robots table of docs/results.md (rules S11 to S13, F1 to F4).

Table I's 45-robot gains under the realistic preset, 50 trials from seed
1000, starts apart, sampled barriers: robots that die (broadcasting or
silent) or run no filter, each with the cooperative half (S5), kept
within sight (S12), and counting on no neighbour (S11, T = 0) and kept
within sight; then the same on paper-obstacles without failures. Prints
the markdown rows and keeps each verification's JSON under the output
folder (default target/fault-results).

    cargo build --release && python3 scripts/fault_results.py [OUT]

FLOCKTUNE_TRIALS sets the trials per row (default 50).
"""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "flocktune")
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "fault-results")
TRIALS = os.environ.get("FLOCKTUNE_TRIALS", "50")

BASE = ["verify", "--agents", "45", "--start", "apart", "--trials", TRIALS, "--seed", "1000",
        "--robot", "small-ground", "--disturbance", "realistic", "--safety-filter", "--barriers", "sampled",
        "--json"]
FILTERS = [
    ("shared", []),
    ("shared, sight", ["--keep-within-sight"]),
    ("alone, sight", ["--uncooperative-neighbours", "0", "--keep-within-sight"]),
]
FAULTS = [
    ("none", []),
    ("10 % die, broadcasting", ["--dying", "0.1"]),
    ("10 % die, silent", ["--dying", "0.1", "--silent"]),
    ("10 % run no filter", ["--unfiltered", "0.1"]),
    ("none, `paper-obstacles`", ["--scenario", "paper-obstacles"]),
]


def row(fault, fault_flags, name, filter_flags):
    tag = (fault + " " + name).replace(" ", "-").replace("%", "").replace("`", "").replace(",", "")
    p = subprocess.run([BIN] + BASE + fault_flags + filter_flags, capture_output=True, text=True)
    if p.returncode != 0:
        return f"| {fault} | {name} | failed: {p.stderr.strip().splitlines()[-1]} |"
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, tag + ".json"), "w") as f:
        f.write(p.stdout)
    trials = json.loads(p.stdout)["sets"][0]["trials"]
    touched = sum(1 for t in trials if t["contacts"] > 0)
    entered = sum(1 for t in trials if t["obstacle_contacts"] > 0)
    faults = [t.get("faults") or {} for t in trials]
    live = sum(1 for t, f in zip(trials, faults) if t["contacts"] > 0 and (not f or f.get("contacts_with_live_robot", 0) > 0))
    unfiltered = sum(1 for f in faults if f.get("contacts_with_unfiltered_robot", 0) > 0)
    f_median = sorted(t["cost_f"] for t in trials)[len(trials) // 2]
    closest = min(t["min_separation"] for t in trials)
    infeasible = sum(t["safety_infeasible"] for t in trials)
    contacts = f"{touched} (entries: {entered})" if "--scenario" in fault_flags else str(touched)
    with_unfiltered = str(unfiltered) if "--unfiltered" in fault_flags else "-"
    return (f"| {fault} | {name} | {contacts} | {live} | {with_unfiltered} | {closest:.3f} | {f_median:.3f} | "
            f"{infeasible:,} |")


def main():
    print("| robots that fail | filter | trials with contacts | of them with a live robot | with an unfiltered robot "
          "| smallest pair distance | F median | infeasible commands |")
    print("|---|---|---|---|---|---|---|---|")
    for fault, fault_flags in FAULTS:
        for name, filter_flags in FILTERS:
            print(row(fault, fault_flags, name, filter_flags), flush=True)


if __name__ == "__main__":
    main()
