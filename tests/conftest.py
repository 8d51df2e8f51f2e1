import os
import sys
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# the test helpers (tests/_support: independent oracles, router plumbing) import as ``_support``
sys.path.insert(0, str(Path(__file__).resolve().parent))


@pytest.fixture(scope="session")
def model():
    from motioncue.control.model import load_model

    return load_model()


@pytest.fixture(scope="session")
def dsg(model):
    from motioncue.control.controller import design

    return design(model)


@pytest.fixture(scope="session")
def platform(dsg):
    from motioncue.rig import platform_for

    return platform_for(dsg)


@pytest.fixture(scope="session")
def oracle(platform, model, dsg):
    """Independent limits of the default platform (tests/_support/oracle.py)."""
    from _support.oracle import Oracle

    return Oracle.of(platform, model, dsg.config.voltage_limit_v)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
