"""Truncated power series (Taylor-mode) arithmetic.

A series is an array ``c`` of shape ``(K+1, ...)``: ``c[n]`` is the n-th Taylor
*coefficient* in the expansion variable ``u`` (not the n-th derivative), and
the trailing dimensions are independent series handled elementwise, so one
call expands about many points at once.  Arrays are either float64 or
``dtype=object`` holding ``mpmath.mpf`` (arbitrary precision, at the current
``mpmath.mp`` precision); elementary functions are picked by dtype.

Sums, differences and multiples by a scalar are plain array arithmetic on
equally long series; note that ``a + 1`` adds 1 to *every* coefficient: add a
constant as ``a + constant(1, K)`` (with ``[:, None, ...]`` to broadcast
against trailing dimensions).

Every result is truncated at the length of its input.  The recurrences are the
classical ones (J.C.P. Miller for powers, n*b_n = sum k*a_k*b_{n-k} for exp,
...): O(K^2) work, a Python loop over the order n only, vectorised over the
trailing dimensions.
"""

import math

import mpmath
import numpy as np

from flatbeam.common.checks import whole_number
from flatbeam.common.errors import InputError

__all__ = [
    "variable", "constant", "mul", "reciprocal", "div", "power", "exp", "log",
    "sin_cos", "sqrt", "integrate", "derivative", "to_derivatives",
]

# numpy ufunc for float64 arrays, mpmath function (applied elementwise) for
# object arrays.
_FUNCS = {
    "exp": (np.exp, mpmath.exp),
    "log": (np.log, mpmath.log),
    "sin": (np.sin, mpmath.sin),
    "cos": (np.cos, mpmath.cos),
    "sqrt": (np.sqrt, mpmath.sqrt),
    "power": (np.power, mpmath.power),
}


def _is_mp(x):
    return isinstance(x, (mpmath.mpf, mpmath.mpc))


def _apply(name, x, *args):
    """Elementary function ``name`` applied elementwise, chosen by dtype."""
    np_fn, mp_fn = _FUNCS[name]
    if _is_mp(x) or (isinstance(x, np.ndarray) and x.dtype == object):
        return np.frompyfunc(mp_fn, 1 + len(args), 1)(x, *args)
    return np_fn(x, *args)


def _scalar(x, like):
    """``x`` as a scalar of the arithmetic of array ``like``."""
    return mpmath.mpf(x) if like.dtype == object else float(x)


def _series(a, name, func):
    """Validate and convert one series argument."""
    a = np.asarray(a)
    if a.ndim == 0:
        raise InputError(
            f"{func}: series {name} must have at least one coefficient "
            f"(an array of shape (K+1, ...)), got a scalar")
    if a.dtype == object:
        return a
    if a.dtype.kind not in "biuf":
        raise InputError(
            f"{func}: series {name} must hold real numbers (float64 or "
            f"mpmath.mpf objects), got dtype {a.dtype}")
    return a.astype(np.float64)


def _pair(a, b, func):
    a = _series(a, "a", func)
    b = _series(b, "b", func)
    if a.shape[0] != b.shape[0]:
        raise InputError(
            f"{func}: series a and b must have the same length, got "
            f"{a.shape[0]} and {b.shape[0]} coefficients")
    return a, b


def _require_nonzero_lead(a, name, func, positive=False):
    bad = (a[0] <= 0) if positive else (a[0] == 0)
    count = int(np.count_nonzero(bad))
    if count:
        what = "positive" if positive else "nonzero"
        raise InputError(
            f"{func}: the constant term {name}[0] must be {what} everywhere, "
            f"found {count} offending entr{'y' if count == 1 else 'ies'}")


def _empty(shape, *like):
    """Uninitialised result array with the common dtype of the ``like``."""
    return np.empty(shape, dtype=np.result_type(*like))


def _zeros(shape, dtype):
    if np.dtype(dtype).kind == "O":
        return np.full(shape, mpmath.mpf(0), dtype=object)
    return np.zeros(shape)


def _weights(w, like):
    """Weight vector in the arithmetic of ``like``, broadcastable against
    it."""
    w = np.asarray(w, dtype=np.float64)
    if like.dtype == object:
        w = np.array([mpmath.mpf(x) for x in w], dtype=object)
    return w.reshape(w.shape + (1,) * (like.ndim - 1))


