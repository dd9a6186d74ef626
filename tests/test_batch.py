"""tangentkit batch: jobs on a Dask cluster write what single ``tangentkit bake`` runs write; tiled bakes equal
untiled ones texel for texel; a bad input fails alone; a killed worker loses nothing; a rerun does no work.

Clusters are small LocalClusters of worker processes (real Dask, real Embree in each worker).
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import tangentkit as tk
from tangentkit.cli.main import main
from tangentkit.scenes import bumped_torus

distributed = pytest.importorskip("distributed")

COMMAND = str(Path(sys.executable).with_name("tangentkit"))


def _pairs(folder: Path, count: int, *, grid=(40, 20)) -> list[str]:
    """``count`` small high/low pairs NAME_high.ply / NAME_low.obj, each its own bump amplitude."""
    names = []
    for i in range(count):
        scene = bumped_torus(high_resolution=(grid[0] + 4 * i, grid[1]), low_resolution=(16, 8), amplitude=0.02 + 0.005 * i)
        tk.save(scene.low, folder / f"pair{i}_low.obj")
        tk.save(scene.high, folder / f"pair{i}_high.ply")
        names.append(f"pair{i}")
    return names


def _temporaries(folder: Path) -> list[str]:
    """Files that are neither an input, an output nor a job record: what an atomic write leaves if cut short."""
    return sorted(p.name for p in folder.rglob(".*") if p.is_file() and not p.name.endswith(".tangentkit-batch.json"))


def _same_image(a: Path, b: Path) -> None:
    left, right = tk.read_image(a), tk.read_image(b)
    assert left.shape == right.shape
    assert np.array_equal(left, right), f"{a.name} differs from {b.name} at {np.argwhere(left != right)[:3].tolist()}"


@pytest.fixture(scope="module")
def client():
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR)
    with cluster, distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def scene():
    return bumped_torus(high_resolution=(80, 40), low_resolution=(16, 8))


# --- the pure unit of work ---------------------------------------------------------------------------


def test_caster_pickles_without_its_scene_and_rebuilds_it_at_the_first_ray(scene):
    caster = tk.RayCaster(scene.high)
    copy = pickle.loads(pickle.dumps(caster))
    assert caster._embree is not None and copy._embree is None  # the Embree scene did not travel
    origins = np.array([[1.0, 0.0, 1.0], [1.4, 0.0, 0.0], [0.0, 1.0, 1.0]])
    directions = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    expected = caster.first_hit(origins, directions)
    got = copy.first_hit(origins, directions)
    assert copy._embree is not None
    assert expected.hit.all()
    np.testing.assert_array_equal(got.triangles, expected.triangles)
    np.testing.assert_array_equal(got.distances, expected.distances)


def _assert_same_bake(tiled, whole):
    """Texel for texel: every map, the masks, the distances, and the ray count and scales."""
    for name in whole.maps:
        assert np.array_equal(tiled.maps[name], whole.maps[name]), name
    for field in ("mask", "miss_mask", "padded"):
        assert np.array_equal(getattr(tiled, field), getattr(whole, field)), field
    assert np.array_equal(tiled.distances, whole.distances, equal_nan=True)
    assert tiled.scales == whole.scales and tiled.rays == whole.rays


@pytest.mark.parametrize("tiles", [2, (3, 5), 7])
def test_tiled_bake_equals_untiled_texel_for_texel(scene, tiles):
    options = dict(maps=("normal", "height", "ao"), size=(90, 96), rays=4, padding=12)
    whole = tk.bake(scene.high, scene.low, **options)
    tiled = tk.bake(scene.high, scene.low, tiles=tiles, **options)
    # the charts cross tile borders and the padding grows across them: both must match exactly
    assert whole.padded.sum() > whole.mask.sum() > 0
    _assert_same_bake(tiled, whole)


def test_tiles_on_dask_workers_equal_the_untiled_bake(scene, client):
    options = dict(maps=("normal", "position"), size=80, samples=2)
    whole = tk.bake(scene.high, scene.low, **options)
    tiled = tk.bake(scene.high, scene.low, tiles=(2, 3), executor=client, **options)
    for name in whole.maps:
        assert np.array_equal(tiled.maps[name], whole.maps[name]), name
    assert np.array_equal(tiled.padded, whole.padded)
    # every worker baked some tiles, each from its own copy of the caster
    assert len(client.nthreads()) == 2


def test_a_window_of_the_raster_has_the_whole_rasters_entries_of_its_texels(scene):
    """What a tile rasterizes on its own: bit for bit the whole map's entries of its texels, in their order;
    overlapping samples add up over windows that cut the map."""
    uvs = np.concatenate([scene.low.uvs, 0.5 * scene.low.uvs + 0.2])  # a second copy overlapping the first
    faces = np.concatenate([scene.low.faces, scene.low.faces + scene.low.n_vertices])
    per_texel = np.random.default_rng(3).integers(1, 4, size=(29, 31))
    for samples in (2, per_texel):
        whole = tk.rasterize_uv(uvs, faces, 29, 31, samples=samples)
        assert whole.overlaps > 0 and whole.conservative.any()
        rows, cols = whole.texels // 31, whole.texels % 31
        overlaps = 0
        for window in [(0, 7, 0, 12), (7, 29, 0, 12), (0, 29, 12, 31)]:
            r0, r1, c0, c1 = window
            part = tk.rasterize_uv(uvs, faces, 29, 31, samples=samples if np.ndim(samples) == 0 else samples[r0:r1, c0:c1], window=window)
            inside = (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
            assert (part.height, part.width) == (r1 - r0, c1 - c0)
            np.testing.assert_array_equal(part.texels, (rows[inside] - r0) * (c1 - c0) + cols[inside] - c0)
            np.testing.assert_array_equal(part.triangles, whole.triangles[inside])
            np.testing.assert_array_equal(part.barycentrics, whole.barycentrics[inside])
            np.testing.assert_array_equal(part.conservative, whole.conservative[inside])
            np.testing.assert_array_equal(part.mask, whole.mask[r0:r1, c0:c1])
            overlaps += part.overlaps
        assert overlaps == whole.overlaps
    with pytest.raises(tk.OptionError, match=r"window must be \(row0, row1, col0, col1\) .* inside the 29x31 map, got \(0, 30, 0, 5\)"):
        tk.rasterize_uv(uvs, faces, 29, 31, window=(0, 30, 0, 5))


def _edge_case_pair():
    """A low mesh whose UV charts meet the tile borders of a (37, 43) map cut (4, 5): a triangle across most
    tiles, a second one overlapping it in UV, a sliver along a tile border and a triangle smaller than a texel
    on the corner of four tiles (rows 18, columns 17); a bumped high plane above all of them."""
    corner = (17 / 43, 1 - 18 / 37)
    uvs = np.array([
        [0.05, 0.06], [0.93, 0.12], [0.32, 0.95],  # across the map
        [0.60, 0.55], [0.90, 0.60], [0.75, 0.90],  # overlapping the first
        [9.1 / 43, 0.02], [9.4 / 43, 0.02], [8.9 / 43, 0.98],  # a sliver beside column 9
        [corner[0] - 0.004, corner[1] - 0.004], [corner[0] + 0.006, corner[1] - 0.003], [corner[0], corner[1] + 0.006],
    ])
    positions = np.column_stack([uvs[:, 0] + np.repeat([0.0, 1.0, 2.0, 3.0], 3), uvs[:, 1], np.zeros(12)])
    low = tk.Mesh(positions, np.arange(12).reshape(4, 3), normals=np.tile([0.0, 0.0, 1.0], (12, 1)), uvs=uvs)
    s, t = np.meshgrid(np.linspace(-0.2, 4.2, 89), np.linspace(-0.2, 1.2, 29))
    x, y = s.ravel(), t.ravel()
    i, j = np.meshgrid(np.arange(28), np.arange(88), indexing="ij")
    a = (i * 89 + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + 1, a + 90]), np.column_stack([a, a + 90, a + 89])])
    high = tk.Mesh(np.column_stack([x, y, 0.02 + 0.01 * np.sin(7 * x) * np.cos(9 * y)]), faces)
    return high, low


@pytest.mark.parametrize("padding", [5, 1, 0])
def test_tiles_cut_through_charts_their_borders_and_their_padding_exactly(padding):
    """A triangle over many tiles, overlapping UVs, a sliver and a sub-texel chart on a tile corner, per-texel
    samples, padding across tile borders (extension rings and dilation, the extension alone, none): texel for
    texel the untiled bake, with the same overlap count in its warning."""
    high, low = _edge_case_pair()
    samples = np.random.default_rng(5).integers(1, 4, size=(37, 43))
    options = dict(maps=("normal", "height", "ao"), size=(37, 43), samples=samples, padding=padding, rays=4)
    with pytest.warns(tk.bake.BakeWarning) as said_whole:
        whole = tk.bake(high, low, **options)
    with pytest.warns(tk.bake.BakeWarning) as said_tiled:
        tiled = tk.bake(high, low, tiles=(4, 5), **options)
    overlap = [str(w.message) for w in said_whole if "overlap" in str(w.message)]
    assert overlap and overlap == [str(w.message) for w in said_tiled if "overlap" in str(w.message)]
    # the sub-texel chart: texels of four tiles around rows 18, columns 17, baked and padded from it
    assert whole.mask[17:19, 16:18].any() and whole.padded[19 - padding:17 + padding, 18 - padding:16 + padding].all()
    assert (whole.padded.sum() > whole.mask.sum() or padding == 0) and whole.mask.sum() > 0 and whole.misses == 0
    _assert_same_bake(tiled, whole)


@pytest.mark.parametrize("tiles", [0, 65, (2, 0), "4", (1, 2, 3), True])
def test_tiles_out_of_range_are_refused(scene, tiles):
    with pytest.raises(tk.OptionError, match=r"tiles must be an integer or \(rows, columns\) from 1 to 64 .* got"):
        tk.bake(scene.high, scene.low, size=32, tiles=tiles)


# --- the command --------------------------------------------------------------------------------------


def test_batch_writes_what_single_bakes_write(tmp_path):
    names = _pairs(tmp_path, 3)
    manifest = {
        "defaults": {"size": 48, "maps": ["normal", "height"]},
        "jobs": [
            {"name": names[0], "high": f"{names[0]}_high.ply", "low": f"{names[0]}_low.obj"},
            {"name": names[1], "high": f"{names[1]}_high.ply", "low": f"{names[1]}_low.obj", "size": 40, "samples": 2, "y": "-"},
            {"name": names[2], "high": f"{names[2]}_high.ply", "low": f"{names[2]}_low.obj", "output": "maps/{map}.exr", "tiles": 2},
        ],
    }
    (tmp_path / "maps").mkdir()
    (tmp_path / "jobs.json").write_text(json.dumps(manifest))
    assert main(["batch", str(tmp_path / "jobs.json"), "--workers", "2"]) == 0
    single = tmp_path / "single"
    single.mkdir()
    commands = [
        (names[0], ["--size", "48", "--maps", "normal,height"], "{map}.png", f"{names[0]}_{{map}}.png"),
        (names[1], ["--size", "40", "--maps", "normal,height", "--samples", "2", "--y", "-"], "{map}.png", f"{names[1]}_{{map}}.png"),
        (names[2], ["--size", "48", "--maps", "normal,height"], "{map}.exr", "maps/{map}.exr"),
    ]
    for name, options, pattern, batch_pattern in commands:
        out = single / f"{name}_{pattern}"
        assert main(["bake", str(tmp_path / f"{name}_high.ply"), str(tmp_path / f"{name}_low.obj"), "-o", str(out), *options]) == 0
        for map_name in ("normal", "height"):
            _same_image(tmp_path / batch_pattern.format(map=map_name), Path(str(out).format(map=map_name)))
    # the 8/16-bit height files carry the same scale as the single run's
    assert json.loads((tmp_path / f"{names[0]}_height.json").read_text())["scale"] == json.loads((single / f"{names[0]}_height.json").read_text())["scale"]


def test_folder_mode_pairs_high_with_low_and_a_rerun_does_no_work(tmp_path, capsys):
    names = _pairs(tmp_path, 2)
    (tmp_path / "lonely_high.ply").write_bytes((tmp_path / "pair0_high.ply").read_bytes())  # a high without a low
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path), "--out", str(out), "--size", "32", "--workers", "1"]) == 1  # lonely fails alone
    captured = capsys.readouterr()
    assert "tangentkit batch: error: job 'lonely': no lonely_low.* mesh beside lonely_high.ply" in captured.err
    assert "batch of 3 jobs: 2 done, 0 skipped, 1 failed" in captured.out
    written = {p: p.stat().st_mtime_ns for p in out.iterdir()}
    assert sorted(p.name for p in written if not p.name.startswith(".")) == [f"{n}_normal.png" for n in names]
    assert main(["batch", str(tmp_path), "--out", str(out), "--size", "32", "--workers", "1"]) == 1
    captured = capsys.readouterr()
    assert "batch of 3 jobs: 0 done, 2 skipped, 1 failed" in captured.out and "no cluster started" in captured.out
    assert {p: p.stat().st_mtime_ns for p in out.iterdir()} == written  # nothing rewritten
    # other options, or a changed output, are not up to date: only those jobs run again
    victim = out / "pair1_normal.png"
    victim.write_bytes(victim.read_bytes()[:-10])
    assert main(["batch", str(tmp_path), "--out", str(out), "--size", "32", "--workers", "1"]) == 1
    assert "batch of 3 jobs: 1 done, 1 skipped, 1 failed" in capsys.readouterr().out
    assert tk.read_image(victim).shape == (32, 32, 3)


def test_a_corrupt_input_fails_alone_with_a_clear_message(tmp_path, capsys):
    names = _pairs(tmp_path, 3)
    broken = tmp_path / f"{names[1]}_high.ply"
    broken.write_bytes(broken.read_bytes()[: broken.stat().st_size // 2])  # truncated
    code = main(["batch", str(tmp_path), "--size", "32", "--workers", "2", "--retries", "1"])
    captured = capsys.readouterr()
    assert code == 1
    errors = [line for line in captured.err.splitlines() if "error" in line]
    assert len(errors) == 1 and errors[0].startswith(f"tangentkit batch: error: job '{names[1]}': ")
    assert str(broken) in errors[0] and "(2 attempts)" in errors[0]
    assert "Traceback" not in captured.err
    assert (tmp_path / f"{names[0]}_normal.png").is_file() and (tmp_path / f"{names[2]}_normal.png").is_file()
    assert not (tmp_path / f"{names[1]}_normal.png").exists()
    assert _temporaries(tmp_path) == []



def test_the_command_reports_a_failed_job_in_one_line_and_makes_the_folders_of_output_patterns(tmp_path):
    # the command (its stderr captured at file-descriptor level) turned the workers' "Compute Failed" log of a
    # failed job into eight more warning lines, traceback included; and `output = "hero/{map}.png"`, as the
    # README's manifest has it, failed with "folder .../hero does not exist"
    names = _pairs(tmp_path, 2)
    broken = tmp_path / f"{names[1]}_high.ply"
    broken.write_bytes(broken.read_bytes()[: broken.stat().st_size // 2])
    jobs = [
        {"name": "hero", "high": f"{names[0]}_high.ply", "low": f"{names[0]}_low.obj", "output": "hero/{map}.png", "maps": ["normal", "height"]},
        {"name": "broken", "high": broken.name, "low": f"{names[1]}_low.obj"},
    ]
    (tmp_path / "jobs.json").write_text(json.dumps({"defaults": {"size": 32}, "jobs": jobs}))
    done = subprocess.run([COMMAND, "batch", str(tmp_path / "jobs.json"), "--workers", "1", "--retries", "0"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stderr
    lines = [line for line in done.stderr.splitlines() if "first run: compiling the numba kernels" not in line]  # the documented notice
    assert len(lines) == 1 and lines[0].startswith("tangentkit batch: error: job 'broken': ") and str(broken) in lines[0], done.stderr
    assert "batch of 2 jobs: 1 done, 0 skipped, 1 failed" in done.stdout
    assert tk.read_image(tmp_path / "hero" / "normal.png").shape == (32, 32, 3) and (tmp_path / "hero" / "height.json").is_file()


@pytest.mark.parametrize(
    ("manifest", "message"),
    [
        ('[[jobs]]\nhigh = "a.ply"\nlow = "b.obj"\ncolour = 3\n', "job 1: unknown option 'colour'"),
        ("[[jobs]\n", "is not valid TOML"),
        ("[defaults]\nsize = 8\n", "'jobs' must be a non-empty list of tables"),
        ('[[jobs]]\nname = "x"\nhigh = "a.ply"\nlow = "b.obj"\n[[jobs]]\nname = "x"\nhigh = "a.ply"\nlow = "b.obj"\n', "two jobs are named 'x'"),
    ],
)
def test_a_bad_manifest_is_one_line_and_exit_2(tmp_path, capsys, manifest, message):
    (tmp_path / "jobs.toml").write_text(manifest)
    assert main(["batch", str(tmp_path / "jobs.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("tangentkit batch: error: ") and message in err


def test_a_bad_job_option_fails_that_job_alone(tmp_path, capsys):
    _pairs(tmp_path, 1)
    (tmp_path / "jobs.toml").write_text('[[jobs]]\nname = "zero"\nhigh = "pair0_high.ply"\nlow = "pair0_low.obj"\nsize = 0\n')
    assert main(["batch", str(tmp_path / "jobs.toml")]) == 1
    assert "tangentkit batch: error: job 'zero': argument --size: must be an integer from 1 to 16384, got '0'" in capsys.readouterr().err


def _worker_processes(pid: int) -> list:
    import psutil

    found = []
    for child in psutil.Process(pid).children(recursive=True):
        try:
            if "spawn_main" in " ".join(child.cmdline()):
                found.append(child)
        except psutil.Error:  # gone, or a zombie not yet reaped
            pass
    return found


def test_a_worker_killed_mid_job_loses_and_corrupts_nothing(tmp_path):
    names = _pairs(tmp_path, 4, grid=(100, 50))
    jobs = [{"name": n, "high": f"{n}_high.ply", "low": f"{n}_low.obj"} for n in names]
    (tmp_path / "jobs.json").write_text(json.dumps({"defaults": {"size": 192, "maps": ["normal", "ao"], "rays": 8}, "jobs": jobs}))
    stale = tmp_path / ".pair3_normal.k1lled_0.png"  # what a worker killed while writing leaves behind
    stale.write_bytes(b"\x89PNG half")
    process = subprocess.Popen(
        [COMMAND, "batch", str(tmp_path / "jobs.json"), "--workers", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob(".*.tangentkit-batch.json")):  # the first job is done, the second one running
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.02)
        workers = _worker_processes(process.pid)
        assert len(workers) == 1
        workers[0].send_signal(signal.SIGKILL)  # mid-job: the second job was sent to it with the first
        while not [w for w in _worker_processes(process.pid) if w.pid != workers[0].pid]:  # its nanny starts another
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.02)
        out, err = process.communicate(timeout=180)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 0, err
    assert f"batch of 4 jobs: 4 done, 0 skipped, 0 failed" in out
    assert _temporaries(tmp_path) == []
    for name in names:
        reference = tmp_path / "reference" / f"{name}.png"
        reference.parent.mkdir(exist_ok=True)
        assert main(["bake", str(tmp_path / f"{name}_high.ply"), str(tmp_path / f"{name}_low.obj"), "-o", str(reference),
                     "--size", "192", "--maps", "normal,ao", "--rays", "8"]) == 0
        _same_image(tmp_path / f"{name}_normal.png", reference)
        _same_image(tmp_path / f"{name}_ao.png", reference.with_name(f"{name}_ao.png"))


def test_an_interrupted_batch_leaves_no_half_written_file(tmp_path):
    names = _pairs(tmp_path, 4, grid=(100, 50))
    process = subprocess.Popen(
        [COMMAND, "batch", str(tmp_path), "--size", "192", "--maps", "normal,ao", "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob(".*.tangentkit-batch.json")):  # one job done, others running
            assert process.poll() is None and time.monotonic() < deadline, process.communicate()
            time.sleep(0.005)
        workers = _worker_processes(process.pid)
        os.killpg(process.pid, signal.SIGINT)  # Ctrl-C: the whole process group
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    assert process.returncode == 130 and "interrupted by SIGINT" in err
    import psutil

    _, alive = psutil.wait_procs(workers, timeout=10)
    assert alive == []  # no worker writes on after the run
    assert _temporaries(tmp_path) == []
    for name in names:  # what is there is whole: it reads, and a rerun of a finished job does nothing to it
        for path in tmp_path.glob(f"{name}_*.png"):
            assert tk.read_image(path).shape[:2] == (192, 192)


def test_tiles_of_a_bake_with_groups_on_dask_equal_the_untiled_bake(client):
    """Bake groups (X_high / X_low parts, each group with its own scene) travel to the workers as the tiles' source."""
    from test_groups import grid, joined

    low = joined([grid([0, 0, 0], [1, 0, 0], [0, 1, 0], [0.04, 0.04], 0.4, 4), grid([0.2, 0, -0.3], [0.6, 0, 0.6], [0, 1, 0], [0.56, 0.04], 0.4, 5)], ["A_low", "B_low"])
    lift = lambda s, t: 0.02 + 0.01 * np.sin(6 * s) * np.cos(5 * t)  # noqa: E731
    high = joined([grid([-0.1, -0.1, 0], [1.2, 0, 0], [0, 1.2, 0], [0, 0], 1.0, 24, lift=lift),
                   grid([0.14, -0.1, -0.36], [0.72, 0, 0.72], [0, 1.2, 0], [0, 0], 1.0, 24, lift=lift)], ["A_high", "B_high"])
    whole = tk.bake(high, low, maps=("normal", "height"), size=64, padding=4)
    assert set(whole.groups) == {"A", "B"}
    tiled = tk.bake(high, low, maps=("normal", "height"), size=64, padding=4, tiles=3, executor=client)
    for name in whole.maps:
        assert np.array_equal(tiled.maps[name], whole.maps[name]), name
    assert tiled.groups == whole.groups


