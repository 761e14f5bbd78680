"""Compiled or interpreted numerics: the one switch between them (docs/numerics.md §1).

Every per-step function of ``vehicle/`` (model, paths, guidance, fractional operators, observers,
controller, formation laws, the member step and its window loop) is written once, as plain Python
over floats, tuples of floats and float64 arrays, and decorated with :func:`kernel`. By default
``kernel`` compiles it with numba (``njit``); with ``SHOAL_JIT=0`` in the environment it returns
the function unchanged, so the same source runs in the interpreter for reading, debugging and
coverage. Both give bit-identical results on one machine (``tests/unit/test_compiled.py``).

Compiled code is cached on disk, keyed by a hash of every ``vehicle/`` module that defines
kernels or whose constants they compile in (``vehicle.fields``), so an edit of any of them makes a
fresh cache (numba itself only watches the file of the function it compiles, not the files of its
callees or of its constants). The cache lives in ``$SHOAL_CACHE_DIR`` or, by default,
``$XDG_CACHE_HOME/shoal`` (``~/.cache/shoal``). ``shoal compile`` fills it ahead of time.

Importing this module (or a module of kernels) changes nothing process-wide: ``SHOAL_JIT`` is only
read, numba's configuration is left alone, and each kernel's disk cache is found, and its
directory made, when the kernel is first compiled or loaded (:class:`_KernelCache`), not when it
is decorated.

Numerics rules that keep the two modes identical: no ``fastmath`` (so no reassociation and no
fused multiply-add), IEEE results instead of Python exceptions for float errors
(``error_model="numpy"``: 1/0 is inf, sqrt(−1) is nan; the runtime checks the state for
finiteness), and only math functions whose compiled version calls the same C library as CPython
(``math.hypot`` is avoided: CPython's own algorithm differs from the C library's in the last bit).
"""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar, cast

__all__ = ["JIT", "cache_dir", "cache_is_warm", "inlined", "kernel"]

F = TypeVar("F", bound=Callable[..., Any])

JIT: bool = os.environ.get("SHOAL_JIT", "1").strip() not in ("0", "false", "no", "off")
"""Whether :func:`kernel` compiles (``SHOAL_JIT`` unset or 1) or leaves functions interpreted (0)."""

_SOURCES = Path(__file__).resolve().parent
_COMPILED_IN = ("fields.py",)  # modules without kernels whose constants the kernels compile in


@functools.cache
def _source_hash() -> str:
    """A hash of every ``vehicle/`` module that defines kernels or gives them constants (numba itself
    checks its version)."""
    h = hashlib.sha256()
    for path in sorted(_SOURCES.glob("*.py")):
        text = path.read_bytes()
        kernels = b"@kernel" in text or b"@compiled.kernel" in text or b"@inlined" in text
        if kernels or path.name in _COMPILED_IN:
            h.update(path.name.encode())
            h.update(text)
    return h.hexdigest()[:16]


def cache_dir() -> Path:
    """Where compiled kernels are kept: one directory per version of the ``vehicle/`` sources."""
    root = os.environ.get("SHOAL_CACHE_DIR")
    base = Path(root) if root else Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "shoal"
    return base / f"kernels-{_source_hash()}"


def cache_is_warm() -> bool:
    """Whether compiled kernels of this version of the sources are on disk (else the next call compiles)."""
    d = cache_dir()
    return JIT and d.is_dir() and any(d.rglob("*.nbi"))


if JIT:
    import numba
    from numba.core import caching

    class _KernelLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba's cache locator for a kernel: a subdirectory of :func:`cache_dir` per source directory.

        numba's own ``UserProvidedCacheLocator`` reads the directory from its global configuration
        (``NUMBA_CACHE_DIR``); this one asks :func:`cache_dir` instead, so that nothing global is set.
        """

        def __init__(self, py_func: Callable[..., Any], py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(cache_dir() / self.get_suitable_cache_subpath(py_file))

        def get_cache_path(self) -> str:
            return self._cache_path

    class _KernelCacheImpl(caching.CompileResultCacheImpl):
        # numba's own locators after shoal's, for a source that is no file (shoal run from a zip)
        _locator_classes = [_KernelLocator, *caching.CompileResultCacheImpl._locator_classes]

    class _KernelCache(caching.FunctionCache):
        """numba's disk cache of one kernel, opened at the kernel's first compile or load.

        numba opens a function's cache (finds its directory, makes it, reads the source stamp) when
        the function is decorated, that is when its module is imported; this one waits until numba
        first asks it for a compiled version or hands it one to keep.
        """

        _impl_class = _KernelCacheImpl

        def __init__(self, py_func: Callable[..., Any]) -> None:
            self._py_func = py_func
            self._name = repr(py_func)
            self._opened = False

        def _open(self) -> None:
            if not self._opened:
                super().__init__(self._py_func)
                self._opened = True

        @property
        def cache_path(self) -> str:
            self._open()
            return cast(str, self._cache_path)

        def load_overload(self, sig: Any, target_context: Any) -> Any:
            self._open()
            return super().load_overload(sig, target_context)

        def save_overload(self, sig: Any, data: Any) -> None:
            self._open()
            super().save_overload(sig, data)

        def flush(self) -> None:
            self._open()
            super().flush()

    def _njit(fn: F, **options: Any) -> F:
        """``numba.njit(cache=True, ...)`` with the cache of :class:`_KernelCache` (the dispatcher's
        ``enable_caching`` with shoal's cache in place of numba's)."""
        dispatcher = numba.njit(error_model="numpy", nogil=True, **options)(fn)
        dispatcher._cache = _KernelCache(fn)
        return cast(F, dispatcher)

    def kernel(fn: F) -> F:
        """Compile ``fn`` with numba (nopython, cached on disk, IEEE float errors, no fastmath)."""
        return _njit(fn)

    def inlined(fn: F) -> F:
        """:func:`kernel`, inlined into its callers by numba itself: for small kernels that take
        arrays, whose calls would otherwise pay numba's reference counting of every array."""
        return _njit(fn, inline="always")

else:

    def kernel(fn: F) -> F:
        """``SHOAL_JIT=0``: leave ``fn`` as it is, to run in the interpreter."""
        return fn

    inlined = kernel
