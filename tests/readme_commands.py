"""The README's commands, read out of README.md: shared by test_readme.py and the ``demo_run`` fixture."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
SMALL = "64"


def _blocks_after(heading: str) -> list[str]:
    at = README.index(heading)
    return re.findall(r"```bash\n(.*?)```", README[at:], flags=re.S)


def opening_commands() -> list[list[str]]:
    first = _blocks_after("On a fresh machine")[0]
    parts = [part.strip() for part in first.replace("\n", " ").split("&&")]
    return [shlex.split(part)[1:] for part in parts if part.startswith("tangentkit ")]


def commands_block() -> list[list[str]]:
    lines = _blocks_after("## Commands\n")[0].strip().splitlines()
    out = []
    for line in lines:
        line = line.split("  #", 1)[0].replace("[", " ").replace("]", " ")
        words = shlex.split(line)
        assert words[0] == "tangentkit", line
        out.append(words[1:])
    return out
