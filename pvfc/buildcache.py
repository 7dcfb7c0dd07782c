"""The one build cache of pvfc: every compiled artefact (controller and plant libraries, the bench's C
loop, FMUs, cross-built images) lives in a directory named by a hash of everything that went into it.

The key covers the source texts, the compiler's resolved path and its full `--version` text, and the
flags, so a change of any of them builds anew instead of serving a stale artefact. An artefact is built in
a temporary directory inside the cache and renamed into place with a completion marker, so processes that
share the cache (a sweep's pool, parallel CI jobs) never see half-written files and build the same key
at most once each.
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

_COMPLETE = ".complete"


class CompilerMissing(RuntimeError):
    pass


def default_cache_dir() -> Path:
    """$PVFC_BUILD_CACHE, else $XDG_CACHE_HOME/pvfc, else ~/.cache/pvfc."""
    env = os.environ.get("PVFC_BUILD_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "pvfc"


@functools.cache
def compiler_identity(cc: str) -> str:
    """Resolved path and full `--version` text of a compiler (or any tool): part of every cache key."""
    path = shutil.which(cc)
    if path is None:
        raise CompilerMissing(f"compiler {cc!r} not found on PATH")
    path = os.path.realpath(path)
    proc = subprocess.run([path, "--version"], capture_output=True, text=True, check=False)
    return f"{path}\n{proc.stdout}"


def cache_key(files: Mapping[str, str], *parts: object) -> str:
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    for part in parts:
        h.update(repr(part).encode() + b"\0")
    return h.hexdigest()[:20]


def cached_directory(cache_dir: Path, name: str, make: Callable[[Path], None]) -> Path:
    """`cache_dir/name`, made by make(work_dir) unless it is already complete."""
    cache_dir = Path(cache_dir)
    final = cache_dir / name
    if (final / _COMPLETE).exists():
        return final
    cache_dir.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=cache_dir))
    try:
        make(work)
        (work / _COMPLETE).write_text("ok\n")
        try:
            os.rename(work, final)
        except OSError:
            if not (final / _COMPLETE).exists():  # not a concurrent twin that finished first: a real failure
                raise
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return final
