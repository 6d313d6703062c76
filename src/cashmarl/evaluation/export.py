"""``cashmarl export RUN --robotarium DIR``: a trained Robotarium-task run as a folder the Robotarium accepts.

The folder (docs/robotarium.md, "Exporting to the Robotarium") holds, flat (the Robotarium takes files, not
folders, of the types ``.py``, ``.npy``, ``.mat``, images, ...):

* ``main.py``, ``cashmarl_policy.py``, ``cashmarl_task.py`` — copied verbatim from
  :mod:`cashmarl.evaluation.robotarium_submission`: the policy's forward pass, the task logic and the experiment
  script, in NumPy on the official ``rps`` API (no JAX, no PyTorch);
* ``cashmarl_weights.npy`` — the chosen training seed's agent-network parameters, one flat float32 vector
  (``.npz`` is not among the accepted types; one array loads with ``allow_pickle=False``);
* ``cashmarl_config.py`` — generated: the network description and the weights' layout, the task's constants, the
  simulator settings (controller, barrier), the team capabilities and start state of every exported episode, and
  the JAX evaluation of those same episodes (per-step team rewards and actions), which ``main.py`` compares with.

The exported episodes are the episodes that ``cashmarl eval RUN --teams T --episodes E --seed S`` plays for training
seed ``run_seed`` (same keys, same teams, same shared rollout), so the reference returns are that evaluation's.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
import pprint
import shutil
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from cashmarl.io import atomic_write_bytes, check_output_dir
from cashmarl.tasks.robotarium import core
from cashmarl.tasks.robotarium import material_transport as mt
from cashmarl.tasks.robotarium import predator_capture_prey as pcp
from cashmarl.tasks.robotarium import task as task_lib

__all__ = ["SUBMISSION_FILES", "CONFIG_FILE", "WEIGHTS_FILE", "ExportResult", "flatten_parameters",
           "network_description", "task_description", "simulation_description", "episode_starts",
           "export_robotarium", "write_submission"]

SUBMISSION_FILES = ("main.py", "cashmarl_policy.py", "cashmarl_task.py")
"""The template files copied verbatim into every export (package ``cashmarl.evaluation.robotarium_submission``)."""
CONFIG_FILE = "cashmarl_config.py"
WEIGHTS_FILE = "cashmarl_weights.npy"
FORMAT_VERSION = 1
TEAM_CHOICES = ("deployment", "train", "test")


@dataclasses.dataclass(frozen=True)
class ExportResult:
    """What :func:`export_robotarium` wrote.

    Attributes:
      out_dir: the submission folder.
      files: the file names written into it.
      config: the exported description (the ``CONFIG`` of ``cashmarl_config.py``).
      reference_returns: ``[E]`` the JAX evaluation's team return of every exported episode.
    """

    out_dir: Path
    files: tuple[str, ...]
    config: dict
    reference_returns: np.ndarray


# ---------------------------------------------------------------------------------------------------------------
# Numbers and parameters


def _number(value) -> float:
    """A float32 as the shortest decimal that reads back as the same float32 (0.45, not 0.44999998807907104)."""
    return float(str(np.float32(value)))


def _numbers(array) -> list:
    array = np.asarray(array)
    if array.dtype == bool:
        return array.tolist()
    return np.vectorize(_number, otypes=[float])(array).tolist() if array.size else array.tolist()


def _path_name(path) -> str:
    return "/".join(str(getattr(key, "key", getattr(key, "idx", key))) for key in path)


def flatten_parameters(params) -> tuple[np.ndarray, list[dict]]:
    """``(weights, layout)``: every leaf of a parameter pytree concatenated into one float32 vector, and
    ``[{"path", "shape", "offset"}]`` to read them back (``cashmarl_policy.unflatten_parameters``)."""
    leaves, _ = jax.tree_util.tree_flatten_with_path(params)
    layout, chunks, offset = [], [], 0
    for path, leaf in leaves:
        leaf = np.asarray(leaf, np.float32)
        layout.append({"path": _path_name(path), "shape": list(leaf.shape), "offset": offset})
        chunks.append(leaf.reshape(-1))
        offset += leaf.size
    weights = np.concatenate(chunks) if chunks else np.zeros((0,), np.float32)
    return weights, layout


def network_description(network) -> dict:
    """What ``cashmarl_policy.Policy`` needs to know of an :class:`~cashmarl.networks.agents.AgentNetwork`."""
    config, spec = network.config, network.spec
    if config.input_normalisation:
        raise ValueError("a policy trained with input (observation) normalisation cannot be exported yet: the "
                         "submission's policy has no input statistics; train with "
                         "algorithm.observation_normalisation=false")
    return {
        "architecture": config.architecture.value,
        "input_architecture": config.input_architecture.value,
        "head": config.head,
        "generated_layer": config.generated_layer,
        "hidden_dim": config.hidden_dim,
        "num_agents": spec.num_agents,
        "obs_dim": spec.obs_dim,
        "num_capabilities": spec.num_capabilities,
        "num_teammates": spec.num_teammates,
        "num_actions": spec.num_actions,
        "id_dim": network.id_dim,
    }


# ---------------------------------------------------------------------------------------------------------------
# The task and the simulator


def is_robotarium_task(name: str) -> bool:
    """Is ``name`` a registered task that runs on the simulated Robotarium (a ``RobotariumTask``)?"""
    from cashmarl.tasks.registry import task_entry

    return issubclass(task_entry(name).env_class, task_lib.RobotariumTask)


def task_description(env) -> dict:
    """The constants ``cashmarl_task`` reads, taken from the JAX task (one source for every number)."""
    common = {
        "name": env.name,
        "num_agents": env.num_agents,
        "neighbours": env.neighbours,
        "capability_names": list(env.capability_names),
        "max_steps": env.max_steps,
        "end_on_violation": env.end_on_violation,
        "time_penalty": env.time_penalty,
        "violation_penalty": env.violation_penalty,
        "arena": list(core.ARENA),
        "goal_box": list(task_lib.GOAL_BOX),
        "action_directions": _numbers(task_lib.ACTION_DIRECTIONS),
        "no_op": task_lib.NO_OP,
        "collision_offset": core.COLLISION_OFFSET,
        "collision_diameter": core.COLLISION_DIAMETER,
    }
    if isinstance(env, mt.MaterialTransport):
        return {**common, "dropoff_x": mt.DROPOFF_X, "zone2_x": mt.ZONE2_X, "zone1_radius": mt.ZONE1_RADIUS,
                "load_reward": env.load_reward, "unload_reward": env.unload_reward}
    if isinstance(env, pcp.PredatorCapturePrey):
        return {**common, "num_prey": env.num_prey, "step_length": env.step_length,
                "sense_reward": env.sense_reward, "capture_reward": env.capture_reward, "not_seen": pcp.NOT_SEEN}
    raise ValueError(f"task {env.name!r} has no Robotarium export; allowed: material_transport, "
                     "predator_capture_prey")


def simulation_description(env) -> dict:
    """The controller and barrier settings ``main.py`` passes to ``rps``'s factories (the JAX task's)."""
    tracking = env._tracking
    barrier = tracking.barrier
    return {
        "update_frequency": tracking.update_frequency,
        "control_period": tracking.control_period,
        "projection_distance": core.PROJECTION_DISTANCE,
        "angular_velocity_limit": float(core.SI_ANGULAR_VELOCITY_LIMIT),
        "si_velocity_limit": core.SI_VELOCITY_LIMIT,
        "barrier": None if barrier is None else {
            "safety_radius": barrier.safety_radius, "barrier_gain": barrier.barrier_gain,
            "unsafe_barrier_gain": barrier.unsafe_barrier_gain, "magnitude_limit": barrier.magnitude_limit},
    }


# ---------------------------------------------------------------------------------------------------------------
# Episodes and the JAX reference


def episode_starts(env, key, teams):
    """The start states ``[E, ...]`` that :func:`cashmarl.training.rollout.play` resets to for ``key`` and explicit
    ``teams [E, N, m]`` (its key split, repeated here; :func:`_jax_reference` checks that they agree)."""
    key_reset, _ = jax.random.split(key)
    reset_keys = jax.random.split(key_reset, teams.shape[0])
    _, states = jax.vmap(env.reset_to_team)(reset_keys, jnp.asarray(teams, jnp.float32))
    return states


def _start_record(env, states, episode: int) -> dict:
    record = {"capabilities": _numbers(states.capabilities[episode]), "poses": _numbers(states.poses[episode])}
    if isinstance(env, mt.MaterialTransport):
        record["zone_load"] = _numbers(states.zone_load[episode])
    else:
        record["prey"] = _numbers(states.prey[episode])
    return record


def _jax_reference(env, network, params, key, teams):
    """The shared greedy rollout (as ``cashmarl eval``) from the exported starts: per-episode metrics, per-step
    team rewards and actions."""
    from cashmarl.training import rollout

    policy = rollout.greedy_policy(network)
    episodes = teams.shape[0]

    @jax.jit
    def play(params, key, teams):
        played = rollout.rollout_episodes(env, policy, params, key, episodes, teams=teams, keep_inputs=True)
        starts = episode_starts(env, key, teams)
        return played, rollout.episode_metrics(played), starts, jax.vmap(env.policy_inputs)(starts)

    played, metrics, starts, start_inputs = jax.device_get(play(params, key, jnp.asarray(teams, jnp.float32)))
    first = jax.tree.map(lambda x: x[0], played.inputs)
    for got, want in zip(jax.tree.leaves(first), jax.tree.leaves(start_inputs)):
        if not np.array_equal(np.asarray(got), np.asarray(want)):  # the rollout's reset must be the exported start
            raise RuntimeError("internal error: the exported episode starts differ from the evaluation rollout's")
    reference = []
    for e in range(episodes):
        length = int(metrics["makespan"][e])
        reference.append({
            "team_return": _number(metrics["team_return"][e]),
            "makespan": length,
            "success": bool(metrics["success"][e]),
            "collision": bool(metrics["collision"][e]),
            "boundary": bool(metrics["boundary"][e]),
            "team_rewards": _numbers(played.team_rewards[:, e]),
            "actions": np.asarray(played.actions[:length, e]).tolist(),
        })
    return starts, reference, np.asarray(metrics["team_return"], np.float64)


# ---------------------------------------------------------------------------------------------------------------
# Writing the folder


def _resolve_teams(config, teams):
    from cashmarl.evaluation.evaluate import resolve_eval_teams
    from cashmarl.tasks.teams import resolve_teams

    if isinstance(teams, str) and teams == "deployment":
        return resolve_teams("deployment", config.task.name, config.task.num_agents)
    if isinstance(teams, (str, os.PathLike)) and str(teams) not in TEAM_CHOICES and not Path(teams).is_file():
        raise ValueError(f"--teams {str(teams)!r} is not allowed; give {', '.join(map(repr, TEAM_CHOICES))} or an "
                         "existing team file")
    return resolve_eval_teams(config, teams)


def _config_source(config: dict) -> str:
    header = (
        '"""Generated by `cashmarl export` (do not edit by hand; export again instead): the exported network, task,\n'
        "simulator settings, team capabilities and episode starts, and the JAX evaluation of those episodes. Read by\n"
        'main.py; docs/robotarium.md ("Exporting to the Robotarium") describes every field."""\n\n'
    )
    return header + "CONFIG = " + pprint.pformat(config, width=118, sort_dicts=False, compact=True) + "\n"


