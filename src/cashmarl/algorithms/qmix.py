"""QMIX with recurrent agents (any architecture), a monotonic mixer, double Q-learning and TD(λ) targets.

One ``update`` = collect ``num_envs`` whole episodes with ε-greedy actions, add them to an episode replay buffer, and
(once the buffer holds a batch) take ``gradient_steps`` gradient steps (default one), each on ``batch_size`` sampled
episodes; the target network is a hard copy every ``target_update_interval`` updates or, with
``target_update_tau > 0``, a soft (Polyak) update after every gradient step (EPyMARL's, for the Robotarium tasks).
All of it is pure and runs inside the engine's compiled chunks.

Loss per sampled episode (time-major, ``T = 50`` transitions)::

    Q_tot(s_t, a_t)  = Mixer_θ(Q_i(τ_i^t, a_i^t), s_t)
    a*_i^{t+1}       = argmax_a Q_i^θ(τ_i^{t+1}, a)                     (double Q: online net picks)
    Q̂_tot(t+1)       = Mixer_θ⁻(Q_i^θ⁻(τ_i^{t+1}, a*_i^{t+1}), s_{t+1})  (target net evaluates)
    G_t              = TD(λ) of the team rewards r_t = Σ_i r_i^t, bootstrapping Q̂_tot; 0 past the episode's end
    loss             = mean_t,b 0.5 (Q_tot − stopgrad(G_t))²

References:
  Rashid et al., "QMIX", ICML 2018; Fu et al., CASH, CoRL 2025, appendix Table "Hyperparameters for QMix"
  (every hyperparameter, as in the paper's reference code GT-STAR-Lab/CASH) and, for the Robotarium tasks, Table
  "Hyperparameters for QMix (EPyMARL)" against CASH-MARBLER's configs (docs/robotarium.md, "Training");
  docs/deviations.md (QMIX: what we correct and why).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import flashbax as fbx
import jax
import jax.numpy as jnp
import optax
from flax import struct

from cashmarl.algorithms.targets import td_lambda_returns
from cashmarl.networks.agents import InputSpec, make_agent_network
from cashmarl.networks.mixer import QMixer
from cashmarl.tasks.base import PolicyInputs
from cashmarl.training import config as config_lib
from cashmarl.training import optim
from cashmarl.training import rollout
from cashmarl.training import seeding
from cashmarl.training.engine import ProgramCache, jit_host


@dataclass(frozen=True)
class QMIXConfig:
    """QMIX hyperparameters (paper Table "Hyperparameters for QMix (JaxMARL)"; reference qmix_mpe.yaml)."""

    num_envs: int = 8
    """Parallel envs; each update collects one whole episode per env (reference NUM_ENVS = 8)."""
    lr: float = 0.005
    """AdamW learning rate at the start (paper 0.005)."""
    lr_linear_decay: bool = True
    """Decay the learning rate linearly to 0 over the run's gradient steps (paper: linear decay)."""
    buffer_size: int = 5000
    """Replay capacity in episodes, FIFO (paper 5000)."""
    batch_size: int = 32
    """Episodes per gradient step (paper 32)."""
    epsilon_start: float = 1.0
    """ε at the start of training."""
    epsilon_finish: float = 0.05
    """ε after annealing."""
    epsilon_anneal_transitions: int = 800_000
    """Env transitions (summed over envs) over which ε anneals linearly. The paper's "anneal time 100000" counts the
    reference code's per-env step counter (+50 per update of 8 envs), i.e. 800,000 transitions (docs/deviations.md,
    QMIX 2)."""
    mixer_embed_dim: int = 32
    """Mixer embedding width E (paper 32)."""
    mixer_hypernet_hidden: int = 64
    """Hidden width of the mixer's weight hypernetworks (paper 64)."""
    mixer_init_scale: float = 1e-5
    """Orthogonal init scale of the mixer's layers (paper 1e-5)."""
    max_grad_norm: float = 25.0
    """Global-norm gradient clipping (paper 25)."""
    target_update_interval: int = 200
    """Hard copy of the online to the target networks every this many updates (paper 200); unused when
    ``target_update_tau > 0``."""
    target_update_tau: float = 0.0
    """0: hard target copies (``target_update_interval``). In (0, 1]: after every gradient step the target networks
    move to ``tau x online + (1 - tau) x target`` (EPyMARL's ``target_update_interval_or_tau`` <= 1; CASH-MARBLER's
    Robotarium runs: 0.01)."""
    gradient_steps: int = 1
    """Gradient steps per update, each on its own sampled batch (1 = the JaxMARL reference; EPyMARL takes one per
    collected episode, i.e. ``num_envs``)."""
    adam_eps: float = 0.001
    """AdamW epsilon (paper 0.001)."""
    weight_decay: float = 0.00001
    """AdamW weight decay (paper 0.00001)."""
    td_lambda: float = 0.6
    """λ of the TD(λ) targets (paper 0.6)."""
    gamma: float = 0.9
    """Discount factor (paper 0.9)."""
    double_q: bool = True
    """Double Q-learning: the online network picks the next actions, the target network evaluates them."""
    mixer_zero_capabilities: bool | None = None
    """Zero the capability entries of the mixer's global state; None = unless the architecture sees capabilities
    (``Architecture.sees_capabilities``: zeroed for rnn-imp and rnn-id, as the reference's capability-unaware runs)."""


