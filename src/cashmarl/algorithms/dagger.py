"""DAgger: imitation of a task's hand-coded expert, with the learner acting during data collection.

One DAgger *iteration* (the engine's update unit):

1. collect ``trajectories_per_iteration`` whole episodes in which, at every step and in every environment
   independently, all robots follow the expert with probability β and the current learner (greedy) otherwise;
2. label every visited state with the expert's action and append the episodes to a FIFO buffer of labelled
   trajectories (flashbax item buffer, one item = one whole episode);
3. take ``updates_per_iteration`` gradient steps, each on ``batch_size`` whole episodes sampled uniformly from the
   buffer; recurrent learners unroll every episode from a zero carry.

Before the first iteration the buffer is filled with ``initial_trajectories`` pure-expert episodes. β decays
linearly from ``beta`` over the iterations; ``beta_schedule="constant-1"`` keeps it at 1 (plain behaviour cloning,
which is what the reference code actually ran; docs/deviations.md, DAgger D1).

The learner's parameters and β are read from the train state *inside* the compiled iteration, so every iteration
collects with the current ones (the reference closed over them in a Python loop and ``lax.scan`` reused the first
trace: β stayed 1 and the acting parameters stayed the initial ones).

References:
  Ross, Gordon, Bagnell, "A Reduction of Imitation Learning and Structured Prediction to No-Regret Online
  Learning" (DAgger), AISTATS 2011.
  Fu, Jain et al., "Capability-Aware Shared Hypernetworks ...", CoRL 2025, appendix Table "Hyperparameters for
  DAgger"; the paper's reference code (GT-STAR-Lab/CASH) for what the table leaves open (docs/dagger.md).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Literal

import chex
import flashbax as fbx
import jax
import jax.numpy as jnp
import optax
from flax import struct

from cashmarl.networks import InputSpec, make_agent_network
from cashmarl.tasks.registry import task_entry
from cashmarl.training import config as config_lib
from cashmarl.training import optim, rollout, seeding
from cashmarl.training.config import agent_network_config
from cashmarl.training.engine import ProgramCache, jit_host

BETA_SCHEDULES = ("linear", "constant-1")
LOSSES = ("cross-entropy", "mse")


@dataclass(frozen=True)
class DAggerConfig:
    """DAgger hyperparameters (defaults = paper Table "Hyperparameters for DAgger"); counts are trajectories."""

    iterations: int = 10
    """DAgger iterations (collect, aggregate, train); paper 10."""
    initial_trajectories: int = 1000
    """Pure-expert episodes put in the buffer before the first iteration; paper 1000 (counted as episodes, see
    counts_per_env)."""
    trajectories_per_iteration: int = 1000
    """Episodes collected with the β-mixture in every iteration; paper 1000 (counted as episodes)."""
    counts_per_env: bool = False
    """Reference semantics of the two counts above: they count collection rounds over num_envs parallel envs, so
    the reference collected num_envs x 1000 = 4000 episodes per phase (docs/dagger.md). False = count episodes."""
    num_envs: int = 4
    """Parallel environments during collection (reference 4); the episode counts must be multiples of it."""
    buffer_size: int = 10_000
    """Capacity of the FIFO buffer, in episodes (reference 10,000); the oldest episodes are evicted first."""
    updates_per_iteration: int = 100
    """Gradient steps per iteration; paper 100."""
    batch_size: int = 64
    """Whole episodes per gradient step; paper 64 (x 50 steps x N robots labelled states)."""
    beta: float = 1.0
    """β of the first iteration: the probability that an environment follows the expert at a step; paper 1.0."""
    beta_schedule: Literal["linear", "constant-1"] = "linear"
    """'linear': β_k = beta * (1 - k / iterations) for iteration k = 0..iterations-1 (paper "Beta linear decay:
    True"); 'constant-1': β = 1 in every iteration, i.e. behaviour cloning (what the reference ran; deviations D1)."""
    loss: Literal["cross-entropy", "mse"] = "cross-entropy"
    """'cross-entropy' on the expert action (default); 'mse': mean squared error between the raw outputs and the
    one-hot expert action, averaged over every element (the reference's loss; docs/deviations.md, DAgger D3)."""
    lr: float = 1e-4
    """AdamW learning rate (paper 1e-4, no decay)."""
    lr_linear_decay: bool = False
    """Decay the learning rate linearly from ``lr`` to 0 over all ``iterations x updates_per_iteration`` gradient
    steps (QMIX's ``lr_linear_decay``); False = constant, the paper's."""
    param_ema: float = 0.0
    """Decay of an exponential moving average of the parameters over gradient steps (``optax.ema``, bias-corrected);
    the average is the policy that collects, is evaluated, selected and kept. 0 = off (the paper's: the last
    parameters). E.g. 0.99 averages over about the last 100 gradient steps."""
    adam_eps: float = 1e-3
    """AdamW epsilon (paper 0.001)."""
    weight_decay: float = 0.0
    """AdamW weight decay (paper 0)."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip (paper 1)."""
    reference_expert: bool = False
    """Imitate the reference code's expert (the task's ``reference_expert_options``; Firefighting: only set partitions
    of the robots, docs/deviations.md, experts); False = our expert (Firefighting: every robot-to-fire assignment)."""
    expert_tie_break: str = ""
    """The expert's rule among equally good plans (its ``tie_break`` option; docs/tasks.md, "Expert policies"):
    Firefighting 'arrival' or 'index', Mining 'index' or 'capacity'. '' = the expert's own default (Firefighting
    'arrival', Mining 'index'; with ``reference_expert`` the reference's 'index'); a value given here wins over
    ``reference_expert``'s. The Robotarium experts have no ties to break, so they take none."""


# ----------------------------------------------------------------------------------------------------------------
# Kernels


def beta_at(config: DAggerConfig, iteration) -> jax.Array:
    """β used for collection in ``iteration`` (0-based; traced or static).

    'linear' reaches ``beta / iterations`` in the last iteration, so every iteration still contains some expert
    steps; the reference's coded rule ``β ← β(1 − k/10)`` was multiplicative (deviations D2) and never ran.
    """
    iteration = jnp.asarray(iteration, jnp.float32)
    if config.beta_schedule == "constant-1":
        return jnp.ones_like(iteration)
    if config.beta_schedule == "linear":
        return jnp.clip(config.beta * (1.0 - iteration / config.iterations), 0.0, 1.0)
    raise ValueError(f"beta_schedule {config.beta_schedule!r} is not allowed; choose one of {BETA_SCHEDULES}")


def mix_actions(key, beta, expert_actions, learner_actions):
    """The reference's mixing rule: per environment, all robots take the expert action with probability β.

    Args:
      key: PRNG key.
      beta: scalar probability of following the expert.
      expert_actions, learner_actions: ``[E, N]`` int actions of E environments.

    Returns:
      ``(actions [E, N], learner_acted [E] bool)``.
    """
    chex.assert_equal_shape((expert_actions, learner_actions))
    chex.assert_rank(expert_actions, 2)
    follow_expert = jax.random.uniform(key, expert_actions.shape[:1]) < beta
    actions = jnp.where(follow_expert[:, None], expert_actions, learner_actions)
    return actions, ~follow_expert


def imitation_loss(outputs, expert_actions, kind: str = "cross-entropy"):
    """Mean imitation loss of network ``outputs [..., A]`` against integer ``expert_actions [...]``.

    'cross-entropy': mean over labelled states of ``-log softmax(outputs)[a*]``.
    'mse': ``mean((outputs - onehot(a*))^2)`` over states *and* actions (the reference code's loss).
    """
    chex.assert_equal_shape_prefix((outputs, expert_actions), expert_actions.ndim)
    chex.assert_rank(outputs, expert_actions.ndim + 1)
    if kind == "cross-entropy":
        return optax.softmax_cross_entropy_with_integer_labels(outputs, expert_actions).mean()
    if kind == "mse":
        one_hot = jax.nn.one_hot(expert_actions, outputs.shape[-1], dtype=outputs.dtype)
        return jnp.mean((outputs - one_hot) ** 2)
    raise ValueError(f"loss {kind!r} is not allowed; choose one of {LOSSES}")


@struct.dataclass
class LabelledTrajectory:
    """One whole episode of policy inputs with the expert's labels (leading axes ``[..., T]``).

    Attributes:
      inputs: :class:`~cashmarl.tasks.base.PolicyInputs` ``[..., T, N, ...]`` seen by the learner.
      expert_actions: ``[..., T, N]`` int32 the expert's action in every visited state (the label).
      actions: ``[..., T, N]`` int32 the actions actually executed (expert's or learner's).
      learner_acted: ``[..., T]`` bool whether the learner chose the step's actions (β-mixture provenance).
    """

    inputs: Any
    expert_actions: jax.Array
    actions: jax.Array
    learner_acted: jax.Array


def make_buffer(capacity: int, batch_size: int):
    """A FIFO buffer of whole episodes (flashbax item buffer: items are trajectories, sampled uniformly)."""
    return fbx.make_item_buffer(
        max_length=capacity, min_length=1, sample_batch_size=batch_size, add_sequences=True, add_batches=False
    )


def episode_length(env) -> int:
    """Steps per episode (``max_steps``; one more with the reference's late episode end, docs/deviations.md)."""
    return env.max_steps + int(getattr(env, "reference_episode_end", False))


def expert_action_array(env, expert, keys, states):
    """The expert's actions ``[E, N]`` int32 in E environment states (``expert(key, state) -> {agent: action}``)."""
    actions = jax.vmap(expert)(keys, states)
    return jnp.stack([jnp.asarray(actions[a]).reshape(-1) for a in env.agents], axis=-1).astype(jnp.int32)


def _split_dagger_step_key(step_key):
    expert_key, mix_key, env_key = jax.random.split(step_key, 3)
    return (expert_key, mix_key), env_key


def collect(env, expert, network, params, beta, key, *, num_envs: int, num_rounds: int, learner_acts: bool = True,
            team=None):
    """Rolls out ``num_rounds x num_envs`` whole episodes with the β-mixture of expert and greedy learner.

    Every visited state is labelled with the expert's action. ``learner_acts=False`` (a static switch for pure
    expert collection: the initial data and behaviour cloning) skips the learner's forward pass entirely. ``team``
    (``[N, m]``) plays every episode with one fixed team; None draws teams from ``env.teams``. Each round is one
    :func:`cashmarl.training.rollout.play` of ``num_envs`` episodes.

    Returns:
      ``(trajectories, stats)``: a :class:`LabelledTrajectory` ``[num_rounds * num_envs, T, ...]`` and a dict of
      per-episode ``team_return [M]`` and ``success [M]`` (the training episodes' own metrics, docs/dagger.md).
    """
    length = episode_length(env)

    def act(carry, states, inputs, resets, keys):
        expert_key, mix_key = keys
        expert_actions = expert_action_array(env, expert, jax.random.split(expert_key, num_envs), states)
        if learner_acts:
            carry, outputs = network.step(params, carry, inputs, resets)  # the carry starts at zero each round
            learner_actions = jnp.argmax(outputs, axis=-1).astype(jnp.int32)
            actions, learner_acted = mix_actions(mix_key, beta, expert_actions, learner_actions)
        else:
            actions, learner_acted = expert_actions, jnp.zeros((num_envs,), bool)
        return carry, actions, {"expert_actions": expert_actions, "learner_acted": learner_acted}

    def one_round(_, round_key):
        carry = network.initial_carry((num_envs,)) if learner_acts else None
        _, _, played = rollout.play(env, act, carry, round_key, num_envs, teams=team, length=length,
                                    split_step_key=_split_dagger_step_key)
        records = LabelledTrajectory(played.inputs, played.extras["expert_actions"], played.actions,
                                     played.extras["learner_acted"])
        # [T, E, ...] -> [E, T, ...]: an item of the buffer is one environment's whole episode.
        records = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), records)
        return None, (records, played.team_rewards.sum(0), played.info["success"][-1])

    _, (records, returns, successes) = jax.lax.scan(one_round, None, jax.random.split(key, num_rounds))
    flatten = lambda x: x.reshape((num_rounds * num_envs, *x.shape[2:]))  # noqa: E731
    trajectories = jax.tree.map(flatten, records)
    return trajectories, {"team_return": flatten(returns), "success": flatten(successes)}


