"""``cashmarl render``: an animated GIF of one episode, so a user can see what a team does.

One frame per env step plus one for the reset state (``max_steps + 1`` = 51 frames). Robots are drawn by their
capabilities, never by a physical field reused for a meaning (STYLE.md):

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

References:
  USERS.md item 5 (rendering to GIF); mpe_tasks.md (task layouts).
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.io import atomic_write, check_output_file

__all__ = ["EpisodeRecord", "play_episode", "render_episode", "render_gif", "parse_team", "expert_actor"]

# act(key, state, carry) -> (actions {agent: int32}, carry)
Actor = Callable[[Any, Any, Any], tuple[dict, Any]]

_FIRE_UNCOVERED, _FIRE_COVERED = "#d62728", "#1f77b4"
_CONCRETE, _LUMBER = "#7f7f7f", "#8c564b"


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
    import cashmarl

    expert = cashmarl.expert_policy(env.name)
    return lambda key, state, carry: (expert(key, state), carry)


def play_episode(env, act: Actor, initial_carry, team, key) -> EpisodeRecord:
    """Plays one episode of ``env.max_steps`` steps with the explicit ``team [N, m]``, keeping every state."""
    team = jnp.asarray(team, jnp.float32)

    @jax.jit
    def episode(key, team, carry):
        key_reset, key_steps = jax.random.split(key)
        _, state = env.reset_to_team(key_reset, team)

        def one_step(loop, step_key):
            state, carry = loop
            key_act, key_env = jax.random.split(step_key)
            actions, carry = act(key_act, state, carry)
            _, state, rewards, _, info = env.step_env(key_env, state, actions)
            return (state, carry), (state, sum(rewards[agent] for agent in env.agents), info["success"])

        _, (states, team_rewards, success) = jax.lax.scan(
            one_step, (state, carry), jax.random.split(key_steps, env.max_steps)
        )
        states = jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), state, states)
        coverage = jax.vmap(env.fire_coverage)(states) if hasattr(env, "fire_coverage") else None
        return states, team_rewards, success, coverage

    states, team_rewards, success, coverage = jax.device_get(episode(key, team, initial_carry))
    return EpisodeRecord(states, np.asarray(team_rewards), np.asarray(success), coverage)


# ---------------------------------------------------------------------------------------------------------------
# Drawing


def _limits(record: EpisodeRecord) -> tuple[float, float]:
    extent = float(np.max(np.abs(record.states.agent_pos))) if record.states.agent_pos.size else 1.0
    return -max(1.25, extent + 0.15), max(1.25, extent + 0.15)


def _draw_firefighting(ax, env, record: EpisodeRecord, t: int, colour_norm, cmap):
    from matplotlib.patches import Circle

    s = record.states
    strict = getattr(env, "success_threshold", "inclusive") == "strict"
    for k, (centre, radius) in enumerate(zip(s.fire_pos[t], s.fire_radius[t])):
        coverage = float(record.fire_coverage[t, k])
        out = coverage > radius if strict else coverage >= radius
        colour = _FIRE_COVERED if out else _FIRE_UNCOVERED
        ax.add_patch(Circle(centre, radius, facecolor=colour, alpha=0.25, edgecolor=colour, linewidth=2))
        ax.annotate(f"fire {k}: {coverage:.2f} / {radius:.2f}", (centre[0], centre[1] + radius + 0.04),
                    ha="center", va="bottom", fontsize=7, color=colour)
    water, acceleration = s.capabilities[t, :, 0], s.capabilities[t, :, 1]
    sizes = 60 + 900 * water / max(float(np.max(water)), 1e-6)
    ax.scatter(s.agent_pos[t, :, 0], s.agent_pos[t, :, 1], s=sizes, c=acceleration, cmap=cmap, norm=colour_norm,
               edgecolors="black", linewidths=1, zorder=3)
    for i, position in enumerate(s.agent_pos[t]):
        ax.annotate(str(i), position, ha="center", va="center", fontsize=7, color="white", zorder=4)
    return "marker area ∝ water capacity, colour = acceleration; fires: coverage / strength"


def _draw_mining(ax, env, record: EpisodeRecord, t: int):
    from matplotlib.patches import Circle, Wedge

    from cashmarl.tasks.mining import LANDMARK_POS, LANDMARK_RADIUS

    s = record.states
    for (x, y), label, colour in zip(LANDMARK_POS, ("concrete", "lumber", "site"), (_CONCRETE, _LUMBER, "#2ca02c")):
        ax.add_patch(Circle((x, y), LANDMARK_RADIUS, facecolor=colour, alpha=0.15, edgecolor=colour, linewidth=1.5))
        ax.annotate(label, (x, y + LANDMARK_RADIUS + 0.06), ha="center", fontsize=8, color=colour)
    capabilities = s.capabilities[t]
    totals = capabilities.sum(axis=-1)
    largest = max(float(np.max(totals)), 1e-6)
    for i, (position, caps, payload) in enumerate(zip(s.agent_pos[t], capabilities, s.payload[t])):
        radius = 0.04 + 0.08 * float(caps.sum()) / largest
        share = float(caps[0] / caps.sum()) if caps.sum() > 0 else 0.5
        ax.add_patch(Wedge(position, radius, 90, 90 + 360 * share, facecolor=_CONCRETE, edgecolor="black", lw=0.5))
        ax.add_patch(Wedge(position, radius, 90 + 360 * share, 450, facecolor=_LUMBER, edgecolor="black", lw=0.5))
        if np.any(payload > 0):
            material = int(np.argmax(payload))
            ring = _CONCRETE if material == 0 else _LUMBER
            ax.add_patch(Circle(position, radius + 0.025, fill=False, edgecolor=ring, linewidth=2.5))
            ax.annotate(f"{payload[material]:.2f}", (position[0], position[1] - radius - 0.07), ha="center",
                        fontsize=6)
        ax.annotate(str(i), (position[0], position[1] + radius + 0.02), ha="center", fontsize=7)
    quota = np.maximum(-s.quota[t], 0.0) + 0.0  # + 0.0: no "-0.00"
    ax.text(0.02, 0.02, f"quota left: concrete {quota[0]:.2f}, lumber {quota[1]:.2f}", transform=ax.transAxes,
            fontsize=8, va="bottom")
    return "pie = concrete (grey) / lumber (brown) capacity, size ∝ total; ring = payload"


def render_episode(env, record: EpisodeRecord, *, label: str = "", dpi: int = 80) -> list:
    """The frames of an episode as Pillow images (one per state: reset + one per step)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize
    from PIL import Image

    frames = []
    low, high = _limits(record)
    figure, ax = plt.subplots(figsize=(5.2, 5.6), dpi=dpi)
    colour_bar = None
    cmap = plt.get_cmap("viridis")
    acceleration = record.states.capabilities[..., 1] if env.name == "firefighting" else None
    norm = None
    if acceleration is not None:
        norm = Normalize(float(np.min(acceleration)), max(float(np.max(acceleration)), float(np.min(acceleration)) + 1e-3))
    try:
        cumulative = np.concatenate([[0.0], np.cumsum(record.team_rewards)])
        for t in range(record.num_frames):
            ax.cla()
            ax.set_xlim(low, high)
            ax.set_ylim(low, high)
            ax.set_aspect("equal")
            ax.tick_params(labelsize=7)
            if hasattr(env, "draw_frame"):  # tasks that draw themselves (the Robotarium tasks)
                legend = env.draw_frame(ax, jax.tree.map(lambda field: field[t], record.states))
            elif env.name == "firefighting":
                legend = _draw_firefighting(ax, env, record, t, norm, cmap)
                if colour_bar is None:
                    mappable = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
                    colour_bar = figure.colorbar(mappable, ax=ax, fraction=0.04, pad=0.02)
                    colour_bar.set_label("acceleration", fontsize=8)
            else:
                legend = _draw_mining(ax, env, record, t)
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
