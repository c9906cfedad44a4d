"""Every trial of the declared default-plant protocol against its bar (issue 28, item 5).

Reads what ``training/protocol_default_plant.sh`` wrote (``P/RECIPE-sSEED/convergence.json``,
``P/eval/RECIPE-sSEED/report-tKK/benchmark.json`` and ``pick.txt``) and the bar, the shipped
weights' seed-0 runs of the reporting benchmark (``renders/benchmark/reporting.json``, hybrid,
averaged as the benchmark averages them), and writes one table and one JSON: per trial its
reporting-set figures (visible on the worst path, collisions, free-water RMSE x / y / z, jerk),
by how much each falls short of the bar (positive: worse), whether it meets it, and which trial
the validation pick chose. Seeds or recipes not yet run are listed as such.

    python training/protocol_report.py runs/p5 --out renders/learning/train-mission-default
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np

from odin_mj.apps.provenance import provenance

RECIPES = {"dof": "one network per DOF, mirror-symmetric", "beh": "one network per behavior"}
SEEDS = (30, 31, 32)
TRIALS = 13
FIGURES = ("rmse_free_x", "rmse_free_y", "rmse_free_z", "mean_jerk")


def bar_of(reporting: Path) -> dict:
    """The bar: the hybrid's seed-0 runs of the reporting benchmark, as its summary averages."""
    runs = [
        r
        for r in json.loads(reporting.read_text())["runs"]
        if r["coordinator"] == "hybrid" and r["seed"] == 0
    ]
    if len(runs) != 30:
        sys.exit(f"{reporting}: expected the 30 seed-0 hybrid runs, found {len(runs)}")
    bar = {f: float(np.mean([r[f] for r in runs if r[f] is not None])) for f in FIGURES}
    bar["visible_worst_path"] = min(r["target_visible_fraction"] for r in runs)
    bar["collisions"] = int(sum(r["collisions"] for r in runs))
    return bar


def trial_row(summary: dict, bar: dict) -> dict:
    """One trial's figures, its shortfalls against the bar and whether it meets it."""
    row = {f: summary[f] for f in FIGURES}
    row["visible_worst_path"] = summary["visible_worst_path"]
    row["collisions"] = summary["collisions"]
    row["short"] = {f: row[f] - bar[f] for f in FIGURES}
    row["meets"] = bool(
        row["visible_worst_path"] >= bar["visible_worst_path"]
        and row["collisions"] <= bar["collisions"]
        and all(v <= 0.0 for v in row["short"].values())
    )
    return row


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("protocol", type=Path, help="the protocol's folder (runs/p5)")
    p.add_argument("--reporting", type=Path, default=Path("renders/benchmark/reporting.json"))
    p.add_argument("--out", type=Path, required=True)
    a = p.parse_args(argv)
    bar = bar_of(a.reporting)
    result: dict = {"provenance": provenance(), "bar": bar, "runs": {}}
    lines = [
        "# The default-plant protocol: every trial on the reporting set",
        "",
        "Bar (the shipped weights, seed 0 of renders/benchmark/reporting.json): visible "
        f"{bar['visible_worst_path']:.3f} on the worst path, {bar['collisions']} collisions, "
        f"free water {bar['rmse_free_x']:.3f} / {bar['rmse_free_y']:.3f} / "
        f"{bar['rmse_free_z']:.3f} m, jerk {bar['mean_jerk']:.3f}. Short: the trial's value "
        "less the bar's (positive: worse).",
        "",
    ]
    for recipe, label in RECIPES.items():
        for seed in SEEDS:
            name = f"{recipe}-s{seed}"
            train = a.protocol / name / "convergence.json"
            evals = a.protocol / "eval" / name
            found = sorted(evals.glob("report-t*/benchmark.json"))
            entry: dict = {"recipe": label, "seed": seed, "trained": train.is_file()}
            lines.append(f"## {label}, seed {seed}")
            lines.append("")
            if not train.is_file() or len(found) < TRIALS:
                state = "trained" if train.is_file() else "not trained"
                lines += [f"Not complete: {state}, {len(found)} of {TRIALS} trials evaluated.", ""]
                entry["evaluated"] = len(found)
                result["runs"][name] = entry
                continue
            pick_file = evals / "pick.txt"
            pick = None
            if pick_file.is_file():
                m = re.search(r"pick: .*tune-t(\d+)/", pick_file.read_text())
                pick = int(m.group(1)) if m else None
            rows = {}
            lines += [
                "| trial | visible, worst path | collisions | free water x / y / z (m) | jerk "
                "| short x / y / z / jerk | meets |",
                "|---|---|---|---|---|---|---|",
            ]
            for f in found:
                k = int(f.parent.name.removeprefix("report-t"))
                row = trial_row(json.loads(f.read_text())["summary"]["hybrid"], bar)
                rows[k] = row
                s = row["short"]
                mark = " (pick)" if k == pick else ""
                lines.append(
                    f"| {k}{mark} | {row['visible_worst_path']:.3f} | {row['collisions']} | "
                    f"{row['rmse_free_x']:.3f} / {row['rmse_free_y']:.3f} / "
                    f"{row['rmse_free_z']:.3f} | {row['mean_jerk']:.3f} | "
                    f"{s['rmse_free_x']:+.3f} / {s['rmse_free_y']:+.3f} / "
                    f"{s['rmse_free_z']:+.3f} / {s['mean_jerk']:+.3f} | "
                    f"{'yes' if row['meets'] else 'no'} |"
                )
            met = sum(r["meets"] for r in rows.values())
            lost = sum(r["visible_worst_path"] < 1.0 for r in rows.values())
            lines += [
                "",
                f"{met} of {len(rows)} trials meet the bar; {lost} lose the target on some "
                f"path; the validation pick: trial {pick}.",
                "",
            ]
            entry.update(evaluated=len(rows), pick=pick, trials=rows, meeting=met)
            result["runs"][name] = entry
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "protocol.md").write_text("\n".join(lines))
    (a.out / "protocol.json").write_text(json.dumps(result, indent=1))
    print("\n".join(lines))
    print(f"wrote {a.out}/protocol.md and protocol.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
