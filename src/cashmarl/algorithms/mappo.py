"""MAPPO: recurrent capability-aware actors with a recurrent centralised critic on the world state.

Reads top to bottom: config → categorical helpers → PPO losses → minibatching → the algorithm on the shared engine
(rollout, GAE, epochs × minibatches of full sequences) → greedy policy for evaluation → paper presets.

Per update (``num_envs × rollout_length`` env steps): every robot samples from its actor's categorical policy; the
critic (one GRU over the world state ``env.global_state``, the same for every robot) values the state; advantages
are GAE(γ, λ) on each robot's *individual* reward; then ``update_epochs`` passes over ``num_minibatches``
minibatches, each a random subset of envs (whole teams) with their full sequences, optimise the clipped surrogate
(+ entropy bonus) for the actor and the clipped value loss for the critic with separate Adam optimisers.

References:
  Yu et al., "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games", NeurIPS 2022 (MAPPO).
  Schulman et al., "Proximal Policy Optimization Algorithms", 2017.
  Fu et al., CASH, CoRL 2025, appendix "MAPPO" (hyperparameter table; the paper's reference code GT-STAR-Lab/CASH
  for what the table leaves open, docs/mappo.md).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Literal

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.flatten_util import ravel_pytree

from cashmarl.algorithms.targets import generalized_advantage_estimates
from cashmarl.networks import AgentNetworkConfig, CriticConfig, InputSpec, make_agent_network, make_critic
from cashmarl.networks.normalisation import RunningMeanStd
from cashmarl.tasks.base import PolicyInputs
from cashmarl.tasks.registry import task_entry
from cashmarl.training import config as config_lib
from cashmarl.training import optim
from cashmarl.training import rollout as shared_rollout
from cashmarl.training import seeding
from cashmarl.training.config import (agent_network_config, architecture_of, cpu_team_section, paper_network_widths,
                                     paper_team_section)
from cashmarl.training.engine import ProgramCache, jit_host


@dataclass(frozen=True)
class MAPPOConfig:
    """MAPPO hyperparameters; defaults = the paper's Table "MAPPO" and its reference code (docs/mappo.md)."""

    num_envs: int = 16
    """Parallel environments per update (reference NUM_ENVS 16)."""
    rollout_length: int = 50
    """Steps per env per update (reference NUM_STEPS 50 = one whole episode; env steps/update = num_envs x this). The
    presets set the task's episode length (70 Material Transport, 80 Predator Capture Prey)."""
    windows_cross_episodes: bool = False
    """False: rollout_length must be a multiple of the episode length, so windows hold whole episodes (our episodes
    end on step 50; docs/deviations.md, tasks). True: any rollout_length; windows carry on across episode boundaries, with
    hidden states carried between updates and the critic bootstrapping the cut (the reference's behaviour)."""
    update_epochs: int = 4
    """Passes over each rollout (paper 4)."""
    num_minibatches: int = 4
    """Minibatches per epoch (paper 4); a minibatch is num_envs / num_minibatches whole teams with full sequences."""
    gamma: float = 0.99
    """Discount factor (paper 0.99)."""
    gae_lambda: float = 0.95
    """GAE lambda (paper 0.95)."""
    clip_eps: float = 0.2
    """PPO ratio clip and value clip (paper 0.2)."""
    entropy_coef: float = 0.01
    """Entropy bonus coefficient (paper 0.01)."""
    entropy_coef_final: float | None = None
    """Anneal the entropy bonus linearly per update from ``entropy_coef`` to this value at the end of the budget;
    None = constant (paper)."""
    value_coef: float = 0.5
    """Value-loss coefficient of the critic's loss (paper 0.5)."""
    actor_lr: float = 2e-3
    """Actor Adam learning rate (paper 2e-3)."""
    critic_lr: float = 2e-3
    """Critic Adam learning rate (paper 2e-3)."""
    anneal_lr: bool = True
    """Linear learning-rate decay to 0 over the run, stepped once per update (reference schedule)."""
    adam_eps: float = 1e-5
    """Adam epsilon of both optimisers (reference 1e-5)."""
    max_grad_norm: float = 0.5
    """Global gradient-norm clip of each optimiser (paper 0.5)."""
    normalise_advantages: bool = True
    """Normalise advantages to zero mean / unit std per minibatch (reference)."""
    value_normalisation: bool = False
    """Train the critic on value targets standardised by their running mean / std and de-standardise its outputs
    for GAE (MAPPO's value normalisation; the reference has none). Off in the paper and cpu presets (the seed
    ablation of docs/learning.md found no gain)."""
    observation_normalisation: bool = False
    """Standardise every feature of the actor's input (task observation and capabilities) by running statistics of
    every robot-step seen in training, clipped to ±10 (the agent network's ``input_normalisation``; the statistics
    live in the actor's parameters, so evaluation, rendering and checkpoints use them as they are, and are merged
    after each update's epochs, so a rollout and the epochs on it see the same ones). The critic's input stays raw.
    Off in the paper and cpu presets (docs/learning.md rows 25 and F7: no gain on Mining, worse on Firefighting)."""
    critic_hidden_dim: int = 0
    """Critic width (encoder, GRU, hidden layer); 0 = the actor's hidden_dim, as in the reference runs (CASH 32,
    RNNs 128; docs/deviations.md, "MAPPO FC / GRU widths")."""
    critic_capabilities: Literal["auto", "always", "never"] = "auto"
    """Does the critic's world state include capabilities? 'auto': iff the actor's architecture sees them
    (``Architecture.sees_capabilities``: cash, rnn-exp, indv yes; rnn-imp, rnn-id zeroed, as the reference's
    capability-unaware runs)."""
    generated_layer: Literal["hidden", "output"] = "hidden"
    """Which CASH decoder layer the Hyper Adapter generates: 'hidden' (reference MAPPO actor: generated H x H layer,
    ReLU, static Dense(5)) or 'output' (as QMIX/DAgger). The baselines always have a static hidden layer."""

