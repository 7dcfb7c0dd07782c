"""Output directories named on the command line: created, or refused with the option and the reason."""
from __future__ import annotations

from pathlib import Path

from pvfc.modeling.spec import SpecError


def output_dir(path: Path | str, option: str) -> Path:
    """`path` as an existing directory (created with its parents), else SpecError naming `option`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise SpecError(f"{option} {path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a regular file, no permission, read-only file system, ...
        raise SpecError(f"{option} {path}: cannot create the directory: {exc.strerror or exc}") from exc
    return path
