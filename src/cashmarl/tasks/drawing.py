"""How ``cashmarl render`` draws one frame of each built-in task (the ``draw`` of a task's registry entry).

A drawing function is ``draw(ax, env, record, t) -> legend``: it draws frame ``t`` of a played episode on the
Matplotlib axes ``ax`` (already cleared, limits and title set by the renderer) and returns a one-line legend.
``record`` holds host (NumPy) arrays: ``states`` (every state field with a leading frame axis ``[T+1, ...]``, the
reset first), ``team_rewards [T]``, ``success [T]`` and, for tasks with ``env.fire_coverage``, ``fire_coverage
[T+1, L]``. Robots are drawn by their capabilities, never by a physical field reused for a meaning. Matplotlib is
imported inside the functions, so registering a task costs no plotting import.
"""

from __future__ import annotations

import numpy as np

_FIRE_UNCOVERED, _FIRE_COVERED = "#d62728", "#1f77b4"
_CONCRETE, _LUMBER = "#7f7f7f", "#8c564b"


def draw_robots(ax, env, record, t: int) -> str:
    """The default drawing of a task without its own: robots as numbered dots, labelled with their capabilities."""
    s = record.states
    ax.scatter(s.agent_pos[t, :, 0], s.agent_pos[t, :, 1], s=200, c="#1f77b4", edgecolors="black", zorder=3)
    for i, (position, capabilities) in enumerate(zip(s.agent_pos[t], s.capabilities[t])):
        ax.annotate(str(i), position, ha="center", va="center", fontsize=7, color="white", zorder=4)
        ax.annotate(", ".join(f"{v:.2f}" for v in capabilities), (position[0], position[1] - 0.09), ha="center",
                    fontsize=6)
    return f"robots labelled with ({', '.join(env.capability_names)})"


def draw_own_frame(ax, env, record, t: int) -> str:
    """The drawing of a task that draws its own frames (``env.draw_frame(ax, state) -> legend``, the Robotarium
    tasks: arena, zones or prey, headings, capabilities), given frame ``t``'s state."""
    import jax

    return env.draw_frame(ax, jax.tree.map(lambda field: field[t], record.states))


def draw_firefighting(ax, env, record, t: int) -> str:
    """Marker area ∝ water capacity, colour = acceleration (colour bar); fires are circles of their radius (= the
    coverage they need), red while uncovered, blue once the water capacity inside them reaches their strength."""
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle

    s = record.states
    cmap = plt.get_cmap("viridis")
    all_acceleration = s.capabilities[..., 1]
    low = float(np.min(all_acceleration))
    norm = Normalize(low, max(float(np.max(all_acceleration)), low + 1e-3))
    if not getattr(ax.figure, "_cashmarl_colour_bar", False):  # once per figure (ax is cleared every frame)
        colour_bar = ax.figure.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, fraction=0.04, pad=0.02)
        colour_bar.set_label("acceleration", fontsize=8)
        ax.figure._cashmarl_colour_bar = True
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
    ax.scatter(s.agent_pos[t, :, 0], s.agent_pos[t, :, 1], s=sizes, c=acceleration, cmap=cmap, norm=norm,
               edgecolors="black", linewidths=1, zorder=3)
    for i, position in enumerate(s.agent_pos[t]):
        ax.annotate(str(i), position, ha="center", va="center", fontsize=7, color="white", zorder=4)
    return "marker area ∝ water capacity, colour = acceleration; fires: coverage / strength"


def draw_mining(ax, env, record, t: int) -> str:
    """Each robot is a two-colour pie of its concrete (grey) vs lumber (brown) capacity, size ∝ total capacity, with
    a ring in the colour of the material it carries; deposits and the construction site are circles."""
    from matplotlib.patches import Circle, Wedge

    from cashmarl.tasks.mining import LANDMARK_POS, LANDMARK_RADIUS

    del env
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
