"""Numba set-up of the project's compiled loops: :func:`jit` and its cache, keyed by content.

Every module whose loops are decorated with :func:`jit` keeps their compiled code in
``cache_directory()/<module name>-<key>``. The key is a digest of the module's source and of the
keys of the compiled modules it imports (their loops and constants are compiled into its code, so
editing them must invalidate it too). Numba's own cache is keyed on the source file's folder; every
FMU extracts its copy of the packages to a fresh temporary folder, so that cache would never be
reused and each process would compile again (~10 s). The folder carries the module name because
cached code refers to modules by name, and an FMU's copy has its build's package name
(``emff_<hash>.orbit_plant…``).

A compiled module imports what its loops use (other compiled modules' loops and constants) at its
top, before its first :func:`jit`.
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import os
import sys

from numba import njit

_keys: dict[str, str] = {}      # module name → content key
_folders: dict[str, str] = {}   # source file → cache folder

_njit = njit(cache=True, error_model="numpy")   # non-finite results propagate and are named by callers


def cache_directory() -> str:
    """Root of the compiled code: ``$EMFF_CACHE_DIR``, else ``$XDG_CACHE_HOME/emff-fmi``
    (``~/.cache/emff-fmi``)."""
    return os.environ.get("EMFF_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "emff-fmi")


def _imported(source: bytes, package: str) -> set[str]:
    """Names of the modules the import statements of ``source`` may refer to."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def _register(module) -> None:
    """Give ``module`` its content key and cache folder (once)."""
    if module.__name__ in _keys:
        return
    with open(module.__file__, "rb") as file:
        source = file.read()
    digest = hashlib.sha256(source)
    for name in sorted(_imported(source, module.__package__ or "") & _keys.keys()):
        digest.update(_keys[name].encode())
    key = _keys[module.__name__] = digest.hexdigest()[:16]
    _folders[os.path.abspath(module.__file__)] = os.path.join(cache_directory(), f"{module.__name__}-{key}")


def jit(func):
    """``func`` compiled by numba in nopython mode, error model "numpy", cached by content."""
    _register(sys.modules[func.__module__])
    return _njit(func)


def _register_cache_locator() -> None:
    """Let numba find the compiled modules' code by content (module docstring), not by path.

    Uses numba's (internal) locator interface; if that is missing, numba's default caching applies.
    """
    from numba.core import caching
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)  # renamed in 0.6x
    if impl is None or not hasattr(impl, "_locator_classes") or not hasattr(caching, "_CacheLocator"):
        return

    class ContentCacheLocator(caching._CacheLocator):
        def __init__(self, py_func, directory):
            self._lineno = py_func.__code__.co_firstlineno
            self._directory = directory

        def get_cache_path(self):
            return self._directory

        def get_source_stamp(self):
            return os.path.basename(self._directory)

        def get_disambiguator(self):
            return str(self._lineno)

        @classmethod
        def from_function(cls, py_func, py_file):
            directory = _folders.get(os.path.abspath(py_file))
            if directory is None:
                return None
            locator = cls(py_func, directory)
            try:
                locator.ensure_cache_path()
            except OSError:
                return None
            return locator

    impl._locator_classes = [ContentCacheLocator] + list(impl._locator_classes)


_register_cache_locator()
