"""Kim, Sakthivel and Chung's (IEEE T-RO 2008) three simulation studies, rerun and checked against their claims.

Each study is one command of the project (printed and run here):

- preliminary experiment (Sec. V-A, Fig. 3, Table II): ``slam-sweep benchmarks/sweeps/kim_preliminary.toml``;
- noise study (Sec. V-B, Fig. 4): ``slam-sweep benchmarks/sweeps/kim_noise.toml``;
- consistency study (Sec. V-C, Fig. 7): ``slam-compare --scenario kim-consistency --noise bailey --runs 30
  --particles {100, 500} --agents fastslam2 ufastslam-kim ufastslam --option resample_threshold=0.5``.

Then the paper's statements are tested on the results (ratios, orderings, growth with noise, how long
the average NEES stays in the 95% interval), for Kim's form (``ufastslam-kim`` and its B and C
variants) and the unified form (``ufastslam``, plan codes ``LLUU`` and ``UULL``). The paper's
absolute numbers come from layouts and noise values it does not give, so only those relations are
compared. Writes ``benchmarks/results/local/kim2008.json`` (``UPDATE_RESULTS=1``: the committed
``benchmarks/results/kim2008.json``) and ``docs/kim_consistency.png`` with ``UPDATE_RESULTS=1``.

    python benchmarks/kim_studies.py --out /tmp/kim   # about 15 minutes on 2 cores
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from agents.experiment.figures import nees_band
from agents.experiment.stats import bootstrap_ci

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _results import save_result  # noqa: E402

SEED = 20_240_601
#: The paper's Table II (mean squared position error [m^2], 10 runs, 3 particles).
TABLE_II = {"A": 5.783, "D": 1.831}
FORMS = {
    "Kim's form": {"A": "fastslam2", "B": "ukf-fastslam2", "C": "upf-fastslam", "D": "ufastslam-kim"},
    "unified form": {"A": "fastslam2", "B": "LLUU", "C": "UULL", "D": "ufastslam"},
}
NAMES = {"A": "FastSLAM 2.0", "B": "UKF-aided FastSLAM 2.0", "C": "modified UPF-aided FastSLAM", "D": "UFastSLAM"}


def _run(command: list[str]) -> None:
    print("$", " ".join(command), flush=True)
    done = subprocess.run(command, cwd=ROOT)
    if done.returncode not in (0,):
        raise SystemExit(f"{command[0]} exited with {done.returncode}")


def _mse_by_plan(records: list, cell: str | None = None) -> dict[str, dict[int, float]]:
    """plan -> seed -> mean squared position error [m^2] (the paper's MSE: the time average of ||e||^2)."""
    out: dict[str, dict[int, float]] = {}
    for rec in records:
        if cell is not None and rec.group != cell:
            continue
        for e in rec.agents:
            if e["status"] == "ok":
                out.setdefault(e["agent"], {})[rec.index] = float(e["metrics"]["position_rmse"]) ** 2
    return out


def _mean_ci(values: np.ndarray) -> dict:
    lo, hi = bootstrap_ci(values, seed=SEED)
    return {"mean": float(np.mean(values)), "ci95": [lo, hi], "sd": float(np.std(values, ddof=1)), "runs": len(values)}


def _paired(a: dict[int, float], b: dict[int, float]) -> dict:
    seeds = sorted(set(a) & set(b))
    d = np.array([a[s] - b[s] for s in seeds])
    lo, hi = bootstrap_ci(d, seed=SEED)
    return {"diff_mean": float(d.mean()), "ci95": [lo, hi], "runs": len(d)}


def _verdict(diff: dict, claim_negative: bool = True) -> str:
    """'confirmed' when the paired interval lies on the claimed side of zero, 'reversed' on the other side,
    else 'not confirmed'."""
    lo, hi = diff["ci95"]
    if (hi < 0) if claim_negative else (lo > 0):
        return "confirmed"
    if (lo > 0) if claim_negative else (hi < 0):
        return "reversed"
    return "not confirmed"


def preliminary(out: Path) -> dict:
    from agents.experiment.store import load_records
    from agents.experiment.sweep import SweepSpec

    spec_file = ROOT / "benchmarks" / "sweeps" / "kim_preliminary.toml"
    _run(["slam-sweep", str(spec_file), "--out", str(out), "--no-progress"])
    spec = SweepSpec.load(spec_file)
    mse = _mse_by_plan(load_records(spec, out))
    result: dict = {"command": f"slam-sweep {spec_file.relative_to(ROOT)}", "paper_table_ii": TABLE_II, "forms": {}}
    for form, plans in FORMS.items():
        stats = {
            letter: {"plan": plan, **_mean_ci(np.array(list(mse[plan].values())))} for letter, plan in plans.items()
        }
        claims = {
            "B better than A": _paired(mse[plans["B"]], mse[plans["A"]]),
            "C better than B": _paired(mse[plans["C"]], mse[plans["B"]]),
            "D better than C": _paired(mse[plans["D"]], mse[plans["C"]]),
            "D better than A": _paired(mse[plans["D"]], mse[plans["A"]]),
        }
        for claim in claims.values():
            claim["verdict"] = _verdict(claim)
        order = sorted(plans, key=lambda k: stats[k]["mean"], reverse=True)
        result["forms"][form] = {
            "estimators": stats,
            "claims": claims,
            "ordering_worst_to_best": order,
            "ratio_D_over_A": stats["D"]["mean"] / stats["A"]["mean"],
        }
    result["paper_ratio_D_over_A"] = TABLE_II["D"] / TABLE_II["A"]
    return result


def noise_study(out: Path) -> dict:
    from agents.experiment.store import load_records
    from agents.experiment.sweep import SweepSpec

    spec_file = ROOT / "benchmarks" / "sweeps" / "kim_noise.toml"
    _run(["slam-sweep", str(spec_file), "--out", str(out), "--no-progress"])
    spec = SweepSpec.load(spec_file)
    records = load_records(spec, out)
    cells = spec.cells()
    levels = [c.noise for c in cells]
    per_level = {c.noise: _mse_by_plan(records, c.group) for c in cells}
    table = {
        level: {plan: _mean_ci(np.array(list(per_level[level][plan].values()))) for plan in spec.plans}
        for level in levels
    }
    first, last = levels[0], levels[-1]

    def growth(plan: str) -> dict[int, float]:
        return {s: per_level[last][plan][s] - per_level[first][plan][s] for s in per_level[first][plan]}

    result: dict = {"command": f"slam-sweep {spec_file.relative_to(ROOT)}", "levels": levels, "table": table,
                    "claims": {}}  # fmt: skip
    for plan in spec.plans:
        g = np.array(list(growth(plan).values()))
        result["claims"][f"{plan}: error grows with the noise"] = {
            "diff_mean": float(g.mean()), "ci95": list(bootstrap_ci(g, seed=SEED)), "runs": len(g),
            "verdict": _verdict({"ci95": list(bootstrap_ci(g, seed=SEED))}, claim_negative=False),
        }  # fmt: skip
    for ufast in ("ufastslam-kim", "ufastslam"):
        diff = _paired(growth(ufast), growth("fastslam2"))
        diff["verdict"] = _verdict(diff)
        result["claims"][f"{ufast}'s error grows more slowly than fastslam2's"] = diff
        sd = {p: float(np.mean([table[lv][p]["sd"] for lv in levels])) for p in (ufast, "fastslam2")}
        result["claims"][f"{ufast}'s run-to-run spread is smaller than fastslam2's"] = {
            "mean_sd": sd, "verdict": "holds in these runs" if sd[ufast] < sd["fastslam2"] else "does not hold",
        }  # fmt: skip
    return result


def _consistent_time(times: np.ndarray, nees: np.ndarray, high: float, hold_s: float = 2.0) -> float:
    """The time at which the average NEES first rises above ``high`` and stays there for ``hold_s``."""
    above = nees > high
    for k in np.flatnonzero(above):
        later = (times >= times[k]) & (times <= times[k] + hold_s)
        if above[later].all() and times[k] + hold_s <= times[-1]:
            return float(times[k])
    return float(times[-1])


def consistency(out: Path, figure: Path | None) -> dict:
    from agents.experiment.spec import ExperimentSpec, SimulatedLogs
    from agents.experiment.store import load_records

    agents_ = ("fastslam2", "ufastslam-kim", "ufastslam")
    result: dict = {"interval_95": None, "particles": {}}
    curves = {}
    for particles in (100, 500):
        folder = out / f"p{particles}"
        _run(["slam-compare", "--scenario", "kim-consistency", "--noise", "bailey", "--runs", "30", "--particles",
              str(particles), "--agents", *agents_, "--option", "resample_threshold=0.5", "--out", str(folder),
              "--no-progress"])  # fmt: skip
        spec = ExperimentSpec(SimulatedLogs("kim-consistency", ("bailey",), 30), agents_, particles,
                              options=(("resample_threshold", 0.5),))  # fmt: skip
        records = load_records(spec, folder)
        low, high = nees_band(3, len(records))
        result["interval_95"] = [low, high]
        per = {}
        for i, name in enumerate(agents_):
            series = [r.array(i, "nees") for r in records]
            length = min(len(s) for s in series)
            mean = np.mean(np.vstack([s[:length] for s in series]), axis=0)
            times = records[0].array(i, "nees_times")[:length]
            curves[(particles, name)] = (times, mean)
            per[name] = {
                "fraction_of_scans_inside": float(np.mean((mean >= low) & (mean <= high))),
                "consistent_until_s": _consistent_time(times, mean, high),
                "duration_s": float(times[-1]),
            }
        result["particles"][particles] = per
    u100 = result["particles"][100]
    f500 = result["particles"][500]["fastslam2"]
    result["claims"] = {
        f"{u} with 100 particles stays consistent longer than fastslam2 with 500": {
            "ufastslam_s": u100[u]["consistent_until_s"], "fastslam2_500_s": f500["consistent_until_s"],
            "verdict": "confirmed" if u100[u]["consistent_until_s"] > f500["consistent_until_s"] else
            ("reversed" if u100[u]["consistent_until_s"] < f500["consistent_until_s"] else "not confirmed"),
        }
        for u in ("ufastslam-kim", "ufastslam")
    }  # fmt: skip
    if figure is not None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.0, 6.4))
        axes = fig.subplots(2, 1, sharex=True)
        low, high = result["interval_95"]
        for ax, particles in zip(axes, (100, 500), strict=True):
            for name in agents_:
                ax.plot(*curves[(particles, name)], lw=1, label=name)
            ax.axhspan(low, high, color="k", alpha=0.12, label=f"95% interval of a 30-run mean ({low:.2f}-{high:.2f})")
            ax.set_yscale("log")
            ax.set_ylabel("average pose NEES (30 runs)")
            ax.set_title(f"Kim et al. 2008 Fig. 7 setup, {particles} particles", fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7)
        axes[-1].set_xlabel("time [s]")
        fig.tight_layout()
        fig.savefig(figure, dpi=110)
    return result


