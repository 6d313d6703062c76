"""The one episode rollout and greedy evaluation of cashmarl, shared by every algorithm and ``cashmarl eval``.

Everything is ``lax.scan`` over the episode's steps and ``vmap`` over episodes, so a whole evaluation is one jit-able
function (and vmaps over seeds). The task metrics come from the env's ``info`` (the tasks own their definitions):
``success``, ``fires_extinguished`` (Firefighting), ``makespan`` (Mining) are read at the episode's last step; the
team return is the sum of every robot's reward over the episode (no 1/N scaling, unlike the reference's MAPPO log).

A *policy* here is a :class:`Policy`: ``init_carry(batch_shape)`` and
``act(params, carry, inputs, resets, key) -> (carry, actions [B, N])``, where ``inputs`` is the env's
:class:`~cashmarl.tasks.base.PolicyInputs` batched ``[B, N, ...]`` and ``resets [B]`` marks episode starts (the
carry is zeroed before the step, as in the networks' ``step``).

The paper's evaluation protocol (docs/evaluation.md): greedy test rollouts, 32 episodes × 50 steps; team return,
success, fraction of fires extinguished, makespan.
"""

from __future__ import annotations

import functools
from typing import Any, Callable, NamedTuple

import chex
import jax
import jax.numpy as jnp
from flax import struct

from cashmarl.tasks.base import PolicyInputs
from cashmarl.training import snd as snd_lib


class Policy(NamedTuple):
    """How to act: a recurrent policy as two pure functions (see the module docstring), and optionally its
    randomness: ``randomness(key) -> draw`` for one step, which :func:`rollout_episodes` draws for every step before
    the loop (:func:`play`'s ``act_randomness``); ``act`` then receives the draw in place of its key."""

    init_carry: Callable[[tuple[int, ...]], Any]
    act: Callable[[Any, Any, PolicyInputs, jax.Array, jax.Array], tuple[Any, jax.Array]]
    randomness: Callable[[jax.Array], Any] | None = None


def greedy_policy(network) -> Policy:
    """Greedy (argmax) acting with an agent network from ``cashmarl.networks``: argmax Q for a ``"q"`` head, the
    mode of the action distribution for a ``"logits"`` head."""

    def act(params, carry, inputs, resets, key):
        del key
        carry, out = network.step(params, carry, inputs, resets)
        return carry, jnp.argmax(out, axis=-1).astype(jnp.int32)

    return Policy(init_carry=network.initial_carry, act=act)


@struct.dataclass
class Episodes:
    """A batch of whole episodes, time-major: ``[T, E, ...]``.

    Attributes:
      inputs: the policy inputs the robots acted on at each step (``[T, E, N, ...]`` per field).
      actions: ``[T, E, N]`` int32 actions taken.
      team_rewards: ``[T, E]`` reward summed over robots.
      dones: ``[T, E]`` true on the episode's last transition.
      final_info: the env's ``info`` at the last step, per episode ``[E]`` (task metrics of the episode).
    """

    inputs: PolicyInputs
    actions: jax.Array
    team_rewards: jax.Array
    dones: jax.Array
    final_info: dict


def _broadcast_teams(teams, episodes: int, num_agents: int, num_capabilities: int):
    teams = jnp.asarray(teams, jnp.float32)
    if teams.ndim == 2:
        teams = jnp.broadcast_to(teams, (episodes, *teams.shape))
    chex.assert_shape(teams, (episodes, num_agents, num_capabilities))
    return teams


@struct.dataclass
class Transition:
    """One step of :func:`play` for ``E`` parallel episodes, time-major once stacked (``[T, E, ...]``), in the spirit
    of PureJaxRL's ``Transition``.

    Attributes:
      inputs: the policy inputs acted on (``[E, N, ...]`` per field); None when not kept.
      resets: ``[E]`` this step started an episode (the carry was zeroed before it).
      actions: ``[E, N]`` int32 actions taken.
      rewards: ``[E, N]`` each robot's reward.
      team_rewards: ``[E]`` reward summed over robots.
      dones: ``[E]`` the episode ended with this step.
      info: the env's per-env metrics of the step.
      extras: whatever the acting function returned besides carry and actions (log-probabilities, values, labels…).
    """

    inputs: Any
    resets: jax.Array
    actions: jax.Array
    rewards: jax.Array
    team_rewards: jax.Array
    dones: jax.Array
    info: dict
    extras: Any


def _split_act_env(step_key):
    key_act, key_env = jax.random.split(step_key)
    return key_act, key_env


