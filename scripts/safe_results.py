#!/usr/bin/env python3
"""The safe-gains table of docs/results.md.

For 20, 45 and 115 robots, on paper-free and paper-obstacles, in the ideal
world and under the realistic preset, with the safety filter off and on:
runs the main job (`flocktune optimize`, seed 1: CMA-ES, safety required,
five starts apart, certification on 600 unseen trials), then verifies the
blob it wrote on 100 more trials from seed 1000, which neither the tuning
nor the certification drew from, with Table I's row beside it on the same
trials. Prints the markdown table; keeps every run's folder and JSON under
the output folder (default target/safe-results).

    cargo build --release && python3 scripts/safe_results.py [OUT [WORLD...]]

WORLD is `ideal`, `realistic` (the default pair; the realistic robot moves
by its exact motion, rule U4, the default for robots with limits),
`realistic-paper-update` (the same robot under the paper's update, as the
realistic rows were measured before the exact motion), `symplectic` (the ideal
world with the symplectic update, the double integrator the filter's
barriers assume) or `realistic-symplectic` (the realistic preset with that
update, the filter with margin 1 and gamma 0.1). FLOCKTUNE_SIZES=45 (comma-
separated) restricts the flock sizes (default 20,45,115),
FLOCKTUNE_SCENARIOS=paper-free the scenarios. The ideal worlds have no acceleration limit, which the
filter needs: their "filter on" rows give the robot an acceleration limit
of 100 (the realistic preset's), and nothing else.
"""
import json
import os
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BIN = os.path.join(ROOT, "target", "release", "flocktune")
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "target", "safe-results")
CHOSEN = sys.argv[2:] or ["ideal", "realistic"]
SIZES = [int(n) for n in os.environ.get("FLOCKTUNE_SIZES", "20,45,115").split(",")]
SCENARIOS = os.environ.get("FLOCKTUNE_SCENARIOS", "paper-free,paper-obstacles").split(",")

WORLDS = {
    "ideal": [],
    "realistic": ["--robot", "small-ground", "--disturbance", "realistic"],
    "realistic-paper-update": ["--robot", "small-ground", "--disturbance", "realistic", "--integrator", "paper"],
    "symplectic": ["--integrator", "symplectic"],
    "realistic-symplectic": ["--robot", "small-ground", "--disturbance", "realistic", "--integrator", "symplectic"],
}
FILTER = {
    ("ideal", False): [],
    ("ideal", True): ["--max-accel", "100", "--safety-filter"],
    ("realistic", False): [],
    ("realistic", True): ["--safety-filter"],
    ("realistic-paper-update", False): [],
    ("realistic-paper-update", True): ["--safety-filter"],
    ("symplectic", False): [],
    ("symplectic", True): ["--max-accel", "100", "--safety-filter"],
    ("realistic-symplectic", False): [],
    ("realistic-symplectic", True): ["--safety-filter", "--safety-margin", "1", "--safety-gamma", "0.1"],
}


def last_line(text):
    lines = text.strip().splitlines()
    return lines[-1] if lines else "(no message)"


def failed(agents, scenario, world, filt, what):
    cells = [str(agents), scenario, world, "on" if filt else "off", what] + [""] * 6
    return "| " + " | ".join(cells) + " |"


def run(args):
    started = time.time()
    p = subprocess.run([BIN] + args, capture_output=True, text=True)
    return p, time.time() - started


def row(agents, scenario, world, filt):
    tag = f"{agents}-{scenario}-{world}-{'filter' if filt else 'plain'}"
    folder = os.path.join(OUT, tag)
    flags = ["--agents", str(agents), "--scenario", scenario] + WORLDS[world] + FILTER[(world, filt)]
    opt, _ = run(["optimize", "--seed", "1", "--out", folder] + flags)
    with open(os.path.join(OUT, tag + ".optimize.log"), "w") as f:
        f.write(opt.stderr)
    if opt.returncode != 0:
        return failed(agents, scenario, world, filt, f"optimize failed: {last_line(opt.stderr)}")
    best = re.search(r"best F ([0-9.]+)", opt.stderr)
    infeasible = "no string met every constraint" in opt.stderr
    cert = re.search(r"contacts in (\d+) and obstacle entries in (\d+) of them \(([^)]*)\)", opt.stderr)
    blob = os.path.join(folder, f"gains-{agents}.blob")
    ver, _ = run(["verify", "--gains", blob, "--trials", "100", "--seed", "1000", "--start", "apart",
                         "--json"] + flags)
    if ver.returncode != 0:
        return failed(agents, scenario, world, filt, f"verify failed: {last_line(ver.stderr)}")
    with open(os.path.join(OUT, tag + ".verify.json"), "w") as f:
        f.write(ver.stdout)
    v = json.loads(ver.stdout)
    sets = v["sets"]
    ours = sets[0]["summary"]
    table_i = sets[1]["summary"] if len(sets) > 1 else None
    f_ours = ours["cost_f"]["p50"] if ours.get("cost_f") else float("nan")

    def counts(s):
        return f"{s['trials_with_contacts']} / {s['trials_with_obstacle_entries']}"

    t_text = "-"
    cost = "-"
    if table_i and table_i.get("cost_f"):
        f_t = table_i["cost_f"]["p50"]
        t_text = f"{f_t:.3f} ({counts(table_i)})"
        cost = f"{100 * (f_ours - f_t) / f_t:+.1f} %"
    tuning = "none feasible" if infeasible else (best.group(1) if best else "?")
    certified = "yes" if cert and cert.group(3) == "certified" else "**no**"
    sep = ours.get("min_separation") or {}
    return (f"| {agents} | {scenario} | {world} | {'on' if filt else 'off'} | {tuning} | {certified} | "
            f"{f_ours:.3f} | {counts(ours)} | {sep.get('min', float('nan')):.3f} | {t_text} | {cost} |")


def evidence():
    """Where the optimiser found nothing feasible: why its strings failed."""
    print()
    print("| robots | scenario | world | filter | strings infeasible (of 240): not converged / diverged / collided / "
          "entered an obstacle | least violation |")
    print("|---|---|---|---|---|---|")
    for scenario in SCENARIOS:
        for world in CHOSEN:
            for agents in SIZES:
                for filt in [False, True]:
                    tag = f"{agents}-{scenario}-{world}-{'filter' if filt else 'plain'}"
                    try:
                        log = open(os.path.join(OUT, tag + ".optimize.log")).read()
                    except OSError:
                        continue
                    least = re.search(r"least violation ([0-9.]+)\)", log)
                    if not least:
                        continue
                    c = re.search(r"(\d+) infeasible \((\d+) not converged, (\d+) diverged, (\d+) collided, "
                                  r"(\d+) touched an obstacle", log)
                    counts = " / ".join(c.groups()[1:]) if c else "?"
                    print(f"| {agents} | {scenario} | {world} | {'on' if filt else 'off'} | {c.group(1) if c else '?'}: "
                          f"{counts} | {least.group(1)} |")


def main():
    os.makedirs(OUT, exist_ok=True)
    print("| robots | scenario | world | filter | F tuned (5 starts) | certified | F median, 100 unseen trials | "
          "trials with contacts / obstacle entries | smallest pair distance | Table I: F median (contacts / entries) | "
          "F against Table I |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for scenario in SCENARIOS:
        for world in CHOSEN:
            for agents in SIZES:
                for filt in [False, True]:
                    print(row(agents, scenario, world, filt), flush=True)
    evidence()


if __name__ == "__main__":
    main()
