# The closed loop of ANY law on the fast engine.  Not imported: _codegen
# pastes this text after a header that defines _jit (numba.njit with the
# engine's options), _make_model and _make_plant (the arms' makers,
# _arm.kind_maker) and imports _kernels.  The law is every entry point's
# first argument F, its compiled _law_eval (type _codegen.law_type):
#
#   F(t, qd, dqd, ddqd, q, dq, xc, P, model, tau, rt, with_rate) -> lengths
#
# so this loop compiles once per installation.  The integrator is a port of
# scipy.integrate.RK45 (same tableau, initial step, error norm, step control
# and dense output) with the block engine's terminal state-bound event, a
# zero-order-hold loop for sampled laws, work bounds and a resumable state
# (Python watches the clock between chunks).
#
# The law's argument buffers are separate 1-D arrays passed down as plain
# arguments, and scratch rows as (array, row index): a row view made in the
# loop costs a reference count increment and decrement on every use, which
# on a 2-joint arm was more than the law's own arithmetic.

from manipctl.sim.fast._codegen import _make_jitable
# the effects' and the sensors' formulas, written once in manipctl.sim.effects
# and manipctl.sim.sensors (the block engine calls them on arrays)
from manipctl.sim.effects import friction_torque as _eff_friction
from manipctl.sim.effects import lag_rate as _eff_lag_rate
from manipctl.sim.effects import protected_rate as _eff_protect
from manipctl.sim.effects import saturate as _eff_saturate
from manipctl.sim.sensors import estimate_velocity as _sen_estimate
from manipctl.sim.sensors import quantize as _sen_quantize

_make_jitable([_eff_saturate, _eff_lag_rate, _eff_friction, _eff_protect,
               _sen_quantize, _sen_estimate])


# The entries of the integer row L, in the order Layout (__init__.py) builds
# it: sizes, flags, and the offsets in the packed row P of its blocks (which
# Layout packs).  The state vector is the arm's 2 n, the law's nx, then the
# actuator's ACTUATOR_STATES (0, or n with a rate limit or a lag).
(JOINTS, STATES, MODEL_SIZE, REF_KIND, ACCEL_DIST, MODEL, PLANT, DIST, HOLD,
 HOLD_D, REF, PLANT_SIZE, LIMIT, LIMITED, ACTUATOR_STATES, FRICTION_ON,
 WINDUP_MODE, SLOT_VECTORS, DELAYED, RATE, LAG, FRICTION, WINDUP, REGISTER,
 SENSED, ESTIMATED, SENSOR, SLOTS) = range(28)


@_jit()
def _protect(P, L, tau, out, row):
    """Anti-windup: the integral states' rates in out[row], from the raw tau.

    P's WINDUP block: kaw, then a sign per joint and integral vector; L from
    SLOTS on: the integral states' indices in xc (per vector, per joint).
    """
    n = L[JOINTS]
    a0 = L[WINDUP]
    conditional = L[WINDUP_MODE] == 2
    for i in range(n):
        excess = _eff_saturate(tau[i], P[L[LIMIT] + i]) - tau[i]
        for s in range(L[SLOT_VECTORS]):
            jj = 2 * n + L[SLOTS + s * n + i]
            out[row, jj] = _eff_protect(out[row, jj], tau[i], excess,
                                        P[a0 + 1 + s * n + i], P[a0],
                                        conditional)


@_jit()
def _actuate(P, L, y, tau, out, row):
    """The torque the arm receives at state y, into tau (the raw command).

    The limit, then (with actuator states) the torque state's rate into
    out[row] and its limited value as the torque.
    """
    n = L[JOINTS]
    if L[LIMITED] == 1:
        for i in range(n):
            tau[i] = _eff_saturate(tau[i], P[L[LIMIT] + i])
    if L[ACTUATOR_STATES] > 0:
        a0 = 2 * n + L[STATES]
        for i in range(n):
            out[row, a0 + i] = _eff_lag_rate(tau[i], y[a0 + i], P[L[LAG]],
                                             P[L[RATE] + i])
            tau[i] = _eff_saturate(y[a0 + i], P[L[LIMIT] + i])


