"""Maximum-likelihood data association, existence counters, and unassociated measurements."""

from __future__ import annotations

import numpy as np
import pytest

import agents
import slam_env
from agents.fastslam.drift import RevisitDrift
from agents.models import BicycleModel, RangeBearingModel

LANDMARKS = np.array([[10.0, 6.0], [14.0, -7.0], [22.0, 3.0], [30.0, -5.0], [35.0, 8.0]])
SIGMA_R, SIGMA_B = 0.1, np.radians(1.0)


def make_ml(**kw):
    options = {
        "motion_model": BicycleModel(4.0),
        "control_noise_cov": np.diag([0.1**2, np.radians(1) ** 2]),
        "measurement_noise_cov": np.diag([SIGMA_R**2, SIGMA_B**2]),
        "dt": 0.025,
        "association": "ml",
        "sensor_range": 30.0,
        "field_of_view": np.pi,
    }
    options.update(kw)
    return agents.make(options.pop("name", "hybrid"), n_particles=options.pop("n", 50), seed=0, **options)


def drive(est, scans, rng, extra=None, omit=None):
    """Drive straight along +x; every 8 steps a scan of the visible landmarks (ids -1)."""
    model = RangeBearingModel()
    pose = np.zeros(3)
    est.reset(pose)
    for s in range(scans):
        for _ in range(8):
            pose = BicycleModel(4.0).step(pose, np.array([3.0, 0.0]), 0.025)
            est.predict(np.array([3.0, 0.0]) + rng.normal(size=2) * [0.1, np.radians(1)], 0.025)
        z = model.predict(np.broadcast_to(pose, (len(LANDMARKS), 3)), LANDMARKS)
        visible = (z[:, 0] < 30) & (np.abs(z[:, 1]) < np.pi / 2)
        if omit is not None and s in omit:
            visible[omit[s]] = False
        z = z[visible] + rng.normal(size=(visible.sum(), 2)) * [SIGMA_R, SIGMA_B]
        if extra is not None and s in extra:
            z = np.vstack([z, extra[s]])
        est.update(np.full(len(z), -1), z[:, 0], z[:, 1])
    return pose


def test_ml_association_maps_each_landmark_once(rng):
    est = make_ml()
    pose = drive(est, 40, rng)
    e = est.estimate()
    assert len(e.landmark_ids) == len(LANDMARKS)
    d = np.linalg.norm(e.landmark_means[:, None] - LANDMARKS[None], axis=-1)
    assert np.all(d.min(axis=1) < 0.5)  # every mapped landmark is a real one, within 0.5 m
    assert np.linalg.norm(e.pose_mean[:2] - pose[:2]) < 0.5


def test_a_false_detection_is_created_then_removed():
    clutter = {5: np.array([[8.0, 0.3]])}  # one false detection, 8 m ahead, in scan 5 only
    counts = []
    for scans in (5, 6, 7):  # identical histories (same seeds), cut after each scan
        est = make_ml(report_after=0)  # every landmark the particle holds, the unconfirmed one included
        drive(est, scans, np.random.default_rng(7), extra=clutter)
        counts.append(len(est.estimate().landmark_ids))
    before, created, next_scan = counts
    assert created == before + 1
    assert next_scan == before  # not confirmed by the next scan: removed


def test_a_confirmed_landmark_survives_a_missed_detection():
    est = make_ml(report_after=0)  # every landmark held (the farthest one is seen in too few scans to report)
    # landmark 0 (10 m ahead, 6 m left) is confirmed in scans 0-9, then missed in scan 10
    drive(est, 11, np.random.default_rng(7), omit={10: [0]})
    assert len(est.estimate().landmark_ids) == len(LANDMARKS)
    est = make_ml(report_after=0)
    drive(est, 12, np.random.default_rng(7), omit={10: [0], 11: [0]})
    # missed twice in view after many confirmations: still there (the counter is high)
    assert len(est.estimate().landmark_ids) == len(LANDMARKS)


def test_each_landmark_is_matched_at_most_once_per_scan():
    est = make_ml(n=10)
    est.reset(np.zeros(3))
    est.update(np.array([-1]), np.array([10.0]), np.array([0.2]))
    # the same landmark measured twice in one scan: the second cannot update it again
    est.update(np.array([-1, -1]), np.array([10.0, 10.01]), np.array([0.2, 0.2]))
    counts = est.particles.exists.sum(axis=1)
    assert np.all(counts == 2)  # the second measurement is beyond the new-landmark gate of nothing: a new one


