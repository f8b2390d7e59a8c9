"""The `supercav` command line: a thin layer over the library API."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_FMU_DIR = Path("build") / "fmus"


def _cmd_build(args: argparse.Namespace) -> int:
    from .build import build_all

    results = build_all(Path(args.out), names=args.names or None,
                        include_testing=args.testing, force=args.force)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.spec.name:22s} {state:11s} {result.path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="supercav",
        description="FMI co-simulation and control of ventilated supercavitating vehicles")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build the FMUs into build/fmus/")
    p.add_argument("names", nargs="*", help="FMUs to build (default: all)")
    p.add_argument("--out", default=str(DEFAULT_FMU_DIR), help="output folder")
    p.add_argument("--testing", action="store_true", help="also build the test FMUs")
    p.add_argument("--force", action="store_true", help="rebuild even when up to date")
    p.set_defaults(func=_cmd_build)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        print("supercav: interrupted", file=sys.stderr)
        return 130
    except (KeyError, ValueError, FileNotFoundError, RuntimeError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"supercav {args.command}: {message}", file=sys.stderr)
        return 1