# ---------------------------------------------------------------------------------------------------------------
# Categorical policy helpers (written here rather than pulled from distrax, which needs an unpinned TFP nightly)


def categorical_log_prob(logits: jnp.ndarray, actions: jnp.ndarray) -> jnp.ndarray:
    """``log π(a)`` of integer ``actions [...]`` under ``logits [..., A]``."""
    log_probs = jax.nn.log_softmax(logits, axis=-1)
    return jnp.take_along_axis(log_probs, actions[..., None].astype(jnp.int32), axis=-1)[..., 0]


def categorical_entropy(logits: jnp.ndarray) -> jnp.ndarray:
    """``H(π) = −Σ_a π(a) log π(a)``, finite even where some probabilities underflow to 0."""
    log_probs = jax.nn.log_softmax(logits, axis=-1)
    probs = jnp.exp(log_probs)
    return -jnp.sum(jnp.where(probs > 0, probs * log_probs, 0.0), axis=-1)


def categorical_sample(key: jax.Array, logits: jnp.ndarray) -> jnp.ndarray:
    """One action per leading index, ``a ~ softmax(logits)``."""
    return jax.random.categorical(key, logits, axis=-1)


def categorical_noise(key: jax.Array, shape: tuple[int, ...]) -> jnp.ndarray:
    """The Gumbel noise ``[..., A]`` that :func:`categorical_sample` draws from ``key`` for logits of ``shape``."""
    return jax.random.gumbel(key, shape, jnp.float32)


def categorical_sample_from_noise(noise: jnp.ndarray, logits: jnp.ndarray) -> jnp.ndarray:
    """:func:`categorical_sample` with its noise drawn beforehand (:func:`categorical_noise`): the same action as
    ``categorical_sample(key, logits)`` for ``noise = categorical_noise(key, logits.shape)`` (Gumbel-max, as
    ``jax.random.categorical``)."""
    return jnp.argmax(noise + logits, axis=-1)


def categorical_mode(logits: jnp.ndarray) -> jnp.ndarray:
    """The greedy action (the reference tests with ``pi.mode()``)."""
    return jnp.argmax(logits, axis=-1)


# ---------------------------------------------------------------------------------------------------------------
# PPO losses


def normalise_advantages(advantages: jnp.ndarray) -> jnp.ndarray:
    """Zero mean, unit std over the whole minibatch (the reference normalises per minibatch, eps 1e-8)."""
    return (advantages - advantages.mean()) / (advantages.std() + 1e-8)


def clipped_surrogate_loss(
    log_probs: jnp.ndarray, old_log_probs: jnp.ndarray, advantages: jnp.ndarray, clip_eps: float
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """PPO's clipped surrogate ``−mean(min(ρ A, clip(ρ, 1−ε, 1+ε) A))`` with ``ρ = π/π_old``.

    Returns:
      ``(loss, clip_fraction)``: the loss and the fraction of samples whose ratio lies outside ``1 ± ε``.
    """
    ratio = jnp.exp(log_probs - old_log_probs)
    unclipped = ratio * advantages
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps) * advantages
    loss = -jnp.mean(jnp.minimum(unclipped, clipped))
    clip_fraction = jnp.mean((jnp.abs(ratio - 1.0) > clip_eps).astype(jnp.float32))
    return loss, clip_fraction


def clipped_value_loss(
    values: jnp.ndarray, old_values: jnp.ndarray, targets: jnp.ndarray, clip_eps: float
) -> jnp.ndarray:
    """``0.5 · mean(max((V − G)², (V_old + clip(V − V_old, ±ε) − G)²))`` (reference MAPPO value loss)."""
    clipped_values = old_values + jnp.clip(values - old_values, -clip_eps, clip_eps)
    return 0.5 * jnp.mean(jnp.maximum(jnp.square(values - targets), jnp.square(clipped_values - targets)))


def annealed_learning_rate(
    learning_rate: float, num_updates: int, steps_per_update: int, anneal: bool = True
) -> Callable[[jnp.ndarray], jnp.ndarray]:
    """The reference's schedule ``lr · (1 − (count // (epochs·minibatches)) / num_updates)``, constant per update."""
    if not anneal:
        return lambda count: jnp.asarray(learning_rate, jnp.float32)

    def schedule(count):
        finished_updates = count // steps_per_update
        return learning_rate * (1.0 - finished_updates / num_updates)

    return schedule


def value_diagnostics(values: jnp.ndarray, targets: jnp.ndarray, advantages: jnp.ndarray) -> dict:
    """How well the critic tracks its targets, in return units (docs/learning.md reads these per seed).

    ``explained_variance`` = ``1 − Var(G − V) / Var(G)`` (1: perfect, 0: no better than a constant, < 0: worse);
    ``target_mean`` / ``target_std`` of the value targets ``G``; ``advantage_std`` before normalisation.
    """
    target_var = targets.var()
    explained = 1.0 - (targets - values).var() / jnp.maximum(target_var, 1e-8)
    return {"explained_variance": explained, "target_mean": targets.mean(), "target_std": jnp.sqrt(target_var),
            "advantage_std": advantages.std()}