def _planted(est, means, covs, existence):
    """Reset ``est`` at the origin with the same landmarks planted in every particle."""
    est.reset(np.zeros(3))
    ps = est.particles
    k = len(means)
    ps.landmark_means[:, :k] = means
    ps.landmark_covs[:, :k] = covs
    ps.exists[:, :k] = True
    ps.existence[:, :k] = existence
    return ps


def test_ml_picks_the_most_likely_landmark_not_the_nearest_in_mahalanobis_distance():
    est = make_ml(n=5)
    # an established landmark with a tight covariance, and a fresh one 0.3 m behind it with a wide one
    ps = _planted(est, [[10.0, 0.0], [10.3, 0.0]], [np.eye(2) * 0.01, np.eye(2) * 1.0], [20, 2])
    # 0.1 m beyond the tight one: d2 0.5 to it, 0.04 to the wide one, but the tight one is likelier
    est.update(np.array([-1]), np.array([10.1]), np.array([0.0]))
    assert np.all(ps.landmark_covs[:, 0, 0, 0] < 0.01)  # the tight one was updated
    assert np.allclose(ps.landmark_covs[:, 1], np.eye(2))  # the wide one was not
    assert np.all(ps.exists.sum(axis=1) == 2)


def test_a_discarded_measurement_does_not_remove_a_tentative_landmark():
    est = make_ml(n=5)
    est.reset(np.zeros(3))
    est.update(np.array([-1]), np.array([10.0]), np.array([0.0]))  # tentative landmark
    s = est.particles.landmark_covs[0, 0, 0, 0] + SIGMA_R**2  # range variance of the innovation
    offset = np.sqrt(13.0 * s)  # d2 = 13: between the gates (9.21, 18.4)
    est.update(np.array([-1]), np.array([10.0 + offset]), np.array([0.0]))
    ps = est.particles
    assert np.all(ps.exists.sum(axis=1) == 1)  # neither removed nor duplicated
    assert np.all(ps.existence[:, 0] == 1)  # neither credited nor charged


def test_sampled_association_splits_the_particles_over_equally_likely_landmarks():
    # two landmarks 0.15 m either side of the measured point: ML gives every particle the same one;
    # sampling gives each particle one with probability 1/2 (a new one: about 1e-4)
    chosen = {}
    for sample in (False, True):
        est = make_ml(name="fastslam1", n=400, sample_association=sample)
        ps = _planted(est, [[10.0, 0.15], [10.0, -0.15]], [np.eye(2) * 0.01] * 2, [20, 20])
        est.update(np.array([-1]), np.array([10.0]), np.array([0.0]))
        updated = ps.landmark_covs[:, :2, 0, 0] < 0.01  # the landmark each particle updated
        assert np.all(updated.sum(axis=1) == 1) and np.all(ps.exists.sum(axis=1) == 2)
        chosen[sample] = int(updated[:, 0].sum())
        if sample:  # every particle is weighted by the sum of the hypotheses' likelihoods: all equal
            np.testing.assert_allclose(ps.log_weights, 0.0, atol=1e-9)
    assert chosen[False] in (0, 400)
    assert 150 < chosen[True] < 250  # Binomial(400, 1/2): 5 standard deviations


def test_sampled_association_draws_a_new_landmark_near_the_new_landmark_gate():
    # one landmark at d2 = 17 from the measurement: ML discards it for every particle; sampling
    # starts a new landmark in the particles that draw "new" and discards it in the others
    started = {}
    for sample in (False, True):
        est = make_ml(name="fastslam1", n=400, sample_association=sample)
        ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
        offset = np.sqrt(17.0 * (0.01 + SIGMA_R**2))
        est.update(np.array([-1]), np.array([10.0 + offset]), np.array([0.0]))
        started[sample] = int((ps.exists.sum(axis=1) == 2).sum())
        assert np.allclose(ps.landmark_covs[:, 0], np.eye(2) * 0.01)  # never an update
        if sample:
            np.testing.assert_allclose(ps.log_weights, 0.0, atol=1e-9)
    assert started[False] == 0
    # p(new) / p(landmark) = exp(-18.4 / 2) / sqrt(det R) over exp(-17 / 2) / sqrt(det S)
    det_r = SIGMA_R**2 * SIGMA_B**2
    det_s = (0.01 + SIGMA_R**2) * (0.01 / 100.0 + SIGMA_B**2)
    p_new = 1.0 / (1.0 + np.exp((18.4 - 17.0) / 2) * np.sqrt(det_r / det_s))
    assert abs(started[True] - 400 * p_new) < 4 * np.sqrt(400 * p_new * (1 - p_new))


