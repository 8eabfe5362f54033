/*
 * The batched leg kinematics of planners.leg_batch.LegBatch, compiled: the Newton iterations of
 * its IK, the chains' pose and the legs' rates, for every chain LegBatch.build accepts (revolute
 * joints about their own x, y or z axis hanging from a level base, R0 = I, the foot frame on the
 * last joint).
 *
 * newton(): for each of K (sample, leg) pairs, one after the other, the iteration of
 * LegBatch._newton_numpy (the reference, and the fallback where this module is not built):
 *   pose of q (the chain product, below), task error e = target - foot (then, for a level sole,
 *   z_sole x e_z's x and y), the Newton step J dq = e by LU with partial pivoting (the first
 *   largest pivot, as LAPACK's dgetf2), the step limited to step_max per joint.
 * Plain: stop at the first iterate with max|e| < tol (before its step). Polished: every iterate
 * steps, the first below tol for the last time (LegBatch.solve's "polished solves").
 * A pair whose LU meets an exactly zero pivot, or whose step is beyond 1e6 rad or not finite,
 * stops before that step with status 2: the caller continues it in numpy, whose step there is
 * lstsq's (LegBatch._steps). Status 0: converged (plain) or polished; 1: the iterations spent.
 * iters counts the steps taken.
 *
 * pose(): the chain product of K pairs (LegBatch._pose_plain, and LegBatch._pose_general for
 * joints with a rotated placement): joint origins P (K,n,3) and axes Z (K,n,3), the foot's
 * position (K,3), the last joint's rotation R (K,3,3) and the task Jacobian J (K,r,n).
 *
 * rates(): LegBatch.rates' solves for K pairs, from their pose (P, Z, foot, J):
 * qd = J^-1 task_v, the foot's acceleration drift at qd (LegBatch._drift), then
 * qdd = J^-1 (task_a - drift), one LU per pair; status 1 where a pivot is exactly zero (the
 * caller then takes numpy's solve, which raises).
 *
 * Arguments are C-contiguous buffers (the callers in leg_batch.py make them; here only their
 * byte sizes, the leg indices and the axes are checked):
 *   the chains (the first arguments of newton() and pose(), in this order): base (K,3) [m],
 *            c0 (3,) [m], tp (L,n,3) [m], tf (L,3) [m] float64, Rp (L,n,3,3) float64 (the
 *            joints' placement rotations), placed (L,n) uint8 (1: Rp is not the identity),
 *            leg (K,) int64 (each in [0, L)), axes (L,n) int64 (each 0, 1 or 2: RX, RY, RZ)
 *   float64  target (K,3) [m], rfz (L,3) (the foot frame's z axis in the last joint's frame),
 *            task_v (K,r) [m/s], task_a (K,r) [m/s^2], P, Z, foot, J as pose() writes them
 *   out      q (K,n) float64 (in: the starting joint angles [rad]), iters (K,) int64,
 *            status (K,) uint8; pose(): P, Z, foot, R, J; rates(): qd, qdd (K,n), status
 *   scalars  r (task rows: 3, point foot, or 5 = n, level sole), tol, max_iter, step_max, polish
 * Pure arithmetic on those buffers; the GIL is released while it runs.
 *
 * The sums are written in numpy's order of LegBatch._pose_plain and _drift (no fused
 * multiply-adds: setup.py builds with -ffp-contract=off), but sin and cos are the C library's and
 * the LU is not LAPACK's: the results agree with numpy's to round-off, bitwise on most walks
 * (tests/test_legs_kernel.py).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

#define N_MAX 5 /* joints per leg (LegBatch.build accepts 3 or 5) */

#include "small.h"

typedef struct {
    Py_ssize_t K, n, L;
    int r;
    const double *base, *target, *c0, *tp, *tf, *rfz, *Rp;
    const int64_t *leg, *axes;
    const uint8_t *placed;
    double *q;
    int64_t *iters;
    uint8_t *status;
    double tol, step_max;
    int max_iter, polish;
} Batch;

