"""Where a trained Mining policy fails: per team, per seed, which quota is left unmet and how many robots are stuck.

For every seed of a run folder and every team of a team split, plays ``--episodes`` greedy episodes of that team and
prints the success rate per team. For the failed episodes it reports which quota was still unmet at the last step,
as the team's *minority* material (the one with less total capacity in the team) or its majority material, and how
many robots end holding a material whose quota is already met (under the reference rule,
``unload_when_quota_met=False``, such a robot can never unload again). docs/learning.md, "Where the
out-of-distribution failures are".

    .venv/bin/python benchmarks/mining_failures.py runs/quickstart --teams test --episodes 32
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from cashmarl.evaluation import evaluate as E  # noqa: E402
from cashmarl.evaluation import render as R  # noqa: E402


def play_teams(policy, teams, episodes: int, seed: int = 0):
    """``(success [T, E], payload [T, E, N, 2], quota [T, E, 2])``: greedy episodes of each team; payload and quota
    are the episode's last state (``render.episode_trajectory``: no auto-reset)."""

    def episode(key, team):
        states, _, success, _ = R.episode_trajectory(policy.env, policy.act, policy.initial_carry(), team, key)
        return success.any(), states.payload[-1], states.quota[-1]

    keys = jax.vmap(lambda i: jax.random.split(jax.random.fold_in(jax.random.PRNGKey(seed), i), episodes))(
        jnp.arange(teams.shape[0]))
    played = jax.jit(jax.vmap(jax.vmap(episode, in_axes=(0, None))))(keys, teams)
    return tuple(np.asarray(x) for x in played)


def failure_modes(teams: np.ndarray, success: np.ndarray, payload: np.ndarray, quota: np.ndarray) -> dict:
    """Summary of the failed episodes: fractions leaving the minority / majority material unmet, robots stuck."""
    minority = teams.sum(axis=1).argmin(axis=-1)  # [T]
    unmet = quota < 0  # [T, E, 2]
    unmet_minority = np.take_along_axis(unmet, minority[:, None, None], axis=-1)[..., 0]
    unmet_majority = np.take_along_axis(unmet, (1 - minority)[:, None, None], axis=-1)[..., 0]
    stuck = ((payload > 0) & (quota[:, :, None, :] >= 0)).any(axis=-1).sum(axis=-1)  # [T, E]
    failed = ~success
    count = int(failed.sum())
    return {"failed": count,
            "minority_unmet": float((failed & unmet_minority).sum() / count) if count else float("nan"),
            "majority_unmet": float((failed & unmet_majority).sum() / count) if count else float("nan"),
            "stuck_robots": float(stuck[failed].mean()) if count else float("nan")}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir")
    parser.add_argument("--teams", default="test", help="team split or file (default test)")
    parser.add_argument("--episodes", type=int, default=32)
    args = parser.parse_args(argv)
    trained = E.load_run(args.run_dir)
    if trained.config.task.name != "mining":
        raise SystemExit(f"{args.run_dir}: task {trained.config.task.name!r}; this script reads Mining runs only")
    teams = np.asarray(E.resolve_eval_teams(trained.config, args.teams).enumerate(), np.float32)
    totals = teams.sum(axis=1)
    print("team capacity totals (concrete, lumber): " + " ".join(f"t{t}:{c:.2f}/{w:.2f}" for t, (c, w) in
                                                            enumerate(totals)))
    for seed in range(trained.num_seeds):
        policy = E.load_policy(args.run_dir, seed=seed, teams=args.teams)
        success, payload, quota = play_teams(policy, jnp.asarray(teams), args.episodes)
        modes = failure_modes(teams, success, payload, quota)
        print(f"seed {seed}: success {success.mean():.2f}; per team "
              + " ".join(f"{v:.2f}" for v in success.mean(axis=1)))
        print(f"  {modes['failed']} failed episodes: minority material unmet {modes['minority_unmet']:.2f}, "
              f"majority unmet {modes['majority_unmet']:.2f}, robots stuck with a met material "
              f"{modes['stuck_robots']:.2f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
