import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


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


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
