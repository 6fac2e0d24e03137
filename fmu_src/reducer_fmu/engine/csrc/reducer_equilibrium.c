/* reducer_core: the static equilibrium under load, Q_f(q, v) + u_f = (M a)_f
 * on the free coordinates at the state's speeds, a the rigid accelerations
 * (the orbiting pairs' centripetal ones; engine/equilibrium.py states the
 * method): Newton's method with the elements' current stiffness as Jacobian,
 * an element inside its backlash counted with its contact stiffness, the
 * step doubled while the residual does not change (a gap closing), an orbit
 * mesh inside its backlash entered as the spring of one flank extended from
 * that flank's edge, and load continuation from 100 x the load when the
 * plain iteration does not converge. */
#include "reducer_core.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define ELO(e, c) el[(e) * RC_N_EL_OUT + (c)]

typedef struct {
    int64_t n, nf;
    int64_t *free, *piv;
    double *Q, *el, *K, *Kff, *R, *Rprev, *dq, *g, *col, *scale;
    unsigned char *tried;       /* orbit meshes: bit 0 flank +1 tried, bit 1 flank -1 */
    signed char *virt;          /* orbit meshes: flank treated as a spring this iteration (0: none) */
} eq_work;

static void eq_free(eq_work *w)
{
    free(w->free); free(w->piv); free(w->Q); free(w->el); free(w->K); free(w->Kff); free(w->R);
    free(w->Rprev); free(w->dq); free(w->g); free(w->col); free(w->scale); free(w->tried); free(w->virt);
}

static int eq_alloc(eq_work *w, const rc_model *A)
{
    int64_t n = A->n, ne = A->n_el + 1;
    memset(w, 0, sizeof *w);
    w->n = n;
    w->free = malloc((size_t)n * sizeof(int64_t));
    w->piv = malloc((size_t)n * sizeof(int64_t));
    w->Q = malloc((size_t)n * sizeof(double));
    w->el = calloc((size_t)(ne * RC_N_EL_OUT), sizeof(double));
    w->K = malloc((size_t)(n * n) * sizeof(double));
    w->Kff = malloc((size_t)(n * n) * sizeof(double));
    w->R = malloc((size_t)n * sizeof(double));
    w->Rprev = malloc((size_t)n * sizeof(double));
    w->dq = malloc((size_t)n * sizeof(double));
    w->g = malloc((size_t)n * sizeof(double));
    w->col = malloc((size_t)n * sizeof(double));
    w->scale = malloc((size_t)n * sizeof(double));
    w->tried = calloc((size_t)ne, 1);
    w->virt = calloc((size_t)ne, 1);
    if (!(w->free && w->piv && w->Q && w->el && w->K && w->Kff && w->R && w->Rprev && w->dq && w->g
          && w->col && w->scale && w->tried && w->virt)) {
        eq_free(w);
        return -1;
    }
    w->nf = 0;
    for (int64_t i = 0; i < n; i++)
        if (!A->prescribed[i]) {
            w->scale[w->nf] = A->pos_scale[i];
            w->free[w->nf++] = i;
        }
    return 0;
}

/* 1-norm condition number of the factored matrix (original 1-norm a1). */
static double condition(const double *S, int64_t nf, const int64_t *piv, double a1, double *col)
{
    double inv1 = 0.0;
    for (int64_t j = 0; j < nf; j++) {
        for (int64_t i = 0; i < nf; i++)
            col[i] = i == j ? 1.0 : 0.0;
        rc_lu_solve(S, nf, piv, col);
        double s = 0.0;
        for (int64_t i = 0; i < nf; i++)
            s += fabs(col[i]);
        inv1 = fmax(inv1, s);
    }
    return a1 * inv1;
}

/* R -= (M a)_f with a the rigid acceleration of the orbiting pairs at y:
 * -radius w^2 (cos, sin)(theta + phase), theta and w the crank's angle and speed. */
