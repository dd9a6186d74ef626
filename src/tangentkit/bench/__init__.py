"""``tangentkit bench``: the speed/accuracy trade of every stage, measured on this machine (and on the user's asset).

Without meshes it runs each stage over its settings on generated scenes with closed-form answers:

* ``tangents``: MikkTSpace and Lengyel frames of tori of growing size (:func:`tangentkit.torus`), angle to
  the exact dP/du of :class:`tangentkit.Torus` (Blender's ``calc_tangents`` on the largest one as a peer);
* ``unwrap``: the presets of :func:`tangentkit.unwrap` against xatlas's defaults (seams, utilization);
* ``bake_size``: the normal map of the bumped torus (:mod:`tangentkit.scenes`) at growing sizes, one
  sample per texel, decoded as a MikkTSpace renderer does and compared with the analytic normal (Blender's
  Cycles bake at one size as a peer); each row also says what fraction of the bake (its Embree scene's
  build included) is spent outside Embree, from embreex's raw time on the same rays;
* ``bake_samples``: the normal map of a plane whose high mesh has detail finer than a texel in its left
  half (:mod:`tangentkit.bench.scenes`), uniform supersampling and ``--auto``
  (:mod:`tangentkit.bake.adaptive`) against a converged bake (16 x 16 samples per texel, at least twice
  the samples per axis of any setting measured: the error of ``n x n`` falls as about ``1 / n^2``, so a
  reference with twice as many per axis has a quarter of the error of the finest setting it judges);
* ``ao``: ambient occlusion on a face of a 90-degree wedge, RMS against the closed form ``1/2``.

With HIGH and LOW it runs the bake's settings on that asset (sizes and samples, uniform and ``--auto``)
against a converged bake of the same asset at the largest size.

Every run is a row of ``results.csv`` (:data:`COLUMNS`); ``error_vs_time.png`` and ``time_vs_work.png``
show the trade and the cost; ``summary.txt`` holds the tables, the fitted slopes and the presets.
This package is imported only by ``tangentkit bench``.
"""

from __future__ import annotations

import csv
import io
import math
import os
import platform
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["COLUMNS", "Settings", "QUICK", "FULL", "run", "presets"]

COLUMNS = (
    "task", "setting", "size", "work", "seconds", "error_deg", "error_p99", "ao_rms", "rays", "peak_mb",
    "seams", "utilization", "outside_embree", "peer",
)


@dataclass(frozen=True)
class Settings:
    tangent_grids: tuple  # (segments, rings) of the tori
    torus_high: tuple  # high grid of the bumped torus
    bake_sizes: tuple
    detail_size: int
    detail_waves: int
    detail_resolution: int
    sample_counts: tuple
    auto_counts: tuple
    reference_samples: int
    ao_size: int
    ao_rays: tuple
    unwrap_grid: tuple
    points: int  # evaluation points of the closed-form decode
    repeat: int
    blender_size: int
    asset_size: int
    asset_reference: int


QUICK = Settings(
    tangent_grids=((96, 48), (192, 96), (384, 192), (768, 384)), torus_high=(480, 240), bake_sizes=(128, 256, 512, 1024),
    detail_size=128, detail_waves=96, detail_resolution=512, sample_counts=(1, 2, 3, 4, 5, 6, 7, 8), auto_counts=(2, 4, 8),
    reference_samples=16, ao_size=32, ao_rays=(16, 64, 256), unwrap_grid=(64, 32), points=50_000, repeat=2,
    blender_size=256, asset_size=256, asset_reference=8,
)
FULL = Settings(
    tangent_grids=((64, 32), (128, 64), (256, 128), (512, 256), (1024, 512)), torus_high=(1140, 570),
    bake_sizes=(256, 512, 1024, 2048), detail_size=256, detail_waves=192, detail_resolution=1024,
    sample_counts=(1, 2, 3, 4, 5, 6, 7, 8), auto_counts=(2, 4, 6, 7, 8), reference_samples=16, ao_size=64,
    ao_rays=(16, 64, 256, 1024), unwrap_grid=(128, 64), points=200_000, repeat=3, blender_size=1024,
    asset_size=1024, asset_reference=16,
)