@struct.dataclass
class QMIXState:
    """Per-seed QMIX training state (everything a checkpoint needs to resume exactly)."""

    params: dict
    target_params: dict
    opt_state: Any
    buffer: Any
    key: jax.Array
    update: jax.Array
    team: jax.Array  # [N, m] this seed's fixed training team ('fixed-per-seed'); unused with 'resample'


def epsilon_at(algo: QMIXConfig, transitions):
    """ε after ``transitions`` env transitions: linear from ``epsilon_start`` to ``epsilon_finish``, then flat."""
    fraction = jnp.clip(jnp.asarray(transitions, jnp.float32) / algo.epsilon_anneal_transitions, 0.0, 1.0)
    return algo.epsilon_start + fraction * (algo.epsilon_finish - algo.epsilon_start)


class QMIX:
    """QMIX on the shared engine (see :class:`cashmarl.training.engine.Algorithm`)."""

    @classmethod
    def build(cls, config: config_lib.TrainConfig) -> "QMIX":
        """The algorithm protocol's constructor (the same for every algorithm)."""
        return cls(config)

    def __init__(self, config: config_lib.TrainConfig):
        self.config = config
        algo: QMIXConfig = config.algorithm
        self.algo = algo
        self.programs = ProgramCache()  # the engine's compiled programs of this object
        self.train_env, self.test_env = rollout.make_task_envs(config.task)
        env = self.train_env
        self.num_agents = env.num_agents
        self.max_steps = env.max_steps
        self.env_steps_per_update = algo.num_envs * env.max_steps
        self.num_updates = max(1, math.ceil(config.run.total_timesteps / self.env_steps_per_update))
        self.agent_network = make_agent_network(config_lib.agent_network_config(config), InputSpec.from_env(env))
        self.mixer = QMixer(
            num_agents=env.num_agents,
            embed_dim=algo.mixer_embed_dim,
            hypernet_hidden=algo.mixer_hypernet_hidden,
            init_scale=algo.mixer_init_scale,
        )
        self.state_dim = env.global_state_dim
        zero_caps = algo.mixer_zero_capabilities
        sees = config_lib.architecture_of(config.network.architecture).sees_capabilities
        self.mixer_zero_capabilities = not sees if zero_caps is None else zero_caps
        self.fixed_teams = config.task.team_sampling == "fixed-per-seed"

        # Episodes as buffer items: one item = one whole episode, [T, ...] (reference: flashbax trajectory buffer).
        rows = max(1, algo.buffer_size // algo.num_envs)
        self.buffer = fbx.make_trajectory_buffer(
            add_batch_size=algo.num_envs,
            sample_batch_size=algo.batch_size,
            sample_sequence_length=1,
            period=1,
            # Sample only once a whole batch of distinct episodes is stored (docs/deviations.md, QMIX 3).
            min_length_time_axis=max(1, math.ceil(algo.batch_size / algo.num_envs)),
            max_length_time_axis=rows,
        )
        schedule = (
            optax.linear_schedule(algo.lr, 0.0, self.num_updates * algo.gradient_steps) if algo.lr_linear_decay
            else optax.constant_schedule(algo.lr)
        )
        self.optimizer = optim.clipped(
            optax.adamw(learning_rate=schedule, eps=algo.adam_eps, weight_decay=algo.weight_decay), algo.max_grad_norm
        )
        # jit (one seed, never vmapped): one compile instead of hundreds of tiny op-by-op kernels per seed.
        self._init_jit = jit_host(self._init_state)
        self.evaluator = rollout.config_evaluator(config, self.train_env, self.test_env, self.agent_network)

    # ------------------------------------------------------------------------------------------------ state
    def _example_episode(self):
        env, t = self.train_env, self.max_steps
        n, m, k = env.num_agents, env.num_capabilities, env.num_teammates_observed
        return {
            "inputs": PolicyInputs(
                observation=jnp.zeros((t, n, env.task_obs_dim), jnp.float32),
                capabilities=jnp.zeros((t, n, m), jnp.float32),
                teammate_capabilities=jnp.zeros((t, n, k, m), jnp.float32),
            ),
            "actions": jnp.zeros((t, n), jnp.int32),
            "team_rewards": jnp.zeros((t,), jnp.float32),
            "dones": jnp.zeros((t,), jnp.bool_),
        }

    def _init_state(self, key, team) -> QMIXState:
        key_agent, key_mixer, key_run = jax.random.split(key, 3)
        agent_params = self.agent_network.init(key_agent)
        mixer_params = self.mixer.init(key_mixer, jnp.zeros((1, self.num_agents)), jnp.zeros((1, self.state_dim)))
        params = {"agent": agent_params, "mixer": mixer_params}
        return QMIXState(
            params=params,
            target_params=jax.tree.map(jnp.copy, params),
            opt_state=self.optimizer.init(params),
            buffer=self.buffer.init(self._example_episode()),
            key=key_run,
            update=jnp.zeros((), jnp.int32),
            team=team,
        )

    def init(self, key, seed: int = 0) -> QMIXState:
        """Host-side, per seed: one jit-compiled program (never vmapped: orthogonal inits use QR)."""
        if self.fixed_teams:
            team = seeding.seed_team(self.train_env.teams, self.config.run, seed)
        else:
            team = jnp.zeros((self.num_agents, self.train_env.num_capabilities), jnp.float32)
        return self._init_jit(key, team)

    # ------------------------------------------------------------------------------------------------ acting
    def _exploring_policy(self, epsilon) -> rollout.Policy:
        """Epsilon-greedy acting in ``num_envs`` episodes; its random numbers (``randomness``) are drawn for every
        step before the episode loop (the same numbers as drawing them in ``act``)."""
        network, num_actions = self.agent_network, self.train_env.num_actions
        shape = (self.algo.num_envs, self.num_agents)

        def randomness(key):
            key_explore, key_random = jax.random.split(key)
            return jax.random.uniform(key_explore, shape), jax.random.randint(key_random, shape, 0, num_actions)

        def act(params, carry, inputs, resets, draws):
            carry, q_values = network.step(params, carry, inputs, resets)
            uniform, random_actions = draws
            greedy = jnp.argmax(q_values, axis=-1)
            explore = uniform < epsilon
            return carry, jnp.where(explore, random_actions, greedy).astype(jnp.int32)

        return rollout.Policy(init_carry=network.initial_carry, act=act, randomness=randomness)

    def policy(self):
        """``(params_of, greedy policy)``."""
        return (lambda state: state.params["agent"]), rollout.greedy_policy(self.agent_network)

    def team(self, state: QMIXState):
        """The seed's fixed training team ``[N, m]`` (``task.team_sampling="fixed-per-seed"``), else None."""
        return state.team if self.fixed_teams else None

    def evaluate(self, state: QMIXState, key) -> dict:
        return self.evaluator(state.params["agent"], key, self.team(state))

    # ------------------------------------------------------------------------------------------------ learning
    def _mixer_state(self, inputs: PolicyInputs):
        if self.mixer_zero_capabilities:
            inputs = inputs.replace(
                capabilities=jnp.zeros_like(inputs.capabilities),
                teammate_capabilities=jnp.zeros_like(inputs.teammate_capabilities),
            )
        return rollout.global_state_from_inputs(inputs)

    def loss(self, params, target_params, episodes):
        """TD(λ) QMIX loss on a batch of episodes (time-major ``[T, B, ...]``); returns (loss, aux metrics)."""
        algo = self.algo
        inputs = episodes["inputs"]
        steps, batch = episodes["team_rewards"].shape
        resets = jnp.zeros((steps, batch), bool).at[0].set(True)
        carry = self.agent_network.initial_carry((batch,))
        # Two separate unrolls: stacking online and target parameters on a vmap axis (one scan) measured 1.4-1.6x
        # slower per gradient step and slower to compile on this CPU, because the backward pass then also runs
        # through the target half.
        _, q_online = self.agent_network.unroll(params["agent"], carry, inputs, resets)  # [T, B, N, A]
        _, q_target = self.agent_network.unroll(jax.lax.stop_gradient(target_params["agent"]), carry, inputs, resets)
        actions = episodes["actions"][..., None]
        chosen_q = jnp.take_along_axis(q_online, actions, axis=-1)[..., 0]  # [T, B, N]
        if algo.double_q:
            next_actions = jnp.argmax(jax.lax.stop_gradient(q_online[1:]), axis=-1)[..., None]
        else:
            next_actions = jnp.argmax(q_target[1:], axis=-1)[..., None]
        next_q = jnp.take_along_axis(q_target[1:], next_actions, axis=-1)[..., 0]  # [T-1, B, N]
        mixer_state = self._mixer_state(inputs)  # [T, B, S]
        q_tot = self.mixer.apply(params["mixer"], chosen_q, mixer_state)  # [T, B]
        next_q_tot = self.mixer.apply(target_params["mixer"], next_q, mixer_state[1:])  # [T-1, B]
        # After the episode's last transition there is no next state: bootstrap 0 (dones[-1] is true as well).
        next_values = jnp.concatenate([next_q_tot, jnp.zeros((1, batch), next_q_tot.dtype)], axis=0)
        targets = td_lambda_returns(
            episodes["team_rewards"], next_values, episodes["dones"], algo.gamma, algo.td_lambda
        )
        td_error = q_tot - jax.lax.stop_gradient(targets)
        loss = 0.5 * jnp.mean(td_error**2)
        return loss, {"q_tot": q_tot.mean(), "td_target": targets.mean()}

    def update(self, state: QMIXState):
        algo = self.algo
        key, key_collect, key_sample = jax.random.split(state.key, 3)
        epsilon = epsilon_at(algo, state.update * self.env_steps_per_update)
        collected = rollout.rollout_episodes(
            self.train_env,
            self._exploring_policy(epsilon),
            state.params["agent"],
            key_collect,
            algo.num_envs,
            teams=self.team(state),
        )
        episode_batch = {
            "inputs": collected.inputs,
            "actions": collected.actions,
            "team_rewards": collected.team_rewards,
            "dones": collected.dones,
        }
        # [T, E, ...] -> [E, 1, T, ...]: each env row receives one item (a whole episode) per update.
        items = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1)[:, None], episode_batch)
        buffer = self.buffer.add(state.buffer, items)

        def gradient_step(carry, step_key):
            params, opt_state, target_params = carry
            sampled = self.buffer.sample(buffer, step_key).experience
            episodes = jax.tree.map(lambda x: jnp.swapaxes(x[:, 0], 0, 1), sampled)  # [T, B, ...]
            (loss, aux), grads = jax.value_and_grad(self.loss, has_aux=True)(params, target_params, episodes)
            updates, opt_state = self.optimizer.update(grads, opt_state, params)
            params = optax.apply_updates(params, updates)
            if algo.target_update_tau > 0:
                target_params = optax.incremental_update(params, target_params, algo.target_update_tau)
            return (params, opt_state, target_params), {"loss": loss, "grad_norm": optax.tree.norm(grads), **aux}

        def learn(_):
            carry = (state.params, state.opt_state, state.target_params)
            if algo.gradient_steps == 1:  # no scan: the same program (and numbers) as before gradient_steps existed
                return gradient_step(carry, key_sample)
            carry, metrics = jax.lax.scan(gradient_step, carry, jax.random.split(key_sample, algo.gradient_steps))
            return carry, jax.tree.map(jnp.mean, metrics)

        def wait(_):
            nan = jnp.full((), jnp.nan, jnp.float32)
            return ((state.params, state.opt_state, state.target_params),
                    {"loss": nan, "grad_norm": nan, "q_tot": nan, "td_target": nan})

        (params, opt_state, target_params), learn_metrics = jax.lax.cond(
            self.buffer.can_sample(buffer), learn, wait, None
        )
        update = state.update + 1
        if algo.target_update_tau == 0:
            copy_target = update % algo.target_update_interval == 0
            target_params = jax.tree.map(
                lambda online, target: jnp.where(copy_target, online, target), params, target_params
            )
        train_metrics = {k: v.mean() for k, v in rollout.episode_metrics(collected).items()}
        metrics = {**learn_metrics, **train_metrics, "epsilon": epsilon}
        new_state = state.replace(
            params=params, target_params=target_params, opt_state=opt_state, buffer=buffer, key=key, update=update
        )
        return new_state, metrics


