"""The ``yieldao`` command: a thin layer over the Python API, one subcommand per stage.

Each stage module ``yieldao.<stage>.cli`` provides ``COMMAND`` (the subcommand name),
``HELP`` (one line of physics), ``add_arguments(parser)`` and ``run(args, config) -> int``.
Common options: ``--config FILE.toml``, repeated ``--set group.key=value`` and ``--debug``.

Errors: bad input (:class:`~yieldao.errors.InputError`), unreadable or unwritable files
(``OSError``) and bad options end the command with one line ``yieldao <command>: error:
...`` on stderr and exit status 2, without a traceback (``--debug`` shows it). The
output folder (``--out``) is checked for writability before any work. Ctrl-C ends with
exit status 130 and says what was kept (an interrupted sweep resumes on rerun).
"""
from __future__ import annotations

import argparse
import importlib
import re
import sys

from tqdm.auto import tqdm

from . import __version__
from ._io import check_output_dir
from ._pool import DEFAULT_SCHEDULER, resolve_scheduler, start_worker_server
from .config import config_to_toml, load_config
from .defaults import parse_magnitudes
from .errors import InputError

#: Stage command modules in data-flow order.
STAGE_MODULES = (
    "yieldao.wavefront.cli",
    "yieldao.ao.cli",
    "yieldao.coronagraph.cli",
    "yieldao.pipeline.contrast_cli",
    "yieldao.yields.cli",
    "yieldao.pipeline.cli",
    "yieldao.pipeline.validate_cli",
)


def positive_int(text) -> int:
    """argparse type: an integer >= 1 (e.g. ``--workers``)."""
    try:
        value = int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def _list_type(cast, one: str, many: str, example: str, low=None):
    def parse(text):
        items = [v.strip() for v in str(text).split(",") if v.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"must be a comma list of {many}, got {text!r}")
        out = []
        for v in items:
            try:
                x = cast(v)
            except ValueError:
                raise argparse.ArgumentTypeError(
                    f"{v!r} in {text!r} is not {one}; give a comma list of {many}, "
                    f"e.g. {example}") from None
            if low is not None and x < low:
                raise argparse.ArgumentTypeError(f"{v!r} in {text!r} must be >= {low}")
            out.append(x)
        return out
    parse.__name__ = f"list of {many}"
    return parse


#: argparse types: comma lists of positive integers / numbers (``.example``: a valid
#: comma list, used by the CLI consistency test).
int_list = _list_type(int, "a positive integer", "positive integers", "16,64", 1)
float_list = _list_type(float, "a number", "numbers", "100,1000")
int_list.example, float_list.example = "16,64", "100,1000"


def choice_list(choices, example: str | None = None):
    """argparse type: a comma list of names, each one of ``choices`` (e.g. ``--controller
    integrator,predictive``); an unknown name is an error naming it and the choices."""
    choices = tuple(choices)

    def parse(text):
        items = [v.strip() for v in str(text).split(",") if v.strip()]
        if not items:
            raise argparse.ArgumentTypeError(f"must be a comma list of {', '.join(choices)}, "
                                             f"got {text!r}")
        for v in items:
            if v not in choices:
                raise argparse.ArgumentTypeError(
                    f"{v!r} in {text!r} is not one of {', '.join(choices)}")
        return items
    parse.__name__ = f"list of {'/'.join(choices)}"
    parse.example = example or ",".join(choices[:2])
    return parse


def str_list(text) -> list:
    """argparse type: a non-empty comma list of names or file paths (``A,B,cube.fits``)."""
    items = [v.strip() for v in str(text).split(",") if v.strip()]
    if not items:
        raise argparse.ArgumentTypeError(f"must be a non-empty comma list, got {text!r}")
    return items


str_list.example = "A,B"


