"""Bake jobs: from a manifest (TOML or JSON) or a folder of ``*_high.*`` / ``*_low.*`` pairs.

A job is one ``tangentkit bake`` command line (its options parsed by that command's own parser, so a batch
job and a single ``tangentkit bake`` with the same options write the same files), a name, and ``tiles``
(cut its map into tiles x tiles tasks). Manifest keys are ``bake``'s option names (``max_distance`` for
``--max-distance``, ``maps`` a list or a comma-separated string); ``[defaults]`` applies to every job and
each ``[[jobs]]`` entry overrides it. Relative paths are relative to the manifest's folder (outputs: to
``--out`` when given).

Up to date: a job's record (``.<first output>.tangentkit-batch.json`` beside its first output) holds the
fingerprint of its inputs and options (SHA-256 of the mesh files' bytes, the options, the tangentkit
version) and the size and SHA-256 of every output. A rerun skips a job whose record matches its
fingerprint and whose outputs are all there, unchanged.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from .._errors import FileFormatError, OptionError

__all__ = ["Job", "read_manifest", "pair_folder", "jobs_from", "up_to_date", "outputs_of", "record_path", "MESH_SUFFIXES"]

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".glb", ".gltf")
MAX_TILES = 64
_RECORD = ".{name}.tangentkit-batch.json"
# manifest keys that are not bake options
_JOB_KEYS = ("name", "high", "low", "output", "tiles")
_PATH_KEYS = ("high", "low", "cage", "output", "glb", "miss_map")
_DEFAULT_OUTPUT = "{name}_{{map}}.png"


class _Refusal(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """bake's parser, raising instead of exiting: a job's bad option fails that job alone."""

    def error(self, message):
        raise _Refusal(message)


def _bake_parser() -> argparse.ArgumentParser:
    from ..cli import bake

    parser = _Parser(prog="tangentkit")
    bake.register(parser.add_subparsers(dest="command", parser_class=_Parser))
    return parser


def _options() -> dict:
    """bake's options: destination -> (flag, takes a value)."""
    parser = _bake_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices["bake"]
    return {a.dest: (a.option_strings[-1], a.nargs != 0) for a in sub._actions if a.option_strings and a.dest != "help"}


@dataclass(frozen=True)
class Job:
    """One bake: ``argv`` is its ``tangentkit bake`` command line; ``error`` is why it cannot run (a bad
    option or a missing input: the job fails alone, the others run)."""

    name: str
    argv: tuple[str, ...]
    tiles: int = 1
    error: str | None = None
    fingerprint: str = field(default="", compare=False)

    def args(self) -> argparse.Namespace:
        """The parsed ``tangentkit bake`` arguments (raises OptionError naming the job)."""
        try:
            return _bake_parser().parse_args(list(self.argv))
        except _Refusal as exc:
            raise OptionError(f"job {self.name!r}: {exc}") from None


def _flag_value(key: str, value) -> str:
    if isinstance(value, bool) or value is None or isinstance(value, (dict,)):
        raise OptionError(f"option {key!r} must be a number, a string or a list of map names, got {value!r}")
    if isinstance(value, (list, tuple)):
        if key != "maps" or not all(isinstance(v, str) for v in value):
            raise OptionError(f"option {key!r} must be a single value, got {value!r}")
        return ",".join(value)
    return str(value)


def _make_job(name: str, entry: dict, base: Path, out: Path, options: dict) -> Job:
    """A Job from merged manifest keys; option errors become the job's ``error``."""
    tiles = entry.get("tiles", 1)
    if isinstance(tiles, bool) or not isinstance(tiles, int) or not 1 <= tiles <= MAX_TILES:
        return Job(name, (), 1, f"tiles must be an integer from 1 to {MAX_TILES}, got {tiles!r}")
    paths = {}
    for key in _PATH_KEYS:
        if key in entry:
            if not isinstance(entry[key], str) or not entry[key]:
                return Job(name, (), tiles, f"{key} must be a path, got {entry[key]!r}")
            paths[key] = (out if key in ("output", "glb", "miss_map") else base) / entry[key]
    for key in ("high", "low"):
        if key not in paths:
            return Job(name, (), tiles, f"no {key} mesh given")
    paths.setdefault("output", out / _DEFAULT_OUTPUT.format(name=name))
    argv = ["bake", str(paths["high"]), str(paths["low"]), "-o", str(paths["output"])]
    for key, value in entry.items():
        if key in _JOB_KEYS:
            continue
        flag, takes_value = options[key]
        if not takes_value:  # a switch (--auto): true or false
            if not isinstance(value, bool):
                return Job(name, (), tiles, f"option {key!r} is a switch: true or false, got {value!r}")
            argv += [flag] if value else []
            continue
        argv += [flag, str(paths[key])] if key in paths else [flag, _flag_value(key, value)]
    job = Job(name, tuple(argv), tiles)
    try:
        job.args()
    except OptionError as exc:
        return Job(name, job.argv, tiles, str(exc).removeprefix(f"job {name!r}: "))
    return job


