import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def compact_fmu(tmp_path_factory):
    """CompactReducer.fmu built once per test session."""
    from reducer_fmu.fmu.build import build_fmu
    from reducer_fmu.reducers import get
    return build_fmu(get("compact"), tmp_path_factory.mktemp("fmu"))
