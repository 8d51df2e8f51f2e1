import pytest

from _support.physics_rig import build


@pytest.fixture(scope="module")
def rig():
    return build()
