#!/usr/bin/env python3
"""The sampled-barrier tuning table of docs/results.md ("Tuned under the
sampled barriers", rules S5 to S13, O6, M5).

For each flock size and scenario, under the realistic preset (small
ground robot, exact motion, noise 0.05, delay 1, loss 5 %) with starts
apart: `optimize --safety-filter --barriers sampled`, shared with the
neighbours, and the same kept within sight (S12); then the blob verified
in its own conditions on 1,000 trials from seed 99 (neither the tuning's
layouts nor the certification's trials draw from it), beside Table I's
gains in the same world with the filter (the verification's second set)
and without it. Prints the markdown rows and keeps every output under the
output folder (default target/tuned-results).

    cargo build --release && python3 scripts/tuned_results.py [OUT]

FLOCKTUNE_SIZES (default 20,45,115), FLOCKTUNE_SCENARIOS (default
paper-free,paper-obstacles) and FLOCKTUNE_TRIALS (default 1000) narrow it.
"""
import json
import os
import re
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "flocktune")
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "tuned-results")
SIZES = os.environ.get("FLOCKTUNE_SIZES", "20,45,115").split(",")
SCENARIOS = os.environ.get("FLOCKTUNE_SCENARIOS", "paper-free,paper-obstacles").split(",")
TRIALS = os.environ.get("FLOCKTUNE_TRIALS", "1000")
WORLD = ["--robot", "small-ground", "--disturbance", "realistic", "--start", "apart"]
FILTERS = [("shared", []), ("shared, sight", ["--keep-within-sight"])]


def run(args):
    p = subprocess.run([BIN] + args, capture_output=True, text=True)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["exit " + str(p.returncode)])[-1]
        raise RuntimeError(" ".join(args) + ": " + last)
    return p


def stats(trials):
    f = sorted(t["cost_f"] for t in trials if t["cost_f"] is not None)
    return {
        "contacts": sum(1 for t in trials if t["contacts"] > 0),
        "entries": sum(1 for t in trials if t["obstacle_contacts"] > 0),
        "f": f[len(f) // 2] if f else float("nan"),
        "closest": min((t["min_separation"] for t in trials if t["min_separation"] is not None),
                       default=float("nan")),
        "rest": sum(1 for t in trials if t["robots_at_rest"] > 0),
    }


def tuned(scenario, n, name, flags):
    tag = f"{scenario}-{n}-" + name.replace(", ", "-")
    out = os.path.join(OUT, tag)
    # A fresh search each time: an earlier, interrupted one is not resumed.
    for old in (out, os.path.join(OUT, "." + tag + ".checkpoints")):
        shutil.rmtree(old, ignore_errors=True)
    p = run(["optimize", "--agents", n, "--scenario", scenario] + WORLD
            + ["--safety-filter", "--barriers", "sampled"] + flags + ["--out", out])
    line = next(l for l in p.stderr.splitlines() if f"{n} robots: best F" in l)
    infeasible = re.search(r"(\d+) infeasible \((\d+) not converged", line)
    cert = next(l for l in p.stderr.splitlines() if "unseen trials" in l)
    certified = "certified" if "(certified" in cert else "**no**"
    risk = re.search(r"at most ([0-9.]+ %)", cert)
    blob = os.path.join(out, f"gains-{n}.blob")
    v = run(["verify", "--gains", blob, "--trials", TRIALS, "--seed", "99", "--json"])
    with open(os.path.join(OUT, tag + "-verify.json"), "w") as f:
        f.write(v.stdout)
    sets = json.loads(v.stdout)["sets"]
    mine = stats(sets[0]["trials"])
    table = stats(sets[1]["trials"]) if len(sets) > 1 else None
    return infeasible, certified, risk.group(1) if risk else "-", mine, table


def unfiltered(scenario, n):
    v = run(["verify", "--gains", "paper", "--agents", n, "--scenario", scenario] + WORLD
            + ["--no-safety-filter", "--trials", TRIALS, "--seed", "99", "--json"])
    return stats(json.loads(v.stdout)["sets"][0]["trials"])


def main():
    os.makedirs(OUT, exist_ok=True)
    print("| scenario | robots | filter | not converged (of 240) | certified (600 trials) | "
          f"trials with contacts (of {TRIALS}) | with obstacle entries | with robots at rest at the end | "
          "smallest pair distance | F median | Table I, same world: F median (contacts) | Table I, no filter: F median (contacts) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for scenario in SCENARIOS:
        for n in SIZES:
            bare = unfiltered(scenario, n)
            for name, flags in FILTERS:
                infeasible, certified, risk, mine, table = tuned(scenario, n, name, flags)
                t = f"{table['f']:.3f} ({table['contacts']})" if table else "-"
                print(f"| `{scenario}` | {n} | {name} | {infeasible.group(2) if infeasible else 0} | "
                      f"{certified} (bound {risk}) | {mine['contacts']} | {mine['entries']} | {mine['rest']} | "
                      f"{mine['closest']:.3f} | {mine['f']:.3f} | {t} | {bare['f']:.3f} ({bare['contacts']}) |",
                      flush=True)


if __name__ == "__main__":
    main()