@_jit()
def _disturbance(P, L, plant, q, out, o):
    """The disturbance torque at q into out[o:o + n] (acceleration: D(q) d).

    The sampled loop's held disturbance; _rhs has the same lines inline.
    """
    n = L[JOINTS]
    d0 = L[DIST]
    if L[ACCEL_DIST] == 1:  # the true arm's D
        D = plant.mass(q)
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += D[i, j] * P[d0 + j]
            out[o + i] = s
    else:
        for i in range(n):
            out[o + i] = P[d0 + i]


@_jit()
def _sense(P, L, y, N, row, T, ys):
    """What the law reads at a sample (manipctl.sim.sensors), into ys.

    The quantised reading plus row `row` of the noise `N` (no rows: no
    noise), the measured or the estimated velocity, the controller's states
    as they are; the estimate's state is kept in P (resumable).  P's SENSOR
    block: the encoder step per joint, the filter's pole, the last reading
    per joint, the last estimate per joint, then 1 once a reading was made.
    """
    n = L[JOINTS]
    s0 = L[SENSOR]
    first = P[s0 + 3 * n + 1] == 0.0
    for i in range(n):
        qm = _sen_quantize(y[i], P[s0 + i])
        if row < N.shape[0]:
            qm = qm + N[row, i]
        ys[i] = qm
        if L[ESTIMATED] == 1:
            previous = qm if first else P[s0 + n + 1 + i]
            e = _sen_estimate(qm, previous, P[s0 + 2 * n + 1 + i], T,
                              P[s0 + n])
            P[s0 + 2 * n + 1 + i] = e
            P[s0 + n + 1 + i] = qm
            ys[n + i] = e
        else:
            ys[n + i] = y[n + i]
    for i in range(2 * n, y.size):
        ys[i] = y[i]
    P[s0 + 3 * n + 1] = 1.0


@_jit()
def _setup(P, L):
    """The controller's model and the true arm of one run."""
    n = L[JOINTS]
    return (_make_model(P, L[MODEL], L[MODEL_SIZE], n),
            _make_plant(P, L[PLANT], L[PLANT_SIZE], n))


@_jit()
def _lend(W):
    """The buffers `W` as arrays that count no references (see unowned)."""
    return (unowned(W[0]), unowned(W[1]), unowned(W[2]), unowned(W[3]),
            unowned(W[4]), unowned(W[5]), unowned(W[6]), unowned(W[7]),
            unowned(W[8]), unowned(W[9]))


@_jit()
def _buffers(nj, nx):
    """The law's argument buffers ``(qd, dqd, ddqd, q, dq, tau, f, accel, xc, rt)``.

    ``f`` is the total torque on the true arm, ``accel`` its acceleration,
    ``rt`` the rate of the law's states.
    """
    return (np.zeros(nj), np.zeros(nj), np.zeros(nj), np.zeros(nj),
            np.zeros(nj), np.zeros(nj), np.zeros(nj), np.zeros(nj),
            np.zeros(nx), np.zeros(nx))


@_jit()
def _law(P, L, model, F, t, y, qd, dqd, ddqd, q, dq, tau, xc, rt,
         with_rate, out, row):
    """The law at (t, y): torque into tau; with_rate, d xc/dt into out[row].

    Returns the law's lengths (see ``_law_eval``).
    """
    n = L[JOINTS]
    nx = L[STATES]
    reference(L[REF_KIND], P, L[REF], n, t, qd, dqd, ddqd)
    for i in range(n):
        q[i] = y[i]
        dq[i] = y[n + i]
    for i in range(nx):
        xc[i] = y[2 * n + i]
    rate = with_rate and nx > 0
    lengths = F(t, qd, dqd, ddqd, q, dq, xc, P, model, tau, rt, rate)
    if rate:
        for i in range(nx):
            out[row, 2 * n + i] = rt[i]
    return lengths


