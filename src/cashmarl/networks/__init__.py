"""cashmarl.networks: CASH and the baseline policies, the MAPPO critic and the QMIX mixer (Flax).

See docs/networks.md and docs/architecture.md ("Network contract").
"""

from cashmarl.networks.agents import (
    AgentNetwork,
    AgentNetworkConfig,
    Architecture,
    InputSpec,
    make_agent_network,
)
from cashmarl.networks.critic import Critic, CriticConfig, make_critic, reference_critic_config
from cashmarl.networks.gru import GRU, gru_recurrence, scan_gru
from cashmarl.networks.hyper import HyperAdapter, HyperNetwork, generated_dense
from cashmarl.networks.mixer import QMixer
from cashmarl.networks.params import agent_param_count, count_params, critic_param_count, mixer_param_count

__all__ = [
    "AgentNetwork",
    "AgentNetworkConfig",
    "Architecture",
    "InputSpec",
    "make_agent_network",
    "Critic",
    "CriticConfig",
    "make_critic",
    "reference_critic_config",
    "GRU",
    "gru_recurrence",
    "scan_gru",
    "HyperAdapter",
    "HyperNetwork",
    "generated_dense",
    "QMixer",
    "agent_param_count",
    "count_params",
    "critic_param_count",
    "mixer_param_count",
]
