"""How the chapter 9 mapper's compiled kernels run: ahead of time, or by numba's JIT (issue 21).

The kernels of :mod:`~thesis_lib.mapping.bayes.search_kernels` and
:mod:`~thesis_lib.mapping.bayes.map_kernels` are numba functions. Run by numba's JIT, every
process that maps pays numba's import and its compiler's start-up (about 0.7 s on the
project's 2-core machine, even with every kernel in numba's cache), more than the whole
map takes. So ``make setup`` also compiles them ahead of time (:func:`build`, numba's
``pycc``) into one extension module, ``__pycache__/thesis_bayes_kernels.*.so`` beside this
file (machine-made, ignored by git and DVC), which a process loads in milliseconds without
importing numba.

Both ways run the same machine code semantics: the ahead-of-time module is compiled from the
same numba functions with the same options (``cache=True``, ``error_model`` as declared, no
``fastmath``, no ``parallel``), for the generic x86-64 (or the machine's generic) CPU; the
JIT compiles for the host CPU, which without ``fastmath`` may vectorise but not reorder or
fuse floating-point operations, so the results are the same bit for bit
(``tests/test_compiled.py`` compares whole maps).

Which way is chosen once per process, by the environment variable ``THESIS_KERNELS``:

- ``auto`` (the default): the ahead-of-time module when it is there and was built from the
  sources as they are now (:func:`stamp`: the kernel sources, the modules whose constants
  they compile in, numba's and Python's versions); otherwise numba's JIT, with one line on
  standard error when a module is there but out of date;
- ``aot``: the ahead-of-time module, or an error saying how to build it;
- ``jit``: numba's JIT (what :func:`build` itself runs under).

Kernel modules declare their functions with :func:`jit` (called only from other kernels)
and :func:`export` (the entry points Python calls). Under the ahead-of-time module an
:func:`export` is the module's function, and a :func:`jit` function is compiled by numba's
JIT only if Python calls it directly (the tests do), on that first call.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import platform
import re
import shutil
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

ENV = "THESIS_KERNELS"
MODES = ("auto", "aot", "jit")
MODULE = "thesis_bayes_kernels"
LOG_FACTORIAL = "thesis_bayes_log_factorial.npy"  # scipy's gammaln(n + 1), n < 65536
LOG_FACTORIAL_SIZE = 65536
TABLES = "thesis_bayes_tables"  # folder of :func:`cached_table`'s tables
HERE = Path(__file__).resolve().parent
CACHE = HERE / "__pycache__"
_PACKAGE = HERE.parent.parent  # thesis_lib/
# what the machine code depends on: the kernels, this file, and the modules whose values
# the kernels compile in as constants
SOURCES = ("mapping/bayes/search_kernels.py", "mapping/bayes/map_kernels.py",
           "mapping/bayes/bounds.py", "mapping/bayes/compiled.py", "mapping/grid.py",
           "sonar/model.py", "geometry.py")
BUILD_HINT = "run `make setup` or `python -m thesis_lib.mapping.warmup` to build it"


def _mode() -> str:
    mode = os.environ.get(ENV, "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise RuntimeError(f"environment variable {ENV}={os.environ[ENV]!r}: expected one of "
                           f"{', '.join(MODES)}")
    return mode


def _version_of(package: str, file: str, pattern: str) -> str:
    """A package's version, read from its own file without importing the package (nor
    ``importlib.metadata``, which costs more than the map's own imports)."""
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        return "none"
    text = (Path(spec.origin).parent / file).read_text()
    found = re.search(pattern, text)
    return found.group(1) if found else hashlib.sha256(text.encode()).hexdigest()


def _numba_version() -> str:
    return _version_of("numba", "_version.py", r'"version":\s*"([^"]+)"')


def stamp() -> dict:
    """What the ahead-of-time module must have been built from to be used now."""
    digest = hashlib.sha256()
    for rel in SOURCES:
        digest.update(rel.encode() + b"\0" + (_PACKAGE / rel).read_bytes() + b"\0")
    return {"sources": digest.hexdigest(), "numba": _numba_version(),
            "llvmlite": _version_of("llvmlite", "_version.py",
                                    r"version_version\s*=\s*['\"]([^'\"]+)"),
            "numpy": np.__version__,
            "scipy": _version_of("scipy", "version.py", r"(?m)^version\s*=\s*['\"]([^'\"]+)"),
            "python": sys.version.split()[0], "machine": platform.machine()}