class _PeakMemory:
    """Peak growth of the resident set while the block runs, MB (sampled every 5 ms from /proc)."""

    def __init__(self):
        self.peak = math.nan

    @staticmethod
    def _rss() -> float:
        try:
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
        except (OSError, ValueError, IndexError):
            return math.nan

    def __enter__(self):
        self._base = self._rss()
        self._high = self._base
        self._stop = threading.Event()

        def watch():
            while not self._stop.wait(0.005):
                self._high = max(self._high, self._rss())

        self._thread = threading.Thread(target=watch, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.peak = max(self._high, self._rss()) - self._base


def _row(task, setting, size, *, work=None, seconds=None, error=None, p99=None, ao=None, rays=None, peak=None,
         seams=None, utilization=None, outside=None, peer="") -> dict:
    return {"task": task, "setting": setting, "size": size, "work": work, "seconds": seconds, "error_deg": error,
            "error_p99": p99, "ao_rms": ao, "rays": rays, "peak_mb": peak, "seams": seams, "utilization": utilization,
            "outside_embree": outside, "peer": peer}


def _timed(repeat: int, call):
    """(fastest seconds, the last result, peak MB of the fastest run)."""
    best, result, peak = math.inf, None, math.nan
    for _ in range(repeat):
        with _PeakMemory() as memory:
            start = time.perf_counter()
            result = call()
            seconds = time.perf_counter() - start
        if seconds < best:
            best, peak = seconds, memory.peak
    return best, result, peak


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("kj,kj->k", a, b)))


# ---------------------------------------------------------------------------------------------- tasks
# each task is a generator of rows, one per run; _count_runs says how many it yields (for the progress bar)


def _tangent_error(mesh, tangents) -> tuple[float, float]:
    from ..surfaces import Torus

    exact = Torus().tangents(mesh.uvs[mesh.faces.reshape(-1)])[:, :3]
    angles = _angles(np.asarray(tangents)[:, :3], exact)
    return float(angles.mean()), float(np.percentile(angles, 99))


def task_tangents(s: Settings, ctx: dict):
    from ..surfaces import torus
    from ..tangents import corner_tangents

    small = torus(segments=8, rings=4)
    for method in ("mikktspace", "lengyel"):  # warm: numba's cached kernels load on the first call
        corner_tangents(small.positions, small.normals, small.uvs, small.faces, method=method)
    for segments, rings in s.tangent_grids:
        mesh = torus(segments=segments, rings=rings)
        ctx["tangent_mesh"] = mesh
        for method in ("mikktspace", "lengyel"):
            seconds, tangents, peak = _timed(s.repeat, lambda: corner_tangents(mesh.positions, mesh.normals, mesh.uvs, mesh.faces, method=method))
            mean, p99 = _tangent_error(mesh, tangents)
            yield _row("tangents", method, mesh.n_faces, work=mesh.n_faces, seconds=seconds, error=mean, p99=p99, peak=peak)


def task_unwrap(s: Settings, ctx: dict):
    from ..surfaces import torus
    from ..unwrapping import unwrap
    from .peers import xatlas_defaults

    mesh = torus(segments=s.unwrap_grid[0], rings=s.unwrap_grid[1])
    mesh = mesh.replace(uvs=None)
    for preset in ("fast", "balanced", "quality"):
        seconds, result, peak = _timed(s.repeat, lambda: unwrap(mesh, resolution=1024, padding=4, preset=preset))
        yield _row("unwrap", preset, mesh.n_faces, work=mesh.n_faces, seconds=seconds, peak=peak, seams=result.seam_length,
                   utilization=result.utilization)
    seconds, result, peak = _timed(s.repeat, lambda: xatlas_defaults(mesh, 1024, 4))
    yield _row("unwrap", "xatlas defaults", mesh.n_faces, work=mesh.n_faces, seconds=seconds, peak=peak, seams=result["seam"],
               utilization=result["utilization"], peer="xatlas")


