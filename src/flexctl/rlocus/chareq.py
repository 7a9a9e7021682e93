"""The closed-loop characteristic equation ``chi(s, K) = D(s) + K N(s) = 0`` in native form.

Two evaluators share one interface:

* :class:`CoefficientEquation` (transfer-function input): D and N from their coefficients
  (Horner), roots seeded by the eigenvalues of the companion matrix of ``D + K N`` (LAPACK
  balances it);
* :class:`FactoredEquation` (zero/pole/gain or state-space input): ``D = prod(s - p)``,
  ``N = k prod(s - z)``, roots seeded by the eigenvalues of the closed-loop matrix
  ``A - K/(1 + K d) b c`` of the state-space model given (or of a series-cascade realisation of
  the zero/pole/gain data).

The conditioning rule: the characteristic equation is always evaluated, and Newton-polished, in the
form the user's numbers define exactly; seeds come from eigenvalues of a closed-loop state-space
matrix whenever a realisation other than the companion form is available (state-space or
zero/pole/gain input), because the roots of expanded polynomial coefficients of a high-order loop
with lightly damped modes are far more sensitive than the eigenvalues of a physical or cascade
realisation. Only for coefficient input, where the coefficients *are* the data, is the companion
matrix used.

Relative residual of a root ``r`` at gain ``K`` (the accuracy measure of the engine):

* coefficient form: ``|D(r) + K N(r)| / (sum |d_i| |r|^i + |K| sum |n_i| |r|^i)``, the
  componentwise backward error in the coefficients;
* factored form (``D = prod(s - p_i)``, ``N = k prod(s - z_j)``, evaluated as products):
  ``|D(r) + K N(r)| / (|D(r)| + sum_i |p_i| prod_{j != i} |r - p_j| + |K| (|N(r)| +
  |k| sum_j |z_j| prod_{l != j} |r - z_l|))``, the componentwise backward error with respect to
  relative perturbations of the poles, the zeros and the gains (first order). It is the analogue
  of the coefficient measure and stays meaningful when a root is within rounding of a pole (small
  K), where ``|D| + |K N|`` alone would be of the order of the root's own rounding error.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from flexctl.lti.convert import SisoSystem

__all__ = ["CharEquation", "CoefficientEquation", "FactoredEquation", "char_equation"]

CArr = NDArray[np.complex128]
FArr = NDArray[np.float64]
_EPS = float(np.finfo(float).eps)


class CharEquation(Protocol):
    """Interface of the characteristic-equation evaluators."""

    n: int
    poles: CArr
    zeros: CArr

    def derivs(self, s: CArr) -> tuple[CArr, CArr, CArr, CArr, CArr, CArr]:
        """Return ``D, D', D'', N, N', N''`` at ``s``."""
        ...

    def seed_roots(self, gains: FArr) -> CArr:
        """Eigenvalue estimates of the closed-loop roots, shape ``(len(gains), n)``."""
        ...

    def residual(self, r: CArr, gains: FArr) -> FArr:
        """Relative residual of roots ``r`` (shape ``(M, n)``) at ``gains`` (shape ``(M,)``)."""
        ...

    def residual_info(
        self, r: CArr, gains: FArr, f: CArr | None = None, df: CArr | None = None
    ) -> tuple[FArr, CArr, FArr]:
        """Relative residuals, ``d chi / ds`` and attainable accuracy (rad/s).

        ``f`` and ``df``, if given, are ``chi`` and ``d chi / ds`` at ``r`` already evaluated.
        """
        ...

    def dlogl(self, s: CArr) -> tuple[CArr, CArr]:
        """``h = N'/N - D'/D`` (zero at breakaway points) and ``h'``."""
        ...

    def snap(self, r: CArr, gains: FArr) -> CArr:
        """Set the structural (gain-independent, exact) roots exactly."""
        ...

    def num_at(self, s: CArr) -> CArr:
        """``N(s)``."""
        ...

    def f_df(self, r: CArr, k: FArr) -> tuple[CArr, CArr]:
        """``chi`` and ``d chi / ds`` at roots ``r`` (M, n) and gains ``k`` (M, 1)."""
        ...

    def f_df_point(self, x: complex, k: float) -> tuple[complex, complex]:
        """``chi`` and ``d chi / ds`` at one point ``x`` and gain ``k`` (Python scalars)."""
        ...


