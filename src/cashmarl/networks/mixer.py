"""QMIX's monotonic mixing network (docs/networks.md; as in the paper's reference code (GT-STAR-Lab/CASH)).

Hypernetworks on the global state generate the mixing weights; ``abs`` on both weight matrices makes
``Q_tot`` non-decreasing in every agent's Q-value::

    w1 = |Dense(64) -> ReLU -> Dense(E N)|(s)     b1 = Dense(E)(s)
    w2 = |Dense(64) -> ReLU -> Dense(E)|(s)       b2 = Dense(E) -> ReLU -> Dense(1)(s)
    Q_tot = elu(q @ w1 + b1) @ w2 + b2

Every Dense is ``orthogonal(init_scale)`` with zero bias, as the reference.

References:
  Rashid et al., "QMIX: Monotonic Value Function Factorisation for Deep Multi-Agent Reinforcement Learning",
  ICML 2018.
"""

from __future__ import annotations

from typing import Optional

import flax.linen as nn
import jax.numpy as jnp


class QMixer(nn.Module):
    """Monotonic mixer ``(agent_qs [..., N], state [..., S]) -> Q_tot [...]``.

    Attributes:
      num_agents: N; ``None`` takes it from ``agent_qs`` at init (it is then checked against the parameters).
      embed_dim: E, width of the mixing layer (reference 32).
      hypernet_hidden: hidden width of the w1 and w2 hypernetworks (reference 64).
      init_scale: orthogonal init scale of every Dense (reference 1e-5).
    """

    num_agents: Optional[int] = None
    embed_dim: int = 32
    hypernet_hidden: int = 64
    init_scale: float = 1e-5

    def _dense(self, features: int, name: str) -> nn.Dense:
        return nn.Dense(features, kernel_init=nn.initializers.orthogonal(self.init_scale), name=name)

    @nn.compact
    def __call__(self, agent_qs: jnp.ndarray, state: jnp.ndarray) -> jnp.ndarray:
        agents = agent_qs.shape[-1]
        if self.num_agents is not None and agents != self.num_agents:
            raise ValueError(
                f"agent_qs has {agents} agents (shape {agent_qs.shape}); the mixer was built for {self.num_agents}"
            )
        if state.shape[:-1] != agent_qs.shape[:-1]:
            raise ValueError(
                f"state has shape {state.shape} and agent_qs {agent_qs.shape}; their leading axes must be equal"
            )
        embed = self.embed_dim
        w1 = self._dense(agents * embed, "w1_output")(nn.relu(self._dense(self.hypernet_hidden, "w1_hidden")(state)))
        w1 = jnp.abs(w1).reshape(state.shape[:-1] + (agents, embed))
        b1 = self._dense(embed, "b1")(state)
        w2 = jnp.abs(self._dense(embed, "w2_output")(nn.relu(self._dense(self.hypernet_hidden, "w2_hidden")(state))))
        b2 = self._dense(1, "b2_output")(nn.relu(self._dense(embed, "b2_hidden")(state)))[..., 0]
        hidden = nn.elu(jnp.einsum("...n,...ne->...e", agent_qs, w1) + b1)
        return jnp.einsum("...e,...e->...", hidden, w2) + b2
