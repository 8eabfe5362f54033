/*
 * The rounds of the batched primal active set of quadruped_dyn.solvers.wrench, compiled, and the
 * elastic QPs of its diagnosis of infeasible samples (elastic(), further below).
 *
 * rounds(): for each of B problems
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

#include "small.h"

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

/* ---- elastic(): the elastic QPs of the diagnosis of infeasible samples ----------------------
 *
 * For each of J problems (a sample whose wrench QP has no solution; wrench._elastic_qp is the
 * reference, by quadprog, and the fallback):
 *     min 1/2 f'(1e-6 sym H) f + 1e-6 g'f + sum_i (t_i + 1e-3 t_i^2)
 *     s.t. B_keep' f = beta_keep,  C_i f - t_i <= u_i,  l_i - C_i f <= t_i,  t_i >= 0
 * over the rows i of a working set S only (a row left out costs nothing while it holds): S starts
 * as the rows the starting f violates, the given hint rows and the final S of the same stance
 * set's previous infeasible problem of the batch; when a row outside S is violated at S's
 * minimiser by more than tol (1 + |bounds|) it joins S and S is solved again (max_outer times at
 * most). Each S is solved by a primal active set over (f, t_S) (solve_subproblem): from a feasible
 * start, each iteration the minimiser of the working rows (a QR in the metric of the cost, as
 * quadprog's dual method: qr_kkt), the step to it blocked by the first row it would cross, else
 * the most negative multiplier dropped; the minimiser found is verified by the residual of its KKT
 * system and polished by a step of iterative refinement with that residual summed in twice the
 * working precision. The objective is strictly convex where sym H is positive definite (checked by
 * a Cholesky factorisation; quadprog needs the same), so a solution whose KKT conditions hold is
 * quadprog's minimiser: within ~1e-14 N of a 40-digit solve, quadprog's within ~4e-10 N
 * (tests/test_elastic_kernel.py). A problem it cannot decide (a working set nearly dependent, a
 * KKT residual above kkt_residual, the iterations spent) is left to the caller's quadprog path.
 *
 * Buffers (C-contiguous):
 *   float64  H (J,m,m), g (J,m), B (J,m,nb), beta (J,nb), C (J,R,m), u (J,R) (+inf: none),
 *            l (J,R) (-inf: none), scale (J,R) (1 + |bounds|), f0 (J,m) (the starting f)
 *   uint8    keep (J,nb) (the base rows imposed), hint (J,R)
 *   int64    sid (J,) (the stance set, 0 <= sid < n_sid)
 *   out      f (J,m), slack (J,) (the total slack), iters (J,) int64 (active-set iterations),
 *            status (J,) uint8 (1 solved; 0 not, for the caller's quadprog path: a cost not
 *            positive definite, or a problem not decided as above), work (J,R) uint8 (the final S)
 *   scalars  n_sid, tol, slack_tol (a problem with a larger total slack is an infeasible sample,
 *            whose S the next problem of its stance set starts from), max_outer, max_inner,
 *            kkt_residual
 */

typedef struct {
    Py_ssize_t J, m, nb, R, n_sid;
    const double *H, *g, *B, *beta, *C, *u, *l, *scale, *f0;
    const uint8_t *keep, *hint;
    const int64_t *sid;
    double *f, *slack;
    int64_t *iters;
    uint8_t *status, *work;
    double tol, slack_tol, kkt_residual;
    int max_outer, max_inner;
} Elastic;

/* Work buffers of elastic(), sized for S = all R rows: n_vec = m + R + nb + 1 bounds the
 * variables (m + |S|) and the working rows (the base rows and W, one more before the guard). */
typedef struct {
    double *A, *M, *tau, *p, *D, *e, *x, *L, *vec;
    Py_ssize_t n_vec;
    int *rows, *act, *slot, *ord;
    int64_t *last;
} ElasticWork;

/* A multiplier of the elastic QPs' active set counts as >= 0 from -DUAL_TOL (1 + max |z|): for
 * round-off only. The rounds' test, -tol (1 + max |z|) with the solver's tol ~1e-10, would accept
 * here, where the slacks' multipliers are ~1e6 (the objective times 1e6), a row pulling with
 * -1e-4, which holds f off the minimiser by that over the forces' cost (~0.1), ~1e-3 N. */
#define DUAL_TOL 1e-13