def magnitude_list(text) -> tuple:
    """argparse type: guide-star V magnitudes as a comma list (``-4,0,5``) or an inclusive
    range ``start:stop:step`` (:func:`yieldao.defaults.parse_magnitudes`)."""
    try:
        return tuple(float(m) for m in parse_magnitudes(str(text).strip()))
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


magnitude_list.__name__ = "magnitudes"
magnitude_list.example = "-4,0,5"

#: The argparse types of list options (the one list syntax: commas).
LIST_TYPES = (int_list, float_list, str_list, magnitude_list)


def is_list_type(kind) -> bool:
    """Whether an argparse ``type`` is one of the comma-list parsers of this module."""
    return kind in LIST_TYPES or getattr(kind, "__name__", "").startswith("list of ")


def add_progress_argument(p) -> None:
    """``--no-progress``, as in ``yieldao demo``: no tqdm bars on stderr."""
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bars (they go to stderr)")


def add_loop_arguments(p, rates_dest: str = "rates") -> None:
    """``--rate/--rates`` and ``--npix`` (comma lists, best per magnitude), the same in
    every command that optimises a loop; ``rates_dest`` names the parsed attribute."""
    p.add_argument("--rates", "--rate", dest=rates_dest, default=None, type=float_list,
                   metavar="HZ[,HZ...]",
                   help="comma list of loop rates [Hz], e.g. 100,1000; several: best per "
                        "magnitude (default config loop.rates_hz = 100,1000)")
    p.add_argument("--npix", default=None, type=int_list, metavar="N[,N...]",
                   help="comma list of WFS pixels across the pupil, e.g. 32,64; several: "
                        "best per magnitude (default config wfs.pixels_across_pupil = 64)")


def add_wfs_argument(p, kinds) -> None:
    """``--wfs``: the same choices (``kinds``: :data:`yieldao.pipeline.sensors.WFS_KINDS`),
    default and help in every command that builds a sensor (default None = the
    configuration's ``wfs.noise_model``)."""
    p.add_argument("--wfs", choices=tuple(kinds), default=None,
                   help="WFS noise model: zernike (linear Zernike WFS of the modes behind "
                        "the apodizer, the paper's Fig. 17) or ideal (beta / sqrt(N_ph) per "
                        "mode); default: config wfs.noise_model (zernike)")


class Steps:
    """A tqdm bar (``tqdm.auto``, on stderr) of the named steps of a command.

    ``step(text)`` closes the previous step and shows ``text`` as the current one;
    leaving the ``with`` block completes the bar. Library functions stay silent: the
    bar lives in the command layer.
    """

    def __init__(self, total: int, desc: str, enabled: bool = True, unit: str = "step"):
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr,
                        disable=not enabled, dynamic_ncols=True)
        self._open = False

    def step(self, text: str) -> None:
        if self._open:
            self.bar.update(1)
        self.bar.set_postfix_str(text, refresh=True)
        self._open = True

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            if self._open:
                self.bar.update(1)
            self.bar.set_postfix_str("done", refresh=False)
        self.bar.close()
        return False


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
        p = sub.add_parser(mod.COMMAND, parents=[common], help=mod.HELP,
                           description=mod.HELP)
        # let "--mags -4:11:0.5" parse: argparse only treats plain negative numbers as
        # values (private attribute of Python 3.10-3.13; harmless if it disappears)
        p._negative_number_matcher = _NEGATIVE_VALUE
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


#: Commands that run a local process pool unless told ``--scheduler serial`` (or a Dask
#: address): :func:`main` starts the pool's server before it imports the stages.
POOL_COMMANDS = ("demo",)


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
        cfg = load_config(args.config, args.overrides)
        if getattr(args, "out", None):
            check_output_dir(args.out)
        return int(args._run(args, cfg) or 0)
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"{prog}: interrupted (finished results are kept; rerun the same command "
              "to resume)", file=sys.stderr)
        return 130
    except (InputError, OSError) as exc:
        if args.debug:
            raise
        print(f"{prog}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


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
