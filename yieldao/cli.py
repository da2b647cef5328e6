"""The ``yieldao`` command: a thin layer over the Python API, one subcommand per stage.

Each command module ``yieldao.pipeline.commands.<name>`` (commands compose stages, so
they live in ``pipeline/``) provides ``COMMAND`` (the subcommand name),
``HELP`` (one line of physics), ``add_arguments(parser)`` and ``run(args, config) -> int``.
Common options: ``--config FILE.toml``, repeated ``--set group.key=value`` and ``--debug``.

Errors: bad input (:class:`~yieldao.errors.InputError`), unreadable or unwritable files
(``OSError``) and bad options end the command with one line ``yieldao <command>: error:
...`` on stderr and exit status 2, without a traceback (``--debug`` shows it). The
output folder (``--out``) is checked for writability before any work, and the whole
configuration is validated key by key (:func:`yieldao.config.validate_config`). Ctrl-C
ends with exit status 130 and SIGTERM with 143, both the same way: ``.part`` files
removed, what was kept said (an interrupted sweep resumes on rerun); what a run killed
outright (SIGKILL) left is removed by the next run into the same folder
(:func:`yieldao._io.sweep_stale_partials`). Any other exception
is a bug: one line ``internal error: ...; rerun with --debug and report it``, status 1.
"""
from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import threading

from . import __version__
from ._io import check_output_dir, staged_output, sweep_stale_partials
from ._pool import DEFAULT_SCHEDULER, resolve_scheduler, start_worker_server
from .config import config_to_toml, load_config
from .defaults import POSITIVE
from .errors import InputError

#: Stage command modules in data-flow order.
STAGE_MODULES = tuple(f"yieldao.pipeline.commands.{name}" for name in (
    "telescopes", "wavefront", "ao", "coronagraph", "contrast", "yields", "stability",
    "demo", "validate"))


CONFIG_HELP = "print the configuration (defaults = the paper's Table 2) as TOML"
CONFIG_DESCRIPTION = (
    "Print the configuration in effect (the defaults of yieldao.defaults, i.e. the paper's "
    "Table 2 and text, with --config FILE.toml and --set GROUP.KEY=VALUE applied) as a "
    "TOML file: one [table] per parameter group, each key preceded by its description, "
    "units and source from yieldao/defaults.py. Save it, edit it and pass it back with "
    "--config to any command; keys left out keep their defaults, unknown keys are an "
    "error.")

_NEGATIVE_VALUE = re.compile(r"^-\d+(\.\d*)?([:,][-\d.:,]*)?$|^-\.\d+$")


def _stage_modules():
    for name in STAGE_MODULES:
        yield importlib.import_module(name)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="yieldao",
        description="AO-corrected coronagraph contrast and exoEarth yield for a segmented "
                    "space telescope (Potier et al. 2022).")
    parser.add_argument("--version", action="version", version=f"yieldao {__version__}")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--config", metavar="FILE.toml",
                        help="TOML configuration (defaults: paper Table 2; see `yieldao config`)")
    common.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="GROUP.KEY=VALUE",
                        help="override one configuration value (lists as 100,1000)")
    common.add_argument("--debug", action="store_true",
                        help="show the full traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("config", parents=[common], help=CONFIG_HELP,
                       description=CONFIG_DESCRIPTION)
    p.set_defaults(_run=lambda args, cfg: (print(config_to_toml(cfg), end=""), 0)[1])
    for mod in _stage_modules():
        # argparse %-formats a subcommand's help when it lists them ("%(prog)s"): a
        # literal "%" in a module's one line of physics ("90 %") must be doubled
        p = sub.add_parser(mod.COMMAND, parents=[common], help=mod.HELP.replace("%", "%%"),
                           description=mod.HELP)
        # let "--mags -4:11:0.5" parse: argparse only treats plain negative numbers as
        # values (private attribute of Python 3.10-3.13; harmless if it disappears)
        p._negative_number_matcher = _NEGATIVE_VALUE
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run, _staged=getattr(mod, "STAGED_OUTPUT", False))
    return parser


#: Commands that run a local process pool unless told ``--scheduler serial`` (or a Dask
#: address): :func:`main` starts the pool's server before it imports the stages.
POOL_COMMANDS = ("demo", "stability")


def runs_local_pool(argv) -> bool:
    """Whether the command line ``argv`` (without the program name) runs one of
    :data:`POOL_COMMANDS` on local processes, read before the parser exists (building it
    imports every stage): the command is the first argument not starting with "-"; its
    ``--scheduler`` (default :data:`~yieldao._pool.DEFAULT_SCHEDULER`) resolves to local
    processes (:func:`~yieldao._pool.resolve_scheduler`)."""
    argv = [str(a) for a in argv]
    words = [a for a in argv if not a.startswith("-")]
    if not words or words[0] not in POOL_COMMANDS:
        return False
    scheduler = DEFAULT_SCHEDULER
    for i, a in enumerate(argv):
        if a == "--scheduler" and i + 1 < len(argv):
            scheduler = argv[i + 1]
        elif a.startswith("--scheduler="):
            scheduler = a.split("=", 1)[1]
    return resolve_scheduler(scheduler) == "processes"