# ---------------------------------------------------------------------------------------------------------------
# Minibatching


def split_minibatches(key: jax.Array, trajectories, window_start, num_minibatches: int):
    """Shuffles envs and splits them into ``num_minibatches`` groups, keeping every env's full sequence.

    Whole teams (all robots of an env) stay together: INDV and RNN-ID actors need the robot axis, and the critic
    values the env's world state once for all its robots. With 16 envs and 4 minibatches a minibatch holds 4 teams,
    i.e. as many robot sequences as the reference's split over actors.

    Args:
      key: shuffling key.
      trajectories: pytree of ``[T, E, ...]`` arrays (time-major, env axis second).
      window_start: pytree of ``[E, ...]`` arrays (recurrent carries at the window's start).
      num_minibatches: M, must divide E.

    Returns:
      ``(trajectories [M, T, E/M, ...], window_start [M, E/M, ...])``.
    """
    num_envs = jax.tree.leaves(window_start)[0].shape[0]
    if num_minibatches < 1 or num_envs % num_minibatches:
        raise ValueError(f"num_minibatches={num_minibatches} must be >= 1 and divide num_envs={num_envs}")
    permutation = jax.random.permutation(key, num_envs)
    size = num_envs // num_minibatches

    def split_time_major(x):
        x = jnp.take(x, permutation, axis=1)
        x = x.reshape(x.shape[0], num_minibatches, size, *x.shape[2:])
        return jnp.swapaxes(x, 0, 1)

    def split_env_major(x):
        return jnp.take(x, permutation, axis=0).reshape(num_minibatches, size, *x.shape[1:])

    return jax.tree.map(split_time_major, trajectories), jax.tree.map(split_env_major, window_start)


# ---------------------------------------------------------------------------------------------------------------
# The algorithm


@struct.dataclass
class MAPPOState:
    """Everything one seed's training carries between updates (checkpointed as a whole).

    Shapes: E envs, N robots, H actor width, Hc critic width, m capabilities.
    """

    actor_params: Any
    critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    env_state: Any  # [E, ...]
    actor_carry: jax.Array  # [E, N, H]
    critic_carry: jax.Array  # [E, Hc]
    episode_start: jax.Array  # [E] the next step starts an episode (carries are zeroed before it)
    episode_return: jax.Array  # [E] team return (sum over robots and steps) of the running episode
    team: jax.Array  # [N, m] this seed's fixed team (team_sampling='fixed-per-seed'), else unused zeros
    value_norm: RunningMeanStd  # running statistics of the value targets (identity unless value_normalisation)
    key: jax.Array
    update: jax.Array  # int32 number of updates done


@struct.dataclass
class Transition:
    """One rollout step, batched ``[E, ...]`` (``[T, E, ...]`` once stacked by the scan)."""

    inputs: PolicyInputs  # what the robots acted on
    world_state: jax.Array  # [E, S] the critic's input
    resets: jax.Array  # [E] this step started an episode
    actions: jax.Array  # [E, N]
    log_probs: jax.Array  # [E, N] log pi_old(a)
    values: jax.Array  # [E] V_old(s), as the critic outputs it (standardised when value_normalisation)
    rewards: jax.Array  # [E, N] individual rewards (reference: no team sum)
    dones: jax.Array  # [E] the episode ended with this step
    team_return: jax.Array  # [E] the episode's team return so far (complete where dones)
    info: dict  # the env's per-env metrics


def _team_returns(episode_return, rewards, dones):
    """``(running return after the window [E], team return so far [T, E])``: the sum over robots and steps since
    the episode began (no 1/N scaling), from ``episode_return`` carried in; it restarts at 0 after a done."""

    def one_step(episode_return, step):
        rewards, done = step
        episode_return = episode_return + rewards.sum(-1)
        return jnp.where(done, 0.0, episode_return), episode_return

    return jax.lax.scan(one_step, episode_return, (rewards, dones))


def _split_mappo_step_key(step_key):
    key_act, key_env, key_reset = jax.random.split(step_key, 3)  # key_reset: fixed-team resets across episodes
    return key_act, key_env, key_reset


def _check_config(algo: MAPPOConfig, max_steps: int) -> None:
    if algo.num_envs % algo.num_minibatches:
        raise ValueError(
            f"algorithm.num_minibatches={algo.num_minibatches} must divide algorithm.num_envs={algo.num_envs} "
            "(minibatches are whole teams)"
        )
    if not algo.windows_cross_episodes and algo.rollout_length % max_steps:
        raise ValueError(
            f"algorithm.rollout_length={algo.rollout_length} must be a multiple of the episode length {max_steps} "
            "unless algorithm.windows_cross_episodes=true"
        )


def actor_network_config(config) -> AgentNetworkConfig:
    """The MAPPO actor of a TrainConfig: the paper's MAPPO network (logits head, generated *hidden* layer for CASH,
    encoder init sqrt 2; docs/mappo.md) with the config's network fields."""
    network = agent_network_config(config)
    if network.architecture.value == "cash":
        network = dataclasses.replace(network, generated_layer=config.algorithm.generated_layer)
    if config.algorithm.observation_normalisation:
        network = dataclasses.replace(network, input_normalisation=True)
    return network