# ---------------------------------------------------------------------------------------------------- registry


# Paper widths (appendix Table "Hyperparameters for QMix"; Table "scale-hyperparams" for 12 robots):
# (CASH hidden, CASH hypernetwork hidden, RNN baselines' hidden); INDV uses the RNN widths (the paper records none).
PAPER_WIDTHS = (64, 32, 128)
PAPER_WIDTHS_12_ROBOTS = {"firefighting": (64, 32, 128), "mining": (128, 64, 256)}

# The Robotarium tasks were trained with EPyMARL's QMIX on MARBLER (CASH-MARBLER), not with the JaxMARL QMIX above:
# paper appendix "QMIX - EPyMARL" (CASH H128 / hypernetworks 64, RNNs H256; torch GRUCells, so the parameter counts
# are 162,245 / 163,781 vs 400,901 / 402,437) and CASH-MARBLER's saved run configs where they differ from the
# paper's Table "Hyperparameters for QMix (EPyMARL)" (docs/robotarium.md, "Training": the configs are what produced
# the paper's numbers). One update collects num_envs episodes and takes num_envs gradient steps: EPyMARL's one
# gradient step per collected episode.
EPYMARL_WIDTHS = (128, 64, 256)
EPYMARL_ALGORITHM = dict(
    lr=1e-4, lr_linear_decay=False, adam_eps=1e-8, weight_decay=0.0,  # torch Adam (paper table: RMSprop 5e-4, decay)
    max_grad_norm=10.0, target_update_tau=0.01,  # soft target updates (paper table: hard copies every 200)
    gamma=0.99, td_lambda=0.0,  # 1-step double-Q targets (paper table: gamma 0.9)
    epsilon_anneal_transitions=50_000, buffer_size=5000, batch_size=32, mixer_embed_dim=32, mixer_hypernet_hidden=64,
    num_envs=8, gradient_steps=8,
)
EPYMARL_TASKS = {
    # task: (t_max of the configs (paper table: 4e6), CASH weight-hypernetwork init scale of the configs)
    "material_transport": (5_050_000, 0.5),
    "predator_capture_prey": (5_050_000, 0.2),
}


