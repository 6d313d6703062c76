"""cashmarl.tasks: JAX multi-robot tasks with capabilities in the state (JaxMARL ``MultiAgentEnv`` contract).

``make(name, teams=..., **options)`` builds a registered task (``"firefighting"``, ``"mining"``, or one added with
``register_task``); ``expert_policy(name)`` gives its hand-coded expert. See docs/tasks.md for observation layouts
and docs/architecture.md ("Task registry") for adding a task.
"""

from cashmarl.tasks.base import CapabilityEnv, PolicyInputs
from cashmarl.tasks.firefighting import Firefighting, FirefightingState
from cashmarl.tasks.mining import Mining, MiningState
from cashmarl.tasks.registry import TaskEntry, expert_policy, make, register_task, task_entry, task_names
from cashmarl.tasks.spaces import Box, Discrete

__all__ = [
    "Box",
    "CapabilityEnv",
    "Discrete",
    "Firefighting",
    "FirefightingState",
    "Mining",
    "MiningState",
    "PolicyInputs",
    "TaskEntry",
    "expert_policy",
    "make",
    "register_task",
    "task_entry",
    "task_names",
]
