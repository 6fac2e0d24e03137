/* reducer_core: Radau IIA (order 5, 3 stages, L-stable) for stiff models:
 * Hairer & Wanner's RADAU5 (Solving ODEs II, IV.8) specialised to the
 * engine's first-order form y = (q, v, W) with v' = M_ff^-1 (Q + u)_f.
 * - The collocation system is solved by simplified Newton iterations in the
 *   eigenbasis of A^-1 (one real and one complex linear system each).
 * - The Jacobian is the engine's elastic one at the step start (every
 *   element's current stiffness K and the linear damping C), so
 *   (lambda I - J) z = r reduces to the n x n system
 *   (lambda^2 M + lambda C + K) z_q = M r_v + (lambda M + C) r_q over the free
 *   DOFs, with z_v = lambda z_q - r_q.
 * - Error estimate: RADAU5's embedded order-3 solution filtered by
 *   (u1/h I - J)^-1 (L-stable: its stiff residue is damped, not reported),
 *   with the deflection and velocity scales of reducer_step.c.
 * - Law-branch switches (contact side, damper branch, curve segment) are
 *   kinks of the force, not jumps: they are left to the error control, and a
 *   step that ends on another branch re-takes the Jacobian there and starts
 *   the next Newton iteration from the tangent (docs/engine.md, "Events").
 * The complex product and quotient are CPython's formulas, and float ** int is
 * by squaring (the engine's results were first established with them). */
#include "reducer_core.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct { double re, im; } cx;

static inline cx cx_of(double re, double im) { cx z = {re, im}; return z; }
static inline cx cx_add(cx a, cx b) { return cx_of(a.re + b.re, a.im + b.im); }
static inline cx cx_sub(cx a, cx b) { return cx_of(a.re - b.re, a.im - b.im); }
static inline cx cx_mul(cx z, cx w)
{
    double ac = z.re * w.re, bd = z.im * w.im, ad = z.re * w.im, bc = z.im * w.re;
    return cx_of(ac - bd, ad + bc);
}
static inline cx cx_div(cx a, cx b)      /* CPython's _Py_c_quot */
{
    double abr = fabs(b.re), abi = fabs(b.im);
    if (abr >= abi) {
        if (abr == 0.0)
            return cx_of(NAN, NAN);
        double ratio = b.im / b.re, denom = b.re + b.im * ratio;
        return cx_of((a.re + a.im * ratio) / denom, (a.im - a.re * ratio) / denom);
    }
    if (abi >= abr) {
        double ratio = b.re / b.im, denom = b.re * ratio + b.im;
        return cx_of((a.re * ratio + a.im) / denom, (a.im * ratio - a.re) / denom);
    }
    return cx_of(NAN, NAN);
}
static inline cx cx_real(double x) { return cx_of(x, 0.0); }

/* float ** int by squaring */
static double int_power(double a, int64_t b)
{
    double r = 1.0;
    int invert = b < 0;
    int64_t e = invert ? -b : b;
    while (e != 0) {
        if (e & 1)
            r *= a;
        e >>= 1;
        a *= a;
    }
    return invert ? 1.0 / r : r;
}

enum { CARRY_VALID, CARRY_H_FACT, CARRY_SMOOTH, CARRY_H_PREV, CARRY_T, CARRY_FACCON };
#define NEWTON_MAX 7
#define THETA_JAC 0.1

struct rc_radau {
    int64_t n, m, ne, nf;
    int stop_at_contact;      /* rc_radau_advance returns at the first contact side change */
    double coef[RC_RADAU_NCOEF];
    /* carried between calls */
    double *Kc, *S1, *Zp, *y_end, *u_end, carry[8];
    cx *S2;
    int64_t *p1, *p2, *kreg;
    /* scratch */
    int64_t *free_idx, *reg0;
    double *b1, *work, *sc, *el_out0, *vr;
    cx *b2, *rc, *dc, *vc;
    int64_t *sv_ptr, *sv_col;   /* the solves' row terms, set with each factorisation (solve_pattern): */
    double *sv_m, *sv_c;        /* their M and C entries, */
    unsigned char *sv_pre;      /* 1 where the column's DOF is prescribed */
};

void rc_radau_stop_at_contact(rc_radau *w, int on) { w->stop_at_contact = on; }

void rc_radau_free(rc_radau *w)
{
    if (!w)
        return;
    free(w->Kc); free(w->S1); free(w->Zp); free(w->y_end); free(w->u_end); free(w->S2);
    free(w->p1); free(w->p2); free(w->kreg); free(w->free_idx); free(w->reg0);
    free(w->b1); free(w->work); free(w->sc);
    free(w->el_out0); free(w->b2); free(w->rc); free(w->dc); free(w->vr); free(w->vc);
    free(w->sv_ptr); free(w->sv_col); free(w->sv_m); free(w->sv_c); free(w->sv_pre);
    free(w);
}

