"""Closed-loop simulation kernels of one vehicle model (rotor count and conventions).

This file is the template of every generated kernel module: :mod:`trirotor.simulation.fast.kernels`
writes its source, then the model's generated ``rhs(x, u, p, out)`` and
``position_terms(x, p, acc, beta0, alpha)`` (:mod:`trirotor.model.newton_euler`), into one file in
the
kernel cache and imports that. Everything here calls those two by name, as module globals, so
numba compiles the whole closed loop into straight machine code and ``cache=True`` keeps it on
disk for the next process. On its own this module only defines functions; calling one outside
a generated module fails on the missing names.

Semantics follow :func:`trirotor.simulation.simulate` (diffrax): fixed steps on the grid of
:func:`trirotor.simulation.steps.fixed_step_grid` (diffrax's ``ConstantStepSize``, or its
``StepTo`` when
the loop has jumps) or adaptive ones (its I-controller and first step, clipped at the jump
times as its ``ClipStepSizeController`` does), saving at requested times by the method's
interpolant, the events checked at the end of every accepted step and at t0, and the state at
the stop saved last.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from trirotor.simulation.fast.linalg import rcond3, solve3, solve3_entries
from trirotor.simulation.fast.tableaus import RK4, interpolate

NONE = 0  # the law code of zero torque; laws 1, 2, ... are generated (LAW_NAMES)
REFERENCE_SIZE = 20  # trirotor.simulation.fast.references.REFERENCE_SIZE (checked on generation)

# Status codes of a run (the reference simulator's Trajectory.status).
COMPLETED, ALPHA_SINGULAR, NON_FINITE, DIVERGENCE, MAX_STEPS = 0, 1, 2, 3, 4

# settings vector of a run
T0, T1, DT, CLIP, RTOL, ATOL, N_FIXED, MAX_STEP_COUNT, ADAPTIVE, ERROR_ORDER = range(10)
# limits vector of a run
FLOOR, CEILING, MAX_POSITION, MAX_BODY_RATE, ALPHA_RCOND = range(5)


@njit(cache=True, error_model="numpy")
def workspace(n_rotors: int) -> tuple:
    """Scratch arrays of the laws: (refd, M, w, y, memo).

    refd rows 0-3 hold r(t) and its first three derivatives (rows 4-11 are scratch of the
    reference kernels). memo remembers the last evaluation: memo[0] the time of the reference
    in refd (NaN: none), memo[1] = 1 if M, w and y hold the law at time memo[2] and state
    memo[3:]. RK4 evaluates the reference twice per time (stages 2 and 3, and a step's last
    stage and the next one's first), and the event check's law is the next first stage's.
    """
    memo = np.zeros(16 + n_rotors)
    memo[0] = math.nan
    return (np.zeros((12, 3)), np.zeros((3, 3)), np.zeros(n_rotors), np.zeros(3), memo)


@njit(cache=True, error_model="numpy", _nrt=False)
def _evaluate(kind: int, t: float, x: np.ndarray, cp: np.ndarray, ws: tuple) -> None:
    """M, w, y of the law ``kind`` at (t, x) (unless memo holds them)."""
    refd, M, w, y, memo = ws
    if t != memo[0]:  # also when memo[0] is NaN
        reference_derivatives(t, cp[:REFERENCE_SIZE], refd)  # noqa: F821  (generated)
        memo[0] = t
    m = x.shape[0]
    same = memo[1] == 1.0 and memo[2] == t
    for j in range(m):
        same = same and memo[3 + j] == x[j]
    if same:
        return
    law(kind, t, x, cp, refd, M, w, y)  # noqa: F821  (generated)
    memo[1] = 1.0
    memo[2] = t
    for j in range(m):
        memo[3 + j] = x[j]


@njit(cache=True, error_model="numpy", _nrt=False)
def control(kind: int, t: float, x: np.ndarray, cp: np.ndarray, u: np.ndarray, ws: tuple) -> None:
    """u = the law ``kind`` with parameters cp at (t, x): M^-1 w, or w (paper Eq. 34)."""
    n = u.shape[0]
    if kind == NONE:
        for i in range(n):
            u[i] = 0.0
        return
    _evaluate(kind, t, x, cp, ws)
    if LAW_DECOUPLED[kind]:  # noqa: F821  (generated)
        solve3(ws[1], ws[2], u)
    else:
        for i in range(n):
            u[i] = ws[2][i]


@njit(cache=True, error_model="numpy", _nrt=False)
def phase_at(t: float, p: np.ndarray) -> int:
    """The row of a faulted run's p in force at time t. That p has one row per phase (K + 1,
    N_PARAMETERS + 1): phase k's parameters, then the time t_k it holds from (t_1 < ... < t_K;
    row 0's is not read) (:class:`trirotor.model.faults.FaultedPlant`)."""
    size = N_PARAMETERS  # noqa: F821  (generated)
    k = 0
    for j in range(1, p.shape[0]):
        if t >= p[j, size]:
            k = j
    return k