@_jit()
def _probe(F, P, L, t, y, tau, dx):
    """Evaluate the law once (compile check): torque into tau, rate into dx.

    Returns the number of torque entries and of rate entries (-1: no rate).
    """
    model, plant = _setup(P, L)
    qd, dqd, ddqd, q, dq, _, _, _, xc, _ = _buffers(L[JOINTS], L[STATES])
    # the rate straight into dx (the law's rt), a row of scratch for _law
    lengths = _law(P, L, model, F, t, y, qd, dqd, ddqd, q, dq, tau, xc, dx,
                   True, np.zeros((1, y.size)), 0)
    return lengths // LENGTHS, lengths % LENGTHS - 1


@_jit()
def _rhs(P, L, model, plant, F, held, t, y, qd, dqd, ddqd, q, dq, tau, f,
         accel, xc, rt, out, row):
    """Closed-loop right-hand side (arm, controller, actuator) into out[row].

    `held` (the sampled loop): the held torque and disturbance, the
    controller's states constant.
    """
    n = L[JOINTS]
    if held:
        for i in range(n):
            q[i] = y[i]
            dq[i] = y[n + i]
        if L[ACTUATOR_STATES] > 0:
            # the held (limited) command drives the actuator's torque state
            for i in range(n):
                tau[i] = P[L[HOLD] + i]
            _actuate(P, L, y, tau, out, row)
            for i in range(n):
                f[i] = tau[i] + P[L[HOLD_D] + i]
        else:
            for i in range(n):
                f[i] = P[L[HOLD] + i] + P[L[HOLD_D] + i]
        for i in range(L[STATES]):
            out[row, 2 * n + i] = 0.0
    else:
        # the bodies of _law with_rate and of _disturbance, not calls: a
        # call level (a dozen array arguments) fewer per evaluation is
        # 15-20 % of a run of a law in scalar form (laws (b), (c): 0.79 ->
        # 0.68, 3.7 -> 3.1 ms); sharing the held branch's code cost 5-8 %
        # (pid-gravity, 5.5 -> 5.9 ms)
        nx = L[STATES]
        reference(L[REF_KIND], P, L[REF], n, t, qd, dqd, ddqd)
        for i in range(n):
            q[i] = y[i]
            dq[i] = y[n + i]
        for i in range(nx):
            xc[i] = y[2 * n + i]
        F(t, qd, dqd, ddqd, q, dq, xc, P, model, tau, rt, nx > 0)
        if nx > 0:
            for i in range(nx):
                out[row, 2 * n + i] = rt[i]
            if L[WINDUP_MODE] > 0:
                _protect(P, L, tau, out, row)
        if L[LIMITED] == 1 or L[ACTUATOR_STATES] > 0:
            _actuate(P, L, y, tau, out, row)
        d0 = L[DIST]
        if L[ACCEL_DIST] == 1:
            D = plant.mass(q)
            for i in range(n):
                s = 0.0
                for j in range(n):
                    s += D[i, j] * P[d0 + j]
                f[i] = tau[i] + s
        else:
            for i in range(n):
                f[i] = tau[i] + P[d0 + i]
    if L[FRICTION_ON] == 1:  # the true arm's; B, Fc, Fs per joint, w, vs
        c0 = L[FRICTION]
        for i in range(n):
            f[i] += _eff_friction(dq[i], P[c0 + i], P[c0 + n + i],
                                  P[c0 + 2 * n + i], P[c0 + 3 * n],
                                  P[c0 + 3 * n + 1])
    plant.acceleration_into(q, dq, f, accel)
    for i in range(n):
        out[row, i] = y[n + i]
        out[row, n + i] = accel[i]


