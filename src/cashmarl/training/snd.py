"""System Neural Diversity (SND): how differently a team's robots behave because of their capabilities.

Two variants:

* :func:`snd` — shared-parameter policies conditioned on capabilities (CASH, RNN-EXP, RNN-IMP, RNN-ID), the
  paper's modified SND: for robots ``i < j``, the total-variation distance (TVD) between the policy's action
  distributions when robot ``i``'s observation and recurrent state are paired with robot ``i``'s versus robot
  ``j``'s capabilities, averaged over the rollout's observations; SND is the mean over the upper triangle.
* :func:`snd_independent` — per-robot networks (INDV), the original SND of Bettini et al.: for robots ``i < j``,
  network ``i`` and network ``j`` are run on robot ``i``'s observation stream, each with its *own* recurrent state
  (unrolled over that stream from the episode start) and each with the capabilities of its own robot.

"Capabilities of robot j" always means the whole capability block robot ``j`` sees: its ego capabilities *and* its
teammate-capability block (``PolicyInputs.teammate_capabilities[j]``, cyclic or nearest-first for k-NN), as in the
reference's swap of the observation's capability block. Everything is index-based (``N >= 10`` is fine), jit-able
and vectorised over robots (one batched network call per capability source, no Python loop over time).

The NumPy loops :func:`snd_numpy` and :func:`snd_independent_numpy` restate the definitions one sample at a time;
they exist to test the vectorised kernels (and to let a user check a policy of their own), not for production.

References:
  Fu, Jain et al., "Capability-Aware Shared Hypernetworks for Flexible Heterogeneous Multi-Robot Coordination",
  CoRL 2025, appendix "Evaluating Behavioral Diversity with SND".
  Bettini, Shankar and Prorok, "System Neural Diversity: Measuring Behavioral Heterogeneity in Multi-Agent
  Learning", JMLR 2024.
  docs/evaluation.md (definitions), docs/deviations.md (snd) (differences from the reference code).
"""

from __future__ import annotations

from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.tasks.base import PolicyInputs

__all__ = [
    "KINDS",
    "PAIRINGS",
    "action_distribution",
    "total_variation",
    "aggregate",
    "pairwise_distances",
    "independent_pairwise_distances",
    "snd",
    "snd_independent",
    "hidden_states_before",
    "network_snd",
    "snd_numpy",
    "snd_independent_numpy",
]

KINDS = ("q", "logits")
"""``"q"``: per-action values (QMIX, DAgger's regressed outputs) -> softmax(Q / temperature); ``"logits"``: a
stochastic policy's action logits (MAPPO) -> softmax(logits), its own action distribution."""

PAIRINGS = ("upper", "all")
"""``"upper"`` (default, the paper): SND = mean over robot pairs ``i < j`` of ``d(i, j)`` measured on robot ``i``'s
observations. ``"all"``: mean over all ordered pairs ``i != j`` (each pair measured on both robots' observations), the
reference code's aggregation (ref. 49)."""

# step(params, carry [B, N, H], inputs [B, N, ...], resets [B]) -> (carry, out [B, N, A])
StepFn = Callable[[Any, Any, PolicyInputs, jnp.ndarray], tuple[Any, jnp.ndarray]]
# unroll(params, carry [B, N, H], inputs [T, B, N, ...], resets [T, B]) -> (carry, out [T, B, N, A])
UnrollFn = Callable[[Any, Any, PolicyInputs, jnp.ndarray], tuple[Any, jnp.ndarray]]


# ----------------------------------------------------------------------------------------------------------------
# Validation (module boundary: a wrong shape fails with a message, not a broadcast)


def _check_options(kind: str, temperature: Any, pairs: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r} is not supported; allowed: {', '.join(map(repr, KINDS))}")
    if pairs not in PAIRINGS:
        raise ValueError(f"pairs={pairs!r} is not supported; allowed: {', '.join(map(repr, PAIRINGS))}")
    if isinstance(temperature, (int, float)):
        if not temperature > 0:
            raise ValueError(f"temperature={temperature!r} must be > 0")
        if kind == "logits" and temperature != 1.0:
            raise ValueError(
                f"temperature={temperature!r} with kind='logits': a stochastic policy's own distribution is "
                "softmax(logits); temperature applies to kind='q' only"
            )