void rc_radau_reset(rc_radau *w)
{
    memset(w->carry, 0, sizeof w->carry);
    for (int64_t e = 0; e < w->ne; e++)
        w->kreg[e] = -1;
    for (int64_t i = 0; i < w->m; i++)
        w->y_end[i] = NAN;
    memset(w->u_end, 0, (size_t)w->n * sizeof(double));
    memset(w->Zp, 0, 3 * (size_t)w->m * sizeof(double));
}

/* The carried arrays in a fixed order: (pointer offset in rc_radau, bytes).
 * The factorisations and their solve pattern are not among them: they
 * follow from the Jacobian Kc, the model and h_fact (factorise), and a load
 * recomputes them, the same operations on the same numbers. */
static size_t carried(const rc_radau *w, void **ptr, size_t *len)
{
    size_t N = (size_t)w->n, M = (size_t)w->m, E = (size_t)w->ne, k = 0;
#define CARRY(p, bytes) do { if (ptr) ptr[k] = (void *)(p); if (len) len[k] = (bytes); k++; } while (0)
    CARRY(w->Kc, N * N * sizeof(double));
    CARRY(w->Zp, 3 * M * sizeof(double));
    CARRY(w->y_end, M * sizeof(double));
    CARRY(w->u_end, N * sizeof(double));
    CARRY(w->carry, sizeof w->carry);
    CARRY(w->kreg, E * sizeof(int64_t));
#undef CARRY
    return k;
}

size_t rc_radau_carry_size(const rc_radau *w)
{
    void *ptr[16];
    size_t len[16], total = 0, k = carried(w, ptr, len);
    for (size_t i = 0; i < k; i++)
        total += len[i];
    return total;
}

void rc_radau_carry_save(const rc_radau *w, void *buf)
{
    void *ptr[16];
    size_t len[16], k = carried(w, ptr, len);
    char *p = buf;
    for (size_t i = 0; i < k; i++) {
        memcpy(p, ptr[i], len[i]);
        p += len[i];
    }
}

static void factorise(const rc_model *A, rc_radau *w, double h);

void rc_radau_carry_load(const rc_model *A, rc_radau *w, const void *buf)
{
    void *ptr[16];
    size_t len[16], k = carried(w, ptr, len);
    const char *p = buf;
    for (size_t i = 0; i < k; i++) {
        memcpy(ptr[i], p, len[i]);
        p += len[i];
    }
    if (w->carry[CARRY_H_FACT] > 0.0)     /* the factorisations the state's next step reuses */
        factorise(A, w, w->carry[CARRY_H_FACT]);
}

rc_radau *rc_radau_new(const rc_model *A, const double *coef)
{
    rc_radau *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    int64_t n = A->n, m = rc_n_state(A), ne = A->n_el, nf = 0;
    for (int64_t i = 0; i < n; i++)
        nf += !A->prescribed[i];
    w->n = n; w->m = m; w->ne = ne; w->nf = nf;
    memcpy(w->coef, coef, sizeof w->coef);
    size_t N = (size_t)n, M = (size_t)m, E = (size_t)ne, F = (size_t)nf;
    w->Kc = calloc(N * N + 1, sizeof(double));
    w->S1 = calloc(F * F + 1, sizeof(double));
    w->S2 = calloc(F * F + 1, sizeof(cx));
    w->Zp = calloc(3 * M, sizeof(double));
    w->y_end = calloc(M, sizeof(double));
    w->u_end = calloc(N + 1, sizeof(double));
    w->p1 = calloc(F + 1, sizeof(int64_t));
    w->p2 = calloc(F + 1, sizeof(int64_t));
    w->kreg = calloc(E + 1, sizeof(int64_t));
    w->free_idx = calloc(F + 1, sizeof(int64_t));
    w->reg0 = calloc(E + 1, sizeof(int64_t));
    w->b1 = calloc(F + 1, sizeof(double));
    w->b2 = calloc(F + 1, sizeof(cx));
    w->work = calloc(15 * M, sizeof(double));
    w->rc = calloc(M, sizeof(cx));
    w->dc = calloc(M, sizeof(cx));
    w->sc = calloc(M, sizeof(double));
    w->el_out0 = calloc(E * RC_N_EL_OUT + 1, sizeof(double));
    w->vr = calloc(N + 1, sizeof(double));
    w->vc = calloc(N + 1, sizeof(cx));
    w->sv_ptr = calloc(F + 1, sizeof(int64_t));
    w->sv_col = calloc(F * N + 1, sizeof(int64_t));
    w->sv_m = calloc(F * N + 1, sizeof(double));
    w->sv_c = calloc(F * N + 1, sizeof(double));
    w->sv_pre = calloc(F * N + 1, 1);
    if (!w->Kc || !w->S1 || !w->S2 || !w->Zp || !w->y_end || !w->u_end || !w->p1 || !w->p2 || !w->kreg
        || !w->vr || !w->vc || !w->sv_ptr || !w->sv_col || !w->sv_m || !w->sv_c || !w->sv_pre || !w->free_idx || !w->reg0
        || !w->b1 || !w->b2 || !w->work || !w->rc || !w->dc || !w->sc
        || !w->el_out0) {
        rc_radau_free(w);
        return NULL;
    }
    int64_t k = 0;
    for (int64_t i = 0; i < n; i++)
        if (!A->prescribed[i])
            w->free_idx[k++] = i;
    rc_radau_reset(w);
    return w;
}