def test_sampled_association_needs_the_filters_generator():
    from agents.fastslam.ml import MaximumLikelihoodAssociation

    association = make_ml(sample_association=True).association
    assert isinstance(association, MaximumLikelihoodAssociation) and association.sample
    with pytest.raises(ValueError, match="generator"):
        association.reset()


def _drive_blind(drift, ps, positions, increment):
    """Record one scan's drift increment (a predicted pose covariance) at each position, seeing nothing."""
    for scan, p in enumerate(positions, start=1):
        ps.poses[:, :2] = p
        drift.record(ps, np.broadcast_to(increment, (ps.n, 3, 3)), scan)


def test_revisit_drift_is_the_linearised_dead_reckoning_drift(rng):
    est = make_ml(n=3, max_revisit_drift=np.inf)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    drift = RevisitDrift(np.inf)
    positions = rng.uniform(-5, 5, size=(12, 2))
    increment = np.diag([0.02, 0.03, 0.004])
    _drive_blind(drift, ps, positions, increment)
    ps.last_seen[:, 0] = 4  # last matched in scan 4
    now = 13  # the current scan: its own increment is the pose covariance, not drift
    ps.poses[:, :2] = [1.0, 2.0]
    found = drift.drift(ps, np.array([0]), now)[0, 0]
    expected = np.zeros((3, 3))
    for p_i in positions[4:]:  # the scans after the last match: 5..12
        d = np.array([1.0, 2.0]) - p_i
        f = np.array([[1.0, 0.0, -d[1]], [0.0, 1.0, d[0]], [0.0, 0.0, 1.0]])  # a heading error moves what follows
        expected += f @ increment @ f.T
    assert np.allclose(found, expected)
    spread = drift.spread(ps, np.array([0]), 7.0, now)[0, 0]  # the candidate window's cheap form
    assert np.isclose(spread, np.trace(expected[:2, :2]) + 49.0 * expected[2, 2])
    ps.last_seen[:, 0] = 12  # matched in the previous scan: no drift
    assert np.allclose(drift.drift(ps, np.array([0]), now), 0.0)
    ps.last_seen[:, 0] = 4
    drift.max_drift = 0.5  # capped: scaled down to a position standard deviation of 0.5 m
    capped = drift.drift(ps, np.array([0]), now)[0, 0]
    assert np.isclose(np.trace(capped[:2, :2]), 0.25)
    assert np.allclose(capped, expected * 0.25 / np.trace(expected[:2, :2]))
    assert np.isclose(drift.spread(ps, np.array([0]), 7.0, now)[0, 0], 0.25 + 49.0 * capped[2, 2])
    # a trace at or a rounding error below zero is left alone, not scaled (a ratio would flip its sign)
    assert np.array_equal(drift.cap(np.array([-1e-18, 0.0, 0.1, 1.0])), [1.0, 1.0, 1.0, 0.25])


@pytest.mark.parametrize(("revisit_drift", "landmarks"), [(False, 2), (True, 1)])
def test_revisit_drift_reassociates_a_landmark_seen_long_ago(revisit_drift, landmarks):
    est = make_ml(n=5, revisit_drift=revisit_drift)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    association = est.association  # scans pass without a measurement: the drift grows, nothing is matched
    for _ in range(99):
        association.scan += 1
        if association.drift is not None:
            association.drift.record(ps, np.broadcast_to(np.diag([0.01, 0.01, 1e-6]), (ps.n, 3, 3)), association.scan)
    ps.last_seen[:, 0] = 1
    # the pose has drifted 0.7 m since: d2 = 0.7^2 / 0.02 = 24.5 without the drift (beyond gate_new),
    # about 0.5 with the 99 scans' 0.99 m^2 of it
    est.update(np.array([-1]), np.array([10.7]), np.array([0.0]))
    assert np.all(ps.exists.sum(axis=1) == landmarks)
    if revisit_drift:
        assert np.all(ps.last_seen[:, 0] == 1)  # matched only thanks to the drift: it keeps running