/* 1 when (H + H')/2 (m x m) is positive definite: a Cholesky factorisation without a pivot <= 0,
 * as quadprog's of its cost matrix. */
static int positive_definite(const double *H, Py_ssize_t m, double *L) {
    for (Py_ssize_t i = 0; i < m; ++i)
        for (Py_ssize_t j = 0; j < m; ++j) L[i * m + j] = 0.5 * (H[i * m + j] + H[j * m + i]);
    for (Py_ssize_t j = 0; j < m; ++j) {
        double d = L[j * m + j];
        for (Py_ssize_t k = 0; k < j; ++k) d -= L[j * m + k] * L[j * m + k];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        L[j * m + j] = d;
        for (Py_ssize_t i = j + 1; i < m; ++i) {
            double s = L[i * m + j];
            for (Py_ssize_t k = 0; k < j; ++k) s -= L[i * m + k] * L[j * m + k];
            L[i * m + j] = s / d;
        }
    }
    return 1;
}

/* The working rows' KKT system of an elastic QP's active set, G x + c + A'mu = 0, A x = b, with
 * G = diag(L L', 2e3) (n = m + k variables, sp rows A (sp, n) row-major), in the variables
 * y = G^(1/2)' x (G^(1/2) = diag(L, r), r^2 = 2e3): min 1/2 |y|^2 + h'y with h = G^(-1/2) c,
 * subject to A^ y = b with A^ = A G^(-1/2)', by a Householder QR of A^' = Q R (qr_append; the
 * metric of G, as quadprog's dual method): Q'y = (R^(-T) b, -(Q'h)[sp:]), mu = -R^(-1)
 * (R^(-T) b + (Q'h)[:sp]) (qr_kkt). */
static const double RT_SLACK = 44.721359549995796; /* sqrt(2e3) */

/* y -= tau_k v_k (v_k' y), the k-th reflector applied to y (n entries). */
static void reflect(const double *M, const double *tau, int n, int k, double *y) {
    const double *mk = M + (Py_ssize_t)k * n;
    double acc = y[k];
    for (int i = k + 1; i < n; ++i) acc += mk[i] * y[i];
    acc *= tau[k];
    y[k] -= acc;
    for (int i = k + 1; i < n; ++i) y[i] -= acc * mk[i];
}

/* Column k of M (n, ·), each column contiguous: G^(-1/2) a (a the row, n entries), the reflectors
 * 0..k-1 applied, then reflector k (LAPACK's dgeqr2 form: R on and above the diagonal, the
 * reflector (1, ...) below, its scalar in tau[k]): the QR of the rows' columns grown by one.
 * Returns 1 when the column is (numerically) in the span of the ones before. */
static int qr_append(const double *L, Py_ssize_t m, int n, int k, const double *d, double *M,
                     double *tau) {
    double *mk = M + (Py_ssize_t)k * n;
    for (Py_ssize_t a = 0; a < m; ++a) { /* L mk_f = d_f */
        double acc = d[a];
        for (Py_ssize_t b = 0; b < a; ++b) acc -= L[a * m + b] * mk[b];
        mk[a] = acc / L[a * m + a];
    }
    for (int a = (int)m; a < n; ++a) mk[a] = d[a] / RT_SLACK;
    for (int i = 0; i < k; ++i) reflect(M, tau, n, i, mk);
    double norm = 0.0, full = 0.0;
    for (int i = 0; i < n; ++i) {
        full += mk[i] * mk[i];
        if (i >= k) norm += mk[i] * mk[i];
    }
    norm = sqrt(norm);
    if (!(norm > 1e-12 * sqrt(full))) return 1;
    const double beta_k = mk[k] > 0.0 ? -norm : norm;
    tau[k] = (beta_k - mk[k]) / beta_k;
    const double scale_v = 1.0 / (mk[k] - beta_k);
    for (int i = k + 1; i < n; ++i) mk[i] *= scale_v;
    mk[k] = beta_k;
    return 0;
}

/* x (n) and mu (sp) of the KKT system with c = cv, b = bv, from qr_append's M and tau; h, v (n)
 * and top (2 sp) are scratch. */