def _torus_scene(s: Settings, ctx: dict):
    if "torus" not in ctx:
        from ..scenes import bumped_torus

        ctx["torus"] = bumped_torus(high_resolution=s.torus_high, low_resolution=(48, 24))
    return ctx["torus"]


def task_bake_size(s: Settings, ctx: dict):
    from ..bake import bake
    from ..bake.adaptive import bake_adaptive
    from ..raster import rasterize_uv
    from ..raycast import RayCaster
    from ..scenes import decode_errors
    from .peers import embree_raw_seconds

    scene = _torus_scene(s, ctx)
    threads = os.cpu_count() or 1
    build, caster, peak = _timed(1, lambda: RayCaster(scene.high, threads=threads))
    ctx["torus_caster"] = caster
    yield _row("bvh_build", "embree scene", scene.high.n_faces, work=scene.high.n_faces, seconds=build, peak=peak)
    bake(scene.high, scene.low, size=16, caster=caster)  # warm
    for size in s.bake_sizes:
        seconds, result, peak = _timed(s.repeat, lambda: bake(scene.high, scene.low, size=size, caster=caster, threads=threads))
        errors = decode_errors(scene, result.maps["normal"], tangents=result.tangents, count=s.points)
        raster = rasterize_uv(scene.low.uvs, scene.low.faces, size, size)
        raw = min(embree_raw_seconds(caster, scene.low, raster, result.front, result.rear, threads) for _ in range(s.repeat))
        outside = 1.0 - (build + raw) / (build + seconds)
        ctx.setdefault("extents", (result.front, result.rear))
        ctx.setdefault("bake_with_build", {})[size] = build + seconds
        yield _row("bake_size", "1x1", size, work=size * size, seconds=seconds, error=errors.mean, p99=errors.p99, rays=result.rays,
                   peak=peak, outside=outside)
        if size != s.bake_sizes[-1]:  # --auto on a smooth asset: what the one-sample pass costs where nothing needs more
            seconds, adaptive, peak = _timed(s.repeat, lambda: bake_adaptive(scene.high, scene.low, size=size, samples=4, caster=caster,
                                                                              threads=threads))
            errors = decode_errors(scene, adaptive.result.maps["normal"], tangents=adaptive.result.tangents, count=s.points)
            ctx.setdefault("smooth_auto", {})[size] = adaptive.detail_fraction
            yield _row("bake_size", "auto 4x4", size, work=adaptive.result.rays, seconds=seconds, error=errors.mean, p99=errors.p99,
                       rays=adaptive.result.rays, peak=peak)
        if size == s.bake_sizes[-1]:
            yield _row("rays", "embreex raw", size, work=raster.texels.size, seconds=raw, rays=int(raster.texels.size), peer="embreex")
            yield _row("rays", "tangentkit ray stage", size, work=result.rays, seconds=result.timings["rays_wall"], rays=result.rays)


def _reference(ctx, key, make):
    if key not in ctx:
        ctx[key] = make()
    return ctx[key]


