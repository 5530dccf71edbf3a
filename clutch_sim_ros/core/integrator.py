"""The one compiled integrator of every plant: L-stable SDIRK2 with Newton, step halving and status codes.

A plant supplies its physics as compiled functions with the fixed signatures below (a `PlantKernel`, see
core/protocol.py); they are passed to the integrator as numba first-class function values, so this module is
compiled once for all plants and cached (numba keys the cache on the function *type*, i.e. the signature,
not on the plant). Calls through a function value are indirect (no inlining): the plant's right-hand side is
large next to the call, so that costs nothing measurable (bench/plant_speed.py).

Plant functions (all arrays float64 and C-contiguous unless noted; none allocates):

    derive(P, aug, D)                                   derived constants of a parameter/hook set into D
    rhs(P, D, aug, t, y, u, f, J, want_jac, ws)         f = dy/dt, and J = df/dy (J[:nx, :nx]) when want_jac
    outputs(P, D, aug, t, y, u, out, k, ws)             out[:, k] = the plant's outputs at (t, y, u)
    scales(P, D, aug, y, isc, ws)                       isc[i] = 1 / (absolute tolerance of state i) at y
    active(P, aug, act) -> int64                        indices of the states in use (hooks may add states)
    rest(P, D, aug, u, y, ws)                           the rest state the steady-state search starts from
    check(P, D, aug, y) -> int64                        OK, ERR_NONFINITE or ERR_DIVERGED (physical envelope)

`P` are the plant parameters, `aug` the effect hooks (all zero = the nominal plant), `u` the input vector at
time `t` (inputs are linear between samples), `ws` a plant scratch vector for caches that only seed
iterations (e.g. the wet clutch's pressure inversion). `rhs` with want_jac may leave values in `ws` that
`scales` reads (the scales are evaluated right after the Jacobian call).

Integrator: Alexander's 2-stage SDIRK (order 2, L-stable, stiffly accurate). Simplified Newton: one Jacobian
and one LU per step (shared by both stages, never reused across steps); the first stage-1 iteration reuses
f(y_n) from the Jacobian call; iterations stop when the scaled increment is below the tolerance. A stalling
stage restarts as full Newton (fresh Jacobian every iteration), and a failing step is retried as two halves
(an explicit stack, up to `max_halvings` deep). Optionally (solver.local_error_tol > 0) a converged step is
also retried as two halves, up to ERR_MAX_DEPTH deep, where its local error estimate exceeds the tolerance:
the estimate is the difference to the embedded first-order solution y_n + h K1, hg (K2 - K1), filtered by the
step's LU of (I - hg J) as for stiff problems (Hairer & Wanner, IV.8), in the states' absolute tolerances.
The fixed step stays the rule; the test only refines the few steps across fast transients (a plunger's
stick-slip), which a fixed 1 ms step smears. NaN/divergence checks return a status code instead of
writing NaN. Hot internal functions are compiled with `_nrt=False` (no reference counting of the array
arguments: they allocate nothing; the atomic inc/decrefs cost ~3x the arithmetic on this machine).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numba import njit, prange, types
from numba.core import cgutils
from numba.core.extending import intrinsic

__all__ = [
    "OK",
    "ERR_NEWTON",
    "ERR_NONFINITE",
    "ERR_DIVERGED",
    "STATUS_TEXT",
    "GAMMA",
    "SIGS",
    "Buffers",
    "simulate_kernel",
    "simulate_batch_kernel",
    "step_kernel",
    "equilibrate_kernel",
    "rhs_eval",
    "outputs_eval",
    "derive_eval",
]

# ---- status codes ----
OK = 0
ERR_NEWTON = 1  # Newton failed even after the maximum number of step halvings
ERR_NONFINITE = 2  # NaN / inf in the state
ERR_DIVERGED = 3  # state left the physical envelope
STATUS_TEXT = {
    ERR_NEWTON: "Newton iteration failed after the maximum number of step halvings (step-size collapse)",
    ERR_NONFINITE: "state became NaN/inf",
    ERR_DIVERGED: "state diverged out of the physical envelope",
}

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)

# first-class function values are numba's documented way to pass functions; it still labels them experimental
warnings.filterwarnings("ignore", message="First-class function type feature is experimental")

# ---- the plant-function signatures (first-class function types) ----
_V = types.float64[::1]
_M = types.float64[:, ::1]
_I = types.int64[::1]
SIGS = {
    "derive": types.void(_V, _V, _V),
    "rhs": types.void(_V, _V, _V, types.float64, _V, _V, _V, _M, types.boolean, _V),
    "outputs": types.void(_V, _V, _V, types.float64, _V, _V, _M, types.int64, _V),
    "scales": types.void(_V, _V, _V, _V, _V, _V),
    "active": types.int64(_V, _V, _I),
    "rest": types.void(_V, _V, _V, _V, _V, _V),
    "check": types.int64(_V, _V, _V, _V),
}
FN_ORDER = ("derive", "rhs", "outputs", "scales", "active", "rest", "check")
_FT = {k: types.FunctionType(s) for k, s in SIGS.items()}


def _function_maker(ft):
    """An intrinsic that turns (cfunc address, native address) into a first-class function value of type ft.

    Passing function values from Python costs ~0.1 ms per argument (numba re-serialises the signature while
    unboxing); two int64s per function cost nothing, so the real-time stepper can call the integrator 1000
    times a second. Calls go through the native address (numba's own calling convention, no cfunc wrapper).
    """

    @intrinsic
    def make(typingctx, c_addr, jit_addr):
        def codegen(context, builder, signature, args):
            vp = context.get_value_type(types.voidptr)
            fn = cgutils.create_struct_proxy(ft)(context, builder)
            fn.c_addr = builder.inttoptr(args[0], vp)
            fn.py_addr = cgutils.get_null_value(vp)
            fn.jit_addr = builder.inttoptr(args[1], vp)
            return fn._getvalue()

        return ft(types.int64, types.int64), codegen

    return make


_make = {k: _function_maker(_FT[k]) for k in FN_ORDER}
_mk_derive, _mk_rhs, _mk_outputs, _mk_scales, _mk_active, _mk_rest, _mk_check = (_make[k] for k in FN_ORDER)


def function_table(fns) -> np.ndarray:
    """The plant functions (in FN_ORDER) as the address table the entry points take: [c0, jit0, c1, jit1, ...]."""
    from numba.experimental.function_type import _get_jit_address, _get_wrapper_address

    out = np.zeros(2 * len(FN_ORDER), dtype=np.int64)
    for k, (name, fn) in enumerate(zip(FN_ORDER, fns)):
        out[2 * k] = _get_wrapper_address(fn, SIGS[name])
        out[2 * k + 1] = _get_jit_address(fn, SIGS[name])
    return out


@njit(cache=True, inline="always")
def _functions(fa):
    return (
        _mk_derive(fa[0], fa[1]),
        _mk_rhs(fa[2], fa[3]),
        _mk_outputs(fa[4], fa[5]),
        _mk_scales(fa[6], fa[7]),
        _mk_active(fa[8], fa[9]),
        _mk_rest(fa[10], fa[11]),
        _mk_check(fa[12], fa[13]),
    )


# ---- layout of the scratch buffers (allocated once per simulation / stepper) ----
# mat[0] J   mat[1] M (LU)
# vec rows: 0 f, 1 Y1, 2 Y2, 3 base, 4 K1, 5 r, 6 isc, 7 yt (steady Newton), 8 ysave, 9 ua, 10 ub,
#           11 stack start, 12 stack length, 13 stack depth, 14 counters [rhs, jac, failed steps, steps]
# key: [0:np] cached P, [np:np+naug] cached aug, [-1] valid flag
NVEC = 15
R_F, R_Y1, R_Y2, R_BASE, R_K1, R_R, R_ISC, R_YT, R_YSAVE, R_UA, R_UB, R_SA, R_SL, R_SD, R_CNT = range(NVEC)
# vec[R_CNT] beyond the counters: Jacobian reuse across steps allowed (solver.jacobian_reuse), the LU in mat[1]
# valid, and the h*gamma it was factored for; the local-error tolerance (solver.local_error_tol, 0: off), the
# halving depth of the step being taken, and the count of steps rejected by the local-error test
C_REUSE, C_LU_OK, C_LU_HG, C_ETOL, C_DEPTH, C_EREJ = 4, 5, 6, 7, 8, 9
# ... and the local-error control's memory: the sub-steps the next sample starts with, the largest accepted
# error estimate, the deepest accepted step and whether a step was rejected, all of the current sample
C_NEXT, C_EMAX, C_DMAX, C_ESAMPLE = 10, 11, 12, 13
ERR_MAX_DEPTH = 4  # the local-error test halves a step at most this often (down to 1/16 of it)
ERR_COARSEN = 128.0  # the next sample starts a level coarser when the largest error estimate^2 x this < tol^2
MIN_STACK = 64


# the stepper's memory header: iw[0:14] the function table, then these offsets/sizes into w (see Buffers)
(
    H_P,
    H_NP,
    H_AUG,
    H_NAUG,
    H_Y,
    H_NX,
    H_U0,
    H_U1,
    H_NIN,
    H_MAT,
    H_W,
    H_VEC,
    H_KEY,
    H_NKEY,
    H_D,
    H_ND,
    H_WS,
    H_NWS,
    H_OUT,
    H_NOUT,
    H_ACT,
    H_PIV,
    H_NSUB,
    H_MH,
    H_MAXIT,
    H_TOL,
) = range(14, 40)
H_END = 40


class Buffers:
    """All memory of one integration (a simulation or a real-time stepper) in one float64 and one int64 array.

    The attributes are views into them. A call from Python into compiled code costs ~60 ns per array argument
    (unboxing), so the real-time step takes just (iw, w, t0, dt): `step_kernel` re-slices the views
    from the header in iw. `fill(...)` copies the parameters, hooks and solver settings in.
    """

    def __init__(self, nx: int, nin: int, npar: int, naug: int, nd: int, nws: int, nout: int = 1):
        w = max(nx, MIN_STACK, nin, 4)
        sizes = {
            H_P: npar,
            H_AUG: naug,
            H_Y: nx,
            H_U0: nin,
            H_U1: nin,
            H_MAT: 2 * w * w,
            H_VEC: NVEC * w,
            H_KEY: npar + naug + 1,
            H_D: max(nd, 1),
            H_WS: max(nws, 1),
            H_OUT: nout,
        }
        self.iw = np.zeros(H_END + max(nx, 1) + piv_size(nx), dtype=np.int64)
        offset = 1  # w[0] holds the Newton tolerance
        for h, n in sizes.items():
            self.iw[h] = offset
            offset += n
        self.w = np.zeros(offset)
        iw = self.iw
        iw[H_NP], iw[H_NAUG], iw[H_NX], iw[H_NIN], iw[H_W], iw[H_NKEY] = npar, naug, nx, nin, w, npar + naug + 1
        iw[H_ND], iw[H_NWS], iw[H_NOUT] = max(nd, 1), max(nws, 1), nout
        iw[H_ACT], iw[H_PIV] = H_END, H_END + max(nx, 1)
        view = self._view
        self.P, self.aug, self.y = view(H_P, npar), view(H_AUG, naug), view(H_Y, nx)
        self.u0, self.u1 = view(H_U0, nin), view(H_U1, nin)
        self.mat = view(H_MAT, 2 * w * w).reshape(2, w, w)
        self.vec = view(H_VEC, NVEC * w).reshape(NVEC, w)
        self.key, self.D, self.ws = view(H_KEY, npar + naug + 1), view(H_D, max(nd, 1)), view(H_WS, max(nws, 1))
        self.out = view(H_OUT, nout).reshape(nout, 1)
        self.act = self.iw[H_END : H_END + max(nx, 1)]
        self.piv = self.iw[H_END + max(nx, 1) :]

    def _view(self, h: int, n: int) -> np.ndarray:
        return self.w[self.iw[h] : self.iw[h] + n]

    def fill(
        self,
        table: np.ndarray,
        P: np.ndarray,
        aug: np.ndarray,
        nsub: int,
        max_halvings: int,
        tol: float,
        maxit: int,
        reuse: int = 0,
        etol: float = 0.0,
    ) -> None:
        self.iw[: 2 * len(FN_ORDER)] = table
        self.P[:] = P
        self.aug[:] = aug
        self.iw[H_NSUB], self.iw[H_MH], self.iw[H_MAXIT] = nsub, max_halvings, maxit
        self.vec[R_CNT, C_REUSE] = float(reuse)  # step_kernel's vec is this view
        self.vec[R_CNT, C_ETOL] = float(etol)
        self.w[0] = tol

    def astuple(self):
        return self.mat, self.vec, self.key, self.D, self.ws, self.act, self.piv


# ------------------------------------------------------------------------------------------------
# derived constants, cached by (P, aug)
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _derived(derive, P, aug, key, D, ws):
    """D for (P, aug), recomputed only when either differs from the copy cached in `key`."""
    n_p = P.shape[0]
    n_a = aug.shape[0]
    ok = key[n_p + n_a] == 1.0
    if ok:
        for k in range(n_p):
            if key[k] != P[k]:
                ok = False
                break
    if ok:
        for k in range(n_a):
            if key[n_p + k] != aug[k]:
                ok = False
                break
    if not ok:
        for k in range(n_p):
            key[k] = P[k]
        for k in range(n_a):
            key[n_p + k] = aug[k]
        derive(P, aug, D)
        key[n_p + n_a] = 1.0
        for k in range(ws.shape[0]):  # plant caches belong to the old parameters
            ws[k] = 0.0


# ------------------------------------------------------------------------------------------------
# linear algebra on the active sub-block
# ------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always")
def piv_size(nx):
    """Length of the int64 work array of _lu_factor/_lu_solve for up to nx unknowns: the pivot rows, and the
    sparsity of the factors (row/column starts and indices)."""
    n = max(nx, 1)
    return n * n + 2 * n + 2


# below this many unknowns the dense loops are faster than recording and following the factors' sparsity
SPARSE_LU_MIN = 12


@njit(cache=True, error_model="numpy", _nrt=False)
def _pivot(A, k, n, piv):
    """Partial pivoting at column k: the row with the largest |A[r, k]|, r >= k, swapped into row k (whole rows)
    and recorded in piv[k]. False if the column is zero (singular) or not finite."""
    m = k
    amax = abs(A[k, k])
    for r in range(k + 1, n):
        if abs(A[r, k]) > amax:
            amax = abs(A[r, k])
            m = r
    if amax == 0.0 or not math.isfinite(amax):
        return False
    piv[k] = m
    if m != k:
        for c in range(n):
            tmp = A[k, c]
            A[k, c] = A[m, c]
            A[m, c] = tmp
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _permute(b, n, piv):
    """b in the factor's row order (the swaps of _pivot, in turn)."""
    for k in range(n):
        m = piv[k]
        if m != k:
            tmp = b[k]
            b[k] = b[m]
            b[m] = tmp


@njit(cache=True, error_model="numpy", _nrt=False)
def _lu_factor_dense(A, n, piv):
    for k in range(n):
        if not _pivot(A, k, n, piv):
            return False
        inv = 1.0 / A[k, k]
        A[k, k] = inv
        for r in range(k + 1, n):
            fct = A[r, k] * inv
            A[r, k] = fct
            if fct != 0.0:
                for c in range(k + 1, n):
                    A[r, c] -= fct * A[k, c]
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _lu_solve_dense(A, b, n, piv):
    _permute(b, n, piv)
    for k in range(n):
        bk = b[k]
        if bk != 0.0:
            for r in range(k + 1, n):
                b[r] -= A[r, k] * bk
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for c in range(k + 1, n):
            acc -= A[k, c] * b[c]
        b[k] = acc * A[k, k]


@njit(cache=True, error_model="numpy", _nrt=False)
def _lu_factor(A, n, piv):
    """In-place LU with partial pivoting of A[:n, :n] (row swaps recorded in piv[:n]); the diagonal is stored
    inverted. False if singular.

    Large plant Jacobians are block-sparse (clutches coupled through a few shared states), so the factors' nonzero
    pattern is recorded in piv as it appears and the updates and the solves skip the zeros: U's row k is final
    once it is the pivot row, L's columns after the last swap. Skipping a term x - 0 * y leaves every result bit
    for bit what the dense loops give. piv layout (piv_size): [0:n] pivots, [n:2n+1] U row starts, [2n+1:3n+2]
    L column starts, then the column (U) and row (L) indices.
    """
    if n < SPARSE_LU_MIN:
        return _lu_factor_dense(A, n, piv)
    u0, l0 = n, 2 * n + 1
    pos = 3 * n + 2
    for k in range(n):
        if not _pivot(A, k, n, piv):
            return False
        inv = 1.0 / A[k, k]
        A[k, k] = inv
        start = pos
        for c in range(k + 1, n):
            if A[k, c] != 0.0:
                piv[pos] = c
                pos += 1
        piv[u0 + k] = start
        for r in range(k + 1, n):
            fct = A[r, k] * inv
            A[r, k] = fct
            if fct != 0.0:
                for q in range(start, pos):
                    c = piv[q]
                    A[r, c] -= fct * A[k, c]
    piv[u0 + n] = pos
    for k in range(n):
        piv[l0 + k] = pos
        for r in range(k + 1, n):
            if A[r, k] != 0.0:
                piv[pos] = r
                pos += 1
    piv[l0 + n] = pos
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _lu_solve(A, b, n, piv):
    # P A = L U with the swaps applied to whole rows: permute b first, then substitute over the recorded
    # nonzeros of L and U (see _lu_factor)
    if n < SPARSE_LU_MIN:
        _lu_solve_dense(A, b, n, piv)
        return
    u0, l0 = n, 2 * n + 1
    _permute(b, n, piv)
    for k in range(n):
        bk = b[k]
        if bk != 0.0:
            for q in range(piv[l0 + k], piv[l0 + k + 1]):
                r = piv[q]
                b[r] -= A[r, k] * bk
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for q in range(piv[u0 + k], piv[u0 + k + 1]):
            c = piv[q]
            acc -= A[k, c] * b[c]
        b[k] = acc * A[k, k]


# ------------------------------------------------------------------------------------------------
# one SDIRK step
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _factor(rhs, P, D, aug, t, Y, u, hg, act, na, mat, vec, piv, ws):
    """J(Y) (and f(Y) into vec[R_F]), then M = I - hg J on the active block, LU-factored in place."""
    f = vec[R_F]
    J = mat[0]
    M = mat[1]
    rhs(P, D, aug, t, Y, u, f, J, True, ws)
    vec[R_CNT, 1] += 1.0
    for a in range(na):
        ia = act[a]
        for b in range(na):
            M[a, b] = -hg * J[ia, act[b]]
        M[a, a] += 1.0
    return _lu_factor(M, na, piv)


@njit(cache=True, error_model="numpy", _nrt=False)
def _newton(rhs, P, D, aug, t, Y, base, hg, u, act, na, mat, vec, piv, ws, tol2, maxit, fresh, first_f):
    """Solve Y = base + hg f(t, Y) by Newton; Y holds the initial guess (on return the solution).

    mat[1] holds the LU of I - hg J (simplified Newton). With `first_f` the first residual is hg * f
    already in vec[R_F] (Y == base == y_n, f = f(y_n) from the Jacobian call): no rhs call. `fresh` = full
    Newton (Jacobian at every iterate after the first). Stalling (contraction > 0.5) in simplified mode
    fails fast so the caller can restart as full Newton.
    """
    f = vec[R_F]
    r = vec[R_R]
    isc = vec[R_ISC]
    J = mat[0]
    M = mat[1]
    err_prev = 1e300
    lim = tol2 * na
    for it in range(maxit):
        if it == 0 and first_f:
            for a in range(na):
                r[a] = hg * f[act[a]]
        else:
            if fresh and it > 0:
                if not _factor(rhs, P, D, aug, t, Y, u, hg, act, na, mat, vec, piv, ws):
                    return False
            else:
                rhs(P, D, aug, t, Y, u, f, J, False, ws)
                vec[R_CNT, 0] += 1.0
            for a in range(na):
                ia = act[a]
                r[a] = hg * f[ia] - (Y[ia] - base[ia])
        _lu_solve(M, r, na, piv)
        err = 0.0
        for a in range(na):
            ia = act[a]
            dv = r[a]
            Y[ia] += dv
            e = dv * isc[ia]
            err += e * e
        if not math.isfinite(err):
            return False
        if err < lim:
            return True
        if it >= 2 and err > 0.25 * err_prev and not fresh:
            return False
        err_prev = err
    return False


@njit(cache=True, error_model="numpy", _nrt=False)
def _fresh_lu(rhs, P, D, aug, t, Y, u, hg, act, na, mat, vec, piv, ws):
    """_factor, and the LU's validity for reuse recorded in vec[R_CNT]."""
    ok = _factor(rhs, P, D, aug, t, Y, u, hg, act, na, mat, vec, piv, ws)
    vec[R_CNT, C_LU_OK] = 1.0 if ok else 0.0
    vec[R_CNT, C_LU_HG] = hg
    return ok


@njit(cache=True, error_model="numpy", _nrt=False)
def _sdirk(rhs, scales, P, D, aug, t, y, h, u1, u2, mat, vec, act, na, piv, ws, tol, maxit):
    """One SDIRK2 step of size h from time t: y is advanced in place on success. u1 at t+gamma h, u2 at t+h."""
    if _sdirk_stages(rhs, scales, P, D, aug, t, y, h, u1, u2, mat, vec, act, na, piv, ws, tol, maxit):
        return True
    vec[R_CNT, C_LU_OK] = 0.0  # a failed step may leave a half-built LU behind
    return False


@njit(cache=True, error_model="numpy", _nrt=False)
def _sdirk_stages(rhs, scales, P, D, aug, t, y, h, u1, u2, mat, vec, act, na, piv, ws, tol, maxit):
    nx = y.shape[0]
    Y1 = vec[R_Y1]
    Y2 = vec[R_Y2]
    base = vec[R_BASE]
    K1 = vec[R_K1]
    hg = h * GAMMA
    tol2 = tol * tol
    t1 = t + hg
    t2 = t + h
    cnt = vec[R_CNT]
    # one Jacobian + LU per step, at y_n with the first-stage inputs; f(y_n) comes with it. With reuse the LU
    # of an earlier step of the same size is kept while simplified Newton converges with it (Hairer-Wanner)
    # (the same size up to rounding: sample intervals of t = k / f_s differ in their last bits)
    reused = cnt[C_REUSE] > 0.5 and cnt[C_LU_OK] > 0.5 and abs(cnt[C_LU_HG] - hg) <= 1e-9 * hg
    if reused:
        rhs(P, D, aug, t1, y, u1, vec[R_F], mat[0], False, ws)
        cnt[0] += 1.0
    elif not _fresh_lu(rhs, P, D, aug, t1, y, u1, hg, act, na, mat, vec, piv, ws):
        return False
    scales(P, D, aug, y, vec[R_ISC], ws)
    for k in range(nx):
        Y1[k] = y[k]
        base[k] = y[k]
    # stage 1: Y1 = y + hg f(Y1)
    ok = _newton(rhs, P, D, aug, t1, Y1, base, hg, u1, act, na, mat, vec, piv, ws, tol2, maxit, False, True)
    if not ok and reused:  # the kept Jacobian is too old: a fresh one at y_n, simplified Newton again
        if not _fresh_lu(rhs, P, D, aug, t1, y, u1, hg, act, na, mat, vec, piv, ws):
            return False
        for k in range(nx):
            Y1[k] = y[k]
        ok = _newton(rhs, P, D, aug, t1, Y1, base, hg, u1, act, na, mat, vec, piv, ws, tol2, maxit, False, True)
    if not ok:
        # restart as full Newton from y (the LU at y is still there; f is recomputed at y)
        for k in range(nx):
            Y1[k] = y[k]
        rhs(P, D, aug, t1, y, u1, vec[R_F], mat[0], False, ws)
        if not _newton(rhs, P, D, aug, t1, Y1, base, hg, u1, act, na, mat, vec, piv, ws, tol2, maxit, True, True):
            return False
        # the LU now holds a Jacobian at an iterate of stage 1: refresh it for stage 2 below
        if not _fresh_lu(rhs, P, D, aug, t2, Y1, u2, hg, act, na, mat, vec, piv, ws):
            return False
    # stage 2: Y2 = y + h (1 - gamma) K1 + hg f(Y2), K1 = (Y1 - y) / hg exactly (no rhs call)
    ihg = 1.0 / hg
    for k in range(nx):
        K1[k] = (Y1[k] - y[k]) * ihg
        base[k] = y[k] + h * (1.0 - GAMMA) * K1[k]
        Y2[k] = y[k] + h * K1[k]  # explicit-Euler guess
    if not _newton(rhs, P, D, aug, t2, Y2, base, hg, u2, act, na, mat, vec, piv, ws, tol2, maxit, False, False):
        if not _fresh_lu(rhs, P, D, aug, t2, Y1, u2, hg, act, na, mat, vec, piv, ws):
            return False
        for k in range(nx):
            Y2[k] = y[k] + h * K1[k]
        if not _newton(rhs, P, D, aug, t2, Y2, base, hg, u2, act, na, mat, vec, piv, ws, tol2, maxit, True, False):
            return False
    etol = cnt[C_ETOL]
    if etol > 0.0:
        e2 = _local_error2(Y2, base, K1, hg, act, na, mat, vec, piv)
        if cnt[C_DEPTH] < ERR_MAX_DEPTH and e2 > etol * etol:
            cnt[C_EREJ] += 1.0
            cnt[C_ESAMPLE] = 1.0
            return False
        if e2 > cnt[C_EMAX]:
            cnt[C_EMAX] = e2
    for k in range(nx):
        y[k] = Y2[k]
    return True


@njit(cache=True, error_model="numpy", _nrt=False)
def _local_error2(Y2, base, K1, hg, act, na, mat, vec, piv):
    """Mean square of the filtered local error estimate (I - hg J)^-1 hg (K2 - K1), in absolute tolerances.
    hg K2 = Y2 - base (stage 2's own equation): no rhs call."""
    r = vec[R_R]
    isc = vec[R_ISC]
    for a in range(na):
        ia = act[a]
        r[a] = (Y2[ia] - base[ia]) - hg * K1[ia]
    _lu_solve(mat[1], r, na, piv)
    err = 0.0
    for a in range(na):
        e = r[a] * isc[act[a]]
        err += e * e
    return err / max(na, 1)


@njit(cache=True, error_model="numpy", _nrt=False)
def _interp_inputs(u0, u1, frac, out):
    for k in range(u0.shape[0]):
        out[k] = u0[k] + (u1[k] - u0[k]) * frac


@njit(cache=True, error_model="numpy", _nrt=False)
def _advance(
    rhs, scales, check, P, D, aug, y, t0, dt, u0, u1, nsub, max_halvings, mat, vec, act, na, piv, ws, tol, maxit
):
    """Integrate over one sample interval [t0, t0 + dt]: fixed sub-steps (_advance_fixed), or, with the local-
    error test on and one sub-step configured, as many halvings as the last sample needed. A sample whose steps
    were rejected by the test makes the next one start at the level that passed; a sample whose largest error
    estimate is below 1/sqrt(ERR_COARSEN) of the tolerance (a step twice as long would pass with a margin: the
    estimate is O(h^2)) lets the next one start a level coarser. So a fast transient costs refined steps only
    while it lasts."""
    cnt = vec[R_CNT]
    etol = cnt[C_ETOL]
    adaptive = etol > 0.0 and nsub == 1
    n, mh = nsub, max_halvings
    nxt = cnt[C_NEXT]
    if adaptive:
        cnt[C_EMAX] = 0.0
        cnt[C_DMAX] = 0.0
        cnt[C_ESAMPLE] = 0.0
        n = max(int(nxt), 1)  # sub-steps of 1/n at halving depth log2(n)
        mh = max(max_halvings, ERR_MAX_DEPTH) if n > 1 else max_halvings
    st = _advance_fixed(
        rhs,
        scales,
        check,
        P,
        D,
        aug,
        y,
        t0,
        dt,
        u0,
        u1,
        n,
        mh,
        mat,
        vec,
        act,
        na,
        piv,
        ws,
        tol,
        maxit,
        math.log2(n) if adaptive else 0.0,
    )
    if adaptive and st == OK:
        if cnt[C_ESAMPLE] > 0.5:
            cnt[C_NEXT] = 2.0 ** min(cnt[C_DMAX], ERR_MAX_DEPTH)
        elif nxt > 1.0 and ERR_COARSEN * cnt[C_EMAX] < etol * etol:
            cnt[C_NEXT] = 0.5 * nxt
    return st


@njit(cache=True, error_model="numpy", _nrt=False)
def _advance_fixed(
    rhs, scales, check, P, D, aug, y, t0, dt, u0, u1, nsub, max_halvings, mat, vec, act, na, piv, ws, tol, maxit, d0
):
    """Integrate over one sample interval [t0, t0 + dt] with linearly interpolated inputs.

    nsub equal sub-steps (at halving depth d0: the local-error control's level); a failing sub-step is retried
    as two halves, recursively up to max_halvings (an explicit stack, no recursion). Returns a status code; y is
    updated in place.
    """
    nx = y.shape[0]
    cnt = vec[R_CNT]
    ua = vec[R_UA]
    ysave = vec[R_YSAVE]
    if nsub == 1:  # fast path: one step, halving only on failure
        for k in range(nx):
            ysave[k] = y[k]
        cnt[3] += 1.0
        cnt[C_DEPTH] = 0.0
        _interp_inputs(u0, u1, GAMMA, ua)
        if _sdirk(rhs, scales, P, D, aug, t0, y, dt, ua, u1, mat, vec, act, na, piv, ws, tol, maxit):
            return check(P, D, aug, y)
        cnt[2] += 1.0
        for k in range(nx):
            y[k] = ysave[k]
        if max_halvings <= 0:
            return ERR_NEWTON
        return _advance_stack(
            rhs,
            scales,
            check,
            P,
            D,
            aug,
            y,
            t0,
            dt,
            u0,
            u1,
            2,
            0.5,
            1.0,
            max_halvings,
            mat,
            vec,
            act,
            na,
            piv,
            ws,
            tol,
            maxit,
        )
    return _advance_stack(
        rhs,
        scales,
        check,
        P,
        D,
        aug,
        y,
        t0,
        dt,
        u0,
        u1,
        nsub,
        1.0 / nsub,
        d0,
        max_halvings,
        mat,
        vec,
        act,
        na,
        piv,
        ws,
        tol,
        maxit,
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def _advance_stack(
    rhs,
    scales,
    check,
    P,
    D,
    aug,
    y,
    t0,
    dt,
    u0,
    u1,
    nparts,
    ln0,
    d0,
    max_halvings,
    mat,
    vec,
    act,
    na,
    piv,
    ws,
    tol,
    maxit,
):
    """nparts equal sub-steps of length ln0 (fraction of dt) at depth d0; a failing sub-step is retried as two
    halves, recursively up to max_halvings (an explicit stack)."""
    nx = y.shape[0]
    stack_a = vec[R_SA]
    stack_l = vec[R_SL]
    stack_d = vec[R_SD]
    ysave = vec[R_YSAVE]
    ua = vec[R_UA]
    ub = vec[R_UB]
    cnt = vec[R_CNT]
    cap = stack_a.shape[0]
    top = 0
    for k in range(nparts - 1, -1, -1):
        stack_a[top] = k * ln0
        stack_l[top] = ln0
        stack_d[top] = d0
        top += 1
    while top > 0:
        top -= 1
        a = stack_a[top]
        ln = stack_l[top]
        d = stack_d[top]
        h = ln * dt
        _interp_inputs(u0, u1, a + GAMMA * ln, ua)
        _interp_inputs(u0, u1, a + ln, ub)
        for k in range(nx):
            ysave[k] = y[k]
        cnt[C_DEPTH] = d
        ok = _sdirk(rhs, scales, P, D, aug, t0 + a * dt, y, h, ua, ub, mat, vec, act, na, piv, ws, tol, maxit)
        cnt[3] += 1.0
        if ok:
            st = check(P, D, aug, y)
            if st != OK:
                return st
            if d > cnt[C_DMAX]:
                cnt[C_DMAX] = d
        else:
            cnt[2] += 1.0
            for k in range(nx):
                y[k] = ysave[k]
            if d >= max_halvings or top + 2 > cap:
                return ERR_NEWTON
            # push second half first so the first half runs next
            stack_a[top] = a + 0.5 * ln
            stack_l[top] = 0.5 * ln
            stack_d[top] = d + 1.0
            top += 1
            stack_a[top] = a
            stack_l[top] = 0.5 * ln
            stack_d[top] = d + 1.0
            top += 1
    return OK


# ------------------------------------------------------------------------------------------------
# steady state of a constant input
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _newton_steady(rhs, scales, check, P, D, aug, y, u, mat, vec, act, na, piv, ws, maxit):
    """Newton on f(y) = 0 from y (full Jacobian each iteration). True when the scaled increment fell below
    1e-6 and the result is finite and in the envelope; y updated in place only on success."""
    nx = y.shape[0]
    f = vec[R_F]
    r = vec[R_R]
    isc = vec[R_ISC]
    yt = vec[R_YT]
    J = mat[0]
    M = mat[1]
    for k in range(nx):
        yt[k] = y[k]
    for it in range(maxit):
        rhs(P, D, aug, 0.0, yt, u, f, J, True, ws)
        scales(P, D, aug, yt, isc, ws)
        for a in range(na):
            ia = act[a]
            for b in range(na):
                M[a, b] = -J[ia, act[b]]
            r[a] = f[ia]
        if not _lu_factor(M, na, piv):
            return False
        _lu_solve(M, r, na, piv)
        err = 0.0
        for a in range(na):
            ia = act[a]
            yt[ia] += r[a]
            e = r[a] * isc[ia]
            err += e * e
        if not math.isfinite(err):
            return False
        if err < 1e-12 * na:
            if check(P, D, aug, yt) != OK:
                return False
            for k in range(nx):
                y[k] = yt[k]
            return True
    return False


@njit(cache=True, error_model="numpy", _nrt=False)
def _equilibrate(rhs, scales, active, rest, check, P, D, aug, y, u, mat, vec, act, piv, ws):
    """Steady state for constant input u (the plant reference integrates 30 s from the rest state).

    Fast path: a pseudo-transient from the rest state with steps growing 1.5x from 1 ms (L-stable, so it
    heads to the attracting equilibrium), then Newton on f(y) = 0. Fallback (Newton did not converge): the
    fixed schedule 1 ms for 0.2 s, 20 ms to 2 s, 0.5 s to 30 s (a fixed point of the implicit step is an
    equilibrium). Returns a status code.
    """
    na = active(P, aug, act)
    rest(P, D, aug, u, y, ws)
    t = 0.0
    h = 1.0e-3
    ok = True
    while t < 30.0 - 1e-12:
        st = _advance(rhs, scales, check, P, D, aug, y, 0.0, h, u, u, 1, 10, mat, vec, act, na, piv, ws, 1e-3, 12)
        if st != OK:
            ok = False
            break
        t += h
        h = min(1.5 * h, 5.0)
    if ok and _newton_steady(rhs, scales, check, P, D, aug, y, u, mat, vec, act, na, piv, ws, 30):
        return OK
    # fallback: the fixed schedule from the rest state
    rest(P, D, aug, u, y, ws)
    t = 0.0
    sched_h = (1.0e-3, 2.0e-2, 5.0e-1)
    sched_t = (0.2, 2.0, 30.0)
    for j in range(3):
        h = sched_h[j]
        while t < sched_t[j] - 1e-12:
            st = _advance(rhs, scales, check, P, D, aug, y, 0.0, h, u, u, 1, 10, mat, vec, act, na, piv, ws, 1e-3, 12)
            if st != OK:
                return st
            t += h
    return OK


@njit(cache=True, error_model="numpy")
def _scratch(nx, nin, npar, naug):
    w = max(nx, MIN_STACK, nin, 4)
    mat = np.zeros((2, w, w))
    vec = np.zeros((NVEC, w))
    key = np.zeros(npar + naug + 1)
    act = np.zeros(max(nx, 1), dtype=np.int64)
    piv = np.zeros(piv_size(nx), dtype=np.int64)
    return mat, vec, key, act, piv


@njit(cache=True, error_model="numpy", _nrt=False)
def _simulate(
    derive,
    rhs,
    outputs,
    scales,
    active,
    rest,
    check,
    P,
    aug,
    t,
    U,
    nsub,
    max_halvings,
    tol,
    maxit,
    out,
    y,
    mat,
    vec,
    key,
    D,
    ws,
    act,
    piv,
):
    n = t.shape[0]
    _derived(derive, P, aug, key, D, ws)
    st = _equilibrate(rhs, scales, active, rest, check, P, D, aug, y, U[0], mat, vec, act, piv, ws)
    if st != OK:
        return st, 0
    na = active(P, aug, act)
    outputs(P, D, aug, t[0], y, U[0], out, 0, ws)
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        st = _advance(
            rhs,
            scales,
            check,
            P,
            D,
            aug,
            y,
            t[k],
            dt,
            U[k],
            U[k + 1],
            nsub,
            max_halvings,
            mat,
            vec,
            act,
            na,
            piv,
            ws,
            tol,
            maxit,
        )
        if st != OK:
            return st, k
        outputs(P, D, aug, t[k + 1], y, U[k + 1], out, k + 1, ws)
    return OK, -1


# ------------------------------------------------------------------------------------------------
# entry points (explicit signatures: compiled and cached once for every plant)
# ------------------------------------------------------------------------------------------------
_B = types.boolean
_F = types.float64
_I8 = types.int64
_T3 = types.float64[:, :, ::1]


@njit(types.int64(_I, _V, _V, _V, _V, _T3, _M, _V, _V, _V, _I, _I), cache=True, error_model="numpy")
def equilibrate_kernel(fa, P, aug, y, u, mat, vec, key, D, ws, act, piv):
    """Steady state of constant input u into y; returns a status code."""
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    _derived(derive, P, aug, key, D, ws)
    return _equilibrate(rhs, scales, active, rest, check, P, D, aug, y, u, mat, vec, act, piv, ws)


@njit(
    types.UniTuple(types.int64, 2)(_I, _V, _V, _V, _M, _I8, _I8, _F, _I8, _I8, _F, _M, _V, _V, _V),
    cache=True,
    error_model="numpy",
)
def simulate_kernel(fa, P, aug, t, U, nsub, max_halvings, tol, maxit, reuse, etol, out, y_final, D, ws):
    """Offline simulation over a whole log: out[:, k] at every time stamp t[k], inputs U[k, :].

    Starts in steady state for U[0]. Returns (status, sample index of a failure or -1); y_final holds the
    last state (the failing one on failure). D and ws are the plant's derived-constant and scratch vectors.
    reuse = 1: keep a step's Jacobian/LU for the next steps while Newton converges with it. etol > 0: the
    local-error test (see the module docstring).
    """
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    mat, vec, key, act, piv = _scratch(y_final.shape[0], U.shape[1], P.shape[0], aug.shape[0])
    vec[R_CNT, C_REUSE] = reuse
    vec[R_CNT, C_ETOL] = etol
    return _simulate(
        derive,
        rhs,
        outputs,
        scales,
        active,
        rest,
        check,
        P,
        aug,
        t,
        U,
        nsub,
        max_halvings,
        tol,
        maxit,
        out,
        y_final,
        mat,
        vec,
        key,
        D,
        ws,
        act,
        piv,
    )


@njit(
    types.void(_I, _M, _M, _V, _M, _I, _I, _I8, _I8, _I8, _I8, _I8, _I8, _F, _I8, _I8, _F, _I, _T3, _I),
    cache=True,
    parallel=True,
    nogil=True,  # fits run side by side on threads (analysis.batchsim.map_fits)
    error_model="numpy",
)
def simulate_batch_kernel(
    fa,
    Pb,
    augb,
    t_all,
    U_all,
    offsets,
    job_log,
    nx,
    nout,
    nd,
    nws,
    nsub,
    max_halvings,
    tol,
    maxit,
    reuse,
    etol,
    sel,
    out_sel,
    status,
):
    """Many (parameter set, log) jobs in parallel: job j uses Pb[j], augb[j] and log job_log[j], whose samples
    are t_all[offsets[l]:offsets[l+1]] (inputs U_all rows alike); the outputs `sel` go to out_sel[j, :, :len].
    status[2 j] = code, status[2 j + 1] = failing sample index or -1."""
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    nj = Pb.shape[0]
    for j in prange(nj):
        lg = job_log[j]
        a = offsets[lg]
        b = offsets[lg + 1]
        n = b - a
        out = np.zeros((nout, n))
        yf = np.zeros(nx)
        D = np.zeros(max(nd, 1))
        ws = np.zeros(max(nws, 1))
        mat, vec, key, act, piv = _scratch(nx, U_all.shape[1], Pb.shape[1], augb.shape[1])
        vec[R_CNT, C_REUSE] = reuse
        vec[R_CNT, C_ETOL] = etol
        st, idx = _simulate(
            derive,
            rhs,
            outputs,
            scales,
            active,
            rest,
            check,
            Pb[j],
            augb[j],
            t_all[a:b],
            U_all[a:b],
            nsub,
            max_halvings,
            tol,
            maxit,
            out,
            yf,
            mat,
            vec,
            key,
            D,
            ws,
            act,
            piv,
        )
        status[2 * j] = st
        status[2 * j + 1] = idx
        for s in range(sel.shape[0]):
            for k in range(n):
                out_sel[j, s, k] = out[sel[s], k]


@njit(inline="always")
def _stepper_views(iw, w):
    P = w[iw[H_P] : iw[H_P] + iw[H_NP]]
    aug = w[iw[H_AUG] : iw[H_AUG] + iw[H_NAUG]]
    y = w[iw[H_Y] : iw[H_Y] + iw[H_NX]]
    u0 = w[iw[H_U0] : iw[H_U0] + iw[H_NIN]]
    u1 = w[iw[H_U1] : iw[H_U1] + iw[H_NIN]]
    n = iw[H_W]
    mat = w[iw[H_MAT] : iw[H_MAT] + 2 * n * n].reshape((2, n, n))
    vec = w[iw[H_VEC] : iw[H_VEC] + NVEC * n].reshape((NVEC, n))
    key = w[iw[H_KEY] : iw[H_KEY] + iw[H_NKEY]]
    D = w[iw[H_D] : iw[H_D] + iw[H_ND]]
    ws = w[iw[H_WS] : iw[H_WS] + iw[H_NWS]]
    out = w[iw[H_OUT] : iw[H_OUT] + iw[H_NOUT]].reshape((iw[H_NOUT], 1))
    act = iw[iw[H_ACT] : iw[H_ACT] + iw[H_NX]]
    piv = iw[iw[H_PIV] :]  # to the end: the pivots and the factors' sparsity (piv_size)
    return P, aug, y, u0, u1, mat, vec, key, D, ws, out, act, piv


@njit(types.int64(_I, _V, _F, _F), cache=True, error_model="numpy")
def step_kernel(fa, w, t0, dt):
    """The real-time step on one Buffers memory (fa = Buffers.iw, whose head is the function table): advance
    y from t0 by dt with the inputs ramped from u0 to u1, write the outputs, then u0 = u1."""
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    P, aug, y, u0, u1, mat, vec, key, D, ws, out, act, piv = _stepper_views(fa, w)
    _derived(derive, P, aug, key, D, ws)
    na = active(P, aug, act)
    st = _advance(
        rhs,
        scales,
        check,
        P,
        D,
        aug,
        y,
        t0,
        dt,
        u0,
        u1,
        fa[H_NSUB],
        fa[H_MH],
        mat,
        vec,
        act,
        na,
        piv,
        ws,
        w[0],
        fa[H_MAXIT],
    )
    if st == OK:
        outputs(P, D, aug, t0 + dt, y, u1, out, 0, ws)
        for i in range(u0.shape[0]):
            u0[i] = u1[i]
    return st


# ---- single evaluations (linearisation, reference solver, tests) ----
@njit(types.void(_I, _V, _V, _F, _V, _V, _V, _M, _V, _V), cache=True, error_model="numpy")
def rhs_eval(fa, P, aug, t, y, u, f, J, D, ws):
    """f and J at (t, y, u) (derives D itself)."""
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    derive(P, aug, D)
    rhs(P, D, aug, t, y, u, f, J, True, ws)


@njit(types.void(_I, _V, _V, _F, _V, _V, _M, _I8, _V, _V), cache=True, error_model="numpy")
def outputs_eval(fa, P, aug, t, y, u, out, k, D, ws):
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    derive(P, aug, D)
    outputs(P, D, aug, t, y, u, out, k, ws)


@njit(types.int64(_I, _V, _V, _V, _V, _I), cache=True, error_model="numpy")
def derive_eval(fa, P, aug, D, ws, act):
    """D for (P, aug) and the number of active states (their indices into act)."""
    derive, rhs, outputs, scales, active, rest, check = _functions(fa)
    derive(P, aug, D)
    return active(P, aug, act)