@_jit()
def _initial_step(P, L, model, plant, F, held, t0, y0, f0, t_bound, rtol,
                  atol, n, tmp, work, row, W):
    """``scipy.integrate._ivp.common.select_initial_step`` (order 4).

    ``work[row]`` is scratch (the derivative at the trial step).
    """
    qd, dqd, ddqd, q, dq, tau, fj, accel, xc, rt = W
    f1 = work[row]
    interval = abs(t_bound - t0)
    if interval == 0.0:
        return 0.0
    for i in range(n):
        tmp[i] = y0[i] / (atol + abs(y0[i]) * rtol)
    d0 = rms(tmp, n)
    for i in range(n):
        tmp[i] = f0[i] / (atol + abs(y0[i]) * rtol)
    d1 = rms(tmp, n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, interval)
    for i in range(n):
        tmp[i] = y0[i] + h0 * f0[i]
    _rhs(P, L, model, plant, F, held, t0 + h0, tmp, qd, dqd, ddqd, q, dq,
         tau, fj, accel, xc, rt, work, row)
    for i in range(n):
        tmp[i] = (f1[i] - f0[i]) / (atol + abs(y0[i]) * rtol)
    d2 = rms(tmp, n) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1 / 5)
    return min(100 * h0, h1, interval)


@_jit()
def _pause(st, t, h_abs, g, j, nfev, status):
    """Keep the integrator's resumable state in `st`; return `status`."""
    st[0] = t
    st[1] = h_abs
    st[2] = g
    st[4] = j
    st[6] = nfev
    return status