/* ---- dense LU with partial pivoting, real (rc_lu, rc_lu_solve: also the
 * static equilibrium's) and complex ---- */

void rc_lu(double *S, int64_t n, int64_t *piv)
{
    for (int64_t k = 0; k < n; k++) {
        int64_t p = k;
        double big = fabs(S[k * n + k]);
        for (int64_t i = k + 1; i < n; i++)
            if (fabs(S[i * n + k]) > big) {
                big = fabs(S[i * n + k]);
                p = i;
            }
        piv[k] = p;
        if (p != k)
            for (int64_t j = 0; j < n; j++) {
                double tmp = S[k * n + j];
                S[k * n + j] = S[p * n + j];
                S[p * n + j] = tmp;
            }
        double d = S[k * n + k];
        if (d == 0)
            continue;
        for (int64_t i = k + 1; i < n; i++) {
            S[i * n + k] = S[i * n + k] / d;
            double f = S[i * n + k];
            if (f != 0)
                for (int64_t j = k + 1; j < n; j++)
                    S[i * n + j] -= f * S[k * n + j];
        }
    }
}

/* Complex LU with partial pivoting, the pivot the largest |re| + |im| of the
 * column (LAPACK's izamax measure: no modulus, so no hypot per entry). */
static void lu_cx(cx *S, int64_t n, int64_t *piv)
{
    for (int64_t k = 0; k < n; k++) {
        int64_t p = k;
        double big = fabs(S[k * n + k].re) + fabs(S[k * n + k].im);
        for (int64_t i = k + 1; i < n; i++) {
            double a = fabs(S[i * n + k].re) + fabs(S[i * n + k].im);
            if (a > big) {
                big = a;
                p = i;
            }
        }
        piv[k] = p;
        if (p != k)
            for (int64_t j = 0; j < n; j++) {
                cx tmp = S[k * n + j];
                S[k * n + j] = S[p * n + j];
                S[p * n + j] = tmp;
            }
        cx d = S[k * n + k];
        if (d.re == 0 && d.im == 0)
            continue;
        for (int64_t i = k + 1; i < n; i++) {
            S[i * n + k] = cx_div(S[i * n + k], d);
            cx f = S[i * n + k];
            if (f.re != 0 || f.im != 0)
                for (int64_t j = k + 1; j < n; j++)
                    S[i * n + j] = cx_sub(S[i * n + j], cx_mul(f, S[k * n + j]));
        }
    }
}

void rc_lu_solve(const double *S, int64_t n, const int64_t *piv, double *b)
{
    for (int64_t k = 0; k < n; k++) {
        int64_t p = piv[k];
        if (p != k) {
            double tmp = b[k];
            b[k] = b[p];
            b[p] = tmp;
        }
    }
    for (int64_t i = 0; i < n; i++) {
        double acc = b[i];
        for (int64_t k = 0; k < i; k++)
            acc -= S[i * n + k] * b[k];
        b[i] = acc;
    }
    for (int64_t i = n - 1; i >= 0; i--) {
        double acc = b[i];
        for (int64_t k = i + 1; k < n; k++)
            acc -= S[i * n + k] * b[k];
        b[i] = acc / S[i * n + i];
    }
}