@njit(cache=True, error_model="numpy", _nrt=False)
def field(
    kind: int,
    t: float,
    x: np.ndarray,
    p: np.ndarray,
    cp: np.ndarray,
    u: np.ndarray,
    ws: tuple,
    out: np.ndarray,
) -> None:
    """out = F(x, u(t, x); p at t), the closed-loop vector field; at zero torque (NONE) u is
    left as it is, zeros. p is the vehicle's kernel parameters (N_PARAMETERS,), or a faulted
    run's phases (:func:`phase_at`): each layout is its own compile, and numba prunes the
    branch of the other (``p.ndim`` is a constant there), so a fault-free run pays nothing for
    faults."""
    if kind != NONE:
        control(kind, t, x, cp, u, ws)
    if p.ndim == 1:
        rhs(x, u, p, out)  # noqa: F821  (generated, see module doc)
    else:
        rhs(x, u, p[phase_at(t, p), :N_PARAMETERS], out)  # noqa: F821


@njit(cache=True, error_model="numpy", _nrt=False)
def _rank_lost(alpha: np.ndarray, threshold: float) -> bool:
    """rcond(alpha) < threshold; rcond >= 2 |det| / |alpha|_F^3 settles most cases cheaply."""
    frobenius2 = 0.0
    for i in range(3):
        for j in range(3):
            frobenius2 += alpha[i, j] * alpha[i, j]
    a = alpha
    det = (
        a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1])
        - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
        + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0])
    )
    # sigma_1 sigma_2 <= |A|_F^2 / 2 and sigma_1 <= |A|_F: the bound, less rounding, suffices
    if 2.0 * abs(det) > (1.0 + 1e-9) * threshold * frobenius2 * math.sqrt(frobenius2):
        return False
    return rcond3(alpha) < threshold


@njit(cache=True, error_model="numpy", _nrt=False)
def _status(kind: int, x: np.ndarray, M: np.ndarray, limits: np.ndarray) -> int:
    """The event that stops the run at x, or COMPLETED if none (simulate.py's events); M: the
    law's decoupling matrix at x, read if the law watches it.

    NaN fails every comparison, as in JAX; of several events the first in diffrax's order
    (alpha_singular, divergence, non_finite: its sorted dict keys) is reported.
    """
    m = x.shape[0]
    low = math.inf
    high = 0.0
    nan_rotor = False
    for i in range(13, m):
        a = abs(x[i])
        if math.isnan(a):
            nan_rotor = True
        low = min(low, a)
        high = max(high, a)
    singular = (not nan_rotor) and low < limits[FLOOR]
    if LAW_WATCHES[kind] and not singular:  # noqa: F821  (generated)
        singular = _rank_lost(M, limits[ALPHA_RCOND])
    if singular:
        return ALPHA_SINGULAR
    position = math.sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2])
    rate = math.sqrt(x[10] * x[10] + x[11] * x[11] + x[12] * x[12])
    if (
        position > limits[MAX_POSITION]
        or rate > limits[MAX_BODY_RATE]
        or ((not nan_rotor) and high > limits[CEILING])
    ):
        return DIVERGENCE
    for i in range(m):
        if not math.isfinite(x[i]):
            return NON_FINITE
    return COMPLETED


