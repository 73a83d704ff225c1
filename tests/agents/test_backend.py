"""The numba backend against the numpy reference: each slot's kernel, the fallbacks, and whole runs in lockstep."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import agents
import slam_env
from agents.fastslam import backend as backend_module
from agents.fastslam.backend import CompiledSteps
from agents.fastslam.landmarks import initialise_landmarks, update_landmarks
from agents.fastslam.particles import ParticleSet
from agents.fastslam.plan import Plan, SlotTransforms
from agents.fastslam.proposal import GWIProposal, MotionSampling
from agents.gwi import CubatureRule, Linearization, UnscentedTransform
from agents.models import BicycleModel, RangeBearingModel, TruckModel, UnicycleModel
from agents.replay import record

pytest.importorskip("numba")


class ShiftedCubature(CubatureRule):
    """A point rule whose weighted offsets do not cancel (exercises the kernels' non-symmetric branch)."""

    name = "shifted cubature"
    symmetric = False

    def unit_points(self, n: int) -> np.ndarray:
        return super().unit_points(n) + 0.1


RULES = {
    "linearization": Linearization(),
    "unscented": UnscentedTransform(),
    "cubature": CubatureRule(),
    "shifted": ShiftedCubature(),
}
MODELS = {"bicycle": BicycleModel(2.5), "unicycle": UnicycleModel(), "truck": TruckModel(laser_x=3.78)}
Q = np.diag([0.3**2, np.deg2rad(3.0) ** 2])
R = np.diag([0.1**2, np.deg2rad(1.0) ** 2])


def random_particles(rng: np.random.Generator, n: int = 20, pose_cov: str = "full") -> ParticleSet:
    """Particles near the origin with landmarks 2-6 m ahead; ``pose_cov``: full, zero or rank2."""
    ps = ParticleSet.start(n, np.zeros(3), 4)
    ps.poses = rng.normal(0.0, [0.5, 0.5, 0.3], size=(n, 3))
    a = rng.normal(size=(n, 3, 3 if pose_cov == "full" else 2)) * 0.1
    ps.pose_covs = np.zeros((n, 3, 3)) if pose_cov == "zero" else a @ np.swapaxes(a, -1, -2)
    ps.landmark_means = rng.uniform(2.0, 6.0, size=(n, 4, 2))
    b = rng.normal(size=(n, 4, 2, 2)) * 0.2
    ps.landmark_covs = b @ np.swapaxes(b, -1, -2) + 1e-3 * np.eye(2)
    ps.exists[:] = True
    return ps


def pair(plan: Plan, model) -> tuple[GWIProposal, GWIProposal]:
    """The same pose step without and with the compiled kernels."""
    made = [
        GWIProposal(SlotTransforms(plan), model, RangeBearingModel(), Q, R, 0.025, compiled=compiled)
        for compiled in (None, CompiledSteps(plan, model, RangeBearingModel()))
    ]
    return made[0], made[1]


@pytest.mark.parametrize("model_name", sorted(MODELS))
@pytest.mark.parametrize("rule_name", sorted(RULES))
@pytest.mark.parametrize("pose_cov", ["full", "zero", "rank2"])
def test_prediction_kernel_equals_numpy(model_name, rule_name, pose_cov):
    rule = RULES[rule_name]
    numpy_step, numba_step = pair(Plan(rule, rule, rule, rule), MODELS[model_name])
    ps = random_particles(np.random.default_rng(1), pose_cov=pose_cov)
    other = copy.deepcopy(ps)
    control = np.array([2.0, 0.2])
    numpy_step.predict(ps, control, 0.05, np.random.default_rng(0))
    numba_step.predict(other, control, 0.05, np.random.default_rng(0))
    np.testing.assert_allclose(other.poses, ps.poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(other.pose_covs, ps.pose_covs, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rule_name", sorted(RULES))
@pytest.mark.parametrize("pose_cov", ["full", "rank2"])
def test_proposal_update_kernel_equals_numpy(rule_name, pose_cov):
    rule = RULES[rule_name]
    numpy_step, numba_step = pair(Plan(rule, rule, rule, rule), BicycleModel(2.5))
    ps = random_particles(np.random.default_rng(2), pose_cov=pose_cov)
    other = copy.deepcopy(ps)
    rows, slots, z = np.arange(0, 20, 2), np.full(10, 1), np.array([4.0, 0.7])
    expected = numpy_step.update(ps, rows, slots, z)
    got = numba_step.update(other, rows, slots, z)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_allclose(other.poses, ps.poses, rtol=0, atol=1e-12)
    np.testing.assert_allclose(other.pose_covs, ps.pose_covs, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rule_name", sorted(RULES))
def test_landmark_kernels_equal_numpy(rule_name):
    rule = RULES[rule_name]
    plan = Plan(rule, rule, rule, rule)
    compiled = CompiledSteps(plan, BicycleModel(2.5), RangeBearingModel())
    ps = random_particles(np.random.default_rng(3))
    other = copy.deepcopy(ps)
    rows, slots, z = np.arange(20), np.array([0, 1, 2, 3] * 5), np.array([3.5, -0.4])
    args = (SlotTransforms(plan), RangeBearingModel(), R, rows, slots, z)
    expected = update_landmarks(ps, *args)
    got = update_landmarks(other, *args, compiled)
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    np.testing.assert_allclose(other.landmark_means, ps.landmark_means, rtol=0, atol=1e-12)
    np.testing.assert_allclose(other.landmark_covs, ps.landmark_covs, rtol=0, atol=1e-12)
    initialise_landmarks(ps, *args)
    initialise_landmarks(other, *args, compiled)
    np.testing.assert_allclose(other.landmark_means, ps.landmark_means, rtol=0, atol=1e-12)
    np.testing.assert_allclose(other.landmark_covs, ps.landmark_covs, rtol=0, atol=1e-12)


@pytest.fixture
def two_threads():
    """The kernels of this thread on two threads (when numba's TBB layer is installed), one after the test."""
    if backend_module.set_kernel_threads(2) < 2 or backend_module.kernel_threads() < 2:
        pytest.skip("needs numba's TBB threading layer and two threads")
    yield
    backend_module.set_kernel_threads(1)


def test_the_tbb_layer_loads_where_the_numba_extra_installed_it():
    from importlib.metadata import PackageNotFoundError, distribution

    from agents.fastslam import kernels

    try:
        distribution("tbb")
    except PackageNotFoundError:
        pytest.skip("tbb is not installed")
    assert kernels.PARALLEL_AVAILABLE  # found in <prefix>/lib, where the loader does not look in a venv


@pytest.mark.parametrize("rule_name", sorted(RULES))
@pytest.mark.parametrize("pose_cov", ["full", "zero", "rank2"])
def test_parallel_kernels_give_the_numpy_numbers_with_the_serial_kernels_bits(rule_name, pose_cov, two_threads,
                                                                              monkeypatch):  # fmt: skip
    """From PARALLEL_MIN_PARTICLES on, the three heavy kernels split the particles over threads: the same bits as
    one thread (each particle's arithmetic is the same), the numpy reference's numbers, and the batch rule of the
    square root over all particles (a rank-2 pose covariance anywhere sends every particle to the eigenbasis)."""
    from agents.fastslam import kernels

    calls: list[str] = []
    for name in ("predict_moments_parallel", "proposal_update_parallel", "landmark_update_parallel"):
        original = getattr(kernels, name)
        monkeypatch.setattr(kernels, name, lambda *a, _f=original, _n=name: calls.append(_n) or _f(*a))
    rule = RULES[rule_name]
    plan = Plan(rule, rule, rule, rule)
    n = backend_module.PARALLEL_MIN_PARTICLES + 44
    ps = random_particles(np.random.default_rng(4), n=n, pose_cov=pose_cov)
    if pose_cov == "rank2":
        ps.pose_covs[: n // 2] += 1e-3 * np.eye(3)  # half of them have a Cholesky factor, half do not
    rows, slots, z = np.arange(n), np.arange(n) % 4, np.array([3.5, -0.4])
    runs = []
    for threads in (1, 2, 2):
        backend_module.set_kernel_threads(threads)
        numpy_run = threads == 2 and len(runs) == 2
        compiled = None if numpy_run else CompiledSteps(plan, BicycleModel(2.5), RangeBearingModel())
        step = GWIProposal(SlotTransforms(plan), BicycleModel(2.5), RangeBearingModel(), Q, R, 0.025, compiled=compiled)
        mine = copy.deepcopy(ps)
        step.predict(mine, np.array([2.0, 0.2]), 0.05, np.random.default_rng(0))
        log_terms = step.update(mine, rows, slots, z)
        args = (SlotTransforms(plan), RangeBearingModel(), R, rows, slots, z)
        lm = update_landmarks(mine, *args, None if numpy_run else step.compiled)
        runs.append((mine.poses, mine.pose_covs, log_terms, lm, mine.landmark_means, mine.landmark_covs))
    one, two, reference = runs
    for a, b, c in zip(one, two, reference, strict=True):
        np.testing.assert_array_equal(b, a)
        np.testing.assert_allclose(b, c, rtol=1e-9, atol=1e-9)  # the lockstep tolerance
    assert set(calls) == {"predict_moments_parallel", "proposal_update_parallel", "landmark_update_parallel"}


def test_below_the_threshold_or_on_one_thread_the_kernels_run_serially(two_threads):
    compiled = CompiledSteps(Plan(*[CubatureRule()] * 4), BicycleModel(2.5), RangeBearingModel())
    few, many = np.zeros((backend_module.PARALLEL_MIN_PARTICLES - 1, 3)), np.zeros((1000, 3))
    assert compiled._threads(few) == 1 and compiled._threads(many) == 2
    backend_module.set_kernel_threads(1)
    assert compiled._threads(many) == 1


def _blas_threads(threadpoolctl) -> list[int]:
    return [pool["num_threads"] for pool in threadpoolctl.threadpool_info() if pool["user_api"] == "blas"]


def test_the_kernels_first_parallel_call_puts_blas_on_one_thread(two_threads):
    """OpenBLAS's threads keep spinning after a call and took the cores from the kernels' threads (at 10,000
    particles); the kernels' first parallel call limits BLAS to one thread, a serial one does not."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from agents.fastslam import kernel_threads

    compiled = CompiledSteps(Plan(*[CubatureRule()] * 4), BicycleModel(2.5), RangeBearingModel())
    kernel_threads.blas_on_one_thread.cache_clear()
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):  # restores the process's limit after
        if not _blas_threads(threadpoolctl) or min(_blas_threads(threadpoolctl)) < 2:
            pytest.skip("needs a BLAS that threadpoolctl can set to two threads")
        compiled._threads(np.zeros((backend_module.PARALLEL_MIN_PARTICLES - 1, 3)))  # serial: BLAS untouched
        assert min(_blas_threads(threadpoolctl)) == 2
        compiled._threads(np.zeros((1000, 3)))
        assert _blas_threads(threadpoolctl) == [1] * len(_blas_threads(threadpoolctl))
    kernel_threads.blas_on_one_thread.cache_clear()  # the context restored BLAS's limit: set it again for what follows
    kernel_threads.blas_on_one_thread()


def test_without_threadpoolctl_blas_keeps_its_threads_and_a_warning_says_so(monkeypatch):
    import sys

    from agents.fastslam import kernel_threads

    kernel_threads.blas_on_one_thread.cache_clear()
    monkeypatch.setitem(sys.modules, "threadpoolctl", None)  # import threadpoolctl raises ImportError
    with pytest.warns(RuntimeWarning, match="threadpoolctl is not installed, so BLAS keeps its own threads"):
        assert kernel_threads.blas_on_one_thread() is False
    kernel_threads.blas_on_one_thread.cache_clear()  # the next call, after the test, imports it again


def test_a_blas_that_threadpoolctl_cannot_limit_is_named_in_a_warning_not_raised(monkeypatch):
    threadpoolctl = pytest.importorskip("threadpoolctl")
    from agents.fastslam import kernel_threads

    def refuse(**_):
        raise OSError("no such symbol")

    kernel_threads.blas_on_one_thread.cache_clear()
    monkeypatch.setattr(threadpoolctl, "threadpool_limits", refuse)
    with pytest.warns(RuntimeWarning, match=r"threadpoolctl could not put BLAS on one thread \(OSError"):
        assert kernel_threads.blas_on_one_thread() is False
    kernel_threads.blas_on_one_thread.cache_clear()  # the next call, after the test, limits BLAS again


@pytest.mark.parametrize("threads", [0, -1, 1.5, True, "2"])
def test_set_kernel_threads_refuses_what_is_not_a_count(threads):
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        backend_module.set_kernel_threads(threads)


@pytest.mark.slow
def test_a_loop_on_two_threads_is_the_loop_on_one(paper41_log, two_threads):
    runs = []
    for threads in (1, 2):
        backend_module.set_kernel_threads(threads)
        est = agents.make("hybrid", paper41_log, n_particles=backend_module.PARALLEL_MIN_PARTICLES, seed=5)
        runs.append((record(est, paper41_log).path, est.particles.poses, est.particles.landmark_means))
    for a, b in zip(*runs, strict=True):
        np.testing.assert_array_equal(b, a)


def test_motion_sampling_kernel_equals_numpy():
    model = MODELS["truck"]
    compiled = CompiledSteps(Plan(None, None, Linearization(), Linearization()), model, RangeBearingModel())
    ps = random_particles(np.random.default_rng(4), pose_cov="zero")
    other = copy.deepcopy(ps)
    MotionSampling(model, Q, 0.025).predict(ps, np.array([3.0, 0.1]), 0.04, np.random.default_rng(9))
    MotionSampling(model, Q, 0.025, compiled).predict(other, np.array([3.0, 0.1]), 0.04, np.random.default_rng(9))
    np.testing.assert_allclose(other.poses, ps.poses, rtol=0, atol=1e-12)


def test_indefinite_covariance_falls_back_to_numpy_and_is_counted():
    rule = UnscentedTransform()
    numpy_step, numba_step = pair(Plan(rule, rule, rule, rule), BicycleModel(2.5))
    ps = random_particles(np.random.default_rng(5))
    ps.pose_covs[3] = np.diag([1e-2, -1e-2, 1e-3])  # indefinite: only the numpy square root repairs it
    assert numba_step.compiled.predict(ps.poses, ps.pose_covs, np.array([2.0, 0.1]), Q, 0.05) is None
    other = copy.deepcopy(ps)
    numpy_step.predict(ps, np.array([2.0, 0.1]), 0.05, np.random.default_rng(0))
    numba_step.predict(other, np.array([2.0, 0.1]), 0.05, np.random.default_rng(0))
    assert numba_step.transforms.repairs["proposal_prediction"] == 1
    np.testing.assert_array_equal(other.pose_covs, ps.pose_covs)


@pytest.mark.parametrize("rule_name", ["linearization", "cubature"])
@pytest.mark.parametrize("slot", ["predict", "update"])
def test_a_non_finite_input_gets_numpys_clear_error_not_a_nan(rule_name, slot):
    rule = RULES[rule_name]
    steps = pair(Plan(rule, rule, rule, rule), BicycleModel(2.5))
    messages = []
    for step in steps:
        ps = random_particles(np.random.default_rng(6))
        ps.pose_covs[1, 0, 0] = np.nan
        with pytest.raises(ValueError) as err:
            if slot == "predict":
                step.predict(ps, np.array([2.0, 0.1]), 0.05, np.random.default_rng(0))
            else:
                step.update(ps, np.arange(20), np.full(20, 1), np.array([4.0, 0.7]))
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "finite" in messages[0]


def test_a_rule_or_model_the_kernels_do_not_know_runs_in_numpy():
    class OwnRule:
        name = "own"

        def transform(self, *args, **kwargs):
            return Linearization().transform(*args, **kwargs)

    class OwnModel(UnicycleModel):
        pass

    compiled = CompiledSteps(Plan(OwnRule(), OwnRule(), OwnRule(), OwnRule()), OwnModel(), RangeBearingModel())
    assert compiled.rules == dict.fromkeys(compiled.rules)
    assert compiled.predict(np.zeros((2, 3)), np.zeros((2, 3, 3)), np.ones(2), Q, 0.1) is None
    assert compiled.motion_sample(np.zeros((2, 3)), np.ones((2, 2)), np.eye(2), 1.0, np.ones(2), 0.1) is None


def test_backend_setting_is_validated_and_defaults_to_numba(paper41_log):
    settings = agents.settings_for(paper41_log)
    assert settings.backend == "numba"
    with pytest.raises(ValueError, match="backend must be one of"):
        settings.replace(backend="gpu")


def test_numba_backend_without_numba_says_how_to_install(paper41_log, monkeypatch):
    monkeypatch.setattr(backend_module, "numba_available", lambda: False)
    with pytest.raises(ImportError, match=r"\.\[numba\]"):
        agents.make("hybrid", paper41_log, backend="numba")
    assert backend_module.default_backend() == "numpy"


@pytest.fixture(scope="module")
def hidden_log() -> slam_env.EpisodeLog:
    return slam_env.simulate(
        "paper41", "high", seed=2, hide_ids=True, sensor={"clutter_rate": 1.0, "detection_probability": 0.9}
    )


# every preset with known ids and with ML association; JCBB shares ML's kernels, one preset covers it, and
# one covers sampled ML association (its draws come between the kernels' own)
LOCKSTEP = [(p, a, {}) for a in ("known", "ml") for p in sorted(agents.PRESETS)] + [
    ("hybrid", "jcbb", {}),
    ("fastslam2", "ml", {"sample_association": True}),
]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("preset", "association", "options"), LOCKSTEP, ids=[f"{p}-{a}" + "-sampled" * bool(o) for p, a, o in LOCKSTEP]
)
def test_whole_loop_in_lockstep(preset, association, options, paper41_log, hidden_log):
    """Both backends draw the same numbers in the same order: the particles agree to 1e-9 m after a loop."""
    log = paper41_log if association == "known" else hidden_log
    runs = []
    for backend in ("numpy", "numba"):
        est = agents.make(preset, log, n_particles=30, seed=11, association=association, backend=backend, **options)
        runs.append((record(est, log), est.particles))
    (trace_a, ps_a), (trace_b, ps_b) = runs
    np.testing.assert_allclose(trace_b.path, trace_a.path, rtol=0, atol=1e-9)
    np.testing.assert_allclose(ps_b.poses, ps_a.poses, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(ps_b.exists, ps_a.exists)
    np.testing.assert_allclose(ps_b.landmark_means[ps_a.exists], ps_a.landmark_means[ps_a.exists], rtol=0, atol=1e-9)
    assert [len(ids) for _, ids, _ in trace_b.scan_maps] == [len(ids) for _, ids, _ in trace_a.scan_maps]


@pytest.mark.parametrize("with_drift", [False, True])
def test_the_compiled_search_window_is_the_numpy_one(with_drift):
    """ML association's candidate columns from the kernel equal numpy's, landmark by landmark, with the revisit
    drift's capped spread and without; the window decides what the gates see, so it must not move."""
    from agents.fastslam.drift import RevisitDrift
    from agents.fastslam.existence import ExistenceCounters
    from agents.fastslam.ml import MaximumLikelihoodAssociation

    rng = np.random.default_rng(7)
    n, capacity = 60, 40
    ps = ParticleSet.start(n, np.zeros(3), capacity)
    ps.poses = rng.normal(0.0, [1.0, 1.0, 0.2], size=(n, 3))
    a = rng.normal(size=(n, 3, 3)) * 0.03
    ps.pose_covs = a @ np.swapaxes(a, -1, -2)
    # one map shared by the particles, up to their own small errors
    ps.landmark_means = rng.uniform(-25.0, 25.0, size=(1, capacity, 2)) + rng.normal(0.0, 0.3, size=(n, capacity, 2))
    b = rng.normal(size=(n, capacity, 2, 2)) * rng.uniform(0.05, 1.0, size=(1, capacity, 1, 1))
    ps.landmark_covs = b @ np.swapaxes(b, -1, -2)
    ps.exists = rng.random((n, capacity)) < 0.7
    drift = RevisitDrift(max_drift=1.0) if with_drift else None
    if drift is not None:  # some windows above the cap, some below
        for scan in range(1, 30):
            drift.record(ps, ps.pose_covs * rng.uniform(0.0, 2.0), scan)
        ps.last_seen = rng.integers(0, 30, size=(n, capacity)).astype(np.int32)
    found = []
    for compiled in (None, CompiledSteps(Plan(*[CubatureRule()] * 4), BicycleModel(2.5), RangeBearingModel())):
        existence = ExistenceCounters(RangeBearingModel(), 20.0, np.pi)
        ml = MaximumLikelihoodAssociation(RangeBearingModel(), R, 5.99, 9.21, existence, drift)
        ml.compiled, ml.scan = compiled, 30
        cols = np.flatnonzero(ps.exists.any(axis=0))
        found.append([ml._candidate_columns(ps, np.array([r, t]), cols) for r in (2.0, 6.0, 12.0) for t in (-1, 0, 1)])
    for numpy_cols, kernel_cols in zip(*found, strict=True):
        np.testing.assert_array_equal(kernel_cols, numpy_cols)
    assert 0 < sum(len(c) for c in found[0]) < 9 * capacity  # some landmarks in the window, not all


def test_a_tbb_library_that_does_not_load_is_named_and_the_kernels_stay_on_one_thread(tmp_path, monkeypatch):
    from agents.fastslam import kernel_threads

    def no_layer(name: str) -> None:
        raise ImportError(f"no {name}")

    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "libtbb.so.12").write_bytes(b"not a library")
    monkeypatch.setattr(kernel_threads, "_import_tbb_pool", lambda: no_layer("numba.np.ufunc.tbbpool"))
    monkeypatch.setattr(kernel_threads.sys, "prefix", str(tmp_path))
    with pytest.warns(RuntimeWarning, match="libtbb.so.12 is installed but numba cannot use it"):
        assert kernel_threads._load_tbb() is False
    (tmp_path / "lib" / "libtbb.so.12").unlink()  # no library at all: nothing to say
    assert kernel_threads._load_tbb() is False
