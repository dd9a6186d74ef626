"""``tangentkit bake HIGH LOW -o OUT [--maps normal,ao,...]``: bake maps of a high mesh into the low mesh's UV layout."""

from __future__ import annotations

import argparse
import contextlib
import sys
import warnings
from pathlib import Path

from ._shading_options import add_tangent_option, corner_tangents_for
from ._types import MAX_IMAGE_SIZE, count, distance, input_file, number

# upper bounds of the counts (each stated in its help)
MAX_SAMPLES = 16  # per texel and axis: 256 rays a texel
MAX_RAYS = 4096  # further rays per sample of ao, bent and thickness
MAX_PADDING = 1024  # texels
MAX_THREADS = 1024

# --preset: samples per axis and --auto, from the front `tangentkit bench` measured (README, "Results"): the
# cheapest setting within 2x (preview), 1.2x (production) and 1.0x (hero) of the best error it measured
PRESETS = {
    "preview": {"samples": 7, "auto": True},
    "production": {"samples": 8, "auto": True},
    "hero": {"samples": 8, "auto": False},
}
AUTO_SAMPLES = 4  # --auto without --samples


def sampling(args) -> tuple[int, bool]:
    """(samples per axis, adaptive) from --samples, --auto and --preset; a preset excludes the other two."""
    from .._errors import OptionError

    if args.preset is not None:
        given = [option for option, value in (("--samples", args.samples), ("--auto", args.auto or None)) if value is not None]
        if given:
            raise OptionError(f"--preset {args.preset} sets the samples and --auto itself; drop {' and '.join(given)} or the preset")
        return PRESETS[args.preset]["samples"], PRESETS[args.preset]["auto"]
    if args.auto:
        return args.samples or AUTO_SAMPLES, True
    return args.samples or 1, False


def map_names(text: str) -> tuple[str, ...]:
    """``--maps``: comma-separated names of known maps."""
    from ..bake import MAPS

    names = tuple(name.strip() for name in text.split(",") if name.strip())
    unknown = [name for name in names if name not in MAPS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"unknown map {unknown[0]!r}; known maps: {', '.join(MAPS)}" if unknown else f"names no map; known maps: {', '.join(MAPS)}")
    if len(set(names)) != len(names):
        raise argparse.ArgumentTypeError(f"names a map twice, got {text!r}")
    return names


def output_paths(output: Path, maps: tuple[str, ...]) -> dict:
    """The file of each map: ``{map}`` in OUTPUT is the pattern for every map; otherwise the first map is
    OUTPUT and every other one ``<stem>_<map><ext>`` beside it."""
    if "{map}" in str(output):
        return {name: Path(str(output).replace("{map}", name)) for name in maps}
    return {name: output if i == 0 else output.with_name(f"{output.stem}_{name}{output.suffix}") for i, name in enumerate(maps)}


