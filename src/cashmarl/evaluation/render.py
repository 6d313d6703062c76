"""``cashmarl render``: an animated GIF of one episode, so a user can see what a team does.

One frame per env step plus one for the reset state (``max_steps + 1`` = 51 frames). Each frame is drawn by the
``draw`` function of the task's registry entry (:mod:`cashmarl.tasks.drawing`; tasks without one get numbered robots).
Robots are drawn by their capabilities, never by a physical field reused for a meaning:

* Firefighting: marker area ∝ water capacity, colour = acceleration (colour bar); fires are circles of their
  radius (= the coverage they need), red while uncovered, blue once the water capacity inside them reaches their
  strength, labelled ``coverage / strength``.
* Mining: each robot is a two-colour pie of its concrete (grey) vs lumber (brown) capacity, size ∝ total capacity,
  with a ring in the colour of the material it carries (payload amount as a label); the two deposits and the
  construction site are circles, remaining quotas in the panel text.

The title shows the step, this step's team reward, the return so far and whether the task is solved now
(``info["success"]``).

The episode is one jit-compiled ``lax.scan`` that keeps every state (the evaluation rollout keeps only policy
inputs; rendering needs positions, fires and payloads, and the expert acts on states, not on policy inputs). The GIF
is written with Pillow to a temporary file and renamed, so a failure leaves no partial file.

The task layouts are described in docs/tasks.md.
"""

from __future__ import annotations

import functools
import io
import math
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.io import atomic_write, check_output_file

__all__ = ["EpisodeRecord", "episode_trajectory", "play_episode", "render_episode", "render_gif", "parse_team",
           "expert_actor"]

# act(key, state, carry) -> (actions {agent: int32}, carry)
Actor = Callable[[Any, Any, Any], tuple[dict, Any]]

class EpisodeRecord:
    """One played episode on the host (NumPy): ``states`` ``[T+1, ...]`` per field (reset first), ``team_rewards``
    ``[T]``, ``success`` ``[T]``, and for Firefighting ``fire_coverage`` ``[T+1, L]``."""

    def __init__(self, states, team_rewards, success, fire_coverage=None):
        self.states, self.team_rewards, self.success, self.fire_coverage = states, team_rewards, success, fire_coverage

    @property
    def num_frames(self) -> int:
        return int(self.states.step.shape[0])


def expert_actor(env) -> Actor:
    """The task's hand-coded expert as an :data:`Actor` (it needs no carry)."""
    from cashmarl.tasks.registry import expert_policy

    expert = expert_policy(env.name)
    return lambda key, state, carry: (expert(key, state), carry)


def episode_trajectory(env, act: Actor, initial_carry, team, key):
    """``(states [T+1, ...], team_rewards [T], success [T], fire_coverage [T+1, L] or None)``: one episode of
    ``env.max_steps`` steps with the explicit ``team [N, m]``, every state kept (reset first, no auto-reset).

    Pure JAX (jit / vmap over teams and keys): the one episode loop of :func:`play_episode` and the failure
    analysis of ``benchmarks/mining_failures.py``.
    """
    key_reset, key_steps = jax.random.split(key)
    _, state = env.reset_to_team(key_reset, jnp.asarray(team, jnp.float32))

    def one_step(loop, step_key):
        state, carry = loop
        key_act, key_env = jax.random.split(step_key)
        actions, carry = act(key_act, state, carry)
        _, state, rewards, _, info = env.step_env(key_env, state, actions)
        return (state, carry), (state, sum(rewards[agent] for agent in env.agents), info["success"])

    _, (states, team_rewards, success) = jax.lax.scan(
        one_step, (state, initial_carry), jax.random.split(key_steps, env.max_steps)
    )
    states = jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), state, states)
    coverage = jax.vmap(env.fire_coverage)(states) if hasattr(env, "fire_coverage") else None
    return states, team_rewards, success, coverage


def play_episode(env, act: Actor, initial_carry, team, key) -> EpisodeRecord:
    """Plays one episode of ``env.max_steps`` steps with the explicit ``team [N, m]``, keeping every state."""
    episode = jax.jit(functools.partial(episode_trajectory, env, act))
    states, team_rewards, success, coverage = jax.device_get(episode(initial_carry, team, key))
    return EpisodeRecord(states, np.asarray(team_rewards), np.asarray(success), coverage)


# ---------------------------------------------------------------------------------------------------------------
# Drawing


def _limits(record: EpisodeRecord) -> tuple[float, float]:
    extent = float(np.max(np.abs(record.states.agent_pos))) if record.states.agent_pos.size else 1.0
    return -max(1.25, extent + 0.15), max(1.25, extent + 0.15)


