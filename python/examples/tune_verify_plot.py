"""Tune gains for a flock, verify them on seeds the tuning never saw in the
conditions the blob was made for, and plot the search, the verification
against Table I's gains, and a run with the tuned gains, with matplotlib.

    python python/examples/tune_verify_plot.py --out tune.png --work tune-out

(docs/python.md shows the figure it draws; it takes seconds.)
"""

import argparse
import pathlib

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import flocktune  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="tune.png", help="the figure (PNG)")
    parser.add_argument("--work", default="tune-out", help="the optimisation folder to write (an optimisation folder there is replaced)")
    parser.add_argument("--agents", type=int, default=20, help="flock size (one with a Table I row)")
    parser.add_argument("--generations", type=int, default=6)
    parser.add_argument("--trials", type=int, default=300, help="certification and verification trials")
    args = parser.parse_args()

    # Tune: CMA-ES on gains safe to flash, certified on unseen trials.
    job = flocktune.optimize(
        agents=args.agents, population=8, generations=args.generations, layouts=2,
        certify_trials=args.trials, seed=11, out=pathlib.Path(args.work),
    )
    blob = job.blob
    print(f"tuned {blob.agents} robots: {blob.verification}, risk per run at most {blob.risk_bound}")

    # Verify the blob in its own conditions (the blob's start rule, robot
    # and update apply: the gains file brings them) on other seeds, and
    # Table I's gains on the same trials.
    blob_path = job.out / f"gains-{args.agents}.blob"
    tuned = flocktune.verify(gains=blob_path, trials=args.trials, seed=777)
    paper = flocktune.verify(gains="paper", agents=args.agents, trials=args.trials, seed=777, start="apart")
    for name, v in [("tuned", tuned), ("Table I", paper)]:
        s = v.summary
        print(f"{name}: contacts in {s['trials_with_contacts']} of {s['trials']} trials, "
              f"smallest distance {np.nanmin(v.trials['min_separation']):.3f}")

    run = flocktune.simulate(gains=blob_path, seed=777)

    fig, (search, spread, paths) = plt.subplots(1, 3, figsize=(15, 4.5))
    h = job.history
    search.plot(h["generation"], h["best"], "o-", label="best F (feasible)")
    search.plot(h["generation"], h["least_violation"], "s--", label="least violation")
    search.set_xlabel("generation")
    search.set_title(f"search, {args.agents} robots")
    search.legend(fontsize=8)
    bins = np.linspace(0, max(np.nanmax(tuned.trials["min_separation"]), np.nanmax(paper.trials["min_separation"])), 30)
    spread.hist(paper.trials["min_separation"], bins=bins, alpha=0.6, label="Table I")
    spread.hist(tuned.trials["min_separation"], bins=bins, alpha=0.6, label="tuned")
    spread.axvline(2 * blob.robot["radius"], color="k", lw=1, ls=":", label="contact (2 x radius)")
    spread.set_xlabel("smallest distance between robots in a trial")
    spread.set_title(f"verification, {args.trials} unseen trials")
    spread.legend(fontsize=8)
    paths.plot(run.positions[:, :, 0], run.positions[:, :, 1], color="tab:green", lw=0.4, alpha=0.6)
    paths.plot(run.positions[-1, :, 0], run.positions[-1, :, 1], "o", color="tab:green", ms=3)
    paths.plot(run.target[:, 0], run.target[:, 1], "k--", lw=1, label="target")
    paths.set_aspect("equal")
    paths.set_title("a run with the tuned gains")
    paths.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
