"""The time-varying propagator (flexctl.sim.varying) against independent references.

References written here: SciPy's Frechet derivative of expm and Gauss-Legendre quadrature for
the Dyson blocks; ``solve_ivp`` (DOP853, rtol 1e-10) on ``M(gamma(t)) z'' + D z' + K z = B u``
with ``M`` from the trigonometric mass-matrix function for the rotating-paddle runs; the
time-invariant ``Exact`` propagator for a constant plant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from flexctl.actuators.thrusters import unit_force_matrix, unit_torque_matrix
from flexctl.errors import ParameterError
from flexctl.loop import make_setup
from flexctl.loop.plant import build_plant
from flexctl.sim import (
    Exact,
    InputProfile,
    LinearPlant,
    SimState,
    TickClock,
    VaryingLinearPlant,
    simulate,
)
from flexctl.sim.integrators import _segments
from flexctl.sim.varying import first_order_blocks, grid_tables, node_spacing
from flexctl.spacecraft import assemble, ets6_description, mass_matrix_function

DAY = 86400.0
TURN = 2 * math.pi / DAY  # one turn a day [rad/s]
PERIOD = 250_000  # ticks (0.25 s)


@pytest.fixture(scope="module")
def ets6():
    desc = ets6_description()
    setup = make_setup(desc)
    thr = setup.thrusters
    w = np.zeros((6, 9))
    w[:3, :6] = unit_force_matrix(thr)
    w[3:, :6] = unit_torque_matrix(thr)
    w[3:, 6:] = np.eye(3)
    model = assemble(desc, math.pi)
    return {"desc": desc, "thr": thr, "Bq": model.B_ft @ w, "D": model.D, "K": model.K,
            "mf": mass_matrix_function(desc)}


def _varying(ets6, rate, g0=math.pi, spacing_deg=6.0, degree=13):
    desc, thr = ets6["desc"], ets6["thr"]

    def matrices(t):
        p = build_plant(assemble(desc, g0 + rate * t), thr).plant
        return p.A, p.B

    return VaryingLinearPlant(matrices, 40, 9, node_spacing([rate], spacing_deg), degree)


def _reference(ets6, rate, x0, schedule, g0=math.pi, rtol=1e-10):
    """solve_ivp between the input edges on M(gamma(t)) z'' = -D z' - K z + B u."""
    mf, D, K, Bq = ets6["mf"], ets6["D"], ets6["K"], ets6["Bq"]
    # M(gamma) = sum_k b_k(gamma) M_k exactly, b = (1, cos g, sin g, cos 2g, sin 2g)
    # (MassMatrixFunction's coefficients; the single-angle inertia table is constant)
    coef = mf.coefficients[0].reshape(5, -1)
    DK = np.hstack([K, D])
    y = np.array(x0, dtype=float)
    out = [y.copy()]
    for k, prof in enumerate(schedule):
        for a, b, u in _segments(prof):
            f = Bq @ u[0]

            def rhs(t, y, f=f):
                g = g0 + rate * t
                M = (np.array([1.0, math.cos(g), math.sin(g), math.cos(2 * g), math.sin(2 * g)])
                     @ coef).reshape(20, 20)
                return np.concatenate([y[20:], np.linalg.solve(M, f - DK @ y)])

            t0 = k * 0.25 + a * 1e-6
            t1 = k * 0.25 + b * 1e-6
            sol = solve_ivp(rhs, (t0, t1), y, method="DOP853", rtol=rtol, atol=1e-14)
            assert sol.success
            y = sol.y[:, -1]
        out.append(y.copy())
    return np.array(out)