def register(subparsers) -> None:
    from .._axes import AXES
    from ..bake import DEFAULT_PADDING, MAPS

    parser = subparsers.add_parser(
        "bake",
        help="bake a high-poly mesh's normals (and AO, height, ...) into maps of a low-poly mesh with UVs",
        description=(
            "Bake maps of HIGH into LOW's UV layout from one pass of rays: the normal map encoded in LOW's "
            "MikkTSpace tangent frames (or in object space), and with --maps any of "
            f"{', '.join(MAPS)}. Rays start FRONT outside the low surface and run back "
            "through it for at most FRONT + REAR; the first high-poly hit is taken."
        ),
    )
    gap = (
        "default: 1.5 x the 99th percentile of how far HIGH lies {side} LOW along the rays, probed within 10%% of "
        "LOW's bounding-box diagonal, at least 0.5%% of that diagonal"
    )
    parser.add_argument("high", type=input_file, help="high-poly mesh (OBJ, PLY, glTF, GLB)")
    parser.add_argument("low", type=input_file, help="low-poly mesh with UVs (OBJ, PLY, glTF, GLB)")
    parser.add_argument(
        "-o", "--output", type=Path, required=True,
        help="map to write: .png, .tif (8/16 bit), .tga, .jpg (8 bit) or .exr (float); with several --maps, {map} in it is replaced by each "
        "map's name, else maps after the first are written as <stem>_<map><ext> (required)",
    )
    parser.add_argument("--maps", type=map_names, default=("normal",), help=f"comma-separated maps to bake, of {', '.join(MAPS)} (default: normal)")
    parser.add_argument("--size", type=count(1, MAX_IMAGE_SIZE), required=True, help=f"map width and height, texels (1 to {MAX_IMAGE_SIZE}; required)")
    parser.add_argument(
        "--samples", type=count(1, MAX_SAMPLES), default=None,
        help=f"samples per texel and axis, samples^2 rays per texel (1 to {MAX_SAMPLES}; default: 1, with --auto {AUTO_SAMPLES})",
    )
    parser.add_argument(
        "--auto", action="store_true",
        help="supersample only the texels with detail finer than a texel: a one-sample pass, then --samples^2 rays where it aliases "
        "(a texel's normal bends from its neighbours' mean by over 1 degree and over half the slope around it; and one texel "
        "around those), one ray elsewhere (default: off)",
    )
    parser.add_argument(
        "--preset", choices=tuple(PRESETS), default=None,
        help="samples and --auto from the front `tangentkit bench` measured: "
        + ", ".join(f"{name} = {p['samples']}x{p['samples']}{' --auto' if p['auto'] else ''}" for name, p in PRESETS.items())
        + " (default: none; excludes --samples and --auto)",
    )
    parser.add_argument("--front", type=distance, default=None, help="ray start outside the low surface, mesh units, >= 0 (" + gap.format(side="outside") + ")")
    parser.add_argument("--rear", type=distance, default=None, help="ray reach inside the low surface, mesh units, >= 0 (" + gap.format(side="inside") + ")")
    parser.add_argument(
        "--cage", type=input_file, default=None,
        help="cage mesh with LOW's topology: rays run from the cage through the low surface (default: none, rays start FRONT outside LOW)",
    )
    parser.add_argument("--space", choices=("tangent", "object"), default="tangent", help="tangent-space (see --tangents) or object-space map (default: tangent)")
    parser.add_argument("--y", choices=("+", "-"), default="+", help="green channel: + is OpenGL/glTF/Blender, - is DirectX (default: +)")
    parser.add_argument(
        "--padding", type=count(0, MAX_PADDING), default=DEFAULT_PADDING,
        help=f"texels to grow each UV chart by (0 to {MAX_PADDING}; default: {DEFAULT_PADDING}, enough for mip level 3)",
    )
    parser.add_argument("--bits", type=int, choices=(8, 16), default=None, help="bit depth of PNG and TIFF maps, bits per channel (default: 16; TGA and JPEG are 8 bit, EXR is float)")
    parser.add_argument(
        "--glb", type=Path, default=None,
        help="also write LOW with its tangents, the normal map as normalTexture and, with ao among --maps, the AO map as "
        "occlusionTexture, with color the colour map as baseColorTexture (.glb; default: not written). A glTF/GLB LOW is "
        "written as its own file (nodes, materials, skins, animations kept) with the bake's frames as TANGENT and the "
        "maps in its materials",
    )
    parser.add_argument(
        "--groups", choices=("auto", "on", "off"), default="auto",
        help="bake groups: LOW parts named X_low bake only against HIGH parts named X_high (also X_high_1, ...), the "
        "other parts against everything; auto: wherever such names pair (none pairing: no groups); on: the same, "
        "and no pair at all is an error; off: everything against everything (default: auto)",
    )
    parser.add_argument(
        "--high-axes", choices=tuple(AXES), default="as-is",
        help="turn HIGH 90 degrees about x before baking, for files exported with different up axes (Blender's OBJ "
        "and glTF are y-up, its PLY z-up); the maps and --glb keep LOW's axes; a bake that misses 2%% or more of "
        "its texels and lines up after a turn says which (default: as-is)",
    )
    parser.add_argument("--miss-map", type=Path, default=None, help="also write a mask image: 1 where a texel's rays all missed (default: not written)")
    parser.add_argument(
        "--rays", type=count(1, MAX_RAYS), default=64,
        help=f"further rays per sample of ao, bent and thickness (1 to {MAX_RAYS}; default: 64)",
    )
    parser.add_argument("--max-distance", type=distance, default=None, help="longest occluder distance of ao and bent, mesh units, >= 0 (default: unlimited)")
    parser.add_argument("--cone", type=number(0.0, 90.0), default=90.0, help="half-angle of thickness's cone about the inward normal, degrees, 0 to 90 (default: 90, the hemisphere)")
    parser.add_argument("--threads", type=count(1, MAX_THREADS), default=None, help=f"threads to cast with (1 to {MAX_THREADS}; default: all cores)")
    add_tangent_option(parser, say_default=True)
    parser.set_defaults(run=run)