class MAPPO:
    """MAPPO for one :class:`~cashmarl.training.config.TrainConfig`; the engine drives it.

    * :meth:`build` ``(config) -> MAPPO`` — the constructor of the algorithm protocol.
    * :meth:`init` ``(key, seed_index) -> MAPPOState`` — per seed, on the host, outside ``vmap`` (orthogonal init).
    * :meth:`update` ``(state) -> (state, metrics)`` — pure; one rollout + PPO epochs; vmapped over seeds.
    * :meth:`evaluate` ``(state, key) -> metrics`` — greedy (mode) ID and OOD evaluation via the shared rollout.
    * :attr:`agent_network` (the actor) and :meth:`team` ``(state)`` — what evaluation and rendering use.
    """

    @classmethod
    def build(cls, config) -> "MAPPO":
        """The algorithm protocol's constructor (the same for every algorithm)."""
        return cls(config)

    def __init__(self, config):
        self.config = config
        self.algo: MAPPOConfig = config.algorithm
        self.programs = ProgramCache()  # the engine's compiled programs of this object
        self.env, self.test_env = shared_rollout.make_task_envs(config.task)
        _check_config(self.algo, self.env.max_steps)
        self.num_agents = self.env.num_agents
        self.fixed_teams = config.task.team_sampling == "fixed-per-seed"
        spec = InputSpec.from_env(self.env)
        self.actor = make_agent_network(actor_network_config(config), spec)
        self.state_dim = self.env.global_state_dim
        critic_width = self.algo.critic_hidden_dim or self.actor.hidden_dim
        self.critic = make_critic(CriticConfig(hidden_dim=critic_width), self.state_dim)
        see = self.algo.critic_capabilities
        self.critic_sees_capabilities = see == "always" or (
            see == "auto" and architecture_of(config.network.architecture).sees_capabilities
        )
        self.env_steps_per_update = self.algo.num_envs * self.algo.rollout_length
        # Same rounding as the engine (ceil), so the LR reaches 0 exactly at the engine's last update.
        self.num_updates = max(1, math.ceil(config.run.total_timesteps / self.env_steps_per_update))
        steps_per_update = self.algo.update_epochs * self.algo.num_minibatches
        self.actor_schedule = annealed_learning_rate(
            self.algo.actor_lr, self.num_updates, steps_per_update, self.algo.anneal_lr
        )
        critic_schedule = annealed_learning_rate(
            self.algo.critic_lr, self.num_updates, steps_per_update, self.algo.anneal_lr
        )
        # Separate optimisers, each with its own global-norm clip (reference: one TrainState per network).
        self.actor_optimiser = optim.clipped(optax.adam(self.actor_schedule, eps=self.algo.adam_eps),
                                             self.algo.max_grad_norm)
        self.critic_optimiser = optim.clipped(optax.adam(critic_schedule, eps=self.algo.adam_eps),
                                              self.algo.max_grad_norm)
        self.greedy = shared_rollout.greedy_policy(self.actor)  # argmax logits = the categorical's mode
        self._init_actor = jit_host(self.actor.init)
        self._init_critic = jit_host(self.critic.init)
        self._init_envs = jit_host(self._reset)

    def _initial_envs(self, key, team):
        if self.algo.windows_cross_episodes:
            return self._init_envs(key, team)
        # Whole-episode windows reset the envs at every window start; a placeholder of the right shapes will do
        # (and spares compiling a reset just for init).
        shapes = jax.eval_shape(self._reset, key, team)
        return jax.tree.map(lambda leaf: jnp.zeros(leaf.shape, leaf.dtype), shapes)

    # ------------------------------------------------------------------------------------------------- init
    @property
    def agent_network(self):
        """The actor: the agent network that acts (the algorithm protocol's name for it)."""
        return self.actor

    def team(self, state: MAPPOState):
        """The seed's fixed training team ``[N, m]`` (``task.team_sampling="fixed-per-seed"``), else None."""
        return state.team if self.fixed_teams else None

    def init(self, key: jax.Array, seed: int = 0) -> MAPPOState:
        """Seed ``seed``'s initial state (the engine passes the index). Host-side, outside ``vmap`` (orthogonal
        inits use QR). A fixed team is :func:`cashmarl.training.seeding.seed_team`, as for every algorithm."""
        team = (
            seeding.seed_team(self.env.teams, self.config.run, seed)
            if self.fixed_teams
            else jnp.zeros((self.num_agents, self.env.num_capabilities), jnp.float32)
        )
        key_actor, key_critic, key_reset, key = jax.random.split(key, 4)
        # jit without vmap is safe (the QR deadlock needs a batched QR) and much faster than op-by-op dispatch.
        actor_params = self._init_actor(key_actor)
        critic_params = self._init_critic(key_critic)
        E = self.algo.num_envs
        return MAPPOState(
            actor_params=actor_params,
            critic_params=critic_params,
            actor_opt_state=self.actor_optimiser.init(actor_params),
            critic_opt_state=self.critic_optimiser.init(critic_params),
            env_state=self._initial_envs(key_reset, team),
            actor_carry=self.actor.initial_carry((E,)),
            critic_carry=self.critic.initial_carry((E,)),
            episode_start=jnp.ones((E,), bool),
            episode_return=jnp.zeros((E,), jnp.float32),
            team=team,
            value_norm=RunningMeanStd.create(),
            key=key,
            update=jnp.zeros((), jnp.int32),
        )

    def _reset(self, key, team):
        keys = jax.random.split(key, self.algo.num_envs)
        if self.fixed_teams:
            teams = jnp.broadcast_to(team, (self.algo.num_envs, *team.shape))
            return jax.vmap(self.env.reset_to_team)(keys, teams)[1]
        return jax.vmap(self.env.reset)(keys)[1]

    # ---------------------------------------------------------------------------------------------- rollout
    def world_state(self, inputs: PolicyInputs) -> jax.Array:
        """The critic's input ``[..., S]``: every robot's observation and (if seen) capabilities (docs/mappo.md)."""
        if not self.critic_sees_capabilities:
            inputs = inputs.replace(
                capabilities=jnp.zeros_like(inputs.capabilities),
                teammate_capabilities=jnp.zeros_like(inputs.teammate_capabilities),
            )
        return shared_rollout.global_state_from_inputs(inputs)

    def _act(self, state: MAPPOState):
        """The acting function of :func:`cashmarl.training.rollout.play`: sample from the actor, value the world
        state with the critic; carry = (actor carry, critic carry). Its randomness is :meth:`_act_randomness`'s
        draw (the rollout draws every step's noise before the loop)."""

        def act(carry, env_states, inputs, resets, noise):
            del env_states
            actor_carry, critic_carry = carry
            world = self.world_state(inputs)
            actor_carry, logits = self.actor.step(state.actor_params, actor_carry, inputs, resets)
            critic_carry, values = self.critic.step(state.critic_params, critic_carry, world, resets)
            actions = categorical_sample_from_noise(noise, logits).astype(jnp.int32)
            extras = {"world_state": world, "log_probs": categorical_log_prob(logits, actions), "values": values}
            return (actor_carry, critic_carry), actions, extras

        return act

    def _act_randomness(self, key: jax.Array) -> jnp.ndarray:
        """One step's sampling noise ``[E, N, A]`` for :meth:`_act` (what ``categorical_sample(key, logits)`` draws)."""
        return categorical_noise(key, (self.algo.num_envs, self.num_agents, self.env.num_actions))

    def collect(self, state: MAPPOState) -> tuple[MAPPOState, Transition, jax.Array]:
        """Plays ``rollout_length`` steps in ``num_envs`` envs with sampled actions.

        Default (whole episodes): ``rollout_length / max_steps`` complete episodes, each one
        :func:`cashmarl.training.rollout.play` (reset, then steps without auto-reset; no bootstrap needed); the
        carries run on from episode to episode and are zeroed at each episode's first step.
        ``windows_cross_episodes``: the envs auto-reset and run on across windows (:meth:`_collect_across_episodes`).

        Returns ``(state after the window, transitions [T, E, ...], bootstrap value [E])``; values are the critic's
        outputs (standardised when ``value_normalisation``).
        """
        if self.algo.windows_cross_episodes:
            return self._collect_across_episodes(state)
        env, E = self.env, self.algo.num_envs
        act = self._act(state)

        def one_episode(carry, episode_key):
            carry, env_state, played = shared_rollout.play(
                env, act, carry, episode_key, E, teams=self.team(state), split_step_key=_split_mappo_step_key,
                act_randomness=self._act_randomness)
            _, team_return = _team_returns(jnp.zeros((E,), jnp.float32), played.rewards, played.dones)
            transitions = Transition(inputs=played.inputs, world_state=played.extras["world_state"],
                                     resets=played.resets, actions=played.actions,
                                     log_probs=played.extras["log_probs"], values=played.extras["values"],
                                     rewards=played.rewards, dones=played.dones, team_return=team_return,
                                     info=played.info)
            return carry, (env_state, transitions)

        key, rollout_key = jax.random.split(state.key)
        episodes = self.algo.rollout_length // env.max_steps
        carry = (state.actor_carry, state.critic_carry)
        (actor_carry, critic_carry), (env_states, transitions) = jax.lax.scan(
            one_episode, carry, jax.random.split(rollout_key, episodes))
        transitions = jax.tree.map(lambda x: x.reshape(-1, *x.shape[2:]), transitions)
        new_state = state.replace(
            env_state=jax.tree.map(lambda x: x[-1], env_states),
            actor_carry=actor_carry,
            critic_carry=critic_carry,
            episode_start=transitions.dones[-1],
            episode_return=jnp.where(transitions.dones[-1], 0.0, transitions.team_return[-1]),
            key=key,
        )
        last_value = jnp.zeros((E,), jnp.float32)  # the window ends with every episode: nothing to bootstrap
        return new_state, transitions, last_value

    def _collect_across_episodes(self, state: MAPPOState) -> tuple[MAPPOState, Transition, jax.Array]:
        """``windows_cross_episodes=true`` (the reference's behaviour): ``rollout_length`` auto-resetting steps of
        :func:`cashmarl.training.rollout.play` that go on from the last window's envs across episode boundaries;
        the critic bootstraps the cut."""
        env, E = self.env, self.algo.num_envs
        reset_states = (lambda key: self._reset(key, state.team)) if self.fixed_teams else None
        key, rollout_key = jax.random.split(state.key)
        (actor_carry, critic_carry), env_state, played = shared_rollout.play(
            env, self._act(state), (state.actor_carry, state.critic_carry), rollout_key, E,
            length=self.algo.rollout_length, split_step_key=_split_mappo_step_key,
            start=(state.env_state, state.episode_start), auto_reset=True, reset_states=reset_states,
            act_randomness=self._act_randomness)
        episode_return, team_return = _team_returns(state.episode_return, played.rewards, played.dones)
        transitions = Transition(inputs=played.inputs, world_state=played.extras["world_state"],
                                 resets=played.resets, actions=played.actions, log_probs=played.extras["log_probs"],
                                 values=played.extras["values"], rewards=played.rewards, dones=played.dones,
                                 team_return=team_return, info=played.info)
        starts = played.dones[-1]
        final_world = self.world_state(jax.vmap(env.policy_inputs)(env_state))
        _, last_value = self.critic.step(state.critic_params, critic_carry, final_world, starts)
        new_state = state.replace(env_state=env_state, actor_carry=actor_carry, critic_carry=critic_carry,
                                  episode_start=starts, episode_return=episode_return, key=key)
        return new_state, transitions, last_value

    # ------------------------------------------------------------------------------------------------- losses
    def entropy_coefficient(self, update):
        """The entropy bonus of update ``update`` (0-based): constant, or annealed to ``entropy_coef_final``."""
        start, final = self.algo.entropy_coef, self.algo.entropy_coef_final
        if final is None:
            return start
        return start + (final - start) * jnp.minimum(update / self.num_updates, 1.0)

    def actor_loss(self, actor_params, batch, carry, entropy_coef=None):
        """Clipped surrogate − entropy bonus on one minibatch ``[T, B, N]``."""
        _, logits = self.actor.unroll(actor_params, carry, batch["inputs"], batch["resets"])
        log_probs = categorical_log_prob(logits, batch["actions"])
        advantages = batch["advantages"]
        if self.algo.normalise_advantages:
            advantages = normalise_advantages(advantages)
        surrogate, clip_fraction = clipped_surrogate_loss(log_probs, batch["log_probs"], advantages, self.algo.clip_eps)
        entropy = categorical_entropy(logits).mean()
        log_ratio = log_probs - batch["log_probs"]
        approx_kl = jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio)  # non-negative estimator (Schulman's k3)
        loss = surrogate - (self.algo.entropy_coef if entropy_coef is None else entropy_coef) * entropy
        return loss, {"actor_loss": surrogate, "entropy": entropy, "approx_kl": approx_kl, "clip_fraction": clip_fraction}

    def critic_loss(self, critic_params, batch, carry):
        """Clipped value loss; one value per env broadcast to its robots' individual targets ``[T, B, N]``."""
        _, values = self.critic.unroll(critic_params, carry, batch["world_state"], batch["resets"])
        targets = batch["targets"]
        value_loss = clipped_value_loss(
            jnp.broadcast_to(values[..., None], targets.shape),
            jnp.broadcast_to(batch["values"][..., None], targets.shape),
            targets,
            self.algo.clip_eps,
        )
        return self.algo.value_coef * value_loss, {"value_loss": value_loss}

    def train_epochs(self, state: MAPPOState, batch: dict, window_start: dict, key: jax.Array, entropy_coef=None):
        """``update_epochs`` passes of ``num_minibatches`` minibatches over one rollout's ``batch [T, E, ...]``.

        Returns ``((actor_params, critic_params, actor_opt_state, critic_opt_state), loss metrics [epochs, M])``.
        The epochs carry both networks' parameters as flat vectors (what the optimisers work on anyway,
        training/optim.py): one Adam step and one add per network and minibatch instead of one per parameter leaf,
        and the gradient norm of one vector. The same numbers as per-leaf updates
        (tests/test_optimisation_equivalence.py) with fewer ops per minibatch (measured 0-5% less time per MAPPO CASH
        update, within this shared machine's noise).
        """
        actor_flat, unravel_actor = ravel_pytree(state.actor_params)
        critic_flat, unravel_critic = ravel_pytree(state.critic_params)

        def minibatch_step(train, minibatch):
            actor_flat, critic_flat, actor_opt, critic_opt = train
            batch, start = minibatch
            actor_grads, actor_metrics = jax.grad(self.actor_loss, has_aux=True)(
                unravel_actor(actor_flat), batch, start["actor"], entropy_coef
            )
            critic_grads, critic_metrics = jax.grad(self.critic_loss, has_aux=True)(
                unravel_critic(critic_flat), batch, start["critic"]
            )
            actor_grads, critic_grads = ravel_pytree(actor_grads)[0], ravel_pytree(critic_grads)[0]
            updates, actor_opt = self.actor_optimiser.update(actor_grads, actor_opt, actor_flat)
            actor_flat = actor_flat + updates
            updates, critic_opt = self.critic_optimiser.update(critic_grads, critic_opt, critic_flat)
            critic_flat = critic_flat + updates
            metrics = {**actor_metrics, **critic_metrics, "grad_norm_actor": jnp.linalg.norm(actor_grads)}
            return (actor_flat, critic_flat, actor_opt, critic_opt), metrics

        def epoch(train, epoch_key):
            minibatches = split_minibatches(epoch_key, batch, window_start, self.algo.num_minibatches)
            return jax.lax.scan(minibatch_step, train, minibatches)

        train = (actor_flat, critic_flat, state.actor_opt_state, state.critic_opt_state)
        train, loss_metrics = jax.lax.scan(epoch, train, jax.random.split(key, self.algo.update_epochs))
        actor_flat, critic_flat, actor_opt, critic_opt = train
        return (unravel_actor(actor_flat), unravel_critic(critic_flat), actor_opt, critic_opt), loss_metrics

    # ------------------------------------------------------------------------------------------------- update
    def update(self, state: MAPPOState) -> tuple[MAPPOState, dict]:
        """One MAPPO update (pure; vmap it over seeds)."""
        window_start = {"actor": state.actor_carry, "critic": state.critic_carry}
        state, transitions, last_value = self.collect(state)
        shape = transitions.rewards.shape  # [T, E, N]
        normalise_values = self.algo.value_normalisation
        values = state.value_norm.denormalise(transitions.values) if normalise_values else transitions.values
        if normalise_values and self.algo.windows_cross_episodes:  # whole-episode windows bootstrap with 0
            last_value = state.value_norm.denormalise(last_value)
        advantages, targets = generalized_advantage_estimates(
            transitions.rewards,
            jnp.broadcast_to(values[..., None], shape),
            jnp.broadcast_to(transitions.dones[..., None], shape),
            jnp.broadcast_to(last_value[:, None], shape[1:]),
            self.algo.gamma,
            self.algo.gae_lambda,
        )
        raw_targets = targets
        value_norm = state.value_norm
        if normalise_values:
            # The critic regresses on targets standardised by the statistics including this window (MAPPO's
            # ValueNorm); its old outputs stay as they were, for the value clip.
            value_norm = value_norm.update(targets)
            targets = value_norm.normalise(targets)
        batch = {
            "inputs": transitions.inputs,
            "world_state": transitions.world_state,
            "resets": transitions.resets,
            "actions": transitions.actions,
            "log_probs": transitions.log_probs,
            "values": transitions.values,
            "advantages": advantages,
            "targets": targets,
        }

        entropy_coef = self.entropy_coefficient(state.update)
        key, epochs_key = jax.random.split(state.key)
        (actor_params, critic_params, actor_opt, critic_opt), loss_metrics = self.train_epochs(
            state, batch, window_start, epochs_key, entropy_coef)
        if self.algo.observation_normalisation:
            # After the epochs: they have to see the statistics the rollout acted on (the optimiser leaves them
            # as they are: their gradient is 0). The next rollout acts on these.
            actor_params = self.actor.update_input_statistics(actor_params, transitions.inputs)
        metrics = {name: value.mean() for name, value in loss_metrics.items()}
        metrics["actor_lr"] = self.actor_schedule(state.update * self.algo.update_epochs * self.algo.num_minibatches)
        if self.algo.entropy_coef_final is not None:
            metrics["entropy_coef"] = jnp.asarray(entropy_coef, jnp.float32)
        metrics.update(value_diagnostics(jnp.broadcast_to(values[..., None], shape), raw_targets, advantages))
        metrics.update(self._episode_metrics(transitions))
        state = state.replace(
            actor_params=actor_params,
            critic_params=critic_params,
            actor_opt_state=actor_opt,
            critic_opt_state=critic_opt,
            value_norm=value_norm,
            key=key,
            update=state.update + 1,
        )
        return state, metrics

    @staticmethod
    def _episode_metrics(transitions: Transition) -> dict:
        """Means over the training episodes that ended in this window (NaN if none did)."""
        ended = transitions.dones.astype(jnp.float32)
        count = ended.sum()

        def mean_at_end(values):
            total = jnp.sum(jnp.asarray(values, jnp.float32) * ended)
            return jnp.where(count > 0, total / jnp.maximum(count, 1.0), jnp.nan)

        # The engine prefixes "train/": these become train/team_return, train/success, ...
        metrics = {"team_return": mean_at_end(transitions.team_return)}
        for name, value in transitions.info.items():
            metrics[name] = mean_at_end(value)
        metrics["episodes"] = count
        return metrics

    # ----------------------------------------------------------------------------------------------- evaluate
    def evaluate(self, state: MAPPOState, key: jax.Array, episodes: int | None = None) -> dict:
        """Greedy (mode) evaluation on training (ID) and test (OOD) teams; pure, vmappable over seeds."""
        evaluator = shared_rollout.config_evaluator(self.config, self.env, self.test_env, self.actor, episodes)
        return evaluator(state.actor_params, key, self.team(state))

    def policy(self):
        """``(params_of(state), greedy Policy)``: the trained actor for ``cashmarl eval`` / rendering."""
        return (lambda state: state.actor_params), self.greedy