def play(env, act, carry, key, episodes: int, teams=None, *, length: int | None = None, keep_inputs: bool = True,
         split_step_key: Callable = _split_act_env, start=None, auto_reset: bool = False,
         reset_states: Callable | None = None, act_randomness: Callable | None = None):
    """The one episode loop of cashmarl: ``episodes`` whole episodes in parallel, ``length`` steps each.

    Evaluation, QMIX's episodes, MAPPO's windows (whole episodes, or windows that cross episodes) and DAgger's
    labelled episodes all run through it; they differ only in ``act`` and in where the loop starts and ends.

    Args:
      env: a :class:`~cashmarl.tasks.base.CapabilityEnv`.
      act: ``act(carry, states, inputs, resets, key) -> (carry, actions [E, N], extras)`` with ``states`` the env
        states (``[E, ...]``; the experts read them), ``inputs`` their :class:`PolicyInputs` and ``resets [E]`` the
        episode starts (zero a recurrent carry before the step).
      carry: the acting function's carry at the first step (e.g. ``network.initial_carry((E,))``, or None).
      key: PRNG key for resets, the env and ``act``.
      episodes: ``E``.
      teams: None to draw every episode's team from ``env.teams``; else ``[N, m]`` (one team for all episodes) or
        ``[E, N, m]`` explicit teams.
      length: steps per episode (default ``env.max_steps``), or of the window with ``auto_reset``. Without
        ``auto_reset`` the loop uses ``step_env``: every episode ends on its last step, so an auto-reset would be
        wasted work.
      keep_inputs: record every step's policy inputs (evaluation passes False).
      split_step_key: ``step_key -> (act key, env key[, reset key])``; the default splits in two (algorithms that
        drew more keys per step before the loop was shared pass their split, so their numbers stay the same). The
        third key, needed with ``reset_states``, is what ``reset_states`` draws the fresh episodes with.
      start: None to reset first; else ``(env states [E, ...], resets [E])`` to go on from where an earlier window
        stopped (``resets``: which envs start an episode at the first step). No reset is drawn, so the whole
        ``key`` goes to the steps (and ``teams`` must be None: the states already hold their teams).
      auto_reset: step with ``env.step`` (an episode that ends is replaced by a fresh one, which the next step
        marks in ``resets``) instead of ``env.step_env``; for windows that cross episode boundaries.
      reset_states: with ``auto_reset``, ``reset_key -> env states [E, ...]`` that ended episodes restart from
        (e.g. a seed's fixed team); None = ``env.step``'s own reset.
      act_randomness: ``act key -> draw`` (e.g. the Gumbel noise of a categorical sample): the acting function's
        random numbers, drawn for every step at once before the loop; ``act`` then receives each step's draw in
        place of its key. The same numbers as drawing them inside ``act`` from the same key.

    Every step's keys (``split_step_key``, the per-env step keys) are also split for all steps at once before the
    loop: the same keys as splitting them step by step (a batched threefry computes each key as the one-key call
    does), without a PRNG loop per step (on CPU each threefry call is a small while loop; issue 16).

    Returns:
      ``(final carry, final env states [E, ...], Transition [T, E, ...])``.
    """
    if reset_states is not None and not auto_reset:
        raise ValueError("reset_states needs auto_reset=True (without it no episode is reset during the loop)")
    if start is not None and teams is not None:
        raise ValueError("give teams or start, not both: a window that goes on keeps the teams of its states")
    if start is None:
        key_reset, key_steps = jax.random.split(key)
        reset_keys = jax.random.split(key_reset, episodes)
        if teams is None:
            _, state = jax.vmap(env.reset)(reset_keys)
        else:
            teams = _broadcast_teams(teams, episodes, env.num_agents, env.num_capabilities)
            _, state = jax.vmap(env.reset_to_team)(reset_keys, teams)
        first_resets = jnp.ones((episodes,), bool)
    else:
        state, first_resets = start
        key_steps = key
        chex.assert_shape(first_resets, (episodes,))

    def one_step(loop, step_keys):
        state, carry, resets = loop
        act_key, env_keys, key_reset = step_keys
        inputs = jax.vmap(env.policy_inputs)(state)
        carry, actions, extras = act(carry, state, inputs, resets, act_key)
        chex.assert_shape(actions, (episodes, env.num_agents))
        if not auto_reset:
            _, state, rewards, dones, info = jax.vmap(env.step_env)(env_keys, state, actions)
        elif reset_states is None:
            _, state, rewards, dones, info = jax.vmap(env.step)(env_keys, state, actions)
        else:
            fresh = reset_states(key_reset[0])
            _, state, rewards, dones, info = jax.vmap(env.step)(env_keys, state, actions, fresh)
        transition = Transition(
            inputs=inputs if keep_inputs else None,
            resets=resets,
            actions=actions,
            rewards=jnp.stack([rewards[agent] for agent in env.agents], axis=-1),
            team_rewards=sum(rewards[agent] for agent in env.agents),
            dones=dones["__all__"],
            info=info,
            extras=extras,
        )
        next_resets = dones["__all__"] if auto_reset else jnp.zeros((episodes,), bool)
        return (state, carry, next_resets), transition

    steps = env.max_steps if length is None else length
    key_act, key_env, *key_reset = jax.vmap(split_step_key)(jax.random.split(key_steps, steps))  # [T] each
    env_keys = jax.vmap(lambda k: jax.random.split(k, episodes))(key_env)  # [T, E]
    act_keys = key_act if act_randomness is None else jax.vmap(act_randomness)(key_act)
    (state, carry, _), transitions = jax.lax.scan(
        one_step, (state, carry, first_resets), (act_keys, env_keys, key_reset)
    )
    return carry, state, transitions


