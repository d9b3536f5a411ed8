"""Bad input to the public MRS functions gives a ValueError naming the argument.

The public API is squidflow.mrs.velocity, pressure, solve, factorise (and the
.solve/.velocity/.pressure of what they return).  Numba would otherwise fail
with an unreadable typing error or, worse, compute garbage.
"""

from __future__ import annotations

import numpy as np
import pytest

import squidflow.mrs as mrs

N = 6
SRC = np.c_[np.cos(2 * np.pi * np.arange(N) / N), np.sin(2 * np.pi * np.arange(N) / N)]
FRC = np.arange(2 * N, dtype=float).reshape(N, 2) / 10
TGT = np.array([[0.1, 0.2], [2.0, -1.0], [0.0, 3.0]])
UB = np.tile([1.0, 0.0], (N, 1))
EPS = 0.1


def _velocity(**kw):
    args = dict(targets=TGT, sources=SRC, forces=FRC, eps=EPS, blob="cortez2001")
    args.update(kw)
    return mrs.velocity(**args)


def _pressure(**kw):
    args = dict(targets=TGT, sources=SRC, forces=FRC, eps=EPS, blob="cortez2001")
    args.update(kw)
    return mrs.pressure(**args)


def _solve(**kw):
    args = dict(sources=SRC, boundary_velocity=UB, eps=EPS, blob="cortez2001", free=False)
    args.update(kw)
    return mrs.solve(**args)


def _factorise(**kw):
    args = dict(sources=SRC, eps=EPS, blob="cortez2001", free=False)
    args.update(kw)
    return mrs.factorise(**args)


FIELD_FUNCS = [pytest.param(_velocity, id="velocity"), pytest.param(_pressure, id="pressure")]
SOLVE_FUNCS = [pytest.param(_solve, id="solve"), pytest.param(_factorise, id="factorise")]
ALL_FUNCS = FIELD_FUNCS + SOLVE_FUNCS


def test_good_input_runs():
    """The baseline calls used below are valid (so each failure is due to the one bad argument)."""
    assert _velocity().shape == (3, 2)
    assert _pressure().shape == (3,)
    assert _solve().forces.shape == (N, 2)
    assert _factorise().n_unknowns == 2 * N
    assert _factorise(free=True).n_unknowns == 2 * N + 3
    assert _solve(free=np.bool_(True)).forces.shape == (N, 2)


# ---------------------------------------------------------------------------
# point arrays
# ---------------------------------------------------------------------------

BAD_SHAPES = [
    pytest.param(np.zeros((N, 3)), r"shape \(n, 2\), got \(6, 3\)", id="n3"),
    pytest.param(np.zeros(2 * N), r"shape \(n, 2\), got \(12,\)", id="1d"),
    pytest.param(np.zeros((N, 2, 1)), r"shape \(n, 2\), got \(6, 2, 1\)", id="3d"),
    pytest.param(np.float64(1.0), r"shape \(n, 2\), got \(\)", id="scalar"),
    pytest.param("abc", r"array of numbers, got str", id="str"),
    pytest.param([[1.0, 2.0], [3.0]], r"array of numbers", id="ragged"),
]


@pytest.mark.parametrize("func", FIELD_FUNCS)
@pytest.mark.parametrize("bad, msg", BAD_SHAPES)
@pytest.mark.parametrize("arg", ["targets", "sources", "forces"])
def test_field_bad_shape(func, arg, bad, msg):
    with pytest.raises(ValueError, match=rf"^{arg}: .*{msg}"):
        func(**{arg: bad})


@pytest.mark.parametrize("func", SOLVE_FUNCS)
@pytest.mark.parametrize("bad, msg", BAD_SHAPES)
def test_solve_bad_source_shape(func, bad, msg):
    with pytest.raises(ValueError, match=rf"^sources: .*{msg}"):
        func(sources=bad)


@pytest.mark.parametrize("bad, msg", BAD_SHAPES)
def test_solve_bad_boundary_velocity_shape(bad, msg):
    with pytest.raises(ValueError, match=rf"^boundary_velocity: .*{msg}"):
        _solve(boundary_velocity=bad)


NONFINITE = [pytest.param(np.nan, id="nan"), pytest.param(np.inf, id="inf"),
             pytest.param(-np.inf, id="-inf")]


@pytest.mark.parametrize("value", NONFINITE)
@pytest.mark.parametrize("arg", ["targets", "sources", "forces"])
@pytest.mark.parametrize("func", FIELD_FUNCS)
def test_field_nonfinite(func, arg, value):
    base = {"targets": TGT, "sources": SRC, "forces": FRC}[arg].copy()
    base[1, 1] = value
    with pytest.raises(ValueError, match=rf"^{arg}: row 1 is not finite"):
        func(**{arg: base})


@pytest.mark.parametrize("value", NONFINITE)
@pytest.mark.parametrize("func", SOLVE_FUNCS)
def test_solve_nonfinite_sources(func, value):
    bad = SRC.copy()
    bad[2, 0] = value
    with pytest.raises(ValueError, match=r"^sources: row 2 is not finite"):
        func(sources=bad)


@pytest.mark.parametrize("value", NONFINITE)
def test_solve_nonfinite_boundary_velocity(value):
    bad = UB.copy()
    bad[3, 1] = value
    with pytest.raises(ValueError, match=r"^boundary_velocity: row 3 is not finite"):
        _solve(boundary_velocity=bad)


