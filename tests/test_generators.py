"""The paper's test-team generators and the shipped validation teams drawn with them."""

import numpy as np
import pytest

from cashmarl.tasks import generators
from cashmarl.tasks import teams as T


@pytest.mark.parametrize("task", ["firefighting", "mining"])
def test_validation_split_is_the_generator_with_the_validation_seed(task):
    shipped = T.builtin_teams(task, "validation")
    generated = generators.generate_test_like_teams(task, 10, seed=generators.VALIDATION_SEED)
    np.testing.assert_array_equal(shipped.teams, generated.teams)
    assert shipped.split == "validation"
    # fresh draws, not the paper's test table
    test = T.builtin_teams(task, "test").teams
    assert not any(np.array_equal(team, other) for team in shipped.teams for other in test)


def test_mining_generator_follows_the_paper_family():
    teams = generators.generate_test_like_teams("mining", 200, seed=1).teams
    assert teams.shape == (200, 4, 2)
    np.testing.assert_allclose(teams[:, :3].sum(-1), 1.0, atol=0.011)  # three strong robots: c + (1 - c)
    np.testing.assert_allclose(teams[:, 3].sum(-1), 0.25, atol=0.011)  # one weak robot below any training robot
    assert teams.min() >= 0 and teams[:, :3].max() <= 1
    assert teams[:, 3, 0].max() <= 0.25


def test_firefighting_generator_follows_the_paper_family():
    teams = generators.generate_test_like_teams("firefighting", 200, seed=1).teams
    small, medium, big = teams[:, 0], teams[:, 1], teams[:, 2]
    assert ((small[:, 0] >= 0.05) & (small[:, 0] <= 0.094 + 0.005)).all()
    assert ((small[:, 1] >= 3.0) & (small[:, 1] <= 3.5)).all()
    np.testing.assert_allclose(small[:, 0] + medium[:, 0], 0.30, atol=0.011)
    assert ((medium[:, 1] >= 1.0) & (medium[:, 1] <= 3.0)).all()
    assert ((big[:, 0] >= 0.4) & (big[:, 0] <= 0.5)).all() and ((big[:, 1] >= 0.5) & (big[:, 1] <= 1.0)).all()


def test_generator_is_deterministic_per_seed_and_rejects_bad_arguments():
    a = generators.generate_test_like_teams("mining", 5, seed=3).teams
    np.testing.assert_array_equal(a, generators.generate_test_like_teams("mining", 5, seed=3).teams)
    assert not np.array_equal(a, generators.generate_test_like_teams("mining", 5, seed=4).teams)
    with pytest.raises(ValueError, match="'soccer'"):
        generators.generate_test_like_teams("soccer")
    with pytest.raises(ValueError, match="num_teams"):
        generators.generate_test_like_teams("mining", 0)