# ---------------------------------------------------------------------------------------------------------------
# Paper presets and registration

# Paper widths (appendix "MAPPO"; Table "scale-hyperparams" for 12 robots): (CASH GRU, CASH hypernetwork hidden,
# RNN baselines' FC = GRU); INDV uses the RNN widths (the paper records none).
PAPER_WIDTHS = (32, 16, 128)
PAPER_WIDTHS_12_ROBOTS = {"firefighting": (64, 32, 256), "mining": (64, 32, 256)}


def paper_network(task: str, architecture: str, num_agents: int | None = None) -> dict:
    """The paper's MAPPO actor: CASH GRU 32 with a generated hidden layer and hypernetworks 16 wide, RNNs 128,
    logits head, static ``Dense(A, orth 0.01)`` output, encoder init scale sqrt 2."""
    large = num_agents is not None and num_agents >= 12
    cash_hidden, hyper_hidden, rnn_hidden = PAPER_WIDTHS_12_ROBOTS.get(task, PAPER_WIDTHS) if large else PAPER_WIDTHS
    return dict(hidden_dim=cash_hidden if architecture == "cash" else rnn_hidden, hyper_hidden_dim=hyper_hidden,
                head="logits", generated_layer="hidden", encoder_init_scale=math.sqrt(2.0))