def _schedule(n_cycles, rng, pulses=True, offgrid=True):
    """Thruster pulses [0, 2c) ms, a torque pulse at fractional ticks, a random base torque."""
    out = []
    for _ in range(n_cycles):
        u0 = np.zeros((1, 9))
        u0[0, 6:] = rng.normal(size=3) * 0.01
        cols, amp, st, sp = [], [], [], []
        if pulses and rng.random() < 0.5:
            c = int(rng.integers(0, 6))
            cols.append(c)
            amp.append(0.95)
            st.append(0.0)
            sp.append(2000.0 * int(rng.integers(15, 126)))
        if offgrid and rng.random() < 0.5:
            cols.append(6 + int(rng.integers(0, 3)))
            amp.append(0.015)
            st.append(1234.5)
            sp.append(201_234.75)
        p = len(cols)
        out.append(InputProfile(PERIOD, u0, np.array(cols, dtype=np.int64),
                                np.array([amp]).reshape(1, p), np.array([st]).reshape(1, p),
                                np.array([sp]).reshape(1, p)))
    return out


def _x0():
    x0 = np.zeros(40)
    x0[4] = 1e-3  # pitch
    x0[23] = 1e-4  # roll rate
    x0[26] = 1e-3  # out-of-plane 1 (south) rate
    return x0


# ------------------------------------------------------------------------------ the blocks
def test_dyson_blocks_equal_the_frechet_derivative_and_quadrature(rng):
    n, m = 6, 2
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    Ad = rng.normal(size=(n, n))
    Bd = rng.normal(size=(n, m))
    L = 0.37
    P, J0, J1 = first_order_blocks(A, B, Ad, Bd, L)
    Aa = np.zeros((n + m, n + m))
    Aa[:n, :n], Aa[:n, n:] = A, B
    Xa = np.zeros_like(Aa)
    Xa[:n, :n], Xa[:n, n:] = Ad, Bd
    E, F = sla.expm_frechet(Aa * L, Xa * L)
    assert np.allclose(P, E[:n], rtol=0, atol=1e-13)
    assert np.allclose(J0, F[:n], rtol=0, atol=1e-12)
    s, w = np.polynomial.legendre.leggauss(40)
    s = 0.5 * L * (s + 1.0)
    w = 0.5 * L * w
    J1q = sum(wi * si * sla.expm(Aa * (L - si)) @ Xa @ sla.expm(Aa * si)
              for si, wi in zip(s, w, strict=True))
    assert np.allclose(J1, J1q[:n], rtol=0, atol=1e-12)


def test_grid_recursion_equals_the_direct_blocks(rng):
    n, m = 5, 3
    A = rng.normal(size=(n, n)) * 3.0
    B = rng.normal(size=(n, m))
    Ad = rng.normal(size=(n, n))
    Bd = rng.normal(size=(n, m))
    h = 1e-3
    G, J0, J1 = grid_tables(A, B, Ad, Bd, h, 250)
    for k in (0, 1, 7, 120, 250):
        P, j0, j1 = first_order_blocks(A, B, Ad, Bd, k * h)
        assert np.allclose(G[k].T, P[:, n:], rtol=0, atol=1e-13), k
        assert np.allclose(J0[k].T, j0[:, n:], rtol=0, atol=1e-13), k
        assert np.allclose(J1[k].T, j1[:, n:], rtol=0, atol=1e-14), k


def test_offgrid_lengths_equal_the_direct_blocks(ets6):
    """A pulse ending at a fractional tick: the Taylor series from the nearest grid length
    against the blocks computed directly at that length (same interpolated matrices)."""
    rate = 50 * TURN
    vp = _varying(ets6, rate)
    prop = Exact().prepare(vp, TickClock())
    t0 = 1000 * PERIOD
    w_s = PERIOD * 1e-6
    t_m = t0 * 1e-6 + 0.5 * w_s
    i, pw = prop._locate(t_m)
    prop._coefficients(i, ("F", PERIOD), lambda nd: prop._window(nd, PERIOD))
    prop._cycle_cols = {}
    prop._cycle_mats = None
    A, B, Ad, Bd = prop.matrices_at(t_m)
    for L_ticks in (1234.5, 201_234.75, 249_999.3, 0.6):
        got = prop._column(i, pw, L_ticks, 7, PERIOD)
        L = L_ticks * 1e-6
        P, J0, J1 = first_order_blocks(A, B, Ad, Bd, L)
        want = (P + J1 + (0.5 * w_s - L) * J0)[:, 40 + 7]
        assert np.max(np.abs(got - want)) <= 1e-11 * np.max(np.abs(want)), L_ticks


