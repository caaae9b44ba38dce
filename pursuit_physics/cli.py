"""The ``pursuit-physics`` command line.

Errors in user input print one line and exit non-zero, never a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import shlex
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .config import ConfigError, field_docs, flat_fields, from_flat, nested_type
from .files import StorageError, safe_name
from .maps import MapError, MapWarning, load_map, one_line

log = logging.getLogger("pursuit_physics")


class UsageError(Exception):
    """A bad flag value; exits with status 2."""


def _open_bars() -> list[Any]:
    """The progress bars on screen (none when tqdm was never imported)."""
    tqdm = sys.modules.get("tqdm")
    return list(getattr(getattr(tqdm, "tqdm", None), "_instances", ()))


def _fail(message: str, status: int) -> int:
    for bar in _open_bars():  # a bar's line ends before the error's starts
        bar.close()
    print(f"pursuit-physics: error: {one_line(message)}", file=sys.stderr)
    return status


def _print_beside_bars(text: str) -> None:
    """Print a line to stderr on a line of its own, the progress bars drawn again below it."""
    if _open_bars():
        from tqdm import tqdm

        tqdm.write(text, file=sys.stderr)
    else:
        print(text, file=sys.stderr)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    _print_beside_bars(f"pursuit-physics: warning: {message}")


class _LogHandler(logging.Handler):
    """Log lines to stderr, each on a line of its own whatever progress bar is showing."""

    def emit(self, record: logging.LogRecord) -> None:
        try:
            _print_beside_bars(self.format(record))
        except Exception:  # noqa: BLE001 - logging must never raise
            self.handleError(record)


# --------------------------------------------------------------------------- map


def cmd_map_check(args: argparse.Namespace) -> int:
    try:
        game_map = load_map(args.file)
    except MapError as exc:
        return _fail(str(exc), 1)
    print(game_map.summary())
    return 0


def cmd_map_show(args: argparse.Namespace) -> int:
    from .render import MAX_IMAGE_SIDE, map_image, write_png

    if not 64 <= args.size <= MAX_IMAGE_SIDE:
        raise UsageError(f"--size: must be in [64, {MAX_IMAGE_SIDE}] pixels, got {args.size}")
    try:
        game_map = load_map(args.file)
    except MapError as exc:
        return _fail(str(exc), 1)
    out = Path(args.out) if args.out else Path(f"{safe_name(game_map.name)}.png")
    _check_output(out, folder=False, suffix=".png")
    write_png(out, map_image(game_map, size=args.size))
    print(f"wrote {out}")
    return 0


def _check_output(path: Path, folder: bool, suffix: str = "") -> None:
    """Refuse an output path that cannot be written, before any work: a file where a folder is
    needed (or the other way round), an existing file of another kind than ``suffix`` (a run's
    config.json given as a report's path is not overwritten), or a nearest existing folder that
    is not writable."""
    if path.exists():
        if folder and not path.is_dir():
            raise UsageError(f"{path}: exists and is not a folder")
        if not folder and path.is_dir():
            raise UsageError(f"{path}: is a folder; give a file name")
        if suffix and path.suffix.lower() != suffix:
            raise UsageError(f"{path}: exists and is not a {suffix} file; not overwriting it (give a {suffix} path)")
    ancestor = path.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise UsageError(f"{path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: cannot write in {ancestor} (permission denied or a read-only file system)")


# --------------------------------------------------------------------------- jobs


def _docs(cls: type) -> dict[str, str]:
    """The help texts of a job's flat fields: its own and those of the groups it holds (the game's)."""
    docs = dict(field_docs(cls))
    for f in dataclasses.fields(cls):
        group = nested_type(f)
        if group is not None:
            docs.update(field_docs(group))
    return docs


def _flag_groups(parser: argparse.ArgumentParser, groups: dict[str, tuple[str, ...]] | None) -> Callable[[str], Any]:
    """Where a setting's flag goes: its argparse group of ``groups`` (created in their order), else the parser."""
    if not groups:
        return lambda name: parser
    made = {title: parser.add_argument_group(f"{title} settings") for title in groups}
    where = {name: made[title] for title, names in groups.items() for name in names}
    return lambda name: where.get(name, parser)