static void lu_solve_cx(const cx *S, int64_t n, const int64_t *piv, cx *b)
{
    for (int64_t k = 0; k < n; k++) {
        int64_t p = piv[k];
        if (p != k) {
            cx tmp = b[k];
            b[k] = b[p];
            b[p] = tmp;
        }
    }
    for (int64_t i = 0; i < n; i++) {
        cx acc = b[i];
        for (int64_t k = 0; k < i; k++)
            acc = cx_sub(acc, cx_mul(S[i * n + k], b[k]));
        b[i] = acc;
    }
    for (int64_t i = n - 1; i >= 0; i--) {
        cx acc = b[i];
        for (int64_t k = i + 1; k < n; k++)
            acc = cx_sub(acc, cx_mul(S[i * n + k], b[k]));
        b[i] = cx_div(acc, S[i * n + i]);
    }
}

static inline double mass_ij(const rc_model *A, int64_t i, int64_t j)
{
    return A->coupled ? A->mfull[i * A->n + j] : (i == j ? A->mass[i] : 0.0);
}

/* S = lam^2 M_ff + lam C_ff + K_ff over the free DOFs (radau._assemble) */
static void assemble_real(const rc_model *A, double lam, const double *K, double *S, const rc_radau *w)
{
    int64_t n = A->n, nf = w->nf;
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        for (int64_t b = 0; b < nf; b++) {
            int64_t j = w->free_idx[b];
            S[a * nf + b] = lam * lam * mass_ij(A, i, j) + lam * A->lin_C[i * n + j] + K[i * n + j];
        }
    }
}

static void assemble_cx(const rc_model *A, cx lam, const double *K, cx *S, const rc_radau *w)
{
    int64_t n = A->n, nf = w->nf;
    cx lam2 = cx_mul(lam, lam);
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        for (int64_t b = 0; b < nf; b++) {
            int64_t j = w->free_idx[b];
            S[a * nf + b] = cx_add(cx_add(cx_mul(lam2, cx_real(mass_ij(A, i, j))),
                                          cx_mul(lam, cx_real(A->lin_C[i * n + j]))),
                                   cx_real(K[i * n + j]));
        }
    }
}

/* The columns each free row of the solves visits, ascending: the prescribed
 * ones and the free ones where M or C is nonzero now. The terms left out are
 * exact zeros, so the sums are those over every column, bit for bit. Set
 * with each factorisation, which holds M and C as they are now too. */
static void solve_pattern(const rc_model *A, rc_radau *w)
{
    int64_t n = A->n, k = 0;
    for (int64_t a = 0; a < w->nf; a++) {
        int64_t i = w->free_idx[a];
        w->sv_ptr[a] = k;
        for (int64_t j = 0; j < n; j++) {
            double mij = mass_ij(A, i, j), cij = A->lin_C[i * n + j];
            if (A->prescribed[j] || mij != 0.0 || cij != 0.0) {
                w->sv_col[k] = j;
                w->sv_m[k] = mij;
                w->sv_c[k] = cij;
                w->sv_pre[k++] = A->prescribed[j] != 0;
            }
        }
    }
    w->sv_ptr[w->nf] = k;
}

/* z = (lam I - J)^-1 r for the engine's Jacobian (radau._solve). The
 * velocity combination v_j = r_(n+j) + lam r_j is formed once per column and
 * the real matrices scale it in real arithmetic: the same operations, in the
 * same order, as a complex product with a zero imaginary part. */
static void solve_real(const rc_model *A, double lam, const double *S, const int64_t *piv, const double *K,
                       const double *r, double *z, double *rhs_f, rc_radau *w)
{
    int64_t n = A->n, m = w->m, nf = w->nf;
    double *v = w->vr;
    for (int64_t i = 0; i < n; i++)
        if (A->prescribed[i]) {
            z[n + i] = r[n + i] / lam;
            z[i] = (r[i] + z[n + i]) / lam;
        } else {
            v[i] = r[n + i] + lam * r[i];
        }
    for (int64_t i = 2 * n; i < m; i++)
        z[i] = r[i] / lam;
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        const double *Ki = K + i * n;
        double acc = 0.0 * lam;
        for (int64_t k = w->sv_ptr[a]; k < w->sv_ptr[a + 1]; k++) {
            int64_t j = w->sv_col[k];
            if (w->sv_pre[k])
                acc -= Ki[j] * z[j] + w->sv_c[k] * z[n + j];
            else
                acc += w->sv_m[k] * v[j] + w->sv_c[k] * r[j];
        }
        rhs_f[a] = acc;
    }
    rc_lu_solve(S, nf, piv, rhs_f);
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        z[i] = rhs_f[a];
        z[n + i] = lam * rhs_f[a] - r[i];
    }
}

static void solve_cx(const rc_model *A, cx lam, const cx *S, const int64_t *piv, const double *K,
                     const cx *r, cx *z, cx *rhs_f, rc_radau *w)
{
    int64_t n = A->n, m = w->m, nf = w->nf;
    cx *v = w->vc;
    for (int64_t i = 0; i < n; i++)
        if (A->prescribed[i]) {
            z[n + i] = cx_div(r[n + i], lam);
            z[i] = cx_div(cx_add(r[i], z[n + i]), lam);
        } else {
            v[i] = cx_add(r[n + i], cx_mul(lam, r[i]));
        }
    for (int64_t i = 2 * n; i < m; i++)
        z[i] = cx_div(r[i], lam);
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        const double *Ki = K + i * n;
        cx acc = cx_mul(cx_real(0.0), lam);
        for (int64_t k = w->sv_ptr[a]; k < w->sv_ptr[a + 1]; k++) {
            int64_t j = w->sv_col[k];
            double cij = w->sv_c[k];
            if (w->sv_pre[k]) {
                acc.re -= Ki[j] * z[j].re + cij * z[n + j].re;
                acc.im -= Ki[j] * z[j].im + cij * z[n + j].im;
            } else {
                double mij = w->sv_m[k];
                acc.re += mij * v[j].re + cij * r[j].re;
                acc.im += mij * v[j].im + cij * r[j].im;
            }
        }
        rhs_f[a] = acc;
    }
    lu_solve_cx(S, nf, piv, rhs_f);
    for (int64_t a = 0; a < nf; a++) {
        int64_t i = w->free_idx[a];
        z[i] = rhs_f[a];
        z[n + i] = cx_sub(cx_mul(lam, rhs_f[a]), r[i]);
    }
}

/* Weights of the Radau IIA stages (nodes c1, c2, 1) in the collocation
 * polynomial at fraction th of the step. */
static void colloc_weights(double th, double c1, double c2, double *l1, double *l2, double *l3)
{
    *l1 = th * (th - c2) * (th - 1.0) / (c1 * (c1 - c2) * (c1 - 1.0));
    *l2 = th * (th - c1) * (th - 1.0) / (c2 * (c2 - c1) * (c2 - 1.0));
    *l3 = th * (th - c1) * (th - c2) / ((1.0 - c1) * (1.0 - c2));
}

static double rms(const double *e, const double *sc, int64_t nc)
{
    double acc = 0.0;
    for (int64_t i = 0; i < nc; i++) {
        double a = e[i] / sc[i];
        acc += a * a;
    }
    return fmax(sqrt(acc / (double)nc), 1e-10);
}

/* rc_radau_advance; with n_out > 0 also the dense output: y at each t_out[k]
 * (increasing, in (t0, t1], the last t1) from the collocation polynomial of
 * the step that covers it, into row k of y_out (n_out x the state length). */
