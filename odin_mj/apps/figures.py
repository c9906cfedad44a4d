"""The paper's learning figures from a training run (Figs. 9, 10, 11), as JSON + PNG."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from odin_mj.apps.outputs import atomic_savefig, atomic_write_json, prepare_output_dir
from odin_mj.apps.trial import DOFS, TRAINABLE
from odin_mj.behavior.behaviors import ObstacleAvoidanceBehavior, TargetFollowingBehavior
from odin_mj.sim.files import MAX_CONVERGENCE_BYTES, MAX_TRACE_BYTES, read_json


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def convergence_figure(run: Path, out: Path, name: str = "fig11") -> dict:
    """Accumulated reward per episode of every trial, with the average line (Fig. 11)."""
    conv = read_convergence(run)
    rewards = np.array([t["episode_rewards"] for t in conv["trials"]], dtype=float)
    summary = {
        "behavior": conv["behavior"],
        "dof": conv["dof"],
        "learner": conv["config"]["learner"],
        "episodes": rewards.shape[1],
        "trials": rewards.shape[0],
        "mean_per_episode": rewards.mean(axis=0).tolist(),
        "trials_ge_900_per_episode": (rewards >= 900).sum(axis=0).tolist(),
        "wall_time_s": conv.get("wall_time_s"),
        "rewards": rewards.tolist(),
    }
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ep = np.arange(1, rewards.shape[1] + 1)
    for r in rewards:
        ax.plot(ep, r, color="0.6", lw=0.8)
    ax.plot(ep, rewards.mean(axis=0), "k", lw=2.5, label="average")
    ax.axhline(900, color="C3", ls="--", lw=1, label="900")
    ax.set_xlabel("episode (1000 iterations)")
    ax.set_ylabel("accumulated reward")
    ax.set_title(f"{name}: {conv['behavior']} {conv['dof']}, {rewards.shape[0]} trials")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, out / f"{name}.png", dpi=90)
    plt.close(fig)
    atomic_write_json(out / f"{name}.json", summary, indent=1)
    return summary


def trace_figure(run: Path, out: Path, episode: int = 0) -> dict:
    """State (x_t, v_xt), reward and action over a training episode of trial 0 (Fig. 9)."""
    data = read_trace(run / "trials" / f"trace_00_ep{episode:02d}.json")
    rows = np.array(data["rows"], dtype=float)
    plt = _plt()
    fig, axes = plt.subplots(4, 1, figsize=(9, 7), sharex=True)
    for ax, k, label in zip(
        axes, range(1, 5), ["x_t [m]", "v_xt [m/s]", "reward", "a_x"], strict=True
    ):
        ax.plot(rows[:, 0], rows[:, k], lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig. 9: training trial 0, episode {episode + 1}")
    fig.tight_layout()
    atomic_savefig(fig, out / "fig9.png", dpi=90)
    plt.close(fig)
    atomic_write_json(out / "fig9.json", {"episode": episode, **data})
    return {"episode": episode, "n": len(rows)}


def _require_per_dof(behavior, checkpoint: Path) -> None:  # noqa: ANN001
    if behavior.network is not None:
        raise ValueError(
            f"{checkpoint}: one network for the three DOFs (network_per=behavior); the state/"
            "action maps are drawn for per-DOF learners"
        )


def policy_map_figure(checkpoint: Path, out: Path, dof: int = 0) -> dict:
    """Greedy a_x over a grid of x_t and v_xt for a learnt target-following net (Fig. 10).

    A net with the own-velocity input (a third input, ODIN's velocity u_x) is mapped on two
    slices: ODIN at rest (u_x = 0) and ODIN moving with the target (u_x = v_xt, the steady
    state of good tracking)."""
    behavior, meta = TargetFollowingBehavior.load(checkpoint)
    _require_per_dof(behavior, checkpoint)
    learner = behavior.learners[dof]
    xs = np.linspace(-3, 3, 61)
    vs = np.linspace(-0.3, 0.3, 61)
    slices = {"": lambda v: []}
    if behavior.uses_own_velocity:
        slices = {
            "ODIN at rest, u_x = 0": lambda v: [0.0],
            "ODIN with the target, u_x = v_xt": lambda v: [v],
        }
    grids = {
        title: np.array([[learner.greedy(np.array([x, v, *u(v)])) for x in xs] for v in vs])
        for title, u in slices.items()
    }
    plt = _plt()
    fig, axes = plt.subplots(1, len(grids), figsize=(6 * len(grids), 5), squeeze=False)
    for ax, (title, grid) in zip(axes[0], grids.items(), strict=True):
        im = ax.imshow(
            grid,
            origin="lower",
            aspect="auto",
            extent=(xs[0], xs[-1], vs[0], vs[-1]),
            cmap="coolwarm",
            vmin=-1,
            vmax=1,
        )
        fig.colorbar(im, ax=ax, label="greedy a_x")
        ax.set_xlabel("x_t [m]")
        ax.set_ylabel("v_xt [m/s]")
        ax.set_title(title or "greedy a_x")
    fig.suptitle("Fig. 10: learnt state/action map")
    fig.tight_layout()
    atomic_savefig(fig, out / "fig10.png", dpi=90)
    plt.close(fig)
    payload = {"x_t": xs.tolist(), "v_xt": vs.tolist(), "checkpoint": str(checkpoint)}
    if behavior.uses_own_velocity:
        payload["slices"] = {title: grid.tolist() for title, grid in grids.items()}
    else:
        payload["a_x"] = grids[""].tolist()
    atomic_write_json(out / "fig10.json", {**payload, "metadata": meta})
    return {"checkpoint": str(checkpoint)}


def obstacle_map_figure(checkpoint: Path, out: Path) -> dict:
    """Greedy a per DOF over the obstacle centre x_o in [-4, 4] m for a learnt obstacle-
    avoidance behavior (Table I's state/action map; the paper shows none for this behavior).
    A good map moves away from the obstacle inside 3.2 m: a > 0 for x_o < 0, a < 0 for x_o > 0."""
    behavior, meta = ObstacleAvoidanceBehavior.load(checkpoint)
    _require_per_dof(behavior, checkpoint)
    centres = np.linspace(-4, 4, 81)
    actions = {
        "xyz"[d]: [learner.greedy(np.array([c])) for c in centres]
        for d, learner in behavior.learners.items()
    }
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, a in actions.items():
        ax.plot(centres, a, lw=1.5, label=f"a_{name}")
    for edge in (-3.2, -1.6, 1.6, 3.2):
        ax.axvline(edge, color="0.7", lw=0.8, ls="--")
    ax.set_xlabel("obstacle centre x_o [m] (dashed: Table I's 1.6 and 3.2 m)")
    ax.set_ylabel("greedy action")
    ax.set_ylim(-1.1, 1.1)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("Obstacle avoidance: learnt state/action map")
    fig.tight_layout()
    atomic_savefig(fig, out / "oa_map.png", dpi=90)
    plt.close(fig)
    payload = {"x_o": centres.tolist(), "actions": actions, "checkpoint": str(checkpoint)}
    atomic_write_json(out / "oa_map.json", {**payload, "metadata": meta})
    return {"checkpoint": str(checkpoint)}


def learning_figures(run: str | Path, out: str | Path) -> dict:
    """Figs. 9-11 from a target-following run (x: Fig. 11 itself; y, z: the same convergence
    summary); an obstacle-avoidance run gives its convergence summary and its learnt map.

    Every input (convergence.json, the trace, trial 0's checkpoint) is read and checked before
    the output folder is made or anything is drawn: a corrupt or unfinished run writes nothing.
    """
    run, out = Path(run), Path(out)
    conv = read_convergence(run)
    trace = run / "trials" / "trace_00_ep00.json"
    ckpt = run / "trials" / "trial_00.ckpt"
    want_fig9 = conv["behavior"] == "target-following" and trace.exists()
    want_map = ckpt.exists() if conv["behavior"] == "obstacle-avoidance" else want_fig9
    if want_fig9:
        read_trace(trace)
    if want_map:
        # A behavior with one network for its three DOFs has no per-DOF map to draw.
        want_map = _load_checkpoint(conv["behavior"], ckpt)
    out = prepare_output_dir(out)
    name = (
        "fig11"
        if (conv["behavior"], conv["dof"]) == ("target-following", "x")
        else f"convergence_{conv['behavior']}_{conv['dof']}"
    )
    if conv["behavior"] == "mission":
        name = "convergence_mission"
    result = {"convergence": convergence_figure(run, out, name)}
    if conv["behavior"] == "mission":
        result["per_behavior"] = mission_curves_figure(conv, out)
    if want_fig9:
        result["fig9"] = trace_figure(run, out)
    if want_fig9 and want_map:
        dof = {"x": 0, "y": 1, "z": 2, "all": 0}[conv["dof"]]
        result["fig10"] = policy_map_figure(ckpt, out, dof)
    if conv["behavior"] == "obstacle-avoidance" and want_map:
        result["oa_map"] = obstacle_map_figure(ckpt, out)
    return result


def _read_json(path: Path, what: str, kind: str, max_bytes: int) -> dict:
    """A run's JSON file ``kind`` (a regular file of at most ``max_bytes`` holding a JSON
    object, ``odin_mj.sim.files.read_json``): FileNotFoundError "no {what} {path}" where
    there is none, FileRejected (a ValueError) naming the fault otherwise."""
    try:
        return read_json(path, max_bytes, kind)
    except FileNotFoundError:
        raise FileNotFoundError(f"no {what} {path}") from None


def read_convergence(run: str | Path) -> dict:
    """A training run's convergence.json, checked: ValueError names what is wrong (not JSON,
    another schema, rewards that are not finite numbers, trials of unequal length) and an
    unfinished run (fewer trials than its config asks for) is refused too."""
    run = Path(run)
    if not run.is_dir():
        raise FileNotFoundError(f"training run folder not found: {run}")
    path = run / "convergence.json"
    conv = _read_json(
        path,
        "convergence.json (not a training run, or no trial finished yet):",
        "convergence file of `odin-mj train`",
        MAX_CONVERGENCE_BYTES,
    )
    bad = f"{path}: not a convergence file of `odin-mj train`"
    for key in ("behavior", "dof", "config", "trials"):
        if key not in conv:
            raise ValueError(f"{bad} (no {key!r})")
    names = (conv["behavior"], conv["dof"])
    if (
        not all(isinstance(n, str) for n in names)
        or names[0] not in TRAINABLE
        or names[1] not in DOFS
    ):
        raise ValueError(f"{bad} (behavior {conv['behavior']!r}, dof {conv['dof']!r})")
    config, trials = conv["config"], conv["trials"]
    if not isinstance(config, dict) or not isinstance(config.get("learner"), str):
        raise ValueError(f"{bad} ('config' has no learner)")
    if not isinstance(trials, list) or not trials:
        raise ValueError(f"{bad} ('trials' is not a non-empty list)")
    lengths = set()
    for k, trial in enumerate(trials):
        rewards = trial.get("episode_rewards") if isinstance(trial, dict) else None
        if (
            not isinstance(rewards, list)
            or not rewards
            or not all(
                isinstance(r, (int, float)) and not isinstance(r, bool) and math.isfinite(r)
                for r in rewards
            )
        ):
            raise ValueError(f"{bad} (trial {k}: episode_rewards is not a list of finite numbers)")
        lengths.add(len(rewards))
    if len(lengths) > 1:
        raise ValueError(f"{bad} (trials have different numbers of episodes: {sorted(lengths)})")
    expected = config.get("trials")
    if isinstance(expected, int) and len(trials) < expected:
        raise ValueError(
            f"{path}: the run is unfinished ({len(trials)} of {expected} trials); rerun its "
            "`odin-mj train` command to finish it"
        )
    return conv


def read_trace(path: Path) -> dict:
    """A training trace (trials/trace_00_epNN.json), checked: rows of 5 finite numbers."""
    data = _read_json(Path(path), "training trace", "training trace", MAX_TRACE_BYTES)
    rows = data.get("rows")
    try:
        ok = rows is not None and len(rows) > 0 and np.isfinite(np.array(rows, float)).all()
        ok = ok and np.array(rows, float).shape[1:] == (5,)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(
            f"{path}: not a training trace (rows of t, state, velocity, reward, action)"
        )
    return data


def _load_checkpoint(behavior: str, path: Path) -> bool:
    """Check a run's checkpoint; whether it holds per-DOF learners (which the maps draw)."""
    cls = TargetFollowingBehavior if behavior == "target-following" else ObstacleAvoidanceBehavior
    loaded, _ = cls.load(path)  # WeightsError (a ValueError) names a bad file
    return loaded.network is None


def mission_curves_figure(conv: dict, out: Path) -> dict:
    """``odin-mj train mission``: each behavior's critic per DOF, summed over each episode,
    mean and range over the trials (``episode_rewards_by_behavior``); PNG + JSON."""
    plt = _plt()
    trials = conv["trials"]
    names = list(trials[0]["episode_rewards_by_behavior"][0])
    curves: dict = {}
    fig, axes = plt.subplots(1, len(names), figsize=(5 * len(names), 3.6), squeeze=False)
    for ax, name in zip(axes[0], names, strict=True):
        curves[name] = {}
        for k, dof in enumerate("xyz"):
            r = np.array([[e[name][dof] for e in t["episode_rewards_by_behavior"]] for t in trials])
            episodes = np.arange(1, r.shape[1] + 1)
            ax.plot(episodes, r.mean(axis=0), f"C{k}", label=dof)
            ax.fill_between(episodes, r.min(axis=0), r.max(axis=0), color=f"C{k}", alpha=0.15)
            curves[name][dof] = {"mean": r.mean(axis=0).tolist(), "min": r.min(axis=0).tolist()}
        ax.set_title(f"{name}: critic summed per episode")
        ax.set_xlabel("episode")
        ax.set_ylabel("accumulated reward")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"train mission: {len(trials)} trials, mean and range")
    fig.tight_layout()
    atomic_savefig(fig, out / "mission_curves.png", dpi=90)
    plt.close(fig)
    atomic_write_json(out / "mission_curves.json", curves)
    return curves
