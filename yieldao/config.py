"""TOML configuration: the defaults of :mod:`yieldao.defaults`, overridable from a file and
from the command line (``--set loop.rates_hz=[100,1000]``).

A configuration file has one table per parameter group (``[telescope]``, ``[wfs]``,
``[loop]``, ``[coronagraph]``, ``[series]``, ``[yields]``); keys absent from the file keep
their documented default, and unknown keys are an error (a typo must not be ignored).
``yieldao config`` prints the full default file.
"""
from __future__ import annotations

import ast
import dataclasses
import functools
import inspect
import io
import sys
import tokenize
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from . import defaults as _defaults_module
from .defaults import CONFIG_ORDER, CONFIG_RULES, Config, Range
from .errors import InputError, read_bool

__all__ = ["load_config", "apply_overrides", "config_to_toml", "config_to_dict",
           "validate_config", "validate_group"]


def validate_group(group: str, params) -> None:
    """Check every key of one configuration group against :data:`yieldao.defaults.CONFIG_RULES`
    and :data:`~yieldao.defaults.CONFIG_ORDER`; raise :class:`InputError` naming the key
    as a user writes it (``group.key``), its value and the allowed values."""
    rules = CONFIG_RULES.get(group, {})
    for f in dataclasses.fields(params):
        key, value = f"{group}.{f.name}", getattr(params, f.name)
        rule = rules.get(f.name, Range() if isinstance(value, (int, float, tuple)) else None)
        if value is None:
            if "None" not in str(f.type):
                raise InputError(f"config key {key} must be set (got None)")
            continue
        if isinstance(rule, tuple):
            if value not in rule:
                raise InputError(f"config key {key} = {value!r} is not one of {list(rule)}")
        elif isinstance(rule, Range) and not isinstance(value, (bool, str)):
            for v in (value if isinstance(value, tuple) else (value,)):
                if v not in rule:
                    what = f"element {v!r} of {key} = {list(value)}" if isinstance(value, tuple) \
                        else f"config key {key} = {v!r}"
                    raise InputError(f"{what} must be {rule}")
    for small, large, strict in CONFIG_ORDER.get(group, ()):
        a, b = getattr(params, small), getattr(params, large)
        if a is not None and b is not None and (a >= b if strict else a > b):
            raise InputError(f"config key {group}.{small} = {a!r} must be "
                             f"{'<' if strict else '<='} {group}.{large} = {b!r}")


def validate_config(cfg: Config) -> Config:
    """:func:`validate_group` for every group of ``cfg``; returns ``cfg``. Run by
    :func:`load_config` and :func:`apply_overrides`, so every command checks its whole
    configuration before any work."""
    for f in dataclasses.fields(cfg):
        validate_group(f.name, getattr(cfg, f.name))
    return cfg


def _coerce(group: str, name: str, default, value):
    """Convert a TOML/CLI value to the type of the default, or raise naming the key."""
    key = f"{group}.{name}"
    try:
        if isinstance(default, bool):
            return _coerce_bool(key, value)
        if isinstance(default, int):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            out = int(value)
            float(out)            # OverflowError past ~1.8e308: no range can hold it
            return out
        if isinstance(default, float):
            return float(value)
        if isinstance(default, tuple):
            return _coerce_list(key, default, value)
        if isinstance(default, str):
            return str(value)
        if default is None:       # optional numbers (None = taken from a product)
            if isinstance(value, bool) or not isinstance(value, (int, float, str)):
                raise ValueError
            return float(value)
    except InputError:
        raise
    except OverflowError:
        raise InputError(f"config key {key} = {_short(value)} is too large to be a number "
                         "(at most ~1.8e308)") from None
    except (TypeError, ValueError):
        raise InputError(f"config key {key} = {_short(value)} cannot be read as "
                         f"{type(default).__name__}") from None
    return value


def _coerce_bool(key: str, value) -> bool:
    """A TOML boolean or a spelling of one (:func:`yieldao.errors.read_bool`); anything
    else ("maybe", 2) is an error naming the key (it used to read as False)."""
    out = read_bool(value)
    if out is None:
        raise InputError(f"config key {key} = {_short(value)} is not a boolean: give true or "
                         "false")
    return out