def time_major(trajectories: LabelledTrajectory) -> LabelledTrajectory:
    """``[B, T, ...]`` -> ``[T, B, ...]`` (the networks' unroll layout)."""
    return jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), trajectories)


def learner_outputs(network, params, trajectories: LabelledTrajectory):
    """The learner's outputs ``[B, T, N, A]`` on whole episodes ``[B, T, ...]``, unrolled from a zero carry."""
    batch, length = trajectories.expert_actions.shape[:2]
    resets = jnp.zeros((length, batch), bool).at[0].set(True)
    _, outputs = network.unroll(params, network.initial_carry((batch,)), time_major(trajectories).inputs, resets)
    return jnp.swapaxes(outputs, 0, 1)


# ----------------------------------------------------------------------------------------------------------------
# The algorithm on the shared engine


def _rounds(config: DAggerConfig, episodes: int, name: str) -> int:
    """Collection rounds (one episode in each of ``num_envs`` envs) for an episode count of the config."""
    if config.counts_per_env:
        return episodes
    if episodes % config.num_envs:
        raise ValueError(
            f"algorithm.{name}={episodes} must be a multiple of algorithm.num_envs={config.num_envs} (episodes are "
            "collected num_envs at a time)"
        )
    return episodes // config.num_envs


def check_config(config: DAggerConfig) -> None:
    """Rejects impossible DAgger settings with a one-line ValueError."""
    for name in ("iterations", "initial_trajectories", "trajectories_per_iteration", "num_envs", "buffer_size",
                 "updates_per_iteration", "batch_size"):
        value = getattr(config, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"algorithm.{name} must be an integer >= 1, got {value!r}")
    if config.beta_schedule not in BETA_SCHEDULES:
        raise ValueError(f"algorithm.beta_schedule={config.beta_schedule!r} is not allowed; choose {BETA_SCHEDULES}")
    if config.loss not in LOSSES:
        raise ValueError(f"algorithm.loss={config.loss!r} is not allowed; choose one of {LOSSES}")
    if not 0.0 <= config.beta <= 1.0:
        raise ValueError(f"algorithm.beta must be in [0, 1], got {config.beta}")
    for name in ("lr", "adam_eps", "max_grad_norm"):
        if getattr(config, name) <= 0:
            raise ValueError(f"algorithm.{name} must be > 0, got {getattr(config, name)}")
    if config.weight_decay < 0:
        raise ValueError(f"algorithm.weight_decay must be >= 0, got {config.weight_decay}")
    if not 0.0 <= config.param_ema < 1.0:
        raise ValueError(f"algorithm.param_ema must be in [0, 1) (0 = off), got {config.param_ema}")
    if config.batch_size > config.buffer_size:
        raise ValueError(
            f"algorithm.batch_size={config.batch_size} exceeds algorithm.buffer_size={config.buffer_size}"
        )
    for name in ("initial_trajectories", "trajectories_per_iteration"):
        episodes = _rounds(config, getattr(config, name), name) * config.num_envs
        if episodes > config.buffer_size:
            raise ValueError(
                f"algorithm.{name} gives {episodes} episodes per phase, more than algorithm.buffer_size="
                f"{config.buffer_size}"
            )


