/*
 * The rounds of the batched primal active set of quadruped_dyn.solvers.wrench, compiled.
 *
 * One function, rounds(): for each of B problems
 *     min 1/2 x'Hx + g'x  s.t.  Aeq x = beq,  D x <= e
 * it runs the active-set rounds of wrench._rounds_numpy (the reference, and the
 * fallback where this module is not built) one problem after the other, with the same decisions:
 * add the most violated row (the first of the largest relative violation), or drop the active row
 * of most negative multiplier (the first of the smallest), re-solve the KKT system of the active
 * set by block elimination on the equality-constrained KKT inverse (P, M, x0, lam0 come from
 * wrench._EqualityKKT.build), verify it by the residual of the full KKT system, and stop when the
 * KKT conditions hold, the set repeats (a cycle), it cannot be held, or max_rounds are spent.
 * The numpy reference does each round for all problems at once (padded to the round's largest
 * active set); its cost there is numpy's per-call overhead, not arithmetic (docs/performance.md).
 *
 * One thing the numpy rounds do not: a problem b with seed[b] >= 0 (an earlier problem of the
 * batch, the same stance set's previous sample) that was settled starts from that problem's final
 * active set (consecutive samples bind the same rows), and from the empty set, exactly as the
 * numpy rounds, where that start does not settle it. A settled problem's x is the QP optimum
 * whatever the start (its KKT conditions are verified), so only the rounds differ; seed -1
 * everywhere gives the numpy rounds' decisions.
 *
 * Arguments are C-contiguous buffers (the caller, wrench._active_set_batch, checks the dtypes
 * and shapes; here only their byte sizes are checked):
 *   float64  P (B,m,m), M (B,nb,m), x0 (B,m), lam0 (B,nb), scale_gb (B,),
 *            H (B,m,m), g (B,m), Aeq (B,nb,m), beq (B,nb), D (B,R,m), e (B,R) (+inf: no bound)
 *   uint8    singular (B,)                                  (K0 exactly singular)
 *   int64    seed (B,)                          (the warm start's problem, or -1: none)
 *   out      x (B,m) float64 (in: the starting iterates), active (B,R) uint8 (the last active
 *            sets), done (B,) uint8, rounds (B,) int64 (warm and cold rounds together)
 *   scalars  tol, max_rounds, kkt_residual, detect_cycles
 * Pure arithmetic on those buffers; the GIL is released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

/* LU with partial pivoting (the first largest |pivot| of the column, as LAPACK's dgetf2) and the
 * solve of A y = b, in place (the row swaps applied to b as they are made); returns 1 when a
 * pivot is exactly zero (LAPACK's info > 0, where numpy.linalg.solve raises). A is n x n,
 * row-major. */
static int lu_solve(double *A, double *b, int n) {
    for (int k = 0; k < n; ++k) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; ++i) {
            double v = fabs(A[i * n + k]);
            if (v > best) {
                best = v;
                p = i;
            }
        }
        if (A[p * n + k] == 0.0) return 1;
        if (p != k) {
            for (int j = 0; j < n; ++j) {
                double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
            double t = b[k];
            b[k] = b[p];
            b[p] = t;
        }
        double inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; ++i) {
            double l = A[i * n + k] * inv;
            A[i * n + k] = l;
            if (l != 0.0) {
                for (int j = k + 1; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
            }
            b[i] -= l * b[k];
        }
    }
    for (int i = n - 1; i >= 0; --i) {
        double s = b[i];
        for (int j = i + 1; j < n; ++j) s -= A[i * n + j] * b[j];
        b[i] = s / A[i * n + i];
    }
    return 0;
}

typedef struct {
    Py_ssize_t B, m, nb, R;
    const double *P, *M, *x0, *lam0, *scale_gb, *H, *g, *Aeq, *beq, *D, *e;
    const uint8_t *singular;
    const int64_t *seed;
    double *x;
    uint8_t *active, *done;
    int64_t *rounds;
    double tol, kkt_residual;
    int max_rounds, detect_cycles;
} Problem;

