"""The ``cashmarl`` command line: one subparser and one function per subcommand.

Subcommands register in :data:`SUBCOMMANDS` with :func:`subcommand` as ``(name, help, add_arguments(parser),
run(args) -> int)``: ``train`` and ``quickstart`` here, ``eval``, ``render`` and ``reproduce`` in
:mod:`cashmarl.commands` (imported when the parser is built). Every bad input ends as one line
``cashmarl: error: …`` and exit status 2 (:mod:`cashmarl.errors`; tracebacks with ``--debug`` or
``CASHMARL_DEBUG=1``), before any file is written; docs/errors.md lists the handled inputs.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable, NamedTuple

from cashmarl import errors


class Subcommand(NamedTuple):
    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]


SUBCOMMANDS: list[Subcommand] = []


def subcommand(name: str, help: str, add_arguments: Callable[[argparse.ArgumentParser], None]):
    """Decorator: registers ``run(args) -> int`` as the subcommand ``name``."""

    def register(run: Callable[[argparse.Namespace], int]):
        SUBCOMMANDS.append(Subcommand(name, help, add_arguments, run))
        return run

    return register


class UsageError(ValueError):
    """A command line argparse rejects (unknown flag, a value of the wrong type): one line like every error."""


class ArgumentParser(argparse.ArgumentParser):
    """argparse, but a bad command line raises :class:`UsageError` (one line) instead of printing the usage block
    and exiting; ``--help`` is unchanged. Subparsers inherit the class."""

    def error(self, message):
        raise UsageError(f"{message} (see: {self.prog} --help)")


def env_steps(text: str) -> int:
    """argparse type of ``--timesteps``: a positive whole number of env transitions (``5e6`` allowed)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value.is_integer() and value >= 1):
        raise argparse.ArgumentTypeError(f"{text!r} is not allowed; give a positive whole number of env steps "
                                         "(e.g. 5e6)")
    return int(value)


# ------------------------------------------------------------------------------------------------------- train


def _train_epilog() -> str:
    from cashmarl.training import config as C

    try:
        fields = C.describe_fields(C.build_config("qmix", "firefighting", "cash"))
    except Exception as error:  # help must never crash
        fields = f"(field list unavailable: {error})"
    return (
        "examples:\n"
        "  cashmarl train --algo qmix --task firefighting --arch cash --seeds 10 --timesteps 5000000 "
        "--run-dir runs/x\n"
        "  cashmarl train --resume runs/x\n"
        "  cashmarl train --arch rnn-exp --set algorithm.lr=0.001 --set run.eval_interval=100000\n\n"
        "config fields (--set section.key=value; shown with the QMIX / Firefighting / CASH preset):\n" + fields
    )


