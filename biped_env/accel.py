"""numba as an accelerator: one Python source per kernel, compiled at its first call, or interpreted.

Every compiled loop of the package (:mod:`biped_env.sim.kernels`, :mod:`biped_env.walking.kernels`,
:mod:`controllers.kernels`) is a plain Python function on scalars and arrays, declared with
:func:`kernel` (and its inlined helpers with :func:`inline`). Nothing is compiled, and numba is not
even imported, at ``import biped_env``:

* **compiled lazily** — a kernel is compiled for its one signature (given as text, read in
  numba's type namespace at compile time) at its first call, or loaded from numba's cache. The
  module attribute is then rebound to numba's own dispatcher, so the calls that follow (through
  ``module.kernel``) cost exactly what a directly decorated function costs; a reference taken
  before the first call keeps forwarding through the stub (~0.1 µs more per call). Only the
  kernels an env and a controller actually call are compiled.
* **cached where a cache can be written** — numba's ``cache=True`` (``__pycache__`` beside the
  sources, ``NUMBA_CACHE_DIR``, or the user's cache directory). Where numba finds no writable
  place ("no locator available": read-only site-packages and HOME), the kernels are compiled
  uncached and one :class:`AccelWarning` says so, once per process.
* **optional** — with ``BIPED5AFC_JIT=0`` in the environment (read at import), or where numba is
  not installed, :func:`kernel` and :func:`inline` return the Python functions themselves: the
  same source runs interpreted, slowly but with the same results (``tests/test_accel.py``
  checks an episode bit for bit against the compiled one).

Kernel signatures use numba's type names (``float64[:, :]``, ``int64[::1]``, ``void(...)``,
``UniTuple(float64, 4)``, ``Tuple((float64, int64))``) and
``ro(t)``: the array type t, read-only (writable arrays are accepted too).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import threading
import types
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["ENV_VAR", "AccelWarning", "compiled_kernels", "enabled", "inline", "kernel", "kernels",
           "signature"]

ENV_VAR = "BIPED5AFC_JIT"  # "0": run every kernel interpreted (no numba); anything else: compile

# numba's options for every kernel: no GIL held (the rollout backend's threads), numpy's rules for
# division by zero and the like (inf/nan, not an exception), and a cache where one can be written.
_OPTIONS = {"nogil": True, "error_model": "numpy"}


class AccelWarning(UserWarning):
    """The compiled kernels work, but not as fast as they could (e.g. no writable cache)."""


def _jit_wanted() -> bool:
    """Whether kernels are compiled: ``BIPED5AFC_JIT`` is not "0" and numba is installed."""
    if os.environ.get(ENV_VAR, "1").strip() == "0":
        return False
    return importlib.util.find_spec("numba") is not None


_ENABLED = _jit_wanted()
_LOCK = threading.RLock()
_STUBS: list[_Kernel] = []
_INLINE: dict[str, list[Callable]] = {}  # module name → its inlined helpers (Python functions)
_NUMBA_HELPERS: dict[Callable, Any] = {}  # inlined helper (Python function) → its numba function
_cache_usable = True  # False once numba found no place for its cache (warned once)


def enabled() -> bool:
    """Whether kernels are compiled (False: interpreted, ``BIPED5AFC_JIT=0`` or no numba)."""
    return _ENABLED


def inline(func: Callable) -> Callable:
    """Declare ``func`` a helper of the kernels (a numba function that the kernels call and LLVM
    inlines where it pays; numba's IR-level ``inline="always"`` compiled the walking kernels 2.6×
    slower, 57 s against 22 s for all kernels, with bit-identical results), in its module or
    imported into another: a kernel compiles over a copy of its module's namespace in which the
    helpers are numba functions (:func:`_for_numba`); the module's own name stays ``func``."""
    if _ENABLED:
        _INLINE.setdefault(func.__module__, []).append(func)
    return func


def kernel(signature: str) -> Callable[[Callable], Callable]:
    """Declare a kernel of one ``signature`` (text, e.g. ``"int64(ro(float64[:, :]), float64)"``).

    Returns the Python function itself when kernels are not compiled (:func:`enabled`), else a
    stub that compiles it at its first call (module doc)."""

    def declare(func: Callable) -> Callable:
        if not _ENABLED:
            return func
        stub = _Kernel(func, signature)
        _STUBS.append(stub)
        return stub

    return declare


def signature(result: str, *args: str) -> str:
    """The text of the signature ``result(args…)`` from type texts (e.g. ``"float64[:]"``)."""
    return f"{result}({', '.join(args)})"


def kernels() -> list[Any]:
    """Every declared kernel (its stub), compiled or not; empty when kernels are interpreted."""
    return list(_STUBS)


