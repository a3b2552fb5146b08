"""Shared fixtures: the shared real recording lives at <repo>/../shared/data."""
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
REC = DATA / "lh1_test_cal_first8s.rec.gz"
REC_JSON = DATA / "lh1_test_cal.rec.json"


@pytest.fixture(scope="session")
def session():
    if not REC.exists():
        pytest.skip(f"shared recording not found at {REC}")
    from software.darkroom.agreement import load_libsurvive_session
    return load_libsurvive_session(REC, REC_JSON)