/* max |x_i| of n values, NaN when one is NaN (numpy's max; C's fmax would drop it). */
static double max_abs(const double *x, int n) {
    double m = 0.0;
    for (int i = 0; i < n; ++i) {
        double a = fabs(x[i]);
        if (isnan(a)) return a;
        if (a > m) m = a;
    }
    return m;
}

/* The chain of pair k at joint angles q (n): joint origins P, axes Z, the foot, the last joint's
 * rotation by its columns cols[c][a] (row a of column c), in LegBatch._pose_plain's order. A joint
 * with a rotated placement (placed) first turns the frame by it, as LegBatch._pose_general does;
 * a joint with an identity placement skips that product (exact: R I = R). */
static void chain(const Batch *b, Py_ssize_t k, const double *q, double P[][3], double Z[][3],
                  double foot[3], double cols[3][3]) {
    const int n = (int)b->n;
    const int64_t leg = b->leg[k];
    const double *tp = b->tp + leg * b->n * 3, *Rp = b->Rp + leg * b->n * 9;
    const int64_t *axes = b->axes + leg * b->n;
    const uint8_t *placed = b->placed + leg * b->n;
    double t[3];
    for (int c = 0; c < 3; ++c)
        for (int a = 0; a < 3; ++a) cols[c][a] = c == a ? 1.0 : 0.0;
    for (int a = 0; a < 3; ++a) t[a] = (b->base[k * 3 + a] + b->c0[a]) + tp[a];
    for (int j = 0; j < n; ++j) {
        if (j) {
            const double *tk = tp + j * 3;
            for (int a = 0; a < 3; ++a)
                t[a] = t[a] + ((cols[0][a] * tk[0] + cols[1][a] * tk[1]) + cols[2][a] * tk[2]);
        }
        if (placed[j]) { /* R = R Rp: column c of the product is sum_e R[:, e] Rp[e][c] */
            const double *M = Rp + j * 9;
            double turned[3][3];
            for (int c = 0; c < 3; ++c)
                for (int a = 0; a < 3; ++a)
                    turned[c][a] = (cols[0][a] * M[0 * 3 + c] + cols[1][a] * M[1 * 3 + c]) +
                                   cols[2][a] * M[2 * 3 + c];
            memcpy(cols, turned, sizeof turned);
        }
        const int i = (int)axes[j], jj = (i + 1) % 3, m = (i + 2) % 3;
        const double c = cos(q[j]), s = sin(q[j]);
        for (int a = 0; a < 3; ++a) {
            Z[j][a] = cols[i][a];
            const double cj = cols[jj][a], cm = cols[m][a];
            cols[jj][a] = c * cj + s * cm;
            cols[m][a] = c * cm - s * cj;
            P[j][a] = t[a];
        }
    }
    const double *tf = b->tf + leg * 3;
    for (int a = 0; a < 3; ++a)
        foot[a] = t[a] + ((cols[0][a] * tf[0] + cols[1][a] * tf[1]) + cols[2][a] * tf[2]);
}

/* The task Jacobian J (r x n, row-major): z_j x (foot - p_j), then z_j's x and y (level sole). */
static void jacobian(int n, int r, double P[][3], double Z[][3], const double foot[3], double *J) {
    for (int j = 0; j < n; ++j) {
        const double dx = foot[0] - P[j][0], dy = foot[1] - P[j][1], dz = foot[2] - P[j][2];
        J[0 * n + j] = Z[j][1] * dz - Z[j][2] * dy;
        J[1 * n + j] = Z[j][2] * dx - Z[j][0] * dz;
        J[2 * n + j] = Z[j][0] * dy - Z[j][1] * dx;
        if (r == 5) {
            J[3 * n + j] = Z[j][0];
            J[4 * n + j] = Z[j][1];
        }
    }
}

