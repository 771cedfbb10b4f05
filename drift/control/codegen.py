"""Compiled CasADi functions: C code generation, a C compiler, an on-disk cache and a direct ctypes caller.

:func:`compile_function` builds a shared library in :func:`codegen_dir`, named by the SHA-256 of the C source and the
compiler command (once across processes); without a working compiler (``$CC``, else ``cc``) the function stays
interpreted, with a warning. :class:`NumericFunction` calls the compiled entry point through :mod:`ctypes`.
"""

from __future__ import annotations

import collections
import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompiledFunction", "NumericFunction", "compile_function", "codegen_dir", "DEFAULT_FLAGS"]

DEFAULT_FLAGS = ("-O2", "-fPIC", "-shared")
"""Compiler flags of the shared libraries."""

_LOADED: dict[str, ca.Function] = {}


class NumericFunction:
    """Fast numeric evaluation of a CasADi function with dense inputs and outputs: ``f(*inputs)`` takes one array per
    input (its column-major entries) and returns a named tuple of one flat array per output, named as the function
    names its outputs, in buffers reused by the next call.

    Parameters
    ----------
    function : casadi.Function
        Dense inputs and outputs only; raises ValueError otherwise.
    library : str, optional
        Shared library compiled from ``function`` (:func:`compile_function`); without it CasADi evaluates.
    """

    def __init__(self, function: ca.Function, library: str = "") -> None:
        for kind, n, sp in (
            ("input", function.n_in(), function.sparsity_in),
            ("output", function.n_out(), function.sparsity_out),
        ):
            for i in range(n):
                if not sp(i).is_dense():
                    raise ValueError(f"{function.name()}: {kind} {i} is not dense")
        self.function = function
        self.name = function.name()
        self._in = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._shapes = [function.size_in(i) for i in range(function.n_in())]
        self._out = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        names = [function.name_out(i) for i in range(function.n_out())]
        self.outputs = collections.namedtuple(f"{self.name}_outputs", names, rename=True)
        """The named-tuple type of the result (fields: the function's output names)."""
        self._c = None
        if library:
            lib = ctypes.CDLL(library)
            sizes = [ctypes.c_longlong() for _ in range(4)]
            getattr(lib, f"{self.name}_work")(*[ctypes.byref(v) for v in sizes])
            n_arg, n_res, n_iw, n_w = (int(v.value) for v in sizes)
            self._iw = np.zeros(max(n_iw, 1), dtype=np.int64)
            self._w = np.zeros(max(n_w, 1))
            self._args = (ctypes.c_void_p * max(n_arg, 1))(*[a.ctypes.data for a in self._in])
            self._res = (ctypes.c_void_p * max(n_res, 1))(*[a.ctypes.data for a in self._out])
            fn = getattr(lib, self.name)
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
            self._lib = lib  # keep the library loaded
            self._c = fn
            self._ptrs = (
                ctypes.addressof(self._args),
                ctypes.addressof(self._res),
                self._iw.ctypes.data,
                self._w.ctypes.data,
            )
            self._result = self.outputs._make(self._out)  # the same buffers every call: built once

    @property
    def compiled(self) -> bool:
        """True if calls go to compiled C code."""
        return self._c is not None

    def __call__(self, *inputs: np.ndarray) -> tuple[np.ndarray, ...]:
        """Evaluate on one array per input (a float for a scalar input); RuntimeError if the compiled code fails."""
        for buf, x in zip(self._in, inputs):
            if type(x) is np.ndarray and x.ndim == 1:  # flat already (the SQP's calls): copied as is
                buf[:] = x
            elif type(x) is float and buf.size == 1:  # a scalar input (the SQP's multiplier of (18f))
                buf[0] = x
            else:
                buf[:] = np.ravel(x, order="F")
        if self._c is not None:
            if self._c(*self._ptrs, 0) != 0:
                raise RuntimeError(f"{self.name}: evaluation failed")
            return self._result
        outs = self.function.call([ca.DM(b.reshape(shape, order="F")) for b, shape in zip(self._in, self._shapes)])
        return self.outputs._make(np.asarray(o).ravel(order="F") for o in outs)


@dataclass(frozen=True)
class CompiledFunction:
    """A CasADi function and how it is evaluated (:func:`compile_function`)."""

    function: ca.Function
    """The callable: the compiled external, or the original function."""
    numeric: NumericFunction | None
    """The fast caller; None for a sparse input or output (call ``function`` then)."""
    compiled: bool
    """Whether ``function`` runs compiled C code."""
    library: str = ""
    """Path of the shared library (``""`` if not compiled)."""
    reason: str = ""
    """Why it is not compiled (``""`` if it is)."""


def _numeric(function: ca.Function, library: str = "") -> NumericFunction | None:
    try:
        return NumericFunction(function, library)
    except ValueError:  # NumericFunction takes dense inputs and outputs only
        return None


def codegen_dir() -> Path:
    """Directory of the libraries: ``$DRIFT_CODEGEN_DIR``, else ``$XDG_CACHE_HOME/drift/codegen``, else
    ``~/.cache/drift/codegen``."""
    env = os.environ.get("DRIFT_CODEGEN_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "drift" / "codegen"


def _compiler() -> str | None:
    cc = os.environ.get("CC", "cc")
    return shutil.which(cc)


def compile_function(function: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> CompiledFunction:
    """``function`` compiled to a cached shared library; interpreted (``compiled=False``, a warning) without a compiler.

    Parameters
    ----------
    function : casadi.Function
    flags : tuple of str
        Compiler flags, part of the cache key. Default: :data:`DEFAULT_FLAGS`.
    """
    name = function.name()
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / f"{name}.c"
        cg = ca.CodeGenerator(src.name, {"with_header": False})
        cg.add(function)
        cg.generate(tmp + os.sep)
        code = src.read_text()
    cc = _compiler()
    if cc is None:
        reason = f"no C compiler found (CC={os.environ.get('CC', 'cc')!r})"
        warnings.warn(f"{name}: {reason}; using the interpreted CasADi function", RuntimeWarning, stacklevel=2)
        return CompiledFunction(function, _numeric(function), False, reason=reason)
    key = hashlib.sha256("\n".join([ca.__version__, os.path.basename(cc), *flags, code]).encode()).hexdigest()[:20]
    lib = codegen_dir() / f"{name}_{key}.so"
    if str(lib) in _LOADED:
        return CompiledFunction(_LOADED[str(lib)], _numeric(function, str(lib)), True, str(lib))
    if not lib.exists():
        lib.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
            src = Path(tmp) / f"{name}.c"
            src.write_text(code)
            out = Path(tmp) / lib.name
            proc = subprocess.run([cc, *flags, str(src), "-o", str(out), "-lm"], capture_output=True, text=True)
            if proc.returncode != 0 or not out.exists():
                reason = f"compiler failed ({proc.returncode}): {proc.stderr.strip()[:500]}"
                warnings.warn(f"{name}: {reason}; using the interpreted CasADi function", RuntimeWarning, stacklevel=2)
                return CompiledFunction(function, _numeric(function), False, reason=reason)
            os.replace(out, lib)  # atomic: a concurrent process sees the whole library or none
    ext = ca.external(name, str(lib))
    _LOADED[str(lib)] = ext
    return CompiledFunction(ext, _numeric(function, str(lib)), True, str(lib))