def add_dataclass_flags(
    parser: argparse.ArgumentParser,
    cls: type,
    skip: tuple[str, ...] = (),
    groups: dict[str, tuple[str, ...]] | None = None,
) -> None:
    """One ``--flag`` per dataclass field (a held group's fields flat among them, as ``--max-steps``
    of the game), typed by its default, with its docstring as help; with ``groups`` (title: field
    names), each listed flag under its title in ``--help``.

    Flags not given stay out of the namespace (``SUPPRESS``), so a job can tell what was set.
    """
    docs = _docs(cls)
    group_of = _flag_groups(parser, groups)
    for f in flat_fields(cls):
        if f.name in skip:
            continue
        where = group_of(f.name)
        flag = "--" + f.name.replace("_", "-")
        default = f.default
        # argparse formats help with %: a literal one (as in "95%") must be doubled
        help_text = f"{docs.get(f.name, '')} (default: {default})".replace("%", "%%")
        if isinstance(default, bool):
            # a setting on by default is turned off with --no-NAME
            action = argparse.BooleanOptionalAction if default else "store_true"
            where.add_argument(flag, dest=f.name, action=action, default=argparse.SUPPRESS, help=help_text)
        else:
            parse = _argument_type(f.metadata.get("parse", type(default)))
            where.add_argument(
                flag, dest=f.name, type=parse, default=argparse.SUPPRESS, metavar=f.name.upper(), help=help_text
            )


def _argument_type(parse: Callable[[str], Any]) -> Callable[[str], Any]:
    """A field's parser as an argparse type: its ValueError's message is what argparse prints
    (argparse would otherwise say "invalid parse_workers value")."""
    if parse in (int, float, str):
        return parse

    def convert(text: str) -> Any:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return convert


