"""Learnable-parameter counts of agent networks, critics and mixers (policies_and_algorithms.md §6).

Counts come from the shapes of the actual parameter trees (``jax.eval_shape`` of ``init``: nothing is allocated,
so DAgger-sized networks are counted instantly), never from a formula kept beside the code.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from cashmarl.networks.agents import Architecture, AgentNetworkConfig, InputSpec, make_agent_network, reference_config
from cashmarl.networks.critic import CriticConfig, make_critic
from cashmarl.networks.mixer import QMixer


def count_params(params) -> int:
    """Number of scalars in a parameter pytree (arrays or ``ShapeDtypeStruct``s)."""
    return int(sum(math.prod(leaf.shape) for leaf in jax.tree.leaves(params)))


def agent_param_count(config: AgentNetworkConfig, spec: InputSpec) -> int:
    """Learnable parameters of an agent network (INDV: all N per-robot sets together)."""
    network = make_agent_network(config, spec)
    return count_params(jax.eval_shape(network.init, jax.random.PRNGKey(0)))


def critic_param_count(config, state_dim: int) -> int:
    """Learnable parameters of the MAPPO critic (``config``: a CriticConfig or the actor's AgentNetworkConfig)."""
    critic = make_critic(config, state_dim)
    return count_params(jax.eval_shape(critic.init, jax.random.PRNGKey(0)))


def mixer_param_count(num_agents: int, state_dim: int, **mixer_options) -> int:
    """Learnable parameters of :class:`QMixer` for N agents and a state of width S."""
    mixer = QMixer(num_agents, **mixer_options)
    shapes = jax.eval_shape(
        mixer.init, jax.random.PRNGKey(0), jnp.zeros((1, num_agents)), jnp.zeros((1, state_dim))
    )
    return count_params(shapes)


# The two tasks' sizes (mpe_tasks.md): Firefighting 3 robots, obs 14 + caps 2 x 3 = 20; Mining 4 robots, 20 + 2 x 4.
TASK_SPECS = {
    "firefighting": InputSpec(obs_dim=14, num_capabilities=2, num_teammates=2, num_agents=3, num_actions=5),
    "mining": InputSpec(obs_dim=20, num_capabilities=2, num_teammates=3, num_agents=4, num_actions=5),
}


def param_count_table(faithful: bool = True, **overrides) -> list[dict]:
    """Rows ``{algorithm, task, architecture, params}`` for the paper's 3/4-robot configurations.

    ``faithful`` and ``overrides`` are passed to every :func:`reference_config` (``faithful=False``: our default
    configuration); MAPPO rows add the reference critic as ``critic_params``.
    """
    rows = []
    for algorithm in ("qmix", "mappo", "dagger"):
        for task, spec in TASK_SPECS.items():
            for architecture in Architecture:
                config = reference_config(algorithm, architecture, task=task, faithful=faithful, **overrides)
                row = dict(algorithm=algorithm, task=task, architecture=architecture.value,
                           params=agent_param_count(config, spec))
                if algorithm == "mappo":
                    state_dim = spec.num_agents * spec.full_obs_dim
                    row["critic_params"] = critic_param_count(config, state_dim)
                rows.append(row)
    return rows


__all__ = [
    "count_params",
    "agent_param_count",
    "critic_param_count",
    "mixer_param_count",
    "param_count_table",
    "TASK_SPECS",
    "CriticConfig",
]
