"""The task contract shared by every cashmarl environment (see docs/architecture.md).

Our tasks speak JaxMARL's ``MultiAgentEnv`` contract (dict observations/actions keyed by ``agent_i``, a
``"__all__"`` done, auto-reset in ``step``) without depending on ``jaxmarl``: robot capabilities live in the
env *state* so they can change during an episode, and reach a policy as named inputs, never by slicing an
observation vector.
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct


@struct.dataclass
class PolicyInputs:
    """What a policy needs per robot, with a leading agent axis ``[N, ...]`` (more leading axes under vmap).

    Attributes:
      observation: ``[N, D_task]`` task observation, without any capability entries.
      capabilities: ``[N, m]`` each robot's own capabilities, in the task's ``capability_names`` order.
      teammate_capabilities: ``[N, K, m]`` the capabilities of the K teammates robot i observes, in the order in
        which they appear in its observation (cyclic ``i+1, i+2, ...`` or nearest-first for k-NN observations).
    """

    observation: jnp.ndarray
    capabilities: jnp.ndarray
    teammate_capabilities: jnp.ndarray
