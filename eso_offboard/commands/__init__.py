"""Subcommands of the ``eso-offboard`` CLI, one module each (see :mod:`eso_offboard.cli`)."""

from __future__ import annotations

import argparse
from pathlib import Path


class CommandError(Exception):
    """A one-line failure of a subcommand with its exit status (printed without a traceback)."""

    def __init__(self, message: str, code: int = 1) -> None:
        super().__init__(message)
        self.code = code


def open_record_dir(base: Path, label: str) -> Path:
    """A new flight-record folder below ``base`` (``CommandError``, exit 2, if it cannot be made)."""
    from eso_offboard.runner.record import record_dir

    try:
        return record_dir(base, label)
    except OSError as err:
        raise CommandError(f"--record-dir {base}: {err.strerror or err}", 2) from None


def add_set_option(p: argparse.ArgumentParser, example: str) -> None:
    """``--set KEY=VALUE`` (repeatable), parsed by :func:`eso_offboard.config.parse_overrides`."""
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=f"override a config value (dotted key, YAML value syntax), e.g. --set {example}",
    )


def add_config_options(p: argparse.ArgumentParser, default: str, example: str) -> None:
    """``--config FILE|NAME`` (a YAML file or a bundled config's name) and ``--set``."""
    p.add_argument(
        "--config",
        default=default,
        metavar="FILE|NAME",
        help=f"YAML config, or the name of a bundled one (default {default!r}; "
        "see `eso-offboard configs`)",
    )
    add_set_option(p, example)
