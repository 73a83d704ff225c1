"""The one construction route: every public way of building an estimator gives the same settings."""

from __future__ import annotations

import math

import numpy as np
import pytest

import agents
from agents.experiment.plugins import resolve_agent
from agents.fastslam import DATASET_SETTINGS, FastSLAMSettings, settings_for
from agents.gwi import CubatureRule, Linearization, UnscentedTransform
from slam_env.datasets import load_utias, load_victoria


@pytest.fixture
def logs(paper41_log, utias_excerpt, victoria_excerpt):
    return {
        "sim": paper41_log,
        "utias": load_utias(utias_excerpt, 1),
        "victoria": load_victoria(victoria_excerpt),
    }


@pytest.mark.parametrize("which", ["sim", "utias", "victoria"])
@pytest.mark.parametrize("name", sorted(agents.PRESETS))
def test_every_route_gives_the_same_settings(logs, which, name):
    log = logs[which]
    association = "known" if which == "sim" else "ml"
    routes = {
        "for_log": agents.for_log(name, log, n_particles=7, seed=1, association=association),
        "make(source=log)": agents.make(name, log, n_particles=7, seed=1, association=association),
        "experiment": resolve_agent(name)(log, 7, 1, association),
        "build": agents.build(name, settings_for(log, n_particles=7, association=association), seed=1),
    }
    settings = {route: est.settings for route, est in routes.items()}
    reference = settings["for_log"]
    assert all(s == reference for s in settings.values()), settings
    assert reference.motion_model == agents.models.motion_model_for(log.metadata, log.config.wheelbase)
    assert reference.landmark_capacity == max(len(log.true_landmarks), 1)
    # the dataset's recommendations reach every route (the old slam-compare --dataset victoria missed them)
    recommended = DATASET_SETTINGS.get(log.metadata.get("source", ""), {})
    expected = {**recommended.get("any", {}), **recommended.get(association, {})}
    assert reference.gate_new == expected.get("gate_new", 18.4)
    assert (which == "victoria") == (reference.gate_new == 40.0)
    assert reference.sample_association == (which == "utias")
    # revisit_inflation: on by default, off for both real logs under ML association (JCBB and known ignore it)
    assert reference.revisit_inflation == expected.get("revisit_inflation", True)
    # the confirmation count: 3 by default and on Victoria Park, 0 for UTIAS under ML association
    assert reference.report_after == (0 if which == "utias" else 3)


def test_dataset_recommendations_depend_on_the_association(logs):
    utias, victoria = logs["utias"], logs["victoria"]
    ml = agents.for_log("fastslam2", utias, n_particles=7, seed=1, association="ml")
    assert ml.association.sample
    # UTIAS's are for ML association: not for JCBB (which refuses sampling) nor known ids
    for association in ("jcbb", "known"):
        chosen = settings_for(utias, association=association)
        assert not chosen.sample_association and chosen.keep_after == FastSLAMSettings.keep_after
    assert settings_for(utias, association="ml").keep_after == 20
    assert settings_for(utias, association="ml").report_detection_share == 0.25
    assert settings_for(utias, association="jcbb").report_detection_share == 0.0
    assert settings_for(utias, association="ml", keep_after=math.inf).keep_after == math.inf  # the caller wins
    with pytest.raises(ValueError, match="sample_association"):
        settings_for(utias, association="jcbb", sample_association=True)
    # Victoria Park's gate is for every association; the caller's value still wins
    assert all(settings_for(victoria, association=a).gate_new == 40.0 for a in ("ml", "jcbb", "known"))
    assert settings_for(victoria, association="ml", gate_new=25.0).gate_new == 25.0
    assert not settings_for(logs["sim"], association="ml").sample_association
    assert settings_for(logs["sim"], association="ml").revisit_inflation
    assert settings_for(logs["sim"], association="ml").confirm_revisit  # a revisit must come twice
    assert not settings_for(logs["sim"], association="ml", confirm_revisit=False).confirm_revisit
    assert not settings_for(utias, association="ml").revisit_inflation
    assert not settings_for(victoria, association="ml").revisit_inflation
    assert settings_for(victoria, association="ml", revisit_inflation=True).revisit_inflation
    # the dataset's noise model reaches the measurement model: R grows with the range on UTIAS only
    assert settings_for(utias).measurement_model.range_noise_per_m == utias.config.noise.sigma_r_per_m > 0
    assert settings_for(victoria).measurement_model.range_noise_per_m == 0.0