def _sample_rows(task: str, high, low, size: int, s: Settings, ctx: dict, *, counts, autos, extents, reference_samples):
    """Uniform and adaptive bakes at ``size`` against a converged bake; rows of ``task``."""
    from ..bake import bake
    from ..bake.adaptive import bake_adaptive
    from ..raycast import RayCaster
    from .scenes import texel_angles

    threads = os.cpu_count() or 1
    caster = RayCaster(high, threads=threads)
    options = {"front": extents[0], "rear": extents[1], "padding": 0, "caster": caster, "threads": threads}
    reference = bake(high, low, size=size, samples=reference_samples, **options)
    mask = reference.mask & ~reference.miss_mask
    yield _row(task, f"reference {reference_samples}x{reference_samples}", size, work=size * size * reference_samples**2,
               seconds=reference.timings["total"], rays=reference.rays)
    uniform_rows = {}
    for n in counts:
        seconds, result, peak = _timed(s.repeat, lambda: bake(high, low, size=size, samples=n, **options))
        angles = texel_angles(result.maps["normal"], reference.maps["normal"], mask)
        uniform_rows[n] = _row(task, f"{n}x{n}", size, work=size * size * n * n, seconds=seconds, error=float(angles.mean()),
                               p99=float(np.percentile(angles, 99)), rays=result.rays, peak=peak)
        yield uniform_rows[n]
    for n in autos:
        # uniform and adaptive alternate, so that both meet the same load on a shared machine; fastest of each kept
        times = {"uniform": math.inf, "auto": math.inf}
        for _ in range(max(s.repeat, 2)):
            for kind in ("auto", "uniform"):
                with _PeakMemory() as memory:
                    begin = time.perf_counter()
                    if kind == "auto":
                        adaptive = bake_adaptive(high, low, size=size, samples=n, **options)
                    else:
                        bake(high, low, size=size, samples=n, **options)
                    seconds = time.perf_counter() - begin
                if seconds < times[kind]:
                    times[kind] = seconds
                    if kind == "auto":
                        peak = memory.peak
        if n in uniform_rows:
            uniform_rows[n]["seconds"] = min(uniform_rows[n]["seconds"], times["uniform"])
        angles = texel_angles(adaptive.result.maps["normal"], reference.maps["normal"], mask)
        ctx.setdefault("auto", {})[(task, n)] = (adaptive.detail_fraction, times["auto"], times["uniform"], float(angles.mean()))
        yield _row(task, f"auto {n}x{n}", size, work=adaptive.result.rays, seconds=times["auto"], error=float(angles.mean()),
                   p99=float(np.percentile(angles, 99)), rays=adaptive.result.rays, peak=peak)


def task_bake_samples(s: Settings, ctx: dict):
    from .scenes import detail_plane

    scene = detail_plane(waves=s.detail_waves, resolution=s.detail_resolution)
    ctx["detail"] = scene
    yield from _sample_rows("bake_samples", scene.high, scene.low, s.detail_size, s, ctx, counts=s.sample_counts,
                            autos=s.auto_counts, extents=(scene.reach, scene.reach), reference_samples=s.reference_samples)


def _wedge(degrees: float = 90.0):
    """Two half-planes meeting along the z axis at ``degrees``, and a low quad on the first, 0.5 to 1.5 from the edge."""
    from ..mesh import Mesh

    def quad(origin, u, v, normal, cells=1):
        s, t = np.meshgrid(np.linspace(0, 1, cells + 1), np.linspace(0, 1, cells + 1))
        st = np.column_stack([s.ravel(), t.ravel()])
        positions = np.asarray(origin, float) + st[:, :1] * np.asarray(u, float) + st[:, 1:] * np.asarray(v, float)
        a = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).ravel()
        faces = np.concatenate([np.column_stack([a, a + 1, a + cells + 2]), np.column_stack([a, a + cells + 2, a + cells + 1])])
        return positions, faces, np.tile(np.asarray(normal, float), (len(st), 1)), st

    a, length = math.radians(degrees), 400.0
    face_a = quad([0, 0, -length], [length, 0, 0], [0, 0, 2 * length], [0, 1, 0])
    face_b = quad([0, 0, -length], [length * math.cos(a), length * math.sin(a), 0], [0, 0, 2 * length], [math.sin(a), -math.cos(a), 0])
    high = Mesh(np.concatenate([face_a[0], face_b[0]]), np.concatenate([face_a[1], face_b[1] + len(face_a[0])]),
                normals=np.concatenate([face_a[2], face_b[2]]))
    p, f, n, st = quad([0.5, 0, -0.5], [1, 0, 0], [0, 0, 1], [0, 1, 0])
    return high, Mesh(p, f, normals=n, uvs=st), (1.0 - math.cos(a)) / 2.0


def task_ao(s: Settings, ctx: dict):
    from ..bake import bake
    from ..raycast import RayCaster

    high, low, expected = _wedge(90.0)
    caster = RayCaster(high)
    bake(high, low, maps=("ao",), size=4, rays=4, front=0.01, rear=0.01, padding=0, caster=caster)  # warm
    for rays in s.ao_rays:
        seconds, result, peak = _timed(s.repeat, lambda: bake(high, low, maps=("ao",), size=s.ao_size, rays=rays, front=0.01, rear=0.01,
                                                              padding=0, caster=caster))
        values = result.maps["ao"][result.mask, 0].astype(np.float64)
        rms = float(np.sqrt(np.mean((values - expected) ** 2)))
        yield _row("ao", f"{rays} rays", s.ao_size, work=s.ao_size**2 * rays, seconds=seconds, ao=rms, rays=result.rays * rays, peak=peak)


