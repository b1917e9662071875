"""Loopback fixtures: the GCS harness (`avvms.bench.gcs_harness.Harness`), always closed."""

from __future__ import annotations

import pytest

from avvms.bench.gcs_harness import Harness


@pytest.fixture
def harness(tmp_path):
    h = Harness(tmp_path)
    try:
        yield h
    finally:
        h.close()