@njit(cache=True, error_model="numpy", _nrt=False)
def event(kind: int, t: float, x: np.ndarray, cp: np.ndarray, limits: np.ndarray, ws: tuple) -> int:
    """The event that stops the run at (t, x), or COMPLETED if none (:func:`_status`); the law's
    evaluation is the next step's first stage's (memo)."""
    if LAW_WATCHES[kind]:  # noqa: F821  (generated)
        _evaluate(kind, t, x, cp, ws)
    return _status(kind, x, ws[1], limits)


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _combine(
    w: np.ndarray, count: int, k: np.ndarray, y: np.ndarray, acc: np.ndarray, out: np.ndarray
) -> None:
    """acc = sum_q w[q] k[q] over q < count (zero weights skipped), out = y + acc."""
    m = y.shape[0]
    for j in range(m):
        acc[j] = 0.0
    for q in range(count):
        wq = w[q]
        if wq != 0.0:
            for j in range(m):
                acc[j] += wq * k[q, j]
    for j in range(m):
        out[j] = y[j] + acc[j]


@njit(cache=True, error_model="numpy", _nrt=False)
def _after_jump(t: float, jumps: np.ndarray) -> float:
    """diffrax's ``_bump_next_t0``: a step that ended one ulp before a jump (or on it) resumes
    one ulp after it; NaN if t is no such time."""
    for j in range(jumps.shape[0]):
        if np.nextafter(t, math.inf) == jumps[j]:
            return np.nextafter(jumps[j], math.inf)
        if t == jumps[j]:
            return np.nextafter(t, math.inf)
    return math.nan


@njit(cache=True, error_model="numpy", _nrt=False)
def _clip_at_jump(t0: float, t1: float, jumps: np.ndarray) -> float:
    """t1, or one ulp before the first jump after t0 if that comes first (``_clip_t``)."""
    for j in range(jumps.shape[0]):
        if jumps[j] > t0:
            return min(np.nextafter(jumps[j], -math.inf), t1)
    return t1


@njit(cache=True, error_model="numpy", _nrt=False, inline="always")
def _next_grid_end(tprev: float, settings: np.ndarray, done: int, jumps: np.ndarray) -> tuple:
    """(the first point after tprev of :func:`trirotor.simulation.steps.fixed_step_grid`, the index
    of the
    first uniform point after tprev), without building the grid: the uniform points t_1 = t0 +
    dt, t_k = t0 + (t1 - t0) (k / N), t_N = t1, and prevbefore(t_j), t_j of each jump."""
    t0, t1, n = settings[T0], settings[T1], int(settings[N_FIXED])
    while True:
        if done >= n:
            end = t1
        elif done == 1:
            end = t0 + settings[DT]
        else:
            end = t0 + (t1 - t0) * (float(done) / float(n))
        if end > tprev or done >= n:
            break
        done += 1
    for j in range(jumps.shape[0]):  # sorted: the first jump after tprev
        if jumps[j] > tprev:
            before = np.nextafter(jumps[j], -math.inf)
            end = min(end, before if before > tprev else jumps[j])
            break
    return end, done