def _dot(x, y, w=None):
    """sum_i w_i * x_i * y_i over the leading axis."""
    if x.dtype == object or y.dtype == object:
        p = x * y if w is None else w * x * y
        return p.sum(axis=0)
    if w is None:
        return np.einsum("i...,i...->...", x, y)
    return np.einsum("i,i...,i...->...", w.reshape(-1), x, y)


def _degree(a):
    """Index of the last coefficient row of a that is not zero everywhere.

    Sums over the coefficients of a stop there, so that polynomial inputs
    (a variable, a quadratic) cost O(K) per series instead of O(K^2)."""
    rows = (a != 0).reshape(a.shape[0], -1).any(axis=1)
    nonzero = np.flatnonzero(rows)
    return int(nonzero[-1]) if nonzero.size else 0


def _conv(x, y, n, deg, w=None):
    """sum_{k=1}^{min(n, deg)} w_k * x_k * y_{n-k}  (w indexed from k=1)."""
    top = min(n, deg)
    if top == 0:
        return 0 * y[0]
    return _dot(x[1:top + 1], y[n - top:n][::-1],
                None if w is None else w[:top])


def _order(K):
    return whole_number("K (truncation order)", K, 0)


def _to_array(x):
    """A scalar or array as float64, or object if it holds mpmath numbers."""
    if _is_mp(x):
        return np.array(x, dtype=object)
    x = np.asarray(x)
    return x if x.dtype == object else x.astype(np.float64)


def _common(*xs):
    """The arrays converted to one arithmetic: float64, or mpf objects if
    any of them is an object array (so no plain float hides in an object
    series and silently drops precision)."""
    xs = [_to_array(x) for x in xs]
    if all(x.dtype != object for x in xs):
        return xs
    to_mpf = np.frompyfunc(mpmath.mpf, 1, 1)
    return [np.asarray(to_mpf(x), dtype=object) for x in xs]


def variable(x0, K, scale=1):
    """Series of ``x0 + scale*u`` truncated after u**K (x0 may be an array)."""
    K = _order(K)
    x0, scale = _common(x0, scale)
    shape = np.broadcast_shapes(x0.shape, scale.shape)
    c = _zeros((K + 1,) + shape, x0.dtype)
    c[0, ...] = x0
    if K >= 1:
        c[1, ...] = scale
    return c


def constant(c, K):
    """Series of the constant ``c`` (scalar or array) truncated after u**K."""
    K = _order(K)
    c, = _common(c)
    out = _zeros((K + 1,) + c.shape, c.dtype)
    out[0, ...] = c
    return out


def mul(a, b):
    """Cauchy product a*b."""
    a, b = _pair(a, b, "mul")
    shape = (a.shape[0],) + np.broadcast_shapes(a.shape[1:], b.shape[1:])
    c = _empty(shape, a, b)
    deg = _degree(a)
    for n in range(a.shape[0]):
        # a_0 b_n + sum_{k>=1} a_k b_{n-k}
        c[n] = a[0] * b[n] + _conv(a, b, n, deg)
    return c


def reciprocal(a):
    """1/a; requires a[0] != 0."""
    a = _series(a, "a", "reciprocal")
    _require_nonzero_lead(a, "a", "reciprocal")
    b = _empty(a.shape, a)
    b[0] = 1 / a[0]
    deg = _degree(a)
    for n in range(1, a.shape[0]):
        b[n] = -_conv(a, b, n, deg) * b[0]
    return b


def div(a, b):
    """a/b; requires b[0] != 0."""
    a, b = _pair(a, b, "div")
    _require_nonzero_lead(b, "b", "div")
    shape = (a.shape[0],) + np.broadcast_shapes(a.shape[1:], b.shape[1:])
    q = _empty(shape, a, b)
    q[0] = a[0] / b[0]
    deg = _degree(b)
    for n in range(1, a.shape[0]):
        q[n] = (a[n] - _conv(b, q, n, deg)) / b[0]
    return q