@struct.dataclass
class DAggerState:
    """One seed's training state (everything a checkpoint needs to resume exactly).

    Attributes:
      params: the learner's parameters.
      opt_state: AdamW state.
      buffer: flashbax item-buffer state of :class:`LabelledTrajectory` episodes.
      iteration: int32, DAgger iterations completed (selects β).
      key: PRNG key of the training stream.
      team: ``[N, m]`` the seed's fixed team (``task.team_sampling="fixed-per-seed"``), else None.
      average: with ``algorithm.param_ema > 0``, ``(averaged parameters, optax.ema state)``; else None.
    """

    params: Any
    opt_state: Any
    buffer: Any
    iteration: jax.Array
    key: jax.Array
    team: Any = None
    average: Any = None


class DAgger:
    """DAgger for one :class:`~cashmarl.training.config.TrainConfig`; implements the engine's ``Algorithm`` protocol.

    One engine *update* is one whole DAgger iteration (collect with the β-mixture, aggregate, ``updates_per_iteration``
    gradient steps). Why not one gradient step per update with collection every N steps: the engine scans a
    ``vmap`` over seeds of ``update``, and a ``lax.cond`` whose predicate lives in the (batched) state becomes a
    ``select`` under ``vmap`` that runs the collection at every step. An iteration per update keeps every update the
    same work and lets β and the parameters enter the collection as traced state.

    Built from the config alone (:meth:`build`): the training (collection, ID evaluation) and test (OOD) envs of
    ``config.task``, the task's expert (its registry entry), the agent network of ``config.network`` and, with
    ``task.team_sampling="fixed-per-seed"``, seed i's fixed team :func:`cashmarl.training.seeding.seed_team`.
    """

    @classmethod
    def build(cls, config) -> "DAgger":
        """The algorithm protocol's constructor (the same for every algorithm)."""
        return cls(config)

    def __init__(self, config):
        self.config = config
        self.algo: DAggerConfig = config.algorithm
        self.programs = ProgramCache()  # the engine's compiled programs of this object
        algo = self.algo
        check_config(algo)
        self.env, self.test_env = rollout.make_task_envs(config.task)
        self.expert = expert_for(config.task.name, algo.reference_expert, algo.expert_tie_break)
        self.agent_network = make_agent_network(agent_network_config(config), InputSpec.from_env(self.env))
        self._init_params = jit_host(self.agent_network.init)  # one program, not hundreds of op-by-op kernels
        self.fixed_teams = config.task.team_sampling == "fixed-per-seed"
        self.episode_length = episode_length(self.env)
        self.rounds_per_iteration = _rounds(algo, algo.trajectories_per_iteration, "trajectories_per_iteration")
        self.episodes_per_iteration = self.rounds_per_iteration * algo.num_envs
        self.env_steps_per_update = self.episodes_per_iteration * self.episode_length
        # Behaviour cloning: every step follows the expert, so the learner's forward pass in collection is skipped.
        self.learner_acts = algo.beta_schedule != "constant-1"
        self.buffer = make_buffer(algo.buffer_size, algo.batch_size)
        learning_rate = (optax.linear_schedule(algo.lr, 0.0, algo.iterations * algo.updates_per_iteration)
                         if algo.lr_linear_decay else algo.lr)
        self.optimizer = optim.clipped(
            optax.adamw(learning_rate, eps=algo.adam_eps, weight_decay=algo.weight_decay), algo.max_grad_norm
        )
        self.averager = optax.ema(algo.param_ema, debias=True) if algo.param_ema > 0 else None
        self.greedy = rollout.greedy_policy(self.agent_network)
        self._evaluate = rollout.config_evaluator(config, self.env, self.test_env, self.agent_network)

    # ---- collection and learning
    def _collect(self, params, beta, key, rounds, learner_acts, team):
        return collect(self.env, self.expert, self.agent_network, params, beta, key, num_envs=self.algo.num_envs,
                       num_rounds=rounds, learner_acts=learner_acts, team=team)

    def loss(self, params, trajectories: LabelledTrajectory):
        """``(loss, accuracy)`` of the learner on whole labelled episodes ``[B, T, ...]``."""
        outputs = learner_outputs(self.agent_network, params, trajectories)
        loss = imitation_loss(outputs, trajectories.expert_actions, self.algo.loss)
        accuracy = jnp.mean(jnp.argmax(outputs, -1) == trajectories.expert_actions)
        return loss, accuracy

    def init(self, key, seed: int = 0) -> DAggerState:
        """Parameters, optimiser and a buffer holding the initial expert episodes of seed number ``seed`` (host
        side, never under vmap)."""
        team = seeding.seed_team(self.env.teams, self.config.run, seed) if self.fixed_teams else None
        key_params, key_data, key_train = jax.random.split(key, 3)
        params = self._init_params(key_params)  # outside vmap: orthogonal inits use QR (docs/architecture.md)
        buffer = _initial_buffer(self.env, self.expert, self.algo, key_data, team)
        average = None if self.averager is None else (params, self.averager.init(params))
        return DAggerState(params=params, opt_state=self.optimizer.init(params), buffer=buffer,
                           iteration=jnp.zeros((), jnp.int32), key=key_train, team=team, average=average)

    @staticmethod
    def acting_params(state: DAggerState):
        """The parameters of the policy (collection, evaluation, the kept policy): the average with
        ``algorithm.param_ema > 0``, else the last parameters."""
        return state.params if state.average is None else state.average[0]

    def team(self, state: DAggerState):
        """The seed's fixed training team ``[N, m]`` (``task.team_sampling="fixed-per-seed"``), else None."""
        return state.team

    def update(self, state: DAggerState):
        """One DAgger iteration with the *current* β and parameters (both read from the traced state)."""
        config = self.algo
        key, key_collect, key_train = jax.random.split(state.key, 3)
        beta = beta_at(config, state.iteration)
        trajectories, stats = self._collect(self.acting_params(state), beta, key_collect, self.rounds_per_iteration,
                                            self.learner_acts, state.team)
        buffer = self.buffer.add(state.buffer, trajectories)

        def gradient_step(carry, step_key):
            params, opt_state, average = carry
            batch = self.buffer.sample(buffer, step_key).experience
            (loss, accuracy), grads = jax.value_and_grad(self.loss, has_aux=True)(params, batch)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            params = optax.apply_updates(params, updates)
            if average is not None:  # optax.ema of the parameter sequence: returns the bias-corrected average
                average = self.averager.update(params, average[1])
            return (params, opt_state, average), (loss, accuracy)

        (params, opt_state, average), (losses, accuracies) = jax.lax.scan(
            gradient_step, (state.params, state.opt_state, state.average),
            jax.random.split(key_train, config.updates_per_iteration)
        )
        metrics = {
            "beta": beta,
            "learner_fraction": trajectories.learner_acted.mean(),
            "loss": losses.mean(),
            "final_loss": losses[-1],
            "accuracy": accuracies.mean(),
            "team_return": stats["team_return"].mean(),
            "success": stats["success"].astype(jnp.float32).mean(),
            "buffer_episodes": jnp.where(buffer.is_full, config.buffer_size, buffer.current_index).astype(jnp.float32),
        }
        new_state = state.replace(params=params, opt_state=opt_state, buffer=buffer, iteration=state.iteration + 1,
                                  key=key, average=average)
        return new_state, metrics

    def evaluate(self, state: DAggerState, key):
        """Greedy (argmax) evaluation on the training (ID) and test (OOD) teams."""
        return self._evaluate(self.acting_params(state), key, state.team)

    def policy(self):
        """``(params_of(train_state), greedy Policy)``: the averaged parameters with ``algorithm.param_ema > 0``."""
        return self.acting_params, self.greedy


