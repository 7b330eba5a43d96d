"""Shared fixtures: the compiled library and packed Table I parameter vectors."""

from __future__ import annotations

import numpy as np
import pytest

from runtime.library import Library
from runtime.params import ModelParams, pack


@pytest.fixture(scope="session")
def lib() -> Library:
    return Library()


@pytest.fixture(scope="session")
def vectors(lib: Library) -> dict[str, np.ndarray]:
    """Table I parameter vectors, packed in manifest order."""
    p = ModelParams()
    return {
        name: pack(lib.parameter_fields(name), getattr(p, name).fields(), name)
        for name in ("uav", "arm", "load", "world")
    }


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)