@functools.cache
def _sources_digest() -> str:
    """:func:`stamp`'s digest of the sources, once per process (:func:`cached_table`'s
    tables are keyed by it, so a process still running older kernels never shares them)."""
    return stamp()["sources"]


def module_path() -> Path:
    """Where :func:`build` writes the extension module (``__pycache__`` beside this file)."""
    return CACHE / (MODULE + importlib.machinery.EXTENSION_SUFFIXES[0])


def _stamp_path() -> Path:
    return CACHE / (MODULE + ".json")


def _load_aot(mode: str):
    """The ahead-of-time module if it is there and current, else None (``auto``)."""
    path, stamp_path = module_path(), _stamp_path()
    if not (path.exists() and stamp_path.exists() and (CACHE / LOG_FACTORIAL).exists()):
        if mode == "aot":
            raise RuntimeError(f"{ENV}=aot: no ahead-of-time kernels at {path}; {BUILD_HINT}")
        return None
    try:
        built = json.loads(stamp_path.read_text())
    except ValueError:
        built = {}
    if not isinstance(built, dict) or built.get("built_from") != stamp():
        message = (f"the ahead-of-time kernels at {path} were built from other sources; "
                   f"{BUILD_HINT}")
        if mode == "aot":
            raise RuntimeError(f"{ENV}=aot: {message}")
        print(f"thesis: {message} (numba's JIT runs meanwhile)", file=sys.stderr)
        return None
    try:
        spec = importlib.util.spec_from_file_location(MODULE, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        module.SIGNATURES = dict(built["signatures"])
    except (ImportError, OSError, KeyError, TypeError, ValueError) as exc:
        message = f"the ahead-of-time kernels at {path} could not be loaded ({exc}); {BUILD_HINT}"
        if mode == "aot":
            raise RuntimeError(f"{ENV}=aot: {message}") from exc
        print(f"thesis: {message} (numba's JIT runs meanwhile)", file=sys.stderr)
        return None
    return module


MODE = _mode()
AOT = None if MODE == "jit" else _load_aot(MODE)
_EXPORTS: list[tuple[str, str, object]] = []  # (module, name, dispatcher), under the JIT
_DEFERRED: list[_Deferred] = []


def _symbol(module: str, name: str) -> str:
    return module.rsplit(".", 1)[-1] + "__" + name


class _Deferred:
    """A :func:`jit` function under the ahead-of-time module: numba compiles it (and every
    other deferred kernel, which it may call) only if Python calls it."""

    def __init__(self, fn, options):
        self.fn, self.options, self.dispatcher = fn, options, None
        self.__name__, self.__doc__, self.__module__ = fn.__name__, fn.__doc__, fn.__module__

    def __call__(self, *args):
        if self.dispatcher is None:
            _materialise()
        return self.dispatcher(*args)


_MATERIALISING = threading.Lock()  # the mapper may reach the JIT from two threads


def _materialise() -> None:
    with _MATERIALISING:
        _materialise_unlocked()


def _materialise_unlocked() -> None:
    import numba

    for d in _DEFERRED:
        if d.dispatcher is None:
            d.dispatcher = numba.njit(**d.options)(d.fn)
    modules = {d.__module__ for d in _DEFERRED}
    for name in modules:  # kernels find each other as globals of their modules
        namespace = vars(sys.modules[name])
        for key, value in list(namespace.items()):
            if isinstance(value, _Deferred):
                namespace[key] = value.dispatcher


def jit(**options):
    """Decorator of a kernel called only from other kernels: ``numba.njit(cache=True,
    **options)``, deferred (see :class:`_Deferred`) under the ahead-of-time module."""
    options = {"cache": True, **options}

    def decorate(fn):
        if AOT is None:
            import numba

            return numba.njit(**options)(fn)
        deferred = _Deferred(fn, options)
        _DEFERRED.append(deferred)
        return deferred

    return decorate


_SCALARS = {"float64": (float, int, np.floating, np.integer), "int64": (int, np.integer),
            "bool": (bool, np.bool_)}


class _Exported:
    """An :func:`export` kernel under the ahead-of-time module: a call whose arguments have
    the exported signature's types (C-contiguous, writeable arrays of its dtypes and
    dimensions; scalars of its kinds) runs the ahead-of-time function; any other call runs
    numba's JIT on the same function, as it would without the module (the module's own
    entry points do not check, and would misread such arrays)."""

    def __init__(self, fn, options, compiled_fn, signature):
        self.fn, self.options, self.compiled_fn, self.dispatcher = fn, options, compiled_fn, None
        self.__name__, self.__doc__, self.__module__ = fn.__name__, fn.__doc__, fn.__module__
        self.checks = tuple((True, np.dtype(dtype), ndim) if kind == "array"
                            else (False, _SCALARS[dtype], 0) for kind, dtype, ndim in signature)

    def accepts(self, args) -> bool:
        """Whether ``args`` have the exported signature's types."""
        if len(args) != len(self.checks):
            return False
        for a, (array, kind, ndim) in zip(args, self.checks, strict=True):
            if array:
                if not (type(a) is np.ndarray and a.dtype == kind and a.ndim == ndim
                        and a.flags.c_contiguous and a.flags.writeable):
                    return False
            elif not isinstance(a, kind):
                return False
        return True

    def __call__(self, *args):
        if self.accepts(args):
            return self.compiled_fn(*args)
        if self.dispatcher is None:
            with _MATERIALISING:
                if self.dispatcher is None:
                    _materialise_unlocked()
                    import numba

                    self.dispatcher = numba.njit(**self.options)(self.fn)
        return self.dispatcher(*args)


def _signature_spec(sig) -> list[list]:
    """A numba signature's arguments as ``[kind, dtype, ndim]`` (kind array or scalar)."""
    import numba

    spec = []
    for t in sig.args:
        if isinstance(t, numba.types.Array) and t.layout == "C" and t.mutable:
            spec.append(["array", str(t.dtype), t.ndim])
        elif str(t) in _SCALARS:
            spec.append(["scalar", str(t), 0])
        else:
            raise RuntimeError(f"an exported kernel's argument type {t} is not supported")
    return spec


def export(**options):
    """Decorator of a kernel that Python calls: under the ahead-of-time module an
    :class:`_Exported`, else ``numba.njit(cache=True, **options)``. An entry point has one
    signature (its callers pass float64 / int64 / bool C arrays and scalars)."""
    options = {"cache": True, "nogil": True, **options}

    def decorate(fn):
        if AOT is not None:
            symbol = _symbol(fn.__module__, fn.__name__)
            return _Exported(fn, options, getattr(AOT, symbol), AOT.SIGNATURES[symbol])
        import numba

        dispatcher = numba.njit(**options)(fn)
        _EXPORTS.append((fn.__module__, fn.__name__, dispatcher))
        return dispatcher

    return decorate


def _log_factorial_table() -> np.ndarray | None:
    global _TABLE
    if _TABLE is None and AOT is not None:
        _TABLE = np.load(CACHE / LOG_FACTORIAL)
    return _TABLE


_TABLE: np.ndarray | None = None


def log_factorial(n):
    """``log(n!)``, exactly ``scipy.special.gammaln(n + 1)`` (float64, n a non-negative int or
    int array): from the table :func:`build` wrote with that function when the
    ahead-of-time module is in use (importing ``scipy.special`` costs a command-line map
    about 0.2 s), else from SciPy."""
    table = _log_factorial_table()
    arr = np.asarray(n)
    if (table is not None and arr.dtype.kind in "iu"
            and (arr.size == 0 or (arr.min() >= 0 and arr.max() < len(table)))):
        return table[arr]
    from scipy.special import gammaln

    return gammaln(arr + 1)


def cached_table(kind: str, key: str, compute) -> np.ndarray:
    """``compute()``, an array that depends only on ``key`` and the sources of :func:`stamp`
    (``bounds.edge_reach_table``: the 8.4 edge model tabulated for one sensor model),
    kept on disk beside the ahead-of-time module while that is in use, so that a later
    process need not import the SciPy functions it is computed with. Written atomically
    (parallel pipeline workers may race); :func:`build` clears the folder. Under the JIT,
    just ``compute()``.
    """
    if AOT is None:
        return compute()
    digest = hashlib.sha256(f"{_sources_digest()}\0{key}".encode()).hexdigest()[:32]
    path = CACHE / TABLES / f"{kind}-{digest}.npy"
    try:
        return np.load(path)
    except (OSError, ValueError):
        pass
    table = np.asarray(compute())
    try:
        path.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npy.tmp")
        with os.fdopen(fd, "wb") as fh:
            np.save(fh, table)
        os.replace(tmp, path)
    except OSError:  # a read-only install: compute it each time
        pass
    return table


def build(out_dir: Path | None = None) -> Path:
    """Compile every exported kernel ahead of time into the extension module and its stamp.

    Runs under the JIT (``THESIS_KERNELS=jit``) after every exported kernel has been called
    once (``thesis_lib.mapping.warmup.build_ahead_of_time`` maps a short simulated run
    first), so that each has been compiled for the one signature the mapper calls it with;
    that signature is exported. The module is written to a temporary folder and moved into
    place, so a failed build leaves any earlier module as it was. Returns the module's path.
    """
    if AOT is not None or MODE != "jit":
        raise RuntimeError(f"build() runs under {ENV}=jit (python -m thesis_lib.mapping.warmup "
                           "runs it in its own process)")
    from numba.pycc import CC

    out_dir = Path(out_dir) if out_dir is not None else CACHE
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="thesis-aot-", dir=out_dir) as tmp:
        cc = CC(MODULE)
        cc.output_dir = tmp
        cc.verbose = False
        signatures_of = {}
        for module, name, dispatcher in _EXPORTS:
            signatures = dispatcher.nopython_signatures
            if len(signatures) != 1:
                raise RuntimeError(f"{module}.{name}: {len(signatures)} compiled signatures "
                                   "after the warm-up; an exported kernel needs exactly one")
            (sig,) = signatures
            args = ", ".join(f"a{i}" for i in range(len(sig.args)))
            namespace = {"kernel": dispatcher}
            exec(f"def entry({args}):\n    return kernel({args})\n", namespace)  # noqa: S102
            cc.export(_symbol(module, name), sig)(namespace["entry"])
            signatures_of[_symbol(module, name)] = _signature_spec(sig)
        with _releasing_the_gil():
            cc.compile()
        shutil.rmtree(out_dir / TABLES, ignore_errors=True)
        built = Path(tmp) / module_path().name
        target = out_dir / module_path().name
        os.replace(built, target)
        from scipy.special import gammaln

        table_tmp = Path(tmp) / LOG_FACTORIAL
        np.save(table_tmp, gammaln(np.arange(LOG_FACTORIAL_SIZE) + 1))
        os.replace(table_tmp, out_dir / LOG_FACTORIAL)
        stamp_tmp = Path(tmp) / (MODULE + ".json")
        stamp_tmp.write_text(json.dumps({"built_from": stamp(), "signatures": signatures_of},
                                        indent=1, sort_keys=True) + "\n")
        os.replace(stamp_tmp, out_dir / (MODULE + ".json"))
    return target


@contextlib.contextmanager
def _releasing_the_gil():
    """pycc's exported functions release the GIL while they run, as ``nogil=True`` makes the
    JIT's do (``plausible_features`` runs the edge and wall searches on two threads).
    impl.: pycc compiles every export with a fresh ``numba.core.compiler.Flags`` and has no
    option for it, so its ``Flags`` is replaced, for this build only, by one that sets
    ``release_gil``; the flag changes only the Python wrapper, not the compiled arithmetic."""
    from numba.pycc import compiler as pycc_compiler

    plain = pycc_compiler.Flags
    made = []

    class Flags(plain):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True
            made.append(1)

    pycc_compiler.Flags = Flags
    try:
        yield
    finally:
        pycc_compiler.Flags = plain
    if not made:  # a numba whose pycc no longer builds its Flags there
        raise RuntimeError("numba.pycc did not use the GIL-releasing compile flags; the "
                           "ahead-of-time kernels would hold the GIL")


def remove() -> None:
    """Delete the ahead-of-time module and its stamp (the JIT then runs)."""
    for path in (module_path(), _stamp_path(), CACHE / LOG_FACTORIAL):
        path.unlink(missing_ok=True)
    shutil.rmtree(CACHE / TABLES, ignore_errors=True)