@functools.partial(jax.jit, static_argnums=(0, 1, 2))
def _initial_buffer(env, expert, config: DAggerConfig, key, team):
    """A buffer holding ``initial_trajectories`` pure-expert episodes. Module-level and keyed on (env, expert,
    config) so DAgger instances that share them (e.g. architectures compared on one task) compile it once."""
    trajectories, _ = collect(env, expert, None, None, 1.0, key, num_envs=config.num_envs,
                              num_rounds=_rounds(config, config.initial_trajectories, "initial_trajectories"),
                              learner_acts=False, team=team)
    buffer = make_buffer(config.buffer_size, config.batch_size)
    return buffer.add(buffer.init(jax.tree.map(lambda x: x[0], trajectories)), trajectories)


# ----------------------------------------------------------------------------------------------------------------
# Presets, builder and registration

EPISODE_LENGTH = 50  # Firefighting's and Mining's max_steps; other tasks: task_entry(task).max_steps
# CPU preset widths: the paper's rule (RNN width = 2 x CASH width, hypernetwork = CASH width / 2) scaled down 64x,
# which keeps CASH at ~0.43 of the RNN baselines' parameters (paper: 40M / 100M = 0.40).
CPU_WIDTHS = {"cash": (32, 16), "rnn": (64, 16)}
CPU_ALGORITHM = dict(initial_trajectories=200, trajectories_per_iteration=200, num_envs=20, buffer_size=2000,
                     updates_per_iteration=100, batch_size=64, lr=3e-3)
