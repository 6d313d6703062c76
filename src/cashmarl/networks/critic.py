"""MAPPO's centralised critic on the world state (never CASH; docs/mappo.md).

``relu(Dense(H, orth sqrt 2)(s)) -> GRU(H) -> relu(Dense(H, orth 2)) -> Dense(1, orth 1)``. The world state is the
concatenation over robots of ``[o_i, c_i, C_/i]`` (``env.global_state``), the same for every robot.

References:
  Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS 2022 (MAPPO).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Union

import flax.linen as nn
import jax
import jax.numpy as jnp

from cashmarl.networks.agents import AgentNetworkConfig
from cashmarl.networks.gru import GRU, gru_recurrence, reset_carry, scan_gru


@dataclasses.dataclass(frozen=True)
class CriticConfig:
    """Static configuration of the MAPPO critic.

    Attributes:
      hidden_dim: H, width of the encoder Dense, the GRU and the hidden layer (reference: 128 for the RNN runs,
        32 for the CASH runs, which set ``FC_DIM_SIZE = GRU_HIDDEN_DIM = 32``; ref. 29).
      encoder_init_scale: orthogonal scale of the encoder Dense (reference sqrt 2).
      hidden_init_scale: orthogonal scale of the hidden Dense (reference 2.0).
      output_init_scale: orthogonal scale of the value Dense (reference 1.0).
    """

    hidden_dim: int = 128
    encoder_init_scale: float = math.sqrt(2.0)
    hidden_init_scale: float = 2.0
    output_init_scale: float = 1.0

    def __post_init__(self):
        if not isinstance(self.hidden_dim, int) or isinstance(self.hidden_dim, bool) or self.hidden_dim < 1:
            raise ValueError(f"CriticConfig.hidden_dim={self.hidden_dim!r} must be an int >= 1")


def reference_critic_config(actor_config: AgentNetworkConfig) -> CriticConfig:
    """The reference critic of a MAPPO run: as wide as the actor's GRU (32 for CASH, 128 for the RNNs)."""
    return CriticConfig(hidden_dim=actor_config.hidden_dim)


class _CriticModel(nn.Module):
    config: CriticConfig
    state_dim: int

    def setup(self):
        config, hidden = self.config, self.config.hidden_dim
        self.encoder = nn.Dense(hidden, kernel_init=nn.initializers.orthogonal(config.encoder_init_scale))
        self.gru = GRU(hidden, input_features=hidden)
        self.hidden = nn.Dense(hidden, kernel_init=nn.initializers.orthogonal(config.hidden_init_scale))
        self.value = nn.Dense(1, kernel_init=nn.initializers.orthogonal(config.output_init_scale))

    def input_gates(self, world_state):
        return self.gru.input_gates(nn.relu(self.encoder(world_state)))

    def recurrent_weights(self):
        return self.gru.recurrent_weights()

    def decode(self, hidden_state):
        return self.value(nn.relu(self.hidden(hidden_state)))[..., 0]

    def __call__(self, carry, world_state):
        kernel, bias = self.recurrent_weights()
        return self.decode(gru_recurrence(kernel, bias, carry, self.input_gates(world_state)))


class Critic:
    """A built critic; pure, jit-able methods. B = any leading batch axes, S = state width, T time."""

    def __init__(self, config: CriticConfig, state_dim: int):
        self.config = config
        self.state_dim = state_dim
        self.hidden_dim = config.hidden_dim
        self.model = _CriticModel(config, state_dim)

    def init(self, key: jax.Array):
        """Initialises parameters; call outside ``vmap`` (orthogonal init uses QR)."""
        return self.model.init(key, jnp.zeros((1, self.hidden_dim)), jnp.zeros((1, self.state_dim)))

    def initial_carry(self, batch_shape=()) -> jnp.ndarray:
        """Zeros ``[*batch_shape, H]``."""
        batch_shape = (batch_shape,) if isinstance(batch_shape, int) else tuple(batch_shape)
        return jnp.zeros(batch_shape + (self.hidden_dim,), jnp.float32)

    def _check(self, carry, world_state, resets, time_axis: bool):
        state_shape = jnp.shape(world_state)
        if len(state_shape) < 1 or state_shape[-1] != self.state_dim:
            raise ValueError(
                f"world_state has shape {state_shape}; this critic was built for state_dim={self.state_dim}"
            )
        lead = state_shape[:-1]
        batch = lead[1:] if time_axis else lead
        if time_axis and len(lead) < 1:
            raise ValueError(f"unroll needs a leading time axis; world_state has shape {state_shape}")
        if jnp.shape(carry) != batch + (self.hidden_dim,):
            raise ValueError(f"carry has shape {jnp.shape(carry)}; expected {batch + (self.hidden_dim,)}")
        if jnp.shape(resets) != lead:
            raise ValueError(f"resets have shape {jnp.shape(resets)}; expected {lead}")

    def step(self, params, carry, world_state, resets):
        """``(carry [B, H], world_state [B, S], resets [B]) -> (carry, value [B])``; resets act before the step."""
        self._check(carry, world_state, resets, time_axis=False)
        gates = self.model.apply(params, world_state, method=_CriticModel.input_gates)
        kernel, bias = self.model.apply(params, method=_CriticModel.recurrent_weights)
        new_carry = gru_recurrence(kernel, bias, reset_carry(carry, jnp.asarray(resets)), gates)
        return new_carry, self.model.apply(params, new_carry, method=_CriticModel.decode)

    def unroll(self, params, carry, world_state, resets):
        """``(carry [B, H], world_state [T, B, S], resets [T, B]) -> (final carry, values [T, B])``."""
        self._check(carry, world_state, resets, time_axis=True)
        gates = self.model.apply(params, world_state, method=_CriticModel.input_gates)
        kernel, bias = self.model.apply(params, method=_CriticModel.recurrent_weights)
        final_carry, carries = scan_gru(kernel, bias, carry, gates, jnp.asarray(resets))
        return final_carry, self.model.apply(params, carries, method=_CriticModel.decode)


def make_critic(config: Union[CriticConfig, AgentNetworkConfig], state_dim: int) -> Critic:
    """Builds the critic. An :class:`AgentNetworkConfig` (the actor's) gives the reference critic of that run."""
    if isinstance(config, AgentNetworkConfig):
        config = reference_critic_config(config)
    if not isinstance(config, CriticConfig):
        raise ValueError(f"config must be a CriticConfig or AgentNetworkConfig, got {type(config).__name__}")
    if not isinstance(state_dim, int) or state_dim < 1:
        raise ValueError(f"state_dim={state_dim!r} must be an int >= 1")
    return Critic(config, state_dim)
