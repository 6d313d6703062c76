"""Hand-coded experts for the Robotarium tasks: pure JAX functions of the true state (capabilities, payloads and
prey included), re-planning every env step, usable inside ``jit``/``vmap`` (DAgger teachers, sanity baselines).

Each robot takes the MARBLER action whose direction best aligns with ``target - position`` (ties to the lower
action index), or the no-op (4) once it is within ``arrival`` of its target. The barrier certificate keeps robots
apart, so the experts ignore each other.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from cashmarl.tasks.robotarium import material_transport as mt
from cashmarl.tasks.robotarium.task import ACTION_DIRECTIONS, NO_OP


def direction_actions(positions: jax.Array, targets: jax.Array, arrival: float) -> jax.Array:
    """``[N]`` int32: the best-aligned direction towards each target, the no-op within ``arrival`` of it."""
    offsets = targets - positions
    scores = offsets @ jnp.asarray(ACTION_DIRECTIONS[:NO_OP]).T
    best = jnp.argmax(scores, axis=-1).astype(jnp.int32)
    return jnp.where(jnp.linalg.norm(offsets, axis=-1) <= arrival, NO_OP, best)


def material_transport_expert(arrival: float = 0.05):
    """Loaded robots head for the drop-off zone (x = -1.25, own y); empty robots for a loading zone with material
    left: the fastest robot serves zone 2 (x = 1.25, own y) while it has material, the others zone 1 (the origin);
    once one zone is empty everyone serves the other. Robots stay put when nothing is left to load."""

    def policy(key, state):
        del key
        positions = state.poses[:, :2]
        num_agents = positions.shape[0]
        zone1_left, zone2_left = state.zone_load[0] > 0, state.zone_load[1] > 0
        fastest = jnp.argmax(state.capabilities[:, mt.SPEED])
        to_zone2 = (jnp.arange(num_agents) == fastest) | ~zone1_left
        to_zone2 = to_zone2 & zone2_left
        dropoff = jnp.stack([jnp.full((num_agents,), -1.25), positions[:, 1]], axis=-1)
        zone2 = jnp.stack([jnp.full((num_agents,), 1.25), positions[:, 1]], axis=-1)
        zone1 = jnp.zeros_like(positions)
        empty_target = jnp.where(to_zone2[:, None], zone2, zone1)
        loaded = state.payload > 0
        targets = jnp.where(loaded[:, None], dropoff, empty_target)
        actions = direction_actions(positions, targets, arrival)
        idle = ~loaded & ~zone1_left & ~zone2_left
        actions = jnp.where(idle, NO_OP, actions)
        return {f"agent_{i}": actions[i] for i in range(num_agents)}

    return policy


def predator_capture_prey_expert(arrival: float = 0.05):
    """Predators head for the nearest prey not yet sensed (sensing happens on arrival within their radius);
    capture robots head for the nearest sensed, uncaptured prey and take the capture action (4) once within their
    capture radius, else follow the nearest unsensed prey. Robots stay put when every prey is captured."""
    from cashmarl.tasks.robotarium import predator_capture_prey as pcp

    def nearest(positions, prey, candidates):
        distance = jnp.linalg.norm(positions[:, None, :] - prey[None], axis=-1)
        masked = jnp.where(candidates[None], distance, jnp.inf)
        index = jnp.argmin(masked, axis=-1)
        return prey[index], jnp.min(masked, axis=-1)

    def policy(key, state):
        del key
        positions = state.poses[:, :2]
        num_agents = positions.shape[0]
        unsensed = ~state.sensed & ~state.captured
        ready = state.sensed & ~state.captured
        scout_target, scout_distance = nearest(positions, state.prey, unsensed)
        capture_target, capture_distance = nearest(positions, state.prey, ready)
        is_predator = state.capabilities[:, pcp.SENSING] > 0
        can_capture = jnp.isfinite(capture_distance) & ~is_predator
        targets = jnp.where(can_capture[:, None], capture_target, scout_target)
        actions = direction_actions(positions, targets, arrival)
        in_reach = can_capture & (capture_distance <= state.capabilities[:, pcp.CAPTURE])
        actions = jnp.where(in_reach, NO_OP, actions)
        nothing = ~jnp.isfinite(jnp.where(can_capture, capture_distance, scout_distance))
        actions = jnp.where(nothing, NO_OP, actions)
        return {f"agent_{i}": actions[i] for i in range(num_agents)}

    return policy