def _revisit_after_99_blind_scans(**options):
    """FastSLAM 2.0 (whose linearised update has the gain D / (D + Sigma + sigma_r^2) along the range) with a
    landmark last matched in scan 1 and 98 blind scans since: D = 0.98 m^2 I."""
    est = make_ml(n=5, name="fastslam2", **options)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    association = est.association
    for _ in range(99):
        association.scan += 1
        association.drift.record(ps, np.broadcast_to(np.diag([0.01, 0.01, 1e-6]), (ps.n, 3, 3)), association.scan)
    ps.last_seen[:, 0] = 1
    return est, ps


#: where the proposal puts the pose when P + D lets it close the loop on a landmark 0.7 m farther than mapped:
#: 0.7 m back, less the landmark's own share
CLOSED_LOOP_X = -0.7 * 0.98 / (0.98 + 0.01 + SIGMA_R**2)


@pytest.mark.parametrize("revisit_inflation", [False, True])
def test_revisit_inflation_lets_the_update_close_the_loop(revisit_inflation):
    est, ps = _revisit_after_99_blind_scans(revisit_inflation=revisit_inflation, confirm_revisit=False)
    est.update(np.array([-1]), np.array([10.7]), np.array([0.0]))  # the landmark 0.7 m farther than mapped
    assert np.all(ps.exists.sum(axis=1) == 1)  # re-associated either way (the gate has the drift)
    proposal_x = est.last_proposal[0][:, 0]  # the proposal's mean, before the pose is drawn from it
    if revisit_inflation:
        np.testing.assert_allclose(proposal_x, CLOSED_LOOP_X, rtol=1e-6)
    else:  # P is zero after the reset: the update cannot move the pose
        np.testing.assert_array_equal(proposal_x, 0.0)


def test_confirm_revisit_closes_the_loop_only_on_a_second_scan_in_a_row():
    est, ps = _revisit_after_99_blind_scans()  # confirm_revisit is the default
    assert est.settings.confirm_revisit
    far = (np.array([-1]), np.array([10.7]), np.array([0.0]))
    est.update(*far)  # seen once: discarded, so the pose stays and no duplicate is started
    np.testing.assert_array_equal(est.last_proposal[0][:, 0], 0.0)
    assert np.all(ps.exists.sum(axis=1) == 1) and np.all(ps.existence[:, 0] == 20)  # neither credited nor charged
    assert np.all(ps.revisit_pending[:, 0] == 100)
    est.update(np.array([-1]), np.array([5.0]), np.array([1.0]))  # a scan without it (a new landmark elsewhere)
    est.update(*far)  # not in the previous scan: held back again
    np.testing.assert_array_equal(est.last_proposal[0][:, 0], 0.0)
    assert np.all(ps.revisit_pending[:, 0] == 102)
    before = ps.existence[:, 0].copy()  # 19: the scan without it charged a miss
    est.update(*far)  # the next scan confirms it: the update closes the loop, as without the option
    np.testing.assert_allclose(est.last_proposal[0][:, 0], CLOSED_LOOP_X, rtol=1e-6)
    np.testing.assert_array_equal(ps.existence[:, 0], before + 1)


def test_confirm_revisit_leaves_a_match_without_the_drift_alone():
    est, ps = _revisit_after_99_blind_scans()
    est.update(np.array([-1]), np.array([10.05]), np.array([0.0]))  # d2 = 0.05^2 / 0.02 = 0.125 without the drift
    assert np.all(ps.existence[:, 0] == 21) and np.all(ps.revisit_pending[:, 0] == 0)
    assert np.all(ps.last_seen[:, 0] == 100)  # a match that restarts the drift


