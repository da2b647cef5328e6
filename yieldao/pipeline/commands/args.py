"""Argument types and option groups shared by the ``yieldao`` subcommands.

Every subcommand parses its options with these (one list syntax, one ``--rates``, one
``--wfs``, one ``--no-progress``), so that the same option means the same thing in every
command; :class:`Steps` is the command layer's progress bar (library functions stay
silent).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ...defaults import FRACTION, POSITIVE, TELESCOPE_PRESETS, TIME_AXES, parse_magnitudes
from ...errors import InputError
from ..sweep import check_scheduler
from ..telescopes import is_pupil_file


def positive_int(text) -> int:
    """argparse type: an integer >= 1 (e.g. ``--workers``)."""
    try:
        value = int(str(text).strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}")
    return value


def positive_seconds(text) -> float:
    """argparse type: a finite number of seconds > 0 (e.g. ``--scheduler-timeout``)."""
    try:
        value = float(str(text).strip())
    except ValueError:
        value = float("nan")
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds > 0, got "
                                         f"{text!r}")
    return value


def scheduler_name(text) -> str:
    """argparse type: 'serial', 'auto', 'processes' or a well-formed Dask address
    (:func:`yieldao.pipeline.sweep.check_scheduler`; reachability is checked later)."""
    try:
        return check_scheduler(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


scheduler_name.__name__ = "scheduler"


def _list_type(cast, one: str, many: str, example: str, low=None, rule=None):
    """A comma-list argparse type; each value ``>= low`` and in ``rule`` (a
    :class:`yieldao.defaults.Range`) when given, else an error naming the allowed range."""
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
            if rule is not None and x not in rule:
                raise argparse.ArgumentTypeError(f"{v!r} in {text!r} must be {rule}")
            out.append(x)
        return out
    parse.__name__ = f"list of {many}"
    return parse


#: argparse types: comma lists of positive integers / numbers (``.example``: a valid
#: comma list, used by the CLI consistency test).
int_list = _list_type(int, "a positive integer", "positive integers", "16,64", 1)
float_list = _list_type(float, "a number", "numbers", "100,1000", rule=POSITIVE)
#: noise-floor fractions, each in (0, 1] (``--floor``; config yields.noise_floor_fractions)
fraction_list = _list_type(float, "a number", "fractions in (0, 1]", "0.5,0.1", rule=FRACTION)
int_list.example, float_list.example, fraction_list.example = "16,64", "100,1000", "0.5,0.1"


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
        mags = tuple(float(m) for m in parse_magnitudes(str(text).strip()))
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    if not all(np.isfinite(mags)):
        raise argparse.ArgumentTypeError(f"magnitudes {text!r} must be finite")
    if any(b <= a for a, b in zip(mags, mags[1:])):
        raise argparse.ArgumentTypeError(
            f"magnitudes {text!r} must be strictly increasing (brightest first), e.g. "
            f"{','.join(f'{m:g}' for m in sorted(set(mags)))}")
    return mags


magnitude_list.__name__ = "magnitudes"
magnitude_list.example = "-4,0,5"

#: The argparse types of list options (the one list syntax: commas).
LIST_TYPES = (int_list, float_list, fraction_list, str_list, magnitude_list)


def is_list_type(kind) -> bool:
    """Whether an argparse ``type`` is one of the comma-list parsers of this module."""
    return kind in LIST_TYPES or getattr(kind, "__name__", "").startswith("list of ")


def add_scheduler_arguments(p, default, timeout: bool = True) -> None:
    """``--scheduler`` (where a sweep runs: ``default`` None = serial, or "auto" = local
    processes on a multi-core machine; "serial", "processes" or a Dask address),
    ``--workers`` and, with ``timeout``, ``--scheduler-timeout``: the same options in
    every command that runs a sweep (:func:`yieldao.pipeline.sweep.run_sweep`)."""
    what = "serial" if default is None else "local processes on a multi-core machine"
    p.add_argument("--scheduler", default=default, type=scheduler_name,
                   help=f"'auto', 'serial', 'processes' (a local pool) or a Dask scheduler "
                        f"address tcp://host:port (default: {what})")
    if timeout:
        p.add_argument("--scheduler-timeout", type=positive_seconds, default=10.0, metavar="S",
                       help="seconds to wait for a Dask scheduler before giving up "
                            "(default 10)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="local processes with --scheduler processes (default: all cores)")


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


def telescope_name(text: str) -> str:
    """A ``--telescope`` value: a preset name or the path of a pupil FITS file."""
    if text in TELESCOPE_PRESETS:
        return text
    if is_pupil_file(text):
        if not Path(text).is_file():
            raise argparse.ArgumentTypeError(f"pupil file {text!r} does not exist")
        return text
    raise argparse.ArgumentTypeError(f"{text!r} is not a preset ({', '.join(TELESCOPE_PRESETS)}) "
                                     "or a pupil FITS file (.fits)")


def add_telescope_argument(p, help: str | None = None) -> None:
    """``--telescope NAME|FILE``: a preset of :data:`yieldao.defaults.TELESCOPE_PRESETS`
    or a user's pupil FITS file (:func:`yieldao.wavefront.pupil.read_pupil_fits`)
    (default: the configuration's telescope group, LUVOIR-A; ``yieldao telescopes`` lists
    them)."""
    p.add_argument("--telescope", type=telescope_name, default=None, metavar="NAME|FILE",
                   help=help or "telescope preset (" + ", ".join(TELESCOPE_PRESETS) + ") or a "
                        "pupil FITS file (transmission + SEGMENTS extension + DIAMETER "
                        "header, the array's width in m; padding allowed); default: the "
                        "configuration's, LUVOIR-A; see yieldao telescopes")


def add_series_file_arguments(p) -> None:
    """``--frame-rate`` and ``--time-axis`` of a series given as a file, the same in every
    command that reads one (config ``series.file_frame_rate_hz``, ``series.file_time_axis``;
    ``--rate(s)`` is always the AO loop rate)."""
    p.add_argument("--frame-rate", type=float, default=None, metavar="HZ",
                   help="frame rate [Hz] of a series file that does not carry it (one that "
                        "differs from the file's own is an error, see --override-frame-rate)")
    p.add_argument("--override-frame-rate", action="store_true",
                   help="--frame-rate replaces the rate the series file states (config "
                        "series.file_frame_rate_override)")
    p.add_argument("--time-axis", choices=TIME_AXES, default=None,
                   help="position of a series file's time axis (default auto)")


def final_out(args) -> Path:
    """The output folder as the user gave it (``--out``; a staged command writes into a
    staging folder inside it, :func:`yieldao._io.staged_output`): what messages name."""
    return Path(getattr(args, "final_out", None) or args.out)


def check_mode_count(n_modes, available: int, what: str, option: str = "--n-modes") -> None:
    """An explicit mode count above what the input holds is an error naming the allowed
    range (it was silently capped); None (the default count) passes."""
    if n_modes is not None and n_modes > available:
        raise InputError(f"{option} {n_modes} must be in 1-{available} ({what})")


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
