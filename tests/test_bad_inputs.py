"""Bad inputs, table-driven: each gives a clear error that names the culprit (or exit code 2), never a traceback
from deep inside numpy, a hang or a silent change of results."""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import agents
import slam_env
from agents.experiment import compare_cli, run_cli
from agents.models import BicycleModel

MODEL = {
    "motion_model": BicycleModel(4.0),
    "control_noise_cov": np.eye(2) * 0.01,
    "measurement_noise_cov": np.eye(2) * 0.01,
    "dt": 0.025,
}


def env(**kw):
    return gym.make("slam_env/LandmarkSLAM-v0", **kw)


def step(action):
    e = env()
    e.reset(seed=0)
    return e.step(action)


def make(name="fastslam2", **kw):
    return agents.make(name, **{**MODEL, **kw})


def _reset(est):
    est.reset(np.zeros(3))
    return est


def update(ids, ranges, bearings, association="known"):
    est = make(association=association)
    est.reset(np.zeros(3))
    est.update(np.asarray(ids), np.asarray(ranges, float), np.asarray(bearings, float))


OBS = {
    "odometry": np.zeros(2),
    "ranges": np.array([5.0]),
    "bearings": np.array([0.1]),
    "landmark_ids": np.array([0]),
    "mask": np.array([True]),
}


def observe(**changes):
    est = make()
    est.reset(np.zeros(3))
    est.observe({**OBS, **changes} if changes.pop("_keep", True) else changes)


@pytest.fixture(scope="module")
def log():
    return slam_env.simulate("paper41", "low", seed=0)


def log_with(log, **changes):
    return dataclasses.replace(log, **changes)


