"""The command line is one consistent interface (issue 15, "progress, help, list syntax,
config"): every option of every subcommand has help text, every list option takes a comma
list (no space-separated ``nargs``), ``--wfs`` means the same in every command, the slow
commands show a progress bar on stderr that ``--no-progress`` turns off, and ``yieldao
config`` prints a commented TOML (description, unit and source of each key, read from
``yieldao/defaults.py``) that reads back to the same configuration.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from yieldao import defaults
from yieldao.cli import build_parser, main
from yieldao.pipeline.commands.args import is_list_type
from yieldao.config import config_to_toml, load_config
from yieldao.defaults import Config

#: options whose value is a list by nature (their name or their help says so)
LIST_WORDS = re.compile(r"\bcomma list\b|\blist of\b|\bcomma-separated\b", re.I)


def subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


def options(p):
    return [a for a in p._actions
            if a.option_strings and not isinstance(a, (argparse._HelpAction,
                                                       argparse._VersionAction))]


ALL = [(name, a) for name, p in subparsers().items() for a in options(p)]


def _parser_tree(parser, path=()):
    """(command path, parser) of ``parser`` and of every sub-parser below it."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parser_tree(sub, path + (name,))


def test_every_help_of_the_parser_tree_renders(capsys):
    """Issue 36: a literal "%" in a help string ("90 % / 50 %") made argparse's
    %-formatting raise, so bare ``yieldao`` and ``yieldao --help`` ended in a traceback.
    Every parser's help and usage are rendered, and each is run as a user would."""
    tree = list(_parser_tree(build_parser()))
    assert len(tree) > 10
    for path, parser in tree:
        assert parser.format_help().strip() and parser.format_usage().strip(), path
        assert main([*path, "--help"]) == 0, path
        out, err = capsys.readouterr()
        assert "usage: yieldao" in out and "Traceback" not in out + err, path
    assert main([]) == 0                                   # bare yieldao: the help
    out, err = capsys.readouterr()
    assert "COMMAND" in out and "stability" in out and not err


def test_every_stage_is_a_subcommand_with_a_description():
    subs = subparsers()
    assert {"config", "modes", "ao", "coronagraph", "contrast", "yield", "demo",
            "validate"} <= set(subs)
    for name, p in subs.items():
        assert p.description and len(p.description) > 40, name


@pytest.mark.parametrize("command, action", ALL,
                         ids=[f"{c}{a.option_strings[0]}" for c, a in ALL])
def test_every_option_has_help_and_lists_take_commas(command, action):
    assert action.help and action.help.strip() and action.help != argparse.SUPPRESS, \
        f"yieldao {command} {action.option_strings[0]} has no help"
    # one list syntax: commas, never space-separated values
    assert action.nargs not in ("+", "*", argparse.REMAINDER), \
        f"yieldao {command} {action.option_strings[0]} takes space-separated values"
    listy = bool(LIST_WORDS.search(action.help))
    if listy and action.dest != "overrides":
        assert is_list_type(action.type), \
            f"yieldao {command} {action.option_strings[0]} says it takes a list but " \
            f"parses its value as {action.type}"
    if is_list_type(action.type):
        value = action.type(action.type.example)
        assert isinstance(value, (list, tuple)) and len(value) >= 2
        with pytest.raises(argparse.ArgumentTypeError):
            action.type(",")                 # an empty list is an error, not a default


def test_ao_and_contrast_take_comma_lists_through_the_parser():
    parser = build_parser()
    a = parser.parse_args(["ao", "--rate", "100,1000", "--npix", "32,64",
                           "--mags", "-4:11:0.5"])
    assert a.rate == [100.0, 1000.0] and a.npix == [32, 64]
    assert a.mags[0] == -4.0 and a.mags[-1] == 11.0 and len(a.mags) == 31
    c = parser.parse_args(["contrast", "--rates", "100,1000", "--npix", "8,16",
                           "--series", "A,B", "--controller", "open,predictive"])
    assert c.rates == [100.0, 1000.0] and c.npix == [8, 16]
    assert c.series == ["A", "B"] and c.controller == ["open", "predictive"]
    # --rate / --rates are the same option in both commands
    assert parser.parse_args(["ao", "--rates", "10,20"]).rate == [10.0, 20.0]
    assert parser.parse_args(["contrast", "--rate", "10,20"]).rates == [10.0, 20.0]
    y = parser.parse_args(["yield", "--contrast", "x.fits", "--out", "o", "--floor",
                           "0.5,0.1", "--scenario", "stable,ngs"])
    assert y.floor == [0.5, 0.1] and y.scenario == ["stable", "ngs"]
    v = parser.parse_args(["validate"])
    assert v.mags == (-4.0, 0.0, 5.0) and v.controller == ["integrator", "predictive", "lqg"]


