"""The estimator settings recommended per dataset: :data:`DATASET_SETTINGS`, which
:func:`agents.fastslam.settings_for` applies to a log of a dataset before the caller's overrides."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["DATASET_SETTINGS"]

#: Estimator settings recommended per dataset (``EpisodeLog.metadata["source"]``), then per
#: association (``"any"``: every one). Victoria Park: a wide new-landmark gate, because trees
#: stand close together and a wrongly started landmark costs more than a discarded detection; and
#: no ``revisit_inflation``: with it the whole-log mean ATEs rose from 1.9-2.2 m to 6.4-29.7 m and
#: every run was flagged (``benchmarks/results/victoria_park_revisit_inflation.json``).
#: UTIAS MRCLAM, ML association: sampled association, because its landmarks stand 0.18-0.28 m
#: apart and the most likely one is often not the measured one (JCBB searches a scan jointly
#: instead); landmarks kept for good once matched 20 times (``keep_after``), because the cameras
#: detect a landmark in view in only 28-37% of the scans; and no ``revisit_inflation``. Over robots
#: 1-5 and seeds 1-5 (``benchmarks/bench_utias.py``, numba) the mean ATEs are 0.40-0.51 m with
#: ``keep_after=20`` against 0.46-0.58 m without; with the inflation they rose (with the constant
#: range noise of before, from 0.73-0.81 m to 1.27-1.71 m, 19 of 75 runs above dead reckoning:
#: ``benchmarks/results/utias_revisit_inflation_numba.json``; with ``confirm_revisit`` as well, calibrated
#: odometry, seeds 1-5, FastSLAM 2.0 and the hybrid rose by 0.63 and 0.74 m:
#: ``utias_revisit_inflation_confirm_held_out_seeds_1_5_numba.json``). The map estimate leaves out landmarks
#: matched in fewer than 25% of the scans that matched or missed them in view
#: (``report_detection_share``): over seeds 1-10 it lowered the mean map OSPA by 0.11-0.12 m
#: (1.16-1.20 m to 1.04-1.08 m; ``utias_range_noise_ml_seeds_1_10_numba.json``). ``nearest_first``
#: is not recommended: in paired runs on one machine it moved the mean ATE by -0.055 m (hybrid, seeds
#: 1-5, SE 0.059) and by +0.055 m (UFastSLAM, seeds 11-20, SE 0.057;
#: ``utias_ufastslam_seeds_11_20_nearest_first_numba.json`` against ``..._as_logged_numba.json``).
#: UTIAS's map reports without a confirmation count (``report_after=0``): 3 raised the hybrid's mean OSPA
#: over seeds 1-10 from 0.978 to 0.995 m (SE 0.022; ``utias_report_after_hybrid_seeds_1_10_numba.json``).
#: UTIAS, ML association: a landmark may take several measurements of a scan (``mutual_exclusion=False``),
#: which keeps a cluster's measurements on that cluster's landmarks, and the map estimate is a member map
#: of 20 particles that keeps the exclusion (``member_map=20``, :mod:`agents.fastslam.member_map`). Over
#: seeds 1-30 (calibrated odometry, 150 runs per estimator, paired with the same runs under exclusion and
#: the particles' map) the hybrid's mean ATE fell by 0.031 m (SE 0.019), to 1.43 times known association's,
#: and its map OSPA by 0.054 m (SE 0.044), to 0.937 m; FastSLAM 2.0's and UFastSLAM's ATEs moved by +0.005
#: and +0.015 m (SE 0.020, 0.023) and their OSPAs by -0.043 and -0.113 m (SE 0.047, 0.044)
#: (``utias_member_map_hybrid_held_out_seeds_1_30_numba.json``,
#: ``utias_member_map_fastslam2_ufastslam_held_out_seeds_1_30_numba.json``). The member map alone, with the
#: exclusion kept, left every path as it was and moved the OSPA by -0.040, -0.024 and -0.005 m (FastSLAM
#: 2.0, hybrid, UFastSLAM; SE 0.029, 0.024, 0.029; ``utias_member_map_only_*_numba.json``): it serves the pair.
#: With the member map's landmark steps taking the pose estimate's covariance (``MemberMap.landmark_noise``)
#: the defaults' mean OSPAs are 0.930, 0.999 and 0.933 m (hybrid, FastSLAM 2.0, UFastSLAM; seeds 1-30,
#: ``utias_member_map_pose_noise_held_out_seeds_1_30_numba.json``), the paths unchanged.
DATASET_SETTINGS: Mapping[str, Mapping[str, Mapping[str, Any]]] = {
    "victoria_park": {"any": {"gate_new": 40.0, "revisit_inflation": False}},
    "utias": {
        "ml": {
            "sample_association": True,
            "keep_after": 20,
            "revisit_inflation": False,
            "report_detection_share": 0.25,
            "report_after": 0,
            "mutual_exclusion": False,
            "member_map": 20,
        }
    },
}
