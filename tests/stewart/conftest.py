import pytest

from _physics_rig import build


@pytest.fixture(scope="module")
def rig():
    return build()
