"""Fuzzing every reader (and tangents' in-place glTF writer): generated corruptions of each format, run in a
child process under a memory cap.

For every case the promise is: a TangentkitError whose message is one line, or a mesh (an image)
whose values are finite and that the library accepts; never another exception, a crash, a hang, a
blow-up past the memory cap, or text on stderr. Each format runs its cases in one child process (a fresh
interpreter: a forked copy of the test process could not run numba's parallel kernels under GNU
OpenMP), which reports case by case on its stdout, so a crash names the case that caused it.
"""

from __future__ import annotations

import json
import os
import resource
import select
import struct
import subprocess
import sys
import time
import warnings

from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk

MEMORY_HEADROOM = 768 * 2**20  # the child may grow this much beyond the parent's address space
SECONDS_PER_FORMAT = 30


def seam_mesh():
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0.5]], float)
    uvs = positions[:, :2] * 0.5
    uvs[3:6] += 0.25
    normals = np.tile([0.0, 0.0, 1.0], (8, 1))
    tangents = np.tile([1.0, 0.0, 0.0, 1.0], (8, 1))
    faces = [[0, 1, 2], [3, 4, 5], [1, 6, 7], [1, 7, 2]]
    return tk.Mesh(positions, faces, normals=normals, uvs=uvs, tangents=tangents)


def ascii_ply(mesh) -> bytes:
    header = ["ply", "format ascii 1.0", f"element vertex {mesh.n_vertices}", "property float x", "property float y",
              "property float z", "property float s", "property float t", f"element face {mesh.n_faces}",
              "property list uchar int vertex_indices", "end_header"]  # fmt: skip
    rows = [" ".join(map(repr, p.tolist() + uv.tolist())) for p, uv in zip(mesh.positions, mesh.uvs)]
    rows += ["3 " + " ".join(map(str, f)) for f in mesh.faces.tolist()] + ["4 0 1 2 5"]
    return ("\n".join(header).replace(f"element face {mesh.n_faces}", f"element face {mesh.n_faces + 1}") + "\n" + "\n".join(rows) + "\n").encode()


def seeds(folder) -> dict:
    """Valid files of every format: (suffix, bytes)."""
    mesh = seam_mesh()
    out = {}
    for suffix in (".obj", ".ply", ".stl", ".glb", ".gltf"):
        tk.save(mesh, folder / f"seed{suffix}")
        out[suffix[1:]] = (suffix, (folder / f"seed{suffix}").read_bytes())
    out["ply-ascii"] = (".ply", ascii_ply(mesh))
    for suffix in (".glb", ".gltf"):  # the same files, through tangents' in-place glTF writer
        out[f"{suffix[1:]}-tangents"] = out[suffix[1:]]
    quads = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\no a\ng b\ns 1\nusemtl m\nf 1/1/1 2/2/1 3/3/1 4/1/1\nf -4/-3/-1 -1/-2/-1 -3/-1/-1\nf 1 2 5 3 4\n"
    out["obj-polygons"] = (".obj", quads)
    stl = b"solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n"
    out["stl-ascii"] = (".stl", stl)
    image = np.linspace(0, 1, 24 * 16 * 3, dtype=np.float32).reshape(16, 24, 3)
    for suffix in (".png", ".exr"):
        tk.write_image(folder / f"seed{suffix}", image)
        out[suffix[1:]] = (suffix, (folder / f"seed{suffix}").read_bytes())
    return out


def glb_parts(data: bytes):
    length = struct.unpack_from("<I", data, 12)[0]
    return json.loads(data[20 : 20 + length]), data[20 + length + 8 :]


