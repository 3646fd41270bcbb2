"""Paths of the repository's committed fixtures (the tests need no network and no Rust build
beyond the installed module)."""
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def root():
    return ROOT