/* Work buffers of one call, sized for the largest active set (smax rows) and max_rounds. */
typedef struct {
    double *z, *scale_e, *PDt, *S, *r, *xt, *DtZ, *lam, *x_in;
    int *rows;
    uint8_t *seen;
} Work;

/* The KKT solution of problem b's active set (rows[0..s), increasing): x (in xt), the multipliers
 * (in z, 0 off the set); returns 1 when it is not exact (a singular matrix, a non-finite x, a
 * residual of the full KKT system above kkt_residual relative). */
static int kkt_solve(const Problem *pb, Py_ssize_t b, Work *w, int s) {
    const Py_ssize_t m = pb->m, nb = pb->nb, R = pb->R;
    const double *P = pb->P + b * m * m, *M = pb->M + b * nb * m;
    const double *x0 = pb->x0 + b * m, *lam0 = pb->lam0 + b * nb;
    const double *D = pb->D + b * R * m, *e = pb->e + b * R;
    const double *H = pb->H + b * m * m, *g = pb->g + b * m;
    const double *Aeq = pb->Aeq + b * nb * m, *beq = pb->beq + b * nb;
    double *PDt = w->PDt, *S = w->S, *r = w->r, *xt = w->xt, *DtZ = w->DtZ, *lam = w->lam;
    /* PDt (s, m): row j is P D_j' */
    for (int j = 0; j < s; ++j) {
        const double *d = D + (Py_ssize_t)w->rows[j] * m;
        for (Py_ssize_t i = 0; i < m; ++i) {
            const double *Pi = P + i * m;
            double acc = 0.0;
            for (Py_ssize_t k = 0; k < m; ++k) acc += Pi[k] * d[k];
            PDt[j * m + i] = acc;
        }
    }
    double es_max = 0.0;
    for (int i = 0; i < s; ++i) {
        const double *di = D + (Py_ssize_t)w->rows[i] * m;
        for (int j = 0; j < s; ++j) {
            const double *pj = PDt + (Py_ssize_t)j * m;
            double acc = 0.0;
            for (Py_ssize_t k = 0; k < m; ++k) acc += di[k] * pj[k];
            S[i * s + j] = acc;
        }
        double acc = 0.0;
        for (Py_ssize_t k = 0; k < m; ++k) acc += di[k] * x0[k];
        double ei = e[w->rows[i]];
        r[i] = acc - ei;
        if (fabs(ei) > es_max) es_max = fabs(ei);
    }
    int bad = (s > 0) ? lu_solve(S, r, s) : 0; /* r now holds the multipliers z_S */
    if (bad) {
        for (int j = 0; j < s; ++j) r[j] = NAN; /* as the numpy rounds: no solution, x NaN */
    }
    for (Py_ssize_t i = 0; i < m; ++i) {
        double acc = x0[i];
        for (int j = 0; j < s; ++j) acc -= PDt[(Py_ssize_t)j * m + i] * r[j];
        xt[i] = acc;
    }
    for (Py_ssize_t k = 0; k < m; ++k) DtZ[k] = 0.0;
    for (int j = 0; j < s; ++j) {
        const double *d = D + (Py_ssize_t)w->rows[j] * m;
        for (Py_ssize_t k = 0; k < m; ++k) DtZ[k] += d[k] * r[j];
    }
    for (Py_ssize_t n = 0; n < nb; ++n) {
        double acc = 0.0;
        for (Py_ssize_t k = 0; k < m; ++k) acc += M[n * m + k] * DtZ[k];
        lam[n] = lam0[n] - acc;
    }
    /* the residual of [H Aeq' D_S'; Aeq 0 0; D_S 0 0] [x; lam; z_S] = [-g; beq; e_S] */
    double res = 0.0;
    int finite = 1;
    for (Py_ssize_t i = 0; i < m; ++i) {
        if (!isfinite(xt[i])) finite = 0;
        double acc = g[i] + DtZ[i];
        for (Py_ssize_t k = 0; k < m; ++k) acc += H[i * m + k] * xt[k];
        for (Py_ssize_t n = 0; n < nb; ++n) acc += Aeq[n * m + i] * lam[n];
        double a = fabs(acc);
        if (!(a <= res)) res = a; /* NaN propagates */
    }
    for (Py_ssize_t n = 0; n < nb; ++n) {
        double acc = -beq[n];
        for (Py_ssize_t k = 0; k < m; ++k) acc += Aeq[n * m + k] * xt[k];
        double a = fabs(acc);
        if (!(a <= res)) res = a;
    }
    for (int j = 0; j < s; ++j) {
        const double *d = D + (Py_ssize_t)w->rows[j] * m;
        double acc = -e[w->rows[j]];
        for (Py_ssize_t k = 0; k < m; ++k) acc += d[k] * xt[k];
        double a = fabs(acc);
        if (!(a <= res)) res = a;
    }
    double scale = 1.0 + (pb->scale_gb[b] > es_max ? pb->scale_gb[b] : es_max);
    bad |= pb->singular[b] != 0;
    bad |= !finite;
    bad |= !(res <= pb->kkt_residual * scale);
    for (Py_ssize_t k = 0; k < R; ++k) w->z[k] = 0.0;
    for (int j = 0; j < s; ++j) w->z[w->rows[j]] = r[j];
    return bad;
}

