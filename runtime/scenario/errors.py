"""The error every scenario check raises: one line naming the file and the key."""

from __future__ import annotations

import typing
from pathlib import Path


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the file and the key."""


def _fail(file: Path, key: str, msg: str) -> typing.NoReturn:
    raise ScenarioError(f"{file}: {key}: {msg}")