_SMALL = 4  # up to this many points, Python scalars beat NumPy's per-call overhead


def _horner3(c: FArr, s: CArr) -> tuple[CArr, CArr, CArr]:
    if s.size <= _SMALL:  # scalar fast path (special points)
        out = np.empty((3, s.size), complex)
        cl = c.tolist()
        for i, x in enumerate(s.ravel().tolist()):
            ps, dps, ddps = 0j, 0j, 0j
            for a in cl:
                ddps = ddps * x + 2.0 * dps
                dps = dps * x + ps
                ps = ps * x + a
            out[:, i] = (ps, dps, ddps)
        shape = s.shape
        return (out[0].reshape(shape), out[1].reshape(shape), out[2].reshape(shape))
    p = np.zeros_like(s)
    dp = np.zeros_like(s)
    ddp = np.zeros_like(s)
    for a in c:
        ddp = ddp * s + 2.0 * dp
        dp = dp * s + p
        p = p * s + a
    return p, dp, ddp


def _taylor(c: FArr, x: CArr, order: int) -> list[CArr]:
    """Taylor coefficients ``t_0 .. t_order`` at ``x`` (S,) of polynomials ``c`` (S, n+1)."""
    work = c.astype(complex)
    out: list[CArr] = []
    for _ in range(order + 1):
        if work.shape[1] == 0:
            out.append(np.zeros(x.shape, complex))
            continue
        acc = np.zeros(x.shape, complex)
        nxt = np.zeros((x.size, work.shape[1] - 1), complex)
        for m in range(work.shape[1]):
            acc = acc * x + work[:, m]
            if m < work.shape[1] - 1:
                nxt[:, m] = acc
        out.append(acc)
        work = nxt
    return out


