"""Coded <-> natural conversion (Factor, to_coded, to_natural)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from cotcal.design.coding import Factor, factors_from_mapping, to_coded, to_natural
from cotcal.errors import ConfigError

# Table 9 of Zhang et al. (2026) as printed: X1 level -1 = 0.51 > level +1 = 0.39 (reversed).
TABLE9 = [
    Factor("X1_restitution", 0.51, 0.39),
    Factor("X2_rolling", 0.14, 0.16),
    Factor("X3_static", 0.74, 0.89),
    Factor("X4_surface_energy", 1.3, 1.7),
]


def test_center_and_half_range():
    factor = Factor("X4", 1.3, 1.7)
    assert factor.center == pytest.approx(1.5)
    assert factor.half_range == pytest.approx(0.2)
    assert not factor.reversed
    assert factor.natural_bounds == (1.3, 1.7)


def test_reversed_factor_maps_low_to_minus_one():
    factor = TABLE9[0]
    assert factor.reversed
    assert factor.half_range == pytest.approx(-0.06)
    assert factor.natural_bounds == (0.39, 0.51)
    np.testing.assert_allclose(factor.code([0.51, 0.45, 0.39]), [-1.0, 0.0, 1.0], atol=1e-12)


def test_table9_levels_code_to_minus_one_zero_plus_one():
    natural = [[0.51, 0.14, 0.74, 1.3], [0.45, 0.15, 0.815, 1.5], [0.39, 0.16, 0.89, 1.7]]
    coded = to_coded(natural, TABLE9)
    np.testing.assert_allclose(coded, [[-1] * 4, [0] * 4, [1] * 4], atol=1e-12)


def test_single_point_is_accepted_as_one_row():
    coded = to_coded([0.45, 0.15, 0.815, 1.5], TABLE9)
    assert coded.shape == (1, 4)


@given(
    st.lists(
        st.tuples(*[st.floats(-3, 3, allow_nan=False) for _ in range(4)]), min_size=1, max_size=20
    )
)
def test_round_trip_coded_natural_coded(rows):
    coded = np.array(rows, dtype=float)
    np.testing.assert_allclose(to_coded(to_natural(coded, TABLE9), TABLE9), coded, atol=1e-9)


@given(
    st.floats(-1e3, 1e3, allow_nan=False),
    st.floats(0.01, 1e3, allow_nan=False),
    st.floats(-1e4, 1e4, allow_nan=False),
    st.booleans(),
)
def test_round_trip_natural_coded_natural(low, width, value, flip):
    factor = Factor("f", low + width, low) if flip else Factor("f", low, low + width)
    assert float(factor.decode(factor.code(value))) == pytest.approx(value, rel=1e-9, abs=1e-9)


def test_from_values_is_ascending():
    factor = Factor.from_values("X1", [0.51, 0.39, 0.45])
    assert (factor.low, factor.high) == (0.39, 0.51)


def test_factors_from_mapping_keeps_order_and_direction():
    factors = factors_from_mapping({"B": (2.0, 1.0), "A": (0.0, 1.0)})
    assert [f.name for f in factors] == ["B", "A"]
    assert factors[0].reversed


def test_equal_levels_rejected():
    with pytest.raises(ConfigError, match=r"factor 'X4'.*both 1.5.*must differ"):
        Factor("X4", 1.5, 1.5)


def test_non_finite_level_rejected():
    with pytest.raises(ConfigError, match=r"factor 'X4': level high must be a finite number"):
        Factor("X4", 1.3, float("nan"))


def test_constant_column_cannot_define_levels():
    with pytest.raises(ConfigError, match=r"every run has the same value 0.5"):
        Factor.from_values("X1", [0.5, 0.5])


def test_wrong_number_of_columns():
    with pytest.raises(ConfigError, match=r"one column per factor \(4"):
        to_coded([[0.1, 0.2]], TABLE9)
