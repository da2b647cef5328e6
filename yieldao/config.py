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
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .defaults import Config
from .errors import InputError

__all__ = ["load_config", "apply_overrides", "config_to_toml", "config_to_dict"]


def _coerce(group: str, name: str, default, value):
    """Convert a TOML/CLI value to the type of the default, or raise naming the key."""
    key = f"{group}.{name}"
    try:
        if isinstance(default, bool):
            if isinstance(value, str):
                value = value.strip().lower() in ("1", "true", "yes", "on")
            return bool(value)
        if isinstance(default, int):
            if isinstance(value, float) and not value.is_integer():
                raise ValueError
            return int(value)
        if isinstance(default, float):
            return float(value)
        if isinstance(default, tuple):
            return _coerce_list(key, default, value)
        if isinstance(default, str):
            return str(value)
        if default is None and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            return float(value)   # optional numbers (None = taken from a product)
    except InputError:
        raise
    except (TypeError, ValueError):
        raise InputError(f"config key {key} = {value!r} cannot be read as "
                         f"{type(default).__name__}") from None
    return value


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
            num = float(v)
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
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
        for group, values in data.items():
            if not isinstance(values, dict):
                raise InputError(f"config entry {group!r} must be a [table]")
            cfg = _replace_group(cfg, group, values)
    return apply_overrides(cfg, overrides)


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
    return cfg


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


def config_to_toml(cfg: Config) -> str:
    """Serialise a configuration as a TOML document that :func:`load_config` reads back."""
    lines = ["# yieldao configuration (defaults: Potier et al. 2022, Table 2 and text)"]
    for group, values in config_to_dict(cfg).items():
        lines.append(f"\n[{group}]")
        for name, value in values.items():
            if value is None:     # TOML has no null: unset optional keys stay comments
                lines.append(f"# {name} = (unset)")
                continue
            lines.append(f"{name} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"