def _short(value, limit: int = 40) -> str:
    """``repr(value)``, cut to ``limit`` characters (a 400-digit number on one line)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit - 12]}...({len(text)} chars)"


def _coerce_list(key: str, default: tuple, value) -> tuple:
    """A list value: a TOML array, one number, or a comma-separated string ("100,1000").

    Elements take the type of the default's elements (int or float); anything that is
    not a number of that kind is an error naming the key (a string must never be split
    into characters).
    """
    if isinstance(value, str):
        value = [v.strip() for v in value.strip().strip("[]()").split(",") if v.strip()]
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value:
        raise InputError(f"config key {key} = {value!r} must be a non-empty list, "
                         f"e.g. {','.join(map(str, default))}")
    kind = type(default[0]) if default else float
    out = []
    for v in value:
        try:
            if isinstance(v, bool):
                raise ValueError
            num = float(v)            # OverflowError for a huge int: caught by _coerce
            if kind is int:
                if not num.is_integer():
                    raise ValueError
                num = int(num)
        except (TypeError, ValueError):
            raise InputError(f"config key {key}: element {v!r} of {value!r} is not "
                             f"{'an integer' if kind is int else 'a number'}; give a list "
                             f"such as {','.join(map(str, default))}") from None
        out.append(num)
    return tuple(out)


def _replace_group(cfg: Config, group: str, values: dict) -> Config:
    if group not in {f.name for f in dataclasses.fields(cfg)}:
        raise InputError(f"unknown config section [{group}]; allowed: "
                         f"{[f.name for f in dataclasses.fields(cfg)]}")
    params = getattr(cfg, group)
    known = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    changes = {}
    for name, value in values.items():
        if name not in known:
            raise InputError(f"unknown config key {group}.{name}; allowed: {sorted(known)}")
        changes[name] = _coerce(group, name, known[name], value)
    return dataclasses.replace(cfg, **{group: dataclasses.replace(params, **changes)})


def load_config(path: str | Path | None = None, overrides=()) -> Config:
    """Read a TOML file (or the defaults when ``path`` is None) and apply overrides.

    Parameters
    ----------
    path : str or Path, optional
        TOML file with ``[group]`` tables.
    overrides : iterable of str
        ``"group.key=value"`` strings, value in Python/TOML literal syntax.
    """
    cfg = Config()
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise InputError(f"config file {str(path)!r} does not exist")
        try:
            data = tomllib.loads(path.read_bytes().decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise InputError(f"config file {str(path)!r} is not UTF-8 text (TOML files are "
                             f"UTF-8): byte {exc.object[exc.start]:#04x} at offset "
                             f"{exc.start}") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
        for group, values in data.items():
            if not isinstance(values, dict):
                raise InputError(f"config entry {group!r} must be a [table]")
            cfg = _replace_group(cfg, group, values)
    return apply_overrides(cfg, overrides)     # validated there, with the overrides


def apply_overrides(cfg: Config, overrides=()) -> Config:
    """Apply ``"group.key=value"`` overrides to a configuration."""
    for item in overrides or ():
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise InputError(f"override {item!r} must look like group.key=value")
        lhs, rhs = item.split("=", 1)
        group, name = lhs.strip().split(".", 1)
        try:
            value = ast.literal_eval(rhs.strip())
        except (ValueError, SyntaxError):
            value = rhs.strip()
        cfg = _replace_group(cfg, group, {name: value})
    return validate_config(cfg)


def config_to_dict(cfg: Config) -> dict:
    """Nested plain-dict view of a configuration (for headers and cache keys)."""
    return dataclasses.asdict(cfg)


def _toml_string(v: str) -> str:
    """TOML basic string, ASCII only: quotes, backslashes, control and non-ASCII
    characters escaped (so a path such as C:\\new or a non-ASCII name reads back)."""
    out = []
    for ch in v:
        o = ord(ch)
        if ch in ('"', "\\"):
            out.append("\\" + ch)
        elif 0x20 <= o < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\u{o:04X}" if o <= 0xFFFF else f"\\U{o:08X}")
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (tuple, list)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


#: Units read from the end of a field name (longest match first; the package's naming
#: convention: SI unless the suffix says otherwise).
_UNIT_SUFFIXES = (
    ("_ph_m2_s_nm", "ph m^-2 s^-1 nm^-1"), ("_mag_arcsec2_per_zodi", "mag arcsec^-2 per zodi"),
    ("_mag_arcsec2", "mag arcsec^-2"), ("_e_pix_frame", "e- per pixel per frame"),
    ("_e_pix_s", "e- per pixel per s"), ("_e_pix", "e- per pixel"),
    ("_px_per_lod", "pixels per lambda/D"), ("_pixels_per_lod2", "pixels per (lambda/D)^2"),
    ("_lod2", "(lambda/D)^2"), ("_lod", "lambda/D"), ("_rearth", "Earth radii"),
    ("_arcsec", "arcsec"), ("_mas", "mas"), ("_deg", "deg"), ("_rad", "rad"),
    ("_hz", "Hz"), ("_m2", "m^2"), ("_au", "AU"), ("_pc", "pc"), ("_yr", "yr"),
    ("_mag", "mag"), ("_zodis", "zodi"), ("_frames", "frames"), ("_k", "K"),
    ("_e", "e-"), ("_s", "s"), ("_m", "m"),
)


def _unit(name: str) -> str | None:
    if name.startswith("magnitude_"):
        return "V mag"
    for suffix, unit in _UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return None


def _clean(text: str) -> list:
    """Comment text as TOML comment lines: ASCII, no control characters, no trailing
    blanks (the text also goes into FITS ``CONFIG`` tables, see yieldao._fitsmeta)."""
    out = []
    for line in text.splitlines():
        line = "".join(c if 0x20 <= ord(c) < 0x7F else "?" for c in line.replace("\t", " "))
        out.append(line.rstrip())
    while out and not out[-1]:
        out.pop()
    while out and not out[0]:
        out.pop(0)
    return out


@functools.lru_cache(maxsize=1)
def _source_comments() -> tuple:
    """Descriptions of the parameter groups and fields, read from the source of
    :mod:`yieldao.defaults` (the one copy of them): ``({class: docstring}, {(class,
    field): text})``. A field's text is its ``#:`` comment block (the lines right above
    it), its trailing ``# ...`` comment and an attribute docstring below it, if any."""
    try:
        src = inspect.getsource(_defaults_module)
    except (OSError, TypeError):       # no source shipped (frozen install): no comments
        return {}, {}
    lines = src.splitlines()
    trailing = {}
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            row, col = tok.start
            if lines[row - 1][:col].strip():               # code before it: trailing
                trailing[row] = tok.string.lstrip("#").strip()
    classes, fields = {}, {}
    for node in ast.parse(src).body:
        if not isinstance(node, ast.ClassDef):
            continue
        classes[node.name] = ast.get_docstring(node) or ""
        body = node.body
        for i, stmt in enumerate(body):
            if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
                continue
            block, row = [], stmt.lineno - 1                 # 1-based row above
            while row >= 1 and lines[row - 1].strip().startswith("#:"):
                block.insert(0, lines[row - 1].strip()[2:].strip())
                row -= 1
            text = list(block)
            if stmt.end_lineno in trailing:
                text.append(trailing[stmt.end_lineno])
            nxt = body[i + 1] if i + 1 < len(body) else None
            if isinstance(nxt, ast.Expr) and isinstance(getattr(nxt, "value", None),
                                                        ast.Constant) \
                    and isinstance(nxt.value.value, str):
                text.append(inspect.cleandoc(nxt.value.value))
            fields[(node.name, stmt.target.id)] = "\n".join(text)
    return classes, fields