def _add_train_arguments(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = _train_epilog()
    parser.add_argument("--algo", default=None, help="algorithm: qmix, mappo or dagger; default qmix")
    parser.add_argument("--task", default=None,
                        help="task: firefighting, mining or one added with cashmarl.register_task "
                             "(default firefighting)")
    parser.add_argument("--arch", default=None, help="architecture: cash, rnn-imp, rnn-exp, rnn-id, indv; default cash")
    parser.add_argument("--seeds", type=int, default=None, help="number of seeds (run.num_seeds)")
    parser.add_argument("--seed", type=int, default=None, help="base seed (run.seed)")
    parser.add_argument("--timesteps", type=env_steps, default=None,
                        help="env transitions (run.total_timesteps), e.g. 5e6")
    parser.add_argument("--run-dir", default=None, help="run folder; default runs/<algo>-<task>-<arch>-s<seed>")
    parser.add_argument("--config", default=None, help="a config YAML (e.g. another run's config.yaml) as the base")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override any config field, e.g. --set algorithm.lr=0.001 (repeatable)")
    parser.add_argument("--preset", default="paper",
                        help="named preset of the algorithm: paper (default, the paper's settings) or cpu (what docs/learning.md chose for a CPU budget)")
    parser.add_argument("--no-preset", action="store_true", help="start from library defaults, not the paper preset")
    parser.add_argument("--resume", default=None, metavar="RUN_DIR",
                        help="continue a killed run from its newest checkpoint (its config.yaml; --set may change "
                             "only the checkpoint cadence and logging, e.g. --set run.checkpoint_interval=100000)")
    parser.add_argument("--overwrite", action="store_true", help="start afresh in a run folder that holds a run")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--print-config", action="store_true", help="print the resolved config YAML and exit")


def resolve_train_config(args: argparse.Namespace):
    """The validated config of a ``train`` command line: base (preset or --config) + named flags + --set."""
    from cashmarl.training import config as C

    overrides = C.parse_overrides(args.set)
    named = {}
    if args.seeds is not None:
        named.setdefault("run", {})["num_seeds"] = args.seeds
    if args.seed is not None:
        named.setdefault("run", {})["seed"] = args.seed
    if args.timesteps is not None:
        named.setdefault("run", {})["total_timesteps"] = args.timesteps
    if args.no_progress:
        named.setdefault("run", {})["progress"] = False
    if args.config:
        base = C.load_yaml_file(args.config, what="--config")
        if args.algo and args.algo != base.algo:
            raise ValueError(f"--algo {args.algo} contradicts the config file's algo {base.algo}")
        flags = {}
        if args.task:
            flags.setdefault("task", {})["name"] = args.task
        if args.arch:
            flags.setdefault("network", {})["architecture"] = args.arch
        return C.apply_overrides(base, C.deep_merge(C.deep_merge(flags, named), overrides))
    return C.build_config(
        args.algo or "qmix",
        args.task or "firefighting",
        args.arch or "cash",
        overrides=C.deep_merge(named, overrides),
        preset=not args.no_preset,
        preset_name=args.preset,
    )


@subcommand("train", "train a policy (or --resume a killed run)", _add_train_arguments)
def cmd_train(args: argparse.Namespace) -> int:
    from cashmarl.training import config as C
    from cashmarl.training import engine

    if args.resume:
        conflicting = [flag for flag, value in (
            ("--algo", args.algo), ("--task", args.task), ("--arch", args.arch), ("--seeds", args.seeds),
            ("--seed", args.seed), ("--timesteps", args.timesteps), ("--config", args.config),
            ("--run-dir", args.run_dir)) if value is not None]
        if conflicting:
            raise ValueError(f"--resume takes its config from the run folder; drop {', '.join(conflicting)}")
        result = engine.resume(args.resume, progress=False if args.no_progress else None,
                               overrides=C.parse_overrides(args.set))
        if result.already_finished:
            print(f"cashmarl: {result.run_dir} is already finished ({result.final_eval['env_steps']:,} env steps, "
                  "final_eval.json); nothing to resume", file=sys.stderr)
        _print_final(result)
        return 0
    config = resolve_train_config(args)
    if args.print_config:
        print(C.dump_yaml(config), end="")
        return 0
    run_dir = args.run_dir or str(Path("runs") / C.run_name(config))

    def announce(planned_env_steps: int) -> None:  # after every check, before anything is written
        print(f"training {config.algo} / {config.task.name} / {config.network.architecture}, "
              f"{config.run.num_seeds} seed(s), {planned_env_steps:,} env steps -> {run_dir}", file=sys.stderr)

    result = engine.train_from_config(config, run_dir=run_dir, overwrite=args.overwrite, on_start=announce)
    _print_final(result)
    return 0


def _print_final(result) -> None:
    if result.final_eval is None:
        return
    print(format_eval_table(result.final_eval["metrics"]))
    print(f"run folder: {result.run_dir}")


def format_eval_table(metrics: dict, before: dict | None = None) -> str:
    """A small table of ID/OOD success, fraction of fires or makespan, team return (mean ± std over seeds)."""
    names = [("success", "success"), ("fires_extinguished", "fires out"), ("makespan", "makespan"),
             ("team_return", "team return")]
    names = [(k, label) for k, label in names if f"eval_id/{k}" in metrics]
    header = f"{'teams':<46}" + "".join(f"{label:>18}" for _, label in names)
    lines = [header, "-" * len(header)]
    rows = [("eval_id", "training teams (ID)"), ("eval_val", "validation teams (selection)"),
            ("eval_ood", "unseen test teams (OOD)")]
    for prefix, label in rows:
        if not any(name.startswith(prefix + "/") for name in metrics):
            continue
        for tag, source in (("", metrics), (" before training", before)):
            if source is None:
                continue
            cells = []
            for key, _ in names:
                entry = source.get(f"{prefix}/{key}")
                if not entry:
                    cells.append(f"{'':>18}")
                elif math.isfinite(entry.get("std", math.nan)) and len(entry.get("per_seed", (0, 0))) > 1:
                    cells.append(f"{entry['mean']:>10.2f} ± {entry['std']:<5.2f}")
                else:  # one seed: no spread to report
                    cells.append(f"{entry['mean']:>10.2f}{'':8}")
            lines.append(f"{(label + tag):<46}" + "".join(cells))
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------------- quickstart

QUICKSTART_TIMESTEPS = None  # the cpu preset's budget
QUICKSTART_CHOICES = {"algo": ("dagger", "mappo", "qmix"), "task": ("mining", "firefighting")}


def _add_quickstart_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", default="runs/quickstart", help="run folder (default runs/quickstart)")
    parser.add_argument("--algo", default="dagger", choices=QUICKSTART_CHOICES["algo"],
                        help="algorithm (default dagger: imitation of the task's expert, the setting whose seeds "
                             "all generalise best; docs/learning.md)")
    parser.add_argument("--task", default="mining", choices=QUICKSTART_CHOICES["task"], help="task (default mining)")
    parser.add_argument("--timesteps", type=env_steps, default=QUICKSTART_TIMESTEPS,
                        help="env transitions (default: the cpu preset's; 100k for DAgger on Mining, in whole "
                             "iterations of 10k; 1M for MAPPO)")
    parser.add_argument("--seeds", type=int, default=1, help="seeds (default 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def quickstart_config(timesteps: int | None = QUICKSTART_TIMESTEPS, seeds: int = 1, progress: bool = True,
                      algo: str = "dagger", task: str = "mining"):
    """A CASH team policy that learns within a few CPU minutes, tested on unseen teams.

    The algorithm's ``cpu`` preset (docs/learning.md: chosen by seed ablations on training and validation teams) for
    CASH on ``task``; default DAgger on Mining (CASH 128/64, 10 iterations of 200 episodes, 100k env steps), the
    cell whose ten seeds generalise best to unseen teams (docs/learning.md). ``timesteps`` replaces the preset's
    budget (MAPPO and QMIX: their learning rate and exploration then anneal over it; DAgger: whole iterations).
    Evaluation every 100k steps (DAgger: after every iteration) with 64 greedy episodes per team set, on the training
    teams, the validation teams and the paper's unseen test teams; each seed keeps the policy of its best
    evaluation on training + validation teams (``run.select_metric``; never chosen on the test teams, which stay the
    out-of-distribution check). No intermediate checkpoints.
    """
    from cashmarl.training import config as C

    run = {"num_seeds": seeds, "eval_interval": 100_000, "eval_episodes": 64, "checkpoint_interval": 0,
           "progress": progress, "select_metric": "eval_id/success,eval_val/success"}
    overrides = {"run": run, "task": {"validation_teams": "validation"}}
    if algo == "dagger":  # an evaluation after every iteration (the preset's interval); the budget is iterations
        del run["eval_interval"]
        if timesteps is not None:
            from cashmarl.algorithms import dagger

            overrides["algorithm"] = {"iterations": dagger.cpu_iterations(task, int(timesteps))}
    if timesteps is not None:
        run["total_timesteps"] = int(timesteps)
    return C.build_config(algo, task, "cash", preset_name="cpu", overrides=overrides)


@subcommand("quickstart", "train a CASH team policy in a few minutes (DAgger on Mining by default) and test it on "
            "unseen teams", _add_quickstart_arguments)
def cmd_quickstart(args: argparse.Namespace) -> int:
    from cashmarl.experiments.grids import ALGORITHM_LABELS
    from cashmarl.io import source_revision
    from cashmarl.training import engine

    revision = source_revision()
    config = quickstart_config(args.timesteps, args.seeds, progress=not args.no_progress, algo=args.algo,
                               task=args.task)

    def announce(planned_env_steps: int) -> None:
        print(f"quickstart: {ALGORITHM_LABELS[args.algo]} + CASH on {args.task} (preset cpu), "
              f"{planned_env_steps:,} env steps, "
              f"{config.run.num_seeds} seed(s) -> {args.run_dir}; cashmarl {revision}", file=sys.stderr)

    start = time.perf_counter()
    result = engine.train_from_config(config, run_dir=args.run_dir, overwrite=True, on_start=announce)
    before = {k: {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else math.nan}
              for k, v in result.rows[0].items() if k.startswith("eval_")}
    print(format_eval_table(result.final_eval["metrics"], before=before))
    if "selected_env_steps" in result.final_eval:
        print(f"policy kept per seed (best on training + validation teams) from env step(s) "
              f"{', '.join(f'{s:,}' for s in result.final_eval['selected_env_steps'])}")
    print(f"wall time {time.perf_counter() - start:.0f} s (compile {result.compile_s:.0f} s); "
          f"run folder {result.run_dir}; cashmarl {revision}")
    return 0


# -------------------------------------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    import cashmarl

    parser = ArgumentParser(
        prog="cashmarl", description="Capability-Aware Shared Hypernetworks (CASH) for heterogeneous robot teams."
    )
    parser.add_argument("--version", action="version", version=f"cashmarl {cashmarl.__version__}")
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    import cashmarl.commands  # noqa: F401  (registers eval, render and reproduce)

    for entry in SUBCOMMANDS:
        sub = subparsers.add_parser(entry.name, help=entry.help, description=entry.help)
        entry.add_arguments(sub)  # may replace the description with a longer one
        sub.set_defaults(_run=entry.run)
    for sub in subparsers.choices.values():  # `cashmarl train --debug` as well as `cashmarl --debug train`
        sub.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=DEBUG_HELP)
    return parser