def run(args) -> int:
    import json
    import os
    from concurrent.futures import ThreadPoolExecutor

    import numpy as np

    from .._errors import FileFormatError, OptionError
    from .. import _progress
    from ..bake import AxesWarning, BakeWarning, bake, corner_mesh
    from ..bake.api import EmptyMapWarning
    from ..io import IMAGE_FORMATS, _suffix, atomic_path, image_bits, load, save, write_image

    # check every output before the (long) bake
    samples, adaptive = sampling(args)
    maps = tuple(args.maps)
    paths = output_paths(args.output, maps)
    for path in paths.values():
        image_bits(path, None if path.suffix.lower() == ".exr" else args.bits)  # the format, and --bits it can hold
    if args.miss_map is not None:
        _suffix(args.miss_map, IMAGE_FORMATS, "image")
    if args.glb is not None:
        _suffix(args.glb, (".glb", ".gltf"), "glTF")
        if "normal" not in maps:
            raise OptionError(f"--glb needs the normal map among --maps, got {','.join(maps)}")
        if args.space != "tangent":
            raise OptionError("--glb needs a tangent-space map (glTF normal textures are tangent space), got --space object")
    scaled = {name: paths[name].with_suffix(".json") for name in maps if _has_scale(name) and paths[name].suffix.lower() != ".exr"}
    labelled = [(f"the {name} map", path) for name, path in paths.items()]
    labelled += [(f"the {name} map's scale", path) for name, path in scaled.items()]
    labelled += [(option, path) for option, path in (("--miss-map", args.miss_map), ("--glb", args.glb)) if path is not None]
    seen = {}
    for label, path in labelled:
        key = path.resolve()
        if key in seen:
            raise OptionError(f"{seen[key]} and {label} would both write {path}; give each its own file (-o with {{map}} names one per map)")
        seen[key] = label
    outputs = [path for _, path in labelled]
    for path in outputs:
        if not (path.parent if str(path.parent) else Path(".")).is_dir():
            raise FileFormatError(f"cannot write {path}: folder {path.parent} does not exist")
        if path.is_dir():
            raise FileFormatError(f"cannot write {path}: it is a folder")

    low = load(args.low)
    if low.uvs is None:
        raise FileFormatError(f"{args.low}: the low mesh has no UVs; unwrap it first (tangentkit unwrap {args.low} -o LOW_UV.glb)")
    high = load(args.high)
    cage = load(args.cage) if args.cage is not None else None

    _import_writers_meanwhile()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if adaptive:
            from ..bake.adaptive import bake_adaptive

            baker = bake_adaptive
        else:
            baker = bake
        baked = baker(
            high,
            low,
            maps=maps,
            size=args.size,
            samples=samples,
            front=args.front,
            rear=args.rear,
            cage=cage,
            space=args.space,
            y=args.y,
            padding=args.padding,
            tangents=corner_tangents_for(low, args.tangents, args.space),
            rays=args.rays,
            max_distance=args.max_distance,
            cone=args.cone,
            groups=args.groups,
            high_axes=args.high_axes,
            threads=args.threads,
            progress=_progress.wanted(),
            tiles=getattr(args, "tiles", 1),  # set by tangentkit batch for a tiled job
            executor=getattr(args, "executor", None),
        )
    result = baked.result if adaptive else baked
    fix = next((w.message.fix for w in caught if issubclass(w.category, AxesWarning)), None)  # --auto: once a pass
    turned = f"only when turned {fix} (exported with different up axes?): try --high-axes {fix}"
    if result.texels == 0:  # nothing to write but the background: the library's warning says where the UVs are
        empty = next((w.message.where for w in caught if isinstance(w.message, EmptyMapWarning)), "no texel lies in its UV charts")
        raise OptionError(f"{args.low.name}: {empty}; nothing written")
    if result.miss_ratio > 0.5:
        raise OptionError(
            f"{100 * result.miss_ratio:.1f}% of the {result.texels} texels missed {args.high.name}: "
            + (f"it lines up with {args.low.name} {turned}" if fix else
               f"do the meshes overlap in space? (front {result.front:.4g}, rear {result.rear:.4g}; try larger --front/--rear)")
            + "; nothing written"
        )
    texts = [str(w.message) for w in caught if not (issubclass(w.category, BakeWarning) and "missed" in str(w.message))]
    if fix:  # the library's words name high_axes=; here, the option
        texts.append(f"{100 * result.miss_ratio:.1f}% of the texels missed {args.high.name}, which lines up with {args.low.name} {turned}")
    for text in dict.fromkeys(texts):
        sys.stderr.write(f"tangentkit bake: warning: {text}\n")  # once each: --auto's two passes raise the same ones

    writes = []  # (temporary path -> None): run together, since OpenImageIO encodes without holding the GIL
    for name, path in paths.items():
        exr = path.suffix.lower() == ".exr"
        image = result.maps[name] if exr else result.file_image(name)
        space = result.color_spaces.get(name, "linear")  # the color map of an sRGB source stays sRGB, and its file says so
        writes.append((path, lambda target, image=image, exr=exr, space=space: write_image(target, image, bits=None if exr else args.bits, color_space=space)))
        if name in scaled:  # what an 8/16-bit file's values mean
            text = json.dumps({"map": name, "image": path.name, "scale": result.scales[name]}, indent=2) + "\n"
            writes.append((scaled[name], lambda target, text=text: target.write_text(text)))
    if args.miss_map is not None:
        bits = None if args.miss_map.suffix.lower() == ".exr" else 8
        writes.append((args.miss_map, lambda target: write_image(target, result.miss_mask.astype(np.float32), bits=bits)))
    if args.glb is not None:
        texture = result.maps["normal"].copy()
        if args.y == "-":  # glTF normal textures are +Y
            texture[..., 1] = 1.0 - texture[..., 1]
        occlusion = result.maps["ao"] if "ao" in maps else None  # glTF's occlusionTexture: 1 = open, as the ao map
        base_color = _base_color(result) if "color" in maps else None
        if Path(args.low).suffix.lower() in (".glb", ".gltf"):  # the low's own file, with the bake's frames and maps
            writes.append((args.glb, lambda target: _into_low_gltf(args, low, result.tangents, target, texture, occlusion, base_color)))
        else:
            writes.append((args.glb, lambda target: save(corner_mesh(low, result.tangents), target, normal_map=texture, occlusion=occlusion, base_color=base_color)))
    with contextlib.ExitStack() as stack:  # every output appears together, or none
        targets = [stack.enter_context(atomic_path(path)) for path, _ in writes]
        with ThreadPoolExecutor(max_workers=min(len(writes), os.cpu_count() or 1)) as pool:
            futures = [pool.submit(write, target) for target, (_, write) in zip(targets, writes)]
        for future in futures:
            future.result()  # the first failure, after every write has stopped; the stack removes the temporaries
    written = ", ".join(str(p) for p in outputs)
    print(f"{baked.summary()} -> {written}")
    return 0