def task_blender(s: Settings, ctx: dict, python: str, folder: Path):
    """Blender's tangents on the largest torus and its Cycles normal bake of the bumped torus, in one process."""
    from ..io import load, read_image, save
    from ..scenes import decode_errors
    from ..tangents import corner_tangents

    scene = _torus_scene(s, ctx)
    mesh = ctx.get("tangent_mesh")
    config = {}
    if mesh is not None:
        save(mesh, folder / "tangents.obj")
        config.update(tangents=str(folder / "tangents.obj"), tangents_out=str(folder / "blender_tangents.npz"))
    save(scene.high, folder / "high.ply")
    save(scene.low, folder / "low.obj")
    front, rear = ctx.get("extents", (0.05, 0.05))
    config["bake"] = {"high": str(folder / "high.ply"), "low": str(folder / "low.obj"), "size": s.blender_size, "samples": 1,
                      "front": front, "rear": rear, "output": str(folder / "blender_normal.exr")}
    try:
        from .peers import run_blender

        result = run_blender(python, config, folder)
    except Exception as exc:  # a peer that fails is reported, not fatal
        yield _row("bake_size", f"Blender failed: {' '.join(str(exc).split())[:120]}", s.blender_size, peer="blender")
        return
    if mesh is not None:
        data = np.load(folder / "blender_tangents.npz")
        from ..surfaces import Torus

        angles = _angles(data["tangents"], Torus().tangents(data["uvs"])[:, :3])
        yield _row("tangents", "Blender calc_tangents", mesh.n_faces, work=mesh.n_faces, seconds=result["tangents_seconds"],
                   error=float(angles.mean()), p99=float(np.percentile(angles, 99)), peer="blender")
    low = load(folder / "low.obj")  # the low mesh as both bakers read it
    image = read_image(folder / "blender_normal.exr")[..., :3]
    tangents = corner_tangents(low.positions, low.normals, low.uvs, low.faces)
    errors = decode_errors(scene, image, tangents=tangents, count=s.points)
    if s.blender_size in ctx.get("bake_with_build", {}):
        yield _row("bake_size", "1x1 incl. Embree build", s.blender_size, work=s.blender_size**2, seconds=ctx["bake_with_build"][s.blender_size])
    yield _row("bake_size", "Blender Cycles 1x1", s.blender_size, work=s.blender_size**2, seconds=result["bake_seconds"], error=errors.mean,
               p99=errors.p99, peer="blender")


def task_asset(s: Settings, ctx: dict, high, low, size: int):
    """The bake's settings on the user's meshes, against a converged bake at ``size``."""
    from ..bake import bake, default_ray_extents
    from ..raycast import RayCaster
    from .scenes import texel_angles

    threads = os.cpu_count() or 1
    caster = RayCaster(high, threads=threads)
    probe = bake(high, low, size=16, caster=caster, padding=0)
    extents = (probe.front, probe.rear)
    counts = tuple(n for n in (1, 2, 4, 8) if 2 * n <= s.asset_reference)  # the reference has twice the samples per axis
    autos = tuple(n for n in (4, 8) if 2 * n <= s.asset_reference)
    ctx["asset_runs"] = len(counts) + len(autos)
    rows = list(_sample_rows("bake_samples", high, low, size, s, ctx, counts=counts, autos=autos, extents=extents,
                             reference_samples=s.asset_reference))
    yield from rows
    # sizes: one sample per texel against the converged bake box-filtered down to each size
    reference = bake(high, low, size=size, samples=s.asset_reference, front=extents[0], rear=extents[1], padding=0, caster=caster)
    image, covered = reference.maps["normal"].astype(np.float64), reference.mask & ~reference.miss_mask
    for factor in (4, 2):
        if size % factor or size // factor < 8:
            continue
        small = size // factor
        blocks = (2.0 * image - 1.0).reshape(small, factor, small, factor, 3)
        full = covered.reshape(small, factor, small, factor).all(axis=(1, 3))
        mean = blocks.mean(axis=(1, 3))
        mean /= np.maximum(np.linalg.norm(mean, axis=2, keepdims=True), 1e-300)
        seconds, result, peak = _timed(s.repeat, lambda: bake(high, low, size=small, front=extents[0], rear=extents[1], padding=0,
                                                              caster=caster, threads=threads))
        mask = full & result.mask & ~result.miss_mask
        angles = texel_angles(result.maps["normal"], (mean + 1.0) / 2.0, mask)
        yield _row("bake_size", "1x1", small, work=small * small, seconds=seconds, error=float(angles.mean()),
                   p99=float(np.percentile(angles, 99)), rays=result.rays, peak=peak)
    one = next(r for r in rows if r["setting"] == "1x1")
    yield _row("bake_size", "1x1", size, work=size * size, seconds=one["seconds"], error=one["error_deg"], p99=one["error_p99"], rays=one["rays"])