# ------------------------------------------------------------------------------ constant plant
def test_a_constant_varying_plant_is_the_time_invariant_exact_map(ets6, rng):
    sp = build_plant(assemble(ets6["desc"], 2.0), ets6["thr"]).plant
    vp = VaryingLinearPlant(lambda t: (sp.A, sp.B), 40, 9, 900.0)
    sched = _schedule(40, rng)
    a = simulate(vp, Exact(), _x0(), duration_ticks=40 * PERIOD, period_ticks=PERIOD,
                 schedule=sched)
    b = simulate(sp, Exact(), _x0(), duration_ticks=40 * PERIOD, period_ticks=PERIOD,
                 schedule=sched)
    # to rounding: the 3-block expm (size 147) and the 49 x 49 one round differently, ~1e-13
    # of |Phi| (max entry 17) per period
    scale = np.max(np.abs(b.x))
    assert np.max(np.abs(a.x - b.x)) <= 1e-11 * scale


# ------------------------------------------------------------------------------ against solve_ivp
def _global_bound(prop, res, sched):
    """Two error estimates from the leading term left out, the second-order Dyson term ``D2``
    of each period (computed at the nearest node), plus the interpolation estimate:

    * the norm bound: sum over the cycles of |D2| * |state and input|, carried to the end by the
      norms of the products of the propagator's period maps (no cancellation between periods);
    * the propagated leading term: ``e_{k+1} = F_k e_k + D2 [x_k; u0_k]`` as a vector (the
      pulses' part of the term left out), max-abs over the states after each cycle.
    """
    K = len(sched)
    n = res.x.shape[-1]
    loc = np.zeros(K)
    maps = []
    local: dict[int, np.ndarray] = {}  # per node (the term is taken at the nearest node)
    interp: dict[int, float] = {}  # per interval (the estimate is a max over the interval)
    ev = np.zeros(n)
    lead = np.zeros(K + 1)
    for k, prof in enumerate(sched):
        t_m = (k + 0.5) * 0.25
        j = round(t_m / prop.delta)
        if j not in local:
            local[j] = prop.second_order_term(t_m, 0.25)
        i = math.floor(t_m / prop.delta)
        if i not in interp:
            interp[i] = prop.interpolation_error_estimate(t_m, PERIOD)
        D2 = local[j]
        eps = float(np.linalg.norm(D2, 2)) + interp[i]
        size = (np.linalg.norm(res.x[k, 0]) + np.abs(prof.u0).sum()
                + 2.0 * np.abs(prof.amp).sum())
        loc[k] = eps * size
        F = prop.transition(k * PERIOD, PERIOD)[0]
        maps.append(F)
        ev = F @ ev + D2[:, :n] @ res.x[k, 0] + D2[:, n:] @ np.ravel(prof.u0)
        lead[k + 1] = np.max(np.abs(ev))
    P = np.eye(n)
    total = 0.0
    for k in range(K - 1, -1, -1):
        total += np.linalg.norm(P, 2) * loc[k]
        P = P @ maps[k]
    return total, lead


