"""Teams as data: built-in tables equal the paper's appendix, samplers behave, bad team files are rejected."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from cashmarl.tasks import teams as T
from cashmarl.tasks.firefighting import Firefighting

PAPER = Path(__file__).resolve().parents[1].parent / "shared" / "paper" / "000_e254112748231937.txt"

# (task, N, split) -> LaTeX label of the paper's appendix table.
PAPER_TABLES = {
    ("firefighting", 3, "train"): "tab:fire-train-teams",
    ("firefighting", 3, "test"): "tab:fire-test-teams",
    ("mining", 4, "train"): "tab:Mining-train-teams",
    ("mining", 4, "test"): "tab:Mining-test-teams",
    ("firefighting", 12, "train"): "tab:fire-scale-train-teams",
    ("firefighting", 12, "test"): "tab:fire-scale-test-teams",
    ("mining", 12, "train"): "tab:mining-scale-train-teams",
    ("mining", 12, "test"): "tab:mining-scale-test-teams",
}
_PAIR = re.compile(r"\(\s*([0-9.]+)\s*,\s*([0-9.]+)\s*\)")


def _paper_table(label: str) -> list[list[tuple[float, float]]]:
    """Rows ``index & (a, b), (a, b), ... \\\\`` of the tabular just before ``\\label{label}``, in index order."""
    text = PAPER.read_text(encoding="utf-8")
    end = text.index(f"\\label{{{label}}}")
    start = text.rindex("\\begin{tabular}", 0, end)
    rows = {}
    for line in text[start:end].splitlines():
        match = re.match(r"\s*(\d+)\s*&(.*)\\\\", line)
        if match:
            rows[int(match.group(1))] = [(float(a), float(b)) for a, b in _PAIR.findall(match.group(2))]
    assert sorted(rows) == list(range(len(rows))), f"{label}: row indices {sorted(rows)}"
    return [rows[i] for i in range(len(rows))]


# --------------------------------------------------------------------------- (1) built-in tables = paper tables


@pytest.mark.parametrize("task,n,split", sorted(PAPER_TABLES))
def test_builtin_tables_equal_paper_appendix(task, n, split):
    if not PAPER.is_file():
        pytest.skip(f"paper text not found at {PAPER}")
    paper = _paper_table(PAPER_TABLES[(task, n, split)])
    teamset = T.builtin_teams(task, split, n)
    assert teamset.task == task and teamset.capability_names == T.CAPABILITY_NAMES[task]
    assert teamset.team_size == n
    if task == "firefighting" and split == "train":
        # Training robots are a pool, one robot per table row.
        assert teamset.pool is not None and teamset.num_teams is None
        expected = np.array([row[0] for row in paper])
        assert all(len(row) == 1 for row in paper)
        np.testing.assert_array_equal(teamset.pool, expected)
    else:
        assert teamset.teams is not None and teamset.num_teams == len(paper) == 10
        np.testing.assert_array_equal(teamset.teams, np.array(paper))


def test_builtin_entries_match_reference_tables_by_hand():
    # A few cells copied by hand from /work/shared/reference/mpe_tasks.md (sections 2.3, 3.3, 6.4).
    fire = T.builtin_teams("firefighting", "test", 3)
    np.testing.assert_array_equal(fire.teams[0], [[0.09, 3.43], [0.21, 2.94], [0.42, 0.75]])
    np.testing.assert_array_equal(fire.teams[9, 2], [0.47, 0.64])
    pool = T.builtin_teams("firefighting", "train", 3).pool
    np.testing.assert_array_equal(pool, [[0.3, 1], [0.2, 2], [0.1, 3], [0.1, 3], [0.2, 2]])
    mine = T.builtin_teams("mining", "train", 4)
    np.testing.assert_array_equal(mine.teams[2], [[0.0, 0.5], [0.1, 0.4], [0.3, 0.2], [0.5, 0.0]])
    mine_test = T.builtin_teams("mining", "test")  # default size 4
    np.testing.assert_array_equal(mine_test.teams[2, 3], [0.25, 0.0])  # the paper writes "(0.25, 0.  )"
    np.testing.assert_allclose(mine_test.teams[:, :3].sum(-1), 1.0, atol=1e-9)  # strong robots sum to 1
    np.testing.assert_allclose(mine_test.teams[:, 3].sum(-1), 0.25, atol=1e-9)  # weak robot (known_bugs 15)
    fire12 = T.builtin_teams("firefighting", "train", 12)
    assert fire12.pool.shape == (24, 2)
    np.testing.assert_array_equal(fire12.pool[:12], fire12.pool[12:])  # agents 12-23 repeat 0-11
    np.testing.assert_array_equal(fire12.pool[8], [0.15, 2.48])
    np.testing.assert_array_equal(T.builtin_teams("firefighting", "test", 12).teams[0, 11], [0.25, 0.76])
    np.testing.assert_array_equal(T.builtin_teams("mining", "train", 12).teams[5, 0], [0.06, 0.44])
    np.testing.assert_array_equal(T.builtin_teams("mining", "test", 12).teams[8, 7], [1.0, 0.0])


def test_split_aliases_and_reference_split():
    assert T.builtin_teams("mining", "id") == T.builtin_teams("mining", "train")
    assert T.builtin_teams("mining", "ood", 12) == T.builtin_teams("mining", "test", 12)
    assert T.builtin_teams("mining", "train-reference") == T.builtin_teams("mining", "train")
    ref = T.builtin_teams("firefighting", "train-reference")
    # The reference's only training team {(.3,1),(.2,2),(.1,3)}, drawn in random order (known_bugs 1).
    np.testing.assert_array_equal(ref.pool, [[0.3, 1], [0.2, 2], [0.1, 3]])
    assert ref.team_size == 3 and ref.split == "train-reference"
    ref12 = T.builtin_teams("firefighting", "train-reference", 12)
    np.testing.assert_array_equal(ref12.pool, T.builtin_teams("firefighting", "train", 12).pool[:12])


def _covers_two_fires(water, need=0.3):
    """Plain-Python oracle: can the robots be split into two groups of >= need water capacity each?"""
    n = len(water)
    return any(sum(water[i] for i in range(n) if mask >> i & 1) >= need - 1e-9
               and sum(water[i] for i in range(n) if not mask >> i & 1) >= need - 1e-9 for mask in range(2 ** n))


def test_train_feasible_split_is_the_pools_ordered_draws_that_can_cover_both_fires():
    pool = T.builtin_teams("firefighting", "train").pool
    draws = [pool[list(p)] for p in itertools.permutations(range(len(pool)), 3)]
    expected = [d for d in draws if _covers_two_fires(d[:, 0])]
    feasible = T.builtin_teams("firefighting", "train-feasible")
    assert feasible.split == "train-feasible" and not feasible.is_pool
    np.testing.assert_array_equal(feasible.teams, np.array(expected))  # same draws, same order
    # 30 of the 60 ordered draws: {.3,.2,.1} (24 draws: robots 1/4 and 2/3 are copies) and {.3,.2,.2} (6)
    assert len(expected) == 30 and len(draws) == 60
    # the reference's only training team is one of them; {.2,.2,.1} (total 0.5) is not
    assert Firefighting.team_is_feasible([[0.3, 1], [0.2, 2], [0.1, 3]])
    assert not Firefighting.team_is_feasible([[0.2, 2], [0.2, 2], [0.1, 3]])
    # the 12-robot fires are stronger (U(0.3, 0.4)): the rule follows the team size, and the options
    assert not Firefighting.team_is_feasible([[0.06, 1]] * 12)  # 0.36 per fire < 0.4
    assert Firefighting.team_is_feasible([[0.06, 1]] * 12, fire_radius_range=(0.2, 0.3))
    assert Firefighting.team_is_feasible([[0.07, 1]] * 12)  # 0.42 per fire
    assert Firefighting.team_is_feasible([[0.2, 1], [0.1, 1], [0.1, 1]], fire_radius_range=(0.1, 0.2))
    assert not Firefighting.team_is_feasible([[0.3, 1], [0.2, 2], [0.1, 3]], num_fires=3)


def test_train_feasible_split_errors_are_one_line():
    with pytest.raises(ValueError, match="task 'mining' defines no feasible_teams rule"):
        T.builtin_teams("mining", "train-feasible")
    pool12 = T.builtin_teams("firefighting", "train", 12)
    with pytest.raises(ValueError, match=r"a pool of 24 robots has [\d,]+ ordered teams of 12, more than the 100,000"):
        pool12.select(lambda team: True)


def test_train_feasible_keeps_a_pool_whose_weakest_team_is_feasible():
    """Feasibility grows with capacity: if the N weakest robots cover every fire, every draw does, and the 12-robot
    pool (too many draws to list) stays a pool. A pool whose weakest team fails is listed draw by draw instead."""
    pool12 = T.builtin_teams("firefighting", "train", 12)
    weakest = np.sort(pool12.pool[:, 0])[:12]
    assert Firefighting.team_is_feasible(np.stack([weakest, np.ones(12)], -1))
    split12 = T.builtin_teams("firefighting", "train-feasible", 12)
    assert split12.is_pool and split12.split == "train-feasible"
    assert split12.description.startswith("the training teams that can cover every fire")  # not the pool's own
    assert T.builtin_teams("firefighting", "train-feasible").description == split12.description.split(" (")[0]
    np.testing.assert_array_equal(split12.pool, pool12.pool)
    # a random draw of the kept pool is feasible (spot check of the monotonicity argument)
    rng = np.random.default_rng(0)
    for _ in range(20):
        assert Firefighting.team_is_feasible(pool12.pool[rng.choice(24, 12, replace=False)])
    assert not T.builtin_teams("firefighting", "train-feasible").is_pool  # the 3-robot pool's weakest team fails


def test_select_keeps_explicit_teams_in_order_and_rejects_an_empty_result():
    teams = T.builtin_teams("mining", "train")
    kept = teams.select(lambda team: team[0, 0] >= 0.1)
    np.testing.assert_array_equal(kept.teams, teams.teams[teams.teams[:, 0, 0] >= 0.1])
    with pytest.raises(ValueError, match="no team of the 10 passes the selection"):
        teams.select(lambda team: False)


def test_builtin_files_are_package_data():
    resource = T.builtin_team_file("firefighting", "test", 12)
    assert resource.is_file() and resource.name == "firefighting_12_test.yaml"


def test_team_sources_name_packaged_files_by_their_place_in_the_package(tmp_path):
    """Built-in tables are named by package path, not by this machine's absolute path (records written from them
    must read the same everywhere); a user's file keeps the path it was given."""
    assert T.builtin_teams("mining", "test").source == "team file 'cashmarl/tasks/data/mining_4_test.yaml'"
    own = tmp_path / "mine.yaml"
    T.save_teams(T.builtin_teams("mining", "test"), own)
    assert T.load_teams(own, task="mining").source == f"team file '{own}'"


