"""Shared pytest fixtures and paths."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENCODINGS = ROOT / "encodings"
# the peers' corpus lies beside the checkout (read-only); tests skip without it
CORPUS = ROOT.parent / "shared" / "corpus"


@pytest.fixture
def encodings() -> Path:
    return ENCODINGS