/* The rounds of problem b from the active set start[0..R) (NULL: the empty set), as in the
 * numpy rounds; x holds the starting iterate, *rounds (0 on entry) receives the rounds run.
 * Returns 1 when the KKT conditions hold (done). */
static int run_rounds(const Problem *pb, Py_ssize_t b, Work *w, int smax, const uint8_t *start,
                      int64_t *rounds) {
    const Py_ssize_t m = pb->m, R = pb->R;
    const double *D = pb->D + b * R * m, *e = pb->e + b * R;
    double *x = pb->x + b * m;
    uint8_t *act = pb->active + b * R;
    int s = 0, n_seen = 1;
    memset(w->seen, 0, (size_t)R); /* the empty set: round 0 */
    for (Py_ssize_t k = 0; k < R; ++k) w->z[k] = 0.0;
    if (start == NULL) {
        memset(act, 0, (size_t)R);
    } else {
        /* a warm start: the KKT solution of the given set first (a round), then the rounds */
        memcpy(act, start, (size_t)R);
        for (Py_ssize_t k = 0; k < R; ++k)
            if (act[k]) w->rows[s++] = (int)k;
        if (s == 0 || s > smax) return 0;
        ++*rounds;
        memcpy(w->seen + (size_t)R, act, (size_t)R);
        n_seen = 2;
        int bad = kkt_solve(pb, b, w, s);
        memcpy(x, w->xt, (size_t)m * sizeof(double));
        if (bad) return 0;
    }
    for (;;) {
        double zmax = 0.0, zmin = INFINITY, vmax = -INFINITY;
        Py_ssize_t worst_z = 0, worst_v = 0;
        for (Py_ssize_t k = 0; k < R; ++k) {
            double a = fabs(w->z[k]);
            if (a > zmax) zmax = a;
            if (act[k]) {
                if (w->z[k] < zmin) {
                    zmin = w->z[k];
                    worst_z = k;
                }
            } else {
                const double *d = D + k * m;
                double acc = 0.0;
                for (Py_ssize_t j = 0; j < m; ++j) acc += d[j] * x[j];
                double v = (acc - e[k]) / w->scale_e[k];
                if (v > vmax) {
                    vmax = v;
                    worst_v = k;
                }
            }
        }
        int dual_bad = zmin < -pb->tol * (1.0 + zmax);
        int primal_bad = vmax > pb->tol;
        if (!dual_bad && !primal_bad) return 1;
        if (*rounds >= pb->max_rounds) return 0;
        if (dual_bad) {
            act[worst_z] = 0;
            --s;
        } else {
            act[worst_v] = 1;
            ++s;
        }
        ++*rounds;
        if (s > smax) return 0; /* more active rows than the KKT can hold: give up */
        if (pb->detect_cycles) {
            for (int i = 0; i < n_seen; ++i)
                if (memcmp(w->seen + (size_t)i * R, act, (size_t)R) == 0) return 0;
            memcpy(w->seen + (size_t)n_seen * R, act, (size_t)R);
            ++n_seen;
        }
        int j = 0;
        for (Py_ssize_t k = 0; k < R; ++k)
            if (act[k]) w->rows[j++] = (int)k;
        int bad = kkt_solve(pb, b, w, s);
        memcpy(x, w->xt, (size_t)m * sizeof(double));
        if (bad) return 0;
    }
}