def test_revisit_inflation_adds_a_scans_largest_drift_once():
    est = make_ml(n=3)
    est.reset(np.zeros(3))
    ps = est.particles
    scan = est.association.begin_scan(ps, np.array([-1]), np.array([[10.0, 0.0]]), ps.pose_covs.copy())
    small, large = np.diag([0.1, 0.1, 0.01]), np.diag([0.3, 0.5, 0.02])
    rows = np.array([0, 1])
    scan._inflate(rows, np.broadcast_to(small, (3, 3, 3)))
    np.testing.assert_allclose(ps.pose_covs[:2], np.broadcast_to(small, (2, 3, 3)))
    scan._inflate(np.array([1]), np.broadcast_to(large, (3, 3, 3)))  # a larger drift adds only the excess
    np.testing.assert_allclose(np.trace(ps.pose_covs[1, :2, :2]), 0.8)
    np.testing.assert_allclose(ps.pose_covs[1], small + large * (1 - 0.2 / 0.8))
    before = ps.pose_covs.copy()
    scan._inflate(rows, np.broadcast_to(small, (3, 3, 3)))  # not above what the scan added: nothing
    np.testing.assert_array_equal(ps.pose_covs, before)
    assert np.all(ps.pose_covs[2] == 0)  # a particle that re-observed nothing keeps its P


def test_ml_grows_the_landmark_arrays(rng):
    est = make_ml(landmark_capacity=2)
    drive(est, 30, rng)
    assert est.particles.capacity >= len(LANDMARKS)
    assert len(est.estimate().landmark_ids) == len(LANDMARKS)


def test_known_association_skips_unassociated_measurements():
    est = agents.make(
        "fastslam2",
        motion_model=BicycleModel(4.0),
        control_noise_cov=np.eye(2) * 0.01,
        measurement_noise_cov=np.eye(2) * 0.01,
        dt=0.025,
    )
    est.reset(np.zeros(3))
    est.update(np.array([0, -1, 1]), np.array([5.0, 7.0, 9.0]), np.array([0.1, 0.2, -0.3]))
    assert est.estimate().landmark_ids.tolist() == [0, 1]
    assert est.diagnostics()["unassociated_measurements"] == 1
    with pytest.raises(ValueError, match="-1"):
        est.update(np.array([-2]), np.array([5.0]), np.array([0.1]))


@pytest.mark.parametrize(
    ("kwargs", "culprit"),
    [
        ({"association": "nearest"}, "association"),
        ({"gate_accept": 20.0, "gate_new": 10.0}, "gate"),
        ({"max_revisit_drift": 0.0}, "max_revisit_drift"),
        ({"exact_weight": True, "name": "fastslam2"}, "exact_weight"),
        ({"sample_association": True, "association": "jcbb"}, "sample_association"),
        ({"mutual_exclusion": False, "association": "jcbb"}, "mutual_exclusion"),
    ],
)
def test_bad_association_options(kwargs, culprit):
    with pytest.raises(ValueError, match=culprit):
        make_ml(**kwargs)


# benchmarks/bench_association.py (benchmarks/results/association.json), 50 paired runs: 1.5 x the
# largest path and map errors, the tighter of now (ml: 1.57 m, 2.05 m; with clutter: 2.13 m, 2.63 m)
# and before revisit_inflation (ml: 1.94 m, 2.30 m; with clutter: 1.49 m, 1.46 m), so that the new
# default loosens no bound. These three seeds leave at most 1 spurious landmark; over the 50 runs,
# those whose map partly diverged keep up to 15 (ml) and 21 (clutter; 24 before the confirmation count).
ML_BOUNDS = {"ml": (2.4, 3.1, 3), "ml_clutter": (2.2, 2.2, 3)}


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_ml_association_converges_on_paper41_with_hidden_ids_and_clutter(seed):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from bench_association import one_seed

    row = one_seed(seed)
    for label, (path_bound, map_bound, spurious_bound) in ML_BOUNDS.items():
        r = row[label]
        assert r["position_error_mean"] < path_bound, (label, r)
        assert r["landmark_error_final"] < map_bound, (label, r)
        assert r["spurious"] <= spurious_bound, (label, r)
        assert r["landmarks"] >= 41 - 2  # nearly every landmark mapped


def test_established_landmarks_are_kept_when_unseen():
    for keep_after, survives in ((np.inf, False), (3, True)):
        est = make_ml(n=4, keep_after=keep_after)
        ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])  # in view, and seen often
        ps.existence[:, 0] = 3
        for _ in range(5):  # five scans that see only something far away: the landmark is missed
            est.update(np.array([-1]), np.array([10.0]), np.array([2.5]))
        assert bool(ps.exists[:, 0].all()) == survives