@pytest.mark.parametrize("call,needle", [
    (lambda: T.builtin_teams("soccer", "train"), "'soccer'"),
    (lambda: T.builtin_teams("mining", "holdout"), "'holdout'"),
    (lambda: T.builtin_teams("mining", "validation", 12), "validation"),
    (lambda: T.builtin_teams("mining", "train", 3), "num_agents=3"),
])
def test_builtin_bad_arguments(call, needle):
    with pytest.raises(ValueError) as info:
        call()
    _assert_one_line(info, needle)


# ----------------------------------------------------------------------------------------------- (2) sampling


def _distinct_pool_set(size=7, team_size=3):
    pool = np.stack([np.arange(size) / 10.0, 1.0 + np.arange(size)], axis=1)  # every robot distinct
    return T.TeamSet("firefighting", T.CAPABILITY_NAMES["firefighting"], team_size, pool, None)


@pytest.fixture(scope="module")
def pool_draws():
    teamset = _distinct_pool_set()
    keys = jax.random.split(jax.random.PRNGKey(0), 2000)
    indices = np.asarray(jax.jit(jax.vmap(teamset.sample_indices))(keys))
    samples = np.asarray(jax.jit(jax.vmap(teamset.sample))(keys))
    return teamset, keys, indices, samples


def test_pool_draws_have_no_repeated_robot(pool_draws):
    teamset, _, indices, samples = pool_draws
    assert indices.shape == (2000, 3) and samples.shape == (2000, 3, 2) and samples.dtype == np.float32
    assert all(len(set(row)) == 3 for row in indices.tolist())
    np.testing.assert_array_equal(samples, teamset.pool[indices].astype(np.float32))


