"""The source hash that ties ``generated/`` to ``symbolic/`` and ``codegen/``; strict C.

Also the textual edit that makes CasADi's C pass the project's warnings (``strict_c``).
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

HASHED_DIRS = ("symbolic", "codegen")


def hashed_files(root: Path) -> list[str]:
    """Repository-relative paths of the files whose content the hash covers, sorted."""
    files = []
    for d in HASHED_DIRS:
        # the Python sources and the C templates of the controller package
        for pattern in ("*.py", "templates/*"):
            files += [p.relative_to(root).as_posix() for p in (root / d).rglob(pattern)]
    return sorted(files)


def source_hash(root: Path, files: list[str]) -> str:
    """sha256 over ``path NUL content NUL`` of each file, in the given order.

    The runtime recomputes the same digest from the manifest's file list.
    """
    h = hashlib.sha256()
    for rel in files:
        h.update(rel.encode() + b"\0" + (root / rel).read_bytes() + b"\0")
    return h.hexdigest()


_BODY_SIGNATURE = re.compile(
    r"^(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\) \{)$",
    re.MULTILINE,
)
_RELEASE_SIGNATURE = re.compile(
    r"^(CASADI_SYMBOL_EXPORT void \w+_release\(int mem\) \{)$", re.MULTILINE
)


def strict_c(source: str) -> str:
    """Mark the work arguments CasADi leaves unused, so ``-Wall -Wextra -Werror`` passes.

    A textual, deterministic edit: ``(void)`` casts at the top of each function body.
    """
    source = _BODY_SIGNATURE.sub(
        r"\1\n  (void)arg; (void)res; (void)iw; (void)w; (void)mem;", source
    )
    return _RELEASE_SIGNATURE.sub(r"\1\n  (void)mem;", source)
