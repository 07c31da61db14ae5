"""Compile CasADi Functions to C shared libraries, cached by content hash.

This is the only module that writes, compiles and loads generated code.

Cache directory: ``$CASFSI_CACHE`` if set, else ``~/.cache/casfsi``. A library is named after
the SHA-256 of the serialized Functions, the compiler flags and the CasADi version, so an
unchanged model is compiled once. Writes are atomic (compile into a temporary name, then
``os.replace``), so two processes building the same model at once both end with a valid
library. Without a C compiler (or with ``CASFSI_NO_COMPILE=1``) the in-memory CasADi Functions
are returned unchanged, with a warning: results are identical, evaluation is slower.

A Function that calls Functions compiled here (the kernels of large models calling a System's
``rhs``, ``jac_x``, its point functions) is generated as C that calls them by symbol and is
linked to their libraries (:func:`linked_libraries`; their paths are part of the cache key), so
the model is never compiled twice. One that calls a compiled Function of unknown library is
returned in memory.

The cache is not trusted by file name. Next to each ``NAME.so`` a ``NAME.json`` integrity
record is written (atomically, after a successful compile): the SHA-256 and size of the
library, the SHA-256 of the C it was compiled from, the cache key, and each Function's name and
input/output sparsity sizes, signed with HMAC-SHA256 by a per-user secret key
(``.casfsi-cache-key`` in the cache directory, mode 0600). Before a cached library is loaded
(``dlopen``), the signature, its bytes and the record are checked against the Functions being
built, so a library this user did not build is never loaded; after loading, every Function is
probed at a fixed random point against the in-memory symbolic Function. A truncated, empty, garbage
or foreign library (or a missing record: libraries of older versions) is never loaded: it is
rebuilt, with a one-line warning.
"""
from __future__ import annotations

import hashlib
import hmac
import json
import os
import shutil
import subprocess
import tempfile
import time
import warnings
import weakref
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ..atomic import atomic_write_text

#: Default optimisation flags; ``-O1`` compiles large generated files much faster than ``-O2``
#: at nearly the same speed for CasADi's straight-line code.
DEFAULT_FLAGS = ("-O2", "-fPIC", "-shared")
#: Functions with more elementary instructions than this (``Function.n_instructions()``, summed;
#: SX: one per scalar operation, i.e. one C statement; MX: one per node, loops over data) are
#: compiled with ``-O1`` instead of ``-O2``/``-O3`` (gcc's optimiser is superlinear in the size
#: of one function), with a warning.
O1_ABOVE_INSTRUCTIONS = 100_000
#: Above this many instructions the C is not compiled: gcc needs memory superlinear in the
#: size of one function (2.2 M SX instructions, 63 MB of C, exceeded 7 GB at -O0); the
#: in-memory CasADi Functions are returned instead, with a warning (same results, slower).
MAX_INSTRUCTIONS = 400_000
#: Version of the integrity record (``NAME.json`` next to ``NAME.so``).
RECORD_FORMAT = 1
#: Tolerance of the probe evaluation (compiled vs in-memory Function, same point): relative to
#: the largest |output| (at least 1); C and CasADi's virtual machine agree to rounding.
PROBE_RTOL = 1e-8