def _check_rollout_inputs(inputs: PolicyInputs) -> tuple[int, int, int]:
    """Checks the ``[T, B, N, ...]`` layout of rollout inputs and returns ``(T, B, N)``."""
    if not isinstance(inputs, PolicyInputs):
        raise ValueError(f"inputs must be a cashmarl.tasks.base.PolicyInputs, got {type(inputs).__name__}")
    obs, caps, mates = inputs.observation, inputs.capabilities, inputs.teammate_capabilities
    if obs.ndim != 4:
        raise ValueError(f"inputs.observation must be [T, B, N, D], got shape {tuple(obs.shape)}")
    t, b, n = obs.shape[:3]
    if caps.ndim != 4 or tuple(caps.shape[:3]) != (t, b, n):
        raise ValueError(f"inputs.capabilities must be [T={t}, B={b}, N={n}, m], got shape {tuple(caps.shape)}")
    m = caps.shape[3]
    if mates.ndim != 5 or tuple(mates.shape[:3]) != (t, b, n) or mates.shape[4] != m:
        raise ValueError(
            f"inputs.teammate_capabilities must be [T={t}, B={b}, N={n}, K, m={m}], got shape {tuple(mates.shape)}"
        )
    if n < 2:
        raise ValueError(f"SND needs at least 2 robots, got N={n}")
    return t, b, n


def _check_leading(name: str, tree: Any, leading: tuple[int, ...]) -> None:
    for leaf in jax.tree_util.tree_leaves(tree):
        if tuple(leaf.shape[: len(leading)]) != leading:
            raise ValueError(f"{name} must have leading axes {list(leading)}, got a leaf of shape {tuple(leaf.shape)}")


def _resets_or_zeros(resets: Any, shape: tuple[int, ...]) -> jnp.ndarray:
    if resets is None:
        return jnp.zeros(shape, dtype=bool)
    resets = jnp.asarray(resets)
    if tuple(resets.shape) != shape:
        raise ValueError(f"resets must have shape {list(shape)}, got {tuple(resets.shape)}")
    return resets.astype(bool)


def _check_batch_size(source_batch_size: Any) -> None:
    if source_batch_size is not None and (
        isinstance(source_batch_size, bool) or not isinstance(source_batch_size, int) or source_batch_size < 1
    ):
        raise ValueError(f"source_batch_size={source_batch_size!r} must be None (all at once) or a positive integer")


def _map_over_robots(fn: Callable[[jnp.ndarray], jnp.ndarray], n: int, source_batch_size: int | None):
    # vmap evaluates all N capability sources (or streams) at once; lax.map in batches bounds memory for big teams
    # (e.g. CASH generates decoder weights per robot-step: N^2 * T * B * H * A floats at once).
    if source_batch_size is None or source_batch_size >= n:
        return jax.vmap(fn)(jnp.arange(n))
    return jax.lax.map(fn, jnp.arange(n), batch_size=source_batch_size)


# ----------------------------------------------------------------------------------------------------------------
# Kernels


def action_distribution(out: jnp.ndarray, kind: str = "q", temperature: float = 1.0) -> jnp.ndarray:
    """The categorical action distribution behind a network output ``[..., A]``.

    Q-values become ``softmax(Q / temperature)`` (paper: "taking a softmax over the values"; note that the result,
    and so SND, depends on the scale of the Q-values, ref. 50); logits become ``softmax(logits)``.
    """
    if kind == "q":
        out = out / temperature
    return jax.nn.softmax(out, axis=-1)  # max-subtracted internally, as the reference


def total_variation(p: jnp.ndarray, q: jnp.ndarray) -> jnp.ndarray:
    """Total-variation distance ``0.5 * sum_a |p_a - q_a|`` over the last axis, clipped to [0, 1] (rounding)."""
    return jnp.clip(0.5 * jnp.sum(jnp.abs(p - q), axis=-1), 0.0, 1.0)


