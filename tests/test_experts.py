"""Expert policies: enumeration order against the reference's, the steering rule, and success on fixed seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import cashmarl
from cashmarl.algorithms import dagger
from cashmarl.tasks import mpe
from cashmarl.tasks.experts import fire_assignments, first_best, rollout_success, set_partitions
from cashmarl.tasks.firefighting import FirefightingState
from cashmarl.tasks.mining import LANDMARK_POS, MiningState
from cashmarl.training import config as config_lib
from cashmarl.training import engine


def stirling2(n, k):
    """Stirling numbers of the second kind by the textbook recurrence."""
    if n == k:
        return 1
    if k == 0 or k > n:
        return 0
    return k * stirling2(n - 1, k) + stirling2(n - 1, k - 1)


def test_set_partitions_match_the_reference_order_and_counts():
    # mpe_tasks.md §5.1: more_itertools.set_partitions(range(3), k=2) order
    assert set_partitions([0, 1, 2], 2) == [[[0], [1, 2]], [[0, 1], [2]], [[1], [0, 2]]]
    for n, k in [(4, 2), (5, 3), (6, 2)]:
        partitions = set_partitions(list(range(n)), k)
        assert len(partitions) == stirling2(n, k)
        assert len({tuple(tuple(sorted(b)) for b in p) for p in partitions}) == len(partitions)
        assert all(sorted(x for b in p for x in b) == list(range(n)) for p in partitions)


def test_all_assignments_list_the_reference_ones_first():
    reference = fire_assignments(3, 2, "reference")
    everything = fire_assignments(3, 2, "all")
    np.testing.assert_array_equal(reference, [[0, 1, 1], [0, 0, 1], [1, 0, 1]])
    np.testing.assert_array_equal(everything[:3], reference)
    assert len({tuple(r) for r in everything}) == 8 == len(everything)
    assert fire_assignments(12, 2, "all").shape == (4096, 12)
    with pytest.raises(ValueError):
        fire_assignments(3, 2, "best")


def test_first_best_breaks_ties_key_by_key_then_by_index():
    score = jnp.array([1.0, 3.0, 3.0, 3.0, 2.0])
    assert int(first_best(score)) == 1  # as argmax
    assert int(first_best(score, jnp.array([0.0, 5.0, 4.0, 4.0, 0.0]))) == 2  # lowest key among the best
    assert int(first_best(score, jnp.array([0.0, 5.0, 4.0, 4.0, 0.0]), jnp.array([0.0, 0.0, 2.0, 1.0, 0.0]))) == 3


def test_steering_rule_ties_and_target():
    position = jnp.zeros((5, 2))
    target = jnp.array([[-1.0, 0.0], [1.0, 1.0], [0.0, -2.0], [0.3, 0.31], [0.0, 0.0]])
    # -x; +x before +y on a tie; -y; +y dominant; no-op at the target
    np.testing.assert_array_equal(mpe.greedy_direction_actions(position, target), [1, 2, 3, 4, 0])


def test_firefighting_expert_sends_enough_water_to_each_fire():
    # fire 0 (at +x) needs 0.35, fire 1 (at -x) needs 0.2; capacities 0.3, 0.2, 0.1. Only robots {0, 2} -> fire 0
    # and {1} -> fire 1 covers both: a swapped assignment the reference never generates (block g -> fire g).
    state = FirefightingState(
        agent_pos=jnp.zeros((3, 2)), agent_vel=jnp.zeros((3, 2)),
        fire_pos=jnp.array([[0.8, 0.0], [-0.8, 0.0]]), fire_radius=jnp.array([0.35, 0.2]),
        capabilities=jnp.array([[0.3, 1.0], [0.2, 2.0], [0.1, 3.0]]), step=jnp.asarray(0),
    )
    actions = cashmarl.expert_policy("firefighting")(jax.random.PRNGKey(0), state)
    assert [int(actions[f"agent_{i}"]) for i in range(3)] == [2, 1, 2]  # +x, -x, +x
    reference = cashmarl.expert_policy("firefighting", assignment="reference", tie_break="index")(
        jax.random.PRNGKey(0), state)
    # reference candidates score -0.05 ({0} | {1,2}), -0.1 ({0,1} | {2}), -0.15 ({1} | {0,2}): the first wins
    assert [int(reference[f"agent_{i}"]) for i in range(3)] == [2, 1, 1]
    with pytest.raises(ValueError, match="unknown option"):
        cashmarl.expert_policy("firefighting", speed="x")
    with pytest.raises(ValueError, match="tie_break must be one of"):
        cashmarl.expert_policy("firefighting", tie_break="x")


def _random_fire_states(count, seed=0, num_agents=3):
    rng = np.random.default_rng(seed)
    return [FirefightingState(
        agent_pos=jnp.asarray(rng.uniform(-1, 1, (num_agents, 2)), jnp.float32), agent_vel=jnp.zeros((num_agents, 2)),
        fire_pos=jnp.asarray(rng.uniform(-1, 1, (2, 2)), jnp.float32),
        fire_radius=jnp.asarray(rng.uniform(0.2, 0.3, 2), jnp.float32),
        capabilities=jnp.asarray(np.stack([rng.choice([0.1, 0.2, 0.3], num_agents),
                                           rng.choice([1.0, 2.0, 3.0], num_agents)], -1), jnp.float32),
        step=jnp.asarray(0)) for _ in range(count)]


def _arrival_oracle(state):
    """Plain Python: the fire of each robot under the rule "best coverage score, then the earliest last arrival
    (distance to the fire's edge / acceleration), then the least summed arrival, then the first in
    fire_assignments' order"; returns each robot's target point."""
    pos, fires = np.asarray(state.agent_pos, float), np.asarray(state.fire_pos, float)
    radius, caps = np.asarray(state.fire_radius, float), np.asarray(state.capabilities, float)
    best = None
    for rank, row in enumerate(fire_assignments(len(pos), len(fires), "all").tolist()):
        sent = [sum(caps[n, 0] for n in range(len(pos)) if row[n] == g) for g in range(len(fires))]
        score = sum(0.0 if sent[g] >= radius[g] else sent[g] - radius[g] for g in range(len(fires)))
        arrival = [max(0.0, float(np.hypot(*(pos[n] - fires[row[n]]))) - radius[row[n]]) / caps[n, 1]
                   for n in range(len(pos))]
        key = (-round(score, 6), round(max(arrival), 6), round(sum(arrival), 6), rank)
        if best is None or key < best[0]:
            best = (key, row)
    return fires[best[1]]  # each robot's target: its fire's centre


def _steers_to(expert, states, oracle):
    """Per state, whether ``expert`` drives every robot towards the target the plain-Python ``oracle`` picks."""
    expert = jax.jit(expert)
    agrees = []
    for state in states:
        want = mpe.greedy_direction_actions(state.agent_pos, jnp.asarray(oracle(state), jnp.float32))
        got = expert(jax.random.PRNGKey(0), state)
        agrees.append(np.array_equal([int(got[f"agent_{i}"]) for i in range(len(got))], np.asarray(want)))
    return agrees


def _assert_expert_steers_to(task, states, oracle, **options):
    """The task's expert drives every robot towards the target the plain-Python ``oracle`` picks."""
    agrees = _steers_to(cashmarl.expert_policy(task, **options), states, oracle)
    departs = np.flatnonzero(~np.array(agrees))
    assert not departs.size, f"the {task} expert {options} departs from the oracle on states {departs}"


def test_firefighting_expert_breaks_ties_by_the_last_robots_arrival():
    _assert_expert_steers_to("firefighting", _random_fire_states(40), _arrival_oracle)


def _renumbering_changes(task, rules, states, fields):
    """Per tie-break rule, how many of ``states`` get actions that change (beyond the renumbering itself) when the
    robots are renumbered cyclically, ``fields`` being the per-robot state arrays."""
    num_agents = states[0].agent_pos.shape[0]
    perm = np.roll(np.arange(num_agents), -1)

    def acts(expert, state):
        out = expert(jax.random.PRNGKey(0), state)
        return np.array([int(out[f"agent_{i}"]) for i in range(num_agents)])

    changed = {}
    for rule in rules:
        expert = jax.jit(cashmarl.expert_policy(task, tie_break=rule))
        changed[rule] = sum(
            not np.array_equal(acts(expert, state)[perm],
                               acts(expert, state.replace(**{f: getattr(state, f)[perm] for f in fields})))
            for state in states)
    return changed


def test_arrival_tie_break_follows_the_robots_not_their_numbers():
    """Renumbering the robots renumbers the arrival expert's actions; the reference's index rule does not (robot 0's
    group goes to fire 0), which is why its labels depend on something a robot cannot observe."""
    changed = _renumbering_changes("firefighting", ("arrival", "index"), _random_fire_states(60, seed=1),
                                   ("agent_pos", "agent_vel", "capabilities"))
    assert changed["arrival"] == 0 and changed["index"] > 5


def _random_mining_states(count, seed=0, num_agents=4):
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(count):
        loaded = rng.random(num_agents) < 0.4
        material = rng.integers(0, 2, num_agents)
        caps = rng.choice([0.0, 0.1, 0.2, 0.3, 0.4, 0.5], (num_agents, 2))
        payload = np.zeros((num_agents, 2))
        payload[loaded, material[loaded]] = caps[loaded, material[loaded]]
        states.append(MiningState(
            agent_pos=jnp.asarray(rng.uniform(-1, 1, (num_agents, 2)), jnp.float32),
            agent_vel=jnp.zeros((num_agents, 2)), payload=jnp.asarray(payload, jnp.float32),
            quota=jnp.asarray(-rng.choice([0.0, 0.2, 0.4, 0.6, 0.8], 2), jnp.float32),
            capabilities=jnp.asarray(caps, jnp.float32), makespan=jnp.asarray(50), step=jnp.asarray(0)))
    return states


def _capacity_oracle(state):
    """Plain Python: each robot's material under "best quota score, then most capacity sent, then the least summed
    distance of the empty robots to their deposits' half-way points, then the lowest split code"; returns each
    robot's target point."""
    pos, caps = np.asarray(state.agent_pos, float), np.asarray(state.capabilities, float)
    quota, empty = np.asarray(state.quota, float), ~np.asarray(state.payload).any(-1)
    n, best = len(pos), None
    for code in range(2 ** n):
        split = [(code >> i) & 1 for i in range(n)]  # 1 = lumber
        lumber = sum(caps[i, 1] for i in range(n) if split[i])
        concrete = sum(caps[i, 0] for i in range(n) if not split[i])
        score = min(lumber, -quota[1]) + min(concrete, -quota[0])
        travel = sum(float(np.hypot(*(pos[i] - 0.5 * LANDMARK_POS[split[i]]))) for i in range(n) if empty[i])
        key = (-round(score, 5), -round(lumber + concrete, 5), round(travel, 5), code)
        if best is None or key < best[0]:
            best = (key, split)
    return 0.5 * LANDMARK_POS[np.where(empty, best[1], 2)]  # empty: its deposit's half-way point; loaded: the site's


def test_mining_expert_breaks_ties_by_capacity_sent_then_distance():
    _assert_expert_steers_to("mining", _random_mining_states(40), _capacity_oracle, tie_break="capacity")
    with pytest.raises(ValueError, match="tie_break must be one of"):
        cashmarl.expert_policy("mining", tie_break="arrival")


def test_dagger_labels_with_the_tie_break_its_config_names():
    """``algorithm.expert_tie_break`` reaches the expert DAgger imitates (rows D20 / D28 without a patch); the
    states are ones where the default rule labels otherwise, so the check can fail."""
    states = _random_mining_states(40)

    def dagger_expert(**algorithm):
        config = config_lib.build_config("dagger", "mining", "cash", overrides={"algorithm": algorithm})
        return engine.build_algorithm(config).expert

    assert all(_steers_to(dagger_expert(expert_tie_break="capacity"), states, _capacity_oracle))
    assert not all(_steers_to(dagger_expert(), states, _capacity_oracle))  # the default ('index') differs somewhere


def test_a_named_tie_break_wins_over_the_reference_experts():
    """``reference_expert`` with ``expert_tie_break='arrival'``: the reference's set partitions, ties by arrival."""
    states = _random_fire_states(40, seed=3)
    combined = dagger.expert_for("firefighting", True, "arrival")
    want = cashmarl.expert_policy("firefighting", assignment="reference", tie_break="arrival")
    reference = dagger.expert_for("firefighting", True)

    def acts(expert):
        expert = jax.jit(expert)
        return [[int(a) for a in expert(jax.random.PRNGKey(0), s).values()] for s in states]

    assert acts(combined) == acts(want)
    assert acts(combined) != acts(reference)


def test_mining_capacity_tie_break_follows_the_robots_not_their_numbers():
    changed = _renumbering_changes("mining", ("capacity", "index"), _random_mining_states(60, seed=1),
                                   ("agent_pos", "agent_vel", "capabilities", "payload"))
    assert changed["capacity"] == 0 and changed["index"] > 3


@pytest.mark.timeout(240)
@pytest.mark.parametrize(
    "name,teams,threshold",
    # train-feasible: the whole pool's teams that team_is_feasible admits; the expert must then succeed everywhere
    # (on the whole pool it succeeds on about half, docs/tasks.md).
    [("firefighting", "train-reference", 0.95), ("firefighting", "train-feasible", 0.95), ("mining", "train", 0.95)],
)
def test_expert_success_on_fixed_seeds(name, teams, threshold):
    env = cashmarl.make(name, teams=teams)
    metrics, team_return = jax.jit(lambda k: rollout_success(env, cashmarl.expert_policy(name), k, 64))(
        jax.random.PRNGKey(0)
    )
    assert float(metrics["success"]) >= threshold
    assert float(team_return) > 0
    if name == "mining":
        assert float(metrics["makespan"]) < 50