# (id, call, exception, message); a call gets the log fixture when it takes an argument
# fmt: off
CASES: list[tuple[str, Callable, type, str]] = [
    # the env
    ("env hide_ids string", lambda: env(hide_ids="no"), TypeError, "hide_ids"),
    ("env max_episode_steps 0", lambda: env(max_episode_steps=0), ValueError, "max_episode_steps"),
    ("env max_episode_steps huge", lambda: slam_env.LandmarkSLAMEnv(max_episode_steps=10**9), ValueError,
     "max_episode_steps"),
    ("env max_episode_steps bool", lambda: slam_env.LandmarkSLAMEnv(max_episode_steps=True), TypeError,
     "max_episode_steps"),
    ("env zero speed", lambda: env(vehicle={"speed": 0.0}), ValueError, "speed"),
    ("env tiny dt", lambda: env(dt=1e-12), ValueError, "dt"),
    ("env unknown vehicle key", lambda: env(vehicle={"sped": 3.0}), ValueError, "sped"),
    ("env unknown noise", lambda: env(noise="medium"), ValueError, "medium"),
    ("env clutter beyond slots", lambda: env(sensor={"clutter_rate": 1e9}), ValueError, "clutter_rate"),
    ("env field of view", lambda: env(sensor={"field_of_view": 7.0}), ValueError, "field_of_view"),
    ("env detection probability", lambda: env(sensor={"detection_probability": 1.5}), ValueError, "detection"),
    ("env scenario unknown", lambda: env(scenario="nowhere"), ValueError, "nowhere"),
    ("env scenario missing file", lambda: env(scenario="nowhere.json"), FileNotFoundError, "nowhere.json"),
    ("env loops 0", lambda: env(loops=0), ValueError, "loops"),
    # actions
    ("action complex", lambda: step(np.array([1 + 1j, 0.0])), ValueError, "real numeric"),
    ("action bool", lambda: step(np.array([True, False])), ValueError, "real numeric"),
    ("action text", lambda: step("fast"), ValueError, "numeric"),
    ("action shape", lambda: step(np.array([1.0])), ValueError, "shape"),
    ("action nan", lambda: step(np.array([np.nan, 0.0])), ValueError, "finite"),
    ("action inf", lambda: step(np.array([1.0, np.inf])), ValueError, "finite"),
    ("action outside", lambda: step(np.array([99.0, 0.0])), ValueError, "outside the action space"),
    # configs
    ("noise negative sigma", lambda: slam_env.NoiseConfig(sigma_r=-1.0), ValueError, "sigma_r"),
    ("noise nan sigma", lambda: slam_env.NoiseConfig(sigma_b=float("nan")), ValueError, "sigma_b"),
    ("vehicle negative wheelbase", lambda: slam_env.VehicleConfig(wheelbase=-4.0), ValueError, "wheelbase"),
    ("sensor scan_every 0", lambda: slam_env.SensorConfig(scan_every=0), ValueError, "scan_every"),
    ("sensor range 0", lambda: slam_env.SensorConfig(max_range=0.0), ValueError, "max_range"),
    # scenarios
    ("scenario folder", lambda tmp_path: slam_env.load_scenario(tmp_path), ValueError, "not a file"),
    (
        "scenario nested",
        lambda tmp_path: slam_env.load_scenario(_write(tmp_path, "[" * 100_000 + "]" * 100_000)),
        ValueError,
        "nested",
    ),
    ("scenario not json", lambda tmp_path: slam_env.load_scenario(_write(tmp_path, "{oops")), ValueError, "JSON"),
    (
        "scenario unknown key",
        lambda tmp_path: slam_env.load_scenario(
            _write(
                tmp_path,
                json.dumps({"name": "x", "start_pose": [0, 0, 0], "waypoints": [[1, 0]], "landmarks": [], "colour": 1}),
            )
        ),
        ValueError,
        "colour",
    ),
    (
        "scenario huge waypoints",
        lambda tmp_path: slam_env.simulate(
            _write(
                tmp_path,
                json.dumps(
                    {
                        "name": "x",
                        "start_pose": [0, 0, 0],
                        "waypoints": [[1e308, 0], [-1e308, 0]],
                        "landmarks": [[0, 1]],
                    }
                ),
            )
        ),
        ValueError,
        "waypoints",
    ),
    # recorded episodes
    (
        "log repeated scan steps",
        lambda log: log_with(log, scan_steps=np.r_[log.scan_steps[:1], log.scan_steps[:-1]]),
        ValueError,
        "strictly increasing",
    ),
    ("log float ids", lambda log: log_with(log, scan_ids=log.scan_ids.astype(float)), ValueError, "scan_ids"),
    (
        "log nan odometry",
        lambda log: log_with(log, odometry=np.where(np.arange(log.n_steps)[:, None] == 5, np.nan, log.odometry)),
        ValueError,
        "odometry",
    ),
    ("log negative range", lambda log: log_with(log, scan_ranges=-log.scan_ranges), ValueError, "scan_ranges"),
    ("log times go back", lambda log: log_with(log, times=log.times[::-1].copy()), ValueError, "times"),
    ("log wrong shape", lambda log: log_with(log, true_poses=log.true_poses[:, :2]), ValueError, "true_poses"),
    (
        "log file not npz",
        lambda tmp_path: slam_env.EpisodeLog.load(_write(tmp_path, "text", "x.npz")),
        ValueError,
        "not an EpisodeLog",
    ),
    # building an estimator
    ("make unknown name", lambda: make("fastslam3"), ValueError, "fastslam3"),
    ("make unknown option", lambda: make(gate_nwe=3.0), ValueError, "gate_nwe"),
    ("make plan option elsewhere", lambda: make("hybrid", ut="kim2008"), ValueError, "ut"),
    ("make bad ut", lambda: make("ufastslam", ut="nope"), ValueError, "ut"),
    ("make particles 0", lambda: make(n_particles=0), ValueError, "n_particles"),
    ("make particles bool", lambda: make(n_particles=True), TypeError, "n_particles"),
    ("make particles float", lambda: make(n_particles=2.5), TypeError, "n_particles"),
    ("make resampler", lambda: make(resampler="multinomial"), ValueError, "resampler"),
    ("make threshold", lambda: make(resample_threshold=2.0), ValueError, "resample_threshold"),
    ("make exact weight fastslam1", lambda: make("fastslam1", exact_weight=True), ValueError, "exact_weight"),
    ("make exact weight ml", lambda: make(exact_weight=True, association="ml"), ValueError, "exact_weight"),
    ("make exact weight string", lambda: make(exact_weight="yes"), TypeError, "exact_weight"),
    ("make revisit drift string", lambda: make(revisit_drift="no"), TypeError, "revisit_drift"),
    ("make revisit inflation string", lambda: make(revisit_inflation="no"), TypeError, "revisit_inflation"),
    ("make confirm revisit string", lambda: make(confirm_revisit="yes"), TypeError, "confirm_revisit"),
    ("make association", lambda: make(association="nn"), ValueError, "association"),
    ("make gates order", lambda: make(gate_accept=20.0, gate_new=10.0), ValueError, "gate"),
    ("make gate nan", lambda: make(gate_accept=float("nan")), ValueError, "gate"),
    ("make Q indefinite", lambda: make(control_noise_cov=np.diag([1.0, -1.0])), ValueError, "control_noise_cov"),
    ("make Q shape", lambda: make(control_noise_cov=np.eye(3)), ValueError, "control_noise_cov"),
    ("make R singular", lambda: make(measurement_noise_cov=np.diag([1.0, 0.0])), ValueError, "measurement_noise_cov"),
    ("make R asymmetric", lambda: make(measurement_noise_cov=[[1.0, 0.5], [0.0, 1.0]]), ValueError, "symmetric"),
    ("make dt 0", lambda: make(dt=0.0), ValueError, "dt"),
    ("make max drift 0", lambda: make(max_revisit_drift=0.0), ValueError, "max_revisit_drift"),
    ("make keep_after 0", lambda: make(keep_after=0.0), ValueError, "keep_after"),
    ("make divergence fraction", lambda: make(divergence_fraction=0.0), ValueError, "divergence_fraction"),
    ("make divergence nis 0", lambda: make(divergence_nis=0.0), ValueError, "divergence_nis"),
    ("make divergence nis nan", lambda: make(divergence_nis=float("nan")), ValueError, "divergence_nis"),
    ("make miss_penalty negative", lambda: make(miss_penalty=-0.1), ValueError, "miss_penalty"),
    ("make miss_penalty nan", lambda: make(miss_penalty=float("nan")), ValueError, "miss_penalty"),
    ("make report_after negative", lambda: make(report_after=-1), ValueError, "report_after"),
    ("make detection share above 1", lambda: make(report_detection_share=1.5), ValueError, "report_detection_share"),
    ("make detection share nan", lambda: make(report_detection_share=np.nan), ValueError, "report_detection_share"),
    ("make detection share text", lambda: make(report_detection_share="0.2"), TypeError, "report_detection_share"),
    ("make nearest first text", lambda: make(nearest_first="yes"), TypeError, "nearest_first"),
    ("make mutual exclusion text", lambda: make(mutual_exclusion="no"), TypeError, "mutual_exclusion"),
    ("make no model", lambda: agents.make("hybrid"), ValueError, "motion_model"),
    ("make bad source", lambda: agents.make("hybrid", 42), TypeError, "source"),
    ("make motion model", lambda: make(motion_model="bicycle"), TypeError, "motion_model"),
    # feeding an estimator
    ("update negative range", lambda: update([0], [-1.0], [0.0]), ValueError, "ranges"),
    ("update id -2", lambda: update([-2], [1.0], [0.0]), ValueError, "landmark_ids"),
    ("update id huge", lambda: update([10**6], [1.0], [0.0]), ValueError, "landmark_ids"),
    ("update nan bearing", lambda: update([0], [1.0], [np.nan]), ValueError, "finite"),
    ("update lengths", lambda: update([0, 1], [1.0], [0.0]), ValueError, "differ"),
    ("update float ids", lambda: update([0.5], [1.0], [0.0]), ValueError, "landmark_ids must be integers"),
    ("check_scan float ids", lambda: agents.check_scan([0.5], [1.0], [0.0]), ValueError, "landmark_ids must be int"),
    ("check_scan lengths", lambda: agents.check_scan([0], [1, 2], [0, 0]), ValueError, "(1) and ranges/bearings (2)"),
    ("check_scan inf range", lambda: agents.check_scan([0], [np.inf], [0.0]), ValueError, "must be finite"),
    ("observe missing key", lambda: observe(_keep=False, odometry=np.zeros(2)), ValueError, "missing"),
    ("observe not a mapping", lambda: _reset(make()).observe([1, 2]), TypeError, "mapping"),
    ("observe odometry shape", lambda: observe(odometry=np.zeros(3)), ValueError, "odometry"),
    ("observe negative dt", lambda: observe(dt=-1.0), ValueError, "dt"),
    ("observe float ids", lambda: observe(landmark_ids=np.array([0.5])), ValueError, "landmark_ids"),
    ("observe negative range", lambda: observe(ranges=np.array([-2.0])), ValueError, "ranges"),
    ("observe before reset", lambda: make().observe(OBS), RuntimeError, "reset"),
    ("predict control length", lambda: _reset(make()).predict(np.zeros(3), 0.1), ValueError, "control must be 2"),
    ("predict nan control", lambda: _reset(make()).predict(np.array([1.0, np.nan]), 0.1), ValueError, "control"),
    ("predict negative dt", lambda: _reset(make()).predict(np.zeros(2), -0.1), ValueError, "dt must be"),
    ("make member map known ids", lambda: make(member_map=5), ValueError, "member_map"),
    ("check_control length", lambda: agents.check_control([0.0], 0.1, 2), ValueError, "control must be 2 finite"),
    ("check_control inf", lambda: agents.check_control([0.0, np.inf], 0.1, 2, "u"), ValueError, "u must be 2"),
    ("check_control nan dt", lambda: agents.check_control([0.0, 0.0], np.nan, 2), ValueError, "dt must be"),
]
# fmt: on

