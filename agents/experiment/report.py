"""What an experiment writes: runs.csv, summary.json, the figures and report.md."""

from __future__ import annotations

import csv
import io
import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.experiment.files import atomic_write, json_text
from agents.experiment.numerics import numerics_lines
from agents.experiment.spec import ExperimentSpec
from agents.experiment.stats import paired_difference, runs_needed
from agents.experiment.store import TaskRecord
from agents.experiment.summary import REFERENCE, per_agent_values, position_metric, summarise

__all__ = ["write_outputs"]

CSV_FIELDS = (
    "noise",
    "seed",
    "agent",
    "position_error_mean",
    "position_error_final",
    "landmark_error_mean",
    "landmark_error_final",
    "nees_mean",
    "wall_time_s",
    "resample_count",
    "covariance_repairs",
    "status",
)
#: runs.csv's columns for a kept lineage (``keep_lineage``): its path's unaligned mean position error [m]
LINEAGE_CSV_FIELDS = ("lineage_position_error_mean",)
HYBRID = "hybrid"
#: The smoothing references: the answer FastSLAM approximates, not a competitor; the claim leaves them out.
SMOOTHERS = ("gtsam-isam2", "gtsam-batch")
#: Fewer runs than this per noise level give no verdict: a paired interval from so few runs says little.
MIN_VERDICT_RUNS = 10


