"""``eso-offboard configs``: list the bundled configurations (``--config NAME``)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("configs", help="list the bundled configurations (use one with --config NAME)")
    p.add_argument("--show", metavar="NAME", help="print one of them")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from importlib import resources

    from eso_offboard.commands import CommandError
    from eso_offboard.config import BUNDLED, bundled_configs

    known = bundled_configs()
    if args.show:
        if args.show not in known:
            raise CommandError(f"no bundled config {args.show!r} (bundled: {', '.join(known)})", 2)
        print((resources.files(BUNDLED) / f"{args.show}.yaml").read_text(encoding="utf-8"), end="")
        return 0
    width = max(map(len, known), default=0)
    for name, text in known.items():
        print(f"{name:<{width}}  {text}")
    return 0
