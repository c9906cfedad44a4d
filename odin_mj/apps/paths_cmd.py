"""`odin-mj paths --random N --path-seed S --out DIR`: random target paths as CSVs and an overview.

Writes DIR/random-s<S>-<i>.csv (``t,x,y,z``, the shipped format: ``--target-path`` takes them),
DIR/paths.json (the envelope, the pool as read from the model, each path's swing parameters)
and DIR/paths.png (top and side views). The generator and its envelope:
``odin_mj.tasks.pathgen``.
"""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from odin_mj.apps.outputs import (
    atomic_savefig,
    atomic_write_json,
    atomic_write_text,
    prepare_output_dir,
)
from odin_mj.tasks.pathgen import (
    GeneratedPath,
    PathGenConfig,
    PoolGeometry,
    generate_paths,
    path_csv,
)

__all__ = ["plot_paths", "random_paths", "write_paths"]


def write_paths(
    paths: list[GeneratedPath],
    out: str | Path,
    geometry: PoolGeometry,
    config: PathGenConfig | None = None,
    figure: bool = True,
) -> list[Path]:
    """Write each path as ``out/<name>.csv``, ``out/paths.json`` and (``figure``)
    ``out/paths.png``; return the CSV files in order."""
    out = prepare_output_dir(out)
    files = []
    for g in paths:
        file = out / f"{g.name}.csv"
        atomic_write_text(file, path_csv(g.path))
        files.append(file)
    atomic_write_json(
        out / "paths.json",
        {
            "config": (config or PathGenConfig()).to_dict(),
            "pool": asdict(geometry),
            "paths": [g.summary() for g in paths],
        },
        indent=1,
    )
    if figure:
        plot_paths(paths, geometry, out / "paths.png")
    return files


def random_paths(
    n: int, seed: int, out: str | Path, config: PathGenConfig | None = None, figure: bool = True
) -> list[Path]:
    """Generate ``n`` paths of ``seed`` in the shipped pool and write them into ``out``."""
    geometry = PoolGeometry.from_model()
    paths = generate_paths(n, seed, config, geometry)
    return write_paths(paths, out, geometry, config, figure)


def plot_paths(paths: list[GeneratedPath], geometry: PoolGeometry, file: str | Path) -> None:
    """Top (lateral against forward) and side (forward against depth) views in the pool."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lat, fwd = geometry.lateral_axis, geometry.forward_axis
    views = (("top view", lat, fwd), ("side view", fwd, 2))
    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    start = geometry.start()
    for ax, (title, i, j) in zip(axes, views, strict=True):
        ax.add_patch(
            plt.Rectangle(
                (geometry.low[i], geometry.low[j]),
                geometry.high[i] - geometry.low[i],
                geometry.high[j] - geometry.low[j],
                fill=False,
                lw=2,
                color="k",
            )
        )
        for k, g in enumerate(paths):
            pos = g.path.position(np.linspace(0.0, g.path.period, 600))
            ax.plot(pos[:, i], pos[:, j], lw=1, color=f"C{k % 10}", label=g.name)
        ax.plot(geometry.start_position[i], geometry.start_position[j], "ks", label="ODIN start")
        ax.plot(start[i], start[j], "k^", label="target start")
        ax.set_aspect("equal")
        ax.set_xlabel("xyz"[i] + " [m] (world)")
        ax.set_ylabel("xyz"[j] + " [m] (world)")
        ax.set_title(f"{title} (pool interior in black)")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{len(paths)} random target paths")
    fig.tight_layout()
    atomic_savefig(fig, file, dpi=90)
    plt.close(fig)
