import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(scope="session")
def model():
    from motioncue.model import load_model

    return load_model()


@pytest.fixture(scope="session")
def dsg(model):
    from motioncue.controller import design

    return design(model)


@pytest.fixture(scope="session")
def platform(dsg):
    from motioncue.geometry import load_platform

    return load_platform(model=dsg.model)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
