"""Speed of one batched GWI transform: 1,000 five-dimensional Gaussians through the range-bearing model.

Run: ``python benchmarks/bench_gwi.py`` (writes benchmarks/results/local/gwi.json).
"""

from __future__ import annotations

import json
import timeit

import numpy as np
from _results import save_result

from agents.gwi import CubatureRule, Linearization, UnscentedTransform
from agents.models import RangeBearingModel


def main(batch: int = 1000) -> dict:
    rng = np.random.default_rng(0)
    model = RangeBearingModel()
    mean = np.c_[rng.normal(size=(batch, 3)), 20 + rng.normal(size=(batch, 2))]
    a = rng.normal(size=(batch, 5, 5)) * 0.3
    cov = a @ np.swapaxes(a, -1, -2) + 0.01 * np.eye(5)
    singular = cov.copy()
    singular[:, :3, :] = singular[:, :, :3] = 0.0  # the pose block right after sampling
    result = {"batch": batch}
    rules = {"cubature": CubatureRule(), "unscented": UnscentedTransform(), "linearization": Linearization()}
    for name, rule in rules.items():
        for label, c in (("full_rank", cov), ("singular_pose_block", singular)):

            def run(rule=rule, c=c):
                return rule.transform(
                    model.predict_joint,
                    mean,
                    c,
                    jacobian=model.jacobian_joint,
                    angle_dims=(1,),
                    policy="repair",
                )

            number = 200
            best = min(timeit.repeat(run, number=number, repeat=5)) / number
            result[f"{name}_{label}_ms"] = round(best * 1e3, 3)
    save_result("gwi", result, indent=2)
    return result


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
