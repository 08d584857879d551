"""The ``pdeanim`` command-line tool.

Each sub-command lives in its own module in this package and defines
``add_parser(subparsers)`` and ``run(args) -> int``. Modules import numpy and
the rest of pdeanim only inside ``run``, so ``pdeanim --help`` stays fast.

Errors in the user's input raise :class:`pdeanim.errors.PdeanimError`; they are
printed as ``pdeanim: error: ...`` with exit status 2, never as a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# (module name, one-line help). Order is the order shown by --help.
COMMANDS = [
    ("demo", "build the built-in example and say where the outputs are"),
    ("surface", "build a PDE surface from a curve-set file and write a mesh"),
    ("picture", "draw a PDE surface with its spine (PNG), like the paper's Fig. 1"),
    ("swim", "a seamless swimming cycle for a built-in fish or your own mesh"),
    ("walk", "a seamless walk or run cycle for a PDE body or a mesh"),
    ("fit", "fit a PDE representation (curve set) to a mesh"),
    ("transfer", "carry a pdeanim animation (.npz) onto another mesh"),
    ("render", "render an animation to a preview video, GIF or PNG filmstrip"),
    ("view", "play .glb files in a local web viewer"),
]


def _available():
    """Yield (name, help, module) for every command whose module exists."""
    for name, help_text in COMMANDS:
        try:
            module = importlib.import_module(f"pdeanim.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"pdeanim.cli.{name}":
                continue
            raise
        yield name, help_text, module


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (plus where to look), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="pdeanim",
        description="Bloor-Wilson PDE surfaces and seamless cyclic animation "
        "(González Castro, Athanasopoulos & Ugail 2010).",
    )
    from pdeanim import __version__

    parser.add_argument("--version", action="version", version=f"pdeanim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text, module in _available():
        p = module.add_parser(sub, name, help_text)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 1
    from pdeanim.errors import PdeanimError

    try:
        return int(args._run(args) or 0)
    except PdeanimError as exc:
        print(f"pdeanim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # unwritable folder, disk full, a file where a folder should be, ...
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pdeanim {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"pdeanim {args.command}: interrupted; no partial output was left", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
