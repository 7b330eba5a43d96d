"""The source hash that ties ``generated/`` to the ``symbolic/`` and ``codegen/`` sources."""

from __future__ import annotations

import hashlib
from pathlib import Path

HASHED_DIRS = ("symbolic", "codegen")


def hashed_files(root: Path) -> list[str]:
    """Repository-relative paths of the files whose content the hash covers, sorted."""
    files = []
    for d in HASHED_DIRS:
        files += [p.relative_to(root).as_posix() for p in (root / d).rglob("*.py")]
    return sorted(files)


def source_hash(root: Path, files: list[str]) -> str:
    """sha256 over ``path NUL content NUL`` of each file, in the given order.

    The runtime recomputes the same digest from the manifest's file list.
    """
    h = hashlib.sha256()
    for rel in files:
        h.update(rel.encode() + b"\0" + (root / rel).read_bytes() + b"\0")
    return h.hexdigest()