@_jit()
def _integrate(P, L, model, plant, F, held, t0, t1, y, n, t_out, j0, j1, X,
               rtol, atol, bound, max_evals, max_steps, st, work, Q, W,
               end_dense):
    """RK45 from (t0, y) to t1 (or the state bound), like ``solve_ivp``.

    Fills ``X[:, j]`` for the output times ``t_out[j0:j1]`` (all in
    ``[t0, t1]``) by dense output.  Resumable: ``st`` carries
    ``[t, h_abs, g, t_event, j, -, nfev, initialised]`` between calls, so
    the caller can watch the clock every `max_steps` steps.  On return `y`
    is the state at ``st[0]`` (at the event for a diverged run); with
    `end_dense` the final state is the last step's interpolant at `t1`, as
    ``solve_ivp`` returns it when `t1` is an output time.  ``work`` holds
    11 rows of scratch (stages, f, ...), ``Q`` (n, 4) the interpolant, ``W``
    the law's argument buffers (:func:`_buffers`).  Only the arm's 2 n
    states are bounded.  Returns RUNNING (call again), DONE, DIVERGED,
    FAIL_STEP or FAIL_EVALS.
    """
    na = min(n, 2 * L[JOINTS])
    # the loop's arrays count no references (see unowned): the caller owns
    # them for the whole call
    P, L, y, t_out, X, st, work, Q, W = (
        unowned(P), unowned(L), unowned(y), unowned(t_out), unowned(X),
        unowned(st), unowned(work), unowned(Q), _lend(W))
    qd, dqd, ddqd, q, dq, tau, fj, accel, xc, rt = W
    K = work[0:7]
    f = work[7]
    y_new = work[8]
    tmp = work[9]
    y_old = work[10]
    if st[7] == 0.0:  # initialise: f0, initial step, event value
        _rhs(P, L, model, plant, F, held, t0, y, qd, dqd, ddqd, q, dq, tau,
             fj, accel, xc, rt, work, 7)
        h_abs = _initial_step(P, L, model, plant, F, held, t0, y, f, t1,
                              rtol, atol, n, tmp, work, 8, W)
        _pause(st, t0, h_abs, bound_gap(bound, y, na), j0, int(st[6]) + 2, 0)
        st[7] = 1.0
    t = st[0]
    h_abs = st[1]
    g = st[2]
    j = int(st[4])
    nfev = int(st[6])
    steps = 0
    while t < t1:
        if steps >= max_steps:
            return _pause(st, t, h_abs, g, j, nfev, 0)
        steps += 1
        min_step = 10 * abs(np.nextafter(t, np.inf) - t)
        if h_abs < min_step:
            h_abs = min_step
        accepted = False
        rejected = False
        h = 0.0
        t_new = t
        while not accepted:
            if h_abs < min_step:
                return _pause(st, t, h_abs, g, j, nfev, -1)
            if nfev > max_evals:
                return _pause(st, t, h_abs, g, j, nfev, -2)
            h = h_abs
            t_new = t + h
            if t_new - t1 > 0:
                t_new = t1
            h = t_new - t
            h_abs = abs(h)
            for i in range(n):
                K[0, i] = f[i]
            # stages 1-5, then the 5th-order solution and its derivative
            # (one call site of the inlined right-hand side)
            for s in range(1, 7):
                if s < 6:
                    for i in range(n):
                        acc = 0.0
                        for r in range(s):
                            acc += K[r, i] * A[s, r]
                        tmp[i] = y[i] + acc * h
                    ts = t + C[s] * h
                    arg = tmp
                else:
                    for i in range(n):
                        acc = 0.0
                        for r in range(6):
                            acc += K[r, i] * B[r]
                        y_new[i] = y[i] + h * acc
                    ts = t + h
                    arg = y_new
                # into work[s] = K[s] (a row index, not a view)
                _rhs(P, L, model, plant, F, held, ts, arg, qd, dqd, ddqd, q,
                     dq, tau, fj, accel, xc, rt, work, s)
            nfev += 6
            for i in range(n):
                acc = 0.0
                for r in range(7):
                    acc += K[r, i] * E[r]
                scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
                tmp[i] = acc * h / scale
            err = rms(tmp, n)
            if err < 1:
                if err == 0:
                    factor = MAX_FACTOR
                else:
                    factor = min(MAX_FACTOR, SAFETY * err ** -0.2)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                accepted = True
            else:
                if err == err:
                    h_abs *= max(MIN_FACTOR, SAFETY * err ** -0.2)
                else:
                    h_abs *= MIN_FACTOR
                rejected = True
        # accepted step [t, t_new]: dense output coefficients Q = K^T P
        for i in range(n):
            y_old[i] = y[i]
            for m in range(4):
                acc = 0.0
                for r in range(7):
                    acc += K[r, i] * PD[r, m]
                Q[i, m] = acc
        t_old = t
        t_end = t_new
        g_new = bound_gap(bound, y_new, na)
        event = (g <= 0 and g_new >= 0) or (g >= 0 and g_new <= 0)
        if event:
            # bisect the event on the interpolant (brentq-like tolerance)
            a = t_old
            b = t_new
            ga = g
            for _ in range(200):
                if b - a <= 4 * EPS * max(abs(a), abs(b)) + 4 * EPS:
                    break
                mid = 0.5 * (a + b)
                dense(mid, t_old, h, y_old, Q, n, tmp)
                gm = bound_gap(bound, tmp, na)
                if (ga <= 0 and gm >= 0) or (ga >= 0 and gm <= 0):
                    b = mid
                else:
                    a = mid
                    ga = gm
            t_end = b
        while j < j1 and t_out[j] <= t_end:
            dense(t_out[j], t_old, h, y_old, Q, n, tmp)
            for i in range(n):
                X[i, j] = tmp[i]
            j += 1
        if event:
            dense(t_end, t_old, h, y_old, Q, n, y)
            st[3] = t_end
            return _pause(st, t_end, h_abs, g, j, nfev, 2)
        if end_dense and t_new == t1:
            dense(t1, t_old, h, y_old, Q, n, y)
        else:
            for i in range(n):
                y[i] = y_new[i]
        for i in range(n):
            f[i] = K[6, i]
        t = t_new
        g = g_new
    return _pause(st, t, h_abs, g, j, nfev, 1)


