"""Batched Taylor models with rigorous, outward-padded remainders.

A :class:`TaylorModelArray` holds ``B`` Taylor models (one per cell of a batch)
that share one monomial structure.  Each model is

``p(s) + l . e + [-r, r]``

where

* ``p`` is a polynomial of total degree ``<= d`` over the *full* noise symbols
  ``s_1..s_n in [-1, 1]`` (coefficients ``coef``, shape ``(B, M)``, in the
  prefix order of :class:`Structure`, so a structure over ``n`` symbols is a
  prefix of the structure over ``n + 1``);
* ``l . e`` is a linear form over *linear* noise symbols ``e_j in [-1, 1]``
  (coefficients ``lin``, shape ``(B, L)``): symbols that are only ever kept to
  first order; every product involving a linear symbol that is not a product with
  a constant is bounded into the remainder;
* ``r >= 0`` (``rem``, shape ``(B,)``) is a symmetric interval remainder.

Soundness contract: for every cell ``b`` and every symbol valuation, the true
value of the quantity the model stands for lies in ``p_b(s) + l_b . e + [-r_b,
r_b]``.  Every operation keeps that contract, floating-point rounding included:
numpy has no rounding-mode control, so every operation adds a bound of its own
rounding error (unit roundoff ``u = 2**-53`` times an a-priori factor times the
L1 norms involved) to the remainder and multiplies each new remainder by
``1 + 1e-12`` plus ``1e-300`` (the summations behind the L1 norms and the
remainder formula have relative error below ``1e-12`` for fewer than ``4e3``
terms; the absolute pad covers underflow).

The range of a polynomial over the symbol box is bounded by its constant term
plus the L1 norm of the other coefficients, except that a monomial whose
exponents are all even ranges over ``[0, 1]`` and contributes half its
coefficient to the centre and half its absolute value to the radius.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from functools import lru_cache
from math import comb, factorial

import numpy as np

U = 2.0 ** -53
"""Unit roundoff of float64."""
PAD_REL = 1e-12
"""Relative pad applied to every computed remainder."""
PAD_ABS = 1e-300
"""Absolute pad applied to every computed remainder."""


def pad_up(r: np.ndarray) -> np.ndarray:
    """Return an upper bound of ``r`` robust to the rounding in computing it."""
    return r * (1.0 + PAD_REL) + PAD_ABS


# --------------------------------------------------------------------------- structure


class Structure:
    """Monomials of total degree ``<= degree`` over ``n`` full symbols.

    Order: the constant, then for ``m = 0, 1, ..`` every monomial whose highest
    symbol is ``m`` (so the first ``size(m)`` monomials are those over symbols
    ``0..m-1``).  Use :func:`structure` (cached) rather than the constructor.

    Attributes
    ----------
    n, degree : int
    exps : ndarray (M, n) of int
        Exponents.
    deg : ndarray (M,)
        Total degrees.
    even : ndarray (M,) of bool
        Monomials of positive degree whose exponents are all even (range ``[0, 1]``).
    lin_index : ndarray (n,)
        Index of the degree-one monomial of each symbol.
    I, J, K, starts : ndarrays
        Product table: coefficient ``K`` of ``a * b`` (degree ``<= d`` part) sums
        ``a[I] * b[J]``; pairs are sorted by ``K`` and ``starts`` are the group
        starts for :func:`numpy.add.reduceat`.
    max_group : int
        Largest number of pairs summed into one coefficient.
    """

    def __init__(self, n: int, degree: int) -> None:
        self.n, self.degree = n, degree
        full: list[list[int]] = [[0] * n]
        for m in range(n):
            before = len(full)
            for i in range(before):
                e = full[i]
                dg = sum(e)
                for k in range(1, degree - dg + 1):
                    new = list(e)
                    new[m] = k
                    full.append(new)
        self.exps = np.array(full, dtype=np.int64).reshape(len(full), n)
        self.M = len(full)
        self.deg = self.exps.sum(axis=1)
        self.even = (self.deg > 0) & np.all(self.exps % 2 == 0, axis=1)
        index = {tuple(e): i for i, e in enumerate(full)}
        self.lin_index = np.array([index[tuple(1 if j == m else 0 for j in range(n))] for m in range(n)],
                                  dtype=np.int64) if n else np.zeros(0, dtype=np.int64)
        by_deg = [np.nonzero(self.deg <= q)[0] for q in range(degree + 1)]
        I, J, K = [], [], []
        for i, e in enumerate(full):
            di = int(self.deg[i])
            for j in by_deg[degree - di]:
                I.append(i)
                J.append(int(j))
                K.append(index[tuple(a + b for a, b in zip(e, full[j]))])
        I, J, K = np.array(I), np.array(J), np.array(K)
        order = np.argsort(K, kind="stable")
        self.I, self.J, self.K = I[order], J[order], K[order]
        counts = np.bincount(self.K, minlength=self.M)
        assert np.all(counts > 0)
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.max_group = int(counts.max())
        self.degree_masks = [self.deg == q for q in range(degree + 1)]


@lru_cache(maxsize=None)
def structure(n: int, degree: int) -> Structure:
    """Return the (cached) :class:`Structure` over ``n`` full symbols."""
    return Structure(n, degree)


# --------------------------------------------------------------------------- Taylor models


def _as_batch(v, B: int) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return np.full(B, float(a))
    a = a.reshape(-1)
    if a.shape[0] != B:
        a = np.broadcast_to(a, (B,)).copy()
    return a


@dataclass(eq=False)
class TaylorModelArray:
    """``B`` Taylor models sharing a structure (see the module docstring).

    Supports ``+``, ``-``, ``*`` with other Taylor-model arrays, Python floats and
    float arrays of shape ``(B,)`` (per-cell constants), and unary ``-``.  The
    remainder growth of each operation is stated in its docstring.
    """

    coef: np.ndarray
    lin: np.ndarray
    rem: np.ndarray
    struct: Structure = field(repr=False)

    __array_ufunc__ = None  # make numpy defer to our reflected operators

    # ---- construction
    @property
    def B(self) -> int:
        return self.coef.shape[0]

    @classmethod
    def constant(cls, value, B: int, n_full: int, degree: int, n_lin: int = 0) -> "TaylorModelArray":
        """Exact constants (zero remainder)."""
        st = structure(n_full, degree)
        coef = np.zeros((B, st.M))
        coef[:, 0] = _as_batch(value, B)
        return cls(coef, np.zeros((B, n_lin)), np.zeros(B), st)

    @classmethod
    def full_symbol(cls, centre, half_width, symbol: int, B: int, n_full: int, degree: int,
                    n_lin: int = 0) -> "TaylorModelArray":
        """``centre + half_width * s_symbol`` (exact: both are stored as given)."""
        out = cls.constant(centre, B, n_full, degree, n_lin)
        out.coef[:, out.struct.lin_index[symbol]] = _as_batch(half_width, B)
        return out

    @classmethod
    def linear_symbol(cls, centre, half_width, symbol: int, B: int, n_full: int, degree: int,
                      n_lin: int) -> "TaylorModelArray":
        """``centre + half_width * e_symbol`` with a linear symbol."""
        out = cls.constant(centre, B, n_full, degree, n_lin)
        out.lin[:, symbol] = _as_batch(half_width, B)
        return out

    def lifted(self, st: Structure, n_lin: int) -> "TaylorModelArray":
        """The same models over a larger structure / more linear symbols (exact)."""
        coef, lin = self.coef, self.lin
        if st is not self.struct:
            if st.degree != self.struct.degree or st.n < self.struct.n:
                raise ValueError("cannot lift to a smaller or different-degree structure")
            coef = np.zeros((self.B, st.M))
            coef[:, : self.struct.M] = self.coef
        if n_lin != lin.shape[1]:
            if n_lin < lin.shape[1]:
                raise ValueError("cannot drop linear symbols by lifting")
            lin = np.zeros((self.B, n_lin))
            lin[:, : self.lin.shape[1]] = self.lin
        return TaylorModelArray(coef, lin, self.rem, st)

    # ---- bounds
    def l1_nonconstant(self) -> np.ndarray:
        """L1 norm of all non-constant coefficients (full and linear)."""
        return np.abs(self.coef[:, 1:]).sum(axis=1) + np.abs(self.lin).sum(axis=1)

    def l1(self) -> np.ndarray:
        """L1 norm of every coefficient (an upper bound of ``|p + l . e|`` on the box)."""
        return np.abs(self.coef).sum(axis=1) + np.abs(self.lin).sum(axis=1)

    def magnitude(self) -> np.ndarray:
        """Upper bound of the absolute value of the model (remainder included)."""
        return pad_up(self.l1() + self.rem)

    def range(self) -> tuple[np.ndarray, np.ndarray]:
        """Rigorous interval enclosure ``(low, high)`` of each model over the box."""
        c = self.coef
        ev = self.struct.even
        shift = 0.5 * c[:, ev].sum(axis=1)
        centre = c[:, 0] + shift
        odd = ~ev
        odd[0] = False
        radius = (np.abs(c[:, odd]).sum(axis=1) + 0.5 * np.abs(c[:, ev]).sum(axis=1)
                  + np.abs(self.lin).sum(axis=1) + self.rem)
        radius = pad_up(radius + 4 * U * (np.abs(c).sum(axis=1) + np.abs(centre)))
        return centre - radius, centre + radius

    # ---- arithmetic helpers
    def _align(self, other: "TaylorModelArray") -> tuple["TaylorModelArray", "TaylorModelArray"]:
        if other.struct is self.struct and other.lin.shape[1] == self.lin.shape[1]:
            return self, other
        st = self.struct if self.struct.n >= other.struct.n else other.struct
        L = max(self.lin.shape[1], other.lin.shape[1])
        return self.lifted(st, L), other.lifted(st, L)

    def _add_tm(self, other: "TaylorModelArray", sign: float) -> "TaylorModelArray":
        a, b = self._align(other)
        coef = a.coef + sign * b.coef
        lin = a.lin + sign * b.lin
        # rounding: each coefficient sum errs by <= u |result|
        err = U * (np.abs(coef).sum(axis=1) + np.abs(lin).sum(axis=1))
        return TaylorModelArray(coef, lin, pad_up(a.rem + b.rem + err), a.struct)

    def _add_const(self, c) -> "TaylorModelArray":
        c = _as_batch(c, self.B)
        coef = self.coef.copy()
        coef[:, 0] = coef[:, 0] + c
        return TaylorModelArray(coef, self.lin, pad_up(self.rem + U * np.abs(coef[:, 0])), self.struct)

    def _mul_const(self, c) -> "TaylorModelArray":
        c = _as_batch(c, self.B)
        coef = self.coef * c[:, None]
        lin = self.lin * c[:, None]
        err = U * (np.abs(coef).sum(axis=1) + np.abs(lin).sum(axis=1))
        return TaylorModelArray(coef, lin, pad_up(self.rem * np.abs(c) + err), self.struct)

    def _mul_tm(self, other: "TaylorModelArray") -> "TaylorModelArray":
        """Product; remainder growth.

        ``r = T + |a| r_b + r_a |b| + r_a r_b + D + E`` with ``T = sum_{p+q>d}
        A_p B_q`` (truncated monomials; ``A_p`` = L1 of the degree-``p``
        coefficients of ``a``), ``D = |A_l| (|B_f| + |B_l|) + |B_l| |A_f|`` (products
        involving linear symbols other than with constants; ``_f`` = non-constant
        full part, ``_l`` = linear part), ``|a|`` the L1 bound of ``a``'s polynomial
        and ``E = (max_group + 4) u |a| |b|`` the rounding of the kept coefficients.
        """
        a, b = self._align(other)
        st = a.struct
        prods = a.coef[:, st.I] * b.coef[:, st.J]
        coef = np.add.reduceat(prods, st.starts, axis=1)
        a0, b0 = a.coef[:, 0], b.coef[:, 0]
        lin = a0[:, None] * b.lin + b0[:, None] * a.lin
        abs_a, abs_b = np.abs(a.coef), np.abs(b.coef)
        Ap = [abs_a[:, m].sum(axis=1) for m in st.degree_masks]
        Bp = [abs_b[:, m].sum(axis=1) for m in st.degree_masks]
        d = st.degree
        trunc = np.zeros(a.B)
        for p in range(1, d + 1):
            for q in range(d + 1 - p, d + 1):
                trunc += Ap[p] * Bp[q]
        la, lb = np.abs(a.lin).sum(axis=1), np.abs(b.lin).sum(axis=1)
        fa, fb = sum(Ap[1:]), sum(Bp[1:])
        dropped = la * (fb + lb) + lb * fa
        na = Ap[0] + fa + la
        nb = Bp[0] + fb + lb
        err = (st.max_group + 4) * U * na * nb
        rem = trunc + dropped + na * b.rem + a.rem * nb + a.rem * b.rem + err
        return TaylorModelArray(coef, lin, pad_up(rem), st)

    # ---- operators
    def __add__(self, other):
        if isinstance(other, TaylorModelArray):
            return self._add_tm(other, 1.0)
        return self._add_const(other)

    __radd__ = __add__

    def __sub__(self, other):
        if isinstance(other, TaylorModelArray):
            return self._add_tm(other, -1.0)
        return self._add_const(-np.asarray(other, dtype=float))

    def __rsub__(self, other):
        return (-self)._add_const(other)

    def __neg__(self):
        return TaylorModelArray(-self.coef, -self.lin, self.rem, self.struct)

    def __mul__(self, other):
        if isinstance(other, TaylorModelArray):
            return self._mul_tm(other)
        return self._mul_const(other)

    __rmul__ = __mul__

    def without_constant(self) -> "TaylorModelArray":
        """The model minus its constant term (exact)."""
        coef = self.coef.copy()
        coef[:, 0] = 0.0
        return TaylorModelArray(coef, self.lin, self.rem, self.struct)

    def evaluate(self, s: np.ndarray, e: np.ndarray | None = None) -> np.ndarray:
        """Float value of the polynomial part at symbols ``s (B, n)``, ``e (B, L)`` (no remainder)."""
        mono = np.prod(np.asarray(s)[:, None, :] ** self.struct.exps[None, :, :], axis=2)
        out = (self.coef * mono).sum(axis=1)
        if e is not None and self.lin.shape[1]:
            out = out + (self.lin * e).sum(axis=1)
        return out


# --------------------------------------------------------------------------- elementary functions


def _sin_derivs(c: np.ndarray, d: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``sin^(k)(c) / k!`` for ``k = 0..d`` with absolute error bounds."""
    s, co = np.sin(c), np.cos(c)
    cyc = [s, co, -s, -co]
    # numpy sin/cos: < 4 ulp, and |value| <= 1, so absolute error < 1e-15; / k! adds u.
    return [(cyc[k % 4] / factorial(k), np.full(c.shape, 2e-15 / factorial(k))) for k in range(d + 1)]


