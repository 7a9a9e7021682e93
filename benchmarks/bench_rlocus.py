"""Root-locus benchmark: flexctl.rlocus.root_locus_map against control.root_locus_map.

Run: ``.venv/bin/python benchmarks/bench_rlocus.py`` (add ``--repeat N`` for more timing runs).

Systems (all given to both engines as the same ``control.TransferFunction``):

* balloon telescope elevation loop (``shared/spec/balloon-telescope.md`` sections 1-2, the 30 cm
  example, K_s = 50 V/rad), loop gain K_c as the locus gain, built here from the formulas:
  simplified (l -> inf) and full double pendulum, each without and with the compensator
  ``G_c = (s^2 + K1 s + K2 (1 - K3)) / (s^2 + K1 s + K2)``;
* a 10th-order loop: rigid body ``1/s^2`` plus four lightly damped (zeta = 0.01) flexible modes
  with mode shapes of alternating sign, times ``(s + 0.3)``;
* a flexible-satellite pitch loop: rigid ``1/(I s^2)``, four antisymmetric paddle modes at
  0.1-1.3 Hz with zeta = 0.005, PD controller with a second-order roll-off filter;
* a 20th-order loop (the top of the target range): rigid body plus nine modes at 0.1-3 Hz,
  zeta = 0.005, alternating mode-shape signs, PD controller.

Crossing-gain error. Reference: the exact crossing of the same coefficients, computed
independently in 50-digit decimal arithmetic: ``E(w) = Dr(w) Ni(w) - Di(w) Nr(w)`` is formed
exactly (rational coefficients), its real roots are found by Newton in 50 digits from the float
roots, and ``K = -Dr(w)/Nr(w)`` (or ``-Di/Ni``) is evaluated in 50 digits; only ``K > 0`` are
kept. Ours: ``data.crossings[i].gain``. python-control: on its gain grid, wherever a branch's
real part changes sign between neighbouring gains, the crossing gain is interpolated linearly in
K (``K_i - Re_i (K_{i+1} - K_i) / (Re_{i+1} - Re_i)``); each reference crossing takes the nearest
such estimate (a crossing with none is "missed"). The error is relative, ``|K - K_ref| / K_ref``,
the worst over the loop's crossings.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from decimal import Decimal, getcontext
from fractions import Fraction

import control
import numpy as np

from flexctl.rlocus import root_locus_map
from flexctl.rlocus.engine import SYMMETRIC_MIN_ORDER

getcontext().prec = 50

# -- systems -------------------------------------------------------------------------------------

P30 = dict(I_T=10.0, I_G=200.0, M=300.0, l=20.0, r=1.0, K_T=1.0, K_f=1.0, n=30.0, R=13.0,
           K_s=50.0, g=9.8)
COMP = (1.0, 16.0, 0.2)  # K1 (1/s), K2 (1/s^2), K3: poles at 4 rad/s straddle the 3.8 rad/s pair


def balloon_loop(form: str, comp: tuple[float, float, float] | None) -> control.TransferFunction:
    """theta3/thetaE per unit K_c, from (8), (9), (14) and (19)."""
    p = P30
    a = p["n"] * p["K_T"] / p["R"] * p["K_s"]
    b = p["n"] ** 2 * p["K_f"] * p["K_T"] / p["R"]
    it, ig, m, r, g, ell = p["I_T"], p["I_G"], p["M"], p["r"], p["g"], p["l"]
    s = control.tf("s")
    if form == "simplified":
        dg = ig * s**2 + m * g * r  # Theta2/T_M = -1/dg
        ng = 1.0 + 0 * s
    else:
        w1, w2 = g / ell, g / r  # squared
        dg = ig * s**4 + ((m * r**2 + ig) * w1 + m * r**2 * w2) * s**2 + m * r**2 * w1 * w2
        ng = s**2 + w1
    # I_T s^2 th3 + b s (th3 - th2), th2 = -(ng/dg) I_T s^2 th3
    den = s * (it * s * dg + b * (dg + it * s**2 * ng))
    loop = a * dg / den
    if comp is not None:
        k1, k2, k3 = comp
        loop = loop * (s**2 + k1 * s + k2 * (1 - k3)) / (s**2 + k1 * s + k2)
    return _clean(loop)


def _clean(sys: control.TransferFunction) -> control.TransferFunction:
    num = np.trim_zeros(np.asarray(sys.num[0][0], float), "f")
    den = np.trim_zeros(np.asarray(sys.den[0][0], float), "f")
    return control.tf(num / den[0], den / den[0])


def flexible_10th() -> control.TransferFunction:
    s = control.tf("s")
    g = 1 / s**2
    for w, c in zip([1.5, 3.7, 6.1, 9.4], [0.5, -0.3, 0.2, -0.1], strict=True):
        g = g + c / (s**2 + 2 * 0.01 * w * s + w**2)
    return _clean((s + 0.3) * g)


def flexible_20th() -> control.TransferFunction:
    """Rigid body plus nine modes (0.1-3 Hz, zeta = 0.005, alternating mode-shape signs), PD."""
    s = control.tf("s")
    g = 1 / (2000.0 * s**2)
    for i, f in enumerate(np.geomspace(0.1, 3.0, 9)):
        w = 2 * math.pi * f
        g = g + (0.2 / (i + 1)) * (-1) ** i / (2000.0 * (s**2 + 2 * 0.005 * w * s + w**2))
    return _clean((s + 0.05) * g)


def satellite_pitch() -> control.TransferFunction:
    s = control.tf("s")
    inertia = 2000.0
    g = 1 / (inertia * s**2)
    for f, c in zip([0.1, 0.35, 0.8, 1.3], [0.3, 0.15, 0.08, 0.05], strict=True):
        w = 2 * math.pi * f
        g = g + c / (inertia * (s**2 + 2 * 0.005 * w * s + w**2))
    ctrl = (s + 0.05) / (s / 2.0 + 1) ** 2  # PD (kd s + kp, kp/kd = 0.05) with roll-off
    return _clean(ctrl * g)


# -- exact reference crossings ------------------------------------------------------------------


def _jw(c: list[Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    deg = len(c) - 1
    re = [Fraction(0)] * (deg + 1)
    im = [Fraction(0)] * (deg + 1)
    for i, a in enumerate(c):
        k = deg - i
        sgn = (1, 1, -1, -1)[k % 4]
        (re if k % 2 == 0 else im)[i] = sgn * a
    return re, im


def _pmul(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] += x * y
    return out


def _psub(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:
    n = max(len(a), len(b))
    a = [Fraction(0)] * (n - len(a)) + a
    b = [Fraction(0)] * (n - len(b)) + b
    return [x - y for x, y in zip(a, b, strict=True)]


def _dval(c: list[Decimal], x: Decimal) -> Decimal:
    v = Decimal(0)
    for a in c:
        v = v * x + a
    return v


def exact_crossings(sys: control.TransferFunction) -> list[tuple[float, float]]:
    """(omega, K) of every crossing with K > 0, in 50-digit arithmetic from the coefficients."""
    num = [Fraction(float(x)) for x in np.asarray(sys.num[0][0], float)]
    den = [Fraction(float(x)) for x in np.asarray(sys.den[0][0], float)]
    dr, di = _jw(den)
    nr, ni = _jw(num)
    e = _psub(_pmul(dr, ni), _pmul(di, nr))
    while e and e[0] == 0:
        e.pop(0)
    ed = [Decimal(x.numerator) / Decimal(x.denominator) for x in e]
    deg = len(ed) - 1
    dd = [ed[i] * (deg - i) for i in range(deg)]
    tod = [lambda c=c: [Decimal(x.numerator) / Decimal(x.denominator) for x in c]
           for c in (dr, di, nr, ni)]
    drd, did, nrd, nid = (f() for f in tod)
    out: list[tuple[float, float]] = []
    for w0 in np.roots(np.array([float(x) for x in e])):
        if abs(w0.imag) > 1e-6 * abs(w0) or w0.real <= 0:
            continue
        w = Decimal(float(w0.real))
        for _ in range(200):
            step = _dval(ed, w) / _dval(dd, w)
            w -= step
            if abs(step) <= abs(w) * Decimal("1e-45"):
                break
        a, b = _dval(nrd, w), _dval(nid, w)
        nabs = sum(abs(Decimal(x.numerator) / Decimal(x.denominator)) * abs(w) ** (len(num) - 1 - i)
                   for i, x in enumerate(num))
        if (a * a + b * b).sqrt() <= Decimal("1e-9") * nabs:
            continue  # an open-loop zero on the axis (K = infinity), not a crossing
        k = -_dval(drd, w) / a if abs(a) >= abs(b) else -_dval(did, w) / b
        if k > 0 and not any(abs(float(w) - o) <= 1e-9 * o for o, _ in out):
            out.append((float(w), float(k)))
    return sorted(out, key=lambda t: t[1])


# -- python-control crossing estimate ------------------------------------------------------------


def pc_crossings(gains: np.ndarray, loci: np.ndarray) -> list[float]:
    est = []
    re = loci.real
    for j in range(re.shape[1]):
        x = re[:, j]
        for i in range(len(gains) - 1):
            if not (np.isfinite(x[i]) and np.isfinite(x[i + 1])):
                continue
            if gains[i] <= 0 or not np.isfinite(gains[i + 1]):
                continue
            if (x[i] < 0 <= x[i + 1]) or (x[i] >= 0 > x[i + 1]):
                k = gains[i] - x[i] * (gains[i + 1] - gains[i]) / (x[i + 1] - x[i])
                est.append(float(k))
    return est


def _timed(fn, repeat: int) -> tuple[float, object]:
    """Median CPU time of this process (s) over ``repeat`` runs, and the last result.

    CPU time rather than wall time: the benchmark machine is shared, and wall time mostly
    measures the other users. Both engines are single-threaded here (small matrices).
    """
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


def _cross_check_balloon() -> None:
    """Compare the loops built here with ``flexctl.balloon.model.open_loop`` when available."""
    try:
        from flexctl.balloon import model
        from flexctl.balloon.params import preset
    except ImportError:
        print("\n(flexctl.balloon.model not available: no cross-check of the balloon loops)")
        return
    p = preset("30cm")
    pts = np.array([0.3j, 1j, 2.5 + 1j, 4j, 10j])
    worst = 0.0
    for form in ("simplified", "full"):
        ref = model.open_loop(p, kc=1.0, compensator=None, form=form)
        ours = balloon_loop(form, None)
        a = np.array([complex(ref(x)) for x in pts])
        b = np.array([complex(ours(x)) for x in pts])
        worst = max(worst, float(np.max(np.abs(a - b) / np.abs(b))))
    print(f"\ncross-check: the balloon loops (Gc = 1) built here agree with "
          f"flexctl.balloon.model.open_loop to {worst:.1e} (relative, at 5 frequencies)")


def _symmetric_compare(cases: list[tuple[str, control.TransferFunction]], repeat: int) -> None:
    """Our engine with ``symmetric=False`` and ``True``, timed in alternating runs."""
    print(f"\n{'system':34s} {'n':>3s} | {'full ms':>8s} {'half ms':>8s} {'half/full':>9s} | "
          f"{'pts full':>8s} {'pts half':>8s}")
    for name, sys in cases:
        n = len(sys.den[0][0]) - 1
        tf_, th_ = [], []
        for _ in range(repeat):
            t, a = _timed(lambda sys=sys: root_locus_map(sys, symmetric=False), 1)
            tf_.append(t)
            t, b = _timed(lambda sys=sys: root_locus_map(sys, symmetric=True), 1)
            th_.append(t)
        mf, mh = statistics.median(tf_), statistics.median(th_)
        print(f"{name:34s} {n:3d} | {1e3 * mf:8.1f} {1e3 * mh:8.1f} {mh / mf:9.2f} | "
              f"{a.gains.size:8d} {b.gains.size:8d}")  # type: ignore[attr-defined]
    print("(the default uses the symmetric continuation from order "
          f"{SYMMETRIC_MIN_ORDER} up)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timing runs per engine (median)")
    ap.add_argument("--symmetric-compare", action="store_true",
                    help="also time our engine with the conjugate-symmetric continuation forced "
                         "on and off (alternating runs), per system")
    args = ap.parse_args()
    cases = [
        ("balloon simplified, Gc = 1", balloon_loop("simplified", None)),
        ("balloon simplified, compensated", balloon_loop("simplified", COMP)),
        ("balloon full, Gc = 1", balloon_loop("full", None)),
        ("balloon full, compensated", balloon_loop("full", COMP)),
        ("10th order, 4 flexible modes", flexible_10th()),
        ("satellite pitch, 4 paddle modes", satellite_pitch()),
        ("20th order, 9 flexible modes", flexible_20th()),
    ]
    # warm-up (imports, caches) outside the timings
    root_locus_map(cases[0][1])
    control.root_locus_map(cases[0][1])
    head = (f"{'system':34s} {'n':>3s} {'ncross':>6s} | {'cpu ours':>9s} {'cpu pc':>8s} "
            f"{'ratio':>6s} | {'pts ours':>8s} {'pts pc':>6s} | {'Kerr ours':>9s} "
            f"{'Kerr pc':>9s} {'pc/ours':>9s}")
    print(head)
    print("-" * len(head))
    for name, sys in cases:
        n = len(sys.den[0][0]) - 1
        ref = exact_crossings(sys)
        t_ours, ours = _timed(lambda sys=sys: root_locus_map(sys), args.repeat)
        t_pc, pc = _timed(lambda sys=sys: control.root_locus_map(sys), args.repeat)
        err_o = 0.0
        err_p = 0.0
        missed = 0
        pc_est = pc_crossings(np.asarray(pc.gains), np.asarray(pc.loci))
        for w, k in ref:
            cand = [c.gain for c in ours.crossings if abs(c.omega - w) <= 1e-6 * max(w, 1.0)]
            err_o = max(err_o, min((abs(c - k) / k for c in cand), default=math.inf))
            if pc_est:
                err_p = max(err_p, min(abs(c - k) / k for c in pc_est))
            else:
                missed += 1
        if not ref:
            eo = ep = rat = "-"
        else:
            eo = f"{err_o:9.1e}"
            ep = "missed" if missed else f"{err_p:9.1e}"
            if missed:
                rat = "-"
            elif err_o == 0:
                rat = f">{err_p / 1.1e-16:.1e}"
            else:
                rat = f"{err_p / err_o:9.1e}"
        print(f"{name:34s} {n:3d} {len(ref):6d} | {1e3 * t_ours:9.1f} {1e3 * t_pc:8.1f} "
              f"{t_ours / t_pc:6.1f} | {ours.gains.size:8d} {len(pc.gains):6d} | {eo:>9s} "
              f"{ep:>9s} {rat:>9s}")
    _cross_check_balloon()
    if args.symmetric_compare:
        _symmetric_compare(cases, args.repeat)
    print("\ncpu = median CPU time per locus (ms), ratio = ours / pc; pts = samples (gains);")
    print("Kerr = worst relative crossing-gain error against the 50-digit reference; pc/ours =")
    print("python-control's error over ours (an exact 0 for ours is counted as 1.1e-16).")


if __name__ == "__main__":
    main()