def _template(name: str) -> bytes:
    return importlib.resources.files("cashmarl.evaluation.robotarium_submission").joinpath(name).read_bytes()


def _check_out_dir(out_dir, overwrite: bool) -> Path:
    out = check_output_dir(out_dir, what="--robotarium")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ValueError(f"--robotarium {str(out_dir)!r} is not empty; give a new folder, or --overwrite to replace "
                         "an earlier export there")
    return out


def export_robotarium(run_dir, out_dir, *, teams: str = "deployment", episodes: int = 1, seed: int = 0,
                      run_seed: int = 0, update: int | None = None, overwrite: bool = False) -> ExportResult:
    """Writes the Robotarium submission folder of a trained run (see the module docstring).

    Args:
      run_dir: a run folder written by ``cashmarl train`` on material_transport or predator_capture_prey.
      out_dir: the submission folder to write (created; must be empty unless ``overwrite``).
      teams: ``"deployment"`` (the paper's hardware teams), ``"train"`` / ``"test"`` (the run's team sets; a
        fixed-per-seed run plays its seed's own training team) or a team file.
      episodes: episodes to export (``main.py`` runs them one after another; one per Robotarium submission).
      seed: evaluation seed (as ``cashmarl eval --seed``): the episode starts and pool draws.
      run_seed: which training seed's parameters to export.
      update: export this checkpoint instead of the newest.
      overwrite: replace the files of an earlier export in ``out_dir``.

    Raises:
      ValueError: one line — not a Robotarium run, bad team choice, bad number, unwritable or non-empty folder.
    """
    from cashmarl.evaluation.evaluate import _episode_teams, check_team_size, load_run
    from cashmarl.networks.agents import InputSpec, make_agent_network
    from cashmarl.tasks.registry import make
    from cashmarl.training import rundir as rundir_lib
    from cashmarl.training import seeding

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes={episodes!r} must be a positive integer")
    out = _check_out_dir(out_dir, overwrite)
    root = Path(run_dir)
    if not root.is_dir():
        raise ValueError(f"run folder {str(root)!r} does not exist" if not root.exists()
                         else f"run folder {str(root)!r} is a file, not a run folder")
    config = rundir_lib.open_existing(root)[1]
    if not is_robotarium_task(config.task.name):
        raise ValueError(f"run {str(root)!r} was trained on {config.task.name!r}; a Robotarium export needs "
                         "material_transport or predator_capture_prey")
    teamset = _resolve_teams(config, teams)
    trained = load_run(root, update=update)
    network_description(trained.network)  # rejects a network the submission cannot run, before any work
    params = trained.seed_params(run_seed)
    trained_size = trained.network.spec.num_agents
    check_team_size(config, trained_size, teamset.team_size)
    # the env and network of the chosen teams, as cashmarl.load_policy builds them
    options = {} if config.task.neighbours is None else {"neighbours": config.task.neighbours}
    env = make(config.task.name, teams=teamset, **options)
    spec = InputSpec.from_env(env)
    network = trained.network if spec == trained.network.spec else make_agent_network(trained.network.config, spec)
    if teams == "train" and trained.seed_teams is not None and teamset.team_size == trained_size:
        # a fixed-per-seed run (INDV, RNN-ID) plays its seed's own training team, as cashmarl eval does
        team = np.asarray(trained.seed_teams[run_seed], np.float32)
        episode_teams = np.broadcast_to(team, (episodes,) + team.shape)
    else:
        episode_teams, _ = _episode_teams(teamset, episodes, seeding.eval_teams_key(seed))
    run_info = {"run_dir": str(root), "algo": config.algo, "task": config.task.name,
                "architecture": config.network.architecture, "update": trained.update,
                "env_steps": trained.env_steps, "run_seed": int(run_seed), "eval_seed": int(seed),
                "teams": teams if isinstance(teams, str) else str(teams),
                "team_source": str(getattr(teamset, "source", ""))}
    key = seeding.seed_keys(seed, run_seed + 1)[run_seed]
    return write_submission(out, env, network, params, episode_teams, key, run_info, overwrite=overwrite)