static int radau_run(const rc_model *A, rc_radau *w, double *y, const double *u, double t0, double t1,
                     double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
                     double *out, int64_t *counts, int64_t n_out, const double *t_out, double *y_out)
{
    const double *cf = w->coef;
    const double C1 = cf[0], C2 = cf[1];
    const double T11 = cf[2], T12 = cf[3], T13 = cf[4], T21 = cf[5], T22 = cf[6], T23 = cf[7],
                 T31 = cf[8], T32 = cf[9], T33 = cf[10];
    const double TI11 = cf[11], TI12 = cf[12], TI13 = cf[13], TI21 = cf[14], TI22 = cf[15],
                 TI23 = cf[16], TI31 = cf[17], TI32 = cf[18], TI33 = cf[19];
    const double U1 = cf[20], ALPHA = cf[21], BETA = cf[22], DD1 = cf[23], DD2 = cf[24], DD3 = cf[25];
    int64_t n = A->n, m = w->m, nc = 2 * n, ne = A->n_el;
    double *meta = w->carry, *Kc = w->Kc, *S1 = w->S1;
    cx *S2 = w->S2, *rc = w->rc, *dc = w->dc;
    int64_t *kreg = w->kreg, *reg0 = w->reg0;
    double *wk = w->work;
    double *f0 = wk, *P1 = wk + m, *P2 = wk + 2 * m, *P3 = wk + 3 * m, *W1 = wk + 4 * m,
           *W2 = wk + 5 * m, *W3 = wk + 6 * m, *F1 = wk + 7 * m, *F2 = wk + 8 * m, *F3 = wk + 9 * m,
           *yt = wk + 10 * m, *r1 = wk + 11 * m, *d1 = wk + 12 * m, *yn = wk + 13 * m,
           *ev = wk + 14 * m;
    double *Z1 = w->Zp, *Z2 = w->Zp + m, *Z3 = w->Zp + 2 * m;
    size_t mb = (size_t)m * sizeof(double), elb = (size_t)(ne * RC_N_EL_OUT) * sizeof(double);
    int status = RC_OK;
    int continues = meta[CARRY_VALID] == 1.0 && fabs(t0 - meta[CARRY_T]) <= 1e-12 * fmax(1.0, fabs(t0));
    meta[CARRY_VALID] = 0.0;
    int same = 1;
    for (int64_t i = 0; i < m; i++)
        if (y[i] != w->y_end[i]) {
            same = 0;
            break;
        }
    if (same)
        for (int64_t i = 0; i < n; i++)
            if (u[i] != w->u_end[i]) {
                same = 0;
                break;
            }
    int have_prev = continues && same && meta[CARRY_SMOOTH] == 1.0;
    double h_prev = meta[CARRY_H_PREV];
    double *sc = w->sc;
    for (int64_t i = 0; i < m; i++)
        sc[i] = i < n ? tol * A->pos_scale[i] : (i < 2 * n ? tol * A->vel_scale[i - n] : INFINITY);
    double eps = 2.2e-16;
    double rtoll = 0.1 * pow(tol, 2.0 / 3.0);
    double fnewt = fmax(10.0 * eps / rtoll, fmin(0.03, sqrt(rtoll)));
    if (h <= 0.0)
        h = 0.1 * h_max;
    double t = t0;
    int64_t acc = 0, rej = 0;
    double h_next = h;
    int fresh = 1, first = !(continues && same), rejected = 0;
    double h_fact, faccon;
    rc_rhs(A, y, u, f0, Q, el_out);
    memcpy(w->el_out0, el_out, elb);
    int same_branches = 1;
    for (int64_t e = 0; e < ne; e++) {
        reg0[e] = (int64_t)el_out[e * RC_N_EL_OUT + RC_EL_REGION];
        if (reg0[e] != kreg[e])
            same_branches = 0;
    }
    if (continues && same_branches) {
        h_fact = meta[CARRY_H_FACT];
        faccon = meta[CARRY_FACCON];
    } else {
        rc_elastic_stiffness(A, y, w->el_out0, Kc);
        memcpy(kreg, reg0, (size_t)ne * sizeof(int64_t));
        h_fact = -1.0;
        faccon = 1.0;
    }
    double theta = 0.0;
    int64_t k_out = 0;
    while (t < t1) {
        double h_prop;
        int last;
        int go = rc_trial_step(acc + rej, max_steps, &t, t1, &h, h_max, &h_prop, &last);
        if (go < 0)
            break;
        if (go > 0) {
            status = go;
            if (go == RC_STEP_UNDERFLOW)
                h_next = h;
            goto done;
        }
        if (!last) {
            /* the rest of the interval in equal steps no longer than h (as
             * many as clipping the last one takes): a step size that holds
             * keeps its factorisations across the interval's end */
            double k = ceil((t1 - t) / h - 1e-6);
            if (k <= 1.0) {
                h = t1 - t;
                last = 1;
            } else {
                h = (t1 - t) / k;
            }
        }
        if (fabs(h - h_fact) > 1e-6 * h) {
            factorise(A, w, h);
            h_fact = h;
        }
        if (have_prev) {
            double q = h / h_prev;
            for (int j = 0; j < 3; j++) {
                double l1, l2, l3;
                colloc_weights(1.0 + (j == 0 ? C1 : (j == 1 ? C2 : 1.0)) * q, C1, C2, &l1, &l2, &l3);
                double *row = j == 0 ? P1 : (j == 1 ? P2 : P3);
                for (int64_t i = 0; i < m; i++)
                    row[i] = l1 * Z1[i] + l2 * Z2[i] + (l3 - 1.0) * Z3[i];
            }
            memcpy(Z1, P1, mb);
            memcpy(Z2, P2, mb);
            memcpy(Z3, P3, mb);
        } else {
            for (int64_t i = 0; i < m; i++) {
                Z1[i] = C1 * h * f0[i];
                Z2[i] = C2 * h * f0[i];
                Z3[i] = h * f0[i];
            }
        }
        for (int64_t i = 0; i < m; i++) {
            W1[i] = TI11 * Z1[i] + TI12 * Z2[i] + TI13 * Z3[i];
            W2[i] = TI21 * Z1[i] + TI22 * Z2[i] + TI23 * Z3[i];
            W3[i] = TI31 * Z1[i] + TI32 * Z2[i] + TI33 * Z3[i];
        }
        faccon = pow(fmax(faccon, eps), 0.8);
        theta = 0.0;
        double dynold = 1.0, thqold = 1.0;
        int converged = 0, newt = 0;
        double lam1 = U1 / h_fact;
        cx lam2 = cx_div(cx_of(ALPHA, -BETA), cx_real(h_fact));
        while (newt < NEWTON_MAX) {
            for (int64_t i = 0; i < m; i++)
                yt[i] = y[i] + Z1[i];
            rc_rhs_stage(A, yt, u, F1, Q, el_out);
            for (int64_t i = 0; i < m; i++)
                yt[i] = y[i] + Z2[i];
            rc_rhs_stage(A, yt, u, F2, Q, el_out);
            for (int64_t i = 0; i < m; i++)
                yt[i] = y[i] + Z3[i];
            rc_rhs_stage(A, yt, u, F3, Q, el_out);
            for (int64_t i = 0; i < m; i++) {
                double g1 = TI11 * F1[i] + TI12 * F2[i] + TI13 * F3[i];
                double g2 = TI21 * F1[i] + TI22 * F2[i] + TI23 * F3[i];
                double g3 = TI31 * F1[i] + TI32 * F2[i] + TI33 * F3[i];
                r1[i] = g1 - U1 / h * W1[i];
                rc[i] = cx_of(g2 - (ALPHA * W2[i] + BETA * W3[i]) / h,
                              g3 - (-BETA * W2[i] + ALPHA * W3[i]) / h);
            }
            solve_real(A, lam1, S1, w->p1, Kc, r1, d1, w->b1, w);
            solve_cx(A, lam2, S2, w->p2, Kc, rc, dc, w->b2, w);
            double dyno = 0.0;
            int finite = 1;
            for (int64_t i = 0; i < nc; i++) {
                double a1 = d1[i] / sc[i], a2 = dc[i].re / sc[i], a3 = dc[i].im / sc[i];
                dyno += a1 * a1 + a2 * a2 + a3 * a3;
                if (!(isfinite(d1[i]) && isfinite(dc[i].re) && isfinite(dc[i].im)))
                    finite = 0;
            }
            dyno = sqrt(dyno / (double)(3 * nc));
            if (!finite)
                break;
            if (newt >= 1) {
                double thq = dyno / dynold;
                theta = newt == 1 ? thq : sqrt(thq * thqold);
                thqold = thq;
                if (theta < 0.99) {
                    faccon = theta / (1.0 - theta);
                    double dyth = faccon * dyno * int_power(theta, NEWTON_MAX - 1 - newt) / fnewt;
                    if (dyth >= 1.0)
                        break;
                } else {
                    break;
                }
            }
            dynold = fmax(dyno, eps);
            for (int64_t i = 0; i < m; i++) {
                W1[i] += d1[i];
                W2[i] += dc[i].re;
                W3[i] += dc[i].im;
                Z1[i] = T11 * W1[i] + T12 * W2[i] + T13 * W3[i];
                Z2[i] = T21 * W1[i] + T22 * W2[i] + T23 * W3[i];
                Z3[i] = T31 * W1[i] + T32 * W2[i] + T33 * W3[i];
            }
            newt++;
            if (faccon * dyno <= fnewt) {
                converged = 1;
                break;
            }
        }
        if (!converged) {
            have_prev = 0;
            if (h < 1e-12) {
                status = RC_NONFINITE;
                h_next = h;
                goto done;
            }
            h *= 0.5;
            faccon = 1.0;
            rej++;
            rejected = 1;
            fresh = 0;
            continue;
        }
        for (int64_t i = 0; i < m; i++)
            r1[i] = f0[i] + (DD1 * Z1[i] + DD2 * Z2[i] + DD3 * Z3[i]) / h;
        solve_real(A, lam1, S1, w->p1, Kc, r1, ev, w->b1, w);
        double err = rms(ev, sc, nc);
        for (int64_t i = 0; i < m; i++)
            yn[i] = y[i] + Z3[i];
        /* RADAU5's second estimate, on the first step of an integration or
         * after a rejection (a call that continues the last one is not a new
         * integration: its steps are the uninterrupted run's) */
        if (err >= 1.0 && (first || rejected)) {
            for (int64_t i = 0; i < m; i++)
                yt[i] = y[i] + ev[i];
            rc_rhs_stage(A, yt, u, F1, Q, el_out);
            for (int64_t i = 0; i < m; i++)
                r1[i] = F1[i] + (DD1 * Z1[i] + DD2 * Z2[i] + DD3 * Z3[i]) / h;
            solve_real(A, lam1, S1, w->p1, Kc, r1, ev, w->b1, w);
            err = rms(ev, sc, nc);
        }
        double fac = fmin(0.9, 0.9 * (2 * NEWTON_MAX + 1) / (double)(2 * NEWTON_MAX + newt));
        if (!(err < 1.0)) {
            have_prev = 0;
            h = h * fmax(0.2, fac * pow(err, -0.25));
            rej++;
            rejected = 1;
            fresh = 0;
            continue;
        }
        rc_rhs(A, yn, u, F1, Q, el_out);
        int changed = 0, contact = 0;   /* a law changed branch / a contact changed side */
        for (int64_t e = 0; e < ne; e++) {
            int64_t r = (int64_t)el_out[e * RC_N_EL_OUT + RC_EL_REGION];
            changed |= r != reg0[e];
            reg0[e] = r;
            contact |= el_out[e * RC_N_EL_OUT + RC_EL_SIDE] != w->el_out0[e * RC_N_EL_OUT + RC_EL_SIDE]
                       && rc_has_contact(A, e);
        }
        contact &= w->stop_at_contact && n_out == 0;
        double t_new = last ? t1 : t + h;
        for (; k_out < n_out && t_out[k_out] <= t_new; k_out++) {
            double *row = y_out + k_out * m;
            if (t_out[k_out] == t_new) {
                memcpy(row, yn, mb);
                continue;
            }
            double l1, l2, l3;
            colloc_weights((t_out[k_out] - t) / h, C1, C2, &l1, &l2, &l3);
            for (int64_t i = 0; i < m; i++)
                row[i] = y[i] + l1 * Z1[i] + l2 * Z2[i] + l3 * Z3[i];
        }
        have_prev = !changed;
        h_prev = h;
        t = t_new;
        memcpy(y, yn, mb);
        memcpy(f0, F1, mb);
        acc++;
        first = rejected = 0;
        fresh = 1;
        memcpy(w->el_out0, el_out, elb);
        if (changed || theta > THETA_JAC) {
            rc_elastic_stiffness(A, y, w->el_out0, Kc);
            memcpy(kreg, reg0, (size_t)ne * sizeof(int64_t));
            h_fact = -1.0;
            if (changed)
                faccon = 1.0;
        }
        double hnew = h * fmin(5.0, fmax(0.2, fac * pow(err, -0.25)));
        if (h_fact > 0.0 && 1.0 <= hnew / h && hnew / h <= 1.2)
            hnew = h;
        if (last) {
            h_next = fmax(h_prop, hnew);
            break;
        }
        h = hnew;
        h_next = h;
        if (contact)
            break;
    }
    if (!fresh) {
        double p[3];
        rc_internal_forces(A, y, Q, el_out, p);
    }
    memcpy(w->y_end, y, mb);
    memcpy(w->u_end, u, (size_t)n * sizeof(double));
    meta[CARRY_VALID] = 1.0;
    meta[CARRY_H_FACT] = h_fact;
    meta[CARRY_SMOOTH] = have_prev ? 1.0 : 0.0;
    meta[CARRY_H_PREV] = h_prev;
    meta[CARRY_T] = t;
    meta[CARRY_FACCON] = faccon;
    out[0] = t;
    out[1] = h_next;
    counts[0] = acc;
    counts[1] = rej;
    return RC_OK;
done:
    {
        double p[3];
        rc_internal_forces(A, y, Q, el_out, p);
    }
    out[0] = t;
    out[1] = status == RC_TOO_MANY_STEPS ? h_next : h;
    counts[0] = acc;
    counts[1] = rej;
    return status;
}