def rollout_episodes(
    env, policy: Policy, params, key, episodes: int, teams=None, keep_inputs: bool = True
) -> Episodes:
    """Plays ``episodes`` full episodes (``env.max_steps`` steps each) in parallel with ``policy`` (:func:`play`).

    Args:
      env: a :class:`~cashmarl.tasks.base.CapabilityEnv`.
      policy: how to act (greedy or exploring; an exploring ``act`` uses its ``key``).
      params: the policy's parameters.
      key: PRNG key for resets, the env and the policy.
      episodes: number of parallel episodes ``E``.
      teams: None to draw every episode's team from ``env.teams``; else ``[N, m]`` (the same team for all episodes)
        or ``[E, N, m]`` explicit teams.
      keep_inputs: also return every step's policy inputs (needed for replay; evaluation passes False).

    Returns:
      :class:`Episodes`, ``inputs`` left None when ``keep_inputs`` is False.
    """

    def act(carry, states, inputs, resets, key):
        del states
        carry, actions = policy.act(params, carry, inputs, resets, key)
        return carry, actions, None

    _, _, played = play(env, act, policy.init_carry((episodes,)), key, episodes, teams=teams,
                        keep_inputs=keep_inputs, act_randomness=policy.randomness)
    final_info = jax.tree.map(lambda x: x[-1], played.info)
    return Episodes(inputs=played.inputs, actions=played.actions, team_rewards=played.team_rewards,
                    dones=played.dones, final_info=final_info)


def episode_metrics(episodes: Episodes) -> dict[str, jax.Array]:
    """Per-episode metrics ``[E]``: ``team_return`` plus every key of the final ``info`` (as float32)."""
    metrics = {"team_return": episodes.team_rewards.sum(axis=0)}
    for name, value in episodes.final_info.items():
        metrics[name] = jnp.asarray(value, jnp.float32)
    return metrics


def evaluate(env, policy: Policy, params, key, teams=None, episodes: int = 32) -> dict[str, jax.Array]:
    """Greedy evaluation: means over ``episodes`` episodes of ``team_return``, ``success`` and the task metrics.

    ``teams`` as in :func:`rollout_episodes` (None: the env's own team distribution, e.g. the test teams of an env
    made with ``teams="test"``). jit- and vmap-able (vmap over ``params``/``key`` for seeds).
    """
    rolled = rollout_episodes(env, policy, params, key, episodes, teams=teams, keep_inputs=False)
    return {name: value.mean() for name, value in episode_metrics(rolled).items()}


