"""The computer-assisted proof of the decrease condition (drift.proof.certificate) and its ball evaluator.

The references are independent of the code under test: CasADi's own double evaluation (the enclosures must
contain it), the NumPy model and the sampled search of drift.proof.sampled (a sampled violation
must never be proved; a counterexample must be one for the NumPy model too), and a synthetic system whose
critical level is known in closed form.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from drift.control.nmpc import NMPC
from drift.proof.arb import SUPPORTED_OPERATIONS, ArbFunction, UnsupportedOperation
from drift.proof.certificate import (
    CertificateSettings,
    certify_alpha,
    prove_alpha,
    prove_decrease,
    proved_set_levels,
)
from drift.proof.decrease import DecreaseFunctions, taylor_box_bound
from drift.proof.models import PREDICTION_MODEL, model_name, prediction_system
from drift.proof.sampled import decrease_margin, sample_ellipsoid, worst_decrease
from drift.scenarios import PAPER_ALPHA, PAPER_Q, PAPER_R
from drift.vehicle.constraints import Box

# CasADi's double evaluation of a graph of a few dozen well-conditioned operations differs from the exact
# value by a few hundred roundings of 2^-53 at most; 1e-12 relative (plus 1e-12 absolute near 0) bounds that
# with a wide margin while a wrong interval rule (an error of order 1) cannot hide in it.
RTOL = 1e-12


def _contains(ball, value: float, scale: float = 1.0) -> bool:
    lo, hi = float(ball.lower()), float(ball.upper())
    tol = RTOL * (abs(value) + scale)
    return lo - tol <= value <= hi + tol


def _many_ops() -> ca.Function:
    """An SX function of (x, y) in the box [0.2, 0.8] x [-0.6, 0.6] using every supported operation."""
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    smooth = [
        x + y,
        x - y,
        x * y,
        x / (1 + y * y),
        -x,
        y * y,
        2 * y,
        ca.sqrt(x),
        ca.exp(y),
        ca.expm1(y),
        ca.log(x),
        ca.log1p(x),
        x**y,
        x**3,
        x**2.5,
        y**2,
        1 / (2 + y),
        ca.hypot(x, y),
        ca.sin(x * 3),
        ca.cos(y * 2),
        ca.tan(x),
        ca.asin(y),
        ca.acos(y),
        ca.atan(y * 4),
        ca.atan2(y, x),
        ca.sinh(y),
        ca.cosh(y),
        ca.tanh(y),
        ca.asinh(y),
        ca.acosh(1 + x),
        ca.atanh(y),
        ca.erf(y),
    ]
    branching = [
        ca.fmin(x, y),
        ca.fmax(x, y),
        ca.fabs(y),
        ca.sign(y),
        ca.floor(3 * y),
        ca.ceil(3 * y),
        ca.if_else(y < x, x * y, y - x),
        ca.if_else(y <= 0.1, 1.0, 2.0),
        ca.if_else(y == 0.0, 3.0, 4.0),
        ca.if_else(y != 0.5, 5.0, 6.0),
        ca.logic_and(y > 0, x > 0.5),
        ca.logic_or(y > 0, x > 0.5),
        ca.logic_not(y > 0),
    ]
    return ca.Function("many", [ca.vertcat(x, y)], [ca.vertcat(*smooth), ca.vertcat(*branching)])


def test_the_test_function_exercises_most_rules():
    # the function above must really contain the operations it is meant to test
    met = ArbFunction(_many_ops()).operations
    assert met <= set(SUPPORTED_OPERATIONS)
    missing = set(SUPPORTED_OPERATIONS) - met - {"OP_ASSIGN"}  # SX functions copy values without it
    assert not missing, missing


def test_point_enclosures_contain_casadi_values(rng):
    f = _many_ops()
    af = ArbFunction(f)
    pts = np.column_stack([rng.uniform(0.2, 0.8, 200), rng.uniform(-0.6, 0.6, 200)])
    pts[0] = [0.5, 0.0]  # exact ties: sign(0), y == 0, floor(0)
    ev = af.evaluate([pts])
    for out in range(2):
        ref = np.array(f(pts.T)[out])  # (n_out_nz, N)
        for j in range(ref.shape[0]):
            for k in range(len(pts)):
                assert _contains(ev.values[out][j][k], ref[j, k]), (out, j, pts[k], ev.values[out][j][k], ref[j, k])


def test_box_enclosures_contain_casadi_values_inside(rng):
    f = _many_ops()
    af = ArbFunction(f)
    centres = np.column_stack([rng.uniform(0.3, 0.7, 40), rng.uniform(-0.5, 0.5, 40)])
    radii = np.full_like(centres, 0.05)
    ev = af.evaluate([centres], [radii])
    for k in range(len(centres)):
        inside = centres[k] + rng.uniform(-1, 1, (50, 2)) * radii[k]
        for out in range(2):
            ref = np.array(f(inside.T)[out])
            for j in range(ref.shape[0]):
                ball = ev.values[out][j][k]
                assert all(_contains(ball, v) for v in ref[j]), (out, j, centres[k], ball)


def test_undecided_branch_takes_the_hull_and_marks_the_box():
    x = ca.SX.sym("x")
    af = ArbFunction(ca.Function("relu", [x], [ca.fmax(x, 0.0), ca.if_else(x > 0, x, -x)]))
    ev = af.evaluate([np.array([[0.0], [1.5]])], [np.array([[1.0], [0.5]])])  # [-1, 1] and [1, 2]
    assert list(ev.regular) == [False, True]
    lo, hi = ev.bounds(0)
    assert lo[0, 0] <= 0.0 and hi[0, 0] >= 1.0  # max(x, 0) on [-1, 1] is [0, 1]
    # decided: exactly x on [1, 2]; arb stores radii with 30-bit mantissas, so the ends may move by ~1e-9
    assert lo[1, 0] <= 1.0 and hi[1, 0] >= 2.0 and lo[1, 0] >= 1.0 - 1e-8
    lo, hi = ev.bounds(1)
    assert lo[0, 0] <= -1.0 and hi[0, 0] >= 1.0  # hull of both branches


def test_an_operation_without_a_rule_raises_naming_it():
    x = ca.SX.sym("x")
    with pytest.raises(UnsupportedOperation, match="OP_FMOD"):
        ArbFunction(ca.Function("f", [x], [ca.fmod(x, 0.3) + 1]))
    X = ca.MX.sym("X")
    for not_sx in (ca.Function("f", [X], [2 * X]), "not a function"):
        with pytest.raises(TypeError, match="SX"):
            ArbFunction(not_sx)
    with pytest.raises(ValueError, match="precision"):
        ArbFunction(ca.Function("f", [x], [x]), precision=24)


def test_decrease_functions_enclose_the_numpy_margin(nmpc_system, nmpc_terminal, rng):
    # m at points of Omega_100 in arb against decrease_margin, the NumPy model (not CasADi): V ~ 100 with
    # about 1e-14 relative rounding in NumPy gives |error| < 1e-10; the margin itself is ~1e-2 to 1.
    fn = DecreaseFunctions(nmpc_system, nmpc_terminal)
    assert {"OP_FMIN", "OP_FMAX", "OP_LE", "OP_ASIN", "OP_ATAN"} <= fn.box.operations <= set(SUPPORTED_OPERATIONS)
    dx = sample_ellipsoid(nmpc_terminal.P, 100.0, 50, rng)
    z = np.linalg.solve(fn.V, dx.T).T
    ev = fn.point.evaluate([z])
    ref = decrease_margin(nmpc_system, nmpc_terminal, z @ fn.V.T)
    for k in range(len(z)):
        ball = ev.values[0][0][k]
        assert float(ball.lower()) - 1e-10 <= ref[k] <= float(ball.upper()) + 1e-10, (k, ball, ref[k])


def test_a_small_level_is_proved_and_sampling_agrees(nmpc_system, nmpc_terminal):
    proof = prove_decrease(nmpc_system, nmpc_terminal, 10.0)
    assert proof.proved, proof.summary()
    assert proof.reason == "" and proof.boxes > 0 and proof.worst_upper <= 0
    # f~(0, 0) vanishes only up to the rounding of the reference: the defect ball is tiny but not empty
    assert 0 <= proof.defect_level < 1e-9 * proof.alpha and proof.defect_bound < 1e-15
    # the proof cannot be right if a sample violates it
    assert worst_decrease(nmpc_system, nmpc_terminal, 10.0, n_samples=2000, seed=3).holds


@pytest.mark.parametrize("alpha", [PAPER_ALPHA, 1e4])
def test_a_sampled_violation_is_never_proved(nmpc_system, nmpc_terminal, alpha):
    sampled = worst_decrease(nmpc_system, nmpc_terminal, alpha, n_samples=2000, seed=3)
    assert not sampled.holds  # the reference: sampling finds m > 0 in Omega_alpha
    proof = prove_decrease(nmpc_system, nmpc_terminal, alpha)
    assert not proof.proved
    if proof.reason == "counterexample":  # it must be one for the NumPy model too
        dx = proof.counterexample
        assert decrease_margin(nmpc_system, nmpc_terminal, dx) > 0
        assert dx @ nmpc_terminal.P @ dx <= alpha * (1 + 1e-12)
        assert proof.counterexample_margin > 0 and proof.counterexample_level <= alpha * (1 + 1e-12)


# ------------------------------------------------------------------ a system with a known answer
A_SYN, B_SYN, C_SYN = 0.5, 1.0, 0.5
ALPHA_STAR = (math.sqrt(1 - C_SYN) / A_SYN - 1) / B_SYN
"""Critical level of the synthetic system: with V = dx'P dx, f(dx, K dx) = a (1 + b V) dx and Q* = c P,
m = V (a^2 (1 + b V)^2 - 1 + c), which is <= 0 exactly for V <= (sqrt(1 - c) / a - 1) / b = 0.41421..."""


@pytest.fixture(scope="module")
def synthetic():
    P = np.array([[2.0, 0.5], [0.5, 1.0]])
    K = np.array([[1.0, -2.0]])
    Bu = np.array([[0.3], [0.1]])
    dx, du = ca.SX.sym("dx", 2), ca.SX.sym("du", 1)
    V = ca.bilin(ca.DM(P), dx, dx)
    # the input term vanishes under du = K dx, so the feedback path is in the graph but the answer is known
    step = A_SYN * (1 + B_SYN * V) * dx + ca.mtimes(ca.DM(Bu), du - ca.mtimes(ca.DM(K), dx))
    system = SimpleNamespace(casadi_step=ca.Function("f", [dx, du], [step]))
    terminal = SimpleNamespace(P=P, K=K, Q_star=C_SYN * P)
    return system, terminal


def test_synthetic_below_the_known_level_is_proved_exactly(synthetic):
    proof = prove_decrease(*synthetic, 0.9 * ALPHA_STAR)
    assert proof.proved, proof.summary()
    assert proof.defect_level == 0.0 and proof.defect_bound == 0.0  # f(0) = 0 exactly: nothing left out


def test_synthetic_above_the_known_level_gives_a_true_counterexample(synthetic):
    system, terminal = synthetic
    proof = prove_decrease(system, terminal, 1.1 * ALPHA_STAR)
    assert not proof.proved and proof.reason == "counterexample"
    v = proof.counterexample @ terminal.P @ proof.counterexample
    assert ALPHA_STAR < v <= 1.1 * ALPHA_STAR * (1 + 1e-12)  # m > 0 only above the critical level
    assert proof.counterexample_level > ALPHA_STAR


def test_prove_alpha_brackets_the_known_level(synthetic):
    proof = prove_alpha(*synthetic, alpha_max=1.0, rtol=0.01)
    assert proof.proved
    assert 0.97 * ALPHA_STAR <= proof.alpha <= ALPHA_STAR  # never above the truth; close below it
    assert proof.alpha_unproved / proof.alpha - 1 <= 0.01 + 1e-12
    assert proof.attempts[0] == (1.0, False, proof.attempts[0][2])
    assert all(a <= ALPHA_STAR for a, ok, _ in proof.attempts if ok)


def test_the_proof_is_deterministic_and_the_options_agree(synthetic):
    a = prove_decrease(*synthetic, 0.8 * ALPHA_STAR)
    b = prove_decrease(*synthetic, 0.8 * ALPHA_STAR)
    assert (a.boxes, a.evaluated, a.hessians, a.worst_upper) == (b.boxes, b.evaluated, b.hessians, b.worst_upper)
    plain = CertificateSettings(inherit_hessian=False, clip_boxes=False, precision=80)
    c = prove_decrease(*synthetic, 0.8 * ALPHA_STAR, settings=plain)
    assert c.proved and c.hessians == c.evaluated


def test_a_budget_too_small_is_reported(nmpc_system, nmpc_terminal):
    proof = prove_decrease(nmpc_system, nmpc_terminal, 10.0, settings=CertificateSettings(max_boxes=5))
    assert not proof.proved and proof.reason == "budget"


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("max_boxes", 0),
        ("max_boxes", 2.5),
        ("min_half_width", 0.0),
        ("min_half_width", 1.0),
        ("batch_size", 0),
        ("max_origin_halvings", 0),
        ("precision", 32),
        ("inherit_hessian", 1),
        ("clip_boxes", "yes"),
    ],
)
def test_bad_settings_raise_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        CertificateSettings(**{field: value})
    with pytest.raises(dataclasses.FrozenInstanceError):
        CertificateSettings().max_boxes = 3


def test_bad_arguments_raise_naming_them(synthetic):
    system, terminal = synthetic
    for alpha in (-1.0, 0.0, math.nan, math.inf, True):
        with pytest.raises(ValueError, match="alpha"):
            prove_decrease(system, terminal, alpha)
    with pytest.raises(ValueError, match="rtol"):
        prove_alpha(system, terminal, alpha_max=1.0, rtol=0.0)
    with pytest.raises(ValueError, match="alpha_min"):
        prove_alpha(system, terminal, alpha_max=1.0, alpha_min=2.0)
    with pytest.raises(ValueError, match="settings"):
        prove_decrease(system, terminal, 0.1, settings={"max_boxes": 3})
    with pytest.raises(ValueError, match="terminal.P"):
        prove_decrease(system, SimpleNamespace(P=-np.eye(2), K=terminal.K, Q_star=terminal.Q_star), 0.1)
    with pytest.raises(ValueError, match="terminal.Q_star"):
        prove_decrease(system, SimpleNamespace(P=terminal.P, K=terminal.K, Q_star=np.eye(3)), 0.1)
    with pytest.raises(ValueError, match="casadi_step"):
        prove_decrease(system, SimpleNamespace(P=terminal.P, K=np.ones((2, 2)), Q_star=terminal.Q_star), 0.1)
    with pytest.raises(TypeError, match="casadi_step"):
        prove_decrease(SimpleNamespace(casadi_step=None), terminal, 0.1)


@pytest.mark.parametrize("alpha", [20.0, 160.0])
def test_the_box_bound_holds_at_sampled_points_of_the_box(nmpc_system, nmpc_terminal, rng, alpha):
    # taylor_box_bound must bound m, computed by the NumPy model, at every point of box and ball; boxes of a
    # tenth of the semi-axes around points of Omega_alpha, boundary boxes included (where the multiplier of
    # the ball acts).  The NumPy margin's rounding (~1e-12 here) is covered by the 1e-9 slack.
    fn = DecreaseFunctions(nmpc_system, nmpc_terminal)
    R2 = alpha / fn.M_bounds[0]
    centres = np.linalg.solve(fn.V, sample_ellipsoid(nmpc_terminal.P, alpha, 24, rng).T).T
    radii = np.full_like(centres, 0.1 * math.sqrt(alpha))
    pt = fn.point.evaluate([centres])
    bx = fn.box.evaluate([centres], [radii])
    assert np.mean(bx.regular) > 0.5  # a box that reaches the front tire's saturation is not (no Taylor form)
    for k in np.flatnonzero(bx.regular):
        g = [col[k] for col in pt.values[1]]
        bound, _ = taylor_box_bound(pt.values[0][0][k], g, fn.hessian(bx, k), centres[k], radii[k], R2)
        z = centres[k] + rng.uniform(-1, 1, (300, 3)) * radii[k]
        z = z[np.einsum("ij,ij->i", z, z) <= R2]
        m = decrease_margin(nmpc_system, nmpc_terminal, z @ fn.V.T)
        assert np.all(m <= float(bound.upper()) + 1e-9), (k, float(bound.upper()), m.max())


def _synthetic_margin(P: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """m of the synthetic system in closed form (see ALPHA_STAR), rows of dx (N, 2)."""
    v = np.einsum("ij,jk,ik->i", dx, P, dx)
    return v * (A_SYN**2 * (1 + B_SYN * v) ** 2 - 1 + C_SYN)


@pytest.mark.parametrize("fraction", [0.02, 0.05, 0.2])
def test_the_box_bound_is_above_the_exact_maximum(synthetic, fraction):
    # the closed-form m maximized on a 301 x 301 grid of box and ball: the bound may not be lower.  Small
    # boxes make the bound nearly tight (within ~20 % of max - m(c) at 0.05), so a wrong rule shows; centres
    # inside, just inside, on and just outside the boundary of Omega_alpha near the critical level.
    system, terminal = synthetic
    fn = DecreaseFunctions(system, terminal)
    alpha = 0.95 * ALPHA_STAR
    R2 = alpha / fn.M_bounds[0]
    grid = np.stack(np.meshgrid(np.linspace(-1, 1, 301), np.linspace(-1, 1, 301)), -1).reshape(-1, 2)
    for k in range(30):
        angle, radius = 2 * np.pi * k / 30, math.sqrt(R2) * (0.3, 0.6, 0.97, 1.0, 1.02)[k % 5]
        c = radius * np.array([math.cos(angle), math.sin(angle)])
        r = np.full(2, fraction * math.sqrt(alpha))
        pt, bx = fn.point.evaluate([c]), fn.box.evaluate([c], [r])
        bound, _ = taylor_box_bound(pt.values[0][0][0], [g[0] for g in pt.values[1]], fn.hessian(bx, 0), c, r, R2)
        z = c + grid * r
        z = z[np.einsum("ij,ij->i", z, z) <= R2]
        exact = _synthetic_margin(terminal.P, z @ fn.V.T).max()
        assert float(bound.upper()) >= exact - 1e-14, (c, r, float(bound.upper()), exact)


# ------------------------------------------------------------------ the set levels and the whole certificate
def _box(half):
    half = np.asarray(half, dtype=float)
    return Box(-half, half, [f"x{i}" for i in range(len(half))])


def test_proved_set_levels_bound_the_closed_forms_from_below(synthetic):
    # P = [[2, .5], [.5, 1]]: P^-1 = [[1, -.5], [-.5, 2]] / 1.75, so with half-widths (1/2, 1/2)
    # alpha_X = min(.25 * 1.75, .25 * 1.75 / 2) = 7/32, and K = [1, -2] gives K P^-1 K' = 11 / 1.75, so with
    # c = 1, alpha_U = 1.75 / 11 = 7/44 (both by hand, exact rationals)
    _, terminal = synthetic
    a_x, a_u = proved_set_levels(terminal.P, terminal.K, _box([0.5, 0.5]), _box([1.0]))
    assert 7 / 32 * (1 - 1e-14) <= a_x <= 7 / 32
    assert 7 / 44 * (1 - 1e-14) <= a_u < 7 / 44  # 7/44 is not a double: the bound is strictly below it


def test_proved_set_levels_reject_bad_input(synthetic):
    _, terminal = synthetic
    with pytest.raises(ValueError, match="origin-symmetric"):
        proved_set_levels(
            terminal.P, terminal.K, Box(np.array([-1.0, -1.0]), np.array([1.0, 2.0]), ["a", "b"]), _box([1.0])
        )
    with pytest.raises(ValueError, match="state_set must have 2"):
        proved_set_levels(terminal.P, terminal.K, _box([1.0, 1.0, 1.0]), _box([1.0]))
    with pytest.raises(ValueError, match="positive definite|singular"):
        proved_set_levels(np.array([[1.0, 0.0], [0.0, -1.0]]), terminal.K, _box([1.0, 1.0]), _box([1.0]))
    with pytest.raises(ValueError, match="precision"):
        proved_set_levels(terminal.P, terminal.K, _box([1.0, 1.0]), _box([1.0]), precision=20)


@pytest.mark.parametrize(
    ("state_half", "input_half", "binding"),
    [([0.5, 0.5], [2.0], "state"), ([5.0, 5.0], [1.0], "input"), ([5.0, 5.0], [5.0], "decrease")],
)
def test_certify_alpha_proves_the_binding_condition(synthetic, state_half, input_half, binding):
    # the three levels by hand: alpha_X = 7/32 (state), alpha_U = 7/44 (input), the decrease level ALPHA_STAR
    system, terminal = synthetic
    cert = certify_alpha(system, terminal, _box(state_half), _box(input_half), rtol=0.01, model="synthetic")
    assert cert.proved
    assert cert.alpha <= min(cert.alpha_state, cert.alpha_input, ALPHA_STAR)
    expected = {"state": 7 / 32, "input": 7 / 44, "decrease": ALPHA_STAR}[binding]
    low = 0.97 if binding == "decrease" else 1 - 1e-14  # the bisection stops within rtol below the critical level
    assert low * expected <= cert.alpha <= expected
    rec = cert.record()
    assert {"method", "model", "proved", "alpha", "boxes", "seconds"} <= set(rec)
    assert rec["alpha"] == cert.alpha and rec["proved"] is True and rec["boxes"] > 0 and rec["model"] == "synthetic"
    assert cert.alpha_max == min(cert.alpha_state, cert.alpha_input)  # no alpha_max given: the set levels
    if binding == "decrease":  # the top was the input level: it failed, and the bracket says where
        assert rec["alpha_unproved"] is not None and cert.alpha < rec["alpha_unproved"]


def test_certify_alpha_honours_alpha_max_and_checks_it(synthetic):
    system, terminal = synthetic
    cert = certify_alpha(system, terminal, _box([5.0, 5.0]), _box([5.0]), alpha_max=0.1, model="synthetic")
    assert cert.proved and cert.alpha == 0.1 and cert.alpha_max == 0.1 and cert.record()["alpha_unproved"] is None
    with pytest.raises(ValueError, match="alpha_max"):
        certify_alpha(system, terminal, _box([5.0, 5.0]), _box([5.0]), alpha_max=-1.0, model="synthetic")
    with pytest.raises(ValueError, match="model="):  # a record of a proved level names its map
        certify_alpha(system, terminal, _box([5.0, 5.0]), _box([5.0]), alpha_max=0.1)


# ------------------------------------------------------------------ the map the NMPC predicts with
@pytest.fixture(scope="module")
def prediction(nmpc_system):
    return prediction_system(nmpc_system)


def test_the_prediction_system_is_the_nmpcs_map_and_names_it(nmpc_system, nmpc_terminal, prediction, rng):
    # the reference: the NMPC's own prediction_step, evaluated by CasADi in doubles
    nmpc = NMPC(nmpc_system, PAPER_Q, PAPER_R, 15, nmpc_terminal, 100.0)
    own = nmpc.prediction_step()
    assert prediction.name == PREDICTION_MODEL and prediction_system(nmpc).name == PREDICTION_MODEL
    dx, du = rng.uniform(-0.5, 0.5, (3, 20)), rng.uniform(-500.0, 500.0, (2, 20))
    np.testing.assert_array_equal(np.array(prediction.casadi_step(dx, du)), np.array(own(dx, du)))
    assert np.array_equal(np.array(prediction.casadi_step(np.zeros(3), np.zeros(2))).ravel(), np.zeros(3))  # (A1)
    # it is not the plant's map: the rounded clip moves the successor
    assert np.max(np.abs(np.array(prediction.casadi_step(dx, du)) - np.array(nmpc_system.casadi_step(dx, du)))) > 0
    assert prediction.state_set == nmpc_system.state_set and prediction.input_set == nmpc_system.input_set
    # without the rounding, and for the other maps, the name is the system's own
    assert prediction_system(nmpc_system, smooth_rear_clip=False).name == "clip" == model_name(nmpc_system)
    assert model_name(dataclasses.replace(nmpc_system, discretization="euler")) == "clip, euler"
    with pytest.raises(ValueError, match="TransformedSystem"):
        prediction_system("not a system")
    with pytest.raises(ValueError, match="model="):
        model_name(SimpleNamespace(casadi_step=own))


def test_every_operation_of_the_prediction_map_has_a_rule_and_encloses_casadi(prediction, rng):
    f = prediction.casadi_step
    af = ArbFunction(f)  # UnsupportedOperation if the rounded clip used an operation without a rule
    assert {"OP_SQRT", "OP_FMIN", "OP_FMAX"} <= af.operations <= set(SUPPORTED_OPERATIONS)
    dx, du = rng.uniform(-1.0, 1.0, (50, 3)), rng.uniform(-1000.0, 1000.0, (50, 2))
    ev = af.evaluate([dx, du])
    ref = np.array(f(dx.T, du.T))
    for j in range(3):
        for k in range(len(dx)):
            assert _contains(ev.values[0][j][k], ref[j, k], scale=abs(ref[j, k]) + 1.0), (j, k)


def test_the_plant_level_is_refuted_on_the_prediction_map(nmpc_terminal, prediction):
    # the decrease condition of the prediction map fails below the plant's proved level (notebook 04): the
    # counterexample must be one for CasADi's double evaluation of the map too, and lie inside Omega
    alpha = 169.45
    proof = prove_decrease(prediction, nmpc_terminal, alpha)
    assert not proof.proved and proof.reason == "counterexample"
    dx = proof.counterexample
    du = nmpc_terminal.K @ dx
    nxt = np.array(prediction.casadi_step(dx, du)).ravel()
    P, Qs = nmpc_terminal.P, nmpc_terminal.Q_star
    assert nxt @ P @ nxt - dx @ P @ dx + dx @ Qs @ dx > 0
    assert dx @ P @ dx <= alpha * (1 + 1e-12)


def test_the_sampled_estimate_on_the_prediction_map_respects_its_proofs(nmpc_system, nmpc_terminal, prediction, rng):
    from drift.proof.sampled import estimate_alpha
    from drift.scenarios.dependable import PROVED_ALPHA

    dx, du = rng.uniform(-0.5, 0.5, (6, 3)), rng.uniform(-500.0, 500.0, (6, 2))
    stacked = prediction.step(dx, du)  # the ModelMap's own NumPy step: each point as CasADi evaluates it alone
    assert np.array_equal(stacked, np.array([np.array(prediction.casadi_step(a, b)).ravel() for a, b in zip(dx, du)]))
    est = estimate_alpha(prediction, nmpc_terminal)
    # no sample can violate the decrease below the level proved on this map; 169.45, below the level proved on the
    # plant's map (notebook 04), is refuted on this one by a proved counterexample (the test above)
    assert PROVED_ALPHA <= est.alpha_decrease < 169.45 <= estimate_alpha(nmpc_system, nmpc_terminal).alpha_decrease


# ------------------------------------------------------------------ progress
def test_the_proofs_progress_is_silent_when_off_and_on_stderr_when_forced(synthetic, capsys):
    system, terminal = synthetic
    boxes = (_box([5.0, 5.0]), _box([5.0]))
    quiet = certify_alpha(system, terminal, *boxes, rtol=0.01, model="synthetic", progress=False)
    assert capsys.readouterr() == ("", "")
    certify_alpha(system, terminal, *boxes, rtol=0.01, model="synthetic")  # default: off, stderr is no terminal here
    assert capsys.readouterr() == ("", "")
    shown = certify_alpha(system, terminal, *boxes, rtol=0.01, model="synthetic", progress=True)
    out, err = capsys.readouterr()
    assert out == "" and "alpha = " in err and "boxes" in err
    assert shown.record() | {"seconds": 0, "attempts": 0} == quiet.record() | {"seconds": 0, "attempts": 0}
    assert [a[:2] for a in shown.decrease.attempts] == [a[:2] for a in quiet.decrease.attempts]  # the same proof
    prove_decrease(system, terminal, 0.5 * ALPHA_STAR, progress=True)
    assert "alpha = " in capsys.readouterr().err
    prove_alpha(system, terminal, alpha_max=1.0, rtol=0.1, progress=False)
    assert capsys.readouterr() == ("", "")