def consistency_section(spec: ExperimentSpec, summary: dict[str, Any]) -> list[str]:
    """The NEES table and what its numbers mean."""
    from agents.experiment.figures import nees_band

    runs = max(int(summary["runs"]), 1)
    pose_band, landmark_band = nees_band(3, runs), nees_band(2, runs)
    lines = [
        "NEES is e^T P^-1 e: the squared estimation error measured in the filter's own covariance. For a "
        "consistent filter it averages the state dimension, 3 for the pose (x, y, heading) and 2 for a "
        f"landmark; at one scan (one landmark) the mean over {runs} runs of a consistent filter falls in "
        f"{pose_band[0]:.2f}-{pose_band[1]:.2f} (pose; the figures' band) and "
        f"{landmark_band[0]:.2f}-{landmark_band[1]:.2f} (landmark) 95% of the time, and the table's averages "
        "over scans and landmarks lie closer to 3 and 2 still. Values far above "
        "mean the filter is overconfident: its covariance is smaller than its error. The pose NEES is taken one "
        "step before each scan (the median over a run's scans beside the mean, which a few scans dominate); the "
        "landmark NEES is over the final map. The figures `nees_<noise>.png` show it over time.",
        "",
        "",
        "NIS is the same test on each scan's innovations: a re-observed landmark's measurement against its "
        "prediction from the predicted pose and map, nu^T S^-1 nu with S = Hs P Hs^T + Hm Sigma Hm^T + R, "
        "weighted over the particles and averaged over the scan's re-observed landmarks. It averages 2 for a "
        "consistent filter; unlike NEES it needs no ground truth, so it can be checked on real logs too. "
        "'-': an agent that records no NIS (the smoothing reference, a plug-in).",
        "",
        "| noise | agent | pose NEES mean | pose NEES median (of run medians) | landmark NEES (final map) "
        "| NIS mean | NIS median |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for noise, block in summary["noise"].items():
        for name, v in block["agents"].items():
            lines.append(
                f"| {noise} | {name} | {v['nees_mean']:.1f} | {v['nees_median']:.1f} | {v['landmark_nees_mean']:.1f} "
                f"| {_or_dash(v['nis_mean'])} | {_or_dash(v['nis_median'])} |"
            )
    return lines


def _or_dash(value: float, digits: int = 2) -> str:
    """A number, or '-' where an agent does not report it (the smoothing reference records no NIS)."""
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def runs_csv(spec: ExperimentSpec, records: list[TaskRecord]) -> str:
    """One row per (noise, seed, agent); with :func:`lineage_columns` after the position errors."""
    at = CSV_FIELDS.index("position_error_final") + 1
    fields = CSV_FIELDS[:at] + lineage_columns(records) + CSV_FIELDS[at:]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for rec in records:
        for entry in rec.agents:
            m, d = entry["metrics"], entry["diagnostics"]
            row = {k: csv_metric(m, k) for k in fields if k in m}
            row.update(
                noise=rec.group,
                seed=rec.index,
                agent=entry["agent"],
                resample_count=d.get("resample_count", ""),
                covariance_repairs=sum((d.get("repairs") or {}).values()) if d.get("repairs") else 0,
                status=entry["status"],
            )
            writer.writerow(row)
    return buffer.getvalue()


def lineage_columns(records: list[TaskRecord]) -> tuple[str, ...]:
    """runs.csv's :data:`LINEAGE_CSV_FIELDS` when some agent of ``records`` kept its lineage
    (``keep_lineage``), else none: the columns stay as they were for every other experiment."""
    kept = any(_is_number(e["metrics"].get(LINEAGE_CSV_FIELDS[0])) for r in records for e in r.agents)
    return LINEAGE_CSV_FIELDS if kept else ()


def csv_metric(metrics: dict[str, Any], key: str) -> Any:
    """``metrics[key]`` for a runs.csv cell: empty where it is absent, and in a lineage column for an agent
    that kept no lineage (its metric is NaN)."""
    value = metrics.get(key, "")
    return "" if key in LINEAGE_CSV_FIELDS and not _is_number(value) else value


def _is_number(value: Any) -> bool:
    """A finite number (a metric an agent does not report is NaN, None or absent)."""
    return isinstance(value, (int, float)) and math.isfinite(value)


def diagnostics(spec: ExperimentSpec, records: list[TaskRecord]) -> dict[str, Any]:
    """Covariance repairs per slot and resampling counts, summed and averaged over runs."""
    out: dict[str, Any] = {}
    for noise in spec.groups:
        for i, name in enumerate(spec.agents):
            entries = [r.agents[i] for r in records if r.group == noise and r.agents[i]["status"] == "ok"]
            repairs: dict[str, int] = {}
            for e in entries:
                for slot, count in (e["diagnostics"].get("repairs") or {}).items():
                    repairs[slot] = repairs.get(slot, 0) + int(count)
            resamples = [e["diagnostics"].get("resample_count") for e in entries]
            resamples = [r for r in resamples if r is not None]
            out.setdefault(noise, {})[name] = {
                "runs_ok": len(entries),
                "repairs_total_by_slot": repairs,
                "resample_count_mean": float(np.mean(resamples)) if resamples else None,
            }
    return out


def _interval(ci: list[float] | tuple[float, float], runs: int, digits: int = 3) -> str:
    """'(lo-hi)', or '(one run)' where a single run gives no interval ('' where there is no value)."""
    if not all(np.isfinite(ci)):
        return ""
    return "(one run)" if runs < 2 else f"({ci[0]:.{digits}f}-{ci[1]:.{digits}f})"


def _value(x: float, digits: int = 3) -> str:
    """A table's number, or '-' where the run defines none (the landmark error where the truth has no map)."""
    return f"{x:.{digits}f}" if np.isfinite(x) else "-"


def verdict(spec: ExperimentSpec, summary: dict[str, Any]) -> list[str]:
    """Plain sentences on the seed paper's claim, computed from the numbers.

    With fewer than :data:`MIN_VERDICT_RUNS` runs per noise level the means are
    reported but no verdict is drawn.
    """
    competitors = [a for a in spec.agents if a not in SMOOTHERS]
    if HYBRID not in competitors or len(competitors) < 2:
        return ["The hybrid was not compared with another estimator, so the paper's claim is not tested here."]
    runs = int(summary["runs"])
    lines = []
    holds_everywhere = True
    stem = position_metric(spec)[1]
    for noise, block in summary["noise"].items():
        agents = {a: v for a, v in block["agents"].items() if a in competitors}
        for metric, label in ((stem, "path"), ("landmark_error", "landmark")):
            means = {a: v[f"{metric}_mean"] for a, v in agents.items()}
            best = min(means, key=lambda a: math.inf if math.isnan(means[a]) else means[a])
            resolved: list[str] = []
            unresolved: list[str] = []
            for other in competitors:
                if other == HYBRID:
                    continue
                key, sign = (
                    (f"{HYBRID}-{other}", 1.0)
                    if f"{HYBRID}-{other}" in block["paired"]
                    else (
                        f"{other}-{HYBRID}",
                        -1.0,
                    )
                )
                lo, hi = (sign * x for x in block["paired"][key][f"{metric}_diff_ci95"])
                lo, hi = min(lo, hi), max(lo, hi)
                (resolved if hi < 0 else unresolved).append(other)
            lowest = best == HYBRID
            holds_everywhere &= lowest and not unresolved
            if lowest:
                text = f"- {noise} noise, {label} error: the hybrid has the lowest mean, {means[HYBRID]:.3f} m."
            else:
                text = (
                    f"- {noise} noise, {label} error: {best} has the lowest mean, {means[best]:.3f} m; "
                    f"the hybrid's is {means[HYBRID]:.3f} m."
                )
            if runs >= MIN_VERDICT_RUNS:
                if resolved:
                    text += (
                        f" The hybrid is better than {', '.join(resolved)} by more than the run-to-run spread "
                        "(the 95% interval of the paired difference lies below zero)."
                    )
                if unresolved:
                    text += (
                        f" Against {', '.join(unresolved)} the 95% interval of the paired difference includes zero"
                        " or lies above it: these runs do not show the hybrid to be better."
                    )
            lines.append(text)
    if runs < MIN_VERDICT_RUNS:
        head = (
            f"**No verdict:** {runs} run(s) per noise level, fewer than the {MIN_VERDICT_RUNS} this report needs "
            "before it compares estimators; the means below are for orientation only."
        )
    elif holds_everywhere:
        head = "**Verdict: the paper's claim holds** in this experiment."
    else:
        head = "**Verdict: the paper's claim is not confirmed** by this experiment."
    smoothers = [a for a in spec.agents if a in SMOOTHERS]
    if smoothers:
        lines.append(
            f"- The smoothing reference ({', '.join(smoothers)}) is what FastSLAM approximates, not a competitor: "
            "it is left out of the claim."
        )
    return [head, "", *lines]


def runs_needed_table(spec: ExperimentSpec, records: list[TaskRecord]) -> list[str]:
    """Markdown rows: paired mean difference, its spread and the runs needed to resolve it."""
    rows = [
        "| noise | pair | metric | mean diff [m] | sd of diff [m] | runs needed (95%, power 0.8) |",
        "|---|---|---|---:|---:|---:|",
    ]
    for noise in spec.groups:
        for (i, a), (j, b) in itertools.combinations(enumerate(spec.agents), 2):
            for metric in (position_metric(spec)[0], "landmark_error_mean"):
                d = paired_difference(
                    per_agent_values(records, noise, i, metric), per_agent_values(records, noise, j, metric)
                )
                need = runs_needed(d["diff_mean"], d["diff_sd"])
                rows.append(
                    f"| {noise} | {a} - {b} | {metric.split('_')[0]} | {d['diff_mean']:+.3f} | {d['diff_sd']:.3f} "
                    f"| {need if need is not None else '-'} |"
                )
    return rows


def write_outputs(spec: ExperimentSpec, records: list[TaskRecord], out: str | Path) -> dict[str, Any]:
    """Write runs.csv, summary.json, diagnostics.json, the figures and report.md; return the summary."""
    from agents.experiment import figures

    out = Path(out)
    summary = summarise(spec, records)
    atomic_write(out / "runs.csv", runs_csv(spec, records))
    atomic_write(out / "summary.json", json_text(summary))
    diag = diagnostics(spec, records)
    atomic_write(out / "diagnostics.json", json_text(diag))
    images = figures.write_figures(spec, records, out)
    atomic_write(out / "report.md", report_markdown(spec, records, summary, diag, images))
    return summary


def summary_table(spec: ExperimentSpec, summary: dict[str, Any]) -> list[str]:
    """Markdown rows of the per-agent means and intervals."""
    _, stem, label = position_metric(spec)
    with_ratio = REFERENCE in spec.agents
    ratio_head = f" {label} / {REFERENCE}'s, run by run (95% CI) |" if with_ratio else ""
    with_lineage = any("lineage" in v for block in summary["noise"].values() for v in block["agents"].values())
    lineage_head = f" lineage path's {label} [m] (95% CI), lower in |" if with_lineage else ""
    rows = [
        f"| noise | agent | {label} [m] (95% CI) |{ratio_head}{lineage_head} landmark error [m] (95% CI) | NEES "
        "| wall time [s] |",
        "|---|---|---|" + ("---|" * (with_ratio + with_lineage)) + "---|---:|---:|",
    ]
    for noise, block in summary["noise"].items():
        for name, v in block["agents"].items():
            p, lm = v[f"{stem}_ci95"], v["landmark_error_ci95"]
            runs = int(summary["runs"])
            ratio = (
                f" {v['ratio_to_reference_mean']:.2f} {_interval(v['ratio_to_reference_ci95'], runs, 2)} |"
                if with_ratio
                else ""
            )
            lineage = ""
            if with_lineage:
                lv = v.get("lineage")
                lineage = (
                    f" {_value(lv[f'{stem}_mean'])} {_interval(lv[f'{stem}_ci95'], runs)}, {lv['lower_runs']} of "
                    f"{runs} |"
                    if lv
                    else " - |"
                )
            rows.append(
                f"| {noise} | {name} | {_value(v[f'{stem}_mean'])} {_interval(p, runs)} |{ratio}{lineage}"
                f" {_value(v['landmark_error_mean'])} {_interval(lm, runs)} | {_value(v['nees_mean'], 1)} "
                f"| {v['wall_time_s_mean']:.2f} |"
            )
    return rows


def report_markdown(
    spec: ExperimentSpec,
    records: list[TaskRecord],
    summary: dict[str, Any],
    diag: dict[str, Any],
    images: list[str],
) -> str:
    """The report: tables, figures, verdict, runs needed, repairs and resampling."""
    failed = [(r.group, r.index, e["agent"], e["status"]) for r in records for e in r.agents if e["status"] != "ok"]
    lines = [
        f"# Comparison on `{summary['scenario']}`",
        "",
        f"{summary['runs']} runs per noise level, {spec.particles} particles, agents: "
        f"{', '.join(spec.agents)}; first seed or robot {spec.indices[0]}. Errors are metres, time-averaged over "
        "each run, then averaged over runs. The tables' intervals are 95% percentile-bootstrap intervals of the "
        "mean over runs; the figures' bands are the mean +/- 1.96 standard errors over runs at each time.",
        "",
        *summary_table(spec, summary),
        "",
        "## The paper's claim",
        "",
        *verdict(spec, summary),
        "",
        "## Consistency",
        "",
        *consistency_section(spec, summary),
        "",
        "## How many runs would resolve each difference",
        "",
        *runs_needed_table(spec, records),
        "",
        "## Covariance repairs and resampling",
        "",
        "A repair is a covariance that a rule produced with a negative eigenvalue, clipped before its square root "
        "was taken (counted per slot, summed over runs).",
        "",
        "| noise | agent | repairs by slot | resamplings per run |",
        "|---|---|---|---:|",
    ]
    for noise, per in diag.items():
        for name, d in per.items():
            repairs = ", ".join(f"{k}: {v}" for k, v in d["repairs_total_by_slot"].items() if v) or "none"
            resample = d["resample_count_mean"]
            lines.append(f"| {noise} | {name} | {repairs} | {'' if resample is None else f'{resample:.1f}'} |")
    lines += ["", "## Arithmetic", "", *numerics_lines(summary["numerics"])]
    lines += ["", "## Figures", ""]
    lines += [f"![{name}]({name})" for name in images]
    if failed:
        lines += ["", "## Failed runs", "", "| noise | seed | agent | status |", "|---|---:|---|---|"]
        lines += [f"| {n} | {s} | {a} | {st} |" for n, s, a, st in failed]
    return "\n".join(lines) + "\n"