/* The task error e (r) and the task Jacobian J (r x n, row-major) of pair k at its q. */
static void pose_error(const Batch *b, Py_ssize_t k, double *e, double *J) {
    double P[N_MAX][3], Z[N_MAX][3], foot[3], cols[3][3];
    chain(b, k, b->q + k * b->n, P, Z, foot, cols);
    jacobian((int)b->n, b->r, P, Z, foot, J);
    for (int a = 0; a < 3; ++a) e[a] = b->target[k * 3 + a] - foot[a];
    if (b->r == 5) {
        const double *rz = b->rfz + b->leg[k] * 3; /* the sole's z axis: R @ Rf[:, 2] */
        double zs[2];
        for (int a = 0; a < 2; ++a)
            zs[a] = (cols[0][a] * rz[0] + cols[1][a] * rz[1]) + cols[2][a] * rz[2];
        e[3] = zs[1];
        e[4] = -zs[0];
    }
}

static void solve_pair(const Batch *b, Py_ssize_t k) {
    const int n = (int)b->n;
    double e[N_MAX], J[N_MAX * N_MAX];
    double *q = b->q + k * b->n;
    int steps = 0;
    uint8_t status = 1;
    while (steps < b->max_iter) {
        pose_error(b, k, e, J);
        const int below = !(max_abs(e, b->r) >= b->tol);
        if (below && !b->polish) {
            status = 0;
            break;
        }
        if (lu_solve(J, e, n)) {
            status = 2;
            break;
        }
        const double step = max_abs(e, n);
        if (!(step <= 1e6)) {
            status = 2;
            break;
        }
        if (step > b->step_max) {
            const double f = b->step_max / step;
            for (int j = 0; j < n; ++j) e[j] *= f;
        }
        for (int j = 0; j < n; ++j) q[j] += e[j];
        ++steps;
        if (below) { /* polished: the step from the first iterate below tol was the last */
            status = 0;
            break;
        }
    }
    b->iters[k] = steps;
    b->status[k] = status;
}