/* Problem b: warm-started from the final active set of problem seed[b] < b when that one was
 * settled (and seed[b] >= 0), with a cold start (the numpy rounds' path) where that does not
 * settle b. */
static void solve_problem(const Problem *pb, Py_ssize_t b, Work *w, int smax) {
    const Py_ssize_t m = pb->m, R = pb->R;
    const double *e = pb->e + b * R;
    double *x = pb->x + b * m;
    int64_t rounds = 0;
    int done = 0;
    for (Py_ssize_t k = 0; k < R; ++k) w->scale_e[k] = isfinite(e[k]) ? 1.0 + fabs(e[k]) : 1.0;
    const int64_t seed = pb->seed[b];
    if (seed >= 0 && seed < b && pb->done[seed]) {
        memcpy(w->x_in, x, (size_t)m * sizeof(double));
        done = run_rounds(pb, b, w, smax, pb->active + seed * R, &rounds);
        if (!done) memcpy(x, w->x_in, (size_t)m * sizeof(double));
    }
    if (!done) {
        int64_t cold = 0; /* the cold start has all its rounds, as in the numpy rounds */
        done = run_rounds(pb, b, w, smax, NULL, &cold);
        rounds += cold;
    }
    pb->done[b] = (uint8_t)done;
    pb->rounds[b] = rounds;
}

