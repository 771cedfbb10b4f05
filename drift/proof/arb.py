"""CasADi SX functions evaluated in outward-rounded ball arithmetic (python-flint's ``arb``, imported on first use).

:class:`ArbFunction` reads the instruction list of an SX :class:`casadi.Function` once and runs it on a batch of points
or boxes; every value is an ``arb`` ball, so the result encloses the exact real value of the expression graph (its
constants the graph's doubles) over every input box. A branching operation (fmin, fmax, fabs, sign, comparisons,
if_else, floor, ceil, atan2) not decided on a box returns the hull of both branches and marks the box irregular
(:attr:`ArbEvaluation.regular`); a singular smooth operation gives a non-finite ball.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

__all__ = [
    "ArbFunction",
    "ArbEvaluation",
    "UnsupportedOperation",
    "SUPPORTED_OPERATIONS",
    "import_flint",
    "upper_double",
    "lower_double",
]

_OP_NAMES = {getattr(ca, a): a for a in dir(ca) if a.startswith("OP_")}


class UnsupportedOperation(NotImplementedError):
    """A CasADi operation that :class:`ArbFunction` has no interval rule for."""


def import_flint() -> Any:
    """The ``flint`` module, or an :class:`ImportError` that says how to install python-flint."""
    try:
        import flint
    except ImportError as err:  # pragma: no cover - depends on the environment
        raise ImportError(
            "drift.proof.arb needs python-flint (ball arithmetic): pip install 'python-flint>=0.6'"
        ) from err
    return flint


def upper_double(x: Any) -> float:
    """A double >= every real number in the ball ``x`` (+inf if the ball is not finite).

    Parameters
    ----------
    x : flint.arb
    """
    u = x.upper()
    return float(np.nextafter(float(u), np.inf)) if u.is_finite() else math.inf


def lower_double(x: Any) -> float:
    """A double <= every real number in the ball ``x`` (-inf if the ball is not finite).

    Parameters
    ----------
    x : flint.arb
    """
    lo = x.lower()
    return float(np.nextafter(float(lo), -np.inf)) if lo.is_finite() else -math.inf


# ------------------------------------------------------------------ interval rules
_RULES: dict[int, tuple[int, Callable]] | None = None
"""op -> (arity, vector rule); built on first use."""


def _rules() -> dict[int, tuple[int, Callable]]:
    """``op -> (arity, rule)``; a rule maps batch lists of arguments to (values, None or per-box "undecided" bools)."""
    global _RULES
    if _RULES is not None:
        return _RULES
    flint = import_flint()
    arb = flint.arb
    zero, one, either = arb(0), arb(1), arb("0.5 +/- 0.5")

    def smooth1(f):
        return lambda a: (list(map(f, a)), None)

    def smooth2(f):
        return lambda a, b: (list(map(f, a, b)), None)

    def sq(x):
        if x > 0 or x < 0:
            return x * x
        u = x.abs_upper()
        return zero.union(u * u)  # [0, max|x|^2]: tighter than x*x when x contains 0

    def ipow(x, k: int):
        if k == 0:
            return one
        if k < 0:
            return one / ipow(x, -k)
        if k % 2 == 0:
            return ipow(sq(x), k // 2)
        return x * ipow(x, k - 1)

    def power(x, y):
        if y.is_exact() and y.is_integer():
            return ipow(x, int(y.unique_fmpz()))
        return x**y

    def branch(decide):
        # decide(a, b) -> (value, decided); vector form collects the undecided boxes
        def rule(*args):
            out = list(map(decide, *args))
            return [v for v, _ in out], [not d for _, d in out]

        return rule

    def truth(certain_true: bool, certain_false: bool):
        if certain_true:
            return one, True
        if certain_false:
            return zero, True
        return either, False  # {0, 1} -> hull [0, 1]

    def fmin(a, b):
        if a <= b:
            return a, True
        if a >= b:
            return b, True
        return a.union(b), False

    def fmax(a, b):
        if a >= b:
            return a, True
        if a <= b:
            return b, True
        return a.union(b), False

    def fabs(a):
        if a >= 0:
            return a, True
        if a <= 0:
            return -a, True
        return zero.union(a.abs_upper()), False

    def sign(a):
        if a > 0:
            return one, True
        if a < 0:
            return -one, True
        if a == 0:
            return zero, True
        return arb(0, 1), False

    def if_else_zero(c, x):
        if c != 0:  # certainly nonzero
            return x, True
        if c == 0:
            return zero, True
        return zero.union(x), False

    def floor(a):
        r = a.floor()
        return r, r.is_exact()

    def ceil(a):
        r = a.ceil()
        return r, r.is_exact()

    full_turn = arb.pi().union(-arb.pi())

    def atan2(y, x):
        # smooth except on the ray {y = 0, x <= 0} (a jump from pi to -pi) and at the origin: there the
        # hull of the whole range (-pi, pi]
        if x > 0 or y > 0 or y < 0:
            return arb.atan2(y, x), True
        return full_turn, False

    _RULES = {
        ca.OP_ASSIGN: (1, lambda a: (list(a), None)),
        ca.OP_ADD: (2, smooth2(operator.add)),
        ca.OP_SUB: (2, smooth2(operator.sub)),
        ca.OP_MUL: (2, smooth2(operator.mul)),
        ca.OP_DIV: (2, smooth2(operator.truediv)),
        ca.OP_NEG: (1, smooth1(operator.neg)),
        ca.OP_TWICE: (1, smooth1(lambda x: x + x)),
        ca.OP_SQ: (1, smooth1(sq)),
        ca.OP_INV: (1, smooth1(lambda x: one / x)),
        ca.OP_SQRT: (1, smooth1(arb.sqrt)),
        ca.OP_EXP: (1, smooth1(arb.exp)),
        ca.OP_EXPM1: (1, smooth1(arb.expm1)),
        ca.OP_LOG: (1, smooth1(arb.log)),
        ca.OP_LOG1P: (1, smooth1(arb.log1p)),
        ca.OP_POW: (2, smooth2(power)),
        ca.OP_CONSTPOW: (2, smooth2(power)),
        ca.OP_HYPOT: (2, smooth2(lambda a, b: (sq(a) + sq(b)).sqrt())),
        ca.OP_SIN: (1, smooth1(arb.sin)),
        ca.OP_COS: (1, smooth1(arb.cos)),
        ca.OP_TAN: (1, smooth1(arb.tan)),
        ca.OP_ASIN: (1, smooth1(arb.asin)),
        ca.OP_ACOS: (1, smooth1(arb.acos)),
        ca.OP_ATAN: (1, smooth1(arb.atan)),
        ca.OP_SINH: (1, smooth1(arb.sinh)),
        ca.OP_COSH: (1, smooth1(arb.cosh)),
        ca.OP_TANH: (1, smooth1(arb.tanh)),
        ca.OP_ASINH: (1, smooth1(arb.asinh)),
        ca.OP_ACOSH: (1, smooth1(arb.acosh)),
        ca.OP_ATANH: (1, smooth1(arb.atanh)),
        ca.OP_ERF: (1, smooth1(arb.erf)),
        ca.OP_FMIN: (2, branch(fmin)),
        ca.OP_FMAX: (2, branch(fmax)),
        ca.OP_FABS: (1, branch(fabs)),
        ca.OP_SIGN: (1, branch(sign)),
        ca.OP_FLOOR: (1, branch(floor)),
        ca.OP_CEIL: (1, branch(ceil)),
        ca.OP_ATAN2: (2, branch(atan2)),
        ca.OP_IF_ELSE_ZERO: (2, branch(if_else_zero)),
        ca.OP_LT: (2, branch(lambda a, b: truth(a < b, a >= b))),
        ca.OP_LE: (2, branch(lambda a, b: truth(a <= b, a > b))),
        ca.OP_EQ: (2, branch(lambda a, b: truth(a == b, a != b))),
        ca.OP_NE: (2, branch(lambda a, b: truth(a != b, a == b))),
        ca.OP_NOT: (1, branch(lambda a: truth(a == 0, a != 0))),
        ca.OP_AND: (2, branch(lambda a, b: truth(a != 0 and b != 0, a == 0 or b == 0))),
        ca.OP_OR: (2, branch(lambda a, b: truth(a != 0 or b != 0, a == 0 and b == 0))),
    }
    return _RULES


SUPPORTED_OPERATIONS: tuple[str, ...] = (
    "OP_CONST OP_INPUT OP_OUTPUT OP_ASSIGN OP_ADD OP_SUB OP_MUL OP_DIV OP_NEG OP_TWICE OP_SQ OP_INV OP_SQRT OP_EXP "
    "OP_EXPM1 OP_LOG OP_LOG1P OP_POW OP_CONSTPOW OP_HYPOT OP_SIN OP_COS OP_TAN OP_ASIN OP_ACOS OP_ATAN OP_SINH "
    "OP_COSH OP_TANH OP_ASINH OP_ACOSH OP_ATANH OP_ERF OP_FMIN OP_FMAX OP_FABS OP_SIGN OP_FLOOR OP_CEIL OP_ATAN2 "
    "OP_IF_ELSE_ZERO OP_LT OP_LE OP_EQ OP_NE OP_NOT OP_AND OP_OR"
).split()
"""Names of the CasADi operations (``casadi.OP_*``) that :class:`ArbFunction` evaluates."""

_CONST, _INPUT, _OUTPUT, _OP = 0, 1, 2, 3


@dataclass(frozen=True)
class ArbEvaluation:
    """Result of :meth:`ArbFunction.evaluate` on a batch of N points or boxes."""

    values: tuple
    """``values[i][j][k]``: ball enclosing nonzero ``j`` (column-major) of output ``i`` over box ``k``."""
    regular: np.ndarray
    """(N,) bool: False where a branching operation was not decided (a kink or jump may lie in the box)."""
    sparsity: tuple
    """Sparsity of each output (structural zeros are not stored, see :meth:`dense`)."""

    @property
    def n(self) -> int:
        """Number of points or boxes N."""
        return len(self.regular)

    def dense(self, i: int, k: int) -> list[list[Any]]:
        """Output ``i`` on box ``k`` as a dense nested list (rows, columns) of ``arb``, structural zeros exact.

        Parameters
        ----------
        i, k : int, the output and the box
        """
        arb = import_flint().arb
        sp = self.sparsity[i]
        out = [[arb(0)] * sp.size2() for _ in range(sp.size1())]
        for j, (r, c) in enumerate(zip(sp.row(), sp.get_col())):
            out[r][c] = self.values[i][j][k]
        return out

    def bounds(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Outward-rounded double bounds (lower, upper), each (N, nnz), of output ``i``'s nonzeros (+-inf if unbounded).

        Parameters
        ----------
        i : int
        """
        vals = self.values[i]
        lo = np.array([[lower_double(v) for v in col] for col in vals]).T.reshape(self.n, len(vals))
        hi = np.array([[upper_double(v) for v in col] for col in vals]).T.reshape(self.n, len(vals))
        return lo, hi