/* c = a x b, numpy's leg_batch.cross order. */
static void cross3(const double a[3], const double b[3], double c[3]) {
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

/* LegBatch._drift of one pair: the foot's classical acceleration (acc) and angular
 * acceleration (alpha) at joint rates qd and zero joint accelerations, in numpy's order. */
static void drift(int n, const double *P, const double *Z, const double *foot, const double *qd,
                  double acc[3], double alpha[3]) {
    double w[3] = {0.0, 0.0, 0.0}, wz[3], d[3], c1[3], c2[3], c3[3];
    for (int a = 0; a < 3; ++a) acc[a] = alpha[a] = 0.0;
    for (int k = 0; k < n; ++k) {
        for (int a = 0; a < 3; ++a) wz[a] = qd[k] * Z[k * 3 + a];
        if (k) {
            for (int a = 0; a < 3; ++a) d[a] = P[k * 3 + a] - P[(k - 1) * 3 + a];
            cross3(alpha, d, c1);
            cross3(w, d, c2);
            cross3(w, c2, c3);
            for (int a = 0; a < 3; ++a) acc[a] = (acc[a] + c1[a]) + c3[a];
            cross3(w, wz, c1);
            for (int a = 0; a < 3; ++a) alpha[a] = alpha[a] + c1[a];
        }
        for (int a = 0; a < 3; ++a) w[a] = w[a] + wz[a];
    }
    for (int a = 0; a < 3; ++a) d[a] = foot[a] - P[(n - 1) * 3 + a];
    cross3(alpha, d, c1);
    cross3(w, d, c2);
    cross3(w, c2, c3);
    for (int a = 0; a < 3; ++a) acc[a] = (acc[a] + c1[a]) + c3[a];
}

/* qd = J^-1 task_v, then qdd = J^-1 (task_a - drift(qd)) of one pair; 1 on a zero pivot. */
static int rates_pair(int n, int r, const double *P, const double *Z, const double *foot,
                      const double *J, const double *task_v, const double *task_a, double *qd,
                      double *qdd) {
    double A[N_MAX * N_MAX], acc[3], alpha[3];
    memcpy(A, J, sizeof(double) * (size_t)(n * n));
    for (int i = 0; i < r; ++i) qd[i] = task_v[i];
    if (lu_solve(A, qd, n)) return 1;
    drift(n, P, Z, foot, qd, acc, alpha);
    for (int i = 0; i < 3; ++i) qdd[i] = task_a[i] - acc[i];
    if (r == 5) {
        qdd[3] = task_a[3] - alpha[0];
        qdd[4] = task_a[4] - alpha[1];
    }
    memcpy(A, J, sizeof(double) * (size_t)(n * n));
    return lu_solve(A, qdd, n);
}

/* The buffers of a call's arguments (o[0..count)), those from first_out on writable; returns
 * how many were got (count when all were; the caller releases them). */
static int get_all(PyObject *const *o, Py_buffer *v, int count, const Py_ssize_t *items,
                   const Py_ssize_t *sizes, int first_out, const char *func,
                   const char *const *names) {
    int got = 0;
    while (got < count &&
           get(o[got], &v[got], items[got], sizes[got], got >= first_out, func, names[got]) == 0)
        ++got;
    return got;
}

static void release_all(Py_buffer *v, int got) {
    for (int i = 0; i < got; ++i) PyBuffer_Release(&v[i]);
}

/* The chains' constants, the first N_CHAIN arguments of newton() and pose(): base (K,3), c0 (3,),
 * tp (L,n,3), tf (L,3), Rp (L,n,3,3), placed (L,n) uint8, leg (K,) int64, axes (L,n) int64. */
#define N_CHAIN 8

static void chain_items(Py_ssize_t K, Py_ssize_t n, Py_ssize_t L, Py_ssize_t *items,
                        Py_ssize_t *sizes) {
    const Py_ssize_t it[N_CHAIN] = {K * 3, 3, L * n * 3, L * 3, L * n * 9, L * n, K, L * n};
    const Py_ssize_t sz[N_CHAIN] = {8, 8, 8, 8, 8, 1, 8, 8};
    memcpy(items, it, sizeof it);
    memcpy(sizes, sz, sizeof sz);
}

/* A Batch on the chains' constants v[0..N_CHAIN); 0 with ValueError where a leg index is not in
 * [0, L) or an axis not in {0, 1, 2}. */
static int chain_batch(const char *func, Py_ssize_t K, Py_ssize_t n, Py_ssize_t L, int r,
                       const Py_buffer *v, Batch *b) {
    const int64_t *leg = v[6].buf, *axes = v[7].buf;
    int ok = 1;
    for (Py_ssize_t k = 0; k < K && ok; ++k) ok = leg[k] >= 0 && leg[k] < L;
    for (Py_ssize_t j = 0; j < L * n && ok; ++j) ok = axes[j] >= 0 && axes[j] <= 2;
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s: leg indices must be in [0, L) and axes in {0, 1, 2}",
                     func);
        return 0;
    }
    memset(b, 0, sizeof *b);
    b->K = K;
    b->n = n;
    b->L = L;
    b->r = r;
    b->base = v[0].buf;
    b->c0 = v[1].buf;
    b->tp = v[2].buf;
    b->tf = v[3].buf;
    b->Rp = v[4].buf;
    b->placed = v[5].buf;
    b->leg = leg;
    b->axes = axes;
    return 1;
}

/* 1 for sizes n = r = 3 or 5 and K >= 0, L >= 1; else ValueError and 0. */
static int check_sizes(const char *func, Py_ssize_t K, Py_ssize_t n, Py_ssize_t L, int r) {
    if (K < 0 || L < 1 || !((n == 3 && r == 3) || (n == 5 && r == 5))) {
        PyErr_Format(PyExc_ValueError, "%s: sizes must be K >= 0, L >= 1, n = r = 3 or 5", func);
        return 0;
    }
    return 1;
}

#define N_NEWTON (N_CHAIN + 5)

