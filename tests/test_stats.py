import math

import numpy as np
import pytest

from pursuit_physics.stats import t_interval, t_quantile


@pytest.mark.parametrize("p", [0.6, 0.9, 0.975, 0.995])
def test_t_quantile_matches_the_closed_forms_of_df_1_2_and_4(p):
    assert t_quantile(p, 1) == pytest.approx(math.tan(math.pi * (p - 0.5)), rel=1e-10)
    assert t_quantile(p, 2) == pytest.approx((2 * p - 1) / math.sqrt(2 * p * (1 - p)), rel=1e-10)
    # df 4: t = sign * sqrt(4 (cos(acos(sqrt(alpha)) / 3) / sqrt(alpha) - 1)), alpha = 4 p (1 - p)
    alpha = 4 * p * (1 - p)
    q = math.cos(math.acos(math.sqrt(alpha)) / 3) / math.sqrt(alpha)
    assert t_quantile(p, 4) == pytest.approx(math.sqrt(4 * (q - 1)), rel=1e-9)


def test_t_quantile_for_every_df_including_those_between_table_rows():
    # the 97.5% quantiles as printed in tables (3 decimals), df 21-24 included
    printed = {3: 3.182, 9: 2.262, 21: 2.080, 22: 2.074, 23: 2.069, 24: 2.064, 30: 2.042, 60: 2.000, 120: 1.980}
    for df, value in printed.items():
        assert round(t_quantile(0.975, df), 3) == value
    quantiles = [t_quantile(0.975, df) for df in range(1, 200)]
    assert all(a > b for a, b in zip(quantiles, quantiles[1:], strict=False))  # falls with every df
    assert t_quantile(0.975, 1e7) == pytest.approx(1.959963984540054, rel=1e-6)  # the normal's
    assert t_quantile(0.025, 7) == -t_quantile(0.975, 7)
    with pytest.raises(ValueError):
        t_quantile(1.0, 3)


def test_t_interval():
    mean, ci, n = t_interval([1.0, 2.0, 3.0, 4.0, 5.0])
    half = t_quantile(0.975, 4) * np.std([1, 2, 3, 4, 5], ddof=1) / math.sqrt(5)
    assert (mean, n) == (3.0, 5) and ci == pytest.approx([3.0 - half, 3.0 + half])
    assert t_interval([2.5]) == (2.5, [2.5, 2.5], 1)