def test_the_scan_tallies_keep_counting_after_the_counter_is_frozen():
    est = make_ml(n=4, keep_after=3)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    ps.existence[:, 0] = 3  # established: misses no longer lower the counter
    for scan in range(6):  # matched in scans 0 and 3, missed in view in the other four
        bearing = 0.0 if scan % 3 == 0 else 2.5  # 2.5 rad: only something far away
        est.update(np.array([-1]), np.array([10.0]), np.array([bearing]))
    assert np.all(ps.matched_scans[:, 0] == 2) and np.all(ps.missed_scans[:, 0] == 4)
    assert np.all(ps.existence[:, 0] == 5)  # 3 + two matches, the misses not charged
    # each far measurement started a landmark of its own, which counts its first scan as matched
    assert np.all(ps.matched_scans[ps.exists & (ps.existence == 1)] == 1)
    ps.take(np.array([1, 1, 0, 0]))  # resampling copies the tallies with the landmarks
    assert ps.matched_scans.shape == ps.exists.shape and np.all(ps.missed_scans[:, 0] == 4)
    ps.ensure_capacity(ps.capacity)  # and growing the map widens them
    assert ps.missed_scans.shape == ps.exists.shape and np.all(ps.missed_scans[:, -1] == 0)


def test_report_detection_share_leaves_rarely_matched_landmarks_out_of_the_map():
    est = make_ml(n=4, report_detection_share=0.25)
    ps = _planted(est, [[10.0, 0.0], [0.0, 10.0]], [np.eye(2) * 0.01] * 2, [20, 20])
    ps.matched_scans[:, :2] = [[30, 24]]
    ps.missed_scans[:, :2] = [[90, 76]]  # matched in 25% and in 24% of their scans
    slots = est.association.map_estimate(ps, ps.weights())[0]
    assert slots.tolist() == [0]
    assert len(make_ml(n=4).association.map_estimate(ps, ps.weights())[0]) == 2  # share 0: all


def _one_landmark_two_measurements(ranges, **kw):
    """One established landmark 10 m ahead, a scan of two measurements straight ahead at ``ranges`` [m]; both
    pass the gate, and each landmark takes one measurement per scan: the x of the landmark and of the one that
    the other measurement starts."""
    est = make_ml(n=6, **kw)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    est.update(np.array([-1, -1]), np.array(ranges), np.zeros(2))
    assert np.all(ps.exists.sum(axis=1) == 2)
    return ps.landmark_means[:, :2, 0]


def test_nearest_first_lets_the_nearer_measurement_claim_the_landmark():
    near, far = 10.05, 10.4
    as_logged = _one_landmark_two_measurements([far, near])
    assert np.all(as_logged[:, 0] > 10.15) and np.allclose(as_logged[:, 1], near, atol=0.05)  # the far one claimed it
    nearest = _one_landmark_two_measurements([far, near], nearest_first=True)
    assert np.all(nearest[:, 0] < 10.1) and np.allclose(nearest[:, 1], far, atol=0.05)
    # with the option the order the scan came in no longer matters, to the last bit
    np.testing.assert_array_equal(nearest, _one_landmark_two_measurements([near, far], nearest_first=True))
    np.testing.assert_array_equal(nearest, _one_landmark_two_measurements([near, far]))