def _ci(v: dict, digits: int = 2) -> str:
    return f"{v['mean']:.{digits}f} ({v['ci95'][0]:.{digits}f}-{v['ci95'][1]:.{digits}f})"


def markdown(summary: dict) -> str:
    """The README's tables: the paper's figure beside ours, orderings, paired differences and verdicts."""
    pre, noise, cons = summary["preliminary"], summary["noise"], summary["consistency"]
    lines = ["Preliminary experiment (Fig. 3, Table II): mean squared position error [m^2], 10 runs, 3 particles.", "",
             "| | estimator | paper (Table II) | Kim's form: plan, MSE (95% CI) | unified form: plan, MSE (95% CI) |",
             "|---|---|---:|---|---|"]  # fmt: skip
    kim, uni = pre["forms"]["Kim's form"], pre["forms"]["unified form"]
    for letter in "ABCD":
        paper = TABLE_II.get(letter)
        lines.append(
            f"| {letter} | {NAMES[letter]} | {'' if paper is None else f'{paper:.3f}'} "
            f"| `{kim['estimators'][letter]['plan']}` {_ci(kim['estimators'][letter])} "
            f"| `{uni['estimators'][letter]['plan']}` {_ci(uni['estimators'][letter])} |"
        )
    lines += ["", "| paper's claim | paper | Kim's form: paired diff [m^2] (95% CI), verdict | unified form |",
              "|---|---|---|---|"]  # fmt: skip
    for claim in kim["claims"]:
        a, b = kim["claims"][claim], uni["claims"][claim]
        paper = "D/A = 0.317" if claim == "D better than A" else "yes (Fig. 3)"
        lines.append(
            f"| {claim} | {paper} | {a['diff_mean']:+.2f} ({a['ci95'][0]:+.2f} to {a['ci95'][1]:+.2f}), "
            f"**{a['verdict']}** | {b['diff_mean']:+.2f} ({b['ci95'][0]:+.2f} to {b['ci95'][1]:+.2f}), "
            f"**{b['verdict']}** |"
        )
    lines += ["", f"Ordering, worst to best: paper A B C D; Kim's form {' '.join(kim['ordering_worst_to_best'])}; "
              f"unified form {' '.join(uni['ordering_worst_to_best'])}. D/A: paper {pre['paper_ratio_D_over_A']:.3f}, "
              f"Kim's form {kim['ratio_D_over_A']:.3f}, unified form {uni['ratio_D_over_A']:.3f}.", ""]  # fmt: skip
    plans = list(next(iter(noise["table"].values())))
    lines += ["Noise study (Fig. 4): MSE [m^2], 5 runs, 10 particles.", "",
              "| sigma_r, sigma_b | " + " | ".join(f"`{p}`" for p in plans) + " |",
              "|---|" + "---|" * len(plans)]  # fmt: skip
    for level, row in noise["table"].items():
        fields = dict(part.split("=") for part in level.split(","))
        label = f"{float(fields['sigma_r']):.1f} m, {np.degrees(float(fields['sigma_b'])):.0f} deg"
        lines.append(f"| {label} | " + " | ".join(_ci(row[p], 3) for p in plans) + " |")
    lines += ["", "| paper's claim (Fig. 4) | paper | ours |", "|---|---|---|"]
    for claim, v in noise["claims"].items():
        detail = (
            f"{v['diff_mean']:+.3f} ({v['ci95'][0]:+.3f} to {v['ci95'][1]:+.3f}), " if "ci95" in v
            else f"mean run-to-run sd {', '.join(f'{k} {x:.3f}' for k, x in v['mean_sd'].items())}: "
        )  # fmt: skip
        lines.append(f"| {claim} | yes | {detail}**{v['verdict']}** |")
    low, high = cons["interval_95"]
    lines += ["", f"Consistency study (Fig. 7): average pose NEES of 30 runs against the 95% interval "
              f"[{low:.2f}, {high:.2f}] (the paper's [2.19, 3.93]).", "",
              "| particles | estimator | scans inside the interval | consistent until [s] (of the run) |",
              "|---:|---|---:|---:|"]  # fmt: skip
    for particles, per in cons["particles"].items():
        for name, v in per.items():
            lines.append(f"| {particles} | `{name}` | {100 * v['fraction_of_scans_inside']:.0f}% "
                         f"| {v['consistent_until_s']:.1f} ({v['duration_s']:.1f}) |")  # fmt: skip
    for claim, v in cons["claims"].items():
        lines.append(f"\n{claim}: {v['ufastslam_s']:.1f} s against {v['fastslam2_500_s']:.1f} s, **{v['verdict']}**.")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("/tmp/kim2008"), help="where the studies' stores go")
    parser.add_argument("--tables", type=Path, help="only print the README tables of a written summary JSON")
    args = parser.parse_args()
    if args.tables is not None:
        print(markdown(json.loads(args.tables.read_text())))
        return
    update = os.environ.get("UPDATE_RESULTS") == "1"
    figure = ROOT / "docs" / "kim_consistency.png" if update else args.out / "kim_consistency.png"
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {
        "preliminary": preliminary(args.out / "preliminary"),
        "noise": noise_study(args.out / "noise"),
        "consistency": consistency(args.out / "consistency", figure),
    }
    path = save_result("kim2008", summary)
    print(markdown(summary))
    print(f"wrote {path} and {figure}")


if __name__ == "__main__":
    main()