def test_rotating_paddles_match_solve_ivp_within_the_error_estimate(ets6, rng):
    """A quarter turn at an accelerated rate (90 deg in 90 s: 960x one turn a day), full
    20-DOF ETS-VI, thruster pulses on the 1 ms grid, torque pulses at fractional ticks."""
    rate = math.radians(90.0) / 90.0
    n_cyc = 360
    vp = _varying(ets6, rate)
    sched = _schedule(n_cyc, rng)
    res = simulate(vp, Exact(), _x0(), duration_ticks=n_cyc * PERIOD, period_ticks=PERIOD,
                   schedule=sched)
    ref = _reference(ets6, rate, _x0(), sched)
    err = np.max(np.abs(res.x[:, 0] - ref), axis=1)
    bound, lead = _global_bound(res.state.propagator, res, sched)
    assert err[-1] <= bound
    assert np.max(err) <= bound
    # the norm bound is loose (measured 1.5e5x: the rigid drift makes the period-map products'
    # norms grow, and the term's state columns meet small states), but the error IS the term
    # left out: propagated as a vector it explains the error to a factor < 3 (measured
    # err / lead = 1.5 after 15 s, 2.6 at the end; the rest is the pulses' part of the term)
    for k in (60, 120, 240, n_cyc):
        assert 0.5 * lead[k] <= err[k] <= 4.0 * lead[k], (k, err[k], lead[k])
    # the rigorous norm bound of the module (dyson_local_bound) holds too, but is 1e7 loose:
    # the oscillatory integrals cancel (docs/simulation.md)
    prop = res.state.propagator
    assert prop.local_error_bound(45.0, 0.25) > 1e3 * np.linalg.norm(
        prop.second_order_term(45.0, 0.25), 2)
    # and far below what freezing the paddle angle for a cycle costs (a sanity scale)
    assert np.max(err) < 1e-3 * np.max(np.abs(ref))


@pytest.mark.parametrize("length, offset", [(0.25, None), (0.1, 0.025)])
def test_second_order_term_is_what_the_first_order_step_leaves_out(rng, length, offset):
    """A small plant with A(t) = A0 + t A1 + t^2/2 A2, B(t) = B0 + t B1: the exact transition of
    a piece (``solve_ivp`` on U' = A~(t) U, rtol 1e-13) minus the first-order Dyson step
    (``first_order_blocks``) is the second-order term, to third order (a centred piece and one
    ending at the period's end, expansion at the node t = 3 s)."""
    n, m = 4, 1
    A0 = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
    A1, A2 = 0.3 * rng.standard_normal((n, n)), 0.5 * rng.standard_normal((n, n))
    B0, B1 = rng.standard_normal((n, m)), 0.3 * rng.standard_normal((n, m))

    def matrices(t):
        return A0 + t * A1 + 0.5 * t * t * A2, B0 + t * B1

    vp = VaryingLinearPlant(matrices, n, m, node_spacing_s=1.0, degree=5)
    prop = Exact().prepare(vp, TickClock())
    tm = 3.0
    a = tm - 0.5 * length if offset is None else tm + offset

    def rhs(t, y):
        A, B = matrices(t)
        Aa = np.zeros((n + m, n + m))
        Aa[:n, :n], Aa[:n, n:] = A, B
        return (Aa @ y.reshape(n + m, n + m)).ravel()

    sol = solve_ivp(rhs, (a, a + length), np.eye(n + m).ravel(), method="DOP853", rtol=1e-13,
                    atol=1e-15)
    U = sol.y[:, -1].reshape(n + m, n + m)[:n]
    A, B = matrices(tm)
    E, J0, J1 = first_order_blocks(A, B, A1 + tm * A2, B1, length)
    U1 = E + J1 + (a - tm) * J0
    D2 = prop.second_order_term(tm, length, offset_s=offset)
    left = U - U1
    assert np.linalg.norm(D2) > 1e-5  # not drowned by the reference's rounding
    # measured: 0.004 (centred) and 0.015 (end piece) of |D2|, the third-order rest
    assert np.linalg.norm(left - D2) <= 0.03 * np.linalg.norm(D2), (
        np.linalg.norm(left - D2), np.linalg.norm(D2))


