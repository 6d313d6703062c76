"""Multi-step Robotarium rollouts against golden trajectories recorded before the throughput work of issue 14.

``tests/data/robotarium_golden.npz`` holds, per variant, ``jit(vmap)`` rollouts with auto-reset and random actions
(observations, rewards, dones, info and every state field after each step), recorded with the implementation
before the tick-loop / barrier optimisations (commit 948143f); the actions mix the experts with random choices. Those changes are meant to compute the same thing,
so the rollouts must agree to float tolerance; discrete fields (dones, flags, counters) exactly.

Regenerate (only when a change of numerics is intended and documented)::

    PYTHONPATH=src python tests/test_robotarium_golden.py
"""

from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.tasks.robotarium import experts

GOLDEN = pathlib.Path(__file__).parent / "data" / "robotarium_golden.npz"
NUM_ENVS = 4
EXPERT_SHARE = 0.8
VARIANTS = {
    "pcp": ("predator_capture_prey", {}, 100),
    "pcp_no_barrier": ("predator_capture_prey", {"barrier": None}, 100),
    "pcp_12": ("predator_capture_prey", {"num_agents": 12, "neighbours": 3}, 30),
    "mt": ("material_transport", {}, 80),
    "mt_no_barrier": ("material_transport", {"barrier": None}, 60),
}


def rollout(name: str, options: dict, num_steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    """``{field: [T, B, ...]}`` of a rollout of ``NUM_ENVS`` envs with auto-reset: each robot follows the task's
    expert with probability ``EXPERT_SHARE``, else a uniformly random action (so prey are sensed and captured,
    material delivered, and robots still collide)."""
    env = cashmarl.make(name, **options)
    expert = {"predator_capture_prey": experts.predator_capture_prey_expert,
              "material_transport": experts.material_transport_expert}[name]()

    def run(key):
        key_reset, key_run = jax.random.split(key)
        _, states = jax.vmap(env.reset)(jax.random.split(key_reset, NUM_ENVS))

        def one_step(states, step_key):
            key_act, key_mix, key_step = jax.random.split(step_key, 3)
            random = jax.random.randint(key_act, (NUM_ENVS, env.num_agents), 0, 5)
            chosen = jax.vmap(expert)(jax.random.split(key_act, NUM_ENVS), states)
            chosen = jnp.stack([chosen[a] for a in env.agents], axis=1)
            follow = jax.random.uniform(key_mix, (NUM_ENVS, env.num_agents)) < EXPERT_SHARE
            choices = jnp.where(follow, chosen, random)
            actions = {a: choices[:, i] for i, a in enumerate(env.agents)}
            obs, states, rewards, dones, info = jax.vmap(env.step)(
                jax.random.split(key_step, NUM_ENVS), states, actions)
            record = {
                "obs": jnp.stack([obs[a] for a in env.agents], axis=1),
                "rewards": jnp.stack([rewards[a] for a in env.agents], axis=1),
                "dones": dones["__all__"],
                **{f"info.{k}": v for k, v in info.items()},
                **{f"state.{k}": v for k, v in vars(states).items()},
            }
            return states, record

        return jax.lax.scan(one_step, states, jax.random.split(key_run, num_steps))[1]

    return {k: np.asarray(v) for k, v in jax.jit(run)(jax.random.PRNGKey(seed)).items()}


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_rollout_matches_golden(golden, variant):
    name, options, num_steps = VARIANTS[variant]
    ours = rollout(name, options, num_steps)
    expected = {k.split("/", 1)[1]: v for k, v in golden.items() if k.startswith(variant + "/")}
    assert set(ours) == set(expected)
    for field, want in expected.items():
        got = ours[field]
        assert got.shape == want.shape and got.dtype == want.dtype, field
        if np.issubdtype(want.dtype, np.floating):
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5, err_msg=f"{variant} {field}")
        else:
            np.testing.assert_array_equal(got, want, err_msg=f"{variant} {field}")


def test_golden_rollouts_exercise_the_events(golden):
    """The recorded rollouts cover resets, sensing, captures, violations and MT deliveries."""
    assert golden["pcp/dones"].any() and golden["mt/dones"].any()
    assert golden["pcp/state.sensed"].any() and golden["pcp/state.captured"].any()
    assert golden["pcp_no_barrier/info.collision"].any() and golden["mt/info.collision"].any()
    assert golden["pcp/info.success"].any() and golden["mt/info.success"].any()
    assert (golden["mt/rewards"] > 0).any()


if __name__ == "__main__":
    arrays = {}
    for variant, (name, options, num_steps) in VARIANTS.items():
        for field, value in rollout(name, options, num_steps).items():
            arrays[f"{variant}/{field}"] = value
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **arrays)
    print(f"wrote {GOLDEN} ({GOLDEN.stat().st_size / 1024:.0f} KiB, {len(arrays)} arrays)")
