"""Entry points kept on disk as machine code that loads without numba.

Numba's own disk cache still needs numba to load it: importing numba and initialising its CPU
target cost 0.8 to 1.1 s per process on a 2-core machine, more than a short run itself. So each
*entry point* (a compiled function Python calls: the run loop, the log encoders) is saved once
more, after numba first compiled it, as the object code of a C-callable wrapper around it
(arrays in as their ``id``, scalars as they are, an int status out). A later process loads that
object with llvmlite's MCJIT alone (importing llvmlite 0.04-0.05 s, loading a run's objects
0.02-0.03 s; numba never imported) and calls it through ctypes, which releases the GIL as
numba's ``nogil`` does.

The machine code is numba's: the wrapper calls the same function, compiled for the same types
(arrays are C-contiguous either way), so results are bit for bit those of the numba call (a
test checks a run's trace both ways). A file is keyed by solo-sim's source, the function and
its types, the numba, llvmlite and Python versions, and this CPU's name and features (the code
is built for the host CPU: a cache shared by different machines keeps one file per CPU).

What the wrapper cannot carry falls back to numba: non-contiguous arrays, arguments other
than arrays and int64/float64 scalars, results other than nothing or ints, functions that
allocate arrays (numba's allocator would need numba), or a missing or unusable object file.
An exception inside the compiled code is caught by the wrapper and raised in Python as a
``RuntimeError`` naming the function (numba would have raised the exception itself).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import re
import sys
import threading
from pathlib import Path

import numpy as np

# External symbols the wrapper's object code may name: CPython, the C maths library, MuJoCo
# and numba's C helpers (exception records, GIL). An allocation (NRT_MemInfo_alloc...) is not
# among them: memory that numba's runtime allocates must be freed by numba's runtime.
_ALLOWED = re.compile(
    r"^(Py\w+|_Py\w+|numba_\w+|NRT_Free|NRT_MemInfo_call_dtor|NRT_decref|NRT_incref"
    r"|mj_\w+|llvm\.[\w.]+|[a-z][a-z0-9]*f?)$"
)
_SCALARS = {"int64": ctypes.c_int64, "float64": ctypes.c_double}  # numba type -> ctypes
_VERSION = 3  # of the files' format


class Unsupported(Exception):
    """This entry point cannot be saved as machine code (the reason is the message)."""


@functools.cache
def _host() -> str:
    import llvmlite.binding as ll

    return f"{ll.get_host_cpu_name()} {ll.get_host_cpu_features().flatten()}"


@functools.cache
def _platform() -> str:
    from importlib.metadata import version

    return "\n".join([str(_VERSION), _host(), sys.version, version("numba"), version("llvmlite"),
                      np.__version__])  # fmt: skip


def key(name: str, arg_types: str, source_digest: str) -> str:
    """The file name (without suffix) for ``name`` compiled for ``arg_types``."""
    text = "\n".join([name, arg_types, source_digest, _platform()])
    return hashlib.sha256(text.encode()).hexdigest()[:24]


# --- writing (numba loaded) ----------------------------------------------------------------


def _spec(arg_types, return_type) -> tuple[list, int]:
    from numba import types

    spec = []
    for t in arg_types:
        if isinstance(t, types.Array):
            if t.layout != "C":
                raise Unsupported(f"argument of layout {t.layout!r}: only C-contiguous arrays")
            spec.append(["array", str(t.dtype), t.ndim])
        elif str(t) in _SCALARS:
            spec.append(["scalar", str(t)])
        else:
            raise Unsupported(f"argument of type {t}")
    if return_type == types.none:
        returns = 0
    elif isinstance(return_type, types.Integer):
        returns = 1
    elif isinstance(return_type, types.UniTuple) and isinstance(return_type.dtype, types.Integer):
        returns = return_type.count
    else:
        raise Unsupported(f"result of type {return_type}")
    return spec, returns


# An array is passed as its PyArrayObject's address (``id``): the wrapper reads the data pointer
# and the shape from NumPy's array struct (the fields its C API's PyArray_DATA and PyArray_DIMS
# read), so Python does not spend microseconds per array on ``ndarray.ctypes``. The offsets are
# checked against a real array before any machine code is loaded (``_check_array_layout``).
_DATA_OFFSET, _NDIM_OFFSET, _DIMS_OFFSET = 16, 24, 32


def _wrapper_source(spec: list, returns: int) -> str:
    params, body, args = [], [], []
    for i, arg in enumerate(spec):
        params.append(f"p{i}")
        if arg[0] == "array":
            dims = ", ".join(f"word(word(p{i} + {_DIMS_OFFSET}) + {8 * k})" for k in range(arg[2]))
            body.append(f"    a{i} = carray(pointer(word(p{i} + {_DATA_OFFSET})), ({dims},), "
                        f"np.{arg[1]})")  # fmt: skip
            args.append(f"a{i}")
        else:
            args.append(f"p{i}")
    call = f"target({', '.join(args)})"
    store = ""
    if returns == 1:
        call, store = f"r = {call}", "    out[0] = r\n"
    elif returns:
        call = f"r = {call}"
        store = "".join(f"    out[{k}] = r[{k}]\n" for k in range(returns))
    # Every exception is caught here: a C caller cannot receive one, and numba's own path for
    # an uncaught one in a C callback needs numba's runtime environment.
    return (
        f"def wrapper({', '.join([*params, 'out_'])}):\n"
        + "".join(line + "\n" for line in body)
        + f"    out = carray(out_, ({max(returns, 1)},))\n"
        + f"    try:\n        {call}\n    except Exception:\n        return 1\n"
        + store
        + "    return 0\n"
    )


def _memory_intrinsics():
    """``word(address)``: the int64 stored there; ``pointer(address)``: it as a void pointer."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def word(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.load(builder.inttoptr(args[0], ir.IntType(64).as_pointer()))

        return types.int64(types.int64), codegen

    @intrinsic
    def pointer(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], ir.IntType(8).as_pointer())

        return types.voidptr(types.int64), codegen

    return word, pointer