def paper_network(task: str, architecture: str, num_agents: int | None = None) -> dict:
    """The paper's QMIX agent network: CASH H64 / hypernetworks 32, RNNs H128 (12 robots: Table
    "scale-hyperparams"), generated output layer, Q head, encoder init scale 2.0. Robotarium tasks: EPyMARL's
    CASH H128 / hypernetworks 64, RNNs H256, PyTorch GRU layout (any team size: the paper deploys the 4-robot
    policies on 12 robots zero-shot)."""
    large = num_agents is not None and num_agents >= 12
    if task in EPYMARL_TASKS:
        cash_hidden, hyper_hidden, rnn_hidden = EPYMARL_WIDTHS
    else:
        cash_hidden, hyper_hidden, rnn_hidden = (PAPER_WIDTHS_12_ROBOTS.get(task, PAPER_WIDTHS) if large
                                                 else PAPER_WIDTHS)
    network = dict(hidden_dim=cash_hidden if architecture == "cash" else rnn_hidden, hyper_hidden_dim=hyper_hidden,
                   head="q", generated_layer="output", encoder_init_scale=2.0)
    if task in EPYMARL_TASKS:
        network["gru_biases"] = "torch"
    return network


def preset(task: str, architecture: str) -> dict:
    """Paper settings for QMIX × task × architecture (appendix Table "Hyperparameters for QMix"; Robotarium tasks:
    EPyMARL's QMIX as CASH-MARBLER ran it, :data:`EPYMARL_ALGORITHM`)."""
    widths = config_lib.paper_network_widths("qmix", task, architecture)
    overrides: dict = {"network": widths, "run": {"total_timesteps": 5_000_000, "eval_interval": 50_000}}
    if task in EPYMARL_TASKS:
        timesteps, hyper_init_scale = EPYMARL_TASKS[task]
        overrides["network"] = {**widths, "hyper_init_scale": hyper_init_scale}
        overrides["algorithm"] = dict(EPYMARL_ALGORITHM)
        overrides["run"] = {"total_timesteps": timesteps, "eval_interval": 50_000}
    # Paper: INDV/RNN-ID train each seed on a single fixed team.
    overrides.update(config_lib.paper_team_section(architecture))
    return overrides


