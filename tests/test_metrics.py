"""Metrics against hand-computed cases."""

import numpy as np
import pytest

from spsim.compare.metrics import crossing_position, l1_error, observed_orders


def test_l1_error_of_a_step():
    exact = np.array([1.0, 1.0, 0.0, 0.0])
    smeared = np.array([1.0, 0.75, 0.25, 0.0])
    assert l1_error(smeared, exact, np.full(4, 0.5)) == 0.25


def test_observed_orders():
    np.testing.assert_allclose(observed_orders([10, 20, 40], [0.4, 0.1, 0.05]), [2.0, 1.0])


def test_crossing_position():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    assert crossing_position(x, [2.0, 2.0, 1.0, 1.0], 1.5) == 1.5
    assert crossing_position(x, [2.0, 1.75, 1.25, 1.0], 1.5) == 1.5
    with pytest.raises(ValueError):
        crossing_position(x, [1.0, 1.0, 1.0, 1.0], 1.5)