def _given(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The flat settings given on the command line."""
    return {f.name: getattr(args, f.name) for f in flat_fields(cls) if hasattr(args, f.name)}


def _job_config(args: argparse.Namespace, cls: type) -> Any:
    """The job's dataclass from the flags given, validated; a bad value is a usage error naming its flag."""
    try:
        config = from_flat(cls, _given(args, cls))
        config.validate()
    except ConfigError as exc:
        raise UsageError(exc.flag) from None
    return config


def cmd_train(args: argparse.Namespace) -> int:
    from .learning import RunError, TrainConfig, train
    from .learning.lifecycle import EXECUTION_SETTINGS

    given = _given(args, TrainConfig)
    if args.resume:
        execution = {k: v for k, v in given.items() if k in EXECUTION_SETTINGS}
        given = {k: v for k, v in given.items() if k not in EXECUTION_SETTINGS}
        if given or args.out or args.force:
            names = ", ".join("--" + k.replace("_", "-") for k in given) or ("--out" if args.out else "--force")
            raise UsageError(f"--resume takes every setting from RUN/config.json; drop {names}")
        run_dir = Path(args.resume)
        try:
            from .learning.runs import read_config

            config = dataclasses.replace(read_config(run_dir)["config"], **execution)
            config.validate()
        except RunError as exc:
            raise UsageError(str(exc)) from None
        except ConfigError as exc:
            raise UsageError(exc.flag) from None
    else:
        config = _job_config(args, TrainConfig)
        if args.out:
            run_dir = Path(args.out)
        else:
            run_dir = Path("runs") / f"{safe_name(Path(config.game.map).stem)}-{time.strftime('%Y%m%d-%H%M%S')}"
        _check_output(run_dir, folder=True)
    try:
        result = train(config, run_dir, resume=bool(args.resume), force=args.force, progress=not args.quiet)
    except MapError as exc:
        raise UsageError(f"--map: {exc}") from None
    except ConfigError as exc:
        raise UsageError(exc.flag) from None
    except RunError as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        return 130
    print(f"{result.run_dir}: {result.episodes} episodes ({result.env_steps} env-steps) in {result.seconds:.1f} s")
    _report_hint(result.run_dir)
    return 0


def _setting_error(exc: ConfigError, config: Any, run_dir: Path) -> str:
    """A bad setting met on a run: the job's own flag (a team size it overrides), else the run's config."""
    if exc.field in ("pursuers", "evaders") and getattr(config, exc.field, 0):
        return exc.flag
    return f"{run_dir / 'config.json'}: {exc}"


def cmd_eval(args: argparse.Namespace) -> int:
    from .learning import EvalConfig, RunError
    from .learning.evaluate import evaluate_run, evaluation_path, results_table

    config = _job_config(args, EvalConfig)
    try:
        results = evaluate_run(Path(args.run), config)
    except ConfigError as exc:
        raise UsageError(_setting_error(exc, config, Path(args.run))) from None
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    print(results_table(results))
    path = evaluation_path(Path(args.run), config)
    print(f"wrote {path.with_suffix('.csv')} and {path}")
    return 0


def cmd_exploit(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .learning.config import ExploitConfig
    from .learning.exploit import exploit_run, exploit_table

    config = _job_config(args, ExploitConfig)
    run_dir = Path(args.run)
    try:
        result = exploit_run(run_dir, config, progress=not args.quiet)
    except ConfigError as exc:
        raise UsageError(f"{run_dir / 'config.json'}: {exc}") from None
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        return 130
    print(exploit_table(result))
    print(f"wrote {config.result_path(run_dir)}")
    _report_hint(run_dir)
    return 0


def _report_hint(folder: Path) -> None:
    print(f"report: pursuit-physics report {shlex.quote(str(folder))}")


def cmd_report(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .report import write_report

    out = Path(args.out) if args.out else None
    if out is not None:
        _check_output(out, folder=False, suffix=".html")
    try:
        path = write_report(Path(args.run), out, progress=not args.quiet)
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {path}")
    return 0


def _grid_flags(parser: argparse.ArgumentParser) -> None:
    """Every train setting as a sweep flag taking one value or comma-separated values (a grid)."""
    from .learning import TrainConfig
    from .learning.config import TRAIN_GROUPS
    from .learning.sweep import NOT_GRIDDED

    docs = _docs(TrainConfig)
    group_of = _flag_groups(parser, TRAIN_GROUPS)
    for f in flat_fields(TrainConfig):
        if f.name in NOT_GRIDDED:
            continue
        flag = "--" + f.name.replace("_", "-")
        help_text = f"{docs.get(f.name, '')} (default: {f.default}; comma-separated values: a grid)".replace("%", "%%")
        kwargs: dict[str, Any] = {"nargs": "?", "const": "true"} if isinstance(f.default, bool) else {}
        group_of(f.name).add_argument(flag, dest=f"grid_{f.name}", default=argparse.SUPPRESS, metavar="V[,V...]",
                                      help=help_text, **kwargs)  # fmt: skip


def _grid_values(args: argparse.Namespace) -> tuple[dict[str, list[Any]], dict[str, Any]]:
    """The sweep's grid (flags given several values) and base settings (flags given one)."""
    from .learning import TrainConfig

    grid: dict[str, list[Any]] = {}
    base: dict[str, Any] = {}
    for f in flat_fields(TrainConfig):
        text = getattr(args, f"grid_{f.name}", None)
        if text is None:
            continue
        flag = "--" + f.name.replace("_", "-")
        values = []
        for item in str(text).split(","):
            item = item.strip()
            try:
                if isinstance(f.default, bool):
                    if item.lower() not in ("true", "false", "1", "0"):
                        raise ValueError
                    values.append(item.lower() in ("true", "1"))
                else:
                    values.append(f.metadata.get("parse", type(f.default))(item))
            except ValueError:
                raise UsageError(f"{flag}: not a {type(f.default).__name__}: {item!r}") from None
        if len(set(map(str, values))) != len(values):
            raise UsageError(f"{flag}: a value is given twice")
        if len(values) == 1:
            base[f.name] = values[0]
        else:
            grid[f.name] = values
    return grid, base


def cmd_sweep(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .learning.config import SweepConfig
    from .learning.sweep import run_sweep

    config = _job_config(args, SweepConfig)
    grid, base = _grid_values(args)
    out = Path(args.out)
    _check_output(out, folder=True)
    try:
        summary = run_sweep(out, grid, base, config, progress=not args.quiet)
    except ConfigError as exc:
        raise UsageError(exc.flag) from None
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    except KeyboardInterrupt:
        log.warning("interrupted: run the same command again to resume the sweep")
        return 130
    for s in summary["settings"]:
        learned = next((m for m in s["metrics"] if m["pursuer"] == "learned" and m["evader"] == "random"
                        and m["metric"] == "median_steps"), None)  # fmt: skip
        what = json.dumps(s["setting"]) if s["setting"] else "(base settings)"
        if learned:
            lo, hi = max(learned["ci"][0], 0.0), learned["ci"][1]  # a t interval of few seeds can dip below 0 steps
            print(f"{what}: learned pursuer vs random evader, median steps {learned['mean']:.1f} "
                  f"(95% CI {lo:.1f}-{hi:.1f}, {learned['n']} seed{'s' if learned['n'] != 1 else ''})")  # fmt: skip
        else:
            print(f"{what}: {len(s['seeds'])} seeds")
    print(f"wrote {out / 'summary.json'} and {out / 'summary.csv'}")
    _report_hint(out)
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .plots import plot_run

    if not 1 <= args.width <= 100_001 or args.width % 2 == 0:
        raise UsageError(f"--width: must be an odd number in [1, 100001], got {args.width}")
    if not Path(args.run).is_dir():
        raise UsageError(f"{args.run}: no such run or sweep folder")
    try:
        from .learning.sweep import is_sweep
        from .plots import plot_sweep

        paths = (plot_sweep if is_sweep(Path(args.run)) else plot_run)(Path(args.run), args.width)
    except RunError as exc:
        raise UsageError(str(exc)) from None
    for path in paths:
        print(f"wrote {path}")
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .learning.config import RenderConfig
    from .record import RenderError, record_run
    from .render import VideoError

    config = _job_config(args, RenderConfig)
    run_dir = Path(args.run)
    out = Path(args.out) if args.out else Path("videos") / run_dir.resolve().name
    _check_output(out, folder=True)
    try:
        paths = record_run(run_dir, out, config, progress=not args.quiet)
    except ConfigError as exc:
        raise UsageError(_setting_error(exc, config, run_dir)) from None
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    except (VideoError, RenderError) as exc:
        return _fail(str(exc), 1)
    for path in paths:
        print(f"wrote {path}")
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from .learning import RunError
    from .learning.config import ReplayConfig
    from .record import RenderError
    from .replay import default_replay_path, write_replay

    config = _job_config(args, ReplayConfig)
    run_dir = Path(args.run)
    out = Path(args.out) if args.out else default_replay_path(run_dir, config)
    _check_output(out, folder=False, suffix=".html")
    try:
        path = write_replay(run_dir, out, config, progress=not args.quiet)
    except ConfigError as exc:
        raise UsageError(_setting_error(exc, config, run_dir)) from None
    except (RunError, MapError) as exc:
        raise UsageError(str(exc)) from None
    except RenderError as exc:
        return _fail(str(exc), 1)
    print(f"wrote {path}")
    return 0


# --------------------------------------------------------------------------- parser


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


COMMANDS = ("map", "train", "eval", "sweep", "plot", "exploit", "render", "replay", "report")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every command's flags, or (``only``) just those of one command,
    the others listed by name and help. The job classes whose fields are the flags import the
    package's heavier parts (numba's kernels among them), which ``--help`` and ``map check`` need not
    wait for."""
    parser = _Parser(
        prog="pursuit-physics",
        description="2D robot pursuit-evasion with rigid-body physics and tabular Q-learning.",
        epilog="Each command has its own --help. Bad input prints one line and exits non-zero.",
    )
    parser.add_argument("--version", action="version", version=f"pursuit-physics {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    parser.add_argument(
        "--plugin",
        action="append",
        metavar="MODULE_OR_FILE",
        help="import a module or .py file that registers sensors or learners, before the command (repeatable, allowed "
        "anywhere on the line; also the PURSUIT_PHYSICS_PLUGINS variable, comma-separated)",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def wanted(command: str) -> bool:
        return only is None or only == command

    map_parser = sub.add_parser("map", help="check or draw map files")
    if wanted("map"):
        map_sub = map_parser.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
        check = map_sub.add_parser("check", help="validate a map and print a one-line summary")
        check.add_argument("file", help="map file (.txt, .yaml, .yml) or bundled map name")
        check.set_defaults(func=cmd_map_check)
        show = map_sub.add_parser("show", help="draw a map with its spawn cells to a PNG")
        show.add_argument("file", help="map file or bundled map name")
        show.add_argument("--out", help="PNG to write (default: NAME.png)")
        show.add_argument("--size", type=int, default=640, help="pixels along the longer side (default 640)")
        show.set_defaults(func=cmd_map_show)

    train = sub.add_parser(
        "train",
        help="train pursuers and evaders against each other (or against a frozen side)",
        description="Independent Q-learning (or SARSA, or one table per team) for every agent on a physics world.",
    )
    if wanted("train"):
        from .learning.config import TRAIN_GROUPS, TrainConfig

        add_dataclass_flags(train, TrainConfig, groups=TRAIN_GROUPS)
        folder = train.add_argument_group("run folder")
        folder.add_argument("--out", help="run folder (default: runs/MAP-TIMESTAMP)")
        folder.add_argument("--resume", metavar="RUN", help="continue a stopped or killed run from its last checkpoint")
        folder.add_argument("--force", action="store_true", help="replace an existing run folder")
        folder.add_argument("--quiet", action="store_true", help="no progress bar")
        train.set_defaults(func=cmd_train)

    ev = sub.add_parser("eval", help="evaluate a run's learned policies against random and scripted baselines")
    if wanted("eval"):
        from .learning.config import EvalConfig

        ev.add_argument("run", help="run folder")
        add_dataclass_flags(ev, EvalConfig)
        ev.set_defaults(func=cmd_eval)

    sweep = sub.add_parser(
        "sweep",
        help="train and evaluate a grid of settings over several seeds; summarize with 95%% confidence intervals",
        description="Every train flag takes one value or comma-separated values (a grid): each setting of the "
        "grid is trained and evaluated once per seed, each trial an ordinary run folder under --out. Running "
        "the same command again resumes the sweep.",
    )
    if wanted("sweep"):
        from .learning.config import SweepConfig

        sweep.add_argument("--out", required=True, help="the sweep's folder")
        add_dataclass_flags(sweep, SweepConfig)
        _grid_flags(sweep)
        sweep.add_argument("--quiet", action="store_true", help="no progress bar")
        sweep.set_defaults(func=cmd_sweep)

    plot = sub.add_parser("plot", help="draw a run's (or a sweep's) learning curves into RUN/plots/")
    if wanted("plot"):
        plot.add_argument("run", help="run folder")
        plot.add_argument("--width", type=int, default=101, help="median filter width in episodes (default 101)")
        plot.set_defaults(func=cmd_plot)

    exploit = sub.add_parser(
        "exploit",
        help="train a best response against one frozen side of a run and measure what it gains",
        description="Freeze a run's learned pursuers or evaders, train a fresh learner for the other side against "
        "them, evaluate it and the run's own agents of that side from the same start states, and write "
        "RUN/exploit_<against>.json.",
    )
    if wanted("exploit"):
        from .learning.config import ExploitConfig

        exploit.add_argument("run", help="run folder")
        add_dataclass_flags(exploit, ExploitConfig)
        exploit.add_argument("--quiet", action="store_true", help="no progress bar")
        exploit.set_defaults(func=cmd_exploit)

    render = sub.add_parser("render", help="write capture videos of a run's policies (no display needed)")
    if wanted("render"):
        from .learning.config import RenderConfig

        render.add_argument("run", help="run folder")
        add_dataclass_flags(render, RenderConfig)
        render.add_argument("--out", help="folder for the videos (default: videos/RUN_NAME)")
        render.add_argument("--quiet", action="store_true", help="no progress bar")
        render.set_defaults(func=cmd_render)

    replay = sub.add_parser(
        "replay",
        help="write an HTML page that replays episodes step by step: states, action values, beliefs (opens offline)",
        description="Plays a run's policies as render does (the same opponents, seed, --epsilon, --min-steps and "
        "picks) and writes one self-contained page: the map and robots, each agent's discrete state, its action "
        "values and the action it took, the belief, and the steps whose joint state repeats.",
    )
    if wanted("replay"):
        from .learning.config import ReplayConfig

        replay.add_argument("run", help="run folder (or a snapshot, RUN/snapshots/episode_N)")
        add_dataclass_flags(replay, ReplayConfig)
        replay.add_argument("--out", help="the HTML file to write (default: RUN/replays/<settings>.html)")
        replay.add_argument("--quiet", action="store_true", help="no progress bar")
        replay.set_defaults(func=cmd_replay)

    report = sub.add_parser(
        "report",
        help="write one self-contained HTML page of a run or a sweep (opens offline in any browser)",
        description="A run: settings, learning curves, evaluation, exploitability and a capture animation. A sweep: "
        "the settings grid, the summary over seeds with 95%% intervals and the curves with bands. Every picture is "
        "embedded; nothing is fetched from elsewhere.",
    )
    if wanted("report"):
        report.add_argument("run", help="run or sweep folder")
        report.add_argument("--out", help="the HTML file to write (default: RUN/report.html)")
        report.add_argument("--quiet", action="store_true", help="no progress bar")
        report.set_defaults(func=cmd_report)

    if tuple(sub.choices) != COMMANDS:  # _command() finds the command to build by these names
        raise RuntimeError(f"COMMANDS {COMMANDS} differ from the parser's {tuple(sub.choices)}")
    return parser


def _command(argv: Sequence[str]) -> str:
    """The command a command line names (its first word that is not an option), or "" for none."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else ""
    return ""


def _take_plugins(argv: list[str]) -> tuple[list[str], list[str]]:
    """``--plugin X`` and ``--plugin=X`` anywhere on the line, and the rest of it."""
    plugins, rest = [], []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--plugin":
            if i + 1 >= len(argv):
                raise UsageError("--plugin: expected a module name or a .py file")
            plugins.append(argv[i + 1])
            i += 2
            continue
        if arg.startswith("--plugin="):
            plugins.append(arg.split("=", 1)[1])
        else:
            rest.append(arg)
        i += 1
    return plugins, rest


def main(argv: Sequence[str] | None = None) -> int:
    from .plugins import PluginError, add_plugins

    try:
        plugins, argv = _take_plugins(list(sys.argv[1:] if argv is None else argv))
        if plugins:
            add_plugins(plugins)
    except (UsageError, PluginError) as exc:
        return _fail(str(exc), 2)
    parser = build_parser(_command(argv))
    args = parser.parse_args(argv)
    handler = _LogHandler()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO, handlers=[handler])
    logging.getLogger("matplotlib").setLevel(logging.WARNING)
    warnings.simplefilter("always", MapWarning)
    warnings.showwarning = _show_warning
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        return _fail(str(exc), 2)
    except StorageError as exc:  # a full disk, a read-only file system: the message says what is kept
        return _fail(str(exc), 1)
    except OSError as exc:  # any other file the job could not read or write, named
        where = f"{exc.filename}: " if exc.filename else ""
        return _fail(f"{where}{exc.strerror or exc}", 1)
    except PluginError as exc:  # a plugin broke its contract mid-run
        if exc.__cause__ is not None:
            logging.getLogger("pursuit_physics").debug("the plugin's traceback:", exc_info=exc.__cause__)
        return _fail(str(exc), 1)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