def read_manifest(path, *, out=None, defaults: dict | None = None) -> list[Job]:
    """The jobs of a TOML (``.toml``) or JSON (``.json``) manifest: ``[defaults]`` and ``[[jobs]]``
    (``{"defaults": {...}, "jobs": [...]}``); ``defaults`` (the command line's) come under the manifest's."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise FileFormatError(f"cannot read manifest {path}: {exc.strerror or exc}") from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            try:
                import tomllib
            except ModuleNotFoundError:  # Python 3.10
                import tomli as tomllib
            data = tomllib.loads(text.decode("utf-8"))
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise FileFormatError(f"manifest {path} must be .toml or .json, got {path.suffix or 'no extension'!r}")
    except (ValueError, UnicodeDecodeError) as exc:
        if isinstance(exc, FileFormatError):
            raise
        raise FileFormatError(f"manifest {path} is not valid {suffix[1:].upper()}: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise FileFormatError(f"manifest {path} must hold a table with 'jobs', got {type(data).__name__}")
    unknown = sorted(set(data) - {"defaults", "jobs"})
    if unknown:
        raise FileFormatError(f"manifest {path}: unknown key {unknown[0]!r} (expected 'defaults' and 'jobs')")
    entries, shared = data.get("jobs"), data.get("defaults", {})
    if not isinstance(entries, list) or not entries or not all(isinstance(e, dict) for e in entries):
        raise FileFormatError(f"manifest {path}: 'jobs' must be a non-empty list of tables, got {entries!r:.80}")
    if not isinstance(shared, dict):
        raise FileFormatError(f"manifest {path}: 'defaults' must be a table, got {shared!r:.80}")
    base = path.parent
    return jobs_from(entries, {**(defaults or {}), **shared}, base=base, out=Path(out) if out is not None else base, source=str(path))


def jobs_from(entries: list[dict], shared: dict, *, base: Path, out: Path, source: str = "the jobs") -> list[Job]:
    """Jobs from entries over shared defaults (the manifest's structure checked: names, keys)."""
    options = _options()
    base, out = Path(os.path.abspath(base)), Path(os.path.abspath(out))  # a worker elsewhere has another working folder
    known = set(options) | set(_JOB_KEYS)
    jobs, names = [], set()
    for i, entry in enumerate(entries):
        merged = {**shared, **entry}
        unknown = sorted(set(merged) - known)
        if unknown:
            raise FileFormatError(f"{source}: job {i + 1}: unknown option {unknown[0]!r}; options are {', '.join(sorted(known))}")
        name = merged.get("name", Path(str(merged.get("low", f"job{i + 1}"))).stem.removesuffix("_low"))
        problem = _name_problem(name)
        if problem:
            raise FileFormatError(f"{source}: job {i + 1}: {problem}")
        if name in names:
            raise FileFormatError(f"{source}: two jobs are named {name!r}; give each its own name")
        names.add(name)
        jobs.append(_make_job(name, merged, base, out, options))
    _distinct_outputs(jobs, source)
    return [fingerprinted(job) for job in jobs]


def _name_problem(name) -> str | None:
    """Why ``name`` cannot name a job, or None. A name becomes part of file names (``NAME_{map}.png`` and
    the job's record beside its outputs), so it may hold anything a file name may (spaces, accents, any
    script) but no folder separator, no control character, no space at either end and not ``{map}``."""
    if not isinstance(name, str) or not name:
        return f"name must be a non-empty string, got {name!r}"
    if name in (".", "..") or any(c in name for c in "/\\") or any(ord(c) < 32 or ord(c) == 127 for c in name):
        return f"name must be usable in a file name (no / or \\, no control characters), got {name!r}"
    if name != name.strip():
        return f"name must not begin or end with a space, got {name!r}"
    if "{map}" in name:
        return f"name must not hold {{map}} (the output pattern's placeholder), got {name!r}"
    return None


def pair_folder(folder, *, out=None, defaults: dict | None = None) -> list[Job]:
    """Directory mode: each ``NAME_high.EXT`` with the ``NAME_low.EXT2`` beside it (any mesh format) is a job
    named NAME, writing ``NAME_{map}.png`` into ``out`` (default: the folder). A ``_high`` without a
    ``_low`` (or two candidates) is a job that fails alone, saying so."""
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in MESH_SUFFIXES)
    found: dict[str, dict[str, list[Path]]] = {}
    for p in files:
        match = re.fullmatch(r"(.+)_(high|low)", p.stem, flags=re.IGNORECASE)
        if match:
            found.setdefault(match.group(1), {"high": [], "low": []})[match.group(2).lower()].append(p)
    if not found:
        raise FileFormatError(f"{folder}: no NAME_high.* / NAME_low.* mesh pairs ({', '.join(MESH_SUFFIXES)}) in this folder")
    entries = []
    problems = {}
    refused = {name: problem for name in found if (problem := _name_problem(name))}  # such a job fails alone
    for name, sides in sorted(found.items()):
        if name in refused:
            continue
        entry = {"name": name}
        for side in ("high", "low"):
            if len(sides[side]) == 1:
                entry[side] = sides[side][0].name
            else:
                problems[name] = f"{'no' if not sides[side] else 'several'} {name}_{side}.* mesh beside " + ", ".join(p.name for p in sides["high"] + sides["low"])
        entries.append(entry)
    jobs = jobs_from(entries, dict(defaults or {}), base=folder, out=Path(out) if out is not None else folder, source=str(folder)) if entries else []
    jobs = [Job(j.name, j.argv, j.tiles, problems[j.name]) if j.name in problems else j for j in jobs]
    return sorted(jobs + [Job(name, (), 1, problem) for name, problem in refused.items()], key=lambda job: job.name)