@_jit()
def _continuous(F, P, L, y, t_final, t_out, X, U, R, rtol, atol, bound,
                max_evals, max_steps, st, work, Q):
    """Continuous closed loop on [0, t_final]; then the torque at outputs.

    ``X``, ``U`` and ``R`` (the reference and its velocity, ``2 n`` rows:
    what the law saw) have ``t_out.size + 1`` columns: a diverged run ends
    with the state at the event time ``st[3]``.  On completion ``st[4]`` is
    the number of filled columns.
    """
    model, plant = _setup(P, L)
    n = y.size
    W = _buffers(L[JOINTS], L[STATES])
    status = _integrate(P, L, model, plant, F, False, 0.0, t_final, y, n,
                        t_out, 0, t_out.size, X, rtol, atol, bound,
                        max_evals, max_steps, st, work, Q, W, False)
    if status == 1 or status == 2:
        if status == 2:
            ncol = int(st[4])
            for i in range(n):
                X[i, ncol] = y[i]
            st[4] = ncol + 1
        _output_columns(P, L, model, F, status, st, t_out, X, U, R, work, W)
    return status


@_jit()
def _output_columns(P, L, model, F, status, st, t_out, X, U, R, work, W):
    """The torque and the reference at the ``st[4]`` filled output columns."""
    # lent here, not in the caller: the caller's W stays alive for the call
    # (numba frees a variable after its last use)
    qd, dqd, ddqd, q, dq, tau, f, accel, xc, rt = _lend(W)
    P, X, U, R, work = (unowned(P), unowned(X), unowned(U), unowned(R),
                        unowned(work))
    nj = L[JOINTS]
    ncol = int(st[4])
    col = work[9]
    for j in range(ncol):
        tj = t_out[j] if j < t_out.size and (status == 1 or j < ncol - 1) \
            else st[3]
        for i in range(X.shape[0]):
            col[i] = X[i, j]
        _law(P, L, model, F, tj, col, qd, dqd, ddqd, q, dq, tau, xc, rt,
             False, work, 0)
        if L[LIMITED] == 1 or L[ACTUATOR_STATES] > 0:
            _actuate(P, L, col, tau, work, 1)
        for i in range(nj):
            U[i, j] = tau[i]
            R[i, j] = qd[i]
            R[nj + i, j] = dqd[i]


@_jit()
def _held_column(P, L, t, j, X, U, R, work, qd, dqd, ddqd, tau):
    """Output column `j` (time `t`) of a sampled run: the torque the arm
    receives (the held one through the actuator, at the state ``X[:, j]``)
    and the reference.  ``work`` rows 1 and 9 are scratch.
    """
    nj = L[JOINTS]
    col = work[9]
    for i in range(X.shape[0]):
        col[i] = X[i, j]
    reference(L[REF_KIND], P, L[REF], nj, t, qd, dqd, ddqd)
    for i in range(nj):
        tau[i] = P[L[HOLD] + i]
    if L[LIMITED] == 1 or L[ACTUATOR_STATES] > 0:
        _actuate(P, L, col, tau, work, 1)
    for i in range(nj):
        U[i, j] = tau[i]
        R[i, j] = qd[i]
        R[nj + i, j] = dqd[i]


@_jit()
def _command(P, L, model, F, t, y, T, qd, dqd, ddqd, q, dq, tau, xc, rt,
             work, xn, N, row, ys, step):
    """The digital controller at a sample: its held command into tau.

    The law's torque at (t, y), read through the sensors if any (noise row
    `row` of `N`, the reading in ys); with states, their next value into xn
    by forward Euler of the (anti-windup protected) rate; with the delay,
    the register's torque (the new one kept in it if `step`); then the
    limit.
    """
    nj = L[JOINTS]
    nx = L[STATES]
    src = y
    if L[SENSED] == 1:
        _sense(P, L, y, N, row, T, ys)
        src = ys
    _law(P, L, model, F, t, src, qd, dqd, ddqd, q, dq, tau, xc, rt, nx > 0,
         work, 0)
    if nx > 0:
        if L[WINDUP_MODE] > 0:
            _protect(P, L, tau, work, 0)
        for i in range(nx):
            xn[i] = y[2 * nj + i] + T * work[0, 2 * nj + i]
    if L[DELAYED] == 1:
        r0 = L[REGISTER]
        for i in range(nj):
            held = P[r0 + i]
            if step:
                P[r0 + i] = tau[i]
            tau[i] = held
    if L[LIMITED] == 1:
        for i in range(nj):
            tau[i] = _eff_saturate(tau[i], P[L[LIMIT] + i])


