"""What a sweep is for: the effect of each slot's rule, error against particle count, and a plain summary.

- **Per-slot effects.** For a slot and two rules a -> b, every pair of plans of the sweep that differ
  only in that slot (a there in one, b in the other, the other three slots equal) is compared on the
  same seed; a seed's effect is the mean over those pairs of error(b) - error(a), and the table gives
  the mean over seeds with a percentile-bootstrap 95% interval over seeds. A slot *matters* in a cell
  when the interval of one of its rule switches excludes zero at the Bonferroni-adjusted level
  1 - 0.05 / m, m the number of switches tested in that cell and metric (12 for four slots of three
  rules): a sweep tests many switches at once, and at the plain 95% level one in twenty would look
  resolved by chance. Each statement names the runs it rests on (2 x pairs x seeds).
- **Particle count.** For cells that differ only in the particle count, each plan's mean error per
  count with its bootstrap interval (a table and a log-log figure); the smoothing reference
  (``gtsam-isam2``, ``gtsam-batch``), whose error does not depend on particles, is drawn as a
  horizontal line.
"""

from __future__ import annotations

import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation import finite_mean
from agents.experiment.files import atomic_write, json_text
from agents.experiment.numerics import distinct_numerics, numerics_lines
from agents.experiment.report import SMOOTHERS, csv_metric, lineage_columns
from agents.experiment.stats import bootstrap_ci
from agents.experiment.store import TaskRecord
from agents.experiment.summary import BOOTSTRAP_SEED
from agents.experiment.sweep import Cell, SweepSpec, is_plan_code
from agents.fastslam.plan import PLAN_LETTERS, SLOTS

__all__ = ["particle_curves", "particles_figure", "plan_table", "slot_effects", "verdict", "write_sweep_outputs"]

#: The rule switches of a slot, from -> to.
RULE_SWITCHES = tuple(itertools.combinations(sorted(PLAN_LETTERS, key="LUC".index), 2))
METRICS = {"position_error_mean": "path error", "landmark_error_mean": "landmark error"}


def _values(spec: SweepSpec, records: list[TaskRecord], metric: str) -> dict[str, dict[str, dict[int, float]]]:
    """cell group -> plan -> seed -> the metric (NaN for a failed run, or where the cell's truth has none).

    The path error is the cell's own path metric (:attr:`Cell.path_metric`: the ATE after alignment
    where the truth is in another frame)."""
    cells = {c.group: c for c in spec.cells()}
    out: dict[str, dict[str, dict[int, float]]] = {}
    for rec in records:
        cell = cells.get(rec.group)
        key = cell.path_metric if cell is not None and metric == "position_error_mean" else metric
        per_plan = out.setdefault(rec.group, {})
        for entry in rec.agents:
            value = entry["metrics"].get(key, math.nan) if entry["status"] == "ok" else math.nan
            per_plan.setdefault(entry["agent"], {})[rec.index] = float(value)
    return out


def _cell_fields(cell: Cell) -> dict[str, Any]:
    return cell.fields()


def slot_effects(spec: SweepSpec, records: list[TaskRecord], metric: str = "position_error_mean") -> list[dict]:
    """One row per (cell, slot, rule switch): the paired effect on ``metric`` (module docstring)."""
    values = _values(spec, records, metric)
    codes = [p for p in spec.plans if is_plan_code(p)]
    rows: list[dict] = []
    for cell in spec.cells():
        first = len(rows)
        per_plan = values.get(cell.group, {})
        for slot, (a, b) in itertools.product(range(len(SLOTS)), RULE_SWITCHES):
            switched = {p: p[:slot] + b + p[slot + 1 :] for p in codes if p[slot] == a}
            pairs = [(p, q) for p, q in switched.items() if q in codes]
            if not pairs:
                continue
            per_seed = []
            baseline = []
            for seed in spec.seeds:
                diffs = [
                    per_plan[q][seed] - per_plan[p][seed]
                    for p, q in pairs
                    if np.isfinite(per_plan.get(p, {}).get(seed, np.nan))
                    and np.isfinite(per_plan.get(q, {}).get(seed, np.nan))
                ]
                if diffs:
                    per_seed.append(float(np.mean(diffs)))
                    baseline.append(float(np.mean([per_plan[p][seed] for p, _ in pairs])))
            d = np.asarray(per_seed)
            lo, hi = bootstrap_ci(d, seed=BOOTSTRAP_SEED) if d.size else (math.nan, math.nan)
            rows.append(
                {
                    **_cell_fields(cell),
                    "metric": metric,
                    "slot": SLOTS[slot],
                    "switch": f"{a}->{b}",
                    "pairs": len(pairs),
                    "seeds": int(d.size),
                    "runs": 2 * len(pairs) * int(d.size),
                    "diff_mean": finite_mean(d),
                    "diff_ci95": [lo, hi],
                    "relative": finite_mean(d) / finite_mean(np.asarray(baseline)) if d.size else math.nan,
                    "per_seed": d,
                }
            )
        tested = rows[first:]
        level = 1.0 - 0.05 / max(len(tested), 1)
        for row in tested:  # resolved at the Bonferroni-adjusted level of the cell's switches
            d = row.pop("per_seed")
            lo, hi = bootstrap_ci(d, level=level, seed=BOOTSTRAP_SEED) if d.size else (math.nan, math.nan)
            row["adjusted_ci"] = [lo, hi]
            row["adjusted_level"] = level
            row["resolved"] = bool(d.size > 1 and (hi < 0 or lo > 0))
    return rows


