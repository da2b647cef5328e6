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

from . import __version__
from .config import config_to_toml, load_config
from .errors import InputError
from ._io import check_output_dir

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


#: argparse types: comma lists of positive integers / numbers.
int_list = _list_type(int, "a positive integer", "positive integers", "16,64", 1)
float_list = _list_type(float, "a number", "numbers", "100,1000")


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
    p = sub.add_parser("config", parents=[common],
                       help="print the configuration (defaults = the paper's Table 2) as TOML")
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


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