static void qr_kkt(const double *L, Py_ssize_t m, int n, int sp, const double *M,
                   const double *tau, const double *cv, const double *bv, double *h, double *v,
                   double *top, double *x, double *mu) {
    for (Py_ssize_t a = 0; a < m; ++a) { /* L h_f = c_f */
        double acc = cv[a];
        for (Py_ssize_t b = 0; b < a; ++b) acc -= L[a * m + b] * h[b];
        h[a] = acc / L[a * m + a];
    }
    for (int a = (int)m; a < n; ++a) h[a] = cv[a] / RT_SLACK;
    memcpy(v, h, (size_t)n * sizeof(double));
    for (int k = 0; k < sp; ++k) reflect(M, tau, n, k, v); /* v = Q'h */
    for (int k = 0; k < sp; ++k) { /* R' t = b: R[i][k] = M[k][i], i < k */
        double acc = bv[k];
        for (int i = 0; i < k; ++i) acc -= M[(Py_ssize_t)k * n + i] * top[sp + i];
        top[sp + k] = acc / M[(Py_ssize_t)k * n + k];
    }
    for (int k = 0; k < sp; ++k) {
        top[k] = v[k] + top[sp + k];
        v[k] = top[sp + k];
    }
    for (int k = sp; k < n; ++k) v[k] = -v[k];
    for (int k = sp - 1; k >= 0; --k) reflect(M, tau, n, k, v); /* y = Q v */
    for (int a = (int)m; a < n; ++a) x[a] = v[a] / RT_SLACK; /* x = G^(-1/2)' y */
    for (Py_ssize_t a = m - 1; a >= 0; --a) {
        double acc = v[a];
        for (Py_ssize_t b = a + 1; b < m; ++b) acc -= L[b * m + a] * x[b];
        x[a] = acc / L[a * m + a];
    }
    for (int k = sp - 1; k >= 0; --k) { /* R mu = -top */
        double acc = -top[k];
        for (int c = k + 1; c < sp; ++c) acc -= M[(Py_ssize_t)c * n + k] * mu[c];
        mu[k] = acc / M[(Py_ssize_t)k * n + k];
    }
}

/* s + c += a b with the rounding errors of the product and the sum kept in c (Ogita, Rump and
 * Oishi's Dot2: TwoProduct by fma, TwoSum; built with -ffp-contract=off so that nothing else is
 * fused). */
static inline void dot2_add(double *s, double *c, double a, double b) {
    const double p = a * b, pe = fma(a, b, -p);
    const double t = *s + p, z = t - *s;
    *c += ((*s - (t - z)) + (p - z)) + pe;
    *s = t;
}

/* The residuals r1 = G x + c + A'mu (n) and r2 = A x - b (sp) of the KKT system of qr_kkt,
 * G = diag(sym H, 2e3) with sym H = (H + H')/2, each summed in twice the working precision
 * (twice = 1; for the refinement step) or in plain double (twice = 0; for the exactness test). */
static void kkt_residual(const double *H, Py_ssize_t m, int n, int sp, const double *A,
                         const double *c, const double *b, const double *x, const double *mu,
                         double *r1, double *r2, int twice) {
#define KKT_ADD(s, e, a, b)         \
    do {                            \
        if (twice)                  \
            dot2_add(&s, &e, a, b); \
        else                        \
            s += (a) * (b);         \
    } while (0)
    for (int a = 0; a < n; ++a) {
        double s = c[a], e = 0.0;
        if (a < m) {
            for (Py_ssize_t k = 0; k < m; ++k)
                KKT_ADD(s, e, 0.5 * (H[a * m + k] + H[k * m + a]), x[k]);
        } else {
            KKT_ADD(s, e, 2e3, x[a]);
        }
        for (int k = 0; k < sp; ++k) KKT_ADD(s, e, A[(Py_ssize_t)k * n + a], mu[k]);
        r1[a] = s + e;
    }
    for (int k = 0; k < sp; ++k) {
        double s = -b[k], e = 0.0;
        for (int a = 0; a < n; ++a) KKT_ADD(s, e, A[(Py_ssize_t)k * n + a], x[a]);
        r2[k] = s + e;
    }
#undef KKT_ADD
}

/* The QP over (f, t_S) of the k rows rows[0..k) of problem j by a primal active set (Nocedal &
 * Wright, Numerical Optimization, 2nd ed., algorithm 16.3), from the current f (x[0..m), which
 * meets the base rows): x receives (f, t_S). The start is feasible, t_a = the excess of row a
 * (0 where it holds), and its working set one row per slack, the side that holds with equality
 * there (else t_a >= 0), with the base rows: linearly independent, which every step keeps (a
 * blocking row has d'p > 0 where the working rows have d'p = 0). Each iteration finds the working
 * rows' minimiser x* and its multipliers (qr_kkt, verified by the residual of their KKT system)
 * and steps from x towards x*: a blocked step adds its blocking row; a full step ends the
 * iterations when every multiplier is >= -DUAL_TOL (1 + max |z|) (x* then polished by a step of
 * iterative refinement and checked against every row of S), else drops the most negative one.
 * Returns the iterations (>= 1), or -1 when not solved (a working set nearly dependent, a KKT
 * system not exact, a row of S not held, the iterations spent). */