class CoefficientEquation:
    """``D + K N`` from polynomial coefficients (highest power first, ``den[0] = 1``)."""

    def __init__(self, sys: SisoSystem) -> None:
        self.den = np.asarray(sys.den, float)
        self.num = np.asarray(sys.num, float)
        self.n = self.den.size - 1
        self.num_pad = np.concatenate([np.zeros(self.den.size - self.num.size), self.num])
        self.poles = np.asarray(sys.poles, complex)
        self.zeros = np.asarray(sys.zeros, complex)
        self._pairs = list(zip(self.den.tolist(), self.num_pad.tolist(), strict=True))

    def derivs(self, s: CArr) -> tuple[CArr, CArr, CArr, CArr, CArr, CArr]:
        s = np.asarray(s, complex)
        d, dd, ddd = _horner3(self.den, s)
        n, dn, ddn = _horner3(self.num, s)
        return d, dd, ddd, n, dn, ddn

    def f_df(self, r: CArr, k: FArr) -> tuple[CArr, CArr]:
        """``chi`` and ``d chi / ds`` at roots ``r`` (M, n) and gains ``k`` (M, 1).

        ``k`` may also have the shape of ``r`` (one gain per root, e.g. ``(1, E)``).
        """
        # coefficient index first: each Horner step adds one contiguous slice
        c = self.den[:, None, None] + self.num_pad[:, None, None] * k[None, :, :]
        shape = np.broadcast_shapes(r.shape, k.shape)
        p = np.empty(shape, complex)
        p[...] = c[0]
        dp = np.zeros(shape, complex)
        for i in range(1, c.shape[0]):
            dp *= r
            dp += p
            p *= r
            p += c[i]
        return p, dp

    def f_df_point(self, x: complex, k: float) -> tuple[complex, complex]:
        """``chi`` and ``d chi / ds`` at one point (Horner in Python scalars)."""
        d0, n0 = self._pairs[0]
        p = complex(d0 + k * n0)
        dp = 0j
        for d, n in self._pairs[1:]:
            dp = dp * x + p
            p = p * x + (d + k * n)
        return p, dp

    def num_at(self, s: CArr) -> CArr:
        """``N(s)``."""
        p = np.zeros_like(s)
        for a in self.num:
            p = p * s + a
        return p

    def seed_roots(self, gains: FArr) -> CArr:
        g = np.asarray(gains, float)
        c = self.den[None, :] + g[:, None] * self.num_pad[None, :]
        c = c / c[:, :1]
        m = g.size
        comp = np.zeros((m, self.n, self.n))
        comp[:, 0, :] = -c[:, 1:]
        if self.n > 1:
            idx = np.arange(self.n - 1)
            comp[:, idx + 1, idx] = 1.0
        return np.asarray(np.linalg.eigvals(comp), complex)

    def residual(self, r: CArr, gains: FArr) -> FArr:
        return self.residual_info(r, gains)[0]

    def residual_info(
        self, r: CArr, gains: FArr, f: CArr | None = None, df: CArr | None = None
    ) -> tuple[FArr, CArr, FArr]:
        """Relative residuals, ``d chi / ds`` and attainable accuracy (rad/s) of roots ``r``.

        ``f`` and ``df``, if given, are ``chi`` and ``d chi / ds`` at ``r`` already evaluated.
        The attainable accuracy is the forward-error bound of a root implied by its backward
        error ``beta = max(residual, eps)``: ``min_j (beta S / |chi^(j)(r) / j!|)^(1/j)``,
        ``j = 1..3``, ``S = sum |c_i| |r|^i`` (j > 1 matters only near multiple roots).
        """
        k = np.asarray(gains, float)[:, None]
        if f is None or df is None:
            f, df = self.f_df(r, k)
        ar = np.abs(r)
        # sum |d_i| |r|^i + |K| sum |n_i| |r|^i in one Horner pass (per-row coefficients)
        ad, an, kk = np.abs(self.den), np.abs(self.num_pad), np.abs(k)
        scale = np.zeros_like(ar)
        for a_d, a_n in zip(ad, an, strict=True):
            scale *= ar
            scale += a_d + kk * a_n
        res = np.abs(f) / np.where(scale > 0, scale, 1.0)
        beta = np.maximum(res, _EPS)  # backward error achieved (at least rounding)
        with np.errstate(divide="ignore", invalid="ignore"):
            acc = np.where(scale > 0, beta * scale / np.abs(df), 0.0)
        sus = acc > 1e-9 * np.maximum(ar, 1.0)
        if np.any(sus):
            # near a multiple root: (beta S / |chi^(j)/j!|)^(1/j), j = 2, 3
            i, j = np.nonzero(sus)
            c = self.den[None, :] + k[i] * self.num_pad[None, :]
            t = _taylor(c, r[i, j], 3)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                for order in (2, 3):
                    acc[i, j] = np.minimum(
                        acc[i, j], (beta[i, j] * scale[i, j] / np.abs(t[order])) ** (1.0 / order)
                    )
        return np.asarray(res), df, np.asarray(acc)

    def snap(self, r: CArr, gains: FArr) -> CArr:
        """Set structural roots exactly: ``s = 0`` with the multiplicity of the trailing zero
        coefficients of ``D + K N`` (a nonzero estimate of such a root has residual ~1)."""
        c = self.den[None, :] + np.asarray(gains, float)[:, None] * self.num_pad[None, :]
        nz = c[:, ::-1] != 0
        count = np.where(np.any(nz, axis=1), np.argmax(nz, axis=1), 0)
        if not np.any(count):
            return r
        r = r.copy()
        order = np.argsort(np.abs(r), axis=1)
        for i in np.flatnonzero(count):
            r[i, order[i, : count[i]]] = 0.0
        return r

    def dlogl(self, s: CArr) -> tuple[CArr, CArr]:
        d, dd, ddd, n, dn, ddn = self.derivs(s)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            h = dn / n - dd / d
            hp = (ddn * n - dn**2) / n**2 - (ddd * d - dd**2) / d**2
        return h, hp