@njit(cache=True, error_model="numpy")
def integrate(
    x0: np.ndarray,
    p: np.ndarray,
    kind: int,
    cp: np.ndarray,
    ts: np.ndarray,
    jumps: np.ndarray,
    code: int,
    a: np.ndarray,
    b: np.ndarray,
    e: np.ndarray,
    c: np.ndarray,
    fsal: bool,
    settings: np.ndarray,
    limits: np.ndarray,
    out_t: np.ndarray,
    out_x: np.ndarray,
    stats: np.ndarray,
) -> int:
    """Integrate one run; the saves go to out_t/out_x (unsaved slots stay inf), the final state
    to the last slot. Returns the status code; stats = (steps, accepted, rejected).

    jumps: the closed loop's jump times in (t0, t1], sorted (:mod:`trirotor.simulation.steps`)."""
    m = x0.shape[0]
    n = m - 13
    n_save = ts.shape[0]
    stages = b.shape[0]
    t0, t1 = settings[T0], settings[T1]
    adaptive = settings[ADAPTIVE] != 0.0
    rtol, atol = settings[RTOL], settings[ATOL]
    max_steps = int(settings[MAX_STEP_COUNT])
    k = np.empty((stages, m))
    y = x0.copy()
    y_new = np.empty(m)
    stage = np.empty(m)
    sum_ = np.empty(m)
    f = np.empty(m)
    f_first = np.empty(m)
    u = np.zeros(n)  # zero torque stays zeros (field)
    ws = workspace(n)
    for i in range(n_save + 1):
        out_t[i] = math.inf
        for j in range(m):
            out_x[i, j] = math.inf
    stats[0] = stats[1] = stats[2] = 0

    status = event(kind, t0, y, cp, limits, ws)
    # The first step: the grid's, or for adaptive steps 0.01 s, as diffrax 0.7 takes it (its
    # initial-step rule returns 0.01 for the wrapped terms diffeqsolve passes it).
    tprev = t0
    done_fixed = 1
    if adaptive:
        tnext = _clip_at_jump(t0, min(t0 + 0.01, t1), jumps)
    else:
        tnext, done_fixed = _next_grid_end(t0, settings, done_fixed, jumps)
    if fsal:
        field(kind, t0, y, p, cp, u, ws, f_first)
    made_jump = False
    saved = 0
    taken = 0
    while status == COMPLETED and tprev < t1 and taken < max_steps:
        h = tnext - tprev
        # RK4: the tableau loop below on METHODS["rk4"] with its weights written out, the same
        # operations in the same order (the same bits) less the loops over zero weights.
        if code == RK4:
            t_mid = tprev + 0.5 * h
            field(kind, tprev, y, p, cp, u, ws, f)
            for j in range(m):
                k[0, j] = h * f[j]
                stage[j] = y[j] + 0.5 * k[0, j]
            field(kind, t_mid, stage, p, cp, u, ws, f)
            for j in range(m):
                k[1, j] = h * f[j]
                stage[j] = y[j] + 0.5 * k[1, j]
            field(kind, t_mid, stage, p, cp, u, ws, f)
            for j in range(m):
                k[2, j] = h * f[j]
                stage[j] = y[j] + k[2, j]
            field(kind, tnext, stage, p, cp, u, ws, f)
            for j in range(m):
                k[3, j] = h * f[j]
                acc = (1.0 / 6.0) * k[0, j]
                acc += (1.0 / 3.0) * k[1, j]
                acc += (1.0 / 3.0) * k[2, j]
                acc += (1.0 / 6.0) * k[3, j]
                y_new[j] = y[j] + acc
        else:
            for i in range(stages):
                if i == 0 and fsal:
                    for j in range(m):
                        k[0, j] = h * f_first[j]
                    continue
                _combine(a[i], i, k, y, sum_, stage)
                ti = tnext if c[i] == 1.0 else tprev + c[i] * h
                field(kind, ti, stage, p, cp, u, ws, f)
                for j in range(m):
                    k[i, j] = h * f[j]
            _combine(b, stages, k, y, sum_, y_new)
        taken += 1

        if adaptive:  # diffrax PIDController(pcoeff=0, icoeff=1, dcoeff=0), RMS norm
            has_nan = False
            for j in range(m):
                has_nan = has_nan or math.isnan(y_new[j])
            _combine(e, stages, k, y, sum_, stage)  # sum_ = the error estimate
            acc = 0.0
            for j in range(m):
                err = sum_[j]
                if math.isnan(err):
                    err = math.inf
                y1j = y[j] if has_nan else y_new[j]
                qj = err / (atol + max(abs(y[j]), abs(y1j)) * rtol)
                acc += qj * qj
            scaled = math.sqrt(acc / m)
            keep = scaled < 1.0
            inv_err = 1.0 / scaled
            factor1 = inv_err ** (1.0 / settings[ERROR_ORDER])
            lo = 1.0 if keep else 0.2
            hi = 10.0 if keep else 0.9
            factor = min(max(0.9 * factor1, lo), hi)
            dt_next = h * factor
            next_t0 = tnext if keep else tprev
            next_t1 = next_t0 + dt_next
            if jumps.shape[0] > 0:  # diffrax's ClipStepSizeController(jump_ts=jumps)
                bumped = _after_jump(next_t0, jumps)
                if not math.isnan(bumped):
                    next_t0 = bumped
                    made_jump = made_jump or keep
                next_t1 = _clip_at_jump(
                    next_t0, max(np.nextafter(next_t0, math.inf), next_t1), jumps
                )
        else:  # the grid (diffrax's ConstantStepSize, or StepTo with the jumps)
            keep = True
            next_t0 = tnext
            next_t1, done_fixed = _next_grid_end(tnext, settings, done_fixed, jumps)

        if keep:
            stats[1] += 1
            while saved < n_save and ts[saved] <= tnext:
                s = 0.0 if tnext == tprev else (ts[saved] - tprev) / (tnext - tprev)
                interpolate(code, s, y, y_new, k, out_x[saved])
                out_t[saved] = ts[saved]
                saved += 1
            for j in range(m):
                y[j] = y_new[j]
            if fsal:
                for j in range(m):
                    f_first[j] = f[j]
        else:
            stats[2] += 1
        tprev = min(next_t0, t1)
        if next_t1 > settings[CLIP]:  # diffrax's _clip_to_end
            tnext = t1 if keep else tprev + 0.5 * (t1 - tprev)
        else:
            tnext = next_t1
        if keep:
            status = event(kind, tprev, y, cp, limits, ws)
            if made_jump and fsal:  # past a jump the last stage is not the next first one
                field(kind, tprev, y, p, cp, u, ws, f_first)
            made_jump = False
    stats[0] = taken
    if status == COMPLETED and tprev < t1:
        status = MAX_STEPS
    out_t[n_save] = tprev
    for j in range(m):
        out_x[n_save, j] = y[j]
    return status