static int solve_subproblem(const Elastic *el, Py_ssize_t j, ElasticWork *w, int k) {
    const Py_ssize_t m = el->m, nb = el->nb, R = el->R;
    const double *H = el->H + j * m * m, *g = el->g + j * m, *Bm = el->B + j * m * nb;
    const double *beta = el->beta + j * nb, *C = el->C + j * R * m;
    const double *u = el->u + j * R, *l = el->l + j * R;
    const uint8_t *keep = el->keep + j * nb;
    const int n = (int)m + k;
    double *x = w->x;
    /* the inequality rows D x <= e, in the order: per row of S its upper side, its lower side
     * (each where the bound is finite) and t >= 0; slot: the row's place a in S (its slack
     * t_a) */
    int q = 0;
    for (int a = 0; a < k; ++a) {
        const Py_ssize_t i = w->rows[a];
        const double *ci = C + i * m;
        double cf = 0.0;
        for (Py_ssize_t c = 0; c < m; ++c) cf += ci[c] * x[c];
        const double up = cf - u[i], lo = l[i] - cf; /* -inf where there is no bound */
        x[m + a] = fmax(0.0, fmax(up, lo));
        const int start = up > 0.0 && up >= lo ? 0 : lo > 0.0 ? 1 : 2;
        for (int side = 0; side < 3; ++side) {
            if (side == 0 && !isfinite(u[i])) continue;
            if (side == 1 && !isfinite(l[i])) continue;
            double *d = w->D + (Py_ssize_t)q * n;
            for (int c = 0; c < n; ++c) d[c] = 0.0;
            if (side < 2) {
                const double sg = side == 0 ? 1.0 : -1.0;
                for (Py_ssize_t c = 0; c < m; ++c) d[c] = sg * ci[c];
                w->e[q] = side == 0 ? u[i] : -l[i];
            } else {
                w->e[q] = 0.0;
            }
            d[m + a] = -1.0;
            w->slot[q] = a;
            w->act[q] = side == start;
            ++q;
        }
    }
    /* the working rows A x = b, in the order of the QR's columns: the base rows kept, then W's
     * rows in the order they joined (ord: the row of each of W's columns) */
    const Py_ssize_t NV = w->n_vec;
    double *A = w->A, *M = w->M, *tau = w->tau, *vec = w->vec;
    double *h = vec, *v = vec + NV, *top = vec + 2 * NV, *bw = vec + 4 * NV;
    double *xs = vec + 5 * NV, *mu = vec + 6 * NV, *r1 = vec + 7 * NV, *r2 = vec + 8 * NV;
    double *dx = vec + 9 * NV, *dmu = vec + 10 * NV, *c0 = vec + 11 * NV;
    int *ord = w->ord;
    int n_eq = 0, sp = 0;
    for (Py_ssize_t i = 0; i < nb; ++i) {
        if (!keep[i]) continue;
        double *ar = A + (Py_ssize_t)sp * n;
        for (Py_ssize_t c = 0; c < m; ++c) ar[c] = Bm[c * nb + i];
        for (int c = (int)m; c < n; ++c) ar[c] = 0.0;
        bw[sp] = beta[i];
        ord[sp++] = -1;
    }
    n_eq = sp;
    for (int r = 0; r < q; ++r) {
        if (!w->act[r]) continue;
        memcpy(A + (Py_ssize_t)sp * n, w->D + (Py_ssize_t)r * n, (size_t)n * sizeof(double));
        bw[sp] = w->e[r];
        ord[sp++] = r;
    }
    /* the objective times 1e6 (the same minimiser; the cost of the forces then of the order of
     * the rows' entries): G = diag(sym H, 2e3), c = (g, 1e6) */
    for (int a = 0; a < n; ++a) c0[a] = a < m ? g[a] : 1e6;
    int factored = 0; /* the columns of the QR that are up to date */
    for (int it = 1; it <= el->max_inner; ++it) {
        if (sp > n) return -1; /* cannot happen with independent rows; a guard */
        for (; factored < sp; ++factored)
            if (qr_append(w->L, m, n, factored, A + (Py_ssize_t)factored * n, M, tau)) return -1;
        /* W's minimiser x* and its multipliers */
        qr_kkt(w->L, m, n, sp, M, tau, c0, bw, h, v, top, xs, mu);
        /* exact? the residual of W's KKT system, G x* + c + A'mu = 0, A x* = b, relative to 1 +
         * its largest right-hand side */
        kkt_residual(H, m, n, sp, A, c0, bw, xs, mu, r1, r2, 0);
        double res = 0.0, big = 1e6;
        for (int k2 = 0; k2 < sp; ++k2) {
            if (fabs(bw[k2]) > big) big = fabs(bw[k2]);
            if (!(fabs(r2[k2]) <= res)) res = fabs(r2[k2]); /* NaN propagates */
        }
        for (int a = 0; a < n; ++a) {
            if (fabs(c0[a]) > big) big = fabs(c0[a]);
            if (!(fabs(r1[a]) <= res)) res = fabs(r1[a]);
        }
        if (!(res <= el->kkt_residual * (1.0 + big))) return -1;
        double *p = w->p;
        for (int a = 0; a < n; ++a) p[a] = xs[a] - x[a]; /* the step */
        /* the step: blocked by the first row outside W it reaches */
        double alpha = 1.0;
        int block = -1;
        for (int r = 0; r < q; ++r) {
            if (w->act[r]) continue;
            const double *d = w->D + (Py_ssize_t)r * n;
            double dp = 0.0, dxr = 0.0, dp_abs = 0.0;
            for (int c = 0; c < n; ++c) {
                dp += d[c] * p[c];
                dp_abs += fabs(d[c] * p[c]);
                dxr += d[c] * x[c];
            }
            /* a row the step runs along (d'p zero but for round-off: in the span of W's rows in
             * exact arithmetic) does not block it */
            if (dp <= 1e-12 * dp_abs) continue;
            const double ar = fmax(0.0, (w->e[r] - dxr) / dp);
            if (ar < alpha) {
                alpha = ar;
                block = r;
            }
        }
        if (block >= 0) { /* the blocking row joins W: one more column of the QR */
            for (int c = 0; c < n; ++c) x[c] += alpha * p[c];
            w->act[block] = 1;
            memcpy(A + (Py_ssize_t)sp * n, w->D + (Py_ssize_t)block * n, (size_t)n * sizeof(double));
            bw[sp] = w->e[block];
            ord[sp++] = block;
            continue;
        }
        memcpy(x, xs, (size_t)n * sizeof(double)); /* a full step: x = x* */
        /* x is W's minimiser, mu its multipliers */
        double zmax = 0.0, zmin = INFINITY;
        int worst = -1;
        for (int k2 = n_eq; k2 < sp; ++k2) {
            if (fabs(mu[k2]) > zmax) zmax = fabs(mu[k2]);
            if (mu[k2] < zmin) {
                zmin = mu[k2];
                worst = k2;
            }
        }
        if (worst < 0 || zmin >= -DUAL_TOL * (1.0 + zmax)) {
            /* W's minimiser, polished by one step of iterative refinement whose residual is
             * summed in twice the working precision (kkt_residual): the right-hand sides (~1e6)
             * cancel to it, which in plain double left f off by ~1e-9 N against a 40-digit
             * solve (quadprog ~1e-11) */
            kkt_residual(H, m, n, sp, A, c0, bw, x, mu, r1, r2, 1);
            for (int k2 = 0; k2 < sp; ++k2) r2[k2] = -r2[k2];
            qr_kkt(w->L, m, n, sp, M, tau, r1, r2, h, v, top, dx, dmu);
            for (int a = 0; a < n; ++a) x[a] += dx[a];
            /* and every row of S held (the steps keep them, but for round-off) */
            for (int r = 0; r < q; ++r) {
                const double *d = w->D + (Py_ssize_t)r * n;
                double acc = 0.0;
                for (int c = 0; c < n; ++c) acc += d[c] * x[c];
                if (!(acc - w->e[r] <= el->tol * (1.0 + fabs(w->e[r])))) return -1;
            }
            return it;
        }
        /* the most negative multiplier's row leaves W; the QR is redone from its column on */
        w->act[ord[worst]] = 0;
        for (int k2 = worst; k2 + 1 < sp; ++k2) {
            memcpy(A + (Py_ssize_t)k2 * n, A + (Py_ssize_t)(k2 + 1) * n, (size_t)n * sizeof(double));
            bw[k2] = bw[k2 + 1];
            ord[k2] = ord[k2 + 1];
        }
        --sp;
        factored = worst;
    }
    return -1;
}

