"""Tables for docs/physics.md from mission outputs (before/after the plant changes).

Usage:
    python scripts/physics_summary.py before_after BEFORE_DIR AFTER_DIR OUT_STEM
    python scripts/physics_summary.py currents RUN_DIR OUT_STEM

BEFORE_DIR / AFTER_DIR hold `mission-<path>-<coordinator>/metrics.json`, `fault-<name>/` and
`bench.json` (scripts/physics_measurements.sh writes them); RUN_DIR holds
`current-<across|along|random>-<speed>-<coordinator>/` and `realistic-<coordinator>/`.
Writes OUT_STEM.json and OUT_STEM.md.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

PATHS = ("default", "holdout", "walls", "walls-holdout")
COORDINATORS = ("hybrid", "subsumption", "schema")
FAULTS = ("thruster", "dropout", "lost")
CURRENTS = ("across-0.05", "across-0.1", "along-0.05", "along-0.1", "random-0.05")


def _metrics(folder: Path) -> dict | None:
    path = folder / "metrics.json"
    if not path.is_file():
        return None
    m = json.loads(path.read_text())
    free = m["tracking_rmse_free_water_m"]
    return {
        "rmse_m": [round(m["tracking_rmse_m"][k], 3) for k in "xyz"],
        "free_rmse_m": [None if free[k] is None else round(free[k], 3) for k in "xyz"],
        "visible": round(m["target_visible_fraction"], 3),
        "collisions": m["collisions"],
        "min_clearance_m": round(m["min_clearance_m"], 2),
        "path_length_m": round(m["path_length_m"], 1),
        "mean_jerk": round(m["mean_jerk"], 3),
    }


def _fmt(v: list) -> str:
    return " / ".join("–" if x is None else f"{x:.2f}" for x in v)


def _row(label: str, m: dict | None) -> str:
    if m is None:
        return f"| {label} | (missing) | | | | | |"
    return (
        f"| {label} | {_fmt(m['rmse_m'])} | {_fmt(m['free_rmse_m'])} | {m['visible']:.3f} | "
        f"{m['collisions']} | {m['min_clearance_m']:.2f} | {m['mean_jerk']:.2f} |"
    )


HEADER = (
    "| run | RMSE x / y / z (m) | free x / y / z (m) | visible | collisions | "
    "min clearance (m) | mean jerk |\n|---|---|---|---|---|---|---|"
)


def before_after(before: Path, after: Path, out: Path) -> None:
    data: dict = {"missions": {}, "faults": {}, "bench": {}}
    lines = [HEADER]
    for path in PATHS:
        for coord in COORDINATORS:
            name = f"mission-{path}-{coord}"
            b, a = _metrics(before / name), _metrics(after / name)
            data["missions"][f"{path}/{coord}"] = {"before": b, "after": a}
            lines += [_row(f"{path} {coord}, before", b), _row(f"{path} {coord}, after", a)]
    for fault in FAULTS:
        name = f"fault-{fault}"
        b, a = _metrics(before / name), _metrics(after / name)
        data["faults"][fault] = {"before": b, "after": a}
        lines += [_row(f"fault {fault}, before", b), _row(f"fault {fault}, after", a)]
    keys = (
        "our_step_us",
        "physics_overhead_ratio",
        "controller_adaptive_us_per_call",
        "closed_loop_ms_per_sim_s",
        "train_iterations_per_s",
    )
    bench_lines = ["| bench | before | after |", "|---|---|---|"]
    for key in keys:
        vals = []
        for folder in (before, after):
            path = folder / "bench.json"
            vals.append(json.loads(path.read_text()).get(key) if path.is_file() else None)
        data["bench"][key] = {"before": vals[0], "after": vals[1]}
        bench_lines.append(
            f"| {key} | " + " | ".join("–" if v is None else f"{v:.3g}" for v in vals) + " |"
        )
    out.with_suffix(".json").write_text(json.dumps(data, indent=1))
    out.with_suffix(".md").write_text("\n".join(lines + [""] + bench_lines) + "\n")


def currents(run: Path, out: Path) -> None:
    data: dict = {}
    lines = [HEADER]
    for current in CURRENTS:
        for coord in COORDINATORS:
            m = _metrics(run / f"current-{current}-{coord}")
            data[f"{current}/{coord}"] = m
            lines.append(_row(f"current {current} m/s, {coord}", m))
    for coord in COORDINATORS:
        m = _metrics(run / f"realistic-{coord}")
        data[f"realistic-sensors/{coord}"] = m
        lines.append(_row(f"realistic sensors, {coord}", m))
    out.with_suffix(".json").write_text(json.dumps(data, indent=1))
    out.with_suffix(".md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "before_after":
        before_after(Path(sys.argv[2]), Path(sys.argv[3]), Path(sys.argv[4]))
    elif len(sys.argv) == 4 and sys.argv[1] == "currents":
        currents(Path(sys.argv[2]), Path(sys.argv[3]))
    else:
        sys.exit(__doc__)