@njit(cache=True, error_model="numpy")
def finish(
    kind: int,
    cp: np.ndarray,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_u: np.ndarray,
    out_y: np.ndarray,
    out_r: np.ndarray,
) -> int:
    """Keep the finite samples as the reference simulator does, then u, the law's output y
    and r(t) on them.

    The slots that are not finite take the last finite sample; the run is the first (number of
    finite slots) samples. Returns that number.
    """
    slots, m = out_x.shape
    n = m - 13
    valid = np.empty(slots, dtype=np.bool_)
    count = 0
    last = 0
    for i in range(slots):
        ok = math.isfinite(out_t[i])
        for j in range(m):
            ok = ok and math.isfinite(out_x[i, j])
        valid[i] = ok
        if ok:
            count += 1
            last = i
    for i in range(slots):
        if not valid[i]:
            out_t[i] = out_t[last]
            for j in range(m):
                out_x[i, j] = out_x[last, j]
    ws = workspace(n)
    refd, y = ws[0], ws[3]
    for i in range(count):
        control(kind, out_t[i], out_x[i], cp, out_u[i], ws)  # refd = r(t), r', ... if kind > 0
        if kind != NONE:
            for j in range(3):
                out_r[i, j] = refd[0, j]
                out_y[i, j] = y[j]
    return count


@njit(cache=True, nogil=True, error_model="numpy")
def simulate_runs(
    lo: int,
    hi: int,
    x0s: np.ndarray,
    ps: np.ndarray,
    kind: int,
    cps: np.ndarray,
    ts: np.ndarray,
    jumps: np.ndarray,
    code: int,
    a: np.ndarray,
    b: np.ndarray,
    e: np.ndarray,
    c: np.ndarray,
    fsal: bool,
    settings: np.ndarray,
    limits: np.ndarray,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_u: np.ndarray,
    out_y: np.ndarray,
    out_r: np.ndarray,
    status: np.ndarray,
    count: np.ndarray,
    stats: np.ndarray,
) -> None:
    """Runs i = lo..hi-1, one after another: x0s[i], ps[i], cps[i], limits[i] (:func:`integrate`,
    then :func:`finish`). Without the GIL: threads run the chunks of a batch at once
    (``simulate.run_batch``), and no parallel variant is compiled beside it."""
    for i in range(lo, hi):
        status[i] = integrate(
            x0s[i], ps[i], kind, cps[i], ts, jumps, code, a, b, e, c, fsal, settings, limits[i],
            out_t[i], out_x[i], stats[i],
        )  # fmt: skip
        count[i] = finish(kind, cps[i], out_t[i], out_x[i], out_u[i], out_y[i], out_r[i])