def test_pool_draws_cover_every_robot_in_every_slot(pool_draws):
    _, _, indices, _ = pool_draws
    # Whole pool (not just the first N entries, known_bugs 1) and random member order: every robot shows up in
    # every slot, about equally often (expected 2000/7 ~ 286 per robot and slot).
    for slot in range(3):
        counts = np.bincount(indices[:, slot], minlength=7)
        assert counts.min() > 200 and counts.max() < 380, counts


def test_sampling_is_deterministic_per_key(pool_draws):
    teamset, keys, _, samples = pool_draws
    np.testing.assert_array_equal(np.asarray(teamset.sample(keys[5])), samples[5])
    np.testing.assert_array_equal(np.asarray(teamset.sample(keys[5])), np.asarray(teamset.sample(keys[5])))
    assert not np.array_equal(samples[0], samples[1]) or not np.array_equal(samples[1], samples[2])


def test_reference_split_gives_every_permutation_of_the_fixed_team():
    ref = T.builtin_teams("firefighting", "train-reference")
    draws = np.asarray(jax.vmap(ref.sample)(jax.random.split(jax.random.PRNGKey(1), 300)))
    orders = {tuple(row[:, 1].tolist()) for row in draws}  # accelerations 1, 2, 3 identify the robots
    assert orders == {(1.0, 2.0, 3.0), (1.0, 3.0, 2.0), (2.0, 1.0, 3.0), (2.0, 3.0, 1.0), (3.0, 1.0, 2.0),
                      (3.0, 2.0, 1.0)}