def paper_preset(task: str, architecture: str) -> dict:
    """Paper MAPPO settings for ``task × architecture`` (appendix "MAPPO"; docs/mappo.md).

    CASH: actor GRU 32, hypernetworks 16 wide, critic 32 wide (the CASH runs set FC = GRU = 32, which shrinks the
    critic too). RNN-EXP / RNN-IMP / RNN-ID / INDV: 128. Weight-hypernet init 0.2, 10e6 env steps, 16 greedy test
    episodes per evaluation (the reference MAPPO tests on 16 envs). INDV and RNN-ID train each seed on one fixed team.
    """
    preset = {
        "network": {**paper_network_widths("mappo", task, architecture), "hyper_init_scale": 0.2},
        # One whole episode per env and update, as the reference's NUM_STEPS = 50 on its 50-step tasks.
        "algorithm": {"rollout_length": task_entry(task).max_steps},
        "run": {"total_timesteps": 10_000_000, "eval_episodes": 16},
    }
    preset.update(paper_team_section(architecture))
    return preset


# What the seed ablations of docs/learning.md chose for a 2-core CPU (on training and validation teams only);
# everything not listed is the paper's.
CPU_ALGORITHM = {"entropy_coef": 0.03, "actor_lr": 7e-4, "critic_lr": 7e-4}
# Material Transport / Predator Capture Prey: a CPU budget like Mining's, not yet ablated (docs/robotarium.md).
CPU_TIMESTEPS = {"mining": 1_000_000, "firefighting": 3_000_000, "material_transport": 1_000_000,
                 "predator_capture_prey": 1_000_000}