def save(dispatcher, arg_types, path: Path) -> None:
    """Compile a C-callable wrapper of ``dispatcher`` for ``arg_types`` and write its object
    code and description to ``path`` (``.o``) and ``path.with_suffix('.json')``."""
    import llvmlite.binding as ll
    from numba import carray, cfunc, types

    cres = dispatcher.overloads[tuple(arg_types)]
    spec, returns = _spec(arg_types, cres.signature.return_type)
    c_types = [types.int64 if arg[0] == "array" else getattr(types, arg[1]) for arg in spec]
    c_types.append(types.CPointer(types.int64))
    word, pointer = _memory_intrinsics()
    # The wrapper's symbol is named after its file: numba names code after the module, the
    # function and a per-process counter, so wrappers saved by different processes could share
    # a symbol, and a process that loads both would run one for the other.
    module_name = f"solo_sim_machine_{path.name.replace('-', '_')}"
    namespace = {"carray": carray, "target": dispatcher, "word": word, "pointer": pointer,
                 "np": np, "__name__": module_name}  # fmt: skip
    exec(compile(_wrapper_source(spec, returns), f"<wrapper of {dispatcher.__name__}>", "exec"),
         namespace)  # fmt: skip
    wrapper = cfunc(types.int32(*c_types))(namespace["wrapper"])
    module = wrapper._library._final_module
    externals = sorted(f.name for f in module.functions if f.is_declaration)
    alien = [s for s in externals if not _ALLOWED.match(s)] + [
        g.name for g in module.global_variables
        if g.is_declaration and not _ALLOWED.match(g.name)
    ]  # fmt: skip
    if alien:
        raise Unsupported(f"calls {', '.join(alien)}")
    # Object mode (``with objmode()``) reads numba's environment, which only numba sets when it
    # loads code; the CPython wrappers linked in read it too, but nothing here calls them.
    for body in re.split(r"\ndefine ", str(module))[1:]:
        head = body.split("(", 1)[0]
        if "NumbaEnv" in body and "cpython" not in head:
            raise Unsupported("uses numba's object mode")
    code = wrapper._library._codegen._tm.emit_object(ll.parse_bitcode(module.as_bitcode()))
    meta = {"version": _VERSION, "symbol": wrapper.native_name, "args": spec,
            "returns": returns, "name": dispatcher.__qualname__}  # fmt: skip
    meta["sha256"] = _digest(meta, code)
    from ..files import write_bytes, write_text

    path.parent.mkdir(parents=True, exist_ok=True)
    write_bytes(path.with_suffix(".o"), code)
    write_text(path.with_suffix(".json"), json.dumps(meta))  # last: it marks the pair whole


def _digest(meta: dict, code: bytes) -> str:
    rest = {k: v for k, v in meta.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(rest, sort_keys=True).encode() + code).hexdigest()


# --- loading (llvmlite only) ---------------------------------------------------------------

_lock = threading.Lock()
_engine = None
_keep: list = []  # objects whose memory the loaded code uses
_loaded: dict[str, tuple[str, object]] = {}  # symbol -> (file digest, Compiled)


def _numba_extension(directory: Path, relative: str):
    """One of numba's C extension modules, loaded from its file without importing numba."""
    found = [directory / (relative + s) for s in importlib.machinery.EXTENSION_SUFFIXES]
    path = next((p for p in found if p.is_file()), None)
    if path is None:
        raise Unsupported(f"numba's {relative} extension was not found in {directory}")
    name = "numba." + relative.replace("/", ".")
    if name in sys.modules:  # numba is imported: use its own
        return sys.modules[name]
    loader = importlib.machinery.ExtensionFileLoader(name, str(path))
    spec = importlib.util.spec_from_file_location(name, path, loader=loader)
    module = importlib.util.module_from_spec(spec)
    _keep.append(module)
    return module