def glb_bytes(document, binary) -> bytes:
    text = json.dumps(document).encode()
    text += b" " * ((-len(text)) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks


LIES = [0, 1, 3, 4, 7, 255, 65535, 2**31 - 1, 2**32 - 1, 2**40, -1, 1e8, 0.5, "3", None, [], {}]


def lying_documents(document: dict):
    """glTF documents whose numbers lie: every integer field replaced, node graphs made cyclic."""
    for section in ("accessors", "bufferViews", "buffers", "meshes", "nodes", "scenes"):
        for index, item in enumerate(document.get(section, [])):
            for key, value in item.items():
                if isinstance(value, (int, float)) and not isinstance(value, bool):
                    for lie in LIES:
                        changed = json.loads(json.dumps(document))
                        changed[section][index][key] = lie
                        yield changed
    for index in range(len(document.get("bufferViews", []))):  # strides the seed does not write
        for stride, count in ((0, 2**31 - 1), (0, 10**8), (4, 10**8), (256, 3), (6, 3)):
            changed = json.loads(json.dumps(document))
            changed["bufferViews"][index]["byteStride"] = stride
            for accessor in changed["accessors"]:
                if accessor.get("bufferView") == index:
                    accessor["count"] = count
            yield changed
    for cycle in ([{"mesh": 0, "children": [0]}], [{"mesh": 0, "children": [1]}, {"children": [0]}], [{"mesh": 0, "children": [5]}],
                  [{"mesh": 0, "matrix": [0.0] * 16}], [{"mesh": 0, "matrix": [1e308] * 16}], [{"mesh": 0, "scale": [0, 0, 0]}],
                  [{"mesh": 0, "rotation": "x"}], [{"mesh": 7}], "nodes"):  # fmt: skip
        changed = json.loads(json.dumps(document))
        changed["nodes"] = cycle
        yield changed
    for key in ("accessors", "bufferViews", "buffers", "meshes", "scenes", "scene"):
        changed = json.loads(json.dumps(document))
        changed.pop(key, None)
        yield changed
    attributes = document["meshes"][0]["primitives"][0]["attributes"]
    for name in attributes:
        for other in attributes.values():
            changed = json.loads(json.dumps(document))
            changed["meshes"][0]["primitives"][0]["attributes"][name] = other
            yield changed


def cases(kind: str, suffix: str, data: bytes, rng):
    """(label, suffix, bytes) corruptions of one seed."""
    n = len(data)
    for cut in sorted(set(np.linspace(0, n - 1, 24).astype(int).tolist()) | {n - 1, n - 2, 84, 80}):
        if 0 <= cut < n:
            yield f"cut at {cut}", suffix, data[:cut]
    for i, at in enumerate(rng.integers(0, n, 40).tolist()):
        flipped = bytearray(data)
        flipped[at] = [0x00, 0xFF, ord("9"), ord("-"), ord("\n"), rng.integers(0, 256)][i % 6]
        yield f"byte {at} set to {flipped[at]}", suffix, bytes(flipped)
    if suffix in (".ply",):
        for lie in ("0", "1", "99", "2147483647", "4294967296", "-1", "1e9", "x"):
            for element in (b"element vertex ", b"element face "):
                at = data.find(element) + len(element)
                end = data.find(b"\n", at)
                yield f"{element.decode().strip()} {lie}", suffix, data[:at] + lie.encode() + data[end:]
        for before, after in ((b"uchar int", b"uint int"), (b"uchar int", b"uchar float"), (b"double x", b"double"),
                              (b"binary_little_endian", b"binary_big_endian"), (b"ascii", b"binary_little_endian"), (b"end_header", b"end_headr")):  # fmt: skip
            yield f"{before!r} -> {after!r}", suffix, data.replace(before, after, 1)
    if suffix == ".stl" and not data.startswith(b"solid"):
        for lie in (0, 1, 3, 2**31, 2**32 - 1):
            yield f"triangle count {lie}", suffix, data[:80] + struct.pack("<I", lie) + data[84:]
    if suffix == ".obj":
        for line in (b"f 0 1 2", b"f 1 2 99999999999999999999", b"f -9999 1 2", b"f 1/1/1/1 2 3", b"f 1// 2 3", b"v nan 0 0",
                     b"v 1e400 0 0", b"v 0.1e-400 0 0", b"v 1", b"vt", b"vn 0 0", b"f 1 2", b"v 1.2.3 0 0", b"f a b c",
                     b"v " + b"1" * 400 + b" 0 0", b"f 1 2 3 \\", b"\0"):  # fmt: skip
            yield f"line {line[:30]!r}", suffix, data + b"\n" + line + b"\n"
    if suffix == ".glb":
        document, binary = glb_parts(data)
        for i, lie in enumerate(lying_documents(document)):
            yield f"lying document {i}", suffix, glb_bytes(lie, binary)
        for total in (0, 12, 2**32 - 1):
            yield f"GLB length {total}", suffix, data[:8] + struct.pack("<I", total) + data[12:]
        yield "JSON chunk length huge", suffix, data[:12] + struct.pack("<I", 2**31) + data[16:]
        yield "binary chunk shortened", suffix, data[: len(data) - 16]
    if suffix == ".gltf":
        document = json.loads(data)
        for i, lie in enumerate(lying_documents(document)):
            yield f"lying document {i}", suffix, json.dumps(lie).encode()
        yield "deep JSON", suffix, b"[" * 100000 + b"]" * 100000
        yield "bad base64", suffix, data.replace(b"base64,", b"base64,!!", 1)


def check_mesh(mesh) -> str:
    assert isinstance(mesh, tk.Mesh)
    for name in ("positions", "normals", "uvs", "tangents"):
        value = getattr(mesh, name)
        assert value is None or np.isfinite(value).all(), f"{name} not finite"
    assert mesh.faces.min() >= 0 and mesh.faces.max() < mesh.n_vertices
    return f"mesh {mesh.n_vertices} vertices"


def check_tangents(path: Path) -> str:
    """tangentkit tangents of a glTF: its in-place writer, then the file it wrote read back."""
    from tangentkit.io._gltf_tangents import add_tangents

    out = path.with_name("written.glb")
    counts = add_tangents(path, out, method="mikktspace", binary=True)
    try:
        return f"{counts['primitives']} primitives, read back as {check_mesh(tk.load(out))}"
    finally:
        out.unlink()


def check_image(image) -> str:
    assert image.dtype == np.float32 and image.ndim == 3 and image.shape[2] in (1, 2, 3, 4)
    return f"image {image.shape}"


def child_main(kind: str, folder: str) -> None:
    """The child process of one format (a fresh interpreter, so numba's parallel kernels run there, which a
    forked child of a process that has run them cannot): warm the reader on the seed, cap the memory,
    then every case, one JSON line each on stdout, and exit without cleanup."""
    folder = Path(folder)
    suffix, data = seeds(folder)[kind]
    items = list(cases(kind, suffix, data, np.random.default_rng(SEED_KINDS.index(kind))))
    warm = folder / f"warm{suffix}"
    warm.write_bytes(data)
    read = check_tangents if kind.endswith("-tangents") else (lambda path: check_image(tk.read_image(path))) if suffix in (".png", ".exr") else (lambda path: check_mesh(tk.load(path)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", tk.DegenerateGeometryWarning)  # the polygon seed has faces without vt/vn
        read(warm)  # numba's kernels loaded before the cap
    limit = _address_space() + MEMORY_HEADROOM
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    warnings.simplefilter("ignore", tk.DegenerateGeometryWarning)  # a loaded mesh may warn (the promise is about errors)
    warnings.filterwarnings("ignore", ".*scales its mesh unevenly")  # a lying node scale warns, and reads
    out = sys.stdout
    for index, (label, suffix, data) in enumerate(items):
        path = folder / f"case{index}{suffix}"
        path.write_bytes(data)
        out.write(json.dumps({"case": index, "label": label, "status": "start"}) + "\n")
        out.flush()
        try:
            result = read(path)
            status = "ok"
        except tk.TangentkitError as exc:
            message = str(exc)
            status, result = ("error", message) if message and "\n" not in message else ("bad", f"not one line: {message!r}")
            if "not enough memory" in message:  # a tiny file must never make a reader allocate that much
                status = "bad"
        except BaseException as exc:  # the promise is broken: report it
            status, result = "bad", f"{type(exc).__name__}: {exc}"[:300]
        path.unlink()
        out.write(json.dumps({"case": index, "label": label, "status": status, "result": result}) + "\n")
        out.flush()
    os._exit(0)


def _address_space() -> int:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    return 4 * 2**30


SEED_KINDS = ["obj", "obj-polygons", "ply", "ply-ascii", "stl", "stl-ascii", "glb", "gltf", "png", "exr", "glb-tangents", "gltf-tangents"]


@pytest.fixture(scope="module")
def seed_files(tmp_path_factory):
    return seeds(tmp_path_factory.mktemp("fuzz-seeds"))


CHILD = "import sys; sys.path.insert(0, sys.argv[1]); import test_fuzz; test_fuzz.child_main(sys.argv[2], sys.argv[3])"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="uses RLIMIT_AS and /proc (Linux)")
@pytest.mark.parametrize("kind", SEED_KINDS)
def test_every_corruption_is_a_one_line_error_or_a_finite_mesh(kind, seed_files, tmp_path):
    suffix, data = seed_files[kind]
    items = list(cases(kind, suffix, data, np.random.default_rng(SEED_KINDS.index(kind))))  # the child makes the same
    stderr_file = tmp_path / "stderr.txt"
    with open(stderr_file, "wb") as stderr:
        child = subprocess.Popen([sys.executable, "-c", CHILD, str(Path(__file__).parent), kind, str(tmp_path)], stdout=subprocess.PIPE, stderr=stderr)
    buffer, deadline = b"", time.monotonic() + SECONDS_PER_FORMAT
    with child.stdout as pipe:
        while True:
            ready, _, _ = select.select([pipe], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                child.kill()
                break
            chunk = os.read(pipe.fileno(), 1 << 16)
            if not chunk:
                break
            buffer += chunk
    status = child.wait()
    lines = [json.loads(line) for line in buffer.decode().splitlines()]
    finished = [line for line in lines if line["status"] != "start"]
    last = lines[-1] if lines else {"label": "(none)"}
    assert status == 0, f"child died ({status}) during case {last['label']!r} ({len(finished)}/{len(items)} done)"
    assert len(finished) == len(items), f"only {len(finished)} of {len(items)} cases ran"
    bad = [f"{line['label']}: {line['result']}" for line in finished if line["status"] == "bad"]
    assert not bad, "\n".join(bad[:10])
    assert stderr_file.read_text() == "", f"text on stderr: {stderr_file.read_text()[:300]!r}"
    # the corruptions really exercised the readers: most are refused, and the seed itself loads
    errors = sum(line["status"] == "error" for line in finished)
    assert errors > len(items) // 4