static int get(PyObject *obj, Py_buffer *view, Py_ssize_t n_items, Py_ssize_t itemsize,
               int writable, const char *name) {
    if (PyObject_GetBuffer(obj, view, writable ? PyBUF_WRITABLE : PyBUF_SIMPLE) < 0) return -1;
    if (view->len != n_items * itemsize) {
        PyErr_Format(PyExc_ValueError, "rounds: %s has %zd bytes, expected %zd", name, view->len,
                     n_items * itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

#define N_BUF 17

static PyObject *rounds_py(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t B, m, nb, R;
    PyObject *o[N_BUF];
    double tol, kkt_residual;
    int max_rounds, detect_cycles;
    if (!PyArg_ParseTuple(args, "nnnnOOOOOOOOOOOOOOOOOdidp", &B, &m, &nb, &R, &o[0], &o[1], &o[2],
                          &o[3], &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11], &o[12],
                          &o[13], &o[14], &o[15], &o[16], &tol, &max_rounds, &kkt_residual,
                          &detect_cycles))
        return NULL;
    if (B < 0 || m < 1 || nb < 0 || R < 0 || max_rounds < 0) {
        PyErr_SetString(PyExc_ValueError, "rounds: sizes must be B >= 0, m >= 1, nb >= 0, R >= 0");
        return NULL;
    }
    static const char *names[N_BUF] = {"P",   "M",   "x0", "lam0", "scale_gb", "H",
                                       "g",   "Aeq", "beq", "D",   "e",        "singular",
                                       "seed", "x",   "active", "done", "rounds"};
    const Py_ssize_t items[N_BUF] = {B * m * m, B * nb * m, B * m, B * nb, B,     B * m * m,
                                     B * m,     B * nb * m, B * nb, B * R * m, B * R, B,
                                     B,         B * m,      B * R,  B,      B};
    /* float64 but for singular, active, done (uint8), seed and rounds (int64); the last four
     * written */
    const Py_ssize_t sizes[N_BUF] = {8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 1, 8, 8, 1, 1, 8};
    Py_buffer v[N_BUF];
    int got = 0;
    for (; got < N_BUF; ++got) {
        if (get(o[got], &v[got], items[got], sizes[got], got >= 13, names[got]) < 0) break;
    }
    PyObject *result = NULL;
    if (got == N_BUF) {
        Problem pb = {B,
                      m,
                      nb,
                      R,
                      v[0].buf,
                      v[1].buf,
                      v[2].buf,
                      v[3].buf,
                      v[4].buf,
                      v[5].buf,
                      v[6].buf,
                      v[7].buf,
                      v[8].buf,
                      v[9].buf,
                      v[10].buf,
                      v[11].buf,
                      v[12].buf,
                      v[13].buf,
                      v[14].buf,
                      v[15].buf,
                      v[16].buf,
                      tol,
                      kkt_residual,
                      max_rounds,
                      detect_cycles};
        /* the active rows a KKT solve can hold (more: the problem is given up) */
        Py_ssize_t smax = 2 * m - nb + 1;
        Py_ssize_t cap = smax; /* a warm start can hold more rows than max_rounds adds */
        if (cap > R) cap = R;
        if (cap < 1) cap = 1;
        size_t nd = (size_t)(2 * R + cap * m + cap * cap + cap + 3 * m + nb + 1);
        double *buf = malloc(nd * sizeof(double));
        int *ibuf = malloc((size_t)cap * sizeof(int));
        uint8_t *seen = malloc((size_t)(max_rounds + 3) * (size_t)(R > 0 ? R : 1));
        if (buf == NULL || ibuf == NULL || seen == NULL) {
            PyErr_NoMemory();
        } else {
            Work w;
            w.z = buf;
            w.scale_e = w.z + R;
            w.PDt = w.scale_e + R;
            w.S = w.PDt + cap * m;
            w.r = w.S + cap * cap;
            w.xt = w.r + cap;
            w.DtZ = w.xt + m;
            w.lam = w.DtZ + m;
            w.x_in = w.lam + nb;
            w.rows = ibuf;
            w.seen = seen;
            Py_BEGIN_ALLOW_THREADS;
            for (Py_ssize_t b = 0; b < B; ++b) solve_problem(&pb, b, &w, (int)smax);
            Py_END_ALLOW_THREADS;
            Py_INCREF(Py_None);
            result = Py_None;
        }
        free(buf);
        free(ibuf);
        free(seen);
    }
    for (int i = 0; i < got; ++i) PyBuffer_Release(&v[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"rounds", rounds_py, METH_VARARGS,
     "rounds(B, m, nb, R, P, M, x0, lam0, scale_gb, H, g, Aeq, beq, D, e, singular, x, active, "
     "done, rounds, tol, max_rounds, kkt_residual, detect_cycles): the active-set rounds of B "
     "problems, in place (see quadruped_dyn.solvers.wrench._active_set_rounds)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_active_set",
                                    "The compiled rounds of the batched active set.", -1, methods,
                                    NULL, NULL, NULL, NULL};

/* The interface's version: wrench.py uses the module only when it has the version it was written
 * for (an editable install keeps a module built from an older _active_set.c until it is
 * rebuilt). Raise it with every change of rounds()'s arguments or meaning. */
#define INTERFACE_VERSION 2

PyMODINIT_FUNC PyInit__active_set(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod != NULL && PyModule_AddIntConstant(mod, "INTERFACE_VERSION", INTERFACE_VERSION) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