# Per task, what seed ablations chose on top of the above (docs/learning.md): on Mining wider networks generalise to
# unseen teams (validation success 0.65 at 32/16, 0.84 at 128/64) and half the gradient steps per iteration more so
# (0.88, every seed >= 0.81; rows D1-D6); on Firefighting the wider learner with the arrival tie-break expert takes
# validation success from 0.44 to 0.76 at 50 updates per iteration and to 0.85 (every seed >= 0.78) at the default
# 100 (rows DF6-DF11). On both tasks the learner also collects every iteration's episodes itself (beta 0: the
# expert only labels, after the initial expert episodes): Mining validation success 0.78 -> 0.93, worst of 5 seeds
# 0.53 -> 0.91 (row D21); Firefighting 0.85 -> 0.97, worst 0.78 -> 0.95 (last policies, row DF16). The RNN
# baselines keep the paper's 2x CASH width.
_WIDE = {"cash": (128, 64), "rnn": (256, 64)}
CPU_TASK = {"mining": {"widths": _WIDE, "algorithm": dict(updates_per_iteration=50, beta=0.0)},
            "firefighting": {"widths": _WIDE, "algorithm": dict(beta=0.0)}}


def steps_per_iteration(config: DAggerConfig, episode_steps: int = EPISODE_LENGTH) -> int:
    """Env transitions one DAgger iteration collects (the engine's ``env_steps_per_update``)."""
    rounds = _rounds(config, config.trajectories_per_iteration, "trajectories_per_iteration")
    return rounds * config.num_envs * episode_steps


