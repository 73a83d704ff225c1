"""Pool ``bench_utias.py`` result files into the #11 targets' figures, refusing runs that disagree.

Each file holds rows of one (robot, seed, estimator, association) run. The pool keeps one row per run;
a run that two files hold with different ATEs was recorded by different code or arithmetic, and the
pool refuses it (naming the run and both files) instead of averaging two draws; so it does runs of one
estimator, association and robot that name different settings (:data:`SETTINGS`: the particles, the
range cut, the odometry's scale and curvature, ``options``, ``log_noise``; a field that older files do
not record is not checked). Known association's runs may have other settings than the
estimated association's (a gate that only the latter uses, say). Per estimator it
reports, over the runs that both associations hold: the mean ATE with known and with estimated (ML)
association, the ratio of the two means (the target: at most 1.5), the ML map's mean OSPA (the target:
at most 1.0 m), each with the standard error of its mean over runs, the ML runs flagged as diverged,
and, given dead reckoning's rows (``bench_utias.py --estimators deadreckoning --associations known``
with the same odometry), the ML runs and robots whose mean ends above dead reckoning's ATE.

Run: ``python benchmarks/pool_utias.py FILE [FILE ...] [--known FILE ...] [--baseline FILE ...]
[--dead-reckoning FILE] [--name NAME]`` (``--known``: files whose known-association rows alone are pooled, to
pair an ML setting's files with the defaults' known runs; ``--baseline``: files of another setting on the
same seeds, whose ML runs the pooled ML runs are paired with, run by run); prints a
Markdown table and, with ``--name``, writes benchmarks/results/local/<name>.json.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from _results import save_result

KEY = ("robot", "seed", "estimator", "association")
#: What a run was run with, as its row records it: one pool holds one value of each per estimator,
#: association and robot (the odometry scale differs from robot to robot).
SETTINGS = ("particles", "max_range_m", "merge_clusters_m", "odometry_scale", "odometry_curvature_rad_per_m",
            "options", "log_noise")  # fmt: skip


def pooled_rows(files: dict[str, list[dict]]) -> list[dict]:
    """One row per run over ``files`` (name -> rows); ValueError if two files disagree on a run's ATE, or
    runs of one estimator, association and robot on a setting (:data:`SETTINGS`)."""
    runs: dict[tuple, tuple[str, dict]] = {}
    for name, rows in files.items():
        for row in rows:
            key = tuple(row[k] for k in KEY)
            if key in runs and runs[key][1]["ate_m"] != row["ate_m"]:
                raise ValueError(
                    f"run {dict(zip(KEY, key, strict=True))} has ATE {runs[key][1]['ate_m']!r} in {runs[key][0]} and "
                    f"{row['ate_m']!r} in {name}: the files were recorded by different code or arithmetic"
                )
            runs.setdefault(key, (name, row))
    settings: dict[tuple, tuple[str, dict]] = {}  # (estimator, association, robot) -> (file, its settings)
    for name, rows in files.items():
        for row in rows:
            these = {k: row[k] for k in SETTINGS if k in row}
            first_name, first = settings.setdefault((row["estimator"], row["association"], row["robot"]), (name, these))
            differ = {k for k in these.keys() & first.keys() if these[k] != first[k]}
            if differ:  # a field that either file does not record (older rows name no options) is not checked
                raise ValueError(
                    f"{row['estimator']} ({row['association']} association, robot {row['robot']}) ran with "
                    f"{ {k: first[k] for k in sorted(differ)} } in {first_name} and "
                    f"{ {k: these[k] for k in sorted(differ)} } in {name}: one pool holds one setting"
                )
    return [row for _, row in runs.values()]


def _mean_se(values: list[float]) -> tuple[float, float]:
    x = np.asarray(values, dtype=np.float64)
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(x.size)) if x.size > 1 else math.nan


def _finite(run: dict, key: str) -> float:
    value = run[key]
    if value is None or not math.isfinite(value):
        raise ValueError(f"run {dict((k, run[k]) for k in KEY)} has {key} = {value!r}: a pool takes finite scores")
    return float(value)


def paired(rows: list[dict], baseline: list[dict], estimator: str) -> dict | None:
    """``estimator``'s ML runs minus the same (robot, seed) runs of ``baseline`` (another setting, the same
    seeds): mean differences of ATE and map OSPA with their standard errors; None without a common run."""
    ours = {(r["robot"], r["seed"]): r for r in rows if r["estimator"] == estimator and r["association"] == "ml"}
    theirs = {(r["robot"], r["seed"]): r for r in baseline if r["estimator"] == estimator and r["association"] == "ml"}
    common = sorted(ours.keys() & theirs.keys())
    if not common:
        return None
    out: dict = {"runs": len(common)}
    for key, stem in (("ate_m", "ate"), ("map_ospa_m", "map_ospa")):
        diff = [_finite(ours[k], key) - _finite(theirs[k], key) for k in common]
        out[f"{stem}_diff_mean_m"], out[f"{stem}_diff_se_m"] = _mean_se(diff)
    out["ate_lower_runs"] = int(sum(ours[k]["ate_m"] < theirs[k]["ate_m"] for k in common))
    return out


def summary(
    rows: list[dict], dead_reckoning: dict[int, float] | None = None, baseline: list[dict] | None = None
) -> dict[str, dict]:
    """Per estimator, over the (robot, seed) runs it has with both associations: the targets' figures;
    with ``baseline`` (rows of another setting), also the ML runs' paired differences from it (:func:`paired`)."""
    out = {}
    for name in dict.fromkeys(r["estimator"] for r in rows if r["estimator"] != "deadreckoning"):
        by = {a: {(r["robot"], r["seed"]): r for r in rows if r["estimator"] == name and r["association"] == a}
              for a in ("known", "ml")}  # fmt: skip
        both = sorted(set(by["known"]) & set(by["ml"]))
        if not both:
            continue
        for k in both:  # a NaN would travel into every mean
            _finite(by["known"][k], "ate_m"), _finite(by["ml"][k], "ate_m"), _finite(by["ml"][k], "map_ospa_m")
        known, ml = ([by[a][k]["ate_m"] for k in both] for a in ("known", "ml"))
        (known_mean, known_se), (ml_mean, ml_se) = _mean_se(known), _mean_se(ml)
        ospa_mean, ospa_se = _mean_se([by["ml"][k]["map_ospa_m"] for k in both])
        entry = {
            "runs": len(both),
            "seeds": sorted({s for _, s in both}),
            "known_ate_mean_m": known_mean,
            "known_ate_se_m": known_se,
            "ml_ate_mean_m": ml_mean,
            "ml_ate_se_m": ml_se,
            "ml_over_known": ml_mean / known_mean,
            "map_ospa_mean_m": ospa_mean,
            "map_ospa_se_m": ospa_se,
            "ml_diverged_runs": int(sum(bool(by["ml"][k]["diverged"]) for k in both)),
        }
        if dead_reckoning:
            above = [k for k in both if by["ml"][k]["ate_m"] > dead_reckoning[k[0]]]
            entry["ml_runs_above_dead_reckoning"] = [
                {"robot": r, "seed": s, "ate_m": by["ml"][(r, s)]["ate_m"], "dead_reckoning_ate_m": dead_reckoning[r]}
                for r, s in above
            ]
            robots = sorted({r for r, _ in both})
            means = {r: float(np.mean([by["ml"][k]["ate_m"] for k in both if k[0] == r])) for r in robots}
            entry["ml_robot_means_above_dead_reckoning"] = [r for r in robots if means[r] > dead_reckoning[r]]
        if baseline is not None:
            entry["ml_paired_with_baseline"] = paired(rows, baseline, name)
        out[name] = entry
    return out