def aggregate(directed: jnp.ndarray, pairs: str = "upper") -> tuple[jnp.ndarray, jnp.ndarray]:
    """Turns a directed distance matrix into ``(snd, symmetric distance matrix)``.

    ``directed[i, j]`` is measured on robot ``i``'s observations, so it is not symmetric. ``pairs="upper"`` keeps the
    upper triangle (the paper) and mirrors it; ``pairs="all"`` symmetrises ``(D + D^T) / 2`` (the reference's mean over
    ordered pairs). In both cases the SND is the mean of the returned matrix's upper triangle; the diagonal is 0.
    """
    if pairs not in PAIRINGS:
        raise ValueError(f"pairs={pairs!r} is not supported; allowed: {', '.join(map(repr, PAIRINGS))}")
    n = directed.shape[0]
    if directed.shape != (n, n) or n < 2:
        raise ValueError(f"directed distance matrix must be [N, N] with N >= 2, got shape {tuple(directed.shape)}")
    upper = jnp.triu(jnp.ones((n, n), dtype=bool), k=1)
    # "upper" selects the same number into both entries of a pair, so its matrix is exactly symmetric; "all" is
    # symmetric up to one float32 ulp (under jit XLA may contract the mean's scaling and the sum into an FMA with the
    # operands in either order).
    first = jnp.where(upper, directed, directed.T)  # at (i, j) and (j, i): D[min, max], measured on robot min(i, j)
    second = jnp.where(upper, directed.T, directed)  # D[max, min], measured on robot max(i, j)
    matrix = first if pairs == "upper" else 0.5 * (first + second)
    matrix = jnp.where(jnp.eye(n, dtype=bool), 0.0, matrix)
    value = jnp.sum(jnp.where(upper, matrix, 0.0)) / (n * (n - 1) / 2)
    return value, matrix


def _with_capabilities_of(inputs: PolicyInputs, j: jnp.ndarray) -> PolicyInputs:
    """Every robot slot gets robot ``j``'s whole capability block (ego and teammate capabilities)."""
    n = inputs.capabilities.shape[-2]
    caps = jnp.take(inputs.capabilities, j, axis=-2)[..., None, :]
    mates = jnp.take(inputs.teammate_capabilities, j, axis=-3)[..., None, :, :]
    return inputs.replace(
        capabilities=jnp.broadcast_to(caps, inputs.capabilities.shape[:-2] + (n,) + caps.shape[-1:]),
        teammate_capabilities=jnp.broadcast_to(mates, inputs.teammate_capabilities.shape),
    )


def pairwise_distances(
    step_fn: StepFn,
    params: Any,
    carries_before: Any,
    inputs: PolicyInputs,
    resets: Any = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    source_batch_size: int | None = None,
) -> jnp.ndarray:
    """Directed SND distances ``D[i, j]`` of a shared-parameter policy, ``[N, N]``.

    ``D[i, j] = mean_{t, b} TVD(pi(o_i, h_i, c^i), pi(o_i, h_i, c^j))`` where ``o_i = inputs[t, b, i]``'s
    observation, ``h_i = carries_before[t, b, i]`` is robot ``i``'s recurrent state from *before* it processed
    ``o_i`` (ref. 48) and ``c^j`` is robot ``j``'s capability block.

    Args:
      step_fn: ``AgentNetwork.step``: ``(params, carry [B, N, H], inputs [B, N, ...], resets [B]) -> (carry, out
        [B, N, A])``. It must treat robots independently given their own inputs and carry (true of every
        parameter-shared network); use :func:`independent_pairwise_distances` for per-robot networks.
      params: the network parameters.
      carries_before: pytree with leading ``[T, B, N]`` axes: the carry each robot's step received at time ``t``.
      inputs: :class:`PolicyInputs` with leading ``[T, B, N]`` axes (the rollout's observations, in index order).
      resets: optional ``[T, B]`` episode-start flags passed on to ``step_fn`` (which zeroes the carry first); give
        them when ``carries_before`` are the carries as passed to ``step`` during the rollout; leave ``None`` when
        ``carries_before`` already are the states used (zeros at an episode start).
      kind: ``"q"`` or ``"logits"`` (see :data:`KINDS`).
      temperature: softmax temperature for ``kind="q"``.
      source_batch_size: ``None`` evaluates all ``N`` capability sources in one vectorised call; an integer runs
        them in batches of that size (``lax.map``) to bound memory for large teams. Same result.
    """
    _check_options(kind, temperature, "upper")
    _check_batch_size(source_batch_size)
    t, b, n = _check_rollout_inputs(inputs)
    _check_leading("carries_before", carries_before, (t, b, n))
    resets = _resets_or_zeros(resets, (t, b)).reshape(t * b)

    # One batch of T*B samples: the step has no time dependence once the carries are given.
    flatten = lambda x: x.reshape((t * b,) + x.shape[2:])  # noqa: E731
    carry = jax.tree_util.tree_map(flatten, carries_before)
    batch = jax.tree_util.tree_map(flatten, inputs)

    def probabilities_with_capabilities_of(j):
        _, out = step_fn(params, carry, _with_capabilities_of(batch, j), resets)
        if out.ndim != 3 or tuple(out.shape[:2]) != (t * b, n):
            raise ValueError(f"step_fn output must be [B={t * b}, N={n}, A], got shape {tuple(out.shape)}")
        return action_distribution(out, kind, temperature)  # [TB, N, A]

    # probs[j, s, k] = pi(o_k, h_k, c^j) for sample s; the ego distribution of robot i is probs[i, :, i].
    probs = _map_over_robots(probabilities_with_capabilities_of, n, source_batch_size)
    robots = jnp.arange(n)
    own = probs[robots, :, robots]  # [N_i, TB, A]
    swapped = jnp.transpose(probs, (2, 0, 1, 3))  # [N_i, N_j, TB, A]
    return jnp.mean(total_variation(own[:, None], swapped), axis=-1)


