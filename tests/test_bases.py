"""Bernstein and B-spline bases, against textbook formulas."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bipcad import BIP, BSpline, Bernstein, InvalidParameter, bernstein, bspline_basis, resolve_basis, shapes
from _oracles import bernstein_formula, clamped_uniform_knots, cox_de_boor

T_GRID = np.linspace(0.0, 1.0, 101)


# ---------------------------------------------------------------- Bernstein
@pytest.mark.parametrize("n", [0, 1, 2, 3, 5, 8])
def test_bernstein_partition_of_unity_and_nonnegative(n):
    w = bernstein(T_GRID, n)
    assert w.shape == (len(T_GRID), n + 1)
    assert np.allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-14)
    assert np.all(w >= 0)
    assert np.all(w[1:-1] > 0)  # every weight is positive strictly inside (0, 1)


@pytest.mark.parametrize("n", [1, 2, 3, 6])
def test_bernstein_endpoints_interpolate(n):
    e0 = np.zeros(n + 1)
    e0[0] = 1
    e1 = np.zeros(n + 1)
    e1[-1] = 1
    assert np.array_equal(bernstein(0.0, n), e0)
    assert np.array_equal(bernstein(1.0, n), e1)


def test_bernstein_degree_3_explicit():
    for t in T_GRID:
        s = 1 - t
        expect = np.array([s ** 3, 3 * t * s ** 2, 3 * t ** 2 * s, t ** 3])
        assert np.allclose(bernstein(t, 3), expect, rtol=0, atol=1e-15)


@settings(max_examples=40)
@given(t=st.floats(0.0, 1.0), n=st.integers(0, 9))
def test_bernstein_matches_binomial_formula(t, n):
    w = bernstein(t, n)
    assert w.shape == (n + 1,)
    assert np.allclose(w, bernstein_formula(t, n), rtol=1e-12, atol=1e-15)


def test_bernstein_scalar_and_array_agree():
    ts = np.array([0.1, 0.5, 0.9])
    w = bernstein(ts, 4)
    for i, t in enumerate(ts):
        assert np.array_equal(w[i], bernstein(float(t), 4))


def test_bernstein_basis_object():
    b = Bernstein()
    assert b.domain(4) == (0.0, 1.0)
    assert np.allclose(b.weights(0.3, 4), bernstein_formula(0.3, 3))
    assert len(b.spans(4)) == 1 and b.spans(4)[0].controls == (0, 1, 2, 3)
    for bad in (-0.01, 1.01):
        with pytest.raises(InvalidParameter, match="outside"):
            b.weights(bad, 3)


@pytest.mark.parametrize("bad", [-1, 1.5, "x"])
def test_bernstein_bad_degree(bad):
    with pytest.raises((InvalidParameter, TypeError, ValueError)):
        bernstein(0.5, bad)


def test_non_finite_t():
    with pytest.raises(InvalidParameter, match="finite"):
        bernstein(np.nan, 3)
    with pytest.raises(InvalidParameter, match="finite"):
        BSpline(2).weights([0.5, np.inf], 4)


# ----------------------------------------------------------------- B-splines
@pytest.mark.parametrize("degree,n", [(1, 2), (1, 5), (2, 4), (3, 4), (3, 7), (4, 9)])
def test_bspline_partition_of_unity_nonnegative(degree, n):
    k = clamped_uniform_knots(n, degree)
    w = bspline_basis(T_GRID, degree, k)
    assert w.shape == (len(T_GRID), n)
    assert np.all(w >= -1e-15)
    assert np.allclose(w.sum(axis=1), 1.0, rtol=0, atol=1e-13)
    # clamped: the ends interpolate the first and last control
    assert w[0, 0] == pytest.approx(1.0) and w[-1, -1] == pytest.approx(1.0)


def test_bspline_degree1_uniform_is_hat_functions():
    n = 5  # knots 0 0 .25 .5 .75 1 1: hats centred on 0, .25, .5, .75, 1
    k = clamped_uniform_knots(n, 1)
    centres = np.linspace(0, 1, n)
    h = 0.25
    w = bspline_basis(T_GRID, 1, k)
    hats = np.clip(1 - np.abs(T_GRID[:, None] - centres[None, :]) / h, 0, None)
    assert np.allclose(w, hats, rtol=0, atol=1e-14)


def test_bspline_degree1_unclamped_uniform_hats():
    k = np.arange(8, dtype=float)  # 6 hats, domain [1, 6]
    t = np.linspace(1, 6, 51)
    w = bspline_basis(t, 1, k)
    hats = np.clip(1 - np.abs(t[:, None] - (np.arange(6) + 1)[None, :]), 0, None)
    assert np.allclose(w, hats, rtol=0, atol=1e-14)


def test_clamped_cubic_with_four_controls_is_bernstein():
    k = [0, 0, 0, 0, 1, 1, 1, 1]
    assert np.allclose(bspline_basis(T_GRID, 3, k), bernstein(T_GRID, 3), rtol=0, atol=1e-14)
    assert np.allclose(BSpline(3).weights(T_GRID, 4), bernstein(T_GRID, 3), rtol=0, atol=1e-14)


@pytest.mark.parametrize("degree,knots", [
    (2, [0, 0, 0, 0.1, 0.7, 1, 1, 1]),
    (3, [0, 0, 0, 0, 0.2, 0.3, 0.9, 1, 1, 1, 1]),
    (3, [0, 0, 0, 0, 0.5, 0.5, 1, 1, 1, 1]),  # a double interior knot
    (2, [0, 0, 0, 0.4, 0.4, 1, 1, 1]),  # multiplicity = degree: interpolation at 0.4
    (2, [-1, 0, 2, 3, 7, 8, 10]),  # unclamped, domain [2, 7]
    (1, [0, 0, 0.3, 0.35, 1, 1]),
])
def test_bspline_nonuniform_matches_cox_de_boor(degree, knots):
    n = len(knots) - degree - 1
    lo, hi = knots[degree], knots[n]
    ts = np.concatenate([np.linspace(lo, hi, 37), np.unique(np.clip(knots, lo, hi))])
    w = bspline_basis(ts, degree, knots)
    for i, t in enumerate(ts):
        assert np.allclose(w[i], cox_de_boor(t, degree, knots), rtol=0, atol=1e-13), t
        assert w[i].sum() == pytest.approx(1.0, abs=1e-13)
        assert np.all(w[i] >= -1e-15)


def test_bspline_multiplicity_equal_degree_interpolates():
    k = [0, 0, 0, 0.4, 0.4, 1, 1, 1]
    w = bspline_basis(0.4, 2, k)
    assert np.allclose(w, [0, 0, 1, 0, 0], atol=1e-14)  # N_2 = knots (0, .4, .4, 1) peaks there


@settings(max_examples=40)
@given(degree=st.integers(1, 4), extra=st.integers(0, 4), data=st.data())
def test_bspline_random_knots(degree, extra, data):
    n = degree + 1 + extra
    inner = sorted(data.draw(st.lists(st.floats(0.01, 0.99), min_size=extra, max_size=extra)))
    knots = [0.0] * (degree + 1) + inner + [1.0] * (degree + 1)
    t = data.draw(st.floats(0.0, 1.0))
    w = bspline_basis(t, degree, knots)
    assert w.shape == (n,)
    assert np.allclose(w, cox_de_boor(t, degree, knots), rtol=0, atol=1e-12)
    assert w.sum() == pytest.approx(1.0, abs=1e-12)
    # local support: N_i vanishes outside [k_i, k_{i+p+1}]
    for i in range(n):
        if t < knots[i] or t > knots[i + degree + 1]:
            assert w[i] == 0


def test_bspline_object_domain_and_spans():
    b = BSpline(2, knots=[0, 0, 0, 0.25, 0.25, 0.6, 1, 1, 1])
    assert b.domain(6) == (0.0, 1.0)
    spans = b.spans(6)
    assert [(s.start, s.stop) for s in spans] == [(0.0, 0.25), (0.25, 0.6), (0.6, 1.0)]
    for s in spans:
        mid = 0.5 * (s.start + s.stop)
        w = b.weights(mid, 6)
        assert set(np.flatnonzero(w > 0).tolist()) == set(s.controls)
        assert len(s.controls) == 3


def test_default_knots_are_clamped_uniform():
    b = BSpline(3)
    assert np.allclose(b.knot_vector(6), clamped_uniform_knots(6, 3))
    assert len(b.spans(6)) == 3


# -------------------------------------------------------------------- errors
def test_t_outside_bspline_domain():
    b = BSpline(2, knots=[-1, 0, 2, 3, 7, 8, 10])
    assert b.domain(4) == (2.0, 7.0)
    for bad in (1.99, 7.01, -5.0):
        with pytest.raises(InvalidParameter, match=r"outside the B-spline domain \[2, 7\]"):
            b.weights(bad, 4)
    assert b.weights(2.0, 4).sum() == pytest.approx(1.0)
    assert b.weights(7.0, 4).sum() == pytest.approx(1.0)


@pytest.mark.parametrize("degree,knots,n,match", [
    (2, [0, 0, 0, 1, 1, 1], 4, "need 7 knots, got 6"),
    (2, [0, 0, 0, 0.6, 0.4, 1, 1, 1], 5, "non-decreasing"),
    (2, [0, 0, 0, np.nan, 1, 1, 1], 4, "finite"),
    (2, [0, 0, 0, 0, 0, 0, 0], 4, "empty parameter domain"),
])
def test_bad_knots(degree, knots, n, match):
    with pytest.raises(InvalidParameter, match=match):
        BSpline(degree, knots).weights(0.5, n)


def test_too_few_controls_for_degree():
    with pytest.raises(InvalidParameter, match="at least 4 controls"):
        BSpline(3).weights(0.5, 3)


@pytest.mark.parametrize("degree", [0, -1, 2.5])
def test_bad_bspline_degree(degree):
    with pytest.raises(InvalidParameter):
        BSpline(degree)


def controls(n):
    return [shapes.box((1.0, 1.0, 1.0), center=(3.0 * i + 5, 5, 5)) for i in range(n)]


@pytest.mark.parametrize("name,suggest", [("bezeir", "bezier"), ("bsplin", "bspline"), ("lineer", "linear")])
def test_unknown_basis_name_suggests(name, suggest):
    with pytest.raises(InvalidParameter, match=rf"unknown basis '{name}'; did you mean '{suggest}'"):
        BIP.build(controls(3), basis=name)


def test_unknown_basis_name_without_close_match_lists_choices():
    with pytest.raises(InvalidParameter, match=r"choose one of .*bezier.*bspline.*linear"):
        resolve_basis("zzzzzzzz")


def test_basis_wrong_type():
    with pytest.raises(InvalidParameter, match="basis must be"):
        resolve_basis(3.0)


def test_bezier_takes_no_degree():
    with pytest.raises(InvalidParameter, match="Bezier basis takes no degree"):
        BIP.build(controls(3), basis="bezier", degree=2)


def test_basis_names_resolve():
    assert isinstance(resolve_basis(None), Bernstein)
    assert isinstance(resolve_basis(" Bernstein "), Bernstein)
    lin = resolve_basis("linear")
    assert isinstance(lin, BSpline) and lin.degree == 1
    cub = resolve_basis("bspline", degree=2, knots=[0, 0, 0, 0.5, 1, 1, 1])
    assert cub.degree == 2 and cub.knots == (0, 0, 0, 0.5, 1, 1, 1)
    assert resolve_basis(cub.describe()) == cub


def test_bip_rejects_t_outside_domain():
    bip = BIP.build(controls(3))
    for bad in (-0.1, 1.1):
        with pytest.raises(InvalidParameter, match="outside"):
            bip.evaluate(bad)
        with pytest.raises(InvalidParameter, match="outside"):
            bip.mesh(bad)
    with pytest.raises(InvalidParameter, match="outside"):
        bip.evaluate([0.2, 1.5])
    pw = BIP.build(controls(5), basis="bspline", degree=2)
    with pytest.raises(InvalidParameter, match="outside"):
        pw.evaluate(1.2)
    with pytest.raises(InvalidParameter, match="outside"):
        pw.piece(-0.2)


def test_bip_weights_follow_the_basis():
    bip = BIP.build(controls(4))
    assert np.allclose(bip.weights(0.3), bernstein_formula(0.3, 3))
    lin = BIP.build(controls(2), basis="linear")
    assert np.allclose(lin.weights(0.3), [0.7, 0.3])


def test_messages_show_numbers_as_written_not_numpy_reprs():
    from bipcad.core.bases import BSpline, bernstein
    from bipcad.core.errors import InvalidParameter

    with pytest.raises(InvalidParameter) as err:
        BSpline(3, knots=[0, 0, 0, 0, 0.5, 0.4, 1, 1, 1, 1]).weights(0.5, 6)
    assert "[0, 0, 0, 0, 0.5, 0.4, 1, 1, 1, 1]" in str(err.value) and "np." not in str(err.value)
    with pytest.raises(InvalidParameter, match=r"got \[0.1, nan\]$"):
        bernstein(np.array([0.1, np.nan]), 3)
