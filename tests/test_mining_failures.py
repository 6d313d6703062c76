"""benchmarks/mining_failures.py: the failure-mode summary on hand-made episodes (docs/learning.md)."""

import importlib
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
mining_failures = importlib.import_module("mining_failures")


def test_failure_modes_name_the_minority_material_and_count_stuck_robots():
    # team 0 is concrete-heavy (minority: lumber), team 1 lumber-heavy (minority: concrete)
    teams = np.array([[[0.9, 0.1], [0.8, 0.1]], [[0.1, 0.9], [0.2, 0.7]]], np.float32)
    success = np.array([[True, False, False], [False, True, True]])
    quota = np.array([[[0.0, 0.0], [0.0, -0.3], [-0.2, 0.0]],     # ep 1: lumber unmet; ep 2: concrete unmet
                      [[-0.4, 0.0], [0.0, 0.0], [0.0, 0.0]]], np.float32)  # ep 0: concrete unmet
    payload = np.zeros((2, 3, 2, 2), np.float32)
    payload[0, 1, 0, 0] = 0.9   # holds concrete, whose quota is met: stuck
    payload[0, 1, 1, 1] = 0.1   # holds lumber, quota unmet: not stuck
    payload[0, 2, 0, 0] = 0.9   # holds concrete, quota unmet: not stuck
    payload[1, 0, 0, 1] = 0.9   # holds lumber, met: stuck
    payload[1, 0, 1, 1] = 0.7   # stuck
    modes = mining_failures.failure_modes(teams, success, payload, quota)
    assert modes["failed"] == 3
    np.testing.assert_allclose(modes["minority_unmet"], 2 / 3)  # team 0 ep 1 (lumber), team 1 ep 0 (concrete)
    np.testing.assert_allclose(modes["majority_unmet"], 1 / 3)  # team 0 ep 2 (concrete)
    np.testing.assert_allclose(modes["stuck_robots"], (1 + 0 + 2) / 3)


def test_no_failures_give_nan_fractions():
    teams = np.ones((1, 2, 2), np.float32)
    modes = mining_failures.failure_modes(teams, np.ones((1, 2), bool), np.zeros((1, 2, 2, 2)), np.zeros((1, 2, 2)))
    assert modes["failed"] == 0 and np.isnan(modes["minority_unmet"])
