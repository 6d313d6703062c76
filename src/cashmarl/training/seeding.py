"""Every random stream of a run, named, all derived from ``run.seed`` (one place for the stream constants).

==================  ==========================================================  ==========================
stream              key                                                          used for
==================  ==========================================================  ==========================
seed ``i``          ``fold_in(PRNGKey(run.seed), i)``                            seed i's training state
evaluation          ``fold_in(fold_in(seed key, EVAL_STREAM), update)``          the engine's evaluations
fixed teams         ``PRNGKey(run.seed + TEAM_OFFSET)``                          :func:`seed_team`
evaluation teams    ``fold_in(PRNGKey(eval seed), EVAL_TEAMS_STREAM)``           ``cashmarl eval`` pools
render team         ``fold_in(PRNGKey(episode seed), RENDER_TEAM_STREAM)``       ``cashmarl render``
==================  ==========================================================  ==========================

Seed ``i``'s key does not depend on how seeds are grouped into compiled programs, and evaluating more or less often
never consumes the training stream. The fixed team of seed ``i`` (``task.team_sampling="fixed-per-seed"``) is the
same for every algorithm: QMIX, MAPPO and DAgger train seed ``i`` on the same team.
"""

from __future__ import annotations

import functools

import jax

EVAL_STREAM = 0x5EED_E7A1
TEAM_OFFSET = 7919
EVAL_TEAMS_STREAM = 0x7EA5
RENDER_TEAM_STREAM = 1

__all__ = ["seed_key", "seed_keys", "eval_key", "team_key", "seed_teams", "seed_team", "eval_teams_key",
           "render_team_key"]


def seed_key(base_seed: int, index: int) -> jax.Array:
    """Seed ``index``'s key: ``fold_in(PRNGKey(base_seed), index)``."""
    return jax.random.fold_in(jax.random.PRNGKey(base_seed), index)


def seed_keys(base_seed: int, num_seeds: int) -> list[jax.Array]:
    """The keys of seeds ``0..num_seeds-1`` (:func:`seed_key`), independent of how seeds are grouped."""
    return [seed_key(base_seed, i) for i in range(num_seeds)]


def eval_key(training_key: jax.Array, update: int) -> jax.Array:
    """The engine's evaluation key of a seed after ``update`` updates (a stream apart from training)."""
    return jax.random.fold_in(jax.random.fold_in(training_key, EVAL_STREAM), update)


def team_key(base_seed: int) -> jax.Array:
    """The key the fixed per-seed teams of a run are drawn with."""
    return jax.random.PRNGKey(base_seed + TEAM_OFFSET)


@functools.lru_cache(maxsize=32)
def seed_teams(teamset, base_seed: int, num_seeds: int):
    """``[S, N, m]``: the fixed training team of every seed of a run (distinct where the team set allows;
    :func:`cashmarl.tasks.teams.per_seed_teams`). Cached: every algorithm of a run asks for the same draw."""
    from cashmarl.tasks.teams import per_seed_teams

    return per_seed_teams(teamset, num_seeds, team_key(base_seed))


def seed_team(teamset, run_config, seed: int):
    """The fixed training team ``[N, m]`` of seed ``seed`` of a run (``run_config``: its ``RunConfig``)."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < run_config.num_seeds:
        raise ValueError(f"seed={seed!r} is out of range; this run has seeds 0..{run_config.num_seeds - 1}")
    return seed_teams(teamset, run_config.seed, run_config.num_seeds)[seed]


def eval_teams_key(eval_seed: int) -> jax.Array:
    """The key ``cashmarl eval`` draws a pool's episode teams with (the same draws for every seed of the run)."""
    return jax.random.fold_in(jax.random.PRNGKey(eval_seed), EVAL_TEAMS_STREAM)


def render_team_key(episode_key: jax.Array) -> jax.Array:
    """The key ``cashmarl render`` draws the episode's team with when no ``--team`` is given."""
    return jax.random.fold_in(episode_key, RENDER_TEAM_STREAM)