def _cos_derivs(c: np.ndarray, d: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``cos^(k)(c) / k!`` for ``k = 0..d`` with absolute error bounds."""
    s, co = np.sin(c), np.cos(c)
    cyc = [co, -s, -co, s]
    return [(cyc[k % 4] / factorial(k), np.full(c.shape, 2e-15 / factorial(k))) for k in range(d + 1)]


def _series_derivs(c: np.ndarray, d: int, odd: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """Taylor coefficients at ``c`` of ``sinc`` (``odd=False``) or ``versinc`` (``odd=True``).

    ``sinc(c + t) = sum_n (-1)^n (c + t)^(2n) / (2n+1)!`` and ``versinc(c + t) =
    sum_n (-1)^n (c + t)^(2n+1) / (2n+2)!``; the coefficient of ``t^k`` is summed
    over ``n < NT`` with ``NT = 30 + 3 ceil(max|c|)`` so that successive omitted
    terms shrink by a factor below 1/2 (tail <= twice the first omitted term).
    Error bound: ``2 (NT + 8) u sum |terms| + tail`` (each term has at most a few
    roundings: one for the rational constant, pow within 2 ulp, one product).
    """
    ac = np.abs(c)
    sign_c = np.where(c < 0, -1.0, 1.0)
    NT = 30 + 3 * int(np.ceil(float(ac.max()) if ac.size else 0.0))
    out = []
    for k in range(d + 1):
        total = np.zeros_like(c)
        mag = np.zeros_like(c)
        first_n = (k + 1) // 2 if not odd else max(0, k // 2)
        for n in range(first_n, NT + 1):
            power = 2 * n + 1 if odd else 2 * n
            j = power - k
            if j < 0:
                continue
            const = Fraction((-1) ** n * comb(power, k), factorial(power + 1))
            if n == NT:
                tail = 2.0 * abs(float(const)) * (1 + 1e-10) * ac ** j
                break
            term = float(const) * ac ** j * (sign_c ** j)
            total = total + term
            mag = mag + np.abs(term)
        err = 2 * (NT + 8) * U * mag + tail
        out.append((total, pad_up(err)))
    return out


_POWERS = None
"""Powers of the last argument (sin and cos of one angle share them)."""

_LAGRANGE = {"sin": lambda k: 1.0, "cos": lambda k: 1.0,
             "sinc": lambda k: 1.0 / (k + 1), "versinc": lambda k: 1.0 / (k + 1)}
"""Bounds of ``|f^(k)|`` on the real line (sinc and versinc: integrals of cos/sin over [0, 1])."""


@dataclass(frozen=True)
class TaylorOps:
    """:class:`~premonitor.models.base.Ops` over :class:`TaylorModelArray` (and floats).

    Each function ``f`` of a model ``a = c + t`` (``c`` its constant term) is
    expanded at ``c`` over the *full* range of ``a`` (polynomial range plus
    remainder): ``f(a) = sum_{k<=d} f^(k)(c)/k! t^k + R`` with
    ``|R| <= M_{d+1} T^(d+1) / (d+1)!``, ``T = |t|`` bound (L1 plus remainder),
    ``M_k = 1`` for sin and cos and ``1/(k+1)`` for sinc and versinc (their
    derivatives are integrals of ``s^k cos^(k)(a s)`` over ``[0, 1]``), valid at
    ``a = 0``.  The error of each computed coefficient times ``T^k`` is added too.
    The powers ``t^k`` are computed by Taylor-model products (their truncation is
    bounded there).  Plain floats or arrays fall back to numpy.
    """

    def _expand(self, a, derivs_fn, name):
        if not isinstance(a, TaylorModelArray):
            from premonitor.models.base import NUMPY_OPS
            return getattr(NUMPY_OPS, name)(a)
        d = a.struct.degree
        c = a.coef[:, 0]
        t = a.without_constant()
        T = pad_up(t.l1_nonconstant() + t.rem)
        derivs = derivs_fn(c, d)
        global _POWERS
        if _POWERS is not None and _POWERS[0] is a:
            powers = _POWERS[1]
        else:
            powers = [None, t]
            for _ in range(2, d + 1):
                powers.append(powers[-1] * t)
            _POWERS = (a, powers)
        result = TaylorModelArray.constant(derivs[0][0], a.B, a.struct.n, d, a.lin.shape[1])
        extra = derivs[0][1].copy()
        Tk = np.ones_like(T)
        for k in range(1, d + 1):
            Tk = Tk * T
            result = result + powers[k] * derivs[k][0]
            extra = extra + derivs[k][1] * Tk
        Tk = Tk * T
        extra = extra + _LAGRANGE[name](d + 1) * Tk / factorial(d + 1)
        result.rem = pad_up(result.rem + extra * (1 + 4 * U * (d + 2)))
        return result

    def sin(self, a):
        """``sin`` (remainder ``T^(d+1)/(d+1)!`` plus coefficient errors)."""
        return self._expand(a, _sin_derivs, "sin")

    def cos(self, a):
        """``cos`` (remainder ``T^(d+1)/(d+1)!`` plus coefficient errors)."""
        return self._expand(a, _cos_derivs, "cos")

    def sinc(self, a):
        """``sin(a)/a`` (remainder ``T^(d+1)/(d+2)!`` plus coefficient errors)."""
        return self._expand(a, lambda c, d: _series_derivs(c, d, odd=False), "sinc")

    def versinc(self, a):
        """``(1 - cos a)/a`` (remainder ``T^(d+1)/(d+2)!`` plus coefficient errors)."""
        return self._expand(a, lambda c, d: _series_derivs(c, d, odd=True), "versinc")


TM_OPS = TaylorOps()
"""The :class:`TaylorOps` instance to pass as ``ops`` to model steps."""