# QMIX on a CPU budget (docs/learning.md): the paper's hyperparameters with a shorter budget, over which the learning
# rate decays; ε still anneals over the paper's 800k transitions. Firefighting needs ~2.5M steps before QMIX
# takes off, Mining ~1M. Mining's 3M (rows Q1, Q5, 5 seeds on validation teams: 0.78 ± 0.19, min 0.59, at 1.5M;
# 0.93 ± 0.05, every seed >= 0.88, at 3M) is a CPU budget too, below the paper's 5M.
CPU_TIMESTEPS = {"firefighting": 3_000_000, "mining": 3_000_000}
# Firefighting copies the online networks to the targets every 50 updates (20k env steps) instead of the paper's 200:
# the seeds take off ~0.5M env steps sooner and end higher (rows QF1r / QF2, 5 seeds at 3M: validation success
# 0.59 +- 0.02 -> 0.64 +- 0.04, at or above on every seed; ID 0.91 -> 0.95). Mining keeps 200 (row Q3: within noise).
CPU_TASK_ALGORITHM = {"firefighting": {"target_update_interval": 50}}
# Robotarium tasks on a CPU (docs/robotarium.md, "Training"; not yet ablated): the JaxMARL QMIX widths (CASH 64/32,
# RNNs 128: the paper's CASH/RNN parameter ratio at a quarter of the compute), 300k env steps, one gradient step per
# update (gradient steps dominate the cost on a CPU) and the paper table's learning rate 5e-4 with linear decay
# (the configs' constant 1e-4 is slow for so short a budget).
CPU_ROBOTARIUM_WIDTHS = (64, 32, 128)
# 300,160 = 536 updates of 8 x 70 steps (Material Transport) = 469 of 8 x 80 (Predator Capture Prey), both multiples
# of 67: chunks of 67 updates (an evaluation at each chunk end) leave no shorter last chunk to compile as well.
CPU_ROBOTARIUM = {"run": {"total_timesteps": 300_160, "chunk_updates": 67, "eval_interval": 67 * 8 * 70},
                  "algorithm": dict(gradient_steps=1, lr=5e-4, lr_linear_decay=True)}