def cache_dir() -> Path:
    """Directory holding compiled libraries (created on demand)."""
    path = Path(os.environ.get("CASFSI_CACHE", Path.home() / ".cache" / "casfsi"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def find_compiler() -> str | None:
    """Path of the C compiler to use (``$CC``, ``cc``, ``gcc``, ``clang``), or None."""
    if os.environ.get("CASFSI_NO_COMPILE"):
        return None
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def content_hash(functions: list[ca.Function], flags=DEFAULT_FLAGS,
                 with_jac_sparsity=()) -> str:
    """SHA-256 of the Functions' serialized form, flags and CasADi version (hex, 20 chars)
    (and the names given ``with_jac_sparsity``, when any)."""
    h = hashlib.sha256()
    h.update(ca.__version__.encode())
    h.update(" ".join(flags).encode())
    if with_jac_sparsity:
        h.update(("jac_sparsity:" + ",".join(sorted(with_jac_sparsity))).encode())
    for fun in functions:
        h.update(fun.name().encode())
        h.update(fun.serialize().encode())
    return h.hexdigest()[:20]


@dataclass
class CompiledSet:
    """Result of :func:`compile_functions`.

    Attributes
    ----------
    functions : dict name -> ca.Function (compiled ``external`` or in-memory fallback)
    compiled : True when loaded from a C shared library
    library : path of the library (None for the fallback)
    build_s : wall time spent generating and compiling (0 on a cache hit)
    cache_hit : True when the library already existed
    """
    functions: dict
    compiled: bool
    library: Path | None
    build_s: float
    cache_hit: bool


def compile_functions(functions: list[ca.Function], prefix: str = "casfsi",
                      flags=DEFAULT_FLAGS, compile: bool = True,
                      with_jac_sparsity=()) -> CompiledSet:
    """Generate C for ``functions``, compile once into the cache and load them back.

    Parameters
    ----------
    functions : CasADi Functions with distinct names
    prefix : readable part of the library file name
    flags : compiler flags (part of the cache key)
    compile : False returns the in-memory Functions (no C)
    with_jac_sparsity : names of Functions whose Jacobian sparsity patterns are written into
        the library, so the loaded ``external`` knows them (a compiled call is otherwise
        dense for CasADi's AD and solvers: e.g. CVODES' Newton matrix of an MX System's
        ``rhs``); part of the cache key

    >>> import casadi as ca
    >>> x = ca.SX.sym("x"); f = ca.Function("sq", [x], [x**2])
    >>> float(compile_functions([f]).functions["sq"](3.0))
    9.0
    """
    names = [f.name() for f in functions]
    if len(set(names)) != len(names):
        raise ValueError(f"compile_functions: duplicate function names {names}")
    links = set()
    for f in functions:
        libs = linked_libraries(f)
        if libs is None:   # calls a compiled Function of unknown library: evaluated in memory
            rest = compile_functions([g for g in functions if g is not f], prefix, flags,
                                     compile, with_jac_sparsity) if len(functions) > 1 \
                else CompiledSet({}, False, None, 0.0, False)
            rest.functions = {n: (f if n == f.name() else rest.functions[n]) for n in names}
            return rest
        links |= libs
    links = tuple(sorted(links))
    mem = {f.name(): f for f in functions}
    cc = find_compiler() if compile else None
    if cc is None:
        if compile:
            warnings.warn("casfsi: no C compiler found (set CC, or install gcc); using CasADi's "
                          "in-memory virtual machine: same results, slower evaluation",
                          RuntimeWarning, stacklevel=2)
        return CompiledSet(mem, False, None, 0.0, False)
    with_jac_sparsity = tuple(n for n in with_jac_sparsity if n in mem)
    key = content_hash(functions, tuple(flags) + links, with_jac_sparsity)
    lib = cache_dir() / f"{prefix}_{key}.so"
    t0 = time.perf_counter()
    problem = _check_cached(lib, key, functions)
    hit = problem is None
    if problem is not None and problem != "absent":
        _warn_rebuild(lib, problem)
    for attempt in range(2):
        if not hit:
            build_flags = _flags_for_size(_instructions(functions), flags)
            if build_flags is None:
                return CompiledSet(mem, False, None, time.perf_counter() - t0, False)
            _build(functions, lib, cc, build_flags, key, with_jac_sparsity, links)
        loaded = {n: _register(ca.external(n, str(lib)), lib) for n in names}
        problem = _probe(loaded, mem)
        if problem is None:
            return CompiledSet(loaded, True, lib, 0.0 if hit else time.perf_counter() - t0, hit)
        del loaded
        _remove(lib)
        if attempt == 0 and hit:
            _warn_rebuild(lib, problem)
            hit = False
            continue
        break
    warnings.warn(f"casfsi: compiled library {lib.name} disagrees with its model ({problem}); "
                  f"using CasADi's in-memory virtual machine: same results, slower evaluation",
                  RuntimeWarning, stacklevel=2)
    return CompiledSet(mem, False, None, time.perf_counter() - t0, False)


#: compiled Functions loaded by :func:`compile_functions`: their CasADi node (``hash``) ->
#: (a weak reference to the Function, the library path). Weak: a library whose Functions are
#: all released is unloaded as before (a strong reference kept every library mapped for the
#: life of the process, and a damaged cache file rewritten in place then crashed the process
#: with SIGBUS on the next load, tests/test_cache_integrity.py). While the reference is alive
#: the node is alive, so its hash is not reused by another Function.
_LOADED: dict = {}


def _register(fun: ca.Function, lib: Path) -> ca.Function:
    key = hash(fun)

    def forget(ref, key=key):
        if _LOADED.get(key, (None,))[0] is ref:
            del _LOADED[key]
    _LOADED[key] = (weakref.ref(fun, forget), str(lib))
    return fun


def linked_libraries(fun: ca.Function):
    """Libraries of the compiled Functions that ``fun`` calls (directly or through the
    Functions it calls): a set of paths (empty when it calls none), or None when it calls a
    compiled Function that :func:`compile_functions` did not load (its library unknown).

    The generated C of such a Function calls those Functions by their symbol, and its library
    is linked against theirs (absolute paths, the cache key includes them), so a kernel that
    calls a model's compiled ``rhs`` and ``jac_x`` compiles only its own few operations
    (:func:`casfsi.continuation.collocation_kernels.interval_functions_mx`). The callees'
    libraries are the ones this process verified and loaded; the dynamic loader reuses them.
    """
    libs: set = set()
    seen: set = set()

    def walk(f) -> bool:
        if f.is_a("External", True):
            known = _LOADED.get(hash(f))
            if known is None or known[0]() is None:
                return False
            libs.add(known[1])
            return True
        if not f.is_a("MXFunction"):
            return True
        for k in range(f.n_instructions()):
            if f.instruction_id(k) != ca.OP_CALL:
                continue
            callee = f.instruction_MX(k).which_function()
            if hash(callee) in seen:
                continue
            seen.add(hash(callee))
            if not walk(callee):
                return False
        return True

    return libs if walk(fun) else None


def record_path(lib: Path) -> Path:
    """Integrity record (JSON) of the compiled library ``lib``."""
    return Path(lib).with_suffix(".json")


def _file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _signature(functions) -> list[dict]:
    """Names and input/output sparsity sizes (rows, columns, nonzeros) of ``functions``."""
    def sizes(sp):
        return [int(sp.size1()), int(sp.size2()), int(sp.nnz())]
    return [{"name": f.name(),
             "in": [sizes(f.sparsity_in(i)) for i in range(f.n_in())],
             "out": [sizes(f.sparsity_out(i)) for i in range(f.n_out())]} for f in functions]


def _check_cached(lib: Path, key: str, functions) -> str | None:
    """Why the cached ``lib`` must not be loaded (``"absent"`` when there is none), or None
    when its bytes match its integrity record and the record matches ``functions``. Reads the
    files only: nothing is loaded before this check passes."""
    rec_path = record_path(lib)
    if not lib.exists():
        return "absent"
    if not rec_path.exists():
        return "no integrity record"
    try:
        rec = json.loads(rec_path.read_text(encoding="utf-8"))
        if not isinstance(rec, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as err:
        return f"unreadable integrity record: {err}"
    if rec.get("format") != RECORD_FORMAT:
        return f"integrity record format {rec.get('format')!r}, expected {RECORD_FORMAT}"
    if not hmac.compare_digest(str(rec.get("hmac", "")), _sign(rec)):
        return "integrity record not signed with this user's cache key (built elsewhere)"
    if rec.get("key") != key or rec.get("library") != lib.name:
        return "integrity record of another model"
    if rec.get("functions") != _signature(functions):
        return "function names or sizes differ from the model"
    size = lib.stat().st_size
    if size != rec.get("size"):
        return f"size {size} B, recorded {rec.get('size')} B (truncated or replaced)"
    if _file_sha256(lib) != rec.get("sha256"):
        return "SHA-256 of the library differs from its record (damaged or replaced)"
    return None


def _cache_key() -> bytes:
    """This user's secret key signing the integrity records (``.casfsi-cache-key`` in the
    cache directory, mode 0600, created on first use). A key file owned by another user or
    readable by others is replaced: a library is only loaded if this user built it."""
    path = cache_dir() / ".casfsi-cache-key"
    try:
        st = path.stat()
        mine = not hasattr(os, "getuid") or st.st_uid == os.getuid()
        if mine and not st.st_mode & 0o077 and st.st_size == 64:
            return path.read_bytes()
        path.unlink()
    except FileNotFoundError:
        pass
    secret = os.urandom(32).hex().encode()
    fd, tmp = tempfile.mkstemp(prefix=".key.", dir=path.parent)   # mode 0600
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(secret)
        os.link(tmp, path)       # atomic, complete, and never over another process's key
    except FileExistsError:      # another process created it just now: use that one
        return _cache_key()
    finally:
        os.unlink(tmp)
    return secret


def _sign(record: dict) -> str:
    """HMAC-SHA256 (this user's cache key) of the record's fields other than ``hmac``."""
    body = json.dumps({k: v for k, v in record.items() if k != "hmac"}, sort_keys=True)
    return hmac.new(_cache_key(), body.encode(), hashlib.sha256).hexdigest()


def _probe(loaded: dict, mem: dict) -> str | None:
    """Compare each loaded Function with the in-memory one at a fixed random point: None when
    all agree to :data:`PROBE_RTOL`, else a one-line description of the first disagreement."""
    rng = np.random.default_rng(20240611)
    for name, ref in mem.items():
        fun = loaded[name]
        if fun.n_in() != ref.n_in() or fun.n_out() != ref.n_out():
            return f"{name}: {fun.n_in()} inputs/{fun.n_out()} outputs, expected " \
                   f"{ref.n_in()}/{ref.n_out()}"
        args = []
        for i in range(ref.n_in()):
            sp = ref.sparsity_in(i)
            if fun.sparsity_in(i) != sp:
                return f"{name}: input {i} sparsity differs"
            args.append(ca.DM(sp, rng.uniform(0.1, 0.9, sp.nnz())))
        try:
            got, want = fun.call(args), ref.call(args)
        except RuntimeError as err:
            return f"{name}: evaluation failed ({str(err).splitlines()[0][:120]})"
        for k, (g, w) in enumerate(zip(got, want)):
            if g.sparsity() != w.sparsity():
                return f"{name}: output {k} sparsity differs"
            g, w = np.asarray(g.nonzeros(), float), np.asarray(w.nonzeros(), float)
            scale = max(1.0, float(np.max(np.abs(w[np.isfinite(w)]), initial=0.0)))
            if not np.allclose(g, w, rtol=0.0, atol=PROBE_RTOL * scale, equal_nan=True):
                err = float(np.nanmax(np.abs(g - w)))
                return f"{name}: output {k} differs from the symbolic Function by {err:.3g}"
    return None


def _remove(lib: Path) -> None:
    for path in (lib, record_path(lib)):
        try:
            path.unlink()
        except FileNotFoundError:
            pass


def _warn_rebuild(lib: Path, reason: str) -> None:
    warnings.warn(f"casfsi: cached library {lib} rejected ({reason}); rebuilding",
                  RuntimeWarning, stacklevel=3)


def _build(functions, lib: Path, cc: str, flags, key: str, with_jac_sparsity=(),
           links=()) -> None:
    """Write C for ``functions``, compile it to ``lib`` and write its integrity record, each
    atomically. The compiler runs in the build folder on relative names, so the library bytes
    do not depend on the temporary folder's name."""
    work = Path(tempfile.mkdtemp(prefix=f"build_{key}_", dir=cache_dir()))
    try:
        cname = f"casfsi_{key}.c"
        # no comments: CasADi writes every index list of MX gathers into them (2x the size)
        gen = ca.CodeGenerator(cname, {"with_header": False, "verbose": False})
        for fun in functions:
            gen.add(fun, fun.name() in with_jac_sparsity)
        gen.generate(str(work) + os.sep)
        cmd = [cc, *flags, cname, "-o", lib.name, *links, "-lm"]
        res = subprocess.run(cmd, capture_output=True, text=True, cwd=work)
        if res.returncode != 0:
            raise RuntimeError(f"C compilation failed ({' '.join(cmd)}):\n{res.stderr[-4000:]}")
        tmp_lib = work / lib.name
        record = {"format": RECORD_FORMAT, "key": key, "library": lib.name,
                  "size": tmp_lib.stat().st_size, "sha256": _file_sha256(tmp_lib),
                  "c_sha256": _file_sha256(work / cname), "casadi": ca.__version__,
                  "flags": list(flags), "links": list(links),
                  "functions": _signature(functions)}
        record["hmac"] = _sign(record)
        os.replace(tmp_lib, lib)  # atomic on one file system
        atomic_write_text(record_path(lib), json.dumps(record, indent=1) + "\n")
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _instructions(functions) -> int:
    total = 0
    for fun in functions:
        try:
            total += int(fun.n_instructions())
        except RuntimeError:   # not an SX/MX function (e.g. an external): no estimate
            pass
    return total


def _flags_for_size(n_instr: int, flags):
    """Compiler flags for Functions of ``n_instr`` instructions: ``-O1`` above
    :data:`O1_ABOVE_INSTRUCTIONS`; None (do not compile, warning) above
    :data:`MAX_INSTRUCTIONS`."""
    if n_instr > MAX_INSTRUCTIONS:
        warnings.warn(f"casfsi: {n_instr} instructions (> {MAX_INSTRUCTIONS}): not compiling "
                      f"(gcc would need many GB of memory); using CasADi's in-memory virtual "
                      f"machine: same results, slower evaluation", RuntimeWarning, stacklevel=3)
        return None
    flags = list(flags)
    if n_instr > O1_ABOVE_INSTRUCTIONS and any(f in ("-O2", "-O3") for f in flags):
        warnings.warn(f"casfsi: {n_instr} instructions: compiling with -O1", RuntimeWarning,
                      stacklevel=3)
        flags = ["-O1" if f in ("-O2", "-O3") else f for f in flags]
    return flags