DEBUG_HELP = f"print the traceback with an error (also: environment variable {errors.DEBUG_ENV}=1)"


def main(argv=None) -> int:
    """Runs one command line; returns the exit status (0, 2 for any bad input, 1 for a bug, 130 interrupted)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = errors.debug_enabled("--debug" in argv)
    saved_debug_env = os.environ.get(errors.DEBUG_ENV)
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        debug = errors.debug_enabled(getattr(args, "debug", False))
        if debug:  # library code (e.g. errors.quiet_libraries) asks the environment
            os.environ[errors.DEBUG_ENV] = "1"
        run = getattr(args, "_run", None)
        if run is None:
            parser.print_help()
            return 2
        from cashmarl.io import source_revision
        from cashmarl.training import compile_cache  # imports jax: not for --help or a bare `cashmarl`

        source_revision()  # the commit of the code this process loaded, remembered before a long run starts
        compile_cache.enable_from_environment()  # CASHMARL_COMPILATION_CACHE (default on, ~/.cache/cashmarl/xla)
        return run(args)
    except KeyboardInterrupt:
        print("cashmarl: interrupted (resume with: cashmarl train --resume <run folder>)", file=sys.stderr)
        return 130
    except Exception as error:  # noqa: BLE001 - the one error path: one line, traceback only when debugging
        return errors.report(error, debug=debug)
    finally:
        if saved_debug_env is None:
            os.environ.pop(errors.DEBUG_ENV, None)
        else:
            os.environ[errors.DEBUG_ENV] = saved_debug_env


if __name__ == "__main__":
    # `python -m cashmarl.cli`: run the importable cashmarl.cli, the module cashmarl.commands registers its
    # subcommands in (this file runs as __main__, a second copy with its own SUBCOMMANDS).
    from cashmarl import cli as _cli

    sys.exit(_cli.main())