# ------------------------------------------------------------------------------------- lanes
# LANES runs in lockstep on the shared fixed-step grid, structure of arrays: element j of lane l
# at flat[j * LANES + l], the layout of the generated ``*_lanes`` kernels (codegen module doc).


@njit(cache=True, error_model="numpy")
def lanes_workspace(n_rotors: int) -> tuple:
    """Scratch of the lanes laws: (refd, jet, M, w, y, u, memo, M1).

    jet: each lane's r(t) and its first three derivatives (refd: the reference kernels'
    scratch); M, w, y, u: the law's terms and the torques of every lane; memo[0]: the time of
    the references in jet (NaN: none); M1: one lane's M, for its events.
    """
    n = n_rotors
    L = LANES  # noqa: F821  (generated)
    return (
        np.zeros((12, 3)), np.zeros(12 * L), np.zeros(n * n * L), np.zeros(n * L),
        np.zeros(3 * L), np.zeros(n * L), np.full(1, math.nan), np.zeros((n, n)),
    )  # fmt: skip


@njit(cache=True, error_model="numpy", _nrt=False)
def _law_lanes(
    kind: int, t: float, x: np.ndarray, cp: np.ndarray, refs: np.ndarray, shared: bool, ws: tuple
) -> None:
    """M, w, y of the law ``kind`` at (t, x) in every lane; each lane's reference (refs[l], once
    if the lanes share it) when t is new."""
    refd, jet, memo = ws[0], ws[1], ws[6]
    L = LANES  # noqa: F821  (generated)
    if t != memo[0]:
        for l in range(L):
            if l == 0 or not shared:
                reference_derivatives(t, refs[l], refd)  # noqa: F821  (generated)
            for k in range(4):
                for i in range(3):
                    jet[(3 * k + i) * L + l] = refd[k, i]
        memo[0] = t
    law_lanes(kind, t, x, cp, jet, ws[2], ws[3], ws[4])  # noqa: F821  (generated)


@njit(cache=True, error_model="numpy", _nrt=False)
def _drift_lanes(kind: int, x: np.ndarray, p: np.ndarray, ws: tuple, out: np.ndarray) -> None:
    """out = F(x, u; p) in every lane, u by :func:`control`'s rule from M, w in ws."""
    M, w, u = ws[2], ws[3], ws[5]
    L = LANES  # noqa: F821  (generated)
    n = u.shape[0] // L
    if kind == NONE:
        for j in range(n * L):
            u[j] = 0.0
    elif LAW_DECOUPLED[kind]:  # noqa: F821  (generated: 3 x 3)
        for l in range(L):  # one solve per lane, vectorized over the lanes
            u[l], u[L + l], u[2 * L + l] = solve3_entries(
                M[l], M[L + l], M[2 * L + l], M[3 * L + l], M[4 * L + l], M[5 * L + l],
                M[6 * L + l], M[7 * L + l], M[8 * L + l], w[l], w[L + l], w[2 * L + l],
            )  # fmt: skip
    else:
        for j in range(n * L):
            u[j] = w[j]
    rhs_lanes(x, u, p, out)  # noqa: F821  (generated)


@njit(cache=True, error_model="numpy", _nrt=False)
def _lane_status(
    kind: int,
    y: np.ndarray,
    l: int,
    M: np.ndarray,
    M1: np.ndarray,
    limits: np.ndarray,
    xl: np.ndarray,
) -> int:
    """:func:`_status` of lane l: its state gathered into xl, its M (lanes) into M1 (the
    arrays, not the workspace tuple: a call per lane and step)."""
    L = LANES  # noqa: F821  (generated)
    n = M1.shape[0]
    for j in range(xl.shape[0]):
        xl[j] = y[j * L + l]
    if LAW_DECOUPLED[kind]:  # noqa: F821  (generated)
        for i in range(n):
            for j in range(n):
                M1[i, j] = M[(i * n + j) * L + l]
    return _status(kind, xl, M1, limits)