def test_without_mutual_exclusion_one_landmark_takes_both_measurements_of_a_scan():
    near, far = 10.05, 10.4
    est = make_ml(n=6, mutual_exclusion=False)
    ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    est.update(np.array([-1, -1]), np.array([far, near]), np.zeros(2))
    assert np.all(ps.exists.sum(axis=1) == 1)  # no second landmark (with exclusion the near one starts it)
    assert np.all(ps.matched_scans[:, 0] == 1)  # one scan matched it, whatever it took
    only_far = make_ml(n=6, mutual_exclusion=False)
    far_ps = _planted(only_far, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
    only_far.update(np.array([-1]), np.array([far]), np.zeros(1))
    # the near measurement's update pulled the landmark back from where the far one alone put it
    assert np.all(ps.landmark_means[:, 0, 0] < far_ps.landmark_means[:, 0, 0] - 0.01)


@pytest.mark.parametrize("association", ["ml", "jcbb"])
def test_scan_order_sorts_a_scan_by_range_only_when_asked(association):
    z = np.array([[3.0, 0.1], [1.0, -0.2], [3.0, -0.3], [2.0, 0.0]])
    for nearest_first, expected in ((False, z), (True, z[[1, 3, 0, 2]])):  # ties keep their order
        est = make_ml(n=3, association=association, nearest_first=nearest_first)
        est.reset(np.zeros(3))
        scan = est.association.begin_scan(est.particles, np.full(4, -1), z, est.particles.pose_covs.copy())
        np.testing.assert_array_equal(scan.z, expected)


def test_a_lower_miss_penalty_keeps_a_landmark_the_sensor_often_misses():
    # seen in one scan of three (a detection probability of 1/3, about MRCLAM's): with the full
    # penalty the counter falls by 1 every three scans and the landmark goes; with 0.3 it grows
    counters = {}
    for penalty in (1.0, 0.3):
        est = make_ml(n=4, miss_penalty=penalty)
        ps = _planted(est, [[10.0, 0.0]], [np.eye(2) * 0.01], [20])
        ps.existence[:, 0] = 2
        for scan in range(9):
            if scan % 3 == 0:
                est.update(np.array([-1]), np.array([10.0]), np.array([0.0]))
            else:
                est.update(np.array([-1]), np.array([10.0]), np.array([2.5]))  # only something far away
        counters[penalty] = ps.existence[:, 0].copy() if ps.exists[:, 0].all() else None
    assert counters[1.0] is None
    np.testing.assert_allclose(counters[0.3], 2 + 3 * (1 - 2 * 0.3))


def test_report_after_leaves_unconfirmed_landmarks_out_of_the_map():
    est = make_ml(n=4, report_after=2)
    ps = _planted(est, [[10.0, 0.0], [0.0, 10.0]], [np.eye(2) * 0.01] * 2, [20, 20])
    ps.existence[:, 0], ps.existence[:, 1] = 5, 1
    assert len(est.estimate().landmark_ids) == 1
    assert len(make_ml(n=4, report_after=0).association.map_estimate(ps, ps.weights())[0]) == 2  # 0: all


def test_the_default_report_is_a_confirmation_count_of_three():
    """A landmark started by a false detection and matched once more (counter 2) stays out of the map
    estimate by default; one matched twice more (3) is reported."""
    est = make_ml(n=4)
    assert est.settings.report_after == 3
    _planted(est, [[10.0, 0.0], [0.0, 10.0], [5.0, 5.0]], [np.eye(2) * 0.01] * 3, [3, 2, 1])
    means = est.estimate().landmark_means
    np.testing.assert_allclose(means, [[10.0, 0.0]], atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("guard", "sign"),
    # a share can never exceed 1: NIS alone. With the revisit drift in the pose covariance the turned sensor's
    # 50-scan NIS peaks at 141, below the limit (the failed share, 0.91, flags it): the NIS case runs without it
    [({}, "failed the gates"), ({"divergence_fraction": 1.0, "revisit_inflation": False}, "NIS")],
)
def test_a_run_made_to_diverge_is_flagged(guard, sign):
    import dataclasses
    import warnings

    log = slam_env.simulate("paper41", "low", seed=0, hide_ids=True, loops=2)
    bearings = log.scan_bearings.copy()
    bearings[log.scan_offsets[log.n_scans // 2] :] += np.radians(90.0)  # the sensor turns on the second lap
    broken = dataclasses.replace(log, scan_bearings=bearings)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        clean = agents.replay(agents.for_log("hybrid", log, n_particles=20, seed=1, association="ml"), log)
        diverged = agents.replay(
            agents.for_log("hybrid", broken, n_particles=20, seed=1, association="ml", **guard), broken
        )
    assert not clean.diagnostics["diverged"] and clean.diagnostics["gate_failure_share_max"] < 0.2
    assert clean.diagnostics["nis_window_max"] < 10
    assert diverged.diagnostics["diverged"] and diverged.diagnostics["diverged_at_scan"] > log.n_scans // 2
    messages = [str(w.message) for w in caught if "diverged" in str(w.message)]
    assert len(messages) == 1 and sign in messages[0]


def test_in_view_keeps_a_five_percent_margin_inside_the_range_and_the_field_of_view():
    from agents.fastslam.existence import ExistenceCounters

    counters = ExistenceCounters(RangeBearingModel(), sensor_range=10.0, field_of_view=2.0)
    ranges, bearings = np.array([9.4, 9.6, 5.0, 5.0]), np.array([0.0, 0.0, 0.94, -0.96])
    assert counters.in_view(ranges, bearings).tolist() == [True, False, True, False]


def test_the_map_estimate_breaks_a_weight_tie_by_the_lowest_index():
    est = make_ml(n=3)
    ps = _planted(est, [[10.0, 0.0], [0.0, 10.0]], [np.eye(2) * 0.01] * 2, [5, 5])
    ps.exists[1, 1] = False  # particle 1 holds one landmark, particles 0 and 2 two
    tied = np.array([0.1, 0.45 - 1e-15, 0.45])  # 1 and 2 tie but for rounding
    assert len(est.association.map_estimate(ps, tied)[0]) == 1  # particle 1, not 2 (argmax would give 2)
    clear = np.array([0.2, 0.3, 0.5])
    assert len(est.association.map_estimate(ps, clear)[0]) == 2


@pytest.mark.parametrize(
    ("name", "association", "backend", "sample"),
    [
        ("fastslam1", "known", "numpy", False),
        ("fastslam2", "ml", "numpy", True),
        ("hybrid", "ml", "numba", False),
        ("ufastslam", "jcbb", "numpy", False),
        ("ufastslam-kim", "ml", "numpy", False),
    ],
)
def test_range_growing_noise_is_the_constant_noise_of_the_measured_range(name, association, backend, sample):
    """Every measurement at range 6 m: a filter whose range noise grows by 0.05 m per m of range is, step for step,
    the filter with sigma_r^2 = 0.1^2 + (0.05 * 6)^2 (landmarks started, updated and weighted, poses proposed,
    associations gated and drawn, with either backend, and Kim et al.'s augmented points mapped to R(z))."""
    r0, growth = 6.0, 0.05
    grown = RangeBearingModel(range_noise_per_m=growth)
    options = {"name": name, "association": association, "backend": backend, "sample_association": sample}
    filters = [
        make_ml(measurement_model=m, measurement_noise_cov=np.diag([var, SIGMA_B**2]), **options)
        for m, var in ((grown, SIGMA_R**2), (RangeBearingModel(), SIGMA_R**2 + (growth * r0) ** 2))
    ]
    bearings = [np.array([0.3, -0.4]), np.array([0.31, -0.38]), np.array([0.33, -0.35, 0.9])]
    for est in filters:
        est.reset(np.zeros(3))
        for b in bearings:
            for _ in range(4):
                est.predict(np.array([1.0, 0.01]), 0.025)
            ids = np.arange(len(b)) if association == "known" else np.full(len(b), -1)
            est.update(ids, np.full(len(b), r0), b)
    a, b = (est.particles for est in filters)
    assert a.exists.sum() >= 6  # the third scan's new bearing made a landmark of its own
    # to rounding: Kim et al.'s UT (alpha = 0.002) amplifies it to about 1e-11
    np.testing.assert_allclose(a.poses, b.poses, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.pose_covs, b.pose_covs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.landmark_covs[a.exists], b.landmark_covs[b.exists], rtol=1e-9)
    np.testing.assert_allclose(a.log_weights, b.log_weights, rtol=0, atol=1e-9)


def test_range_growing_noise_widens_a_far_landmark_more():
    """The same scan under R(z): the landmark started from the 20 m measurement has a range variance
    (along the ray) of 0.1^2 + (0.05 * 20)^2, the one from 2 m of 0.1^2 + (0.05 * 2)^2."""
    est = make_ml(name="fastslam1", association="known", measurement_model=RangeBearingModel(range_noise_per_m=0.05))
    est.reset(np.zeros(3))
    est.update(np.array([0, 1]), np.array([2.0, 20.0]), np.array([0.0, 0.0]))  # both straight ahead (+x)
    ps = est.particles
    np.testing.assert_allclose(ps.landmark_covs[:, 0, 0, 0], SIGMA_R**2 + 0.1**2)
    np.testing.assert_allclose(ps.landmark_covs[:, 1, 0, 0], SIGMA_R**2 + 1.0**2)


def test_a_bad_range_noise_growth_is_named():
    with pytest.raises(ValueError, match="range_noise_per_m"):
        RangeBearingModel(range_noise_per_m=-0.1)
    with pytest.raises(ValueError, match="range_noise_per_m"):
        RangeBearingModel(range_noise_per_m=float("nan"))
    with pytest.raises(TypeError, match="range_noise_per_m"):
        RangeBearingModel(range_noise_per_m="0.05")
    assert RangeBearingModel(range_noise_per_m=np.float32(0.05)).range_noise_per_m == np.float32(0.05)
