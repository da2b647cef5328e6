"""Metadata shared by every FITS product of yieldao: date, version, provenance, configuration.

Each writer calls :func:`stamp_header` on its primary header and appends
:func:`config_hdu` when it is given a configuration:

Primary header
    ``DATE`` (UTC file creation, FITS format ``YYYY-MM-DDThh:mm:ss``), ``ORIGIN =
    'yieldao'``, ``YAOVERS`` (``yieldao.__version__``), and one card per provenance item
    (e.g. ``SRCNAME`` / ``SRCSHA``: the input file and the SHA-256 of its bytes, see
    :func:`file_provenance`). Keys longer than eight characters become ``HIERARCH``
    cards; long strings continue over ``CONTINUE`` cards.
``CONFIG`` binary table (only with a configuration)
    The full configuration as TOML text (:func:`yieldao.config.config_to_toml`), one row
    per line in the column ``TOML``; header ``CFGSHA`` = SHA-256 of the text, so
    :func:`read_fits_config` returns the exact text (and refuses an altered one).
    ``fitsheader``/``fitsdump`` users see it line by line; ``yieldao.config.load_config``
    reads the text back into the same :class:`~yieldao.defaults.Config`.

Units are written as strings that ``astropy.units.Unit(s, format="fits")`` parses
without a warning; quantities in lambda/D (dimensionless angle ratios) carry the unit
in the card comment.
"""
from __future__ import annotations

import datetime
import hashlib
import json
import re
from pathlib import Path

import numpy as np

from . import __version__
from ._io import file_sha256
from .config import config_to_toml
from .defaults import Config
from .errors import InputError, read_bool

__all__ = ["CONFIG_EXTNAME", "config_hdu", "config_text", "file_provenance", "fits_date",
           "header_bool", "header_float", "read_fits_config", "stamp_header"]

#: Name of the extension holding the configuration TOML.
CONFIG_EXTNAME = "CONFIG"

_KEYWORD = re.compile(r"^[A-Z0-9_-]{1,8}$")
_RESERVED = {"SIMPLE", "BITPIX", "EXTEND", "END", "DATE", "ORIGIN", "YAOVERS", "BUNIT",
             "COMMENT", "HISTORY", "CONTINUE", "XTENSION", "PCOUNT", "GCOUNT", "TFIELDS"}