def cpu_preset(task: str, architecture: str) -> dict:
    """The paper's QMIX with a CPU-sized budget (3M env steps for Firefighting and Mining), evaluation every 250k;
    Firefighting trains on the teams that can cover both fires (``config.CPU_TRAIN_TEAMS``) and updates its target
    networks every 50 updates (:data:`CPU_TASK_ALGORITHM`).
    Robotarium tasks: :data:`CPU_ROBOTARIUM` on the EPyMARL settings with CPU-sized networks."""
    overrides = preset(task, architecture)
    if task in EPYMARL_TASKS:
        cash_hidden, hyper_hidden, rnn_hidden = CPU_ROBOTARIUM_WIDTHS
        overrides["network"] = {**overrides["network"], "hidden_dim": cash_hidden if architecture == "cash"
                                else rnn_hidden, "hyper_hidden_dim": hyper_hidden}
        overrides["algorithm"] = {**overrides["algorithm"], **CPU_ROBOTARIUM["algorithm"]}
        overrides["run"] = dict(CPU_ROBOTARIUM["run"])
        return overrides
    overrides["run"] = {"total_timesteps": CPU_TIMESTEPS[task], "eval_interval": 250_000}
    if task in CPU_TASK_ALGORITHM:
        overrides["algorithm"] = {**overrides.get("algorithm", {}), **CPU_TASK_ALGORITHM[task]}
    overrides.update(config_lib.cpu_team_section(task, architecture))
    return overrides