/* Problem j: the working-set rounds of wrench._elastic_qp. */
static void solve_elastic(const Elastic *el, Py_ssize_t j, ElasticWork *w) {
    const Py_ssize_t m = el->m, R = el->R;
    const double *C = el->C + j * R * m, *u = el->u + j * R, *l = el->l + j * R;
    const double *scale = el->scale + j * R, *f0 = el->f0 + j * m;
    uint8_t *work = el->work + j * R;
    el->status[j] = 0;
    el->iters[j] = 0;
    el->slack[j] = NAN;
    if (!positive_definite(el->H + j * m * m, m, w->L)) return;
    const int64_t sid = el->sid[j];
    const int64_t prev = (sid >= 0 && sid < el->n_sid) ? w->last[sid] : -1;
    for (Py_ssize_t i = 0; i < R; ++i) {
        const double *ci = C + i * m;
        double cf = 0.0;
        for (Py_ssize_t c = 0; c < m; ++c) cf += ci[c] * f0[c];
        const double excess = fmax(cf - u[i], l[i] - cf);
        work[i] = excess > 0.0 || el->hint[j * R + i] || (prev >= 0 && el->work[prev * R + i]);
    }
    memcpy(w->x, f0, (size_t)m * sizeof(double));
    int64_t iterations = 0;
    for (int outer = 0; outer < el->max_outer; ++outer) {
        int k = 0;
        for (Py_ssize_t i = 0; i < R; ++i)
            if (work[i]) w->rows[k++] = (int)i;
        const int it = solve_subproblem(el, j, w, k);
        if (it < 0) return;
        iterations += it;
        int out = 0;
        for (Py_ssize_t i = 0; i < R; ++i) {
            if (work[i]) continue;
            const double *ci = C + i * m;
            double cf = 0.0;
            for (Py_ssize_t c = 0; c < m; ++c) cf += ci[c] * w->x[c];
            if (fmax(cf - u[i], l[i] - cf) > el->tol * scale[i]) {
                work[i] = 1;
                out = 1;
            }
        }
        if (!out) {
            double total = 0.0;
            for (int a = 0; a < k; ++a) total += fmax(w->x[m + a], 0.0);
            memcpy(el->f + j * m, w->x, (size_t)m * sizeof(double));
            el->slack[j] = total;
            el->iters[j] = iterations;
            el->status[j] = 1;
            if (total > el->slack_tol && sid >= 0 && sid < el->n_sid) w->last[sid] = j;
            return;
        }
    }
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
        if (get(o[got], &v[got], items[got], sizes[got], got >= 13, "rounds", names[got]) < 0)
            break;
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

#define N_EL 17

static PyObject *elastic_py(PyObject *self, PyObject *args) {
    (void)self;
    Py_ssize_t J, m, nb, R, n_sid;
    PyObject *o[N_EL];
    double tol, slack_tol, kkt_residual;
    int max_outer, max_inner;
    if (!PyArg_ParseTuple(args, "nnnnOOOOOOOOOOOOOOOOOnddiid", &J, &m, &nb, &R, &o[0], &o[1],
                          &o[2], &o[3], &o[4], &o[5], &o[6], &o[7], &o[8], &o[9], &o[10], &o[11],
                          &o[12], &o[13], &o[14], &o[15], &o[16], &n_sid, &tol, &slack_tol,
                          &max_outer, &max_inner, &kkt_residual))
        return NULL;
    if (J < 0 || m < 1 || nb < 0 || R < 0 || n_sid < 0 || max_outer < 0 || max_inner < 0) {
        PyErr_SetString(PyExc_ValueError,
                        "elastic: sizes must be J >= 0, m >= 1, nb >= 0, R >= 0, n_sid >= 0");
        return NULL;
    }
    static const char *names[N_EL] = {"H",    "g",    "B",   "beta", "C",     "u",
                                      "l",    "scale", "f0", "keep", "hint",  "sid",
                                      "f",    "slack", "iters", "status", "work"};
    const Py_ssize_t items[N_EL] = {J * m * m, J * m,  J * m * nb, J * nb, J * R * m, J * R,
                                    J * R,     J * R,  J * m,      J * nb, J * R,     J,
                                    J * m,     J,      J,          J,      J * R};
    const Py_ssize_t sizes[N_EL] = {8, 8, 8, 8, 8, 8, 8, 8, 8, 1, 1, 8, 8, 8, 8, 1, 1};
    Py_buffer v[N_EL];
    int got = 0;
    for (; got < N_EL; ++got) {
        if (get(o[got], &v[got], items[got], sizes[got], got >= 12, "elastic", names[got]) < 0)
            break;
    }
    PyObject *result = NULL;
    if (got == N_EL) {
        Elastic el = {J,         m,         nb,        R,         n_sid,     v[0].buf,
                      v[1].buf,  v[2].buf,  v[3].buf,  v[4].buf,  v[5].buf,  v[6].buf,
                      v[7].buf,  v[8].buf,  v[9].buf,  v[10].buf, v[11].buf, v[12].buf,
                      v[13].buf, v[14].buf, v[15].buf, v[16].buf, tol,       slack_tol,
                      kkt_residual, max_outer, max_inner};
        const Py_ssize_t n_max = m + R, q_max = 3 * R, N_max = n_max + nb + 1;
        size_t nd = (size_t)(2 * N_max * n_max + 2 * N_max + 12 * N_max + q_max * n_max + q_max +
                             n_max + m * m);
        double *buf = malloc(nd * sizeof(double));
        int *ibuf = malloc((size_t)(R + 2 * q_max + N_max) * sizeof(int));
        int64_t *last = malloc((size_t)(n_sid + 1) * sizeof(int64_t));
        if (buf == NULL || ibuf == NULL || last == NULL) {
            PyErr_NoMemory();
        } else {
            ElasticWork w;
            w.A = buf; /* the working rows, N_max x n_max */
            w.M = w.A + N_max * n_max; /* their QR, columns of n_max */
            w.tau = w.M + N_max * n_max;
            w.p = w.tau + N_max;
            w.D = w.p + N_max;
            w.e = w.D + q_max * n_max;
            w.x = w.e + q_max;
            w.L = w.x + n_max;
            w.vec = w.L + m * m;
            w.n_vec = N_max;
            w.rows = ibuf;
            w.act = w.rows + R;
            w.slot = w.act + q_max;
            w.ord = w.slot + q_max;
            w.last = last;
            for (Py_ssize_t i = 0; i < n_sid; ++i) last[i] = -1;
            Py_BEGIN_ALLOW_THREADS;
            for (Py_ssize_t j = 0; j < J; ++j) solve_elastic(&el, j, &w);
            Py_END_ALLOW_THREADS;
            Py_INCREF(Py_None);
            result = Py_None;
        }
        free(buf);
        free(ibuf);
        free(last);
    }
    for (int i = 0; i < got; ++i) PyBuffer_Release(&v[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"rounds", rounds_py, METH_VARARGS,
     "rounds(B, m, nb, R, P, M, x0, lam0, scale_gb, H, g, Aeq, beq, D, e, singular, x, active, "
     "done, rounds, tol, max_rounds, kkt_residual, detect_cycles): the active-set rounds of B "
     "problems, in place (see quadruped_dyn.solvers.wrench._active_set_rounds)."},
    {"elastic", elastic_py, METH_VARARGS,
     "elastic(J, m, nb, R, H, g, B, beta, C, u, l, scale, f0, keep, hint, sid, f, slack, iters, "
     "status, work, n_sid, tol, slack_tol, max_outer, max_inner, kkt_residual): the elastic QPs "
     "of J infeasible samples, in place (see quadruped_dyn.solvers.wrench._elastic_qp)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_active_set",
                                    "The compiled rounds of the batched active set and the elastic QPs of the diagnosis.", -1, methods,
                                    NULL, NULL, NULL, NULL};

/* The interface's version: wrench.py uses the module only when it has the version it was written
 * for (an editable install keeps a module built from an older _active_set.c until it is
 * rebuilt). Raise it with every change of rounds()'s arguments or meaning. */
#define INTERFACE_VERSION 3

PyMODINIT_FUNC PyInit__active_set(void) {
    PyObject *mod = PyModule_Create(&module);
    if (mod != NULL && PyModule_AddIntConstant(mod, "INTERFACE_VERSION", INTERFACE_VERSION) < 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