COMPARE_CASES = [
    ("unknown agent", ["--agents", "fastslam9"], "unknown agent"),
    ("runs 0", ["--runs", "0"], "runs"),
    ("runs huge", ["--runs", "1000000000"], "runs must be <="),
    ("loops huge", ["--loops", "1000000"], "loops <="),
    ("clutter huge", ["--clutter", "1e9"], "clutter_rate"),
    ("seed negative", ["--seed", "-1"], "seed"),
    ("noise twice", ["--noise", "low", "low"], "listed twice"),
    ("agents twice", ["--agents", "hybrid", "hybrid"], "listed twice"),
    ("jobs 0", ["--jobs", "0"], "jobs"),
    ("run timeout 0", ["--run-timeout", "0"], "run-timeout"),
    ("option without value", ["--option", "gate_new"], "KEY=VALUE"),
    ("option bool", ["--option", "exact_weight=yes"], "exact_weight"),
    ("option twice", ["--option", "gate_new=30", "--option", "gate_new=31"], "more than once"),
    ("truck on sim", ["--truck", "laser_x=1"], "--truck"),
    ("odometry scale on sim", ["--odometry-scale", "0.9", "0.9"], "--odometry-scale"),
    ("odometry curvature on sim", ["--odometry-curvature", "-0.04"], "--odometry-curvature"),
    ("utias without path", ["--dataset", "utias"], "--path"),
    ("victoria two runs", ["--dataset", "victoria", "--path", ".", "--runs", "2"], "one log"),
    ("utias robot 6", ["--dataset", "utias", "--path", ".", "--seed", "6", "--runs", "1"], "robots 1-5"),
    ("utias folder that is not one", ["--dataset", "utias", "--path", ".", "--runs", "1"], "not a UTIAS"),
    ("victoria folder that is not one", ["--dataset", "victoria", "--path", "."], "not a Victoria Park"),
]

