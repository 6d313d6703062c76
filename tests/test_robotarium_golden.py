"""Multi-step Robotarium rollouts against golden trajectories recorded before the throughput work of issue 14.

``tests/data/robotarium_golden.npz`` holds, per variant, a ``jit(vmap)`` rollout with auto-reset (each robot
follows the task's expert or acts at random): every step's inputs (state, keys, actions) and outputs
(observations, rewards, dones, info, next state), recorded with the implementation before the tick-loop / barrier
optimisations (commit 948143f). Those changes are meant to compute the same thing, so every step must agree to
float tolerance; discrete fields (dones, flags, counters) exactly. Each step is replayed from its recorded input
state, not as a free-running rollout: XLA contracts multiply-adds into FMAs differently once the code is arranged
differently, and a 1-ulp difference grows along a long trajectory.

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
# Float tolerance (m, rad, reward units). The recording code itself, replayed in one batch of T x B envs instead of
# B, differs by up to 2.6e-5 (12 robots, barrier: the solver stops at a relative tolerance of 1e-6 and XLA's FMA
# contraction depends on the batch shape).
ATOL = 1e-4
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
    material delivered, and robots still collide). Holds each step's inputs (``in.*`` state, ``keys``,
    ``actions``) and outputs (``obs``, ``rewards``, ``dones``, ``info.*``, ``state.*``)."""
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
            actions = jnp.where(follow, chosen, random)
            keys = jax.random.split(key_step, NUM_ENVS)
            record = {"keys": jax.random.key_data(keys) if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key) else keys,
                      "actions": actions, **{f"in.{k}": v for k, v in vars(states).items()}}
            next_states, outputs = step(env, keys, states, actions)
            return next_states, {**record, **outputs}

        return jax.lax.scan(one_step, states, jax.random.split(key_run, num_steps))[1]

    return {k: np.asarray(v) for k, v in jax.jit(run)(jax.random.PRNGKey(seed)).items()}


def step(env, keys, states, actions):
    """One batched ``env.step``: ``(next_states, {obs, rewards, dones, info.*, state.*})``."""
    obs, states, rewards, dones, info = jax.vmap(env.step)(
        keys, states, {a: actions[:, i] for i, a in enumerate(env.agents)})
    return states, {
        "obs": jnp.stack([obs[a] for a in env.agents], axis=1),
        "rewards": jnp.stack([rewards[a] for a in env.agents], axis=1),
        "dones": dones["__all__"],
        **{f"info.{k}": v for k, v in info.items()},
        **{f"state.{k}": v for k, v in vars(states).items()},
    }


def replay(name: str, options: dict, recorded: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every recorded step again, each from its recorded input state, keys and actions (all steps in one batch):
    the per-step outputs, free of the divergence that float rounding builds up along a free-running rollout."""
    env = cashmarl.make(name, **options)
    steps, envs = recorded["actions"].shape[:2]
    flat = {k: v.reshape(steps * envs, *v.shape[2:]) for k, v in recorded.items()}
    states = env.reset(jax.random.PRNGKey(0))[1].replace(
        **{k[3:]: jnp.asarray(v) for k, v in flat.items() if k.startswith("in.")})
    _, outputs = jax.jit(lambda k, s, a: step(env, k, s, a))(jnp.asarray(flat["keys"]), states,
                                                            jnp.asarray(flat["actions"]))
    return {k: np.asarray(v).reshape(steps, envs, *v.shape[1:]) for k, v in outputs.items()}


@pytest.fixture(scope="module")
def golden():
    with np.load(GOLDEN) as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("variant", list(VARIANTS))
def test_every_step_matches_golden(golden, variant):
    """Each recorded step, replayed from its recorded inputs, gives the recorded outputs to float tolerance."""
    name, options, _ = VARIANTS[variant]
    recorded = {k.split("/", 1)[1]: v for k, v in golden.items() if k.startswith(variant + "/")}
    ours = replay(name, options, recorded)
    expected = {k: v for k, v in recorded.items() if k not in ("keys", "actions") and not k.startswith("in.")}
    assert set(ours) == set(expected)
    for field, want in expected.items():
        got = ours[field]
        assert got.shape == want.shape and got.dtype == want.dtype, field
        if field == "state.poses":  # headings as angles: (-pi, pi] may hold +pi where the recording held -pi
            heading_error = np.angle(np.exp(1j * (got[..., 2].astype(np.float64) - want[..., 2])))
            np.testing.assert_allclose(heading_error, 0.0, atol=ATOL, err_msg=f"{variant} heading")
            got, want = got[..., :2], want[..., :2]
        if np.issubdtype(want.dtype, np.floating):
            np.testing.assert_allclose(got, want, rtol=1e-5, atol=ATOL, err_msg=f"{variant} {field}")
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