# The critic's least width per task (learning.md F4/F5, 10 seeds): on Firefighting CASH's actor-wide 32 critic left 6
# of 10 seeds at one fire of two, the RNN baselines' 128 left 2. The critic is never CASH, so every architecture then
# trains with the same critic; a wider actor keeps its own width (0 = the actor's).
CPU_CRITIC_MIN_WIDTH = {"firefighting": 128}


def cpu_preset(task: str, architecture: str) -> dict:
    """The paper's MAPPO with what docs/learning.md measured to make every seed learn on a CPU budget: a 3× larger
    entropy bonus (0.03: at 0.01 the policy's entropy collapses within ~150k steps and a seed can lock into
    carrying one material only), learning rates of 7e-4 instead of 2e-3 (annealed linearly to 0 as in the paper),
    and a budget of 1M (Mining) / 3M (Firefighting) env steps. Evaluation every 100k steps with 32 episodes.
    Firefighting trains on the teams that can cover both fires (``config.CPU_TRAIN_TEAMS``: on the whole pool every
    seed stops at one fire of two), with a critic at least 128 wide (:data:`CPU_CRITIC_MIN_WIDTH`: CASH's 32-wide
    critic becomes the RNNs' 128; the actor is unchanged)."""
    preset = paper_preset(task, architecture)
    preset["algorithm"] = {**preset["algorithm"], **CPU_ALGORITHM}
    least = CPU_CRITIC_MIN_WIDTH.get(task, 0)
    if preset["network"]["hidden_dim"] < least:
        preset["algorithm"]["critic_hidden_dim"] = least
    preset["run"] = {"total_timesteps": CPU_TIMESTEPS[task], "eval_interval": 100_000, "eval_episodes": 32}
    preset.update(cpu_team_section(task, architecture))
    return preset