def power(a, alpha):
    """a**alpha for real alpha (J.C.P. Miller recurrence); requires a[0] != 0,
    and a[0] > 0 unless alpha is an integer."""
    a = _series(a, "a", "power")
    alpha_f = float(alpha)
    if not math.isfinite(alpha_f):
        raise InputError(
            f"power: exponent alpha must be finite, got {alpha!r}")
    if alpha_f == int(alpha_f):
        _require_nonzero_lead(a, "a", "power")
    else:
        _require_nonzero_lead(a, "a", "power (non-integer alpha)",
                              positive=True)
    alpha = _scalar(alpha, a)
    b = _empty(a.shape, a)
    b[0] = _apply("power", a[0], alpha)
    # a0 * n * b_n = sum_{k=1}^n ((alpha+1)*k - n) * a_k * b_{n-k}
    deg = _degree(a)
    k = _weights(np.arange(1, deg + 1), a) * (alpha + 1)
    for n in range(1, a.shape[0]):
        b[n] = _conv(a, b, n, deg, k - n) / (n * a[0])
    return b


def exp(a):
    """exp(a)."""
    a = _series(a, "a", "exp")
    b = _empty(a.shape, a)
    b[0] = _apply("exp", a[0])
    ka = _weights(np.arange(a.shape[0]), a) * a  # k * a_k
    deg = _degree(a)
    # n * b_n = sum_{k=1}^n k * a_k * b_{n-k}
    for n in range(1, a.shape[0]):
        b[n] = _conv(ka, b, n, deg) / n
    return b


def log(a):
    """Natural logarithm; requires a[0] > 0."""
    a = _series(a, "a", "log")
    _require_nonzero_lead(a, "a", "log", positive=True)
    b = _empty(a.shape, a)
    b[0] = _apply("log", a[0])
    kb = _empty(a.shape, a)  # k * b_k, filled as the b_k become known
    kb[0] = 0 * a[0]
    # n*a0*b_n = n*a_n - sum_{k=1}^{n-1} k*b_k*a_{n-k}
    for n in range(1, a.shape[0]):
        b[n] = (a[n] - _dot(kb[1:n], a[n - 1:0:-1]) / n) / a[0]
        kb[n] = n * b[n]
    return b


def sin_cos(a):
    """(sin(a), cos(a))."""
    a = _series(a, "a", "sin_cos")
    s = _empty(a.shape, a)
    c = _empty(a.shape, a)
    s[0] = _apply("sin", a[0])
    c[0] = _apply("cos", a[0])
    ka = _weights(np.arange(a.shape[0]), a) * a
    deg = _degree(a)
    # n*s_n = sum k*a_k*c_{n-k},  n*c_n = -sum k*a_k*s_{n-k}
    for n in range(1, a.shape[0]):
        s[n] = _conv(ka, c, n, deg) / n
        c[n] = -_conv(ka, s, n, deg) / n
    return s, c


def sqrt(a):
    """Square root; requires a[0] > 0."""
    a = _series(a, "a", "sqrt")
    _require_nonzero_lead(a, "a", "sqrt", positive=True)
    b = _empty(a.shape, a)
    b[0] = _apply("sqrt", a[0])
    # 2*b0*b_n = a_n - sum_{k=1}^{n-1} b_k*b_{n-k}
    for n in range(1, a.shape[0]):
        b[n] = (a[n] - _dot(b[1:n], b[n - 1:0:-1])) / (2 * b[0])
    return b


def integrate(a, c0=0):
    """Antiderivative with constant term c0, truncated to the length of a."""
    a, c0 = _common(_series(a, "a", "integrate"), c0)
    shape = (a.shape[0],) + np.broadcast_shapes(a.shape[1:], c0.shape)
    b = _zeros(shape, a.dtype)
    b[0, ...] = c0
    n = _weights(np.arange(1, a.shape[0]), a)
    b[1:] = a[:-1] / n
    return b


def derivative(a):
    """d/du of the series; one coefficient shorter than a (the top
    coefficient of the derivative is not known from a truncated series)."""
    a = _series(a, "a", "derivative")
    return a[1:] * _weights(np.arange(1, a.shape[0]), a)


def to_derivatives(c, scale=1):
    """Derivatives d^n f/dx^n from the coefficients of f(x0 + scale*u):
    c[n] * n! / scale**n."""
    c, scale = _common(_series(c, "c", "to_derivatives"), scale)
    d = _empty(c.shape[:1] + np.broadcast_shapes(c.shape[1:], scale.shape),
               c)
    factor = _scalar(1, d)  # n! / scale**n, built up to avoid overflowing n!
    for n in range(c.shape[0]):
        if n:
            factor = factor * n / scale
        d[n] = c[n] * factor
    return d