def _check_array_layout() -> None:
    probe = np.zeros((2, 3))
    data = ctypes.c_int64.from_address(id(probe) + _DATA_OFFSET).value
    ndim = ctypes.c_int32.from_address(id(probe) + _NDIM_OFFSET).value
    dims = ctypes.c_int64.from_address(id(probe) + _DIMS_OFFSET).value
    shape = tuple((ctypes.c_int64 * 2).from_address(dims))
    if (data, ndim, shape) != (probe.ctypes.data, 2, (2, 3)):
        raise Unsupported("this NumPy's array struct is not the one the wrappers read")


def _make_engine():
    """An MCJIT engine whose symbol table has what numba's code calls, as numba sets it."""
    _check_array_layout()
    import builtins

    import llvmlite.binding as ll

    from . import mujoco_library

    ll.initialize_native_target()
    ll.initialize_native_asmprinter()
    ll.load_library_permanently(str(mujoco_library()))
    spec = importlib.util.find_spec("numba")  # finds it without importing it
    if spec is None or not spec.submodule_search_locations:
        raise Unsupported("numba is not installed")
    here = Path(spec.submodule_search_locations[0])
    # The names and addresses numba registers (numba/core/base.py, numba/core/runtime/nrt.py).
    ll.add_symbol("_Py_NoneStruct", id(None))
    for obj in vars(builtins).values():
        if isinstance(obj, type) and issubclass(obj, BaseException):
            ll.add_symbol(f"PyExc_{obj.__name__}", id(obj))
    for relative in ("_helperlib", "_dynfunc"):
        for name, address in _numba_extension(here, relative).c_helpers.items():
            ll.add_symbol(f"numba_{name}", address)
    nrt = _numba_extension(here, "core/runtime/_nrt_python")
    for name, address in nrt.c_helpers.items():
        ll.add_symbol(name if name.startswith("_") else f"NRT_{name}", address)
    if "numba" not in sys.modules:
        nrt.memsys_use_cpython_allocator()
    target = ll.Target.from_default_triple().create_target_machine(jit=True)
    return ll.create_mcjit_compiler(ll.parse_assembly(""), target)


class Compiled:
    """A loaded entry point: ``invoke(flat)`` calls it with the C arguments (each array as its
    ``id``, scalars as they are) and returns what the function returned."""

    def __init__(self, fn, returns: int, name: str) -> None:
        self._fn = fn
        self._out = ctypes.c_int64 * max(returns, 1)
        self._returns = returns
        self.name = name

    def invoke(self, flat):
        out = self._out()
        if self._fn(*flat, out):
            raise RuntimeError(
                f"{self.name}: the compiled code raised an exception "
                "(SOLO_SIM_NO_MACHINE_CODE=1 runs it under numba, which shows it)"
            )
        if self._returns == 1:
            return out[0]
        return tuple(out) if self._returns else None


def load(path: Path) -> Compiled | None:
    """The entry point saved at ``path``, or None if there is none or it cannot be loaded
    here."""
    try:
        meta = json.loads(path.with_suffix(".json").read_text(encoding="utf-8"))
        code = path.with_suffix(".o").read_bytes()
        # LLVM is handed only the exact bytes written (it aborts the process on a malformed
        # object), and ctypes only the argument list written with them.
        if meta["version"] != _VERSION or meta["sha256"] != _digest(meta, code):
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    import llvmlite.binding as ll

    global _engine
    with _lock:
        if meta["symbol"] in _loaded:  # never two objects defining one symbol in an engine
            digest, compiled = _loaded[meta["symbol"]]
            return compiled if digest == meta["sha256"] else None
        if _engine is None:
            _engine = _make_engine()
        _engine.add_object_file(ll.ObjectFileRef.from_data(code))
        _engine.finalize_object()
        address = _engine.get_function_address(meta["symbol"])
        if not address:
            return None
        compiled = _compiled(address, meta)
        _loaded[meta["symbol"]] = (meta["sha256"], compiled)
    return compiled


def _compiled(address: int, meta: dict) -> Compiled:
    c_args = [ctypes.c_int64 if a[0] == "array" else _SCALARS[a[1]] for a in meta["args"]]
    out = ctypes.POINTER(ctypes.c_int64)
    fn = ctypes.CFUNCTYPE(ctypes.c_int32, *c_args, out)(address)  # releases the GIL
    _keep.append(fn)
    return Compiled(fn, meta["returns"], meta["name"])


def enabled() -> bool:
    """False when ``SOLO_SIM_NO_MACHINE_CODE`` is set (every entry point then runs on numba)."""
    return not os.environ.get("SOLO_SIM_NO_MACHINE_CODE")
