"""Running ``tangentkit.cli.main.main`` in-process the way the tests read it: (exit code, captured output)."""

from __future__ import annotations


def run_cli(capsys, argv):
    """``main(argv)``'s exit code (argparse's SystemExit included) and pytest's captured (out, err)."""
    from tangentkit.cli.main import main

    try:
        code = main(argv)
    except SystemExit as exit_:
        code = exit_.code
    return code, capsys.readouterr()
