"""The paper's test-team generators, for drawing fresh *validation* teams from the out-of-distribution family.

Hyperparameters are chosen on the training teams and on a validation set drawn with the same generator as the
paper's test teams but with another seed, so the paper's own test table stays an untouched out-of-distribution check
(docs/learning.md). The generators (paper appendix "Capability Sampling"; the reference code's ``generate_teams``,
as documented in docs/teams.md):

* Firefighting, 3 robots per team: a *small* robot (capacity ``U(0.05, 0.094)``, acceleration ``U(3, 3.5)``), a
  *medium* one (capacity ``0.30 − small``, acceleration ``U(1, 3)``) and a *big* one (capacity ``U(0.4, 0.5)``,
  acceleration ``U(0.5, 1)``), in that order.
* Mining, 4 robots per team: three *strong* robots with concrete ``c ~ U(0, 1)``, lumber ``1 − c``, and a *weak*
  fourth with concrete ``c ~ U(0, 0.25)``, lumber ``0.25 − c``.

Values are rounded to two decimals, as in the paper's tables. The shipped validation files
(``tasks/data/*_validation.yaml``, split ``"validation"``) are ``generate_test_like_teams(task, 10, seed=2026)``.
"""

from __future__ import annotations

import numpy as np

from cashmarl.tasks.teams import CAPABILITY_NAMES, TeamSet

VALIDATION_SEED = 2026
_TEAM_SIZE = {"firefighting": 3, "mining": 4}


def _firefighting_team(rng: np.random.Generator) -> list[list[float]]:
    small = rng.uniform(0.05, 0.094)
    return [
        [small, rng.uniform(3.0, 3.5)],
        [0.30 - small, rng.uniform(1.0, 3.0)],
        [rng.uniform(0.4, 0.5), rng.uniform(0.5, 1.0)],
    ]


def _mining_team(rng: np.random.Generator) -> list[list[float]]:
    strong = [[c, 1.0 - c] for c in rng.uniform(0.0, 1.0, size=3)]
    weak = rng.uniform(0.0, 0.25)
    return [*strong, [weak, 0.25 - weak]]


_GENERATORS = {"firefighting": _firefighting_team, "mining": _mining_team}


def generate_test_like_teams(task: str, num_teams: int = 10, seed: int = VALIDATION_SEED) -> TeamSet:
    """``num_teams`` teams drawn from the paper's test-team generator for ``task`` (deterministic per ``seed``).

    Raises:
      ValueError: unknown task or a non-positive ``num_teams``.
    """
    if task not in _GENERATORS:
        raise ValueError(f"no test-team generator for task {task!r}; allowed: {', '.join(_GENERATORS)}")
    if isinstance(num_teams, bool) or not isinstance(num_teams, (int, np.integer)) or num_teams < 1:
        raise ValueError(f"num_teams must be a positive integer, got {num_teams!r}")
    rng = np.random.default_rng(seed)
    teams = np.round(np.asarray([_GENERATORS[task](rng) for _ in range(num_teams)], np.float64), 2)
    teams = np.maximum(teams, 0.0)  # 0.25 - c rounds to -0.0 at worst
    return TeamSet(task, CAPABILITY_NAMES[task], _TEAM_SIZE[task], None, teams,
                   split="validation",
                   description=f"validation teams: the paper's test-team generator, seed {seed} (not the paper's "
                               "test table)",
                   source=f"generate_test_like_teams({task!r}, {num_teams}, seed={seed})")


__all__ = ["VALIDATION_SEED", "generate_test_like_teams"]