def check_config(config) -> None:
    """Rejects MAPPO settings that cannot run, before anything compiles (one-line ValueError)."""
    algo = config.algorithm
    for name in ("num_envs", "rollout_length", "update_epochs", "num_minibatches"):
        value = getattr(algo, name)
        if value < 1:
            raise ValueError(f"algorithm.{name} must be >= 1, got {value}")
    if algo.entropy_coef_final is not None and algo.entropy_coef_final < 0:
        raise ValueError(f"algorithm.entropy_coef_final must be >= 0 or null, got {algo.entropy_coef_final}")
    for name in ("clip_eps", "entropy_coef", "value_coef", "actor_lr", "critic_lr", "adam_eps", "critic_hidden_dim"):
        value = getattr(algo, name)
        if value < 0:
            raise ValueError(f"algorithm.{name} must be >= 0, got {value}")
    if not algo.max_grad_norm > 0:
        raise ValueError(f"algorithm.max_grad_norm must be > 0, got {algo.max_grad_norm}")
    for name in ("gamma", "gae_lambda"):
        value = getattr(algo, name)
        if not 0.0 <= value <= 1.0:
            raise ValueError(f"algorithm.{name}={value} must lie in [0, 1]")
    _check_config(algo, task_entry(config.task.name).max_steps)
    if algo.generated_layer == "output" and config.network.architecture != "cash":
        raise ValueError("algorithm.generated_layer='output' applies to architecture 'cash' only")


build = MAPPO.build

ENTRY = config_lib.register_algorithm(
    config_lib.AlgorithmEntry(name="mappo", config_cls=MAPPOConfig, build=MAPPO.build, preset=paper_preset,
                              presets={"cpu": cpu_preset}, check=check_config, network=paper_network)
)
