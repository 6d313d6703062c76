"""`cashmarl render`: the recorded episode matches a plain step loop, GIFs have one frame per state, bad input
writes nothing."""

from __future__ import annotations


import jax
import numpy as np
import pytest
from PIL import Image

import cashmarl
from cashmarl import cli
from cashmarl.evaluation import render

SHORT = 5  # steps per episode in these tests (frames = SHORT + 1); the default episode has 50


@pytest.fixture(scope="module")
def short_fire():
    env = cashmarl.make("firefighting", teams="test", max_steps=SHORT)
    team = np.asarray(env.teams.enumerate()[2])
    record = render.play_episode(env, render.expert_actor(env), None, team, jax.random.PRNGKey(3))
    return env, team, record


def test_recorded_episode_equals_a_plain_step_loop(short_fire):
    env, team, record = short_fire
    expert = cashmarl.expert_policy("firefighting")
    state = jax.tree.map(lambda x: x[0], record.states)  # frame 0 = the reset state
    np.testing.assert_allclose(state.capabilities, team)
    np.testing.assert_allclose(state.agent_pos, 0.0)  # robots start at the depot
    for t in range(SHORT):
        actions = expert(jax.random.PRNGKey(t), state)
        _, state, rewards, _, info = env.step_env(jax.random.PRNGKey(100 + t), state, actions)
        frame = jax.tree.map(lambda x: x[t + 1], record.states)
        np.testing.assert_allclose(frame.agent_pos, state.agent_pos, rtol=1e-6, atol=1e-6)
        assert record.team_rewards[t] == pytest.approx(float(sum(rewards.values())), rel=1e-5, abs=1e-5)
        assert bool(record.success[t]) == bool(info["success"])
        np.testing.assert_allclose(record.fire_coverage[t + 1], env.fire_coverage(state), atol=1e-6)
    assert record.num_frames == SHORT + 1
    assert np.any(record.states.agent_pos[-1] != 0.0), "the expert should have moved the robots"


def test_gif_has_one_frame_per_state_and_frames_differ(short_fire, tmp_path):
    env, _, record = short_fire
    frames = render.render_episode(env, record, label="test")
    path = render.write_gif(frames, tmp_path / "fire.gif", fps=5)
    with Image.open(path) as gif:
        assert gif.n_frames == SHORT + 1
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"))
        gif.seek(SHORT)
        last = np.asarray(gif.convert("RGB"))
    assert first.shape == last.shape and not np.array_equal(first, last)
    assert [p.name for p in tmp_path.iterdir()] == ["fire.gif"]  # no temporary left behind


def test_mining_expert_gif_via_the_command(tmp_path, monkeypatch):
    # The command with the default episode length: 50 steps + the reset frame.
    out = tmp_path / "mining.gif"
    assert cli.main(["render", "--policy", "expert", "--task", "mining", "--team", "3", "--out", str(out)]) == 0
    with Image.open(out) as gif:
        assert gif.n_frames == 51


def _render(argv):
    return cli.main(["render", *argv])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--policy", "expert", "--out", "{d}/x.gif"], "needs --task"),
        (["--policy", "expert", "--task", "volcano", "--out", "{d}/x.gif"], "volcano"),
        (["--policy", "expert", "--task", "firefighting", "--out", "{d}/x.png"], "must end in .gif"),
        (["--policy", "expert", "--task", "firefighting", "--out", "{d}/missing/x.gif"], "does not exist"),
        (["--policy", "expert", "--task", "firefighting", "--team", "0.2,1;0.3", "--out", "{d}/x.gif"], "robot 1"),
        (["--policy", "expert", "--task", "firefighting", "--team", "99", "--out", "{d}/x.gif"], "out of range"),
        (["--policy", "wizard", "--task", "firefighting", "--out", "{d}/x.gif"], "wizard"),
        (["{d}/no-such-run", "--out", "{d}/x.gif"], "does not exist"),
    ],
)
def test_bad_input_gives_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    argv = [a.replace("{d}", str(tmp_path)) for a in argv]
    assert _render(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("cashmarl: error:") and message in err
    assert list(tmp_path.iterdir()) == []


def test_a_failure_while_writing_leaves_no_file(short_fire, tmp_path, monkeypatch):
    env, _, record = short_fire
    frames = render.render_episode(env, record)

    def broken_save(self, *args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(Image.Image, "save", broken_save)
    with pytest.raises(OSError):
        render.write_gif(frames, tmp_path / "broken.gif")
    assert list(tmp_path.iterdir()) == []


def test_inline_team_parsing_follows_capability_order():
    env = cashmarl.make("firefighting")
    team = render.parse_team(" 0.3,1 ; 0.2,2;0.1,3 ", env)
    np.testing.assert_array_equal(team, np.array([[0.3, 1], [0.2, 2], [0.1, 3]], np.float32))
    with pytest.raises(ValueError, match="finite numbers >= 0"):
        render.parse_team("0.3,-1;0.2,2;0.1,3", env)