static void orbit_inertia(const rc_model *A, int64_t n_orb, const rc_orbit *orb, const double *y, eq_work *w)
{
    int64_t n = A->n;
    for (int64_t o = 0; o < n_orb; o++) {
        int64_t dx = orb[o].x, dy = orb[o].y, c = orb[o].crank;
        double om = y[n + c];
        double ax = -orb[o].radius * om * om * cos(y[c] + orb[o].phase);
        double ay = -orb[o].radius * om * om * sin(y[c] + orb[o].phase);
        for (int64_t a = 0; a < w->nf; a++) {
            int64_t i = w->free[a];
            double mx = A->coupled ? A->mfull[i * n + dx] : (i == dx ? A->mass[i] : 0.0);
            double my = A->coupled ? A->mfull[i * n + dy] : (i == dy ? A->mass[i] : 0.0);
            w->R[a] -= mx * ax + my * ay;
        }
    }
}

/* One Newton solve from y under the load u; RC_EQ_* status. */
static int newton(const rc_model *A, eq_work *w, double *y, const double *u, int64_t n_orb,
                  const rc_orbit *orb, int64_t max_iter, double rtol, int64_t *iterations, double *worst)
{
    int64_t n = w->n, nf = w->nf;
    double *el = w->el, grow = 1.0;
    int have_prev = 0;
    memset(w->tried, 0, (size_t)(A->n_el + 1));
    if (nf == 0) {
        *iterations = 0;
        return RC_EQ_OK;
    }
    for (int64_t it = 1; it <= max_iter; it++) {
        double p[3];
        rc_internal_forces(A, y, w->Q, el, p);
        for (int64_t e = 0; e < A->n_el; e++)      /* inside a gap: the contact stiffness */
            if (ELO(e, RC_EL_SIDE) == 0.0 && A->el_gap[e] > 0.0 && A->el_kind[e] != RC_KIND_ORBIT_MESH)
                ELO(e, RC_EL_STIFFNESS) = A->el_k[3 * e] * ELO(e, RC_EL_KSCALE);
        for (int64_t a = 0; a < nf; a++)
            w->R[a] = w->Q[w->free[a]] + u[w->free[a]];
        orbit_inertia(A, n_orb, orb, y, w);
        int any_virtual = 0;
        for (int64_t e = 0; e < A->n_el; e++) {    /* orbit meshes inside their backlash */
            w->virt[e] = 0;
            if (A->el_kind[e] != RC_KIND_ORBIT_MESH || ELO(e, RC_EL_SIDE) != 0.0 || w->tried[e] == 3)
                continue;
            double d = ELO(e, RC_EL_DEFLECTION), dw = ELO(e, RC_EL_DEPTH), gap = A->el_gap[e];
            int f = gap - (d + dw) <= (d - dw) + gap ? 1 : -1;
            if (w->tried[e] & (f == 1 ? 1 : 2))
                f = -f;
            w->virt[e] = (signed char)f;
            any_virtual = 1;
            double k = A->el_k[3 * e] * ELO(e, RC_EL_KSCALE);
            ELO(e, f == 1 ? RC_EL_STIFFNESS : RC_EL_STIFFNESS_NEG) = k;
            rc_orbit_gradient(A, e, y, (double)f, w->g);
            double push = k * (d + f * dw - f * gap);
            for (int64_t a = 0; a < nf; a++)
                w->R[a] -= push * w->g[w->free[a]];
        }
        rc_elastic_stiffness(A, y, el, w->K);
        int same = have_prev;
        for (int64_t a = 0; same && a < nf; a++)
            same = w->R[a] == w->Rprev[a];
        grow = same ? 2.0 * grow : 1.0;    /* inside gaps: nothing pushes back yet */
        memcpy(w->Rprev, w->R, (size_t)nf * sizeof(double));
        have_prev = 1;
        double a1 = 0.0;
        for (int64_t b = 0; b < nf; b++) {
            double s = 0.0;
            for (int64_t a = 0; a < nf; a++) {
                w->Kff[a * nf + b] = w->K[w->free[a] * n + w->free[b]];
                s += fabs(w->Kff[a * nf + b]);
            }
            a1 = fmax(a1, s);
        }
        memcpy(w->dq, w->R, (size_t)nf * sizeof(double));
        rc_lu(w->Kff, nf, w->piv);
        int ok = 1;
        for (int64_t a = 0; ok && a < nf; a++)
            ok = w->Kff[a * nf + a] != 0.0;
        if (ok)
            rc_lu_solve(w->Kff, nf, w->piv, w->dq);
        for (int64_t a = 0; ok && a < nf; a++)
            ok = isfinite(w->dq[a]);
        if (!ok || condition(w->Kff, nf, w->piv, a1, w->col) > 1e14) {
            *iterations = it;
            return RC_EQ_SINGULAR;
        }
        int converged = 1;
        *worst = 0.0;
        for (int64_t a = 0; a < nf; a++) {      /* Q = -K dq to first order: dq balances R */
            double *q = &y[w->free[a]];
            *q += grow * w->dq[a];
            double aq = fabs(*q), spacing = nextafter(aq, INFINITY) - aq;
            converged = converged && fabs(w->dq[a]) <= fmax(rtol * w->scale[a], 4.0 * spacing);
            *worst = fmax(*worst, fabs(w->dq[a]) / w->scale[a]);
        }
        if (converged) {
            if (!any_virtual) {
                *iterations = it;
                return RC_EQ_OK;
            }
            for (int64_t e = 0; e < A->n_el; e++)   /* balanced by open flanks: try the other */
                if (w->virt[e])
                    w->tried[e] |= w->virt[e] == 1 ? 1 : 2;
        }
    }
    *iterations = max_iter;
    return RC_EQ_NO_CONVERGENCE;
}