@njit(cache=True, error_model="numpy", _nrt=False)
def _stop_lane(
    l: int,
    i: int,
    t: float,
    code: int,
    y: np.ndarray,
    active: np.ndarray,
    status: np.ndarray,
    out_t: np.ndarray,
    out_x: np.ndarray,
) -> None:
    """Run i (lane l) stops at t with status ``code``: its final slot, and its lane masked."""
    L = LANES  # noqa: F821  (generated)
    last = out_t.shape[1] - 1
    status[i] = code
    active[l] = False
    out_t[i, last] = t
    for j in range(out_x.shape[2]):
        out_x[i, last, j] = y[j * L + l]


@njit(cache=True, error_model="numpy")
def integrate_lanes(
    x0s: np.ndarray,
    ps: np.ndarray,
    kind: int,
    cps: np.ndarray,
    ts: np.ndarray,
    jumps: np.ndarray,
    settings: np.ndarray,
    limits: np.ndarray,
    lo: int,
    out_t: np.ndarray,
    out_x: np.ndarray,
    status: np.ndarray,
    stats: np.ndarray,
) -> None:
    """Runs lo .. lo + LANES - 1 (those below N) in lockstep by RK4 on the fixed grid, each as
    :func:`integrate` runs it with the RK4 tableau (the same operations in the same order: the
    same bits, events, saves and final slot); lanes past N copy run lo. A run that stops
    records its final slot and keeps its state, and its lane is masked: no longer advanced,
    saved or counted; the block ends when every lane has stopped."""
    N, m = x0s.shape
    L = LANES  # noqa: F821  (generated)
    n_save = ts.shape[0]
    t0, t1 = settings[T0], settings[T1]
    max_steps = int(settings[MAX_STEP_COUNT])
    runs = min(L, N - lo)
    y, y_new, stage, f = np.empty(m * L), np.empty(m * L), np.empty(m * L), np.empty(m * L)
    k = np.empty((4, m * L))
    p = np.empty(ps.shape[1] * L)
    cp = np.empty(cps.shape[1] * L)
    refs = np.empty((L, REFERENCE_SIZE))
    active = np.empty(L, dtype=np.bool_)
    for l in range(L):
        i = lo + min(l, runs - 1)
        active[l] = l < runs
        for j in range(m):
            y[j * L + l] = x0s[i, j]
        for j in range(ps.shape[1]):
            p[j * L + l] = ps[i, j]
        for j in range(cps.shape[1]):
            cp[j * L + l] = cps[i, j]
        for j in range(REFERENCE_SIZE):
            refs[l, j] = cps[i, j]
    shared = True
    for l in range(L):
        for j in range(REFERENCE_SIZE):
            shared = shared and refs[l, j] == refs[0, j]
    ws = lanes_workspace(m - 13)
    xl, y0, y1, kl = np.empty(m), np.empty(m), np.empty(m), np.empty((4, m))
    for i in range(lo, lo + runs):
        out_t[i, :] = math.inf
        out_x[i, :, :] = math.inf
        stats[i, :] = 0

    if kind != NONE:  # the law at (t0, x0): the events' and the first stage's
        _law_lanes(kind, t0, y, cp, refs, shared, ws)
    live = False
    for l in range(runs):
        code = _lane_status(kind, y, l, ws[2], ws[7], limits[lo + l], xl)
        if code != COMPLETED:
            _stop_lane(l, lo + l, t0, code, y, active, status, out_t, out_x)
        live = live or active[l]
    tprev = t0
    tnext, done_fixed = _next_grid_end(t0, settings, 1, jumps)
    saved = 0
    taken = 0
    while live and tprev < t1 and taken < max_steps:
        h = tnext - tprev
        t_mid = tprev + 0.5 * h
        _drift_lanes(kind, y, p, ws, f)  # the law at (tprev, y) is the events'
        for j in range(m * L):
            k[0, j] = h * f[j]
            stage[j] = y[j] + 0.5 * k[0, j]
        if kind != NONE:
            _law_lanes(kind, t_mid, stage, cp, refs, shared, ws)
        _drift_lanes(kind, stage, p, ws, f)
        for j in range(m * L):
            k[1, j] = h * f[j]
            stage[j] = y[j] + 0.5 * k[1, j]
        if kind != NONE:
            _law_lanes(kind, t_mid, stage, cp, refs, shared, ws)
        _drift_lanes(kind, stage, p, ws, f)
        for j in range(m * L):
            k[2, j] = h * f[j]
            stage[j] = y[j] + k[2, j]
        if kind != NONE:
            _law_lanes(kind, tnext, stage, cp, refs, shared, ws)
        _drift_lanes(kind, stage, p, ws, f)
        for j in range(m * L):
            k[3, j] = h * f[j]
            acc = (1.0 / 6.0) * k[0, j]
            acc += (1.0 / 3.0) * k[1, j]
            acc += (1.0 / 3.0) * k[2, j]
            acc += (1.0 / 6.0) * k[3, j]
            y_new[j] = y[j] + acc
        taken += 1
        next_t1, done_fixed = _next_grid_end(tnext, settings, done_fixed, jumps)
        while saved < n_save and ts[saved] <= tnext:
            s = 0.0 if tnext == tprev else (ts[saved] - tprev) / (tnext - tprev)
            for l in range(runs):
                if active[l]:
                    for j in range(m):
                        y0[j] = y[j * L + l]
                        y1[j] = y_new[j * L + l]
                        for q in range(4):
                            kl[q, j] = k[q, j * L + l]
                    interpolate(RK4, s, y0, y1, kl, out_x[lo + l, saved])
                    out_t[lo + l, saved] = ts[saved]
            saved += 1
        for j in range(m):
            for l in range(L):
                if active[l]:
                    y[j * L + l] = y_new[j * L + l]
        tprev = min(tnext, t1)
        tnext = t1 if next_t1 > settings[CLIP] else next_t1
        if kind != NONE:
            _law_lanes(kind, tprev, y, cp, refs, shared, ws)
        live = False
        for l in range(runs):
            if active[l]:
                stats[lo + l, 0] += 1
                stats[lo + l, 1] += 1
                code = _lane_status(kind, y, l, ws[2], ws[7], limits[lo + l], xl)
                if code != COMPLETED:
                    _stop_lane(l, lo + l, tprev, code, y, active, status, out_t, out_x)
                live = live or active[l]
    for l in range(runs):
        if active[l]:
            code = COMPLETED if tprev >= t1 else MAX_STEPS
            _stop_lane(l, lo + l, tprev, code, y, active, status, out_t, out_x)


