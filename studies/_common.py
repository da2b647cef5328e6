"""Shared command line of the study scripts: output folder, cache, paper sizes."""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from yieldao.config import load_config
from yieldao.pipeline.demo import DemoSettings
from yieldao._io import markdown_table

__all__ = ["setup", "replace", "markdown_table", "write_markdown"]


def setup(description: str, default_out: str):
    """Parse ``--out --cache --full --config --set`` -> (out, cache, config, settings, mags)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--out", default=default_out)
    ap.add_argument("--cache", default=None, help="cache folder (default OUT/cache); point "
                    "it at a demo's cache to reuse its products")
    ap.add_argument("--full", action="store_true", help="paper Monte-Carlo sizes")
    ap.add_argument("--config", default=None)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cache = args.cache or str(out / "cache")
    cfg = load_config(args.config, args.overrides)
    settings = DemoSettings.full() if args.full else DemoSettings()
    return out, cache, cfg, settings, cfg.loop.magnitude_grid(), args


def replace(settings, **kw):
    return dataclasses.replace(settings, **kw)


def write_markdown(path, lines) -> None:
    """Write ``lines`` (a list of strings, or one string) to ``path`` atomically and print
    them: the studies' Markdown results."""
    from pathlib import Path

    from yieldao._io import atomic_path
    text = lines if isinstance(lines, str) else "\n".join(lines) + "\n"
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    print(text, end="")