def _run_section(algorithm: DAggerConfig, task: str) -> dict:
    per_iteration = steps_per_iteration(algorithm, task_entry(task).max_steps)
    return {"total_timesteps": algorithm.iterations * per_iteration, "eval_interval": per_iteration,
            "checkpoint_interval": per_iteration, "eval_episodes": 32}


# Paper widths (appendix Table "Hyperparameters for DAgger"): CASH GRU 2048 / hypernetwork 1024 (40M parameters),
# RNN baselines (and INDV) 4096 (100M).
PAPER_WIDTHS = (2048, 1024, 4096)


def paper_network(task: str, architecture: str, num_agents: int | None = None) -> dict:
    """The paper's DAgger learner: CASH H2048 / hypernetworks 1024, RNNs H4096, generated output layer, logits
    head, encoder init scale 2.0. The paper trains no DAgger policy on 12-robot teams."""
    del task
    if num_agents is not None and num_agents >= 12:
        raise ValueError("the paper trains no DAgger policy on 12-robot teams; use algorithm='qmix' or 'mappo'")
    cash_hidden, hyper_hidden, rnn_hidden = PAPER_WIDTHS
    return dict(hidden_dim=cash_hidden if architecture == "cash" else rnn_hidden, hyper_hidden_dim=hyper_hidden,
                head="logits", generated_layer="output", encoder_init_scale=2.0)