static PyObject *newton_py(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t K, n, L;
    int r, max_iter, polish;
    double tol, step_max;
    PyObject *o[N_NEWTON];
    if (!PyArg_ParseTuple(args, "nnniOOOOOOOOOOOOOdidp", &K, &n, &L, &r, &o[0], &o[1], &o[2],
                          &o[3], &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11],
                          &o[12], &tol, &max_iter, &step_max, &polish))
        return NULL;
    if (!check_sizes("newton", K, n, L, r)) return NULL;
    if (max_iter < 0) {
        PyErr_SetString(PyExc_ValueError, "newton: max_iter must be >= 0");
        return NULL;
    }
    static const char *const names[N_NEWTON] = {"base", "c0",     "tp",  "tf", "Rp",
                                                "placed", "leg",  "axes", "target", "rfz",
                                                "q",    "iters", "status"};
    Py_ssize_t items[N_NEWTON], sizes[N_NEWTON];
    chain_items(K, n, L, items, sizes);
    const Py_ssize_t it[] = {K * 3, L * 3, K * n, K, K}, sz[] = {8, 8, 8, 8, 1};
    memcpy(items + N_CHAIN, it, sizeof it);
    memcpy(sizes + N_CHAIN, sz, sizeof sz);
    Py_buffer v[N_NEWTON];
    const int got = get_all(o, v, N_NEWTON, items, sizes, N_CHAIN + 2, "newton", names);
    PyObject *result = NULL;
    Batch b;
    if (got == N_NEWTON && chain_batch("newton", K, n, L, r, v, &b)) {
        b.target = v[8].buf;
        b.rfz = v[9].buf;
        b.q = v[10].buf;
        b.iters = v[11].buf;
        b.status = v[12].buf;
        b.tol = tol;
        b.step_max = step_max;
        b.max_iter = max_iter;
        b.polish = polish;
        Py_BEGIN_ALLOW_THREADS;
        for (Py_ssize_t k = 0; k < K; ++k) solve_pair(&b, k);
        Py_END_ALLOW_THREADS;
        Py_INCREF(Py_None);
        result = Py_None;
    }
    release_all(v, got);
    return result;
}

#define N_POSE (N_CHAIN + 6)

static PyObject *pose_py(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t K, n, L;
    int r;
    PyObject *o[N_POSE];
    if (!PyArg_ParseTuple(args, "nnniOOOOOOOOOOOOOO", &K, &n, &L, &r, &o[0], &o[1], &o[2],
                          &o[3], &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11],
                          &o[12], &o[13]))
        return NULL;
    if (!check_sizes("pose", K, n, L, r)) return NULL;
    static const char *const names[N_POSE] = {"base", "c0", "tp", "tf",   "Rp", "placed", "leg",
                                              "axes", "q",  "P",  "Z",    "foot", "R",    "J"};
    Py_ssize_t items[N_POSE], sizes[N_POSE];
    chain_items(K, n, L, items, sizes);
    const Py_ssize_t it[] = {K * n, K * n * 3, K * n * 3, K * 3, K * 9, K * r * n};
    const Py_ssize_t sz[] = {8, 8, 8, 8, 8, 8};
    memcpy(items + N_CHAIN, it, sizeof it);
    memcpy(sizes + N_CHAIN, sz, sizeof sz);
    Py_buffer v[N_POSE];
    const int got = get_all(o, v, N_POSE, items, sizes, N_CHAIN + 1, "pose", names);
    PyObject *result = NULL;
    Batch b;
    if (got == N_POSE && chain_batch("pose", K, n, L, r, v, &b)) {
        const double *q = v[8].buf;
        double *P = v[9].buf, *Z = v[10].buf, *foot = v[11].buf, *R = v[12].buf,
               *J = v[13].buf;
        Py_BEGIN_ALLOW_THREADS;
        for (Py_ssize_t k = 0; k < K; ++k) {
            double Pk[N_MAX][3], Zk[N_MAX][3], cols[3][3];
            chain(&b, k, q + k * n, Pk, Zk, foot + k * 3, cols);
            jacobian((int)n, r, Pk, Zk, foot + k * 3, J + k * r * n);
            memcpy(P + k * n * 3, Pk, sizeof(double) * (size_t)(n * 3));
            memcpy(Z + k * n * 3, Zk, sizeof(double) * (size_t)(n * 3));
            for (int a = 0; a < 3; ++a)
                for (int c = 0; c < 3; ++c) R[k * 9 + a * 3 + c] = cols[c][a];
        }
        Py_END_ALLOW_THREADS;
        Py_INCREF(Py_None);
        result = Py_None;
    }
    release_all(v, got);
    return result;
}