def outputs_of(args) -> list[Path]:
    """Every file ``tangentkit bake`` writes with these arguments (the maps, their scales, miss map, glTF)."""
    from ..cli.bake import _has_scale, output_paths

    paths = output_paths(args.output, tuple(args.maps))
    files = list(paths.values())
    files += [p.with_suffix(".json") for name, p in paths.items() if _has_scale(name) and p.suffix.lower() != ".exr"]
    files += [p for p in (args.miss_map, args.glb) if p is not None]
    return files


def _distinct_outputs(jobs: list[Job], source: str) -> None:
    seen: dict[str, str] = {}
    for job in jobs:
        if job.error:
            continue
        for path in outputs_of(job.args()):
            key = os.path.realpath(path)
            if key in seen and seen[key] != job.name:
                raise FileFormatError(f"{source}: jobs {seen[key]!r} and {job.name!r} would both write {path}")
            seen[key] = job.name


def record_path(job: Job) -> Path:
    first = outputs_of(job.args())[0]
    return first.with_name(_RECORD.format(name=first.name))


def _file_hash(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def fingerprinted(job: Job) -> Job:
    """The job with its fingerprint: SHA-256 of its mesh files and its options (a missing file: an error)."""
    if job.error:
        return job
    from .. import __version__

    args = job.args()
    digest = hashlib.sha256(f"tangentkit {__version__}\n".encode())
    for key in ("high", "low", "cage"):
        path = getattr(args, key)
        if path is not None:
            digest.update(f"{key} {_file_hash(path)}\n".encode())
    digest.update(" ".join(a for a in job.argv).encode())
    return Job(job.name, job.argv, job.tiles, None, digest.hexdigest())


def output_record(job: Job) -> dict:
    """What the job's record holds once its outputs are written."""
    return {
        "job": job.name,
        "fingerprint": job.fingerprint,
        "outputs": {str(p): {"bytes": p.stat().st_size, "sha256": _file_hash(p)} for p in outputs_of(job.args())},
    }


def up_to_date(job: Job) -> bool:
    """Whether the job's outputs are complete and made from these inputs and options (see the module notes)."""
    if job.error or not job.fingerprint:
        return False
    try:
        record = json.loads(record_path(job).read_text())
        if record.get("fingerprint") != job.fingerprint:
            return False
        wanted = record["outputs"]
        paths = outputs_of(job.args())
        if sorted(wanted) != sorted(str(p) for p in paths):
            return False
        return all(p.stat().st_size == wanted[str(p)]["bytes"] and _file_hash(p) == wanted[str(p)]["sha256"] for p in paths)
    except (OSError, ValueError, KeyError, TypeError):
        return False