def paper_preset(task: str, architecture: str) -> dict:
    """The paper's DAgger: CASH GRU 2048 / hypernetwork 1024 (40M parameters), RNN baselines 4096 (100M); Table
    "Hyperparameters for DAgger" (10 iterations of 1000 episodes, 100 updates of 64 episodes). For accelerators."""
    return {"network": config_lib.paper_network_widths("dagger", task, architecture),
            "run": _run_section(DAggerConfig(), task), **config_lib.paper_team_section(architecture)}


def cpu_preset(task: str, architecture: str) -> dict:
    """A CPU-sized DAgger with the paper's CASH/RNN parameter ratio: CASH 32/16 vs RNN 64, 10 iterations of 200
    episodes, 100 updates of 64 episodes, buffer 2000, lr 3e-3 (the small networks and budget need a larger step
    than the paper's 1e-4). Firefighting and Mining (:data:`CPU_TASK`): CASH 128/64 vs RNN 256; Mining with 50
    updates per iteration; both with β = 0 (the learner collects every iteration; the expert labels). Firefighting
    trains on the feasible teams (``config.CPU_TRAIN_TEAMS``)."""
    own = CPU_TASK.get(task, {})
    hidden, hyper = own.get("widths", CPU_WIDTHS)["cash" if architecture == "cash" else "rnn"]
    settings = {**CPU_ALGORITHM, **own.get("algorithm", {})}
    return {"network": {"hidden_dim": hidden, "hyper_hidden_dim": hyper}, "algorithm": settings,
            "run": _run_section(DAggerConfig(**settings), task), **config_lib.cpu_team_section(task, architecture)}