def table(pooled: dict[str, dict]) -> str:
    """The README's rows: one per estimator."""
    lines = [
        "| estimator | runs (seeds) | known: mean ATE [m] | ML: mean ATE [m] | ML / known | ML map OSPA [m] "
        "| ML runs above dead reckoning | flagged |",
        "|---|---|---:|---:|---:|---:|---|---:|",
    ]
    for name, e in pooled.items():
        above = e.get("ml_runs_above_dead_reckoning")
        above_text = "-" if above is None else f"{len(above)} of {e['runs']}"
        lines.append(
            f"| {name} | {e['runs']} ({e['seeds'][0]}-{e['seeds'][-1]}) | {e['known_ate_mean_m']:.3f} "
            f"(SE {e['known_ate_se_m']:.3f}) | {e['ml_ate_mean_m']:.3f} (SE {e['ml_ate_se_m']:.3f}) "
            f"| {e['ml_over_known']:.2f} | {e['map_ospa_mean_m']:.3f} (SE {e['map_ospa_se_m']:.3f}) | {above_text} "
            f"| {e['ml_diverged_runs']} |"
        )
    pairs = {name: e["ml_paired_with_baseline"] for name, e in pooled.items() if e.get("ml_paired_with_baseline")}
    if pairs:
        lines += ["", "| estimator | ML runs paired | ATE - baseline's [m] | OSPA - baseline's [m] | ATE lower in |",
                  "|---|---:|---:|---:|---:|"]  # fmt: skip
        for name, d in pairs.items():
            lines.append(
                f"| {name} | {d['runs']} | {d['ate_diff_mean_m']:+.3f} (SE {d['ate_diff_se_m']:.3f}) "
                f"| {d['map_ospa_diff_mean_m']:+.3f} (SE {d['map_ospa_diff_se_m']:.3f}) | {d['ate_lower_runs']} |"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, dict]:
    """The command line (the module docstring); returns :func:`summary`'s figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path, help="bench_utias.py result files")
    parser.add_argument("--known", nargs="+", type=Path, default=[], metavar="FILE",
                        help="files whose known-association rows alone are pooled (their other rows are left out): "
                        "the defaults' known runs beside files of an ML setting")  # fmt: skip
    parser.add_argument("--baseline", nargs="+", type=Path, default=[], metavar="FILE",
                        help="files of another setting on the same seeds: the ML runs' paired differences")  # fmt: skip
    parser.add_argument("--dead-reckoning", type=Path, help="a result file with dead reckoning's rows")
    parser.add_argument("--name", help="results file name (none: print only)")
    args = parser.parse_args(argv)

    def rows_of(path: Path) -> list[dict]:
        data = json.loads(path.read_text())
        return data["rows"] if isinstance(data, dict) else data  # a committed file wraps its rows with a note

    files = {str(p): rows_of(p) for p in args.files}
    files |= {f"{p} (known)": [r for r in rows_of(p) if r["association"] == "known"] for p in args.known}
    rows = pooled_rows(files)
    reference = None
    if args.dead_reckoning:
        dr_rows = [r for r in rows_of(args.dead_reckoning) if r["estimator"] == "deadreckoning"]
        if not dr_rows:
            parser.error(f"--dead-reckoning: {args.dead_reckoning} holds no deadreckoning rows")
        reference = {r["robot"]: r["ate_m"] for r in dr_rows}
        scale = {r["robot"]: r["odometry_scale"] for r in dr_rows}
        other = next((r for r in rows if scale.get(r["robot"], r["odometry_scale"]) != r["odometry_scale"]), None)
        if other is not None:
            parser.error(f"--dead-reckoning: robot {other['robot']}'s odometry scale {scale[other['robot']]} is not "
                         f"the runs' {other['odometry_scale']}")  # fmt: skip
    baseline = pooled_rows({str(p): rows_of(p) for p in args.baseline}) if args.baseline else None
    pooled = summary(rows, reference, baseline)
    print(table(pooled))
    if args.name:
        save_result(
            args.name, {"files": list(files), "baseline": [str(p) for p in args.baseline], "estimators": pooled}
        )
    return pooled


if __name__ == "__main__":
    main()
