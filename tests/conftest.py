import numpy as np
import pytest

import pinvsc


@pytest.fixture(scope="session")
def arm():
    return pinvsc.load_paper_arm()


@pytest.fixture(scope="session")
def ref(arm):
    return pinvsc.paper_reference(arm)


@pytest.fixture(scope="session")
def paper_runs(arm, ref):
    """The paper's non-optimal gains, saturation and sign (full records)."""
    return {sw: pinvsc.simulate(arm, ref, pinvsc.paper_vsc(sw)) for sw in ("sat", "sign")}


@pytest.fixture
def rng():
    return np.random.default_rng(0)
