"""Learnable-parameter counts of agent networks, critics and mixers (docs/networks.md, "Parameter counts").

Counts come from the shapes of the actual parameter trees (``jax.eval_shape`` of ``init``: nothing is allocated,
so DAgger-sized networks are counted instantly), never from a formula kept beside the code.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from cashmarl.networks.agents import AgentNetworkConfig, InputSpec, make_agent_network
from cashmarl.networks.critic import CriticConfig, make_critic
from cashmarl.networks.mixer import QMixer


def count_params(params) -> int:
    """Number of scalars in a parameter pytree (arrays or ``ShapeDtypeStruct``s)."""
    return int(sum(math.prod(leaf.shape) for leaf in jax.tree.leaves(params)))


def agent_param_count(config: AgentNetworkConfig, spec: InputSpec) -> int:
    """Learnable parameters of an agent network (INDV: all N per-robot sets together; input statistics, which are
    not trained, left out)."""
    network = make_agent_network(config, spec)
    return count_params(network.learnable(jax.eval_shape(network.init, jax.random.PRNGKey(0))))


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


def task_input_spec(task: str, num_agents: int | None = None, neighbours: int | None = None) -> InputSpec:
    """The input sizes of a registered task (e.g. Firefighting: 3 robots, 14 task dims + 2 capabilities x 3 = 20;
    Mining: 4 robots, 20 + 2 x 4 = 28), read from the task itself."""
    from cashmarl.tasks.registry import make

    options = {k: v for k, v in (("num_agents", num_agents), ("neighbours", neighbours)) if v is not None}
    return InputSpec.from_env(make(task, **options))


__all__ = [
    "count_params",
    "agent_param_count",
    "critic_param_count",
    "mixer_param_count",
    "task_input_spec",
    "CriticConfig",
]