@njit(cache=True, nogil=True, error_model="numpy")
def simulate_lanes(
    lo: int,
    hi: int,
    x0s: np.ndarray,
    ps: np.ndarray,
    kind: int,
    cps: np.ndarray,
    ts: np.ndarray,
    jumps: np.ndarray,
    settings: np.ndarray,
    limits: np.ndarray,
    out_t: np.ndarray,
    out_x: np.ndarray,
    out_u: np.ndarray,
    out_y: np.ndarray,
    out_r: np.ndarray,
    status: np.ndarray,
    count: np.ndarray,
    stats: np.ndarray,
) -> None:
    """:func:`simulate_runs` for RK4 on the fixed grid: blocks b = lo..hi-1 of LANES runs
    each in lockstep (:func:`integrate_lanes`), then each run's samples (:func:`finish`). Without
    the GIL, as :func:`simulate_runs`."""
    N = x0s.shape[0]
    L = LANES  # noqa: F821  (generated)
    for b in range(lo, hi):
        first = b * L
        integrate_lanes(
            x0s, ps, kind, cps, ts, jumps, settings, limits, first, out_t, out_x, status, stats
        )
        for i in range(first, min(first + L, N)):
            count[i] = finish(kind, cps[i], out_t[i], out_x[i], out_u[i], out_y[i], out_r[i])
