"""Entry point of the ``tangentkit`` command: subcommands, and one-line errors with exit code 2."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings

# subcommand modules of tangentkit.cli; each has register(subparsers) that sets ``run`` on its parser
COMMANDS = ("demo", "tangents", "unwrap", "bake", "check", "render", "height2normal", "bump", "bench", "batch")


class _Help(argparse.ArgumentDefaultsHelpFormatter):
    """Show an option's default, except for required options, flags (off unless given) and those whose help
    explains what happens without them (default None)."""

    def _get_help_string(self, action):
        if action.required or action.default is None or action.nargs == 0:
            return action.help
        return super()._get_help_string(action)


class _Version(argparse.Action):
    """``--version``: looks the version up only when asked (importlib.metadata took 0.06 s of CPU of a
    parser build here; numba imports it too, so the commands that run no kernels gain it)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help="show the version and exit"):
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from .. import __version__

        sys.stdout.write(f"tangentkit {__version__}\n")  # where argparse's own version action writes
        parser.exit()


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        if kwargs.get("formatter_class") is argparse.ArgumentDefaultsHelpFormatter:
            kwargs["formatter_class"] = _Help
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # one line, exit code 2, no usage dump
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The ``tangentkit`` parser; with ``only`` (a name in COMMANDS), just that subcommand's parser, so a
    process imports the one subcommand module it runs (``tangentkit --help`` and a mistyped command still
    get the full list)."""
    parser = _Parser(
        prog="tangentkit",
        description="Tangent frames (MikkTSpace) and normal-map baking. Conventions: see the README.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--version", action=_Version)
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in (only,) if only in COMMANDS else COMMANDS:
        try:
            module = importlib.import_module(f".{name}", __package__)
        except ModuleNotFoundError as exc:
            if exc.name == f"{__package__}.{name}":
                continue  # subcommand not built yet
            raise
        module.register(subparsers)
    return parser


def _first_run_notice(command: str, args=None, *, standalone: bool = False) -> None:
    """Say once, before a long silent wait, that numba is compiling: when numba's disk cache has no entry
    yet for some kernel that ``command`` (with these ``args``) will run. In a ``standalone`` process of a
    command that runs kernels, first :func:`numba_as_a_command`.

    The tangents and rasterizer kernels are named one by one (a command compiles only the tangent method
    it uses); every other kernel module the command runs is scanned for its cached module-level kernels.
    """
    tangent_method = getattr(args, "method", None) if command == "tangents" else getattr(args, "tangents", None)
    if tangent_method in (None, "auto"):
        tangent_method = "mikktspace"  # what the library computes when the mesh brings no tangents
    # "module:kernel" names a kernel the command always runs: each must be cached. A bare module name
    # stands for kernels of which a run uses some (maps, presets): one of them cached means not a first run,
    # so a kernel that a user's runs never reach cannot make the notice appear on every run.
    tangents = ["_tangent_kernels:weld_rows", f"_tangent_kernels:{tangent_method}"]  # weld_rows: also the vertex normals
    shading = [*tangents, "_raster_kernels:rasterize", "_tangentspace_kernels:encode"]
    kernels = {
        "tangents": [*tangents, "_tangent_kernels:weld_corners"],
        "unwrap": ["_tangent_kernels:weld_rows", "_chart_kernels", "_overlap_kernels"],
        "bake": [*shading, "bake._kernels"],
        "check": [*shading, "bake._kernels"],
        "render": shading,
        "bump": [*shading, "bake._kernels"],
    }
    kernels["demo"] = [*kernels["check"], "bump"]
    kernels["bench"] = [*kernels["check"], "_tangent_kernels:lengyel", "_chart_kernels", "_overlap_kernels"]  # every stage, both tangent methods
    kernels["batch"] = kernels["bake"]  # its workers bake; the notice comes once, from the command's own process
    if command not in kernels:
        return  # height2normal and the like compile nothing: no numba import for them
    # the OBJ reader always runs its one kernel (PLY's runs for some files only, and compiles in seconds)
    inputs = [getattr(args, name, None) for name in ("high", "low", "cage", "input", "mesh")]
    inputs += list(getattr(args, "meshes", None) or ())
    if any(str(path).lower().endswith(".obj") for path in inputs if path is not None):
        kernels[command] = [*kernels[command], "io._obj_kernels:read"]
    if standalone and command != "batch":  # batch runs its kernels in its workers, which do this themselves
        numba_as_a_command()
    try:
        import importlib.util

        from numba.core.dispatcher import Dispatcher

        named, scanned = [], []
        for entry in kernels.get(command, ()):
            module_name, _, name = entry.partition(":")
            qualified = f"tangentkit.{module_name}"
            if importlib.util.find_spec(qualified) is None:
                continue  # a kernel module that does not exist (yet)
            module = importlib.import_module(qualified)
            if name:
                named.append(getattr(module, name))
            else:
                scanned += [
                    value
                    for value in vars(module).values()
                    if isinstance(value, Dispatcher) and value.__module__ == qualified and value.targetoptions.get("inline") != "always"
                ]  # inlined helpers are compiled into their callers, never on their own

        # numba's own cache files (private API, so any surprise means: say nothing)
        def has_cache(kernel):
            return kernel._cache.__class__.__name__ == "NullCache" or bool(kernel._cache._cache_file._load_index())

        cached = all(has_cache(kernel) for kernel in named) and (not scanned or any(has_cache(kernel) for kernel in scanned))
    except Exception:
        return
    if not cached:
        sys.stderr.write(f"tangentkit {command}: first run: compiling the numba kernels (about half a minute, once; cached afterwards)\n")


def numba_as_a_command() -> None:
    """numba set up for a process that runs only tangentkit's cached kernels (a command, a batch worker):
    numba imported without PyYAML and SciPy (:func:`_import_numba_without_yaml_or_scipy`),
    :func:`_cache_loads_without_refresh` (whose compiling path goes through :func:`_numba_without_blas`),
    :func:`_cached_code_without_bitcode`, :func:`_cached_environments_without_imports`,
    :func:`_runtime_from_the_cache`, :func:`_llvm_calls_without_events`."""
    if "numba" not in sys.modules:
        _import_numba_without_yaml_or_scipy()
    _cache_loads_without_refresh()
    _cached_code_without_bitcode()
    _cached_environments_without_imports()
    _runtime_from_the_cache()
    _llvm_calls_without_events()


def _runtime_from_the_cache() -> None:
    """Load numba's runtime helpers (NRT: reference counts, atomics) from object code cached beside
    tangentkit's kernels, instead of compiling them with LLVM in every process.

    numba builds and optimizes its small NRT module from IR at the first kernel load of every process:
    0.061-0.068 s in a fresh command process here, 0.025 s of it the module itself and the rest LLVM's
    optimization set-up, which loading object code does without. Here the first process compiles it with
    numba's own ``compile_nrt_functions``, its library told to keep its object code, and writes that
    (numba's own serialization of a library, as its kernel cache uses) to ``nrt-<key>.nbo`` in the
    directory numba caches tangentkit's kernels in (:func:`_runtime_cache_file`); the key is numba's and
    llvmlite's versions and numba's description of the code generator (target, CPU name and features, what
    numba's cache checks). Later processes load that. A file that is missing, unreadable or for another key
    means compiling as numba does (and writing it again). numba's private API: anything unexpected leaves
    numba's own path in place. Library callers never go through this."""
    try:
        import pickle

        from numba.core.runtime import nrtdynmod

        original = nrtdynmod.compile_nrt_functions
        create = nrtdynmod.create_nrt_module
    except Exception:
        return
    if getattr(original, "_tangentkit", False):
        return

    def create_keeping_object_code(ctx):  # what numba's compile_nrt_functions builds, its object code kept
        ir_module, library = create(ctx)
        library.enable_object_caching()
        return ir_module, library

    def compile_nrt_functions(ctx):
        try:
            path, key = _runtime_cache_file(ctx)
        except Exception:
            return original(ctx)
        try:
            with open(path, "rb") as file:
                stored_key, serialized = pickle.load(file)
            if stored_key == key:
                library = ctx.codegen().unserialize_library(serialized)
                library._tangentkit_cached = True
                return library
        except Exception:
            pass
        library = original(ctx)
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)  # a first run's first kernel is compiled before numba makes it
            temporary = f"{path}.{os.getpid()}.tmp"
            with open(temporary, "wb") as file:
                pickle.dump((key, library.serialize_using_object_code()), file)
            os.replace(temporary, path)
        except Exception:
            pass  # an unwritable cache folder: compiled again next time
        return library

    compile_nrt_functions._tangentkit = True
    nrtdynmod.create_nrt_module = create_keeping_object_code  # numba's compile_nrt_functions looks it up here
    nrtdynmod.compile_nrt_functions = compile_nrt_functions


def _runtime_cache_file(ctx=None) -> tuple[str, str]:
    """(path, key) of :func:`_runtime_from_the_cache`'s file for the code generator of ``ctx`` (default: numba's
    CPU target)."""
    import hashlib

    import llvmlite
    import numba

    from .. import _tangent_kernels  # every command that runs kernels runs these

    if ctx is None:
        from numba.core.registry import cpu_target

        ctx = cpu_target.target_context
    key = repr((numba.__version__, llvmlite.__version__, ctx.codegen().magic_tuple()))
    folder = _tangent_kernels.weld_rows._cache._cache_path  # where numba caches tangentkit's kernels
    return os.path.join(folder, f"nrt-{hashlib.sha256(key.encode()).hexdigest()[:16]}.nbo"), key


def _cached_environments_without_imports() -> None:
    """Spare a command process the import of numba's own array and string implementations when its kernels
    load from numba's cache.

    Each function compiled into a kernel has an environment: its module's globals, which only object-mode
    code reads, and its constants (exception details, dtypes), which nopython code reads. A cached kernel's
    environments are rebuilt at load by importing each one's module; for the numba implementations inlined
    into tangentkit's kernels (array allocation and methods, numbers, strings) that imports
    ``numba.np.arrayobj``, ``numba.np.arraymath``, ``numba.cpython.unicode`` and what they import, 0.03-0.06 s
    of a 0.5 s bake process here, for globals that no nopython kernel reads. So an environment of a numba
    module not imported yet gets its constants and a globals dict holding only the module's name (which
    numba's cache check reads); every other environment (tangentkit's modules, numba's imported ones) is
    rebuilt as numba does. A compilation later in the process imports those modules itself. numba's private
    API: anything unexpected leaves numba's own rebuild in place. Library callers never go through this."""
    try:
        from numba.core import environment

        original = environment._rebuild_env
    except Exception:
        return
    if not all(hasattr(environment, name) for name in ("Environment", "lookup_environment")) or getattr(original, "_tangentkit", False):
        return

    def rebuild(modname, consts, env_name):
        if not (isinstance(modname, str) and modname.startswith("numba.")) or modname in sys.modules:
            return original(modname, consts, env_name)
        env = environment.lookup_environment(env_name)
        if env is None:
            env = environment.Environment({"__name__": modname})
            env.consts[:] = consts
            env.env_name = env_name
            environment.Environment._memo[env_name] = env
        return env

    rebuild._tangentkit = True
    environment._rebuild_env = rebuild


def _numba_without_blas() -> None:
    """Spare a command process numba's BLAS probe: the first call of any numba kernel imports
    ``numba.np.arraymath``, which imports ``scipy.linalg`` whenever SciPy is installed (0.4 s here), to
    find a BLAS for ``np.dot`` and ``np.linalg``. No tangentkit kernel uses either, so while that module is
    imported, ``scipy.linalg.cython_blas`` reads as absent; SciPy itself stays importable afterwards.
    Library callers (who may compile their own kernels that need BLAS) never go through this. numba
    itself is imported first, without PyYAML where it would not read a config file with it, and without SciPy."""
    import importlib.util

    if "numba.np.arraymath" in sys.modules:
        return
    if "numba" not in sys.modules:
        _import_numba_without_yaml_or_scipy()
    if importlib.util.find_spec("scipy") is None:
        return
    probe = "scipy.linalg.cython_blas"
    saved = sys.modules.get(probe)
    sys.modules[probe] = None  # an import of it raises ImportError: numba records "no BLAS"
    try:
        importlib.import_module("numba.np.arraymath")
    except Exception:
        pass  # numba's own import errors surface at the first kernel call, with its message
    finally:
        if saved is None:
            del sys.modules[probe]
        else:
            sys.modules[probe] = saved


def _import_numba_without_yaml_or_scipy() -> None:
    """Import numba without PyYAML when there is no ``.numba_config.yaml`` in the working directory, and
    without SciPy.

    numba's config module imports ``yaml`` (0.025-0.035 s here) only to read that file, which it looks for
    in the working directory alone; without the file numba never uses yaml. numba's ``__init__`` imports
    ``scipy`` (0.015-0.028 s) only to check its version, when it is installed; the one use of SciPy a
    kernel load would make, the BLAS probe, :func:`_numba_without_blas` turns away. So while numba is
    imported both read as absent, and both stay importable afterwards. With the config file, numba reads
    it as always."""
    hidden = [name for name in ("yaml", "scipy") if name not in sys.modules]
    if os.path.exists(".numba_config.yaml") and "yaml" in hidden:
        hidden.remove("yaml")
    for name in hidden:
        sys.modules[name] = None
    try:
        import numba  # noqa: F401
    except Exception:
        pass  # numba's own import errors surface at the first kernel call, with its message
    finally:
        for name in hidden:
            del sys.modules[name]


def _cache_loads_without_refresh() -> None:
    """Spare a command process numba's registry refresh when its kernels load from the disk cache.

    numba's ``Cache.load_overload`` first refreshes the CPU target: it imports and installs every typing
    and lowering registry numba has (typed containers, random, linalg, datetime, jitclass, ...), and every
    later load installs them again: 0.38 s of CPU of a 2-triangle bake's 13 loads here, although a kernel
    rebuilt from its cached object code is never typed or lowered again.
    What such a kernel does need is numba's runtime (NRT) symbols, which ``rtsys.initialize`` provides.
    So a load first tries the cache with only that; when the cache has no entry (a first run, a new
    signature) or the load fails, numba's own ``load_overload`` runs: the full refresh, then numba
    compiles as always (its compiler refreshes the registries itself). Library callers never go through
    this. numba's private API, so anything unexpected leaves numba's own path in place."""
    try:
        from numba.core import caching
        from numba.core.runtime import rtsys

        original = caching.Cache.load_overload
    except Exception:
        return
    if getattr(original, "_tangentkit", False):
        return

    def load_overload(self, sig, target_context):
        try:
            rtsys.initialize(target_context)
            with self._guard_against_spurious_io_errors():
                data = self._load_overload(sig, target_context)
        except Exception:
            data = None
        if data is not None:
            return data
        _numba_without_blas()  # numba's own path refreshes its registries, which import numba.np.arraymath
        return original(self, sig, target_context)

    load_overload._tangentkit = True
    caching.Cache.load_overload = load_overload


def _cached_code_without_bitcode() -> None:
    """Spare a command process the LLVM bitcode that numba keeps beside each cached kernel's object code.

    A kernel loaded from numba's cache is its object code, run as it is, and a copy of its LLVM module in
    bitcode, which numba parses at once (about 8 ms a kernel here) only to list the symbols the object
    defines (6 ms more, walking the module) and to have it ready in case a later compilation links the
    kernel into another one. A command compiles nothing once its kernels are cached, so here the bitcode is
    parsed only when a compilation asks for the module (:meth:`_get_module_for_linking`), and the symbols
    are read from the object's own ELF symbol table (:func:`_elf_defined_symbols`; the same names). A 12
    kernel bake's loads: 0.16 s of their 0.18 s was these two. numba's private API: anything unexpected
    (another object format, a changed layout) takes numba's own path. Library callers never go through this."""
    try:
        import llvmlite.binding as ll
        from numba.core import codegen

        library_class = codegen.CPUCodeLibrary
        original_unserialize = library_class.__dict__["_unserialize"].__func__
        original_linking = library_class._get_module_for_linking
    except Exception:
        return
    if getattr(original_linking, "_tangentkit", False):
        return

    def _unserialize(cls, generator, state):
        name, kind, data = state
        try:
            if kind != "object":
                raise ValueError(kind)
            object_code, shared_bitcode = data
            symbols = _elf_defined_symbols(object_code)
        except Exception:
            return original_unserialize(cls, generator, state)
        self = generator.create_library(name)
        self.enable_object_caching()
        self._set_compiled_object(object_code)
        self._tangentkit_bitcode = shared_bitcode  # parsed if a compilation links this kernel into another
        self._finalize_final_module()
        self._codegen._engine._defined_symbols |= symbols
        return self

    def _get_module_for_linking(self):
        bitcode = self.__dict__.pop("_tangentkit_bitcode", None)
        if bitcode is not None and self._shared_module is None:
            self._shared_module = ll.parse_bitcode(bitcode)
        return original_linking(self)

    _get_module_for_linking._tangentkit = True
    library_class._unserialize = classmethod(_unserialize)
    library_class._get_module_for_linking = _get_module_for_linking


def _elf_defined_symbols(code: bytes) -> set:
    """The names of the functions and data an ELF64 little-endian relocatable object defines: its symbol
    table's entries with a section (not undefined, not absolute), other than section and file symbols."""
    import struct

    if code[:4] != b"\x7fELF" or code[4] != 2 or code[5] != 1:
        raise ValueError("not an ELF64 little-endian object")
    (section_table,) = struct.unpack_from("<Q", code, 0x28)
    entry_size, count = struct.unpack_from("<HH", code, 0x3A)
    if entry_size != 64:
        raise ValueError(f"unexpected ELF section header size {entry_size}")
    sections = [struct.unpack_from("<IIQQQQIIQQ", code, section_table + i * entry_size) for i in range(count)]
    names = set()
    for _, kind, _, _, offset, size, link, _, _, symbol_size in sections:
        if kind != 2:  # SHT_SYMTAB
            continue
        strings_offset, strings_size = sections[link][4], sections[link][5]
        strings = code[strings_offset : strings_offset + strings_size]
        for k in range(1, size // symbol_size):
            name, info, _, section, _, _ = struct.unpack_from("<IBBHQQ", code, offset + k * symbol_size)
            if name and section not in (0, 0xFFF1) and info & 0xF not in (3, 4):  # SHN_UNDEF, SHN_ABS; STT_SECTION, STT_FILE
                names.add(strings[name : strings.index(b"\0", name)].decode())
    if not names:  # e.g. a section table past e_shnum's 16 bits: let numba read the bitcode instead
        raise ValueError("no defined symbols found in the ELF symbol table")
    return names


def _llvm_calls_without_events() -> None:
    """Spare a command process numba's event callbacks around every llvmlite call.

    numba registers a pair of callbacks on llvmlite's library lock that report each LLVM call to numba's
    event system (``numba:llvm_lock``: compile-time statistics, for listeners that a command never
    installs); a cached kernel's load makes several hundred such calls, and the callbacks cost about as much
    as the calls themselves (a 2-triangle bake's kernel loads: 0.28-0.33 s with them, 0.13-0.14 s
    without). Only numba's own callbacks are removed; numba's private layout, so anything unexpected
    leaves them in place. Library callers never go through this."""
    try:
        from llvmlite.binding import ffi

        for acquire, release in list(ffi.lib._lock._cblist):
            if getattr(acquire, "__module__", "") == "numba.core.base":
                ffi.unregister_lock_callback(acquire, release)
    except Exception:
        return


def _one_line(command: str):
    """warnings.showwarning for the command line: ``tangentkit COMMAND: warning: message``, one line each, and
    each text once (the same file given twice, as high and low, warns once)."""
    seen = set()

    def show(message, category, filename, lineno, file=None, line=None):
        text = " ".join(str(message).split())
        if text not in seen:
            seen.add(text)
            sys.stderr.write(f"tangentkit {command}: warning: {text}\n")

    return show


@contextlib.contextmanager
def _warnings_as_lines(command: str):
    """Every warning of a command as one clean line; numpy's floating-point warnings and deprecations never.

    Options are range-checked before work starts and the library checks its results, so an overflow or
    an invalid value inside numpy is either handled where it happens or refused with a message; numpy's
    own ``RuntimeWarning`` (with a file path and a source line) would only be noise on stderr.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
        warnings.filterwarnings("ignore", category=ImportWarning)
        warnings.filterwarnings("ignore", category=RuntimeWarning, message=r"(overflow|invalid value|divide by zero|underflow) encountered")
        warnings.showwarning = _one_line(command)
        yield


@contextlib.contextmanager
def _native_messages_as_lines(command: str, outcome: list):
    """Messages that compiled libraries write straight to file descriptor 2 (libpng's ``libpng error: ...``)
    go to a scratch file while the command runs; Python's own stderr (tangentkit's lines, the progress bars)
    is moved to a copy of the real descriptor. If the command succeeds, each distinct captured line becomes
    one ``warning:`` line; if it fails, its error line (which carries the library's message) is the one line.
    """
    import os
    import tempfile

    try:
        sys.stderr.flush()
        real = os.dup(2)
    except (AttributeError, ValueError, OSError):  # no real stderr (embedded, captured): nothing to do
        yield
        return
    scratch = tempfile.TemporaryFile()
    original = sys.stderr
    os.dup2(scratch.fileno(), 2)
    sys.stderr = open(real, "w", buffering=1, encoding=getattr(original, "encoding", None) or "utf-8", errors="backslashreplace")
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(sys.stderr.fileno(), 2)
        sys.stderr.close()
        sys.stderr = original
        scratch.seek(0)
        captured = scratch.read().decode(errors="replace")
        scratch.close()
        if outcome and outcome[0] in (0, 1):
            seen = set()
            for line in (" ".join(line.split()) for line in captured.splitlines()):
                if line and line not in seen:
                    seen.add(line)
                    sys.stderr.write(f"tangentkit {command}: warning: {line}\n")


def _command_in(argv) -> str:
    """The subcommand named in ``argv`` (its first word that is one), or ``""``."""
    return next((word for word in argv if word in COMMANDS), "")


def entry() -> None:
    """The installed ``tangentkit`` command and ``python -m tangentkit``: :func:`main`, then the end of the
    process without the interpreter's teardown (module clean-up and its final garbage collection over all
    that numba, OpenImageIO and the command left alive: 0.2-0.4 s of CPU after a bake, seconds of wall
    clock on a loaded machine), since every output is written, renamed and closed by then. ``gc.freeze``
    would skip the collection alone, but then OpenImageIO's bindings report every object still alive as a
    leak on stderr. ``batch`` ends normally (its Dask cluster shuts down in atexit handlers), and so does a
    process under a profiler, debugger or coverage tool (``python -m cProfile -m tangentkit ...``), which
    reports at exit.

    Until the command starts its work, the process runs without the garbage collector: importing numpy,
    numba and the kernel modules makes hundreds of thousands of objects, none of them garbage, over which
    the collector ran about 260 times (one full pass), 35-60 ms of a small bake's process here. They are
    then frozen (``gc.freeze``: never traversed again) and collection resumes for what the command makes
    (:func:`_collect_from_here`). Not for ``batch`` or under a profiler, which end normally: frozen objects
    would outlive the interpreter's final collection."""
    global _COLLECTING_LATER
    import gc

    _blas_on_one_thread()
    ends_here = _command_in(sys.argv[1:]) != "batch" and not (sys.getprofile() or sys.gettrace())
    if ends_here:  # no collections over the imports' objects: until the command runs (_collect_from_here)
        gc.disable()
        _COLLECTING_LATER = True
    code = main()
    if not ends_here:
        raise SystemExit(code)  # batch, or a profiler, debugger or coverage tool that reports at exit
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe: nothing more can reach it
            pass
    os._exit(code)


def _blas_on_one_thread() -> None:
    """OpenBLAS (numpy's BLAS) on the calling thread alone, unless the user chose (``OPENBLAS_NUM_THREADS``).

    A command's BLAS calls are small (3 x 3 transforms of a mesh); its heavy work runs in numba and Embree
    on threads of its own. OpenBLAS starts a worker per core when numpy is imported, and each spins while
    it waits for work: on a scan's bake at 1024, perf put 10.5% of the process's CPU samples in
    ``blas_thread_server``, and 15 alternating pairs of whole processes measured its CPU time 0.936 ->
    0.839 s without them (wall clock the same here, where the second core was idle meanwhile; on a loaded
    machine, or beside other processes, that core is someone's). Set before numpy is imported (it reads the
    variable once); processes the command starts inherit it."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


_COLLECTING_LATER = False  # set by entry(): the garbage collector is off until the command runs


def _collect_from_here() -> None:
    """Collection back on for the command's own objects, everything made so far frozen (see :func:`entry`)."""
    global _COLLECTING_LATER
    if _COLLECTING_LATER:
        import gc

        _COLLECTING_LATER = False
        gc.freeze()
        gc.enable()


def main(argv=None, *, standalone: bool | None = None) -> int:
    """Run ``tangentkit`` with ``argv`` (default: ``sys.argv[1:]``); returns the exit code.

    ``standalone`` (default: True when ``argv`` is None, as for the installed command) installs the SIGINT /
    SIGTERM handling of ``tangentkit.cli._signals`` (exit 130 / 143, one line, no output left behind) and
    turns what compiled libraries write to file descriptor 2 into one-line warnings.
    """
    from .._errors import TangentkitError

    if standalone is None:
        standalone = argv is None
    signals = standalone
    command = _command_in(sys.argv[1:] if argv is None else argv)
    if signals:  # first of all, before any thread exists: every later thread inherits the blocked signals
        from . import _signals

        _signals.install(command or "tangentkit")
    parser = build_parser(command)
    args = parser.parse_args(argv)  # a usage error: one line and SystemExit(2), as argparse does
    if not getattr(args, "run", None):
        parser.print_help(sys.stderr)
        return 2
    from .. import _atomic

    outcome: list[int] = []
    native = _native_messages_as_lines(args.command, outcome) if standalone else contextlib.nullcontext()
    try:
        with native:
            _first_run_notice(args.command, args, standalone=standalone)
            try:
                with _warnings_as_lines(args.command), _atomic.transaction():
                    _collect_from_here()
                    outcome.append(int(args.run(args) or 0))
            except TangentkitError as exc:  # also from the transaction's renames, after the command returned 0
                sys.stderr.write(f"tangentkit {args.command}: error: {' '.join(str(exc).split())}\n")
                outcome[:] = [2]
            except OSError as exc:
                sys.stderr.write(f"tangentkit {args.command}: error: {exc.strerror or exc}: {exc.filename or ''}\n".rstrip() + "\n")
                outcome[:] = [2]
            except MemoryError:  # a size or density this machine cannot hold: the outputs are left as they were
                sys.stderr.write(
                    f"tangentkit {args.command}: error: out of memory (the machine cannot hold what these options ask for; "
                    "try a smaller --size, fewer --samples or maps, or tangentkit batch --tiles)\n"
                )
                outcome[:] = [2]
        return outcome[0]
    except KeyboardInterrupt:  # only without the signal handling (in-process callers)
        sys.stderr.write(f"tangentkit {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":
    entry()