def _prod_derivs(s: CArr, roots: CArr) -> tuple[CArr, CArr, CArr]:
    """``P, P', P''`` of ``P(s) = prod(s - roots)`` without divisions (valid at the roots)."""
    s = np.asarray(s, complex)
    if roots.size == 0:
        one = np.ones_like(s)
        return one, np.zeros_like(s), np.zeros_like(s)
    if s.size <= _SMALL:  # scalar fast path (special points)
        out = np.empty((3, s.size), complex)
        rl = roots.tolist()
        for i, x in enumerate(s.ravel().tolist()):
            ps, dps, ddps = 1 + 0j, 0j, 0j
            for a in rl:
                y = x - a
                ddps = ddps * y + 2.0 * dps
                dps = dps * y + ps
                ps = ps * y
            out[:, i] = (ps, dps, ddps)
        return (out[0].reshape(s.shape), out[1].reshape(s.shape), out[2].reshape(s.shape))
    p = np.ones_like(s)
    dp = np.zeros_like(s)
    ddp = np.zeros_like(s)
    for a in roots:
        x = s - a
        ddp = ddp * x + 2.0 * dp
        dp = dp * x + p
        p = p * x
    return p, dp, ddp


def _prod_and_sensitivity(r: CArr, roots: CArr) -> tuple[CArr, FArr]:
    """``P = prod(r - a_i)`` and ``sum_i |a_i| prod_{j != i} |r - a_j|`` (no divisions)."""
    if roots.size == 0:
        return np.ones_like(r), np.zeros(r.shape)
    diff = r[..., None] - roots
    p = np.prod(diff, axis=-1)
    a = np.abs(diff)
    ones = np.ones(a.shape[:-1] + (1,))
    pre = np.concatenate([ones, np.cumprod(a, axis=-1)[..., :-1]], axis=-1)
    suf = np.concatenate([np.cumprod(a[..., ::-1], axis=-1)[..., :-1][..., ::-1], ones], axis=-1)
    sens = np.sum(np.abs(roots) * pre * suf, axis=-1)
    return p, np.asarray(sens)