def test_team_draws_are_uniform_and_keep_member_order():
    teamset = T.builtin_teams("mining", "test")
    keys = jax.random.split(jax.random.PRNGKey(2), 3000)
    samples = np.asarray(jax.jit(jax.vmap(teamset.sample))(keys))
    table = teamset.teams.astype(np.float32)
    # each sample is exactly one table row, members in table order
    matches = (samples[:, None] == table[None]).all(axis=(2, 3))
    assert (matches.sum(axis=1) == 1).all()
    counts = np.bincount(matches.argmax(axis=1), minlength=10)
    assert counts.min() > 220 and counts.max() < 380, counts  # expected 300 each (sd ~16)
    assert teamset.num_teams == 10


def test_enumerate_and_fixed():
    fire_test = T.builtin_teams("firefighting", "test")
    all_teams = fire_test.enumerate()
    assert all_teams.shape == (10, 3, 2) and all_teams.dtype == jnp.float32
    np.testing.assert_allclose(np.asarray(all_teams), fire_test.teams, rtol=1e-6)
    one = fire_test.fixed(4)
    assert one.num_teams == 1
    np.testing.assert_allclose(np.asarray(one.sample(jax.random.PRNGKey(3))), fire_test.teams[4], rtol=1e-6)
    custom = fire_test.fixed(np.array([[0.1, 1.0], [0.2, 2.0]]))
    assert custom.team_size == 2 and custom.task == "firefighting"
    with pytest.raises(ValueError) as info:
        T.builtin_teams("firefighting", "train").enumerate()
    _assert_one_line(info, "pool")
    with pytest.raises(ValueError) as info:
        fire_test.fixed(10)
    _assert_one_line(info, "10")