@pytest.mark.parametrize("argv, needle", [
    (["ao", "--rate", "100", "1000"], "unrecognized arguments: 1000"),
    (["ao", "--npix", "32,x"], "--npix"),
    (["contrast", "--controller", "integrator,pid"], "'pid'"),
    (["yield", "--contrast", "x", "--out", "o", "--scenario", "stable,best"], "'best'"),
    (["validate", "--controller", "bound"], "'bound'"),
    (["ao", "--n-modes", "0"], "--n-modes"),
])
def test_bad_list_values_are_usage_errors(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_wfs_option_is_the_same_everywhere():
    subs = subparsers()
    seen = []
    for command in ("ao", "contrast", "validate"):
        act = next(a for a in options(subs[command]) if a.dest == "wfs")
        assert act.default is None, command           # None = config wfs.noise_model
        seen.append((tuple(act.choices), act.help))
    assert len(set(seen)) == 1
    assert "wfs.noise_model" in seen[0][1]


def test_validate_wfs_reaches_the_configuration(monkeypatch, tmp_path):
    import yieldao.pipeline.commands.validate as vcli
    got = {}

    def fake(series, ctrls, mags, out, config, s, store=None):
        got.update(kind=config.wfs.noise_model, n_pix=s.n_pix, mags=list(mags))
        raise KeyboardInterrupt               # stop before any work

    monkeypatch.setattr(vcli, "run_validation", fake)
    assert main(["validate", "--wfs", "ideal", "--out", str(tmp_path)]) == 130
    assert got == {"kind": "ideal", "n_pix": Config().wfs.pixels_across_pupil,
                   "mags": [-4.0, 0.0, 5.0]}
    assert main(["validate", "--out", str(tmp_path)]) == 130
    assert got["kind"] == Config().wfs.noise_model


def test_slow_commands_have_no_progress_like_demo():
    subs = subparsers()
    for command in ("modes", "ao", "coronagraph", "contrast", "demo"):
        act = [a for a in options(subs[command]) if a.option_strings == ["--no-progress"]]
        assert act and act[0].default is False, command


def _psd_file(tmp_path):
    from yieldao.wavefront import write_psd_csv
    from yieldao.wavefront.products import ModalPSD
    f = np.linspace(0.0, 200.0, 801)
    rows = np.array([1e-24 / (1.0 + (f / 0.5) ** 2), 1e-25 / (1.0 + (f / 2.0) ** 2)])
    write_psd_csv(ModalPSD(f, rows, 400.0, name="two"), tmp_path / "psd.csv")
    return tmp_path / "psd.csv"


def _no_figures(monkeypatch, module, names):
    """The progress tests check the bar, not the figures (drawn elsewhere; slow)."""
    for name in names:
        monkeypatch.setattr(module, name, lambda *a, **k: None)


def test_ao_progress_bar_on_stderr_and_no_progress(tmp_path, capsys, monkeypatch):
    import yieldao.pipeline.commands.ao as aocli
    _no_figures(monkeypatch, aocli, ["plot_transfer_functions", "plot_residuals_vs_magnitude",
                                     "plot_psd_before_after", "plot_zonal_sensitivity"])
    psd = _psd_file(tmp_path)
    argv = ["ao", "--psd", psd, "--wfs", "ideal", "--rate", "100,1000", "--npix", "16,32",
            "--mags", "0,8", "--no-reference", "--controller", "integrator"]
    assert main([str(a) for a in argv + ["--out", tmp_path / "a"]]) == 0
    out, err = capsys.readouterr()
    # one tick per (n_pix, rate) optimisation + inputs + outputs: 2 x 2 + 2 = 6 steps
    assert "yieldao ao" in err and "6/6" in err and "integrator 32 px 1000 Hz" in err
    assert "yieldao ao" not in out and "residual" in out
    assert main([str(a) for a in argv + ["--out", tmp_path / "b", "--no-progress"]]) == 0
    out2, err2 = capsys.readouterr()
    assert err2 == "" and out2.replace(str(tmp_path / "b"), "") == \
        out.replace(str(tmp_path / "a"), "")
    assert (tmp_path / "a" / "residuals.csv").read_bytes() == \
        (tmp_path / "b" / "residuals.csv").read_bytes()


def test_modes_progress_bar(tmp_path, capsys, monkeypatch):
    import yieldao.pipeline.commands.wavefront as wcli
    _no_figures(monkeypatch, wcli, ["plot_modes", "plot_psds"])
    argv = ["modes", "--series", "A", "--n-modes", "4", "--set", "series.n_frames=256",
            "--set", "series.n_pixels=32", "--out", str(tmp_path / "m")]
    assert main(argv) == 0
    out, err = capsys.readouterr()
    assert "yieldao modes" in err and "5/5" in err and "PCA of 256 frames" in err
    assert "yieldao modes" not in out and "wrote" in out
    assert main(argv + ["--no-progress"]) == 0
    assert capsys.readouterr().err == ""


# --------------------------------------------------------------------------- config TOML
def _defaults_comment_blocks():
    """{(class, field): the text of the `#:` lines right above the field}, read here
    independently of yieldao.config (line-based)."""
    src = inspect.getsource(defaults)
    lines = src.splitlines()
    out = {}
    for node in ast.parse(src).body:
        if isinstance(node, ast.ClassDef):
            for stmt in node.body:
                if isinstance(stmt, ast.AnnAssign):
                    block, row = [], stmt.lineno - 2
                    while row >= 0 and lines[row].strip().startswith("#:"):
                        block.insert(0, lines[row].strip()[2:].strip())
                        row -= 1
                    if block:
                        out[(node.name, stmt.target.id)] = block
    return out


def _comment_above(toml_text, group, key):
    lines = toml_text.splitlines()
    start = lines.index(f"[{group}]")
    i = next(j for j in range(start + 1, len(lines))
             if lines[j].startswith((f"{key} = ", f"# {key} = (unset)")))
    block = []
    j = i - 1
    while j > start and lines[j].startswith("#") and not re.match(r"# \w+ = \(unset\)",
                                                                  lines[j]):
        block.insert(0, lines[j][2:])
        j -= 1
    return " ".join(block)


def test_config_toml_comments_every_documented_key_with_unit_and_source():
    text = config_to_toml(Config())
    blocks = _defaults_comment_blocks()
    assert len(blocks) > 30
    groups = {type(getattr(Config(), f.name)).__name__: f.name
              for f in dataclasses.fields(Config)}
    for (cls, key), block in blocks.items():
        comment = _comment_above(text, groups[cls], key)
        for line in block:
            assert line in comment, (cls, key)
    # units from the name, source references kept, group descriptions as headers
    assert "(unit: m)" in _comment_above(text, "telescope", "photometric_diameter_m")
    assert "[P22] Table 2" in _comment_above(text, "telescope", "photometric_diameter_m")
    assert "unit: Hz" in _comment_above(text, "loop", "rates_hz")
    assert "unit: lambda/D" in _comment_above(text, "coronagraph", "dark_hole_inner_lod")
    assert "# Zernike wavefront sensor and its detector ([P22] Table 2" in text
    # a trailing comment in defaults.py is kept too
    assert "R_min = 0.8 a^-1/2" in _comment_above(text, "yields", "radius_min_coeff_rearth")


def test_config_toml_states_the_default_of_a_changed_key():
    cfg = load_config(overrides=["loop.rates_hz=100,2000", "yields.collecting_area_m2=135"])
    text = config_to_toml(cfg)
    assert "default value: [100.0, 1000.0]" in _comment_above(text, "loop", "rates_hz")
    assert "default value: unset" in _comment_above(text, "yields", "collecting_area_m2")
    assert "default value:" not in config_to_toml(Config())


def test_config_command_prints_the_commented_toml(capsys, tmp_path):
    assert main(["config", "--set", "wfs.read_noise_e=2"]) == 0
    out = capsys.readouterr().out
    assert out == config_to_toml(load_config(overrides=["wfs.read_noise_e=2"]))
    path = tmp_path / "c.toml"
    path.write_text(out)
    assert load_config(path) == load_config(overrides=["wfs.read_noise_e=2"])
    assert main(["config", "--help"]) == 0
    assert "each key preceded by" in " ".join(capsys.readouterr().out.split())


def _values(rule, default):
    """Hypothesis strategy of the values a key allows (its ``CONFIG_RULES`` entry)."""
    if isinstance(rule, tuple):
        return st.sampled_from(rule).map(repr)
    if isinstance(default, bool):
        return st.booleans().map(str)
    if isinstance(default, str):
        return st.text(min_size=1, max_size=12).map(repr)
    rule = rule or defaults.Range()
    if isinstance(default, tuple):
        element = _values(rule, default[0] if default else 1.0)
        return st.lists(element, min_size=1, max_size=4).map(",".join)
    if isinstance(default, int):
        lo = 0 if rule.lo is None else int(np.ceil(rule.lo)) + (rule.lo_open and
                                                                 float(rule.lo).is_integer())
        hi = 10 ** 6 if rule.hi is None else int(np.floor(rule.hi))
        return st.integers(lo, max(lo, hi)).map(str)
    return st.floats(min_value=rule.lo, max_value=rule.hi, exclude_min=rule.lo_open and
                     rule.lo is not None, exclude_max=rule.hi_open and rule.hi is not None,
                     allow_nan=False, allow_infinity=rule.inf_ok, width=64).map(repr)


def _keys():
    cfg = Config()
    for f in dataclasses.fields(cfg):
        params = getattr(cfg, f.name)
        for g in dataclasses.fields(params):
            yield f.name, g.name, getattr(params, g.name)


def _override_strategy():
    """Overrides of any keys with any values their rules allow."""
    items = [_values(defaults.CONFIG_RULES.get(group, {}).get(name), v).map(
        lambda x, k=f"{group}.{name}": f"{k}={x}") for group, name, v in _keys()
        if v is not None]
    return st.lists(st.one_of(items), max_size=6)


@settings(max_examples=60, deadline=None)
@given(_override_strategy())
def test_config_toml_round_trips(overrides):
    import tomllib
    from hypothesis import assume
    from yieldao.config import apply_overrides
    from yieldao.errors import InputError
    try:
        cfg = apply_overrides(Config(), overrides)
    except InputError as exc:             # two keys out of their order (e.g. IWA >= OWA)
        assume("must be <" not in str(exc))
        raise
    text = config_to_toml(cfg)
    tomllib.loads(text)                                   # valid TOML
    from yieldao._fitsmeta import config_text
    assert config_text(text) == text                      # still fits a FITS table
    assert load_config_text(text) == cfg


#: Numeric keys and a value outside each one's range (issue 29).
_OUT_OF_RANGE = [(f"{group}.{name}", bad) for group, name, v in _keys()
                 if isinstance(defaults.CONFIG_RULES.get(group, {}).get(name), defaults.Range)
                 and not isinstance(v, (bool, str))
                 for rule in [defaults.CONFIG_RULES[group][name]]
                 for bad in [(rule.lo - 1 if rule.lo is not None else None),
                             (rule.hi + 1 if rule.hi is not None else None),
                             (rule.lo if rule.lo_open else None), float("nan")]
                 if bad is not None and not (isinstance(v, int) and bad != bad)]


@pytest.mark.parametrize("key, bad", _OUT_OF_RANGE)
def test_every_out_of_range_value_is_refused_naming_its_key(key, bad):
    from yieldao.config import apply_overrides
    from yieldao.errors import InputError
    v = getattr(getattr(Config(), key.split(".")[0]), key.split(".")[1])
    text = f"[{bad!r}]" if isinstance(v, tuple) else repr(bad)
    if isinstance(v, int) and not isinstance(v, bool):
        text = str(int(bad))
    with pytest.raises(InputError, match=re.escape(key)):
        apply_overrides(Config(), [f"{key}={text}"])


def load_config_text(text):
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "c.toml"
        p.write_text(text)
        return load_config(p)