def plan_table(spec: SweepSpec, records: list[TaskRecord], metric: str = "position_error_mean") -> list[dict]:
    """Per cell and plan: the mean of ``metric`` over seeds with its bootstrap interval, best first."""
    values = _values(spec, records, metric)
    rows = []
    for cell in spec.cells():
        for plan, per_seed in values.get(cell.group, {}).items():
            v = np.asarray([per_seed[s] for s in spec.seeds if s in per_seed])
            rows.append(
                {
                    **_cell_fields(cell),
                    "plan": plan,
                    "metric": metric,
                    "runs": int(np.isfinite(v).sum()),
                    "mean": finite_mean(v),
                    "ci95": list(bootstrap_ci(v, seed=BOOTSTRAP_SEED)),
                }
            )
    return sorted(rows, key=lambda r: (r["scenario"], r["noise"], r["association"], r["particles"], r["mean"]))


def particle_curves(spec: SweepSpec, records: list[TaskRecord], metric: str = "position_error_mean") -> list[dict]:
    """The plan table's rows of the sweeps with more than one particle count, by plan and particle count."""
    if len(spec.particles) < 2:
        return []
    rows = plan_table(spec, records, metric)
    return sorted(rows, key=lambda r: (r["scenario"], r["noise"], r["association"], r["plan"], r["particles"]))


def verdict(spec: SweepSpec, effects: list[dict]) -> list[str]:
    """Plain sentences: which slots' rules matter in each cell, and the runs each statement rests on."""
    lines = []
    for cell in spec.cells():
        rows = [r for r in effects if _cell_fields(cell).items() <= r.items() and r["metric"] == "position_error_mean"]
        if not rows:
            continue
        where = f"{cell.scenario}, {cell.noise} noise, {cell.particles} particles, {cell.association} association"
        if cell.path_metric != "position_error_mean":
            where += f" (path error: {cell.path_metric})"
        matter, idle = [], []
        for slot in SLOTS:
            slot_rows = [r for r in rows if r["slot"] == slot]
            if not slot_rows:
                continue
            resolved = [r for r in slot_rows if r["resolved"]]
            if resolved:
                best = max(resolved, key=lambda r: abs(r["diff_mean"]))
                lo, hi = best["diff_ci95"]
                matter.append(
                    f"{slot} (switching {best['switch']} changes the path error by {best['diff_mean']:+.3f} m, "
                    f"{100 * best['relative']:+.0f}%, 95% CI {lo:+.3f} to {hi:+.3f}, from {best['runs']} runs; "
                    f"{len(resolved)} of {len(slot_rows)} switches resolved)"
                )
            else:
                largest = max(slot_rows, key=lambda r: abs(r["diff_mean"]))
                effect = f"{largest['switch']} {largest['diff_mean']:+.3f} m"
                idle.append(f"{slot} (largest effect {effect}, from {largest['runs']} runs)")
        text = f"- {where}: "
        text += ("the rule matters in " + "; ".join(matter)) if matter else "no slot's rule changes the path error"
        if idle:
            text += ". Not resolved: " + "; ".join(idle)
        lines.append(text + f". {len(spec.seeds)} seeds.")
    if not lines:
        return ["No slot effects: the sweep has no two plan codes that differ in one slot."]
    return lines


def runs_csv(records: list[TaskRecord]) -> str:
    """One row per (cell, seed, plan); with :func:`~agents.experiment.report.lineage_columns` after the metrics."""
    metrics = (*METRICS, *lineage_columns(records), "ate_m", "nees_mean", "wall_time_s")
    fields = ["cell", "seed", "plan", "status", *metrics]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for rec in records:
        for e in rec.agents:
            m = e["metrics"]
            writer.writerow(
                {"cell": rec.group, "seed": rec.index, "plan": e["agent"], "status": e["status"]}
                | {k: csv_metric(m, k) for k in metrics}
            )
    return buffer.getvalue()