# ------------------------------------------------------------------------------------- results


def presets(rows: list) -> dict:
    """Per preset, the cheapest ``bake_samples`` setting within 2x (preview), 1.2x (production) and 1.0x
    (hero) of the best error measured: ``{name: (setting, seconds, error)}``."""
    candidates = [r for r in rows if r["task"] == "bake_samples" and r["error_deg"] is not None]
    if not candidates:
        return {}
    best = min(r["error_deg"] for r in candidates)
    chosen = {}
    for name, ratio in (("preview", 2.0), ("production", 1.2), ("hero", 1.0)):
        within = [r for r in candidates if r["error_deg"] <= ratio * best * (1 + 1e-12)]
        pick = min(within, key=lambda r: r["seconds"])
        chosen[name] = (pick["setting"], pick["seconds"], pick["error_deg"])
    return chosen


def fits(rows: list) -> dict:
    """Per task and setting family, :func:`tangentkit.bench.plots.fit_cost`: (slope, fixed seconds, raw log-log slope)."""
    from .plots import fit_cost

    out = {}
    groups = {
        "tangents mikktspace": [r for r in rows if r["task"] == "tangents" and r["setting"] == "mikktspace"],
        "tangents lengyel": [r for r in rows if r["task"] == "tangents" and r["setting"] == "lengyel"],
        "bake, texels (1x1)": [r for r in rows if r["task"] == "bake_size" and r["setting"] == "1x1"],
        "bake, texels x samples (uniform)": [r for r in rows if r["task"] == "bake_samples" and "x" in r["setting"]
                                            and not r["setting"].startswith(("auto", "reference"))],
    }
    for name, group in groups.items():
        if len(group) >= 3:
            out[name] = fit_cost([r["work"] for r in group], [r["seconds"] for r in group])
    return out


