"""The ``cashmarl`` command line: one subparser and one function per subcommand.

Subcommands register in :data:`SUBCOMMANDS` with :func:`subcommand` as ``(name, help, add_arguments(parser),
run(args) -> int)``: ``train`` and ``quickstart`` here, ``eval``, ``render`` and ``reproduce`` in
:mod:`cashmarl.commands` (imported when the parser is built). Every bad input ends as one line ``cashmarl: error: …``
and exit status 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Callable, NamedTuple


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
    parser.add_argument("--timesteps", type=float, default=None, help="env transitions (run.total_timesteps), e.g. 5e6")
    parser.add_argument("--run-dir", default=None, help="run folder; default runs/<algo>-<task>-<arch>-s<seed>")
    parser.add_argument("--config", default=None, help="a config YAML (e.g. another run's config.yaml) as the base")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override any config field, e.g. --set algorithm.lr=0.001 (repeatable)")
    parser.add_argument("--preset", default="paper",
                        help="named preset of the algorithm: paper (default); dagger also has cpu")
    parser.add_argument("--no-preset", action="store_true", help="start from library defaults, not the paper preset")
    parser.add_argument("--resume", default=None, metavar="RUN_DIR",
                        help="continue a killed run from its newest checkpoint (no other config options)")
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
        if args.timesteps != int(args.timesteps) or args.timesteps < 1:
            raise ValueError(f"--timesteps must be a positive whole number, got {args.timesteps}")
        named.setdefault("run", {})["total_timesteps"] = int(args.timesteps)
    if args.no_progress:
        named.setdefault("run", {})["progress"] = False
    if args.config:
        base = C.load_yaml(args.config)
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
            ("--run-dir", args.run_dir), ("--set", args.set or None)) if value is not None]
        if conflicting:
            raise ValueError(f"--resume takes its config from the run folder; drop {', '.join(conflicting)}")
        result = engine.resume(args.resume, progress=False if args.no_progress else None)
        _print_final(result)
        return 0
    config = resolve_train_config(args)
    if args.print_config:
        print(C.dump_yaml(config), end="")
        return 0
    run_dir = args.run_dir or str(Path("runs") / C.run_name(config))
    print(f"training {config.algo} / {config.task.name} / {config.network.architecture}, "
          f"{config.run.num_seeds} seed(s), {config.run.total_timesteps:,} env steps -> {run_dir}", file=sys.stderr)
    result = engine.train_from_config(config, run_dir=run_dir, overwrite=args.overwrite)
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
    header = f"{'teams':<42}" + "".join(f"{label:>18}" for _, label in names)
    lines = [header, "-" * len(header)]
    rows = [("eval_id", "training teams (ID)"), ("eval_ood", "unseen test teams (OOD)")]
    for prefix, label in rows:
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
            lines.append(f"{(label + tag):<42}" + "".join(cells))
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------------- quickstart

QUICKSTART_TIMESTEPS = 320_000
QUICKSTART_CHOICES = {"algo": ("mappo", "qmix"), "task": ("mining", "firefighting")}


def _add_quickstart_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--run-dir", default="runs/quickstart", help="run folder (default runs/quickstart)")
    parser.add_argument("--algo", default="mappo", choices=QUICKSTART_CHOICES["algo"], help="algorithm (default mappo)")
    parser.add_argument("--task", default="mining", choices=QUICKSTART_CHOICES["task"], help="task (default mining)")
    parser.add_argument("--timesteps", type=float, default=QUICKSTART_TIMESTEPS,
                        help=f"env transitions (default {QUICKSTART_TIMESTEPS:,})")
    parser.add_argument("--seeds", type=int, default=1, help="seeds (default 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def quickstart_config(timesteps: int = QUICKSTART_TIMESTEPS, seeds: int = 1, progress: bool = True,
                      algo: str = "mappo", task: str = "mining"):
    """A CASH team policy with a short budget that learns within a few CPU minutes, tested on unseen teams.

    Default: MAPPO + CASH on Mining with the paper's MAPPO hyperparameters (its learning rate anneals over the
    shorter run). With ``algo="qmix"``, ε anneals over the first 25% of the budget instead of 800k transitions (the
    paper's schedule would explore for the whole short run). Evaluation every 80k steps, no intermediate checkpoints.
    """
    from cashmarl.training import config as C

    run = {"total_timesteps": int(timesteps), "num_seeds": seeds, "eval_interval": 80_000,
           "eval_episodes": 32, "checkpoint_interval": 0, "progress": progress}
    overrides: dict = {"run": run}
    if algo == "qmix":
        overrides["algorithm"] = {"epsilon_anneal_transitions": max(1, int(0.25 * timesteps))}
    return C.build_config(algo, task, "cash", overrides=overrides)


@subcommand("quickstart", "train a CASH team policy in a few minutes (MAPPO on Mining by default) and test it on "
            "unseen teams", _add_quickstart_arguments)
def cmd_quickstart(args: argparse.Namespace) -> int:
    from cashmarl.training import engine

    config = quickstart_config(int(args.timesteps), args.seeds, progress=not args.no_progress, algo=args.algo,
                               task=args.task)
    print(f"quickstart: {args.algo.upper()} + CASH on {args.task}, {config.run.total_timesteps:,} env steps, "
          f"{config.run.num_seeds} seed(s) -> {args.run_dir}", file=sys.stderr)
    start = time.perf_counter()
    result = engine.train_from_config(config, run_dir=args.run_dir, overwrite=True)
    before = {k: {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else math.nan}
              for k, v in result.rows[0].items() if k.startswith("eval_")}
    print(format_eval_table(result.final_eval["metrics"], before=before))
    print(f"wall time {time.perf_counter() - start:.0f} s (compile {result.compile_s:.0f} s); "
          f"run folder {result.run_dir}")
    return 0


# -------------------------------------------------------------------------------------------------------- main


def build_parser() -> argparse.ArgumentParser:
    import cashmarl

    parser = argparse.ArgumentParser(
        prog="cashmarl", description="Capability-Aware Shared Hypernetworks (CASH) for heterogeneous robot teams."
    )
    parser.add_argument("--version", action="version", version=f"cashmarl {cashmarl.__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    import cashmarl.commands  # noqa: F401  (registers eval, render and reproduce)

    for entry in SUBCOMMANDS:
        sub = subparsers.add_parser(entry.name, help=entry.help, description=entry.help)
        entry.add_arguments(sub)  # may replace the description with a longer one
        sub.set_defaults(_run=entry.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help()
        return 2
    try:
        return run(args)
    except ValueError as error:  # config/checkpoint/team problems: one line, no traceback
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        print(f"cashmarl: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("cashmarl: interrupted (resume with: cashmarl train --resume <run folder>)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
