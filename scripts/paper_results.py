#!/usr/bin/env python3
"""Runs the paper's experiments with the flocktune binary and prints the
Markdown tables of docs/results.md.

Usage: cargo build --release && python3 scripts/paper_results.py [SEEDS]
"""
import json
import subprocess
import sys

BIN = "target/release/flocktune"
SEEDS = int(sys.argv[1]) if len(sys.argv) > 1 else 10
ROWS = [20, 45, 60, 90, 115]


def run(*args):
    out = subprocess.run([BIN, "simulate", "--json", *args], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def stats(values):
    return f"{sum(values) / len(values):.3g} [{min(values):.3g}, {max(values):.3g}]"


def table(title, scenario, extra, sizes):
    print(f"\n### {title}\n")
    print("| robots | integrator | F | CoM error at k=180 / k=0 (%) | min pair distance | colliding pairs | "
          "final components | robots that hit an obstacle | min obstacle clearance |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        for integrator in ["paper", "symplectic"]:
            runs = [run("--scenario", scenario, "--agents", str(n), "--integrator", integrator,
                        "--seed", str(seed), *extra) for seed in range(1, SEEDS + 1)]
            e = [100 * r["com_error"][180] / r["com_error"][0] for r in runs]
            clear = [r["min_obstacle_clearance"] for r in runs if r["min_obstacle_clearance"] is not None]
            print(f"| {n} | {integrator} | {stats([r['cost_f'] for r in runs])} | {stats(e)} | "
                  f"{stats([r['min_pair_distance'] for r in runs])} | {stats([r['collisions'] for r in runs])} | "
                  f"{stats([r['final_components'] for r in runs])} | "
                  f"{stats([r['robots_hit_obstacles'] for r in runs])} | "
                  f"{stats(clear) if clear else '-'} |")


print(f"Each cell: mean [min, max] over seeds 1..{SEEDS}; Table I gains; dt = 0.02; 400 iterations; "
      "robot radius 0.5 (a collision is a pair closer than 1.0).")
table("Free space (`paper-free`), linear target term", "paper-free", [], ROWS)
table("Obstacles (`paper-obstacles`), linear target term", "paper-obstacles", [], [115])
table("Obstacles (`paper-obstacles`), bounded target term", "paper-obstacles", ["--target-term", "bounded"], [115])