def snd(
    step_fn: StepFn,
    params: Any,
    carries_before: Any,
    inputs: PolicyInputs,
    resets: Any = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    pairs: str = "upper",
    source_batch_size: int | None = None,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """SND of a shared-parameter policy conditioned on capabilities: ``(snd scalar, distance matrix [N, N])``.

    See :func:`pairwise_distances` for the arguments and :func:`aggregate` for ``pairs``. The matrix is symmetric
    with a zero diagonal, its entries and the SND lie in [0, 1]. RNN-IMP (capabilities not inputs) gives exactly 0.

    References:
      CASH paper, appendix "Evaluating Behavioral Diversity with SND"; ref. 47-51.
    """
    _check_options(kind, temperature, pairs)
    directed = pairwise_distances(
        step_fn, params, carries_before, inputs, resets, kind=kind, temperature=temperature,
        source_batch_size=source_batch_size,
    )
    return aggregate(directed, pairs)


def independent_pairwise_distances(
    unroll_fn: UnrollFn,
    params: Any,
    initial_carry: Any,
    inputs: PolicyInputs,
    resets: Any = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    source_batch_size: int | None = None,
) -> jnp.ndarray:
    """Directed SND distances of per-robot networks (INDV), ``[N, N]``.

    ``D[i, j] = mean_{t, b} TVD(pi_i(o_i^t, h^i_t, c^i), pi_j(o_i^t, g^j_t, c^j))`` where ``h^i`` and ``g^j`` are the
    recurrent states of network ``i`` and network ``j`` unrolled over robot ``i``'s observation sequence
    ``o_i^0..o_i^t`` from ``initial_carry`` (honouring ``resets``), each fed the capabilities of its own robot
    (robot ``k``'s ego and teammate capabilities for network ``k``). ``pi_i`` on robot ``i``'s stream is exactly what
    robot ``i`` did in the rollout.

    Args:
      unroll_fn: ``AgentNetwork.unroll`` for stacked per-robot parameters (robot slot ``k`` runs network ``k``):
        ``(params, carry [B, N, H], inputs [T, B, N, ...], resets [T, B]) -> (carry, out [T, B, N, A])``.
      initial_carry: pytree with leading ``[B, N]`` axes: the carry at the window's start, which must be an
        episode start (zeros, as ``AgentNetwork.initial_carry``), because network ``j``'s state on robot ``i``'s
        stream is only defined from an episode start.
      inputs: :class:`PolicyInputs` with leading ``[T, B, N]`` axes.
      resets: optional ``[T, B]`` episode-start flags (the rollout's resets), default none.
      source_batch_size: as in :func:`pairwise_distances`, over observation streams.

    References:
      Bettini et al. (2024) SND; ref. 52; docs/deviations.md (snd).
    """
    _check_options(kind, temperature, "upper")
    _check_batch_size(source_batch_size)
    t, b, n = _check_rollout_inputs(inputs)
    _check_leading("initial_carry", initial_carry, (b, n))
    resets = _resets_or_zeros(resets, (t, b))

    def probabilities_on_stream_of(i):
        # Every network k sees robot i's observation, with robot k's own capability block (unchanged).
        observation = jnp.take(inputs.observation, i, axis=2)[:, :, None, :]
        stream = inputs.replace(observation=jnp.broadcast_to(observation, inputs.observation.shape))
        _, out = unroll_fn(params, initial_carry, stream, resets)
        if out.ndim != 4 or tuple(out.shape[:3]) != (t, b, n):
            raise ValueError(f"unroll_fn output must be [T={t}, B={b}, N={n}, A], got shape {tuple(out.shape)}")
        return action_distribution(out, kind, temperature)  # [T, B, N_k, A]

    probs = _map_over_robots(probabilities_on_stream_of, n, source_batch_size)  # [N_i, T, B, N_k, A]
    robots = jnp.arange(n)
    own = probs[robots, :, :, robots]  # [N_i, T, B, A]: network i on its own robot's stream
    others = jnp.moveaxis(probs, 3, 1)  # [N_i, N_j, T, B, A]
    return jnp.mean(total_variation(own[:, None], others), axis=(-2, -1))


def snd_independent(
    unroll_fn: UnrollFn,
    params: Any,
    initial_carry: Any,
    inputs: PolicyInputs,
    resets: Any = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    pairs: str = "upper",
    source_batch_size: int | None = None,
) -> tuple[jnp.ndarray, jnp.ndarray]:
    """SND of per-robot networks (INDV): ``(snd scalar, distance matrix [N, N])``.

    See :func:`independent_pairwise_distances` for the definition and :func:`aggregate` for ``pairs``.
    """
    _check_options(kind, temperature, pairs)
    directed = independent_pairwise_distances(
        unroll_fn, params, initial_carry, inputs, resets, kind=kind, temperature=temperature,
        source_batch_size=source_batch_size,
    )
    return aggregate(directed, pairs)


def hidden_states_before(
    step_fn: StepFn, params: Any, initial_carry: Any, inputs: PolicyInputs, resets: Any = None
) -> tuple[Any, jnp.ndarray]:
    """Re-runs a rollout's policy and records, per step, the carry it used *before* processing ``obs_t``.

    Returns ``(carries_before [T, B, N, H] pytree, out [T, B, N, A])``. The recorded carries already include the
    episode-start resets (zeros where ``resets[t, b]``), so pass them to :func:`snd` without ``resets``.
    """
    t, b, _ = _check_rollout_inputs(inputs)
    resets = _resets_or_zeros(resets, (t, b))

    def one_step(carry, step_inputs):
        x, reset = step_inputs
        used = jax.tree_util.tree_map(
            lambda c: jnp.where(reset.reshape((-1,) + (1,) * (c.ndim - 1)), jnp.zeros_like(c), c), carry
        )
        new_carry, out = step_fn(params, used, x, reset)
        return new_carry, (used, out)

    _, (carries, outs) = jax.lax.scan(one_step, initial_carry, (inputs, resets))
    return carries, outs


def network_snd(network, params: Any, inputs: PolicyInputs, kind: str | None = None):
    """SND of an agent network (``cashmarl.networks``) on whole episodes that start at ``t = 0``: ``(snd, [N, N])``.

    ``inputs`` are the rollout's policy inputs ``[T, B, N, ...]`` (every episode starting at step 0, so the carry
    starts at zero). Shared parameters use :func:`snd` on the observations the rollout produced, each robot with the
    recurrent state it had before acting; per-robot parameters (``network.per_robot_parameters``, INDV) use
    :func:`snd_independent`.
    ``kind`` defaults to the network's head (``"q"`` or ``"logits"``). The one place final and training-time
    evaluation compute SND.
    """
    kind = kind or network.config.head
    t, b, _ = _check_rollout_inputs(inputs)
    resets = jnp.zeros((t, b), bool).at[0].set(True)
    start = network.initial_carry((b,))
    if network.per_robot_parameters:
        return snd_independent(network.unroll, params, start, inputs, resets, kind=kind)
    carries, _ = hidden_states_before(network.step, params, start, inputs, resets)
    return snd(network.step, params, carries, inputs, kind=kind)


# ----------------------------------------------------------------------------------------------------------------
# NumPy reference loops (tests only): one robot, one sample at a time, straight from the definitions.

# robot_policy(carry [H], observation [D], capabilities [m], teammate_capabilities [K, m]) -> (new carry, out [A])
RobotPolicy = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _distribution_numpy(out: np.ndarray, kind: str, temperature: float) -> np.ndarray:
    z = np.asarray(out, dtype=np.float64)
    if kind == "q":
        z = z / temperature
    z = np.exp(z - z.max())
    return z / z.sum()


def _aggregate_numpy(directed: np.ndarray, pairs: str) -> tuple[float, np.ndarray]:
    n = directed.shape[0]
    matrix = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            d = directed[i, j] if pairs == "upper" else 0.5 * (directed[i, j] + directed[j, i])
            matrix[i, j] = matrix[j, i] = d
    pair_values = [matrix[i, j] for i in range(n) for j in range(i + 1, n)]
    return float(np.mean(pair_values)), matrix


def snd_numpy(
    robot_policy: RobotPolicy,
    carries_before: np.ndarray,
    observation: np.ndarray,
    capabilities: np.ndarray,
    teammate_capabilities: np.ndarray,
    resets: np.ndarray | None = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    pairs: str = "upper",
) -> tuple[float, np.ndarray, np.ndarray]:
    """Loop version of :func:`snd` for a shared policy given per robot: ``(snd, matrix, directed matrix)``.

    Arrays are ``[T, B, N, ...]`` (``carries_before [T, B, N, H]``); ``resets [T, B]`` zero the carry first.
    """
    _check_options(kind, temperature, pairs)
    t_len, b_len, n = observation.shape[:3]
    directed = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            distances = []
            for t in range(t_len):
                for b in range(b_len):
                    h = carries_before[t, b, i]
                    if resets is not None and resets[t, b]:
                        h = np.zeros_like(h)
                    o = observation[t, b, i]
                    _, out_own = robot_policy(h, o, capabilities[t, b, i], teammate_capabilities[t, b, i])
                    _, out_swap = robot_policy(h, o, capabilities[t, b, j], teammate_capabilities[t, b, j])
                    p = _distribution_numpy(out_own, kind, temperature)
                    q = _distribution_numpy(out_swap, kind, temperature)
                    distances.append(0.5 * np.abs(p - q).sum())
            directed[i, j] = np.mean(distances)
    value, matrix = _aggregate_numpy(directed, pairs)
    return value, matrix, directed


def snd_independent_numpy(
    network_policy: Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
    initial_carry: np.ndarray,
    observation: np.ndarray,
    capabilities: np.ndarray,
    teammate_capabilities: np.ndarray,
    resets: np.ndarray | None = None,
    *,
    kind: str = "q",
    temperature: float = 1.0,
    pairs: str = "upper",
) -> tuple[float, np.ndarray, np.ndarray]:
    """Loop version of :func:`snd_independent`: ``network_policy(k, carry, obs, caps, teammate_caps)`` is network k.

    ``initial_carry [B, N, H]``; returns ``(snd, matrix, directed matrix)``.
    """
    _check_options(kind, temperature, pairs)
    t_len, b_len, n = observation.shape[:3]

    def distributions(network, stream_robot, b):
        # Network `network` unrolled over robot `stream_robot`'s observations with its own robot's capabilities.
        h = initial_carry[b, network]
        result = []
        for t in range(t_len):
            if resets is not None and resets[t, b]:
                h = np.zeros_like(h)
            h, out = network_policy(
                network,
                h,
                observation[t, b, stream_robot],
                capabilities[t, b, network],
                teammate_capabilities[t, b, network],
            )
            result.append(_distribution_numpy(out, kind, temperature))
        return result

    directed = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            distances = []
            for b in range(b_len):
                for p, q in zip(distributions(i, i, b), distributions(j, i, b)):
                    distances.append(0.5 * np.abs(p - q).sum())
            directed[i, j] = np.mean(distances)
    value, matrix = _aggregate_numpy(directed, pairs)
    return value, matrix, directed