def test_the_error_is_second_order_in_the_drive_rate(ets6):
    """The first-order Dyson correction is exact: what is left scales with rate^2 (a wrong
    correction would leave a first-order error, ratio 2 per doubling)."""
    n_cyc = 40
    errs = []
    for mult in (25.0, 50.0, 100.0):
        rate = mult * TURN
        sched = [InputProfile.constant(PERIOD, np.zeros((1, 9)))] * n_cyc
        res = simulate(_varying(ets6, rate), Exact(), _x0(), duration_ticks=n_cyc * PERIOD,
                       period_ticks=PERIOD, schedule=sched)
        ref = _reference(ets6, rate, _x0(), sched, rtol=1e-12)
        errs.append(np.max(np.abs(res.x[-1, 0] - ref[-1])))
    ratios = [errs[1] / errs[0], errs[2] / errs[1]]
    assert all(3.5 < r < 4.5 for r in ratios), (errs, ratios)


def test_real_rate_two_minutes_against_solve_ivp(ets6, rng):
    """One turn a day, 60 s with pulses: the difference is at the reference's own level."""
    n_cyc = 240
    sched = _schedule(n_cyc, rng)
    res = simulate(_varying(ets6, TURN), Exact(), _x0(), duration_ticks=n_cyc * PERIOD,
                   period_ticks=PERIOD, schedule=sched)
    ref = _reference(ets6, TURN, _x0(), sched)
    err = np.max(np.abs(res.x[:, 0] - ref))
    assert err <= 1e-10 * np.max(np.abs(ref))


# ------------------------------------------------------------------------------ interpolation
def test_interpolation_converges_with_the_node_spacing(ets6):
    """The interpolated period map at a time between nodes against the map computed directly
    at that time: error falls like spacing^(degree+1) until rounding, and stays below the
    next-term estimate (times 10)."""
    rate = TURN
    t_m = 12_345.678
    direct = None
    errs = []
    for spacing in (16.0, 8.0, 4.0):
        vp = _varying(ets6, rate, spacing_deg=spacing, degree=5)
        prop = Exact().prepare(vp, TickClock())
        F, G = prop.transition(round((t_m - 0.125) * 1e6), PERIOD)
        if direct is None:
            nd_t = t_m
            A, B = vp.matrices(nd_t)
            d = vp.step_s
            Ap, Bp = vp.matrices(nd_t + d)
            Am, Bm = vp.matrices(nd_t - d)
            P, J0, J1 = first_order_blocks(A, B, (Ap - Am) / (2 * d), (Bp - Bm) / (2 * d), 0.25)
            direct = P + J1 - 0.125 * J0
        err = np.max(np.abs(np.hstack([F, G]) - direct))
        est = prop.interpolation_error_estimate(t_m, PERIOD)
        assert err <= 10 * est + 1e-13
        errs.append(err)
    assert errs[0] / errs[1] > 20 and errs[1] / errs[2] > 20  # 2^6 = 64 ideally


# ------------------------------------------------------------------------------ batch, state
def test_batch_rows_equal_the_runs_alone_bit_for_bit(ets6, rng):
    vp = _varying(ets6, 200 * TURN)
    n_cyc = 12
    for n_runs in (3, 17):
        x0 = np.stack([_x0() * (1 + 0.1 * r) for r in range(n_runs)])
        sched_b = []
        for _ in range(n_cyc):
            u0 = rng.normal(size=(n_runs, 9)) * 0.01 * (rng.random((n_runs, 1)) < 0.5)
            P = 3
            cols = np.array([0, 4, 7])
            amp = np.where(rng.random((n_runs, P)) < 0.4, 0.95, 0.0)
            start = np.zeros((n_runs, P))
            stop = 2000.0 * rng.integers(15, 126, size=(n_runs, P))
            stop[:, 2] = 200_000.0 + rng.random(n_runs) * 1000.0  # off-grid
            sched_b.append(InputProfile(PERIOD, u0, cols, amp, start, stop))
        rb = simulate(vp, Exact(), x0, duration_ticks=n_cyc * PERIOD, period_ticks=PERIOD,
                      schedule=sched_b)
        prop = rb.state.propagator  # its node tables serve every run (they hold no state)
        for r in range(n_runs):
            s1 = [InputProfile(PERIOD, q.u0[r: r + 1], q.cols, q.amp[r: r + 1],
                               q.start[r: r + 1], q.stop[r: r + 1]) for q in sched_b]
            r1 = simulate(vp, Exact(), None, duration_ticks=n_cyc * PERIOD,
                          period_ticks=PERIOD, schedule=s1,
                          state=SimState(0, x0[r: r + 1].copy(), prop))
            assert np.array_equal(r1.x[:, 0], rb.x[:, r]), (n_runs, r)


