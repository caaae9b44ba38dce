"""The compiled kernels' draws are numpy's own: the same numbers from the same generator."""

import os
import subprocess
import sys

import numpy as np
import pytest

from pursuit_physics.draws import bounded, generator_handle, uniform

BIT_GENERATORS = (np.random.PCG64, np.random.MT19937, np.random.Philox, np.random.SFC64)


def _same_stream(bits: type, high: int) -> bool:
    """Draws through the handle interleaved as a learner makes them, against numpy's own calls."""
    mine, numpys = np.random.Generator(bits(5)), np.random.Generator(bits(5))
    handle = generator_handle(mine)
    got = [uniform(handle) for _ in range(7)] + [bounded(handle, high) for _ in range(300)] + [uniform(handle)]
    expected = [*numpys.random(7), *numpys.integers(high, size=300), numpys.random()]
    # the generators are in the same state after: numpy's next draws agree too (PCG64's buffered 32 bits included)
    after = np.array_equal(mine.integers(6, size=9), numpys.integers(6, size=9))
    return np.array_equal(np.array(got, dtype=np.float64), np.array(expected, dtype=np.float64)) and after


@pytest.mark.parametrize("bits", BIT_GENERATORS)
@pytest.mark.parametrize("high", [1, 2, 5, 6, 7, 1000, 2**31 + 11, 2**32])
def test_compiled_draws_are_numpys_draws(bits, high):
    assert _same_stream(bits, high)


def test_a_set_state_is_the_state_the_handle_draws_from():
    rng = np.random.default_rng(3)
    handle = generator_handle(rng)
    saved = rng.bit_generator.state
    first = [uniform(handle) for _ in range(5)]
    rng.bit_generator.state = saved  # as a resumed run does
    assert [uniform(handle) for _ in range(5)] == first
    assert bounded(handle, 1) == 0 and rng.random() == np.random.Generator(np.random.PCG64(3)).random(6)[5]


@pytest.mark.slow
def test_the_draws_are_numpys_without_the_jit_too():
    code = (
        "import numpy as np\n"
        "from tests.test_draws import BIT_GENERATORS, _same_stream\n"
        "print(all(_same_stream(b, h) for b in BIT_GENERATORS for h in (1, 6, 2**32)))\n"
    )
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=root,
        env={**os.environ, "NUMBA_DISABLE_JIT": "1"},
    )
    assert out.stdout.strip() == "True"
