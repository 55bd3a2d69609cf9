"""Numba set-up of the project's compiled loops: :func:`jit` and its cache, keyed by content.

Every module whose loops are decorated with :func:`jit` keeps their compiled code in
``cache_directory()/<module name>-<key>``. The key is a digest of the module's source and of the
keys of the compiled modules it imports (their loops and constants are compiled into its code, so
editing them must invalidate it too). Numba's own cache is keyed on the source file's folder; every
FMU extracts its copy of the packages to a fresh temporary folder, so that cache would never be
reused and each process would compile again (~10 s). The folder carries the module name because
cached code refers to modules by name, and an FMU's copy has its build's package name
(``emff_<hash>.<package>…``).

A compiled module imports what its loops use (other compiled modules' loops and constants) at its
top, before its first :func:`jit`.

A process that has to compile says so in one line on stderr (:func:`_announce_compiles`); a cache
folder that cannot be written is replaced by a per-user folder in the temporary directory, with a
one-line warning (:func:`cache_directory`). Both lines are printed once per process, however many
copies of this module (the project's, each build's FMUs') it holds.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import os
import re
import stat
import sys
import tempfile

import numba
from numba import njit

_keys: dict[str, str] = {}      # module name → content key
_folders: dict[str, str] = {}   # source file → cache folder

_njit = njit(cache=True, error_model="numpy")   # non-finite results propagate and are named by callers


def _say_once(kind: str, message: str) -> None:
    """Print ``message`` to stderr, the first time per process that a message of ``kind`` comes.
    The record is kept on the numba module, the one object every copy of this module shares."""
    said = numba.__dict__.setdefault("_emff_fmi_said", set())
    if kind not in said:
        said.add(kind)
        print(message, file=sys.stderr, flush=True)


def _configured_directory() -> str:
    """``$EMFF_CACHE_DIR``, else ``$XDG_CACHE_HOME/emff-fmi`` (``~/.cache/emff-fmi``)."""
    return os.environ.get("EMFF_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "emff-fmi")


def _fallback_directory() -> str:
    """A folder of this user in the temporary directory: ``<tmp>/emff-fmi-<uid>``."""
    user = os.getuid() if hasattr(os, "getuid") else os.environ.get("USERNAME", "user")
    return os.path.join(tempfile.gettempdir(), f"emff-fmi-{user}")


def _writable(folder: str, mode: int = 0o777) -> OSError | None:
    """None if ``folder`` exists or can be made (with ``mode``), and a file can be written in it;
    else the error."""
    try:
        os.makedirs(folder, mode=mode, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()
    except OSError as error:
        return error
    return None


def _private(folder: str) -> bool:
    """Whether ``folder`` (in a shared temporary directory) is this user's and not writable by others:
    numba's cache holds pickled code, which must come from no one else. (Without POSIX users, as on
    Windows, the temporary directory is the user's own.)"""
    if not hasattr(os, "getuid"):
        return True
    info = os.lstat(folder)
    return (info.st_uid == os.getuid() and stat.S_ISDIR(info.st_mode)
            and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH))


@functools.cache
def cache_directory() -> str | None:
    """Root of the compiled code, decided once per process: :func:`_configured_directory`; if that
    cannot be written, the per-user :func:`_fallback_directory` (one warning line); None if neither
    can be used (then numba's own cache applies, keyed by path: each FMU extraction compiles again)."""
    configured = _configured_directory()
    error = _writable(configured)
    if error is None:
        return configured
    fallback = _fallback_directory()
    if _writable(fallback, 0o700) is None and _private(fallback):
        _say_once("cache", f"emff: cannot write the kernel cache {configured} ({error.strerror or error}); "
                           f"using {fallback} (set EMFF_CACHE_DIR to a writable folder to keep it)")
        return fallback
    _say_once("cache", f"emff: cannot write the kernel cache {configured} ({error.strerror or error}) nor "
                       f"{fallback}; the numba kernels are compiled again in every process")
    return None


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
    root = cache_directory()
    if root is not None:
        _folders[os.path.abspath(module.__file__)] = os.path.join(root, f"{module.__name__}-{key}")


def jit(func):
    """``func`` compiled by numba in nopython mode, error model "numpy", cached by content."""
    _register(sys.modules[func.__module__])
    return _njit(func)


def record(cls):
    """A NamedTuple class whose instances the compiled loops take as one record, renamed
    ``<name>@<module>``: numba's dispatcher tells record types apart by class name, not module, so two
    copies of the sources in one process (a project package and an FMU's copy
    ``emff_<hash>.<package>``) would otherwise send every call of the second copy's loops through
    numba's slow typing path (~0.3 ms per call)."""
    cls.__name__ = f"{cls.__name__}@{cls.__module__}"
    return cls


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


def _announce_compiles() -> None:
    """Print one line when a loop of a compiled module is compiled rather than loaded from the
    cache (numba's ``numba:compile`` event fires on a cache miss only): the first time per process."""
    from numba.core import event

    class CompileNotice(event.Listener):
        def on_start(self, event):
            function = getattr((event.data or {}).get("dispatcher"), "py_func", None)
            module = getattr(function, "__module__", None)
            if module in _keys:
                short = re.sub(r"^emff_[0-9a-f]{12}\.", "", module)   # without the build's package name
                _say_once("compile", f"emff: compiling the numba kernels ({short} first) into "
                                     f"{cache_directory() or 'no cache'}: once per version of the sources, "
                                     f"1-2 min...")

        def on_end(self, event):
            pass

    event.register("numba:compile", CompileNotice())


_register_cache_locator()
_announce_compiles()
