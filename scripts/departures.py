#!/usr/bin/env python3
"""The one-departure-at-a-time table of docs/results.md, with each barrier.

Table I's 45-robot row with the safety filter (margin 0.2, gamma 1), 50
trials from seed 1000, starts apart, one departure from the ideal double
integrator at a time; each world with the continuous barriers (rules S1 to
S4 of docs/robot-model.md) and with the sampled ones (S5 to S10 and S13, derived for
the world's update rule, lag and sensing). Prints the markdown table and
keeps each verification's JSON under the output folder (default
target/departures).

    cargo build --release && python3 scripts/departures.py [OUT]

FLOCKTUNE_TRIALS sets the trials per row (default 50).
"""
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "flocktune")
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "departures")
TRIALS = int(os.environ.get("FLOCKTUNE_TRIALS", "50"))

LIMIT = ["--max-accel", "100"]
WORLDS = [
    ("acceleration at most 100, the paper's update", LIMIT + ["--integrator", "paper"]),
    ("acceleration at most 100, symplectic update", LIMIT + ["--integrator", "symplectic"]),
    ("acceleration at most 100, exact motion", LIMIT + ["--integrator", "exact"]),
    ("... and speed at most 60", LIMIT + ["--integrator", "exact", "--max-speed", "60"]),
    ("... and actuator lag 0.05 s", LIMIT + ["--integrator", "exact", "--actuator-lag", "0.05"]),
    ("... and noise 0.05 on positions and velocities",
     LIMIT + ["--integrator", "exact", "--noise-position", "0.05", "--noise-velocity", "0.05"]),
    ("... and a delay of one period", LIMIT + ["--integrator", "exact", "--delay", "1"]),
    ("... and a delay of three periods", LIMIT + ["--integrator", "exact", "--delay", "3"]),
    ("... and 5 % of messages lost", LIMIT + ["--integrator", "exact", "--loss", "0.05"]),
    ("small ground robot, realistic sensing (exact motion)", ["--robot", "small-ground", "--disturbance", "realistic"]),
]


def verify(tag, flags):
    os.makedirs(OUT, exist_ok=True)
    args = [BIN, "verify", "--agents", "45", "--start", "apart", "--trials", str(TRIALS), "--seed", "1000",
            "--safety-filter", "--json"] + flags
    p = subprocess.run(args, capture_output=True, text=True)
    if p.returncode != 0:
        return None, p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"
    with open(os.path.join(OUT, tag + ".json"), "w") as f:
        f.write(p.stdout)
    return json.loads(p.stdout), None


def cell(v, err):
    if v is None:
        return f"failed: {err}", "-", "-", "-"
    s = v["sets"][0]
    summary = s["summary"]
    sep = summary.get("min_separation") or {}
    cost = summary.get("cost_f") or {}
    trials = s.get("trials") or []
    infeasible = sum(t.get("safety_infeasible", 0) for t in trials)
    steps = sum(t.get("steps", 0) for t in trials) or None
    share = f"{100 * infeasible / (45 * steps):.3f} %" if steps else f"{infeasible} commands"
    contacts = f"{summary['trials_with_contacts']} of {summary['trials']}"
    return contacts, f"{sep.get('p50', float('nan')):.3f} [{sep.get('min', float('nan')):.3f}]", \
        f"{cost.get('p50', float('nan')):.3f}", share


def main():
    print("| world | barriers | trials with contacts | smallest pair distance, median [min] | F, median | infeasible commands |")
    print("|---|---|---|---|---|---|")
    for k, (name, flags) in enumerate(WORLDS):
        for barriers in ("continuous", "sampled"):
            v, err = verify(f"{k}-{barriers}", flags + ["--barriers", barriers])
            contacts, sep, cost, share = cell(v, err)
            print(f"| {name} | {barriers} | {contacts} | {sep} | {cost} | {share} |", flush=True)


if __name__ == "__main__":
    main()