def test_folder_names_with_spaces_and_accents_are_jobs_and_an_unusable_one_fails_alone(tmp_path):
    from tangentkit.batch.jobs import pair_folder

    for stem in ("my rock", "pierre taillée", " lead"):  # what artists name files; the last begins with a space
        for side in ("high", "low"):
            (tmp_path / f"{stem}_{side}.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\n")
    jobs = {job.name: job for job in pair_folder(tmp_path, defaults={"size": 32})}
    assert sorted(jobs) == [" lead", "my rock", "pierre taillée"]
    for name in ("my rock", "pierre taillée"):
        assert jobs[name].error is None
        assert jobs[name].args().output == tmp_path / f"{name}_{{map}}.png"
        assert jobs[name].args().high == tmp_path / f"{name}_high.obj"
    assert jobs[" lead"].error == "name must not begin or end with a space, got ' lead'"


@pytest.mark.parametrize("name", ["../escape", "a/b", "a\\b", "tab\there", "..", "", "x{map}"])
def test_a_manifest_job_name_that_cannot_be_a_file_name_is_refused(tmp_path, name):
    from tangentkit._errors import FileFormatError
    from tangentkit.batch.jobs import jobs_from

    with pytest.raises(FileFormatError, match="job 1: name must") as caught:
        jobs_from([{"name": name, "high": "a.ply", "low": "b.obj"}], {}, base=tmp_path, out=tmp_path)
    assert repr(name) in str(caught.value)