def _check(config: config_lib.TrainConfig) -> None:
    algo: QMIXConfig = config.algorithm
    for name in ("num_envs", "buffer_size", "batch_size", "epsilon_anneal_transitions", "mixer_embed_dim",
                 "mixer_hypernet_hidden", "target_update_interval", "gradient_steps"):
        if getattr(algo, name) < 1:
            raise ValueError(f"algorithm.{name} must be >= 1, got {getattr(algo, name)}")
    for name in ("lr", "max_grad_norm", "adam_eps"):
        if getattr(algo, name) <= 0:
            raise ValueError(f"algorithm.{name} must be > 0, got {getattr(algo, name)}")
    for name in ("gamma", "td_lambda", "epsilon_start", "epsilon_finish", "target_update_tau"):
        if not 0.0 <= getattr(algo, name) <= 1.0:
            raise ValueError(f"algorithm.{name} must be in [0, 1], got {getattr(algo, name)}")
    if algo.batch_size > algo.buffer_size:
        raise ValueError(f"algorithm.batch_size={algo.batch_size} exceeds algorithm.buffer_size={algo.buffer_size}")
    if algo.buffer_size < algo.num_envs:
        raise ValueError(f"algorithm.buffer_size={algo.buffer_size} is smaller than algorithm.num_envs={algo.num_envs}")


def make_train(config: config_lib.TrainConfig):
    """PureJaxRL-style ``train(rng)`` for one QMIX seed (see :func:`cashmarl.training.engine.make_train`)."""
    from cashmarl.training.engine import make_train as _make_train

    return _make_train(config, QMIX(config))


ENTRY = config_lib.register_algorithm(
    config_lib.AlgorithmEntry(name="qmix", config_cls=QMIXConfig, build=QMIX.build, preset=preset,
                              presets={"cpu": cpu_preset}, check=_check, network=paper_network)
)
