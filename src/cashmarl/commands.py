"""The ``cashmarl eval``, ``cashmarl render`` and ``cashmarl reproduce`` subcommands (the CLI layer).

Each registers with :func:`cashmarl.cli.subcommand`, the one registration mechanism of the command line, as
``add_*_arguments(parser)`` and a ``run_*(args) -> exit status``; ``cashmarl.cli`` imports this module when it builds
its parser. Bad input (missing run, unreadable team file, unknown experiment or budget, unwritable output) prints one
line ``cashmarl: error: …`` on stderr (:func:`cashmarl.errors.report`), returns 2 and writes nothing; outputs and
numbers are checked before any work.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cashmarl import errors
from cashmarl.cli import subcommand
from cashmarl.io import check_output_file, write_json_atomic

__all__ = ["run_eval", "run_render", "run_reproduce"]


def _fail(args, error: Exception) -> int:
    return errors.report(error, debug=getattr(args, "debug", False))


def _list(text: str | None):
    return None if text is None else tuple(part.strip() for part in text.split(",") if part.strip())


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return value


def _frames_per_second(text: str) -> float:
    from cashmarl.evaluation.render import check_fps

    try:
        return check_fps(float(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; give a finite number > 0") from None


def _capability_change(text: str) -> str:
    from cashmarl.evaluation.evaluate import CAPABILITY_CHANGE_CHOICES

    if text not in CAPABILITY_CHANGE_CHOICES:
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; choose {' or '.join(CAPABILITY_CHANGE_CHOICES)}")
    return text


# ---------------------------------------------------------------------------------------------------------------
# cashmarl eval


def _add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    from cashmarl.evaluation.evaluate import MEMBER_ORDER_CHOICES

    parser.description = (
        "Load a run folder's newest checkpoint (any algorithm, any architecture) and evaluate every seed greedily "
        "on the run's training teams, the paper's unseen test teams or your own team file. Prints a table; "
        "--json also writes the numbers (per seed, mean ± std, 95% bootstrap CI, per team). A team file of "
        "another team size works for CASH / RNN-EXP / RNN-IMP runs trained with task.neighbours=k."
    )
    parser.add_argument("run", help="run folder written by `cashmarl train`")
    parser.add_argument("--teams", default="test",
                        help="'train', 'test' (default), 'validation' (the run's task.validation_teams, else the "
                             "shipped validation teams) or a team file (.yaml/.yml/.json, see docs/teams.md)")
    parser.add_argument("--episodes", type=_positive_int, default=32, help="greedy episodes per seed (default 32)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (default 0)")
    parser.add_argument("--update", type=_non_negative_int, default=None,
                        help="evaluate this checkpoint (its update number) instead of the newest")
    parser.add_argument("--json", default=None, metavar="OUT", help="also write the results as JSON to OUT")
    parser.add_argument("--capability-change", default=None, type=_capability_change, metavar="CHANGE",
                        help="evaluate zero-shot under the paper's online change: 'failure' (one robot's degradable "
                             "capabilities x0.25 after step max_steps // 2) or 'battery-drain' (every robot's x the "
                             "task's rate after every step); see docs/evaluation.md")
    parser.add_argument("--member-orders", default="listed", choices=MEMBER_ORDER_CHOICES,
                        help="'listed' (default): the teams as their file lists them; 'all': every member order of "
                             "every team, episodes cycled over them (T x N! episodes play each once): what the "
                             "policy owes to how the robots are numbered")


@subcommand("eval", "evaluate a trained run greedily (success, return, fires/makespan, SND)", _add_eval_arguments)
def run_eval(args) -> int:
    from cashmarl.evaluation import evaluate

    try:
        json_path = check_output_file(args.json, what="--json", suffixes=(".json",)) if args.json else None
        result = evaluate.evaluate_run(args.run, args.teams, episodes=args.episodes, seed=args.seed,
                                       update=args.update, capability_change=args.capability_change,
                                       member_orders=args.member_orders)
        summary = result.summary()
        print(evaluate.format_result(result, summary))
        if json_path is not None:
            write_json_atomic(json_path, summary)
            print(f"wrote {json_path}")
    except errors.USER_ERRORS as error:
        return _fail(args, error)
    return 0


# ---------------------------------------------------------------------------------------------------------------
# cashmarl render


def _add_render_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Play one greedy episode and write it as an animated GIF (one frame per step plus the reset). Robots "
        "are drawn by capability; fires (covered or not) or deposits, site and remaining quotas; the title shows "
        "the step's team reward, the return so far and success. `--policy expert` needs no run (give --task)."
    )
    parser.add_argument("run", nargs="?", default=None, help="run folder (omit with --policy expert and --task)")
    parser.add_argument("--policy", default="learned", help="'learned' (the run's policy, default) or 'expert'")
    parser.add_argument("--task", default=None, help="task for --policy expert without a run")
    parser.add_argument("--teams", default="test", help="team set: 'train', 'test' (default), 'validation' or a team file")
    parser.add_argument("--team", default=None,
                        help="which team: an index into the team table, or inline capabilities "
                             "'c1,c2;c1,c2;…' (one robot per ';'); default: one drawn with --seed")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument("--run-seed", type=int, default=0, help="which training seed's policy (default 0)")
    parser.add_argument("--fps", type=_frames_per_second, default=10.0, help="frames per second (default 10)")
    parser.add_argument("--out", default="rollout.gif", help="output GIF (default rollout.gif)")
    parser.add_argument("--capability-change", default=None, type=_capability_change, metavar="CHANGE",
                        help="play the episode under the paper's online change, as `cashmarl eval` does: 'failure' "
                             "or 'battery-drain' (robots are drawn with their changed capabilities)")


def _render_team(env, teamset, team_arg, key):
    import jax
    import numpy as np

    from cashmarl.evaluation.render import parse_team

    if team_arg is None:
        from cashmarl.training.seeding import render_team_key

        return np.asarray(teamset.sample(render_team_key(key)))
    text = str(team_arg).strip()
    if text.isdigit():
        if teamset.teams is None:
            raise ValueError(f"--team {text}: this team set is a pool of robots, not a table; give the team inline")
        index = int(text)
        if index >= teamset.teams.shape[0]:
            raise ValueError(f"--team {index} is out of range; the team table has {teamset.teams.shape[0]} teams")
        return np.asarray(teamset.teams[index])
    return parse_team(text, env)


@subcommand("render", "animate one episode of a trained run (or the expert) as a GIF", _add_render_arguments)
def run_render(args) -> int:
    import jax

    from cashmarl.evaluation import render
    from cashmarl.tasks.registry import make, task_names

    try:
        out = check_output_file(args.out, what="--out", suffixes=(".gif",))
        if args.policy not in ("learned", "expert"):
            raise ValueError(f"--policy {args.policy!r} is not allowed; choose 'learned' or 'expert'")
        key = jax.random.PRNGKey(args.seed)
        if args.run is None:
            if args.policy != "expert":
                raise ValueError("give a run folder, or --policy expert with --task")
            if args.task is None:
                raise ValueError(f"--policy expert without a run needs --task ({' or '.join(task_names())})")
            env = make(args.task, teams=args.teams)
            teamset = env.teams
            label = f"{env.name} — expert"
        else:
            from cashmarl.evaluation.evaluate import load_policy

            policy = load_policy(args.run, seed=args.run_seed, teams=args.teams)
            env, teamset = policy.env, policy.env.teams
            c = policy.config
            label = f"{c.algo} {c.network.architecture} — {env.name}"
        team = _render_team(env, teamset, args.team, key)
        if team.shape[0] != env.num_agents and args.run is None:
            env = make(env.name, teams=teamset.fixed(team))  # the expert plays any team size
        if args.policy == "expert":
            act, carry = render.expert_actor(env), None
            if args.run is not None:
                label = f"{env.name} — expert"
        else:
            act, carry = policy.act, policy.initial_carry()
        if args.capability_change is not None:
            from cashmarl.evaluation.evaluate import with_capability_change

            env, _ = with_capability_change(env, args.capability_change)
            label = f"{label} — {args.capability_change}"
        path = render.render_gif(env, act, carry, team, out, key=key, fps=args.fps, label=label)
        print(f"wrote {path} ({env.max_steps + 1} frames)")
    except errors.USER_ERRORS as error:
        return _fail(args, error)
    return 0


# ---------------------------------------------------------------------------------------------------------------
# cashmarl reproduce


def _add_reproduce_arguments(parser: argparse.ArgumentParser) -> None:
    from cashmarl.experiments import grids

    parser.description = (
        "Train the experiment's grid (algorithms x tasks x architectures x seeds) into DIR/runs/, evaluate every "
        "run on training (ID) and test (OOD) teams, and write DIR/<experiment>.md/.csv (mean ± std over seeds "
        "+ 95% bootstrap CI), learning-curve PNGs and the parameter-count table. Resumable: finished runs are "
        f"reused, partial ones resumed. Experiments: {', '.join(grids.EXPERIMENTS)}. Budgets: "
        f"{', '.join(grids.BUDGETS)} (see docs/experiments.md)."
    )
    parser.add_argument("experiment", help=f"one of {', '.join(grids.EXPERIMENTS)}")
    parser.add_argument("--budget", default="smoke", help=f"{' | '.join(grids.BUDGETS)} (default smoke)")
    parser.add_argument("--out", required=True, help="output folder (created; reused to resume)")
    parser.add_argument("--algos", default=None, help="comma-separated subset of the experiment's algorithms")
    parser.add_argument("--tasks", default=None, help="comma-separated subset of its tasks")
    parser.add_argument("--architectures", default=None, help="comma-separated subset of its architectures")
    parser.add_argument("--seeds", type=_positive_int, default=None, help="seeds per configuration (default: budget's)")
    parser.add_argument("--finished-only", action="store_true",
                        help="train nothing: report the cells whose runs have finished and name the others")


@subcommand("reproduce", "run a paper experiment end to end (train, evaluate, tables, curves)",
            _add_reproduce_arguments)
def run_reproduce(args) -> int:
    from cashmarl.experiments.reproduce import reproduce

    try:
        result = reproduce(args.experiment, args.budget, args.out, algorithms=_list(args.algos),
                           tasks=_list(args.tasks), variants=_list(args.architectures), seeds=args.seeds,
                           finished_only=args.finished_only)
    except errors.USER_ERRORS as error:
        return _fail(args, error)
    for path in result.files:
        print(path)
    return 0



# ---------------------------------------------------------------------------------------------------------------
# cashmarl export


def _add_export_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Write a trained Material Transport / Predator Capture Prey run as a Robotarium submission folder: main.py "
        "runs the policy with NumPy only on the official rps API (controller, barrier certificate), with the weights "
        "(.npy), the team capabilities, the episode starts and the task logic. Check it locally with "
        "`python DIR/main.py --headless` (docs/robotarium.md, 'Exporting to the Robotarium')."
    )
    parser.add_argument("run", help="run folder written by `cashmarl train` on a Robotarium task")
    parser.add_argument("--robotarium", required=True, metavar="DIR", help="the submission folder to write")
    parser.add_argument("--teams", default="deployment",
                        help="'deployment' (the paper's hardware teams, default), 'train', 'test' or a team file")
    parser.add_argument("--episodes", type=_positive_int, default=1,
                        help="episodes to export, teams cycled (default 1: one episode per Robotarium submission)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed: episode starts, as cashmarl eval")
    parser.add_argument("--run-seed", type=_non_negative_int, default=0, help="which training seed (default 0)")
    parser.add_argument("--update", type=_non_negative_int, default=None,
                        help="export this checkpoint (its update number) instead of the newest")
    parser.add_argument("--overwrite", action="store_true", help="replace an earlier export in DIR")


@subcommand("export", "write a trained Robotarium-task run as a Robotarium submission folder", _add_export_arguments)
def run_export(args) -> int:
    from cashmarl.evaluation.export import export_robotarium

    try:
        result = export_robotarium(args.run, args.robotarium, teams=args.teams, episodes=args.episodes,
                                   seed=args.seed, run_seed=args.run_seed, update=args.update,
                                   overwrite=args.overwrite)
    except errors.USER_ERRORS as error:
        return _fail(args, error)
    returns = result.reference_returns
    print(f"wrote {result.out_dir}: {', '.join(result.files)}")
    print(f"JAX evaluation of the {returns.size} exported episode(s): team return {returns.mean():.3f} "
          f"(per episode: {' '.join(f'{r:.3f}' for r in returns)})")
    print(f"check it in the Robotarium simulator: python {result.out_dir / 'main.py'} --headless")
    return 0