def render_episode(env, record: EpisodeRecord, *, label: str = "", dpi: int = 80) -> list:
    """The frames of an episode as Pillow images (one per state: reset + one per step)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from PIL import Image

    from cashmarl.tasks.drawing import draw_robots
    from cashmarl.tasks.registry import task_entry

    draw = task_entry(env.name).draw or draw_robots
    frames = []
    low, high = _limits(record)
    figure, ax = plt.subplots(figsize=(5.2, 5.6), dpi=dpi)
    try:
        cumulative = np.concatenate([[0.0], np.cumsum(record.team_rewards)])
        for t in range(record.num_frames):
            ax.cla()
            ax.set_xlim(low, high)
            ax.set_ylim(low, high)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            legend = draw(ax, env, record, t)
            if t == 0:
                status = "reset"
            else:
                solved = "yes" if bool(record.success[t - 1]) else "no"
                status = f"reward {record.team_rewards[t - 1]:+.2f}  return {cumulative[t]:+.1f}  success {solved}"
            ax.set_title(f"{label}\nstep {t}/{record.num_frames - 1}   {status}", fontsize=9)
            ax.set_xlabel(legend, fontsize=7)
            buffer = io.BytesIO()
            figure.savefig(buffer, format="png", dpi=dpi)
            buffer.seek(0)
            frames.append(Image.open(buffer).convert("RGB"))
    finally:
        plt.close(figure)
    return frames


def _check_out_path(out) -> Path:
    return check_output_file(out, what="--out", suffixes=(".gif",))


def check_fps(fps) -> float:
    """``fps`` as a float if it is a finite number > 0; else a one-line ValueError (checked before rendering)."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not math.isfinite(fps) or fps <= 0:
        raise ValueError(f"fps={fps!r} is not allowed; frames per second must be a finite number > 0")
    return float(fps)


def write_gif(frames: list, out, fps: float = 10.0) -> Path:
    """Writes Pillow frames as a looping GIF, atomically (temporary file + rename)."""
    out = _check_out_path(out)
    if not frames:
        raise ValueError("no frames to write")
    fps = check_fps(fps)
    palette = [frame.convert("P", palette=1, colors=255) for frame in frames]  # 1 = Image.Palette.ADAPTIVE

    def write(handle):
        # disposal 1 + optimize off: every frame is stored whole, so tools count exactly one frame per state.
        palette[0].save(handle, format="GIF", save_all=True, append_images=palette[1:],
                        duration=int(round(1000 / fps)), loop=0, optimize=False, disposal=1)

    atomic_write(out, write, binary=True)
    return out


def parse_team(text: str, env) -> np.ndarray:
    """An inline team ``"w,a;w,a;w,a"``: robots separated by ``;``, capabilities by ``,`` in
    ``env.capability_names`` order. Returns ``[N, m]`` float32."""
    robots = [part.strip() for part in str(text).split(";") if part.strip()]
    m = env.num_capabilities
    names = ", ".join(env.capability_names)
    if not robots:
        raise ValueError(f"--team {text!r} is empty; write robots as '{names}' separated by ';'")
    values = []
    for number, robot in enumerate(robots):
        try:
            capabilities = [float(v) for v in robot.split(",")]
        except ValueError:
            raise ValueError(f"--team {text!r}: robot {number} {robot!r} is not {m} numbers ({names})") from None
        if len(capabilities) != m or not all(np.isfinite(capabilities)) or min(capabilities) < 0:
            raise ValueError(f"--team {text!r}: robot {number} {robot!r} must be {m} finite numbers >= 0 ({names})")
        values.append(capabilities)
    return np.asarray(values, np.float32)


def render_gif(env, act: Actor, initial_carry, team, out, *, key=None, fps: float = 10.0, label: str = "") -> Path:
    """Plays and renders one episode to ``out`` (``.gif``); returns the path. See the module docstring."""
    out = _check_out_path(out)
    fps = check_fps(fps)
    team = np.asarray(team, np.float32)
    if team.shape != (env.num_agents, env.num_capabilities):
        raise ValueError(
            f"team has shape {team.shape}; this env needs {env.num_agents} robots x {env.num_capabilities} "
            f"capabilities ({', '.join(env.capability_names)})"
        )
    key = jax.random.PRNGKey(0) if key is None else key
    record = play_episode(env, act, initial_carry, team, key)
    return write_gif(render_episode(env, record, label=label), out, fps=fps)