@_jit()
def _suspend(ist, k, j, nfev, status):
    """Keep the sampled loop's resumable state in `ist`; return `status`."""
    ist[0] = k
    ist[1] = j
    ist[2] = nfev
    return status


@_jit()
def _sampled(F, P, L, y, t_final, T, t_out, X, U, R, rtol, atol, bound,
             max_evals, max_steps, st, work, Q, ist, N):
    """The zero-order-hold loop of the block engine's ``run_sampled``.

    Any law as a digital controller (:func:`_command`): its states held
    between samples and stepped at them, an optional one-sample delay.
    ``ist`` carries ``[k (next sample), j (next output), nfev]`` between
    calls (``ist[3]`` is not used); ``st`` is scratch for
    :func:`_integrate` (``st[3]``: event time).  A diverged run ends with
    the state at the event time in column ``ist[1] - 1``.  ``N``: the
    sensors' noise, one row per reading (samples, then the output times
    after the last one; see ``manipctl.sim.sensors.noise_draws``).
    """
    model, plant = _setup(P, L)
    n = y.size
    nj = L[JOINTS]
    nx = L[STATES]
    W = _buffers(nj, nx)
    qd, dqd, ddqd, q, dq, tau, f, accel, xc, rt = W
    xn = np.zeros(nx)
    ys = np.zeros(n)
    n_samples = max(1, int(math.ceil(t_final / T - 1e-9)))
    nt = t_out.size
    k = ist[0]
    j = ist[1]
    nfev = ist[2]
    steps = 0
    while k < n_samples:
        if steps >= max_steps:
            return _suspend(ist, k, j, nfev, 0)
        tk = k * T
        t_next = min((k + 1) * T, t_final)
        _command(P, L, model, F, tk, y, T, qd, dqd, ddqd, q, dq, tau, xc,
                 rt, work, xn, N, k, ys, True)
        for i in range(nj):
            P[L[HOLD] + i] = tau[i]
            q[i] = y[i]  # the true q (the law may read sensors)
        _disturbance(P, L, plant, q, P, L[HOLD_D])
        # outputs in [tk, t_next): those at tk take the state before the
        # step, the interior ones the dense output (like solve_ivp t_eval)
        ja = j
        while j < nt and t_out[j] < t_next - 1e-12:
            j += 1
        jb = j
        ji = ja
        while ji < jb and t_out[ji] <= tk + 1e-12:
            for i in range(n):
                X[i, ji] = y[i]
            ji += 1
        st[:] = 0.0
        st[6] = nfev
        status = _integrate(P, L, model, plant, F, True, tk, t_next, y, n,
                            t_out, ji, jb, X, rtol, atol, bound, max_evals,
                            np.int64(1 << 60), st, work, Q, W, jb > ji)
        nfev = int(st[6])
        steps += 1
        if status < 0:
            return _suspend(ist, k, ja, nfev, status)
        if status == 2:
            jb = ji  # like the block engine: no interior output of this sample
        else:
            k += 1
            # the controller's states step here, so their bound is checked
            # here (the solver's event watches the arm), as the block engine
            # does: the state after the step, at t_next
            for i in range(nx):
                y[2 * nj + i] = xn[i]
                if not abs(xn[i]) < bound:
                    status = 2
                    st[3] = t_next
        for jx in range(ja, jb):
            _held_column(P, L, t_out[jx], jx, X, U, R, work, qd, dqd, ddqd,
                         tau)
        if status == 2:  # then the state at the event
            for i in range(n):
                X[i, jb] = y[i]
            _held_column(P, L, st[3], jb, X, U, R, work, qd, dqd, ddqd, tau)
            return _suspend(ist, k, jb + 1, nfev, 2)
    # the outputs after the last sample: the command as the block engine
    # reads it there (a reading each, the register not stepped)
    row = n_samples
    while j < nt:
        for i in range(n):
            X[i, j] = y[i]
        _command(P, L, model, F, t_out[j], y, T, qd, dqd, ddqd, q, dq, tau,
                 xc, rt, work, xn, N, row, ys, False)
        _actuate(P, L, y, tau, work, 1)
        for i in range(nj):
            U[i, j] = tau[i]
            R[i, j] = qd[i]
            R[nj + i, j] = dqd[i]
        row += 1
        j += 1
    return _suspend(ist, k, j, nfev, 1)