def test_utias_ml_drops_the_exclusion_and_reports_a_member_map(logs):
    utias = logs["utias"]
    chosen = settings_for(utias, association="ml")
    assert not chosen.mutual_exclusion and chosen.member_map == 20
    for association in ("jcbb", "known"):  # JCBB keeps its joint test's exclusion; known ids need neither
        other = settings_for(utias, association=association)
        assert other.mutual_exclusion and other.member_map == 0
    est = agents.for_log("hybrid", utias, n_particles=5, seed=1, association="ml")
    assert est.member_map is not None and est.member_map.filter.settings.mutual_exclusion
    assert est.member_map.filter.settings.n_particles == 20
    # the caller wins: the particles' own map again
    assert agents.for_log("hybrid", utias, n_particles=5, seed=1, association="ml", member_map=0).member_map is None


def test_the_defaults_digest_follows_every_default_and_recommendation(monkeypatch):
    import dataclasses

    import agents.fastslam.settings as settings_module

    before = settings_module.defaults_digest()
    assert before == settings_module.defaults_digest() and len(before) == 16
    field = next(f for f in dataclasses.fields(FastSLAMSettings) if f.name == "member_map")
    monkeypatch.setattr(field, "default", 3)  # a default changed
    assert settings_module.defaults_digest() != before
    monkeypatch.undo()
    changed = {**DATASET_SETTINGS, "victoria_park": {"any": {"gate_new": 30.0}}}  # a recommendation changed
    monkeypatch.setattr(settings_module, "DATASET_SETTINGS", changed)
    assert settings_module.defaults_digest() != before
    monkeypatch.undo()
    assert settings_module.defaults_digest() == before


def test_env_and_config_routes_agree(paper41_log):
    import gymnasium as gym

    env = gym.make("slam_env/LandmarkSLAM-v0", scenario="paper41", noise="low")
    from_env = agents.make("hybrid", env=env, seed=0).settings
    from_config = agents.make("hybrid", env.unwrapped.config, n_landmarks=41, seed=0).settings
    from_log = agents.for_log("hybrid", paper41_log, seed=0).settings
    assert from_env == from_config == from_log
    env.close()


def test_overrides_are_validated_against_the_settings_fields(paper41_log):
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['gate_nwe'\].*gate_new"):
        agents.for_log("hybrid", paper41_log, gate_nwe=30.0)
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['speed'\]"):
        settings_for(paper41_log, speed=1.0)
    with pytest.raises(TypeError, match="revisit_drift must be True or False"):
        agents.for_log("hybrid", paper41_log, association="ml", revisit_drift="no")
    with pytest.raises(ValueError, match="ut must be"):
        agents.for_log("ufastslam", paper41_log, ut="nonsense")
    with pytest.raises(ValueError, match="unknown option"):
        agents.for_log("hybrid", paper41_log, ut="kim2008")  # ut is ufastslam's plan option only
    assert agents.for_log("hybrid", paper41_log, gate_new=30.0).settings.gate_new == 30.0


def test_settings_are_frozen_and_comparable(paper41_log):
    a = settings_for(paper41_log)
    with pytest.raises(AttributeError):
        a.dt = 0.1  # type: ignore[misc]
    assert a == settings_for(paper41_log) and a != a.replace(gate_new=30.0)
    assert isinstance(a.control_noise_cov, tuple) and hash(a) == hash(settings_for(paper41_log))
    assert FastSLAMSettings.field_names()[0] == "motion_model"


def test_a_custom_plan_goes_through_the_same_route(paper41_log):
    plan = agents.Plan(CubatureRule(), Linearization(), UnscentedTransform(), Linearization())
    est = agents.for_log(plan, paper41_log, n_particles=20, seed=3)
    assert est.plan is plan and est.settings == agents.for_log("hybrid", paper41_log, n_particles=20).settings
    assert est.plan.describe()["proposal_update"] == "linearization"
    result = agents.replay(est, paper41_log)
    assert np.isfinite(result.position_error_mean) and result.position_error_mean < 5.0
    # the same plan as a preset's gives the preset's numbers, seed for seed
    hybrid_plan = agents.PRESETS["hybrid"]()
    a = agents.replay(agents.for_log(hybrid_plan, paper41_log, n_particles=20, seed=3), paper41_log)
    b = agents.replay(agents.for_log("hybrid", paper41_log, n_particles=20, seed=3), paper41_log)
    assert np.array_equal(a.path, b.path)
    with pytest.raises(ValueError, match="plan options"):
        agents.build(plan, settings_for(paper41_log), ut="kim2008")


def test_a_new_estimator_is_an_estimator_before_reset(paper41_log):
    for est in (agents.for_log("fastslam2", paper41_log), resolve_agent("deadreckoning")(paper41_log, 1, 0)):
        assert isinstance(est, agents.Estimator)
        assert est.path.shape == (0, 3) and est.association_mode == "known"
    assert agents.for_log("hybrid", paper41_log, association="ml").association_mode == "ml"