def test_every_order_lists_each_team_in_every_order_order_major():
    mining = T.builtin_teams("mining", "test")
    every = mining.every_order()
    assert every.num_teams == 10 * 24 and every.team_size == 4 and every.split == "test"
    np.testing.assert_array_equal(every.teams[:10], mining.teams)  # the listed order comes first
    for t, team in enumerate(mining.teams):
        rows = every.teams[t::10]  # order-major: team t's orders are every 10th row
        want = {tuple(map(tuple, team[list(p)])) for p in itertools.permutations(range(4))}
        got = [tuple(map(tuple, row)) for row in rows]
        assert len(got) == 24 and set(got) == want  # every order once (this table has no repeated robot)
    pool = T.builtin_teams("firefighting", "train")
    assert pool.every_order() is pool  # a pool draws members in random order already
    twelve = T.builtin_teams("mining", "test", num_agents=12)
    with pytest.raises(ValueError) as info:
        twelve.every_order()
    _assert_one_line(info, "every member order of 10 teams of 12 robots is 4,790,016,000 teams")


def test_per_seed_teams_differ_between_seeds():
    mining = T.builtin_teams("mining", "train")
    seeds = np.asarray(T.per_seed_teams(mining, 10, jax.random.PRNGKey(4)))
    assert seeds.shape == (10, 4, 2)
    # 10 seeds over 10 teams: every table team exactly once
    rows = sorted(tuple(s.ravel().round(6)) for s in seeds)
    assert rows == sorted(tuple(t.ravel().round(6)) for t in mining.teams.astype(np.float32))
    more = np.asarray(T.per_seed_teams(mining, 13, jax.random.PRNGKey(4)))
    assert more.shape == (13, 4, 2)
    fire = T.builtin_teams("firefighting", "train")
    fire_seeds = np.asarray(T.per_seed_teams(fire, 5, jax.random.PRNGKey(5)))
    assert fire_seeds.shape == (5, 3, 2)
    assert len({s.tobytes() for s in fire_seeds}) == 5  # distinct teams per seed (known_bugs 57)
    np.testing.assert_array_equal(fire_seeds, np.asarray(T.per_seed_teams(fire, 5, jax.random.PRNGKey(5))))


def test_teamset_is_hashable_by_content():
    a, b = T.builtin_teams("mining", "train"), T.builtin_teams("mining", "train")
    assert a == b and hash(a) == hash(b) and a != T.builtin_teams("mining", "test")
    # usable as a static jit argument (an env holding a TeamSet is hashed by jit)
    sample = jax.jit(lambda key, teamset: teamset.sample(key), static_argnums=1)
    np.testing.assert_array_equal(np.asarray(sample(jax.random.PRNGKey(0), a)),
                                  np.asarray(b.sample(jax.random.PRNGKey(0))))
    with pytest.raises(ValueError):
        a.teams[0, 0, 0] = 1.0  # stored read-only


# ------------------------------------------------------------------------------------- (3) bad inputs rejected


def _assert_one_line(info, needle):
    message = str(info.value)
    assert "\n" not in message, message
    assert needle in message, f"{needle!r} not in {message!r}"


def _fire_file(**overrides):
    data = {
        "task": "firefighting",
        "team_size": 2,
        "teams": [[{"water_capacity": 0.1, "acceleration": 1.0}, {"water_capacity": 0.2, "acceleration": 2.0}]],
    }
    data.update(overrides)
    return {k: v for k, v in data.items() if v is not None}


def _robot(capacity=0.1, accel=1.0):
    return {"water_capacity": capacity, "acceleration": accel}


