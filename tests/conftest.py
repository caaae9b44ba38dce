import numpy as np
import pytest

from pursuit_physics.maps import bundled_maps


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


BUNDLED = bundled_maps()
