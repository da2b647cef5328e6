"""A configuration for another telescope (issue 30): ``--telescope NAME|FILE``.

The telescope group is the preset (:data:`yieldao.defaults.TELESCOPE_PRESETS`); the
coronagraph group takes the geometry and apodizer of the telescope's shipped APLC design
(:data:`yieldao.coronagraph.design_default.RECIPES`, the 20 % recipe naming that
telescope: the paper's geometry in lambda/D); the yield group's telescope diameter is the
preset's (the D of lambda/D). Composing the groups is the pipeline's job, so it lives
here.

A user's pupil file (``--telescope pupil.fits``, :func:`yieldao.wavefront.pupil.read_pupil_fits`)
has no shipped coronagraph: ``yieldao coronagraph --telescope FILE --design`` designs one
with the geometry of :func:`yieldao.coronagraph.design_default.telescope_geometry`, and the
other commands take it as ``--set coronagraph.apodizer=DIR/apodizer.fits``.
"""
from __future__ import annotations

import dataclasses
import re
import shlex
from pathlib import Path

from ..config import validate_config
from ..coronagraph.apodizer import SHIPPED_APODIZERS
from ..coronagraph.design_default import RECIPES, design_params, telescope_geometry
from ..defaults import TELESCOPE_PRESETS, Config, CoronagraphParams
from ..errors import InputError
from ..wavefront.pupil import telescope_from_pupil_file

__all__ = ["telescope_recipe", "with_telescope", "apply_telescope", "is_pupil_file",
           "design_command"]


def is_pupil_file(name: str) -> bool:
    """Whether ``--telescope`` names a pupil file rather than a preset."""
    return name not in TELESCOPE_PRESETS and str(name).lower().endswith(
        (".fits", ".fit", ".fits.gz"))


def telescope_recipe(name: str) -> str | None:
    """The 20 % APLC recipe of the telescope preset ``name`` (None: none)."""
    for recipe, r in RECIPES.items():
        if r.get("telescope", "luvoir-a") == name \
                and r["params"].get("bandwidth_fraction", 0.20) == 0.20:
            return recipe
    return None


def design_command(telescope: str, out: str) -> str:
    """The command line that designs (and verifies) an APLC for ``telescope`` into the
    folder ``out``, as a user types it (the LP with the ``coronagraph.design_*`` defaults;
    series B supplies the modes of its sensitivities)."""
    return (f"yieldao coronagraph --telescope {shlex.quote(str(telescope))} --design "
            f"--series B --out {shlex.quote(str(out))}")


def with_telescope(config: Config, name: str, *, design: bool = False) -> Config:
    """``config`` for the telescope preset ``name``: its telescope group, the coronagraph
    geometry and apodizer of its shipped design, its diameter in the yield group. A pupil
    file's telescope keeps the configured apodizer (a file the user designed) and the
    LP settings, with the geometry of
    :func:`~yieldao.coronagraph.design_default.telescope_geometry` for every geometry key
    the configuration leaves at LUVOIR-A's value.

    ``design``: the caller designs the apodizer (``yieldao coronagraph --design``), so the
    recipe's geometry is enough when its apodizer is not shipped.
    """
    if is_pupil_file(name):
        tel = telescope_from_pupil_file(name)
        # the telescope's geometry where the configuration still has LUVOIR-A's; a key
        # the user set (--set coronagraph.lyot_outer_fraction=...) stays the user's
        base = CoronagraphParams()
        coro = dataclasses.replace(config.coronagraph, **{
            k: v for k, v in telescope_geometry(tel).items()
            if getattr(config.coronagraph, k) == getattr(base, k)})
        if coro.apodizer in SHIPPED_APODIZERS and not design:
            out = re.sub(r"\.fits?(\.gz)?$", "", Path(name).name, flags=re.I) + "-aplc"
            raise InputError(
                f"--telescope {name}: a user pupil has no shipped coronagraph; design one "
                f"with `{design_command(name, out)}` and give it as --set "
                f"coronagraph.apodizer={shlex.quote(out + '/apodizer.fits')}")
        return _replace_telescope(config, tel, coro)
    if name not in TELESCOPE_PRESETS:
        raise InputError(f"--telescope {name!r}: not a preset or a pupil FITS file; known: "
                         f"{sorted(TELESCOPE_PRESETS)} (yieldao telescopes lists them)")
    tel = TELESCOPE_PRESETS[name]
    if name == "luvoir-a":
        coro = config.coronagraph
    else:
        recipe = telescope_recipe(name)
        if recipe is not None and (design or RECIPES[recipe]["file"] in SHIPPED_APODIZERS):
            coro = design_params(recipe, config.coronagraph)
        else:
            raise InputError(f"--telescope {name}: no coronagraph is shipped for it yet; "
                             f"design one: {design_command(name, f'{name}-aplc')}")
    return _replace_telescope(config, tel, coro)


def _replace_telescope(config: Config, tel, coro) -> Config:
    return dataclasses.replace(
        config, telescope=tel, coronagraph=coro,
        yields=dataclasses.replace(config.yields,
                                   telescope_diameter_m=tel.circumscribed_diameter_m))


def apply_telescope(args, config: Config, *, design: bool = False) -> Config:
    """``config`` for a command's ``--telescope`` (unchanged when it is not given),
    validated like the rest of the configuration."""
    name = getattr(args, "telescope", None)
    if name is None:
        return config
    return validate_config(with_telescope(config, name, design=design))