def make_id_ood_evaluator(train_env, test_env, policy: Policy, episodes: int, validation_env=None,
                          snd_network=None) -> Callable:
    """``evaluate(params, key, train_team=None) -> {"eval_id/<metric>": …, "eval_ood/<metric>": …}``.

    In-distribution (ID) = the training teams (or the seed's fixed ``train_team [N, m]``), out-of-distribution (OOD)
    = the test teams, from the same trained parameters (the reference code needed separate runs; docs/deviations.md).
    With ``validation_env`` (``task.validation_teams``) a third set adds ``"eval_val/<metric>"``: the teams that
    checkpoints and settings are chosen on. All envs must be the same task with the same options except their team
    sets (as made by :func:`make_task_envs`): every set then runs in **one** batch of ``episodes`` per set on
    ``train_env`` with explicit teams — one rollout to compile instead of two or three. With ``snd_network`` (the
    agent network ``policy`` acts with) every set also reports ``<prefix>/snd``, the SND of its own episodes
    (:func:`cashmarl.training.snd.network_snd`).
    """
    others = {"eval_ood": test_env}
    if validation_env is not None:
        others["eval_val"] = validation_env
    for env in others.values():
        if (train_env.num_agents, train_env.num_capabilities) != (env.num_agents, env.num_capabilities):
            raise ValueError(
                f"train and evaluation envs differ in team shape: {train_env.num_agents}x"
                f"{train_env.num_capabilities} vs {env.num_agents}x{env.num_capabilities}"
            )

    def evaluate_id_ood(params, key, train_team=None):
        key_id, key_ood, key_rollout = jax.random.split(key, 3)
        set_keys = [key_ood, jax.random.fold_in(key_ood, 1)][:len(others)]  # ID/OOD keys as without validation
        if train_team is None:
            id_teams = jax.vmap(train_env.teams.sample)(jax.random.split(key_id, episodes))
        else:
            id_teams = _broadcast_teams(train_team, episodes, train_env.num_agents, train_env.num_capabilities)
        teams = [id_teams] + [jax.vmap(env.teams.sample)(jax.random.split(set_key, episodes))
                              for env, set_key in zip(others.values(), set_keys)]
        rolled = rollout_episodes(train_env, policy, params, key_rollout, len(teams) * episodes,
                                  teams=jnp.concatenate(teams, axis=0), keep_inputs=snd_network is not None)
        metrics = episode_metrics(rolled)
        out = {}
        for position, prefix in enumerate(["eval_id", *others]):
            window = slice(position * episodes, (position + 1) * episodes)
            for name, value in metrics.items():
                out[f"{prefix}/{name}"] = value[window].mean()
            if snd_network is not None:
                set_inputs = jax.tree.map(lambda x: x[:, window], rolled.inputs)  # [T, E_total, ...] -> this set
                out[f"{prefix}/snd"] = snd_lib.network_snd(snd_network, params, set_inputs)[0]
        return out

    return evaluate_id_ood


def config_evaluator(config, train_env, test_env, network, episodes: int | None = None) -> Callable:
    """:func:`make_id_ood_evaluator` of a ``TrainConfig``: greedy acting with agent ``network``, ``episodes`` (default
    ``run.eval_episodes``) per team set, the validation teams of ``task.validation_teams`` and SND when
    ``run.eval_snd``. What every algorithm's ``evaluate`` runs."""
    return make_id_ood_evaluator(
        train_env, test_env, greedy_policy(network), episodes or config.run.eval_episodes,
        validation_env=validation_env(config.task), snd_network=network if config.run.eval_snd else None,
    )


def global_state_from_inputs(inputs: PolicyInputs) -> jax.Array:
    """The mixer/critic state ``[..., S]`` from policy inputs ``[..., N, ...]``: the same concatenation as
    ``env.global_state`` (over agents of observation, capabilities, teammate capabilities), so replay buffers need
    not store it twice."""
    lead = inputs.observation.shape[:-2]
    num_agents = inputs.observation.shape[-2]
    per_agent = jnp.concatenate(
        [
            inputs.observation,
            inputs.capabilities,
            inputs.teammate_capabilities.reshape(*lead, num_agents, -1),
        ],
        axis=-1,
    )
    return per_agent.reshape(*lead, -1)


def make_task_envs(task_config, **options):
    """The (training-team env, test-team env) pair of a :class:`~cashmarl.training.config.TaskConfig`.

    Cached per (task config, options): algorithms built for one task share env objects, so programs compiled with an
    env as a static argument (e.g. DAgger's initial expert data) are reused.
    """
    return _task_envs(task_config, tuple(sorted(options.items())))


@functools.lru_cache(maxsize=16)
def _task_envs(task_config, options: tuple):
    from cashmarl.tasks.registry import make

    kwargs = _env_options(task_config, options)
    train_env = make(task_config.name, teams=task_config.train_teams, **kwargs)
    test_env = make(task_config.name, teams=task_config.test_teams, **kwargs)
    return train_env, test_env


def validation_env(task_config, **options):
    """The env of ``task_config.validation_teams`` (same task and options as :func:`make_task_envs`), or None."""
    if not task_config.validation_teams:
        return None
    return _validation_env(task_config, tuple(sorted(options.items())))


@functools.lru_cache(maxsize=16)
def _validation_env(task_config, options: tuple):
    from cashmarl.tasks.registry import make

    return make(task_config.name, teams=task_config.validation_teams, **_env_options(task_config, options))


def _env_options(task_config, options: tuple) -> dict:
    kwargs = dict(options)
    if task_config.num_agents is not None:
        kwargs["num_agents"] = task_config.num_agents
    if task_config.neighbours is not None:
        kwargs["neighbours"] = task_config.neighbours
    return kwargs