def test_whole_period_pulses_of_one_run_equal_the_batch_rows(ets6, rng):
    """One run's pulses over the whole period (``propagate_pulses_one``: their columns from a
    chunk of periods) against the same pulses in a batch of two (``propagate``: each column
    at its period's interpolation point), bit for bit: periods across node intervals and a
    chunk boundary (period 512), of two phases, read out of order on a fresh propagator, with
    partial pulses beside them; a period off the grid (its columns by the Taylor series)
    too."""
    vp = _varying(ets6, 200 * TURN)
    one = Exact().prepare(vp, TickClock())
    batch = Exact().prepare(vp, TickClock())
    periods = [600, *range(480, 560), 700, 481, 1_200]
    for w in (PERIOD, PERIOD + 1_000):
        for j, p in enumerate(periods):
            t0 = p * w + (j % 3 == 1) * 7_000  # two phases, interleaved
            x = rng.normal(size=(2, vp.n_states)) * 1e-3
            amp = rng.normal(size=5).tolist()
            pulses = [(amp[0], 7, 0.0, float(w)), (amp[1], 0, 0.0, 0.4 * w),
                      (amp[2], 6, 0.0, float(w)), (amp[3], 8, 0.0, float(w)),
                      (amp[4], 2, 0.3 * w, float(w))]  # on to the end, not from the start
            got = one.propagate_pulses_one(x[:1], t0, w, pulses)
            cols = np.array([c for _, c, _, _ in pulses])
            prof = InputProfile(w, np.zeros((2, 9)), cols, np.array([amp, amp[::-1]]),
                                np.array([[s for _, _, s, _ in pulses]] * 2),
                                np.array([[e for *_, e in pulses]] * 2))
            want = batch.propagate(x, prof, t0)
            assert got.tobytes() == want[:1].tobytes(), (w, p)


def test_continuing_from_a_state_equals_one_run(ets6, rng):
    vp = _varying(ets6, 100 * TURN)
    sched = _schedule(80, rng)
    one = simulate(vp, Exact(), _x0(), duration_ticks=80 * PERIOD, period_ticks=PERIOD,
                   schedule=sched)
    first = simulate(vp, Exact(), _x0(), duration_ticks=30 * PERIOD, period_ticks=PERIOD,
                     schedule=sched[:30])
    fresh = Exact().prepare(vp, TickClock())  # a new propagator (empty caches) continues too
    second = simulate(vp, Exact(), None, duration_ticks=50 * PERIOD, period_ticks=PERIOD,
                      schedule=sched[30:],
                      state=SimState(first.state.t_ticks, first.state.x, fresh))
    assert np.array_equal(second.x[-1], one.x[-1])


