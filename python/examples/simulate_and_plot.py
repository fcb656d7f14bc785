"""Simulate the paper's flock with and without a realistic robot, and plot
the paths and the tracking error with matplotlib.

    python python/examples/simulate_and_plot.py --out flock.png

(docs/python.md shows the figure it draws.)
"""

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import flocktune  # noqa: E402


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="flock.png", help="the figure (PNG)")
    parser.add_argument("--steps", type=int, default=400)
    args = parser.parse_args()

    ideal = flocktune.simulate(agents=45, steps=args.steps, seed=1)
    robot = flocktune.simulate(
        agents=45,
        steps=args.steps,
        seed=1,
        robot="small-ground",
        disturbance="realistic",
        safety_filter=True,
        barriers="sampled",
    )

    fig, (paths, error) = plt.subplots(1, 2, figsize=(11, 4.5))
    for run, colour, label in [(ideal, "tab:blue", "paper's point robots"), (robot, "tab:orange", "small ground robots")]:
        # positions: (steps + 1, robots, 2); every robot's path, then the last positions.
        paths.plot(run.positions[:, :, 0], run.positions[:, :, 1], color=colour, lw=0.4, alpha=0.5)
        paths.plot(run.positions[-1, :, 0], run.positions[-1, :, 1], "o", color=colour, ms=3, label=label)
        error.plot(run.t, run.metrics["com_error"], color=colour, label=label)
    paths.plot(ideal.target[:, 0], ideal.target[:, 1], "k--", lw=1, label="target")
    paths.set_aspect("equal")
    paths.set_title("paths (x, y)")
    paths.legend(loc="best", fontsize=8)
    error.set_xlabel("t")
    error.set_ylabel("||CoM - target||")
    error.set_title("tracking error")
    error.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(
        f"F = {ideal.summary['cost_f']:.4g} (paper's robots), {robot.summary['cost_f']:.4g} (ground robots); "
        f"wrote {args.out}"
    )


if __name__ == "__main__":
    main()