RUN_CASES = [
    ("compare twice", ["--compare", "fastslam2", "fastslam2"], "listed twice"),
    ("particles 0", ["--particles", "0"], "particles"),
    ("unknown agent", ["--agent", "fastslam9"], "unknown agent"),
    ("missing dataset folder", ["--dataset", "utias", "--path", "/nonexistent"], "does not exist"),
    ("particles via option", ["--option", "n_particles=3"], "--particles"),
    ("log noise name", ["--dataset", "utias", "--path", ".", "--log-noise", "sigma_q=1"], "sigma_q"),
    (
        "odometry scale not positive",
        ["--dataset", "utias", "--path", ".", "--odometry-scale", "0", "1"],
        "odometry_scale",
    ),
    (
        "odometry curvature not finite",
        ["--dataset", "utias", "--path", ".", "--odometry-curvature", "nan"],
        "odometry_curvature",
    ),
    (
        "odometry curvature on victoria",
        ["--dataset", "victoria", "--path", ".", "--odometry-curvature", "-0.04"],
        "utias dataset only",
    ),
    (
        "odometry scale on victoria",
        ["--dataset", "victoria", "--path", ".", "--odometry-scale", "1", "1"],
        "utias dataset only",
    ),
]


def _write(folder: Path, text: str, name: str = "scenario.json") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path


def test_a_log_that_would_inflate_too_far_is_refused_before_loading(tmp_path, monkeypatch, log):
    path = log.save(tmp_path / "log.npz")
    assert slam_env.EpisodeLog.load(path).n_steps == log.n_steps
    monkeypatch.setattr(slam_env.log, "MAX_LOG_BYTES", 10_000)
    with pytest.raises(ValueError, match="inflate"):
        slam_env.EpisodeLog.load(path)


def test_every_switch_of_the_settings_refuses_a_string():
    switches = [f.name for f in dataclasses.fields(agents.FastSLAMSettings) if f.type in ("bool", bool)]
    assert {"exact_weight", "confirm_revisit", "record_nis"} <= set(switches) and len(switches) >= 7
    for name in switches:
        with pytest.raises(TypeError, match=f"{name} must be"):
            make(**{name: "yes"})


def test_there_are_at_least_80_cases():
    assert len(CASES) + len(COMPARE_CASES) + len(RUN_CASES) >= 80


@pytest.mark.parametrize(("call", "error", "message"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_bad_input_gives_a_clear_error(call, error, message, request, tmp_path):
    arguments = call.__code__.co_varnames[: call.__code__.co_argcount]
    given = [request.getfixturevalue("log") if a == "log" else tmp_path for a in arguments]
    with pytest.raises(error) as caught:
        call(*given)
    assert message in str(caught.value)


@pytest.mark.parametrize(("args", "message"), [c[1:] for c in COMPARE_CASES], ids=[c[0] for c in COMPARE_CASES])
def test_slam_compare_refuses_with_exit_2(args, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        compare_cli.main([*args, "--out", str(tmp_path / "never"), "--no-progress"])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "never").exists()  # refused before anything was written


@pytest.mark.parametrize(("args", "message"), [c[1:] for c in RUN_CASES], ids=[c[0] for c in RUN_CASES])
def test_slam_run_refuses_with_exit_2(args, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        run_cli.main([*args, "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