BAD_MAPPINGS = {
    "unknown task": (_fire_file(task="soccer"), "'soccer'"),
    "missing task": (_fire_file(task=None), "'task'"),
    "unknown field name": (_fire_file(teams=[[{"radius": 0.1, "acceleration": 1.0}, _robot()]]), "'radius'"),
    "allowed names listed": (_fire_file(teams=[[{"radius": 0.1, "acceleration": 1.0}, _robot()]]),
                             "water_capacity, acceleration"),
    "missing field": (_fire_file(teams=[[{"acceleration": 1.0}, _robot()]]), "'water_capacity'"),
    "mining names on fire": (_fire_file(teams=[[{"concrete_capacity": 0.1, "lumber_capacity": 0.1}]]),
                             "'concrete_capacity'"),
    "unknown top-level key": (_fire_file(robots=[]), "'robots'"),
    "bad capabilities list": (_fire_file(capabilities=["water_capacity", "speed"]), "'speed'"),
    "team sizes differ": (_fire_file(team_size=None, teams=[[_robot(), _robot()], [_robot()]]),
                          "team 1 has 1 robots"),
    "team size mismatch": (_fire_file(team_size=3), "team_size is 3"),
    "bad team_size": (_fire_file(team_size=0), "team_size must be a positive integer, got 0"),
    "pool too small": ({"task": "firefighting", "team_size": 3, "pool": [_robot(), _robot()]}, "pool has 2 robots"),
    "pool without team_size": ({"task": "firefighting", "pool": [_robot(), _robot()]}, "team_size"),
    "NaN": (_fire_file(teams=[[_robot(float("nan")), _robot()]]), "nan"),
    "inf": (_fire_file(teams=[[_robot(accel=float("inf")), _robot()]]), "inf"),
    "negative": (_fire_file(teams=[[_robot(), _robot(-0.2)]]), "-0.2"),
    "string value": (_fire_file(teams=[[_robot("0.3"), _robot()]]), "'0.3'"),
    "bool value": (_fire_file(teams=[[_robot(True), _robot()]]), "True"),
    "empty teams": (_fire_file(teams=[]), "empty"),
    "empty team": (_fire_file(team_size=None, teams=[[]]), "empty"),
    "empty pool": ({"task": "firefighting", "team_size": 1, "pool": []}, "empty"),
    "neither pool nor teams": ({"task": "firefighting", "team_size": 2}, "neither"),
    "both pool and teams": (_fire_file(pool=[_robot(), _robot()]), "both"),
    "robot not a mapping": (_fire_file(teams=[[0.3, _robot()]]), "0.3"),
    "list robot without order": (_fire_file(teams=[[[0.1, 1.0], _robot()]]), "capabilities"),
}


@pytest.mark.parametrize("case", sorted(BAD_MAPPINGS))
def test_bad_team_data_rejected_with_one_line_message(case):
    data, needle = BAD_MAPPINGS[case]
    with pytest.raises(ValueError) as info:
        T.load_teams(data)
    _assert_one_line(info, needle)


def test_error_names_offending_robot_position():
    with pytest.raises(ValueError) as info:
        T.load_teams(_fire_file(teams=[[_robot(), _robot(-0.2)]]))
    _assert_one_line(info, "team 0 robot 1 water_capacity")


def test_task_argument_must_agree_with_file():
    with pytest.raises(ValueError) as info:
        T.load_teams(_fire_file(), task="mining")
    _assert_one_line(info, "'mining'")
    assert T.load_teams(_fire_file(task=None), task="firefighting").task == "firefighting"


def test_direct_construction_is_validated():
    names = T.CAPABILITY_NAMES["mining"]
    with pytest.raises(ValueError) as info:
        T.TeamSet("mining", names, 2, np.array([[0.1, np.nan], [0.2, 0.2]]), None)
    _assert_one_line(info, "nan")
    with pytest.raises(ValueError) as info:
        T.TeamSet("mining", ("a", "b"), 2, np.zeros((2, 2)), None)
    _assert_one_line(info, "concrete_capacity")
    with pytest.raises(ValueError) as info:
        T.TeamSet("mining", names, 2, np.zeros((3, 3)), None)
    _assert_one_line(info, "[P, 2]")


@pytest.mark.parametrize("name,text,needle", [
    ("teams.yaml", "task: firefighting\nteams: [[{water_capacity: 0.1, acceleration: 1\n", "cannot parse YAML"),
    ("teams.json", '{"task": "firefighting", "teams": [', "cannot parse JSON"),
    ("teams.txt", "task: firefighting", "'.txt'"),
    ("teams.yaml", "", "empty"),
    ("teams.yaml", "- just\n- a list\n", "expected a mapping"),
    ("teams.json", '{"task": "firefighting", "team_size": 1, "teams": [[{"water_capacity": NaN, '
                   '"acceleration": 1}]]}', "nan"),
])
def test_bad_files_rejected(tmp_path, name, text, needle):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        T.load_teams(path)
    _assert_one_line(info, needle)
    assert name in str(info.value) or needle == "'.txt'"