# the GIL released: the engine runs it in a worker thread and waits in short
# intervals, so Ctrl-C and max_wall_time act even on a law that never returns
@_jit(nogil=True)
def _run(F, held, P, L, y, t_final, T, t_out, X, U, R, rtol, atol, bound,
         max_evals, max_steps, st, work, Q, ist, N):
    """One run of the law F, resumable: the zero-order-hold loop if `held`.

    The one entry point of a single run (one compile serves both loops and
    every law).  See :func:`_continuous` and :func:`_sampled` for the
    arguments.
    """
    if held:
        return _sampled(F, P, L, y, t_final, T, t_out, X, U, R, rtol, atol,
                        bound, max_evals, max_steps, st, work, Q, ist, N)
    return _continuous(F, P, L, y, t_final, t_out, X, U, R, rtol, atol,
                       bound, max_evals, max_steps, st, work, Q)


@_jit()
def _sweep_one(F, r, held, Pm, L, X0, t_final, T, t_out, rtol, atol, bound,
               max_evals, Xall, Uall, status, nfev, ncol, tev):
    """Run `r` of a sweep (see :func:`_sweep_kernel`)."""
    n = X0.shape[1]
    nj = L[JOINTS]
    st = np.zeros(8)
    ist = np.zeros(4, np.int64)
    # np.int64, not the bare constant: numba types a constant as a literal
    # and would compile the whole loop again for it (a second signature);
    # no sensors in a sweep (refused in Python): no noise rows
    s = _run(F, held[r], Pm[r].copy(), L, X0[r].copy(), t_final, T, t_out,
             Xall[r], Uall[r], np.empty((2 * nj, t_out.size + 1)), rtol,
             atol, bound, max_evals, np.int64(1 << 60), st,
             np.zeros((11, n)), np.zeros((n, 4)), ist, np.zeros((0, nj)))
    status[r] = s
    nfev[r] = ist[2] if held[r] else int(st[6])
    ncol[r] = 0 if s <= 0 else (ist[1] if held[r] else int(st[4]))
    tev[r] = st[3] if s == 2 else np.nan


@_jit(parallel=True, nogil=True)
def _sweep_kernel(F, held, Pm, L, X0, t_final, T, t_out, rtol, atol, bound,
                  max_evals, Xall, Uall, status, nfev, ncol, tev):
    """Many runs at once: numba ``prange`` over the rows of `Pm`.

    Run ``r`` uses parameters ``Pm[r]`` (sampled loop if ``held[r]``) and
    initial state ``X0[r]``, and fills ``Xall[r]`` and ``Uall[r]``
    (``t_out.size + 1`` columns, the first ``ncol[r]`` valid, the last of
    them at the event time for a diverged run), ``status[r]``, ``nfev[r]``
    and ``tev[r]`` (event time).
    """
    for r in prange(Pm.shape[0]):
        _sweep_one(F, r, held, Pm, L, X0, t_final, T, t_out, rtol, atol,
                   bound, max_evals, Xall, Uall, status, nfev, ncol, tev)


@_jit(nogil=True)
def _sweep_serial(F, held, Pm, L, X0, t_final, T, t_out, rtol, atol, bound,
                  max_evals, Xall, Uall, status, nfev, ncol, tev):
    """As :func:`_sweep_kernel`, one thread, GIL released (for executors)."""
    for r in range(Pm.shape[0]):
        _sweep_one(F, r, held, Pm, L, X0, t_final, T, t_out, rtol, atol,
                   bound, max_evals, Xall, Uall, status, nfev, ncol, tev)
