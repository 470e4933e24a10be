"""Parameters: validation, and the closed-form contact numbers against a direct ODE integration."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bedload.dem import contact_duration, damping_coefficient
from bedload.dem.params import tilted_gravity
from bedload.errors import InputError

from dem_setup import D, params


@pytest.mark.parametrize(
    "field, value",
    [
        ("diameter", -1e-3),
        ("density", 0.0),
        ("restitution", 0.1),
        ("restitution", 1.2),
        ("friction", -0.1),
        ("stiffness_n", float("nan")),
        ("time_step", 1.0),
        ("cell_x", 2 * D),
        ("skin", 2 * D),
        ("dtype", "float16"),
        ("max_neighbors", 2),
    ],
)
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(InputError, match=field):
        params(**{field: value})


def test_default_time_step_is_a_tenth_of_the_contact_duration():
    p = params()
    assert p.time_step == pytest.approx(0.1 * math.pi * math.sqrt(0.5 * p.mass / p.stiffness_n), rel=1e-14)
    assert params(step_fraction=0.02).time_step == pytest.approx(0.2 * p.time_step, rel=1e-14)
    assert p.skin == pytest.approx(0.1 * D)


def test_tilted_gravity():
    g = tilted_gravity(0.05)
    assert g == pytest.approx((9.81 * math.sin(0.05), 0.0, -9.81 * math.cos(0.05)))


@pytest.mark.parametrize("e", [0.2, 0.5, 0.9, 0.99])
def test_dashpot_gives_the_restitution_of_a_non_tensile_contact(e):
    """Integrate m x'' = -max(k x + c x', 0) until the force vanishes: rebound speed / impact speed = e."""
    m, k, v0 = 2e-6, 1e3, 0.3
    c = damping_coefficient(m, k, e)

    def rhs(t, y):
        return [y[1], -(k * y[0] + c * y[1]) / m]

    def force_zero(t, y):
        return k * y[0] + c * y[1] if t > 0 else 1.0

    force_zero.terminal, force_zero.direction = True, -1
    sol = solve_ivp(rhs, (0, 10 * math.pi * math.sqrt(m / k)), [0.0, v0], events=force_zero, rtol=1e-12, atol=1e-16)
    t_end, (_, v_end) = sol.t_events[0][0], sol.y_events[0][0]
    assert -v_end / v0 == pytest.approx(e, rel=1e-8)
    assert t_end == pytest.approx(contact_duration(m, k, e), rel=1e-8)


def test_undamped_duration():
    assert contact_duration(1.0, 4.0) == pytest.approx(math.pi / 2.0, rel=1e-15)
    assert damping_coefficient(1.0, 4.0, 1.0) == 0.0