def fits_date(now: datetime.datetime | None = None) -> str:
    """UTC time in the FITS ``DATE`` format (``YYYY-MM-DDThh:mm:ss``, FITS 4.0 sec. 9.1)."""
    now = datetime.datetime.now(datetime.timezone.utc) if now is None else now
    return now.astimezone(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")


def fits_text(text) -> str:
    """A header value for free text (names, labels, paths): FITS header strings are
    printable ASCII (FITS 4.0 sec. 4.2.1), so anything else is escaped in backslash form
    (``'cübe'`` -> ``'c\\xfcbe'``) instead of failing the write."""
    text = str(text).encode("ascii", "backslashreplace").decode("ascii")
    return "".join(c if 32 <= ord(c) < 127 else f"\\x{ord(c):02x}" for c in text)


_ascii = fits_text


def stamp_header(header, provenance: dict | None = None):
    """Write DATE, ORIGIN, YAOVERS and the provenance cards into ``header`` (in place).

    Parameters
    ----------
    header : astropy.io.fits.Header
    provenance : dict, optional
        ``{key: value}``; keys are upper-cased (``HIERARCH`` beyond 8 characters), values
        are str, int, float or bool (None is skipped; anything else is stored as JSON).

    Call it after the product's own cards: a provenance key equal to one of them is an
    :class:`~yieldao.errors.InputError` (never a silent overwrite).

    Returns
    -------
    The same header.
    """
    header["DATE"] = (fits_date(), "UTC date and time the file was written")
    header["ORIGIN"] = ("yieldao", "software that wrote the file")
    header["YAOVERS"] = (str(__version__), "yieldao version that wrote the file")
    for key, value in (provenance or {}).items():
        if value is None:
            continue
        name = _ascii(str(key)).strip().upper()
        if not name or name in _RESERVED:
            raise InputError(f"provenance key {key!r} is empty or a reserved FITS keyword")
        if isinstance(value, (np.generic,)):
            value = value.item()
        if not isinstance(value, (str, bool, int, float)):
            value = json.dumps(value, sort_keys=True, default=str)
        if isinstance(value, str):
            value = _ascii(value)
        card = name if _KEYWORD.match(name) else f"HIERARCH {name}"
        if name in header:
            raise InputError(f"provenance key {name!r} clashes with the product card "
                             f"{name} = {header[name]!r}; rename it")
        header.append(_card(card, value, "provenance"))
    return header


def _card(keyword: str, value, comment: str):
    """A card with its comment when the comment fits (never a truncation warning)."""
    import warnings

    from astropy.io import fits
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        card = fits.Card(keyword, value, comment)
        card.image                                    # formats (and warns) now
    return card if not caught else fits.Card(keyword, value)


def file_provenance(path, prefix: str = "SRC") -> dict:
    """``{prefix+'NAME': path, prefix+'SHA': SHA-256 of the file's bytes}`` of an input file.

    ``prefix`` is at most 4 characters, so both keys are standard 8-character keywords.
    """
    if not re.match(r"^[A-Z0-9_]{1,4}$", prefix):
        raise InputError(f"provenance prefix {prefix!r} must be 1-4 of A-Z, 0-9, _")
    return {f"{prefix}NAME": str(path), f"{prefix}SHA": file_sha256(path)}


def config_text(config) -> str:
    """The TOML text of a configuration (a :class:`~yieldao.defaults.Config` or a TOML
    string), checked to survive a FITS ASCII table exactly."""
    if isinstance(config, Config):
        text = config_to_toml(config)
    elif isinstance(config, str):
        text = config
    else:
        raise InputError(f"config must be a yieldao Config or TOML text, got "
                         f"{type(config).__name__}")
    for i, line in enumerate(text.split("\n"), start=1):
        if any(not 0x20 <= ord(c) <= 0x7E for c in line) or line != line.rstrip(" "):
            raise InputError(f"config TOML line {i} ({line!r}) has a non-ASCII or control "
                             "character or trailing blanks, which a FITS table cannot keep; "
                             "write it with yieldao.config.config_to_toml")
    return text


def config_hdu(config):
    """``CONFIG`` binary table: the configuration TOML, one row per line (column TOML)."""
    from astropy.io import fits
    text = config_text(config)
    lines = text.split("\n")
    width = max(1, max(len(s) for s in lines))
    col = fits.Column(name="TOML", format=f"{width}A",
                      array=np.array([s.encode("ascii") for s in lines], dtype=f"S{width}"))
    hdu = fits.BinTableHDU.from_columns([col], name=CONFIG_EXTNAME)
    hdu.header["TTYPE1"] = ("TOML", "configuration, one line per row")
    hdu.header["CFGSHA"] = hashlib.sha256(text.encode("ascii")).hexdigest()
    hdu.header["CFGFMT"] = ("TOML", "rows joined by newlines; CFGSHA = its SHA-256")
    return hdu


def read_fits_config(path) -> str:
    """The exact configuration TOML recorded in a yieldao FITS product.

    Raises :class:`~yieldao.errors.InputError` when the file is missing or unreadable,
    has no ``CONFIG`` extension (written without a configuration) or its text does not
    match the stored SHA-256.
    """
    from astropy.io import fits
    path = Path(path)
    if not path.is_file():
        raise InputError(f"FITS file {str(path)!r} does not exist")
    try:
        with fits.open(path, memmap=False) as hdul:
            if CONFIG_EXTNAME not in hdul:
                raise InputError(f"{path.name} has no {CONFIG_EXTNAME} extension: it was "
                                 "written without a configuration")
            hdu = hdul[CONFIG_EXTNAME]
            rows = [r.decode("ascii") if isinstance(r, bytes) else str(r)
                    for r in hdu.data["TOML"]]
            sha = hdu.header.get("CFGSHA")
    except InputError:
        raise
    except Exception as exc:  # astropy raises OSError, KeyError, ValueError, ...
        raise InputError(f"cannot read the configuration of {str(path)!r}: "
                         f"{type(exc).__name__}: {exc}") from None
    text = "\n".join(rows)
    if sha is not None and hashlib.sha256(text.encode("ascii")).hexdigest() != sha:
        raise InputError(f"{path.name}: the {CONFIG_EXTNAME} text does not match its "
                         "CFGSHA checksum (edited or corrupt)")
    return text


def header_float(header, card: str, source, low: float, high: float, unit: str = "",
                 default=None, *, low_inclusive: bool = True):
    """The number of a user's FITS header card ``card``, checked to lie in [low, high]
    ((low, high] when not ``low_inclusive``; ``default`` when the card is absent).

    A FITS integer or real is taken as it is, a string only when it reads fully as a
    number (``'8.0'``); a boolean, a non-numeric string or a value outside the range is an
    :class:`~yieldao.errors.InputError` naming ``source`` (the file), the card, its value
    and the range.
    """
    if card not in header:
        return default
    value = header[card]
    number = None
    if isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
            value, (bool, np.bool_)):
        number = float(value)
    elif isinstance(value, str):
        try:
            number = float(value.strip())
        except ValueError:
            number = None
    u = f" {unit}" if unit else ""
    interval = f"{'[' if low_inclusive else '('}{low:g}, {high:g}]{u}"
    if number is None or not np.isfinite(number):
        raise InputError(f"{source}: header {card} = {value!r} is not a number (a FITS "
                         f"real{' in' + u if u else ''}, allowed range {interval})")
    if not ((low <= number) if low_inclusive else (low < number)) or number > high:
        raise InputError(f"{source}: header {card} = {number:g}{u} is outside the allowed "
                         f"range {interval}")
    return number


def header_bool(header, card: str, source, default: bool) -> bool:
    """The truth value of a user's FITS header card ``card`` (``default`` when absent).

    A FITS logical (``T`` / ``F``) is taken as it is; the unambiguous other forms -- the
    strings ``'T'``, ``'F'``, ``'true'``, ``'false'``, ``'yes'``, ``'no'`` (any case) and
    the integers 0 and 1 (:func:`yieldao.errors.read_bool`) -- are read as the logical
    they spell. Anything else (``'maybe'``, ``2``, ``0.5``) is an
    :class:`~yieldao.errors.InputError` naming ``source``, the card and its value: a
    string is never true merely for being non-empty.
    """
    if card not in header:
        return bool(default)
    value = read_bool(header[card])
    if value is None:
        raise InputError(f"{source}: header {card} = {header[card]!r} is not a boolean (a "
                         "FITS logical T or F; also read: 'T', 'F', 'true', 'false', 0, 1)")
    return value