#define N_RATES 9

static PyObject *rates_py(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t K, n;
    int r;
    PyObject *o[N_RATES];
    if (!PyArg_ParseTuple(args, "nniOOOOOOOOO", &K, &n, &r, &o[0], &o[1], &o[2], &o[3], &o[4],
                          &o[5], &o[6], &o[7], &o[8]))
        return NULL;
    if (!check_sizes("rates", K, n, 1, r)) return NULL;
    static const char *const names[N_RATES] = {"P",      "Z",  "foot", "J",     "task_v",
                                               "task_a", "qd", "qdd",  "status"};
    const Py_ssize_t items[N_RATES] = {K * n * 3, K * n * 3, K * 3, K * r * n, K * r,
                                       K * r,     K * n,     K * n, K};
    const Py_ssize_t sizes[N_RATES] = {8, 8, 8, 8, 8, 8, 8, 8, 1};
    Py_buffer v[N_RATES];
    const int got = get_all(o, v, N_RATES, items, sizes, 6, "rates", names);
    PyObject *result = NULL;
    if (got == N_RATES) {
        const double *P = v[0].buf, *Z = v[1].buf, *foot = v[2].buf, *J = v[3].buf,
                     *tv = v[4].buf, *ta = v[5].buf;
        double *qd = v[6].buf, *qdd = v[7].buf;
        uint8_t *status = v[8].buf;
        Py_BEGIN_ALLOW_THREADS;
        for (Py_ssize_t k = 0; k < K; ++k)
            status[k] = (uint8_t)rates_pair((int)n, r, P + k * n * 3, Z + k * n * 3, foot + k * 3,
                                            J + k * r * n, tv + k * r, ta + k * r, qd + k * n,
                                            qdd + k * n);
        Py_END_ALLOW_THREADS;
        Py_INCREF(Py_None);
        result = Py_None;
    }
    release_all(v, got);
    return result;
}

static PyMethodDef methods[] = {
    {"newton", newton_py, METH_VARARGS,
     "newton(K, n, L, r, base, c0, tp, tf, Rp, placed, leg, axes, target, rfz, q, iters, status, "
     "tol, max_iter, step_max, polish): the leg IK's Newton iterations of K (sample, leg) pairs, "
     "in place (see planners.leg_batch.LegBatch.solve)."},
    {"pose", pose_py, METH_VARARGS,
     "pose(K, n, L, r, base, c0, tp, tf, Rp, placed, leg, axes, q, P, Z, foot, R, J): the chains' "
     "pose of K pairs, into P, Z, foot, R, J (see planners.leg_batch.LegBatch._pose)."},
    {"rates", rates_py, METH_VARARGS,
     "rates(K, n, r, P, Z, foot, J, task_v, task_a, qd, qdd, status): the joint rates of K "
     "pairs from their pose, in place (see planners.leg_batch.LegBatch.rates)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_legs",
                                    "The compiled leg kinematics of the batched leg IK: Newton iterations, pose, rates.", -1,
                                    methods, NULL, NULL, NULL, NULL};

/* The interface's version: leg_batch.py uses the module only when it has the version it was
 * written for (an editable install keeps a module built from an older _legs.c until it is
 * rebuilt). Raise it with every change of the functions' arguments or meaning. */
#define INTERFACE_VERSION 4

PyMODINIT_FUNC PyInit__legs(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod != NULL && PyModule_AddIntConstant(mod, "INTERFACE_VERSION", INTERFACE_VERSION) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
