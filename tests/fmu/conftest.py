import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from fmu_helpers import SLAVES  # noqa: E402


@pytest.fixture(scope="session")
def integrator_fmu(tmp_path_factory) -> Path:
    from flexlambda.fmu.builder import build_fmu

    return build_fmu(SLAVES / "Integrator.py", tmp_path_factory.mktemp("integrator"))
