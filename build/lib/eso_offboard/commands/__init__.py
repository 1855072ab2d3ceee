"""Subcommands of the ``eso-offboard`` CLI, one module each (see :mod:`eso_offboard.cli`)."""

from __future__ import annotations

import argparse


def add_set_option(p: argparse.ArgumentParser, example: str) -> None:
    """``--set KEY=VALUE`` (repeatable), parsed by :func:`eso_offboard.config.parse_overrides`."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a config value (dotted key, YAML value syntax), e.g. --set {example}",
    )