def config_to_toml(cfg: Config) -> str:
    """Serialise a configuration as a TOML document that :func:`load_config` reads back.

    Each ``[group]`` starts with the description of its parameter class and each key is
    preceded by a comment: the field's description in :mod:`yieldao.defaults` (its
    ``#:`` comment, read from the source, with the source references such as ``[P22]
    Table 2``), its unit (from the name's suffix, e.g. ``_m`` = metres, ``_hz`` = Hz) and,
    when the value is not the default, the default.
    """
    classes, fields = _source_comments()
    default = config_to_dict(Config())
    lines = ["# yieldao configuration (defaults: Potier et al. 2022, Table 2 and text)",
             "# Sources: [P22] Potier et al. 2022; [L19] LUVOIR final report 2019; [S14],",
             "# [S15], [S19] Stark et al. 2014, 2015, 2019 (see yieldao/defaults.py).",
             "# Units: SI unless the key's suffix or comment says otherwise."]
    for f in dataclasses.fields(cfg):
        group, params = f.name, getattr(cfg, f.name)
        cls = type(params).__name__
        lines.append("")
        lines += [f"# {t}".rstrip() for t in _clean(classes.get(cls, ""))]
        lines.append(f"[{group}]")
        for name, value in dataclasses.asdict(params).items():
            text = _clean(fields.get((cls, name), ""))
            unit = _unit(name)
            extra = []
            if unit:
                extra.append(f"unit: {unit}")
            ref = default.get(group, {}).get(name, value)
            if ref != value and not (isinstance(ref, float) and isinstance(value, float)
                                     and ref != ref and value != value):
                extra.append("default value: " + ("unset" if ref is None else _toml_value(ref)))
            if extra:
                note = "(" + "; ".join(extra) + ")"
                if text and len(text[-1]) + len(note) < 88:
                    text[-1] += " " + note
                else:
                    text.append(note)
            lines += [f"# {t}".rstrip() for t in text]
            if value is None:     # TOML has no null: unset optional keys stay comments
                lines.append(f"# {name} = (unset)")
                continue
            lines.append(f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"