def compiled_kernels() -> list[str]:
    """``module.name`` of every kernel compiled (or loaded from the cache) in this process."""
    return [stub.qualified_name for stub in _STUBS if stub.target is not None]


class _Kernel:
    """A kernel not compiled yet: compiles at the first call, then forwards to numba's dispatcher."""

    def __init__(self, func: Callable, signature: str) -> None:
        self.py_func = func
        self.signature = signature
        self.target: Any = None
        self.__name__ = func.__name__
        self.__qualname__ = func.__qualname__
        self.__module__ = func.__module__
        self.__doc__ = func.__doc__
        self.__wrapped__ = func

    @property
    def qualified_name(self) -> str:
        return f"{self.__module__}.{self.__name__}"

    def __call__(self, *args: Any) -> Any:
        target = self.target
        if target is None:
            target = self.compile()
        return target(*args)

    def compile(self) -> Any:
        """Compile (or load from numba's cache) now; rebind the module's name; the dispatcher."""
        with _LOCK:
            if self.target is None:
                self.target = _compile(self.py_func, self.signature)
                module = sys.modules.get(self.__module__)
                if module is not None and getattr(module, self.__name__, None) is self:
                    setattr(module, self.__name__, self.target)
        return self.target

    def __repr__(self) -> str:
        state = "compiled" if self.target is not None else "not compiled yet"
        return f"<kernel {self.qualified_name} ({state})>"


def _types_namespace() -> dict[str, Any]:
    """numba's type names for the signature texts, and ``ro(t)``: t read-only."""
    from numba import types

    namespace = {name: getattr(types, name)
                 for name in ("void", "boolean", "int32", "int64", "float64", "UniTuple", "Tuple")}
    namespace["ro"] = lambda array: array.copy(readonly=True)
    return namespace


def _numba_helper(func: Callable) -> Any:
    """The numba function of the helper ``func`` (compiled with the kernel that first calls it), one
    per helper."""
    compiled = _NUMBA_HELPERS.get(func)
    if compiled is None:
        import numba

        space: dict[str, Any] = {}
        compiled = _NUMBA_HELPERS[func] = numba.njit(**_OPTIONS)(_clone(func, space))
        _numba_namespace(func, space)  # after: helpers calling each other find this one
    return compiled


def _numba_namespace(func: Callable, space: dict[str, Any]) -> dict[str, Any]:
    """Fill ``space`` with ``func``'s module namespace, every inlined helper in it (its module's
    own, or one imported from another module: a task's laws, :mod:`biped_env.sim.task`'s) its
    numba function (numba reads a function's globals when it compiles, not before)."""
    helpers = {id(f): f for funcs in _INLINE.values() for f in funcs}
    space.update(func.__globals__)
    for name, value in func.__globals__.items():
        if helpers.get(id(value)) is value:
            space[name] = _numba_helper(value)
    return space


def _clone(func: Callable, space: dict[str, Any]) -> Callable:
    """``func``'s code over the namespace ``space``."""
    clone = types.FunctionType(func.__code__, space, func.__name__, func.__defaults__, func.__closure__)
    clone.__qualname__, clone.__module__, clone.__doc__ = func.__qualname__, func.__module__, func.__doc__
    clone.__kwdefaults__ = func.__kwdefaults__
    return clone


def _for_numba(func: Callable) -> Callable:
    """``func`` as numba compiles it: the same code over a copy of its module's namespace in which
    the inlined helpers are numba functions (:func:`_numba_namespace`). The modules' own names
    stay the Python functions, so Python code (a task's methods, the single env's fast path)
    calls the same helpers interpreted, whatever has been compiled."""
    space: dict[str, Any] = {}
    clone = _clone(func, space)
    _numba_namespace(func, space)
    return clone


def _compile(func: Callable, signature: str) -> Any:
    """numba's dispatcher of ``func`` for ``signature`` alone (no other types compile later),
    cached where numba can write a cache, else uncached with one AccelWarning per process."""
    global _cache_usable
    import numba

    func = _for_numba(func)
    sig = eval(signature, _types_namespace())  # noqa: S307  (the kernel modules' own texts)
    if _cache_usable:
        try:
            return numba.njit(sig, cache=True, **_OPTIONS)(func)
        except RuntimeError as err:
            if "no locator available" not in str(err):
                raise
            _cache_usable = False
            warnings.warn(
                f"numba finds no writable place for its cache ({err}); the kernels are compiled at "
                "each start of a process (a few seconds). Set NUMBA_CACHE_DIR to a writable directory "
                "to keep them.", AccelWarning, stacklevel=4)
    return numba.njit(sig, cache=False, **_OPTIONS)(func)