def test_outputs_are_interpolated_like_the_maps(ets6):
    desc, thr = ets6["desc"], ets6["thr"]
    rate = TURN

    def sp_at(t):
        return build_plant(assemble(desc, math.pi + rate * t), thr)

    vp = VaryingLinearPlant(lambda t: (sp_at(t).plant.A, sp_at(t).plant.B), 40, 9,
                            node_spacing([rate]), outputs=lambda t: {
                                "pacc_from_x": sp_at(t).pacc_from_x, "bias": np.ones(3) * t})
    prop = Exact().prepare(vp, TickClock())
    x = np.stack([_x0(), 2 * _x0()])
    t = 5_432.1
    want = x @ sp_at(t).pacc_from_x
    got = prop.apply_output("pacc_from_x", x, t)
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(np.abs(want))
    assert np.allclose(prop.output("bias", t), t, rtol=1e-13)  # a polynomial is reproduced
    assert np.array_equal(got[1:], prop.apply_output("pacc_from_x", x[1:], t))
    with pytest.raises(ParameterError, match="output"):
        prop.output("nope", t)


def test_an_output_track_is_output_at_each_time_bit_for_bit(ets6):
    """OutputTrack (a chunk of instants at a time) against prop.output at every instant, on a
    fresh propagator: bit-identical over 1 500 s of 0.25 s cycles (8 sub-blocks, 12 chunks),
    whatever index the track is first read at and in any order; a polynomial output (t) is
    reproduced."""
    desc, thr = ets6["desc"], ets6["thr"]
    rate = TURN

    def sp_at(t):
        return build_plant(assemble(desc, math.pi + rate * t), thr)

    def plant():
        return VaryingLinearPlant(lambda t: (sp_at(t).plant.A, sp_at(t).plant.B), 40, 9,
                                  node_spacing([rate]), outputs=lambda t: {
                                      "pacc_from_x": sp_at(t).pacc_from_x, "bias": np.ones(3) * t})

    times = (np.arange(6001) * PERIOD).astype(float) * 1e-6 + 1_300.0  # across a node interval
    ref = Exact().prepare(plant(), TickClock())
    prop = Exact().prepare(plant(), TickClock())
    for name in ("pacc_from_x", "bias"):
        want = [ref.output(name, float(t)) for t in times]
        tr = prop.track(name, times)
        order = [3_000, *range(6001), 10, 5_999, 1]  # mid-chunk first, then in and out of order
        for j in order:
            got = tr.at(j)
            assert got.tobytes() == want[j].tobytes(), (name, j)
            assert not got.flags.writeable
    bias = prop.track("bias", times)
    assert bias.at_time(7, float(times[7])).tobytes() == bias.at(7).tobytes()
    assert bias.at_time(7, float(times[8])) is None and bias.at_time(6001, 0.0) is None
    assert np.allclose([bias.at(j)[0] for j in range(0, 6001, 500)], times[::500], rtol=1e-13)
    with pytest.raises(ParameterError, match="times_s"):
        prop.track("bias", times[::-1])
    with pytest.raises(ParameterError, match="output"):
        prop.track("nope", times).at(0)


# ------------------------------------------------------------------------------ bad input
def test_bad_plants_are_refused_naming_the_field():
    A, B = np.zeros((2, 2)), np.zeros((2, 1))

    def good(t):
        return A, B

    with pytest.raises(ParameterError, match="plant.degree"):
        VaryingLinearPlant(good, 2, 1, 10.0, degree=4)
    with pytest.raises(ParameterError, match="plant.node_spacing_s"):
        VaryingLinearPlant(good, 2, 1, 0.0)
    with pytest.raises(ParameterError, match="plant.matrices"):
        VaryingLinearPlant(good, 3, 1, 10.0)
    with pytest.raises(ParameterError, match="plant.derivative_step_s"):
        VaryingLinearPlant(good, 2, 1, 10.0, derivative_step_s=5.0)
    with pytest.raises(ParameterError, match="drive rates"):
        node_spacing([0.0])

    def bad_later(t):
        return (A if t < 10 else A * np.nan), B

    vp = VaryingLinearPlant(bad_later, 2, 1, 10.0, degree=1)
    with pytest.raises(ParameterError, match="non-finite"):
        simulate(vp, Exact(), np.zeros(2), duration_ticks=100 * PERIOD, period_ticks=PERIOD,
                 schedule=[InputProfile.constant(PERIOD, np.zeros((1, 1)))] * 100)