/* The real and complex factorisations of the step h from the Jacobian Kc,
 * with their solve pattern. */
static void factorise(const rc_model *A, rc_radau *w, double h)
{
    const double U1 = w->coef[20], ALPHA = w->coef[21], BETA = w->coef[22];
    solve_pattern(A, w);
    assemble_real(A, U1 / h, w->Kc, w->S1, w);
    rc_lu(w->S1, w->nf, w->p1);
    assemble_cx(A, cx_div(cx_of(ALPHA, -BETA), cx_real(h)), w->Kc, w->S2, w);
    lu_cx(w->S2, w->nf, w->p2);
}

int rc_radau_advance(const rc_model *A, rc_radau *w, double *y, const double *u, double t0, double t1,
                     double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
                     double *out, int64_t *counts)
{
    return radau_run(A, w, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out, out, counts, 0, NULL, NULL);
}

int rc_radau_dense(const rc_model *A, rc_radau *w, double *y, const double *u, double t0, int64_t n_out,
                   const double *t_out, double *y_out, double tol, double h, double h_max, int64_t max_steps,
                   double *Q, double *el_out, double *out, int64_t *counts)
{
    if (!rc_grid_ok(t0, n_out, t_out))
        return -1;
    return radau_run(A, w, y, u, t0, t_out[n_out - 1], tol, h, h_max, max_steps, Q, el_out, out, counts,
                     n_out, t_out, y_out);
}