def cpu_iterations(task: str, timesteps: int) -> int:
    """The iterations of the ``cpu`` preset (CASH) that cover ``timesteps`` env steps; a one-line ValueError unless
    they are whole (the quickstart's ``--timesteps``)."""
    settings = cpu_preset(task, "cash")["algorithm"]
    per_iteration = steps_per_iteration(DAggerConfig(**settings), task_entry(task).max_steps)
    if timesteps < per_iteration or timesteps % per_iteration:
        raise ValueError(f"--timesteps {timesteps}: DAgger trains whole iterations of {per_iteration:,} env steps "
                         f"here; use a positive multiple of {per_iteration:,}")
    return timesteps // per_iteration


PRESETS = {"paper": paper_preset, "cpu": cpu_preset}


def check(config) -> None:
    """Rejects DAgger settings that cannot run (TrainConfig level), one-line ValueError."""
    algorithm = config.algorithm
    check_config(algorithm)
    expert_for(config.task.name, algorithm.reference_expert, algorithm.expert_tie_break)  # the task-dependent options
    per_iteration = steps_per_iteration(algorithm, task_entry(config.task.name).max_steps)
    iterations = -(-config.run.total_timesteps // per_iteration)
    if iterations != algorithm.iterations:
        raise ValueError(
            f"run.total_timesteps={config.run.total_timesteps} covers {iterations} DAgger iterations of "
            f"{per_iteration} env steps but algorithm.iterations={algorithm.iterations}; set run.total_timesteps="
            f"{algorithm.iterations * per_iteration}"
        )


@functools.lru_cache(maxsize=16)
def expert_for(task: str, reference_expert: bool = False, tie_break: str = ""):
    """The task's expert from its registry entry; ``reference_expert`` adds the entry's
    ``reference_expert_options`` (Firefighting: the reference's set-partition expert), a non-empty ``tie_break`` the
    expert's ``tie_break`` option (winning over the reference's). Cached, so DAgger instances of one task share one
    expert function (and the compiled initial collection keyed on it).

    Raises:
      ValueError: one line naming ``algorithm.expert_tie_break`` when the task's expert does not take the rule.
    """
    options = {"tie_break": tie_break} if tie_break else {}
    try:
        return task_entry(task).make_expert(reference=reference_expert, **options)
    except ValueError as error:
        if not tie_break:
            raise
        raise ValueError(f"algorithm.expert_tie_break={tie_break!r} does not fit the {task} expert: {error}") from None


build = DAgger.build


ENTRY = config_lib.register_algorithm(
    config_lib.AlgorithmEntry(name="dagger", config_cls=DAggerConfig, build=DAgger.build, preset=paper_preset,
                              presets={"cpu": cpu_preset}, check=check, network=paper_network)
)