def test_linear_plant_path_unchanged_by_the_dispatch(ets6):
    sp = build_plant(assemble(ets6["desc"], 2.0), ets6["thr"]).plant
    assert isinstance(sp, LinearPlant)
    assert type(Exact().prepare(sp, TickClock())).__name__ == "ExactPropagator"


# ------------------------------------------------------------------------------ a day
def _one_mode_ets6():
    """ETS-VI with each paddle cut to its first cantilever mode (out-of-plane 1, 0.094 Hz): the
    same turning geometry, slow enough for an adaptive reference over a whole day."""
    import tomllib
    from importlib import resources

    from flexctl.spacecraft import parse_description

    text = resources.files("flexctl.spacecraft").joinpath("presets/ets6.toml").read_text()
    data = tomllib.loads(text)
    modes = data["paddle"]["modes"]
    for key in ("names", "frequency_hz", "damping"):
        modes[key] = modes[key][:1]
    for key in ("translational_coupling", "rotational_coupling"):
        modes[key] = [row[:1] for row in modes[key]]
    for pt in modes["sensor_points"]:
        pt["mode_shape"] = [row[:1] for row in pt["mode_shape"]]
    pf = data["paddle_frame_model"]
    pf["printed_coupling_south"] = [row[:1] for row in pf["printed_coupling_south"]]
    return parse_description(data)


@pytest.mark.slow
def test_a_day_at_the_real_rate_against_solve_ivp():
    """86 400 s, one turn a day, a constant body torque of 1e-5 N m (the size of the solar
    pressure's) and an initial motion: the propagator against DOP853 (rtol 1e-10) on
    M(gamma(t)) z'' + D z' + K z = B u, at 145 instants over the day."""
    desc = _one_mode_ets6()
    thr = make_setup(desc).thrusters
    q = 6 + desc.n_modes
    n = 2 * q
    g0 = math.pi
    model = assemble(desc, g0)
    mf = mass_matrix_function(desc)
    coef = mf.coefficients[0].reshape(5, -1)
    DK = np.hstack([model.K, model.D])
    torque = np.array([1e-5, -2e-5, 1e-5])
    f = model.B_ft[:, 3:] @ torque

    def matrices(t):
        p = build_plant(assemble(desc, g0 + TURN * t), thr).plant
        return p.A, p.B

    vp = VaryingLinearPlant(matrices, n, 9, node_spacing([TURN]))
    x0 = np.zeros(n)
    x0[4] = 1e-3
    x0[q + 3] = 1e-5
    x0[q + 6] = 1e-3
    n_cyc = 345_600
    u0 = np.zeros((1, 9))
    u0[0, 6:] = torque
    prof = InputProfile.constant(PERIOD, u0)
    every = 2400  # cycles between samples (600 s)
    got = [x0.copy()]
    state = None
    for _ in range(n_cyc // every):
        res = simulate(vp, Exact(), None if state else x0, duration_ticks=every * PERIOD,
                       period_ticks=PERIOD, schedule=[prof] * every, state=state,
                       record=False)
        state = res.state
        got.append(state.x[0].copy())

    def rhs(t, y):
        g = g0 + TURN * t
        M = (np.array([1.0, math.cos(g), math.sin(g), math.cos(2 * g), math.sin(2 * g)])
             @ coef).reshape(q, q)
        return np.concatenate([y[q:], np.linalg.solve(M, f - DK @ y)])

    ts = np.arange(len(got)) * every * 0.25
    sol = solve_ivp(rhs, (0.0, ts[-1]), x0, method="DOP853", rtol=1e-10, atol=1e-14,
                    t_eval=ts)
    assert sol.success
    err = np.max(np.abs(np.array(got) - sol.y.T))
    scale = np.max(np.abs(sol.y))
    # the reference's own error: rtol 1e-10 over ~1e6 steps
    assert err <= 1e-7 * scale, (err, scale)