class ArbFunction:
    """A CasADi SX function evaluated in ``arb`` ball arithmetic on points or boxes.

    Inputs are given by their nonzeros. TypeError if ``function`` is not an SX function, ValueError if ``precision`` is
    not an integer >= 53, :class:`UnsupportedOperation` for an operation not in :data:`SUPPORTED_OPERATIONS` (when the
    function is read), ImportError without python-flint.

    Parameters
    ----------
    function : casadi.Function
        An SX function (an MX one has no list of scalar instructions: ``function.expand()`` it).
    precision : int
        Working precision of the balls' midpoints (bits), >= 53; a higher one makes the balls tighter, never less
        rigorous.

    Attributes
    ----------
    function, precision
        As given.
    n_in, n_out : int
    nnz_in : tuple of int
        Nonzeros of each input (the columns of :meth:`evaluate`'s arrays).
    sparsity : tuple of casadi.Sparsity, one per output
    operations : frozenset of str
        Names (``OP_...``) of the operations the function contains.
    """

    def __init__(self, function: ca.Function, precision: int = 53) -> None:
        if not isinstance(function, ca.Function) or not function.is_a("SXFunction"):
            raise TypeError(f"function must be a casadi.Function in SX, got {function!r}")
        if isinstance(precision, bool) or not isinstance(precision, (int, np.integer)) or precision < 53:
            raise ValueError(f"precision must be an integer >= 53 (bits), got {precision!r}")
        flint = import_flint()
        rules = _rules()
        self.function = function
        self.precision = int(precision)
        self.n_in = function.n_in()
        self.n_out = function.n_out()
        self.nnz_in = tuple(function.nnz_in(i) for i in range(self.n_in))
        self.sparsity = tuple(function.sparsity_out(i) for i in range(self.n_out))
        self._n_work = function.sz_w()
        program: list[tuple] = []
        met: set[str] = set()
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            ins, outs = function.instruction_input(k), function.instruction_output(k)
            name = _OP_NAMES.get(op, f"operation id {op}")
            met.add(name)
            if op == ca.OP_CONST:
                program.append((_CONST, outs[0], flint.arb(function.instruction_constant(k))))
            elif op == ca.OP_INPUT:
                program.append((_INPUT, outs[0], ins[0], ins[1]))
            elif op == ca.OP_OUTPUT:
                program.append((_OUTPUT, outs[0], outs[1], ins[0]))
            elif op in rules:
                arity, rule = rules[op]
                program.append((_OP, outs[0], rule, tuple(ins[:arity]), name))
            else:
                raise UnsupportedOperation(
                    f"ArbFunction: CasADi operation {name} (instruction {k} of {function.name()!r}) has no "
                    f"interval rule; supported: {', '.join(SUPPORTED_OPERATIONS)}"
                )
        self._program = program
        self.operations = frozenset(met)

    def evaluate(self, mid: Sequence[Any], rad: Sequence[Any] | None = None) -> ArbEvaluation:
        """Enclose every output over a batch of N points (``rad`` None) or boxes mid +- rad.

        ValueError for a wrong number of inputs, shapes that do not fit, non-finite values or a negative half-width.

        Parameters
        ----------
        mid : sequence of array_like
            One array (N, nnz_i), or (nnz_i,) for N = 1, per input: the points, or the centres of the boxes.
        rad : sequence of array_like, optional
            Half-widths >= 0, shaped as ``mid``; None for exact points.
        """
        flint = import_flint()
        arb = flint.arb
        if len(mid) != self.n_in or (rad is not None and len(rad) != self.n_in):
            raise ValueError(f"mid (and rad) must have one array per input ({self.n_in}), got {len(mid)}")
        columns: list[list[list[Any]]] = []
        n_batch = None
        for i in range(self.n_in):
            c = np.atleast_2d(np.asarray(mid[i], dtype=float))
            if c.shape[1] != self.nnz_in[i]:
                raise ValueError(f"mid[{i}] must have {self.nnz_in[i]} columns (nonzeros of input {i}), got {c.shape}")
            if not np.all(np.isfinite(c)):
                raise ValueError(f"mid[{i}] must be finite, got {c}")
            n_batch = c.shape[0] if n_batch is None else n_batch
            if c.shape[0] != n_batch:
                raise ValueError(f"every input must have the same number of rows N, got {c.shape[0]} != {n_batch}")
            if rad is None:
                columns.append([list(map(arb, c[:, j].tolist())) for j in range(c.shape[1])])
                continue
            r = np.atleast_2d(np.asarray(rad[i], dtype=float))
            if r.shape != c.shape:
                raise ValueError(f"rad[{i}] must have the shape of mid[{i}] {c.shape}, got {r.shape}")
            if not (np.all(np.isfinite(r)) and np.all(r >= 0)):
                raise ValueError(f"rad[{i}] must be finite and >= 0, got {r}")
            columns.append([list(map(arb, c[:, j].tolist(), r[:, j].tolist())) for j in range(c.shape[1])])
        n_batch = 1 if n_batch is None else n_batch
        with flint.ctx.workprec(self.precision):
            values, regular = self._run(columns, n_batch)
        return ArbEvaluation(values=values, regular=regular, sparsity=self.sparsity)

    def _run(self, columns: list[list[list[Any]]], n_batch: int) -> tuple[tuple, np.ndarray]:
        w: list[Any] = [None] * self._n_work
        outs: list[list[Any]] = [[None] * sp.nnz() for sp in self.sparsity]
        undecided = np.zeros(n_batch, dtype=bool)
        for ins in self._program:
            kind = ins[0]
            if kind == _OP:
                vals, und = ins[2](*[w[j] for j in ins[3]])
                w[ins[1]] = vals
                if und is not None and any(und):
                    undecided |= np.asarray(und, dtype=bool)
            elif kind == _CONST:
                w[ins[1]] = [ins[2]] * n_batch
            elif kind == _INPUT:
                w[ins[1]] = columns[ins[2]][ins[3]]
            else:
                outs[ins[1]][ins[2]] = w[ins[3]]
        zero = import_flint().arb(0)
        for o in outs:  # an output nonzero that no instruction wrote is an exact zero
            for j, v in enumerate(o):
                if v is None:
                    o[j] = [zero] * n_batch
        return tuple(outs), ~undecided

    def __call__(self, *args: Any) -> list[list[list[Any]]]:
        """Enclose the outputs at one point, each as a dense nested list of balls; raises as :meth:`evaluate`.

        Parameters
        ----------
        *args : array_like
            One array per input, its nonzeros.
        """
        ev = self.evaluate([np.ravel(np.asarray(a, dtype=float)) for a in args])
        return [ev.dense(i, 0) for i in range(self.n_out)]
