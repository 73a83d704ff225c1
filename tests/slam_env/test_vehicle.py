import math

import numpy as np
import pymunk
import pytest

from slam_env import VehicleConfig, bicycle_step, wrap_angle
from slam_env.vehicle import PymunkCar, add_walls


def test_straight_line_closed_form():
    # 3 m/s for 2 s along heading 0 moves 6 m
    pose = np.array([1.0, 2.0, 0.0])
    for _ in range(80):
        pose = bicycle_step(pose, 3.0, 0.0, 0.025, 4.0)
    np.testing.assert_allclose(pose, [7.0, 2.0, 0.0], atol=1e-12)


def test_turn_rate_closed_form():
    # heading changes by V dt sin(G) / WB per step
    pose = bicycle_step(np.zeros(3), 3.0, 0.3, 0.025, 4.0)
    assert pose[2] == pytest.approx(3.0 * 0.025 * math.sin(0.3) / 4.0)
    assert pose[0] == pytest.approx(3.0 * 0.025 * math.cos(0.3))


def test_bicycle_step_broadcasts_over_particles():
    poses = np.random.default_rng(0).normal(size=(7, 3))
    out = bicycle_step(poses, np.full(7, 2.0), np.linspace(-0.5, 0.5, 7), 0.1, 4.0)
    for i in range(7):
        np.testing.assert_allclose(out[i], bicycle_step(poses[i], 2.0, np.linspace(-0.5, 0.5, 7)[i], 0.1, 4.0))


def test_pymunk_car_follows_the_model_over_a_loop(paper41_log):
    """The simulated truth equals the discrete model driven by the executed controls."""
    log = paper41_log
    pose = log.initial_pose.copy()
    worst = 0.0
    for k in range(log.n_steps):
        pose = bicycle_step(pose, *log.controls[k], log.config.dt, log.config.wheelbase)
        worst = max(worst, float(np.abs(pose[:2] - log.true_poses[k, :2]).max()))
        worst = max(worst, abs(float(wrap_angle(pose[2] - log.true_poses[k, 2]))))
    assert worst < 1e-9


def test_wall_stops_the_car():
    space = pymunk.Space()
    add_walls(space, np.array([[[10.0, -5.0], [10.0, 5.0]]]))
    car = PymunkCar(space, np.array([0.0, 0.0, 0.0]), VehicleConfig())
    for _ in range(400):  # 10 s at 3 m/s would reach x = 30 m without the wall
        car.drive(3.0, 0.0)
        space.step(0.025)
    front = car.outline_world()[:, 0].max()
    assert 9.8 < front < 10.01  # it drove up to the wall and did not sink into it
    assert abs(car.pose[1]) < 1e-9