int rc_static_equilibrium(const rc_model *A, double *y, const double *u, int64_t n_orbits,
                          const rc_orbit *orbits, int64_t max_iter, double rtol, int64_t *iterations,
                          double *worst)
{
    eq_work w;
    if (eq_alloc(&w, A) != 0)
        return RC_EQ_NO_MEMORY;
    int64_t m = 3 * A->n + 3, it = 0;
    double *y1 = malloc((size_t)m * sizeof(double)), *ul = malloc((size_t)A->n * sizeof(double));
    if (!y1 || !ul) {
        free(y1); free(ul); eq_free(&w);
        return RC_EQ_NO_MEMORY;
    }
    memcpy(y1, y, (size_t)m * sizeof(double));
    *worst = 0.0;
    int st = newton(A, &w, y1, u, n_orbits, orbits, max_iter, rtol, &it, worst);
    *iterations = it;
    if (st == RC_EQ_NO_CONVERGENCE) {
        /* load continuation: 100 x the load, where the contacts close, then
         * down to the load in eight geometric steps, each from the last */
        memcpy(y1, y, (size_t)m * sizeof(double));
        *iterations = 0;
        double plain_worst = *worst;
        for (int k = 0; k <= 8; k++) {
            double lam = k == 8 ? 1.0 : pow(10.0, 2.0 * (8 - k) / 8.0);
            for (int64_t i = 0; i < A->n; i++)
                ul[i] = lam * u[i];
            st = newton(A, &w, y1, ul, n_orbits, orbits, max_iter, rtol, &it, worst);
            *iterations += it;
            if (st != RC_EQ_OK) {
                st = RC_EQ_NO_CONVERGENCE;
                *worst = plain_worst;
                break;
            }
        }
    }
    if (st == RC_EQ_OK)
        memcpy(y, y1, (size_t)m * sizeof(double));
    free(y1);
    free(ul);
    eq_free(&w);
    return st;
}
