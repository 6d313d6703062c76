"""cashmarl: Capability-Aware Shared Hypernetworks for heterogeneous multi-robot coordination, in JAX.

References:
  Fu, Jain et al., "Capability-Aware Shared Hypernetworks for Flexible Heterogeneous Multi-Robot
  Coordination", CoRL 2025.
"""

__version__ = "0.1.0"


def make(name, teams="train", **options):
    """Builds a task environment; see :func:`cashmarl.tasks.registry.make`."""
    from cashmarl.tasks.registry import make as _make

    return _make(name, teams=teams, **options)


def expert_policy(name, **options):
    """Returns the jit-able expert ``policy(key, state) -> {agent: action}`` of a task."""
    from cashmarl.tasks.registry import expert_policy as _expert_policy

    return _expert_policy(name, **options)


def register_task(name, env_class=None, **fields):
    """Registers a task so that every algorithm, ``cashmarl eval`` and ``cashmarl render`` accept it; see
    :func:`cashmarl.tasks.registry.register_task` and docs/architecture.md ("Task registry")."""
    from cashmarl.tasks.registry import register_task as _register_task

    return _register_task(name, env_class, **fields)


def load_policy(run_dir, **options):
    """Loads a trained run's greedy policy; see :func:`cashmarl.evaluation.evaluate.load_policy`."""
    from cashmarl.evaluation.evaluate import load_policy as _load_policy

    return _load_policy(run_dir, **options)


__all__ = ["make", "expert_policy", "register_task", "load_policy", "__version__"]