def test_missing_file_rejected(tmp_path):
    with pytest.raises(ValueError) as info:
        T.load_teams(tmp_path / "nope.yaml")
    _assert_one_line(info, "nope.yaml")
    assert "not found" in str(info.value)


# ------------------------------------------------------------------------------- (4) round trip, (5) JSON + YAML


@pytest.mark.parametrize("task,n,split", sorted(PAPER_TABLES))
@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_save_load_round_trip(tmp_path, task, n, split, suffix):
    original = T.builtin_teams(task, split, n)
    path = T.save_teams(original, tmp_path / f"copy{suffix}")
    loaded = T.load_teams(path)
    assert loaded == original  # content equality: same kind, size and exact float64 values
    assert loaded.split == original.split and loaded.description == original.description
    assert not list(tmp_path.glob(".*.tmp"))  # atomic write leaves no temporary behind


def test_yaml_and_json_user_files_load_identically(tmp_path):
    robots = [[{"concrete_capacity": 0.7, "lumber_capacity": 0.3}, {"lumber_capacity": 0.0, "concrete_capacity": 1}]]
    (tmp_path / "mine.json").write_text(json.dumps({"task": "mining", "teams": robots}))
    (tmp_path / "mine.yml").write_text(
        "task: mining\nteams:\n  - - {concrete_capacity: 0.7, lumber_capacity: 0.3}\n"
        "    - {lumber_capacity: 0.0, concrete_capacity: 1}\n")
    # list robots are allowed once 'capabilities' gives their order (here lumber first)
    (tmp_path / "mine_lists.yaml").write_text(
        "task: mining\ncapabilities: [lumber_capacity, concrete_capacity]\nteams:\n  - [[0.3, 0.7], [0.0, 1.0]]\n")
    loaded = [T.load_teams(tmp_path / f) for f in ("mine.json", "mine.yml", "mine_lists.yaml")]
    for teamset in loaded:
        assert teamset.team_size == 2  # inferred from the teams
        np.testing.assert_array_equal(teamset.teams, [[[0.7, 0.3], [1.0, 0.0]]])
    assert loaded[0] == loaded[1] == loaded[2]


def test_resolve_teams():
    assert T.resolve_teams("test", "mining", 12) == T.builtin_teams("mining", "test", 12)
    mapping = _fire_file()
    assert T.resolve_teams(mapping, "firefighting").team_size == 2
    with pytest.raises(ValueError) as info:
        T.resolve_teams(mapping, "firefighting", num_agents=3)
    _assert_one_line(info, "num_agents=3")
    teamset = T.builtin_teams("firefighting", "train")
    assert T.resolve_teams(teamset, "firefighting", 3) is teamset


def test_per_seed_teams_of_a_capability_distribution_are_drawn_from_it_and_distinct():
    import jax

    import cashmarl
    from cashmarl.tasks.teams import per_seed_teams

    sets = cashmarl.make("material_transport", teams="train").teams  # CapabilitySets: per-class value lists
    drawn = np.asarray(per_seed_teams(sets, 4, jax.random.PRNGKey(0)))
    assert drawn.shape == (4, sets.team_size, sets.num_capabilities)
    assert len({team.tobytes() for team in drawn}) == 4  # distinct where the distribution allows
    allowed = np.asarray(sets.value_sets())  # [N, m, values]: what each robot slot may take
    for team in drawn:
        for slot, robot in enumerate(team):
            for c, value in enumerate(robot):
                assert np.isclose(allowed[slot, c], value).any(), (slot, c, value)
    np.testing.assert_array_equal(drawn, np.asarray(per_seed_teams(sets, 4, jax.random.PRNGKey(0))))