def _into_low_gltf(args, low, tangents, target, normal_map, occlusion, base_color) -> None:
    """--glb of a glTF low: its own document (nodes, materials, skins, animations kept) with TANGENT the bake's
    frames and the maps in its materials (tangentkit.io._gltf_tangents)."""
    from ..io import gltf_textures
    from ..io._gltf_tangents import add_tangents

    low = low if low.normals is not None else low.with_normals()  # the normals the bake used
    add_tangents(Path(args.low), target, binary=Path(args.glb).suffix.lower() == ".glb", baked=(low, tangents),
                 textures=gltf_textures(normal_map, base_color, occlusion))


def _import_writers_meanwhile() -> None:
    """Import OpenImageIO (0.05 s here) on a thread of its own while the bake runs, for the writes that follow
    it: the bake's threads spend their time in compiled code without the GIL, so the import overlaps them
    instead of delaying the first write. A failed import is left for the write to report."""
    import threading

    def load():
        try:
            import OpenImageIO  # noqa: F401
        except Exception:
            pass

    threading.Thread(target=load, name="tangentkit-import-writers", daemon=True).start()


def _base_color(result):
    """The colour map as glTF's baseColorTexture wants it (:func:`tangentkit._srgb.base_color`), float32."""
    import numpy as np

    from .. import _srgb

    return _srgb.base_color(result.maps["color"], result.color_spaces.get("color", "linear")).astype(np.float32)


def _has_scale(name: str) -> bool:
    """Whether map ``name``'s 8/16-bit file needs a scale to be read back (written to a JSON beside it)."""
    from ..bake.api import _map_classes

    return hasattr(_map_classes((name,))[0], "to_file") and hasattr(_map_classes((name,))[0], "file_scale")