def _effects_figure(effects: list[dict], cell: Cell, path: Path) -> bool:
    from matplotlib.figure import Figure

    rows = [r for r in effects if _cell_fields(cell).items() <= r.items() and r["metric"] == "position_error_mean"]
    if not rows:
        return False
    fig = Figure(figsize=(7.0, 0.35 * len(rows) + 1.4))
    ax = fig.subplots()
    y = np.arange(len(rows))[::-1]
    means = np.array([r["diff_mean"] for r in rows])
    lo = np.array([r["diff_ci95"][0] for r in rows])
    hi = np.array([r["diff_ci95"][1] for r in rows])
    for resolved, colour in ((True, "tab:red"), (False, "0.5")):
        sel = np.array([r["resolved"] == resolved for r in rows])
        if sel.any():
            ax.errorbar(means[sel], y[sel], xerr=[means[sel] - lo[sel], hi[sel] - means[sel]], fmt="o",
                        color=colour, ecolor=colour, capsize=3)  # fmt: skip
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_yticks(y, [f"{r['slot']}: {r['switch']}" for r in rows], fontsize=7)
    ax.set_xlabel("paired change of the path error [m] (95% bootstrap CI over seeds; red: resolved)")
    ax.set_title(f"effect of each slot's rule: {cell.noise} noise, {cell.particles} particles", fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return True


def particles_figure(curves: list[dict], key: tuple) -> Any:
    """Error against particle count, log-log, per plan of the (scenario, noise, association) ``key``, the
    smoothing reference as a horizontal level; None when the sweep has no curve there."""
    from matplotlib.figure import Figure

    rows = [r for r in curves if (r["scenario"], r["noise"], r["association"]) == key]
    if not rows:
        return None
    fig = Figure(figsize=(7.0, 4.6))
    ax = fig.subplots()
    for plan in dict.fromkeys(r["plan"] for r in rows):
        mine = sorted((r for r in rows if r["plan"] == plan), key=lambda r: r["particles"])
        n = np.array([r["particles"] for r in mine], dtype=float)
        mean = np.array([r["mean"] for r in mine])
        if plan in SMOOTHERS:  # no particles: one level, the mean over every cell's seeds
            ax.axhline(finite_mean(mean), ls="--", lw=1.2, color="k" if plan == "gtsam-isam2" else "0.45",
                       label=f"{plan} (smoothing reference)")  # fmt: skip
            continue
        lo = np.array([r["ci95"][0] for r in mine])
        hi = np.array([r["ci95"][1] for r in mine])
        (line,) = ax.plot(n, mean, "o-", label=plan)
        ax.fill_between(n, lo, hi, color=line.get_color(), alpha=0.15)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles")
    ax.set_ylabel("time-averaged position error [m]")
    ax.set_title(f"{key[0]}, {key[1]} noise: error against particle count (95% bootstrap CI over seeds)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _fmt(x: float, digits: int = 3) -> str:
    return "-" if not np.isfinite(x) else f"{x:.{digits}f}"


def report_markdown(spec: SweepSpec, summary: dict[str, Any], images: list[str]) -> str:
    """The sweep's report: the verdict, the per-slot effects, the best plans, the particle curves."""
    lines = [
        "# Sweep",
        "",
        f"{len(spec.plans)} plans x {len(spec.cells())} cells x {len(spec.seeds)} seeds "
        f"(first seed {spec.first_seed}); logs {', '.join(dict.fromkeys(c.scenario for c in spec.cells()))}; "
        f"noise {', '.join((spec.noise if spec.scenarios else ()) + (spec.dataset_noise if spec.datasets else ()))}; "
        f"particles {', '.join(map(str, spec.particles))}; association {', '.join(spec.association)}. Errors are "
        "metres, time-averaged over each run. Every plan runs on the same logs with the same estimator seed, "
        "so differences are paired run by run. Intervals are 95% percentile-bootstrap intervals over seeds."
        + (
            " A dataset's seeds are its estimators' seeds (a real log has one realisation); where its truth is "
            "in another frame (Victoria Park's GPS), the path error is the RMSE at the truth after alignment "
            "(`ate_m`) and there is no landmark error."
            if spec.datasets
            else ""
        ),
        "",
        "## Which slots' rules matter",
        "",
        *summary["verdict"],
        "",
        "## Per-slot effects",
        "",
        "A switch a->b of a slot compares every pair of plans that differ only there; the effect is the mean "
        "over those pairs of error(b) - error(a), averaged over seeds (relative: over the mean error of the a plans). "
        "A switch is **resolved** when its Bonferroni-adjusted interval (level 1 - 0.05/m, m the switches tested "
        "in the cell and metric) excludes zero; the table shows the plain 95% interval.",
        "",
        "| log | noise | particles | association | metric | slot | switch | pairs | runs | effect [m] (95% CI) "
        "| relative |",
        "|---|---|---:|---|---|---|---|---:|---:|---|---:|",
    ]
    for r in summary["slot_effects"]:
        lo, hi = r["diff_ci95"]
        mark = " **resolved**" if r["resolved"] else ""
        lines.append(
            f"| {r['scenario']} | {r['noise']} | {r['particles']} | {r['association']} | {METRICS[r['metric']]} "
            f"| {r['slot']} "
            f"| {r['switch']} | {r['pairs']} | {r['runs']} | {r['diff_mean']:+.3f} ({lo:+.3f} to {hi:+.3f}){mark} "
            f"| {100 * r['relative']:+.1f}% |"
        )
    lines += ["", "## Plans, best first (path error)", ""]
    lines += [
        "| log | noise | particles | association | plan | runs | mean [m] (95% CI) |",
        "|---|---|---:|---|---|---:|---|",
    ]
    for cell in spec.cells():
        rows = [r for r in summary["plans"] if _cell_fields(cell).items() <= r.items()]
        shown = rows[:10] + [r for r in rows[10:] if not is_plan_code(r["plan"]) or r["plan"] in _PRESET_CODES]
        for r in shown:
            lines.append(
                f"| {r['scenario']} | {r['noise']} | {r['particles']} | {r['association']} | {_label(r['plan'])} "
                f"| {r['runs']} "
                f"| {_fmt(r['mean'])} ({_fmt(r['ci95'][0])}-{_fmt(r['ci95'][1])}) |"
            )
    if summary["particle_curves"]:
        lines += ["", "## Error against particle count", ""]
        lines += ["| log | noise | plan | particles | runs | mean [m] (95% CI) |", "|---|---|---|---:|---:|---|"]
        for r in summary["particle_curves"]:
            lines.append(
                f"| {r['scenario']} | {r['noise']} | {_label(r['plan'])} | {r['particles']} | {r['runs']} "
                f"| {_fmt(r['mean'])} ({_fmt(r['ci95'][0])}-{_fmt(r['ci95'][1])}) |"
            )
    lines += ["", "## Arithmetic", "", *numerics_lines(summary["numerics"])]
    lines += ["", "## Figures", "", *[f"![{name}]({name})" for name in images]]
    return "\n".join(lines) + "\n"


#: The built-in estimators' codes, named in the plan table.
_PRESET_CODES = {"--LL": "fastslam1", "LLLL": "fastslam2", "UUUU": "ufastslam", "CCCC": "cfastslam", "CCUU": "hybrid"}


def _label(plan: str) -> str:
    return f"{plan} ({_PRESET_CODES[plan]})" if plan in _PRESET_CODES else plan


def write_sweep_outputs(spec: SweepSpec, records: list[TaskRecord], out: str | Path) -> dict[str, Any]:
    """Write runs.csv, summary.json, the figures and report.md; return the summary."""
    out = Path(out)
    effects = [row for metric in METRICS for row in slot_effects(spec, records, metric)]
    summary: dict[str, Any] = {
        "spec": spec.to_mapping(),
        "tasks": len(records),
        "runs": sum(len(r.agents) for r in records),
        "failed_runs": sum(e["status"] != "ok" for r in records for e in r.agents),
        "slot_effects": effects,
        "plans": plan_table(spec, records),
        "particle_curves": particle_curves(spec, records),
        "numerics": distinct_numerics([r.numerics for r in records]),
    }
    summary["verdict"] = verdict(spec, effects)
    atomic_write(out / "runs.csv", runs_csv(records))
    atomic_write(out / "summary.json", json_text(summary))
    images = []
    for cell in spec.cells():
        name = f"slot_effects_{cell.group}.png"
        if _effects_figure(effects, cell, out / name):
            images.append(name)
    for key in dict.fromkeys((c.scenario, c.noise, c.association) for c in spec.cells()):
        name = "particles_" + "_".join(Path(str(k)).stem for k in key).replace(",", "+").replace("=", "") + ".png"
        figure = particles_figure(summary["particle_curves"], key)
        if figure is not None:
            figure.savefig(out / name, dpi=110)
            images.append(name)
    atomic_write(out / "report.md", report_markdown(spec, summary, images))
    return summary
