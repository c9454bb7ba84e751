"""Shared fixtures: where the published reference data lives."""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def reference_dir() -> Path | None:
    """The published reference data (``shared/reference`` beside the checkout), if present."""
    candidates = [os.environ.get("TRACKKIT_REFERENCE"),
                  Path(__file__).resolve().parents[2] / "shared" / "reference"]
    for candidate in candidates:
        if candidate and (Path(candidate) / "model_cases.json").is_file():
            return Path(candidate)
    return None


@pytest.fixture(scope="session")
def reference() -> Path:
    path = reference_dir()
    if path is None:
        pytest.skip("published reference data not found (set TRACKKIT_REFERENCE to shared/reference)")
    return path
