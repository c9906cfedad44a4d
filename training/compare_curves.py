"""Learning curves of several training runs on one plot (Fig. 11 style: the accumulated reward
of every trial per episode, the mean bold), with a JSON of what is drawn.

    .venv/bin/python training/compare_curves.py --out renders/learning/network-per \
        "per DOF=runs/tf-all-dof" "one network=runs/tf-all-net"
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from odin_mj.apps.figures import read_convergence
from odin_mj.apps.outputs import atomic_savefig, atomic_write_json, prepare_output_dir


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "runs", nargs="+", help="LABEL=RUN (a train output folder; the last = splits)"
    )
    parser.add_argument("--out", required=True, help="output folder (curves.png, curves.json)")
    parser.add_argument("--name", default="curves", help="file name stem")
    args = parser.parse_args()
    runs = {}
    for item in args.runs:
        label, sep, run = item.rpartition("=")
        if not sep or not label or not run:
            parser.error(f"expected LABEL=RUN, got {item!r}")
        runs[label] = Path(run)
    curves = {}
    for label, run in runs.items():
        try:
            conv = read_convergence(run)  # checked before anything is written
        except (OSError, ValueError) as exc:
            parser.error(str(exc))
        rewards = np.array([t["episode_rewards"] for t in conv["trials"]], dtype=float)
        curves[label] = {
            "run": str(run),
            "behavior": conv["behavior"],
            "dof": conv["dof"],
            "rewards": rewards.tolist(),
            "mean_per_episode": rewards.mean(axis=0).tolist(),
            "trials_ge_900_per_episode": (rewards >= 900).sum(axis=0).tolist(),
            "wall_time_s": conv.get("wall_time_s"),
        }
    out = prepare_output_dir(Path(args.out))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, (label, c) in enumerate(curves.items()):
        rewards = np.array(c["rewards"])
        episodes = np.arange(1, rewards.shape[1] + 1)
        colour = f"C{k}"
        for trial in rewards:
            ax.plot(episodes, trial, color=colour, lw=0.6, alpha=0.35)
        ax.plot(
            episodes,
            rewards.mean(axis=0),
            color=colour,
            lw=2.2,
            label=f"{label} ({rewards.shape[0]} trials)",
        )
    ax.axhline(900, color="k", lw=0.6, ls=":")
    ax.set_xlabel("episode (1000 periods)")
    ax.set_ylabel("accumulated reward per episode")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, out / f"{args.name}.png", dpi=90)
    plt.close(fig)
    atomic_write_json(out / f"{args.name}.json", curves)
    for label, c in curves.items():
        print(label, "trials >= 900:", c["trials_ge_900_per_episode"])


if __name__ == "__main__":
    main()