def main(argv=None) -> int:
    """Run ``yieldao argv``; returns the exit status (0 ok, 2 bad input or usage, 130
    interrupted) instead of raising ``SystemExit``.

    For a command that runs a local process pool (:func:`runs_local_pool`), the pool's
    fork server starts first (:func:`yieldao._pool.start_worker_server`): it imports the
    stages for the workers while this process imports them to build the parser.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    terminated = []
    previous = _on_sigterm(terminated)      # from the start: SIGTERM ends like Ctrl-C
    try:
        return _main(argv, terminated)
    except KeyboardInterrupt:                # before the command started
        print("yieldao: " + ("terminated" if terminated else "interrupted"), file=sys.stderr)
        return 143 if terminated else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv: list, terminated: list) -> int:
    if runs_local_pool(argv):
        start_worker_server()
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:      # usage error (status 2), --help or --version (0)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if not getattr(args, "command", None):
        parser.print_help()
        return 0
    prog = f"yieldao {args.command}"
    try:
        # the whole configuration (file, --set, the series-file options) is validated
        # here, group by group (yieldao.config.validate_config), before any work
        cfg = load_config(args.config, list(args.overrides) + series_file_overrides(args))
        if getattr(args, "out", None):
            check_output_dir(args.out)
        for folder in {getattr(args, "out", None), getattr(args, "cache", None)} - {None}:
            gone = sweep_stale_partials(folder)      # what a killed run (SIGKILL) left
            if gone:
                print(f"{prog}: removed {len(gone)} partial file(s) or staging folder(s) "
                      f"left in {folder} by an interrupted run", file=sys.stderr)
        args.final_out = getattr(args, "out", None)
        if getattr(args, "_staged", False) and args.out:
            # the command's outputs appear together or not at all (its caches, under
            # args.final_out, are kept as they are written, for resuming)
            with staged_output(args.out) as stage:
                args.out = str(stage)
                status = int(args._run(args, cfg) or 0)
                if status:
                    raise _Failed(status)
            return status
        return int(args._run(args, cfg) or 0)
    except _Failed as failed:
        return failed.status
    except KeyboardInterrupt:
        if args.debug:
            raise
        what = "terminated" if terminated else "interrupted"
        print(f"{prog}: {what} (finished results are kept; rerun the same command "
              "to resume)", file=sys.stderr)
        return 143 if terminated else 130
    except (InputError, OSError) as exc:
        if args.debug:
            raise
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except Exception as exc:       # a bug, not the user's input: one line, exit 1
        if args.debug:
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {_one_line(exc)}; rerun "
              "with --debug and report it", file=sys.stderr)
        return 1


def series_file_overrides(args) -> list:
    """The ``--set`` form of the series-file options (``--frame-rate``, ``--time-axis``;
    :func:`yieldao.pipeline.commands.args.add_series_file_arguments`), applied with the
    configuration so that they are validated with it, before any work."""
    out = []
    rate = getattr(args, "frame_rate", None)
    if rate is not None and rate not in POSITIVE:
        raise InputError(f"--frame-rate = {rate!r} must be a frame rate > 0 [Hz]")
    if rate is not None:
        out.append(f"series.file_frame_rate_hz={rate!r}")
    if getattr(args, "time_axis", None) is not None:
        out.append(f"series.file_time_axis={args.time_axis!r}")
    if getattr(args, "override_frame_rate", False):
        out.append("series.file_frame_rate_override=True")
    return out


class _Failed(Exception):
    """A staged command returned a non-zero status: its outputs are discarded."""

    def __init__(self, status: int):
        super().__init__(status)
        self.status = status


def _on_sigterm(flag: list):
    """Make SIGTERM end a command like Ctrl-C (a KeyboardInterrupt: ``atomic_path``
    removes its ``.part`` files, finished results stay, the resume hint is printed); the
    previous handler is returned (None off the main thread, where Python cannot set one)."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        flag.append(signum)
        raise KeyboardInterrupt
    return signal.signal(signal.SIGTERM, handler)


def _one_line(exc: BaseException) -> str:
    """The message of an error on one line (OSError: reason and file name)."""
    if isinstance(exc, OSError) and not isinstance(exc, InputError) and exc.strerror:
        names = [n for n in (exc.filename, exc.filename2) if n]
        text = exc.strerror + (": " + ", ".join(map(repr, map(str, names))) if names else "")
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