@pytest.mark.parametrize("func", ALL_FUNCS)
def test_empty_sources(func):
    kw = {"sources": np.empty((0, 2))}
    if func in (_velocity, _pressure):
        kw["forces"] = np.empty((0, 2))
    elif func is _solve:
        kw["boundary_velocity"] = np.empty((0, 2))
    with pytest.raises(ValueError, match=r"^sources: expected at least one point"):
        func(**kw)


@pytest.mark.parametrize("func", FIELD_FUNCS)
def test_forces_length_mismatch(func):
    with pytest.raises(ValueError, match=r"^forces: has 5 rows but sources has 6"):
        func(forces=FRC[:5])
    with pytest.raises(ValueError, match=r"^forces: has 7 rows but sources has 6"):
        func(forces=np.r_[FRC, FRC[:1]])


def test_boundary_velocity_length_mismatch():
    with pytest.raises(ValueError, match=r"^boundary_velocity: has 5 rows but sources has 6"):
        _solve(boundary_velocity=UB[:5])
    with pytest.raises(ValueError, match=r"^boundary_velocity: has 5 rows but sources has 6"):
        _solve(boundary_velocity=UB[:5], free=True)


@pytest.mark.parametrize("func", SOLVE_FUNCS)
def test_coincident_sources_rejected(func):
    bad = np.r_[SRC, SRC[4:5]]
    kw = {"sources": bad}
    if func is _solve:
        kw["boundary_velocity"] = np.tile([1.0, 0.0], (N + 1, 1))
    with pytest.raises(ValueError, match=r"^sources: points 4 and 6 coincide.*distinct"):
        func(**kw)


def test_coincident_sources_allowed_for_fields():
    """Documented: velocity/pressure accept coincident sources (the sum is defined)."""
    src = np.r_[SRC, SRC[:1]]
    frc = np.r_[FRC, FRC[:1]]
    u = mrs.velocity(TGT, src, frc, EPS)
    merged = FRC.copy()
    merged[0] *= 2
    np.testing.assert_allclose(u, mrs.velocity(TGT, SRC, merged, EPS), rtol=1e-13)


# ---------------------------------------------------------------------------
# eps, blob, free
# ---------------------------------------------------------------------------

BAD_EPS = [
    pytest.param(0.0, r"allowed: a finite number > 0", id="zero"),
    pytest.param(-0.1, r"allowed: a finite number > 0", id="negative"),
    pytest.param(np.nan, r"allowed: a finite number > 0", id="nan"),
    pytest.param(np.inf, r"allowed: a finite number > 0", id="inf"),
    pytest.param(-np.inf, r"allowed: a finite number > 0", id="-inf"),
    pytest.param("abc", r"expected a positive number, got 'abc'", id="str"),
    pytest.param(None, r"expected a positive number, got None", id="None"),
    pytest.param([0.1, 0.2], r"expected a positive number", id="list"),
    pytest.param(1j, r"expected a positive number", id="complex"),
]


@pytest.mark.parametrize("func", ALL_FUNCS)
@pytest.mark.parametrize("bad, msg", BAD_EPS)
def test_bad_eps(func, bad, msg):
    with pytest.raises(ValueError, match=rf"^eps: .*{msg}"):
        func(eps=bad)


@pytest.mark.parametrize("bad", ["0.1", True], ids=["numeric-str", "bool"])
def test_eps_rejects_str_and_bool(bad):
    with pytest.raises(ValueError, match=r"^eps: "):
        _velocity(eps=bad)


@pytest.mark.parametrize("func", ALL_FUNCS)
@pytest.mark.parametrize("bad", ["cortez", "Cortez2001", "", None, 0, ["cortez2001"]])
def test_unknown_blob(func, bad):
    with pytest.raises(ValueError, match=r"^blob: unknown blob .*allowed: 'cortez2001', 'cortez-common'"):
        func(blob=bad)


@pytest.mark.parametrize("func", SOLVE_FUNCS)
@pytest.mark.parametrize("bad", [1, 0, "True", None, 1.0, [True]])
def test_free_not_bool(func, bad):
    with pytest.raises(ValueError, match=r"^free: expected True or False"):
        func(free=bad)


# ---------------------------------------------------------------------------
# what solve/factorise return
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["velocity", "pressure"])
def test_solution_fields_validate_targets(method):
    sol = _solve(free=True)
    with pytest.raises(ValueError, match=r"^targets: expected shape \(n, 2\)"):
        getattr(sol, method)([1.0, 2.0])
    with pytest.raises(ValueError, match=r"^targets: row 0 is not finite"):
        getattr(sol, method)([[np.nan, 0.0]])


@pytest.mark.parametrize("bad", [
    pytest.param(UB[:5], id="short"),
    pytest.param(np.zeros((N, 3)), id="n3"),
    pytest.param(np.where(np.arange(2 * N).reshape(N, 2) == 3, np.nan, UB), id="nan"),
])
def test_factorisation_solve_validates(bad):
    fac = _factorise()
    with pytest.raises(ValueError, match=r"^boundary_velocity: "):
        fac.solve(bad)


def test_factorisation_solve_accepts_lists():
    fac = _factorise()
    np.testing.assert_array_equal(fac.solve(UB.tolist()).forces, fac.solve(UB).forces)


def test_complex_points_rejected():
    with pytest.raises(ValueError, match=r"^forces: "):
        _velocity(forces=FRC * (1 + 1j))
