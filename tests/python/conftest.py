"""Shared pytest fixtures for the ddscara Python tests."""
from __future__ import annotations

import numpy as np
import pytest

import ddscara as dd


@pytest.fixture
def robot() -> "dd.Robot":
    """The seed's direct-drive platform."""
    return dd.Robot.paper_ddscara()


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so failures reproduce."""
    return np.random.default_rng(42)