class FactoredEquation:
    """``D + K N`` with ``D = prod(s - p)`` and ``N = k prod(s - z)``; seeds from ``A - K b c``."""

    def __init__(self, sys: SisoSystem) -> None:
        assert sys.ss is not None
        self.poles = np.asarray(sys.poles, complex)
        self.zeros = np.asarray(sys.zeros, complex)
        self.k = float(sys.gain)
        self.n = self.poles.size
        self._pole_list = [complex(v) for v in self.poles]
        self._zero_list = [complex(v) for v in self.zeros]
        a, b, c, d = sys.ss
        self.a = np.asarray(a, float)
        self.bc = np.asarray(b, float) @ np.asarray(c, float)
        self.d = float(np.asarray(d).ravel()[0])

    def derivs(self, s: CArr) -> tuple[CArr, CArr, CArr, CArr, CArr, CArr]:
        d, dd, ddd = _prod_derivs(s, self.poles)
        n, dn, ddn = _prod_derivs(s, self.zeros)
        return d, dd, ddd, self.k * n, self.k * dn, self.k * ddn

    def f_df(self, r: CArr, k: FArr) -> tuple[CArr, CArr]:
        d, dd, _ = _prod_derivs(r, self.poles)
        n, dn, _ = _prod_derivs(r, self.zeros)
        return d + k * self.k * n, dd + k * self.k * dn

    def f_df_point(self, x: complex, k: float) -> tuple[complex, complex]:
        """``chi`` and ``d chi / ds`` at one point (products in Python scalars)."""
        d, dd = 1 + 0j, 0j
        for a in self._pole_list:
            y = x - a
            dd = dd * y + d
            d = d * y
        n, dn = 1 + 0j, 0j
        for a in self._zero_list:
            y = x - a
            dn = dn * y + n
            n = n * y
        kk = k * self.k
        return d + kk * n, dd + kk * dn

    def num_at(self, s: CArr) -> CArr:
        """``N(s)``."""
        return np.asarray(self.k * _prod_derivs(s, self.zeros)[0])

    def seed_roots(self, gains: FArr) -> CArr:
        g = np.asarray(gains, float)
        fac = g / (1.0 + g * self.d)
        mats = self.a[None, :, :] - fac[:, None, None] * self.bc[None, :, :]
        return np.asarray(np.linalg.eigvals(mats), complex)

    def residual(self, r: CArr, gains: FArr) -> FArr:
        return self.residual_info(r, gains)[0]

    def residual_info(
        self, r: CArr, gains: FArr, f: CArr | None = None, df: CArr | None = None
    ) -> tuple[FArr, CArr, FArr]:
        """Relative residuals, ``d chi / ds`` and attainable accuracy (rad/s) of roots ``r``.

        ``f`` and ``df``, if given, are ``chi`` and ``d chi / ds`` at ``r`` already evaluated.
        """
        k = np.asarray(gains, float)[:, None]
        d, sd = _prod_and_sensitivity(r, self.poles)
        n, sn = _prod_and_sensitivity(r, self.zeros)
        n = self.k * n
        sn = abs(self.k) * sn
        scale = np.abs(d) + sd + np.abs(k) * (np.abs(n) + sn)
        res = np.abs(d + k * n) / np.where(scale > 0, scale, 1.0)
        if df is None:
            _, df = self.f_df(r, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            acc = np.where(scale > 0, _EPS * scale / np.abs(df), 0.0)
        sus = acc > 1e-9 * np.maximum(np.abs(r), 1.0)
        if np.any(sus):
            i, j = np.nonzero(sus)
            x = r[i, j]
            _, _, ddd = _prod_derivs(x, self.poles)
            _, _, ddn = _prod_derivs(x, self.zeros)
            t2 = 0.5 * (ddd + k[i, 0] * self.k * ddn)
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                acc[i, j] = np.minimum(acc[i, j], np.sqrt(_EPS * scale[i, j] / np.abs(t2)))
        return np.asarray(res), df, np.asarray(acc)

    def snap(self, r: CArr, gains: FArr) -> CArr:
        """Set structural roots exactly: a pole equal to a zero is a root at every gain."""
        common: list[complex] = []
        zs = list(self.zeros)
        for p in self.poles:
            if p in zs:
                zs.remove(p)
                common.append(complex(p))
        if not common:
            return r
        r = r.copy()
        tol = 1e-6 * max(1.0, float(np.max(np.abs(self.poles))))
        for v in set(common):
            mu = common.count(v)
            dist = np.abs(r - v)
            near = np.argsort(dist, axis=1)[:, :mu]
            ok = np.take_along_axis(dist, near, axis=1) <= tol
            rows = np.nonzero(ok)
            r[rows[0], near[rows]] = v
        return r

    def dlogl(self, s: CArr) -> tuple[CArr, CArr]:
        s = np.asarray(s, complex)
        dz = s[..., None] - self.zeros
        dp = s[..., None] - self.poles
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            h = np.sum(1.0 / dz, axis=-1) - np.sum(1.0 / dp, axis=-1)
            hp = -np.sum(1.0 / dz**2, axis=-1) + np.sum(1.0 / dp**2, axis=-1)
        return h, hp


def char_equation(sys: SisoSystem) -> CoefficientEquation | FactoredEquation:
    """Pick the evaluator for ``sys`` by the conditioning rule (see the module docstring)."""
    if sys.source == "tf" or sys.ss is None:
        return CoefficientEquation(sys)
    return FactoredEquation(sys)