def write_submission(out_dir, env, network, params, episode_teams, key, run_info: dict, *,
                     overwrite: bool = False) -> ExportResult:
    """Writes the submission folder of any agent network and parameters on a Robotarium task env.

    :func:`export_robotarium` calls it for a trained run; tests call it with hand-made parameters.

    Args:
      out_dir: the folder (created; must be empty unless ``overwrite``).
      env: the Robotarium task (``cashmarl.make``) the episodes are played in.
      network, params: the agent network and one parameter set (no seed axis).
      episode_teams: ``[E, N, m]`` the team of every exported episode.
      key: the evaluation key (the episode starts and the JAX reference rollout).
      run_info: provenance, written as ``CONFIG["run"]``.
    """
    from cashmarl import __version__

    out = _check_out_dir(out_dir, overwrite)
    episode_teams = np.asarray(episode_teams, np.float32)
    starts, reference, returns = _jax_reference(env, network, params, key, episode_teams)
    weights, layout = flatten_parameters(params)
    description = {
        "format_version": FORMAT_VERSION,
        "cashmarl_version": __version__,
        "run": dict(run_info),
        "weights_file": WEIGHTS_FILE,
        "network": {**network_description(network), "layout": layout},
        "task": task_description(env),
        "simulation": simulation_description(env),
        "episodes": [_start_record(env, starts, e) for e in range(episode_teams.shape[0])],
        "reference": reference,
    }
    contents = {name: _template(name) for name in SUBMISSION_FILES}
    contents[CONFIG_FILE] = _config_source(description).encode("utf-8")
    _write_folder(out, contents, weights)
    files = (*SUBMISSION_FILES, CONFIG_FILE, WEIGHTS_FILE)
    return ExportResult(out_dir=out, files=files, config=description, reference_returns=returns)


def _weights_bytes(weights: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, np.asarray(weights, np.float32), allow_pickle=False)
    return buffer.getvalue()


def _write_folder(out: Path, contents: dict[str, bytes], weights: np.ndarray) -> None:
    """Every file of the folder; a new folder appears complete (written aside, then renamed into place)."""
    contents = {**contents, WEIGHTS_FILE: _weights_bytes(weights)}
    if out.is_dir():  # an empty folder, or an earlier export (overwrite): each file replaced atomically
        for name, data in contents.items():
            atomic_write_bytes(out / name, data)
        return
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for name, data in contents.items():
            (staging / name).write_bytes(data)
        os.chmod(staging, 0o755)
        os.replace(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise

