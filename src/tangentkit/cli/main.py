"""Entry point of the ``tangentkit`` command: subcommands, and one-line errors with exit code 2."""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand modules of tangentkit.cli; each has register(subparsers) that sets ``run`` on its parser
COMMANDS = ("demo", "tangents", "unwrap", "bake", "check", "render", "height2normal", "bump")


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show an option's default, except for required options and those whose help explains None."""

    def _get_help_string(self, action):
        if action.required or action.default is None:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        if kwargs.get("formatter_class") is argparse.ArgumentDefaultsHelpFormatter:
            kwargs["formatter_class"] = _Help
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, exit code 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(
        prog="tangentkit",
        description="Tangent frames (MikkTSpace) and normal-map baking. Conventions: see the README.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"tangentkit {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        try:
            module = importlib.import_module(f".{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__package__}.{name}":
                continue  # subcommand not built yet
            raise
        module.register(subparsers)
    return parser


# commands whose first run compiles the MikkTSpace and rasterizer kernels (tens of seconds, silently)
_COMPILING = {"demo", "bake", "tangents", "check", "render", "bump"}


def _first_run_notice(command: str, args=None) -> None:
    """Say once, before a long silent wait, that numba is compiling: when numba's disk cache has no entry
    yet for some kernel that ``command`` (with these ``args``) will run.

    The tangents and rasterizer kernels are named one by one (a command compiles only the tangent method
    it uses); every other kernel module the command runs is scanned for its cached module-level kernels.
    """
    tangent_method = getattr(args, "method", None) if command == "tangents" else getattr(args, "tangents", None)
    if tangent_method in (None, "auto"):
        tangent_method = "mikktspace"  # what the library computes when the mesh brings no tangents
    tangents = ["_tangent_kernels.weld_rows", f"_tangent_kernels.{tangent_method}"]  # weld_rows: also the vertex normals
    shading = [*tangents, "_raster_kernels.rasterize", "tangentspace", "shading"]
    kernels = {
        "tangents": [*tangents, "_tangent_kernels.weld_corners"],
        "unwrap": ["_tangent_kernels.weld_rows"],
        "bake": [*shading, "bake", "_bake_kernels"],
        "check": [*shading, "bake", "_bake_kernels", "check"],
        "render": shading,
        "bump": [*shading, "bump"],
    }
    kernels["demo"] = [*kernels["check"], "bump"]
    try:
        import importlib.util

        from numba.core.dispatcher import Dispatcher

        dispatchers = []
        for entry in kernels.get(command, ()):
            module_name, _, name = entry.partition(".")
            qualified = f"tangentkit.{module_name}"
            if importlib.util.find_spec(qualified) is None:
                continue  # a kernel module that does not exist (yet)
            module = importlib.import_module(qualified)
            if name:
                dispatchers.append(getattr(module, name))
            else:
                dispatchers += [
                    value
                    for value in vars(module).values()
                    if isinstance(value, Dispatcher) and value.__module__ == qualified and value.targetoptions.get("inline") != "always"
                ]  # inlined helpers are compiled into their callers, never on their own
        # numba's own cache files (private API, so any surprise means: say nothing)
        cached = all(kernel._cache._cache_file._load_index() for kernel in dispatchers if kernel._cache.__class__.__name__ != "NullCache")
    except Exception:
        return
    if not cached:
        sys.stderr.write(f"tangentkit {command}: first run: compiling the numba kernels (about half a minute, once; cached afterwards)\n")


def main(argv=None) -> int:
    from .._errors import TangentkitError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        if args.command in _COMPILING:
            _first_run_notice(args.command, args)
        return int(args.run(args) or 0)
    except TangentkitError as exc:
        sys.stderr.write(f"tangentkit {args.command}: error: {exc}\n")
        return 2
    except OSError as exc:
        sys.stderr.write(f"tangentkit {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}\n".rstrip() + "\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"tangentkit {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
