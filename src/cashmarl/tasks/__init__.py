"""cashmarl.tasks: JAX multi-robot tasks with capabilities in the state (JaxMARL ``MultiAgentEnv`` contract).

``make(name, teams=..., **options)`` builds ``"firefighting"`` or ``"mining"``; ``expert_policy(name)`` gives the
hand-coded experts. See docs/tasks.md for observation layouts.
"""

from cashmarl.tasks.base import CapabilityEnv, PolicyInputs
from cashmarl.tasks.firefighting import Firefighting, FirefightingState
from cashmarl.tasks.mining import Mining, MiningState
from cashmarl.tasks.registry import TASKS, expert_policy, make
from cashmarl.tasks.spaces import Box, Discrete

__all__ = [
    "TASKS",
    "Box",
    "CapabilityEnv",
    "Discrete",
    "Firefighting",
    "FirefightingState",
    "Mining",
    "MiningState",
    "PolicyInputs",
    "expert_policy",
    "make",
]
