"""The one build cache of pvfc: every compiled artefact (controller and plant libraries, the bench's C
loop, FMUs, cross-built images) lives in a directory named by a hash of everything that went into it.

The key covers the source texts, the compiler's resolved path and its full `--version` text, and the
flags, so a change of any of them builds anew instead of serving a stale artefact. An artefact is built in
a temporary directory inside the cache and renamed into place with a completion marker, so processes that
share the cache (a sweep's pool, test workers, parallel CI jobs) never see half-written files; a process
that finds another building the same entry waits for it (an advisory lock where fcntl exists), so each entry
is built once. The marker lists every file of the entry with its sha256 and size, checked at every
use: an entry that never completed, whose files were truncated or overwritten since, or that an older
pvfc built, is moved aside and rebuilt. A cache that cannot be used (a file, not writable) is a CacheError
naming its path.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path

_COMPLETE = ".complete"
# First line of the completion marker; the lines after it record every file of the entry (sha256, size, path)
_MANIFEST = "pvfc build cache entry 2"


class CompilerMissing(RuntimeError):
    pass


class CacheError(RuntimeError):
    """The build cache cannot be used (not a directory, not writable, an entry that cannot be replaced);
    the message names the path."""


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


def _manifest(directory: Path) -> str:
    """The completion marker's text: every file of the entry with its sha256 and size."""
    lines = [_MANIFEST]
    for path in sorted(p for p in directory.rglob("*") if p.is_file() and p.name != _COMPLETE):
        lines.append(f"{hashlib.sha256(path.read_bytes()).hexdigest()} {path.stat().st_size} "
                     f"{path.relative_to(directory).as_posix()}")
    return "\n".join(lines) + "\n"


def entry_problem(entry: Path) -> str | None:
    """None when `entry` is a complete cache entry whose files are those it was built with, else what is
    wrong with it (missing, never completed, built by an older pvfc, a file damaged or removed)."""
    try:
        recorded = (entry / _COMPLETE).read_text(encoding="utf-8")
        if not recorded.startswith(_MANIFEST + "\n"):
            return "no completion marker with the list of its files (built by an older pvfc?)"
        if recorded != _manifest(entry):
            return "its files differ from those recorded when it was built (truncated, damaged or removed)"
    except FileNotFoundError:
        return "no completion marker (a build that never finished)" if os.path.lexists(entry) else "missing"
    except (OSError, UnicodeDecodeError) as exc:
        return f"unreadable: {getattr(exc, 'strerror', None) or exc}"
    return None


def _cache_error(cache_dir: Path, exc: OSError, what: str) -> CacheError:
    env = os.environ.get("PVFC_BUILD_CACHE")
    named = f"$PVFC_BUILD_CACHE={cache_dir}" if env and Path(env) == cache_dir else f"build cache {cache_dir}"
    reason = "it (or a folder above it) is not a directory" if isinstance(exc, (FileExistsError,
                                                                              NotADirectoryError)) \
        else (exc.strerror or str(exc))
    return CacheError(f"{named}: {what}: {reason}")


def _discard(cache_dir: Path, entry: Path, problem: str) -> None:
    """Move a damaged or incomplete entry out of the way (renamed first, so that no process sees it half
    deleted), then delete it."""
    try:
        aside = Path(tempfile.mkdtemp(prefix=".stale-", dir=cache_dir))
    except OSError as exc:
        raise _cache_error(cache_dir, exc, "cannot make room for a rebuilt entry") from exc
    try:
        os.rename(entry, aside / "entry")
    except FileNotFoundError:
        pass  # a concurrent process discarded it first
    except OSError as exc:
        shutil.rmtree(aside, ignore_errors=True)
        raise CacheError(f"cache entry {entry} is damaged ({problem}) and cannot be replaced: "
                         f"{exc.strerror or exc}; delete it") from exc
    shutil.rmtree(aside, ignore_errors=True)


def cached_directory(cache_dir: Path, name: str, make: Callable[[Path], None]) -> Path:
    """`cache_dir/name`, made by make(work_dir) unless it is already complete and undamaged. An entry that
    is incomplete, damaged or from an older pvfc is rebuilt; CacheError (naming the path) when the cache
    cannot be used."""
    cache_dir = Path(cache_dir)
    final = cache_dir / name
    if entry_problem(final) is None:
        return final
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _cache_error(cache_dir, exc, "cannot create a build directory in it") from exc
    with _entry_lock(cache_dir, name):
        if entry_problem(final) is None:  # a concurrent process built it while this one waited
            return final
        return _build_entry(cache_dir, final, make)


@contextlib.contextmanager
def _entry_lock(cache_dir: Path, name: str) -> Iterator[None]:
    """Processes building the same entry wait for the first one instead of building it twice (an advisory
    lock on a file beside the entry; without fcntl, or where the lock file cannot be made, no waiting: the
    build is still atomic)."""
    try:
        import fcntl
        locks = cache_dir / ".locks"  # kept: removing a lock file another process waits on would race
        locks.mkdir(exist_ok=True)
        fd = os.open(locks / f"{name}.lock", os.O_CREAT | os.O_RDWR, 0o644)
    except (ImportError, OSError):
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _build_entry(cache_dir: Path, final: Path, make: Callable[[Path], None]) -> Path:
    try:
        work = Path(tempfile.mkdtemp(prefix=".build-", dir=cache_dir))
    except OSError as exc:
        raise _cache_error(cache_dir, exc, "cannot create a build directory in it") from exc
    try:
        make(work)
        (work / _COMPLETE).write_text(_manifest(work), encoding="utf-8")
        problem = entry_problem(final)  # again: a concurrent twin may have finished meanwhile
        if problem is not None and problem != "missing":
            _discard(cache_dir, final, problem)
        try:
            os.rename(work, final)
        except OSError as exc:
            if entry_problem(final) is not None:  # not a concurrent twin that finished first: a real failure
                raise CacheError(f"cache entry {final}: cannot put the new build in place: "
                                 f"{exc.strerror or exc}") from exc
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return final
