"""Shared fixtures: simulated paper41 episodes and small constructed worlds."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rendering tests run headless

import slam_env


@pytest.fixture(scope="session")
def paper41_log() -> slam_env.EpisodeLog:
    """One scripted paper41 loop at low noise, seed 0."""
    return slam_env.simulate("paper41", "low", seed=0)


@pytest.fixture(scope="session")
def paper41_high_log() -> slam_env.EpisodeLog:
    """One scripted paper41 loop at high noise, seed 0."""
    return slam_env.simulate("paper41", "high", seed=0)


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh seeded generator for a test."""
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def tiny_scenario(tmp_path_factory) -> str:
    """A small square loop (about 80 m) with 8 landmarks: a fast scenario for CLI tests."""
    import json

    path = tmp_path_factory.mktemp("scenario") / "tiny.json"
    path.write_text(
        json.dumps(
            {
                "name": "tiny",
                "start_pose": [0.0, 0.0, 0.0],
                "waypoints": [[20.1, 0.2], [20.2, 20.1], [-0.1, 19.9], [0.0, 0.0]],
                "landmarks": [
                    [-6, -5.5],
                    [10.2, -6.1],
                    [26.3, -5.8],
                    [26.1, 10.3],
                    [25.7, 26.2],
                    [10.1, 25.8],
                    [-5.9, 26.1],
                    [-6.2, 9.8],
                ],
            }
        )
    )
    return str(path)


# --- small dataset folders in the UTIAS MRCLAM and Victoria Park formats (written by the tests)
HEADER = "# UTIAS Multi-Robot Cooperative Localization and Mapping Dataset\r\n# produced by a test\r\n# Format\r\n"


def write(path: Path, rows: list[str]) -> None:
    path.write_bytes((HEADER + "".join(r + " \r\n" for r in rows)).encode())


@pytest.fixture
def utias_excerpt(tmp_path):
    d = tmp_path / "MRCLAM_Dataset9"
    d.mkdir()
    write(d / "Barcodes.dat", ["  1 \t   5", "  2 \t  14", "  6 \t  72", "  7 \t  27"])
    write(d / "Landmark_Groundtruth.dat", ["  7 \t 2.0 \t 1.0 \t 0.0 \t 0.0", "  6 \t 1.0 \t -1.0 \t 0.0 \t 0.0"])
    write(d / "Robot1_Odometry.dat", [f"{100 + 0.1 * k:.3f} \t 0.5 \t 0.1" for k in range(11)])
    write(
        d / "Robot1_Measurement.dat",
        [
            "100.25 \t 72 \t 1.5 \t -0.7",  # landmark subject 6 -> id 0
            "100.25 \t 14 \t 2.0 \t 0.1",  # robot 2: dropped
            "100.55 \t 27 \t 2.2 \t 0.4",  # landmark subject 7 -> id 1
            "100.55 \t 99 \t 3.0 \t 0.0",  # unknown barcode: dropped
        ],
    )
    write(d / "Robot1_Groundtruth.dat", ["99.9 \t 0.0 \t 0.0 \t 0.0", "101.1 \t 1.2 \t 0.0 \t 0.24"])
    return d


@pytest.fixture
def victoria_excerpt(tmp_path):
    from scipy.io import savemat

    d = tmp_path / "vp"
    d.mkdir()
    t = np.arange(0, 2000, 25)  # 2 s of dead reckoning at 40 Hz [ms]
    savemat(
        d / "aa3_dr.mat", {"time": t[:, None], "speed": np.full((len(t), 1), 2.0), "steering": np.zeros((len(t), 1))}
    )
    gps_t = np.array([100, 300, 1700])  # a 1.4 s gap
    savemat(
        d / "aa3_gpsx.mat",
        {"timeGps": gps_t[:, None], "Lo_m": np.array([[0.2], [0.6], [3.4]]), "La_m": np.array([[0.0], [0.1], [0.0]])},
    )
    dist = np.zeros((3, 18))
    ang = np.zeros((3, 18))
    dist[0, :2], ang[0, :2] = [10.0, 20.0], [math.pi / 2, math.pi]  # straight ahead, and to the left
    dist[2, 0], ang[2, 0] = 5.0, 0.0  # to the right
    np.savetxt(d / "ObservationDistance.txt", dist)
    np.savetxt(d / "ObservationAngle.txt", ang)
    np.savetxt(d / "lasersampling.txt", np.array([500.0, 1000.0, 1500.0]))
    return d