def _number(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_csv(path: Path, rows: list) -> None:
    from .._atomic import atomic_path

    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(COLUMNS)
    for r in rows:
        writer.writerow([_number(r[c]) for c in COLUMNS])
    with atomic_path(path) as temporary:
        Path(temporary).write_text(buffer.getvalue())


def table(rows: list) -> str:
    """The rows as aligned text, one block per task, only the columns that task fills."""
    lines = []
    for task in dict.fromkeys(r["task"] for r in rows):
        group = [r for r in rows if r["task"] == task]
        columns = [c for c in COLUMNS[1:] if any(r[c] not in (None, "") for r in group)]
        cells = [[_number(r[c]) for c in columns] for r in group]
        widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
        lines.append(f"## {task}")
        lines.append("  ".join(c.rjust(w) for c, w in zip(columns, widths)))
        lines += ["  ".join(v.rjust(w) for v, w in zip(row, widths)) for row in cells]
        lines.append("")
    return "\n".join(lines)


def write_plots(rows: list, out: Path) -> list:
    """Write error_vs_time.png and time_vs_work.png; returns their paths."""
    from ..io import write_image
    from .plots import PALETTE, Panel, Series, figure, fit_cost, fit_slope, pareto

    panels = []
    for task, column, label in (("tangents", "error_deg", "mean error deg"), ("bake_size", "error_deg", "mean error deg"),
                                ("bake_samples", "error_deg", "mean error deg"), ("ao", "ao_rms", "AO RMS")):
        group = [r for r in rows if r["task"] == task and r[column] is not None]
        if not group:
            continue
        panel = Panel(f"{task}: error vs time", "seconds", label)
        families = {}
        for r in group:
            family = r["setting"].split(" ")[0] if r["setting"].startswith("auto") else ("uniform" if task == "bake_samples" else r["setting"])
            if task == "bake_size" and not r["peer"]:
                family = "tangentkit"
            if task == "ao":
                family = "tangentkit"
            families.setdefault(family, []).append(r)
        for i, (family, members) in enumerate(families.items()):
            panel.series.append(Series(family, [r["seconds"] for r in members], [r[column] for r in members], PALETTE[i % len(PALETTE)]))
        front = pareto([r["seconds"] for r in group], [r[column] for r in group])
        panel.series.append(Series("pareto front", [group[i]["seconds"] for i in front], [group[i][column] for i in front], PALETTE[-1],
                                   line=True, marker=False))
        panels.append(panel)
    cost = []
    for task, setting_filter, xlabel in (
        ("tangents", None, "triangles"),
        ("bake_size", None, "texels"),
        ("bake_samples", None, "texels x samples"),
    ):
        group = [r for r in rows if r["task"] == task and not r["peer"] and r["work"] and not str(r["setting"]).startswith(("auto", "reference"))
                 and (task != "bake_size" or r["setting"] == "1x1")]
        if len(group) < 2:
            continue
        panel = Panel(f"{task}: time vs work", xlabel, "seconds")
        families = {}
        for r in group:
            families.setdefault(r["setting"] if task == "tangents" else "tangentkit", []).append(r)
        for i, (family, members) in enumerate(families.items()):
            work = np.array([r["work"] for r in members], float)
            seconds = np.array([r["seconds"] for r in members], float)
            panel.series.append(Series(f"{family}", work, seconds, PALETTE[i % len(PALETTE)]))
            if len(work) >= 3:
                slope, fixed, _ = fit_cost(work, seconds)
                _, intercept = fit_slope(work, np.maximum(seconds - fixed, 1e-12))
                line = np.geomspace(work.min(), work.max(), 24)
                panel.series.append(Series(f"fit: {fixed:.2g} s + slope {slope:.2f}", line, fixed + 10.0 ** (intercept + slope * np.log10(line)),
                                           PALETTE[i % len(PALETTE)], line=True, marker=False))
        cost.append(panel)
    written = []
    for name, group in (("error_vs_time.png", panels), ("time_vs_work.png", cost)):
        if group:
            write_image(out / name, figure(group, columns=2), bits=8)
            written.append(out / name)
    return written


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def _count_runs(s: Settings, asset: bool, blender: bool) -> int:
    if asset:
        counts = sum(1 for n in (1, 2, 4, 8) if 2 * n <= s.asset_reference) + sum(1 for n in (4, 8) if 2 * n <= s.asset_reference)
        return 1 + counts + 3
    runs = 2 * len(s.tangent_grids) + 4 + 1 + 2 * len(s.bake_sizes) - 1 + 2 + 1 + len(s.sample_counts) + len(s.auto_counts) + len(s.ao_rays)
    return runs + (3 if blender else 0)


@dataclass(frozen=True)
class BenchResult:
    rows: list
    files: list
    presets: dict
    fits: dict
    seconds: float
    summary_text: str


def run(high=None, low=None, *, quick: bool = False, out, size: int | None = None, peers: bool = True, progress: bool = False,
        settings: Settings | None = None) -> BenchResult:
    """Run the bench; write results.csv, the plots and summary.txt into ``out`` (made when missing).

    ``settings`` replaces :data:`QUICK` / :data:`FULL` (the tests run a tiny bench this way).
    """
    from .._atomic import atomic_path, make_folders
    from .._progress import progress as progress_bar
    from .peers import blender_python

    start = time.perf_counter()
    s = settings or (QUICK if quick else FULL)
    out = Path(out)
    make_folders(out)
    asset = high is not None
    blender = blender_python() if peers and not asset else None
    ctx: dict = {}
    rows: list = []
    with tempfile.TemporaryDirectory(prefix="tangentkit-bench-") as scratch:
        if asset:
            tasks = [task_asset(s, ctx, high, low, size or s.asset_size)]
        else:
            tasks = [task_tangents(s, ctx), task_unwrap(s, ctx), task_bake_size(s, ctx), task_bake_samples(s, ctx), task_ao(s, ctx)]
            if blender:
                tasks.append(task_blender(s, ctx, blender, Path(scratch)))
        with progress_bar(_count_runs(s, asset, bool(blender)), "bench", enabled=progress, unit="run") as bar:
            for task in tasks:
                for row in task:
                    rows.append(row)
                    bar.set_postfix_str(f"{row['task']} {row['setting']} {row['size']}")
                    bar.update(1)
    chosen, slopes = presets(rows), fits(rows)
    write_csv(out / "results.csv", rows)
    files = [out / "results.csv", *write_plots(rows, out)]
    text = [f"# tangentkit bench{' --quick' if quick else ''}, {time.strftime('%Y-%m-%d %H:%M %Z')}", f"machine: {machine()}",
            f"peers: Blender {'(' + blender + ')' if blender else 'not found'}", "", table(rows), "## fitted slopes (log seconds vs log work)"]
    text += [f"{name}: slope {slope:.3f} of the time above a fixed {fixed:.3g} s (log-log slope of the raw times {raw:.3f})"
             for name, (slope, fixed, raw) in slopes.items()]
    outside = [r for r in rows if r["task"] == "bake_size" and r["outside_embree"] is not None]
    if outside:
        text += ["", "## bake time outside Embree (1 - (build + embreex's raw time on the bake's rays) / (build + bake))"]
        text.append(", ".join(f"{r['size']}: {100 * r['outside_embree']:.1f}%" for r in outside))
        raw = next((r for r in rows if r["setting"] == "embreex raw"), None)
        stage = next((r for r in rows if r["setting"] == "tangentkit ray stage"), None)
        if raw and stage:
            text.append(f"ray stage at {stage['size']}: {stage['rays'] / stage['seconds'] / 1e6:.2f} Mrays/s against embreex's raw "
                        f"{raw['rays'] / raw['seconds'] / 1e6:.2f} Mrays/s ({100 * (1 - raw['seconds'] / stage['seconds']):.0f}% of the stage outside Embree)")
    if "smooth_auto" in ctx:
        text += ["", "## --auto 4x4 on the bumped torus (detail coarser than a texel): fraction of texels supersampled"]
        text.append(", ".join(f"{size}: {100 * f:.1f}%" for size, f in ctx["smooth_auto"].items()))
    if "auto" in ctx:
        text += ["", "## --auto against uniform supersampling (the two alternated; fastest of each)"]
        for (task, n), (fraction, auto_s, uniform_s, auto_error) in ctx["auto"].items():
            uniform = next((r for r in rows if r["task"] == task and r["setting"] == f"{n}x{n}"), None)
            versus = f", uniform {uniform['error_deg']:.4g} deg" if uniform else ""
            text.append(f"{task} {n}x{n}: {100 * fraction:.1f}% of texels supersampled; {auto_s:.3f} s against {uniform_s:.3f} s uniform "
                        f"({auto_s / uniform_s:.2f}x the time); error {auto_error:.4g} deg{versus}")
    text += ["", "## presets: cheapest bake_samples setting within 2x, 1.2x, 1.0x of the best error"]
    text += [f"{name}: {setting} ({seconds:.3f} s, {error:.4g} deg)" for name, (setting, seconds, error) in chosen.items()]
    summary_text = "\n".join(text) + "\n"
    with atomic_path(out / "summary.txt") as temporary:
        Path(temporary).write_text(summary_text)
    files.append(out / "summary.txt")
    return BenchResult(rows, files, chosen, slopes, time.perf_counter() - start, summary_text)
