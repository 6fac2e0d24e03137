/* reducer_core: the embedded-pair step loop: DOPRI5 (Dormand-Prince 5(4),
 * explicit), or for a model compiled stiff ROS2 (Verwer et al. 1999, order 2,
 * L-stable; W = I - g h J solved over the free DOFs as the SPD system
 * M + g h C + (g h)^2 K by its Cholesky factor). A trial step is accepted when
 * the RMS of err_i / sc_i is <= 1 with sc_i = tol pos_scale_i (coordinates)
 * and tol vel_scale_i (velocities): tol is a relative tolerance on deflections
 * and their rates, not on absolute angles and speeds (docs/engine.md,
 * "Integrator and error control"). Steps are limited to h_max and clipped to
 * end at t1; law-branch switches (contact, damper branch, curve segment) are
 * located on the step's cubic Hermite interpolant. rc_advance_dense fills an
 * output grid from DOPRI5's continuous extension (Hairer, Norsett & Wanner,
 * Solving ODEs I, II.6: order 4) without cutting the steps at it. */
#include "reducer_core.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>


struct rc_work {
    int64_t n, m, ne;
    int stop_at_contact;      /* rc_advance returns at the first contact side change */
    double *k[7], *yt, *yn, *yh, *kd, *ke, *L, *Kc, *wscr, *Qs, *els, *el_out0, *side0;
    int64_t *reg0, *reg1, *changed;
    double *block;
    int64_t *iblock;
};

rc_work *rc_work_new(const rc_model *A)
{
    rc_work *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    int64_t n = A->n, m = rc_n_state(A), ne = A->n_el;
    w->n = n; w->m = m; w->ne = ne;
    size_t nd = 12 * (size_t)m + 2 * (size_t)(n * n) + 2 * (size_t)n + 2 * (size_t)(ne * RC_N_EL_OUT) +
                (size_t)ne + 1;
    w->block = malloc(nd * sizeof(double));
    w->iblock = malloc((3 * (size_t)ne + 1) * sizeof(int64_t));
    if (!w->block || !w->iblock) {
        rc_work_free(w);
        return NULL;
    }
    double *p = w->block;
    for (int i = 0; i < 7; i++) { w->k[i] = p; p += m; }
    w->yt = p; p += m;
    w->yn = p; p += m;
    w->yh = p; p += m;
    w->kd = p; p += m;
    w->ke = p; p += m;
    w->L = p; p += n * n;
    w->Kc = p; p += n * n;
    w->wscr = p; p += n;
    w->Qs = p; p += n;
    w->els = p; p += ne * RC_N_EL_OUT;
    w->el_out0 = p; p += ne * RC_N_EL_OUT;
    w->side0 = p;
    w->reg0 = w->iblock;
    w->reg1 = w->iblock + ne;
    w->changed = w->iblock + 2 * ne;
    return w;
}

void rc_work_stop_at_contact(rc_work *w, int on) { w->stop_at_contact = on; }

void rc_work_free(rc_work *w)
{
    if (!w)
        return;
    free(w->block);
    free(w->iblock);
    free(w);
}

/* ---- DOPRI5 ------------------------------------------------------------- */

static const double A21 = 1.0 / 5.0;
static const double A31 = 3.0 / 40.0, A32 = 9.0 / 40.0;
static const double A41 = 44.0 / 45.0, A42 = -56.0 / 15.0, A43 = 32.0 / 9.0;
static const double A51 = 19372.0 / 6561.0, A52 = -25360.0 / 2187.0, A53 = 64448.0 / 6561.0,
                    A54 = -212.0 / 729.0;
static const double A61 = 9017.0 / 3168.0, A62 = -355.0 / 33.0, A63 = 46732.0 / 5247.0,
                    A64 = 49.0 / 176.0, A65 = -5103.0 / 18656.0;
static const double B1 = 35.0 / 384.0, B3 = 500.0 / 1113.0, B4 = 125.0 / 192.0,
                    B5 = -2187.0 / 6784.0, B6 = 11.0 / 84.0;
static const double E1 = 71.0 / 57600.0, E3 = -71.0 / 16695.0, E4 = 71.0 / 1920.0,
                    E5 = -17253.0 / 339200.0, E6 = 22.0 / 525.0, E7 = -1.0 / 40.0;
/* the continuous extension's fifth coefficient (Hairer's DOPRI5 code, CONTD5) */
static const double D1 = -12715105075.0 / 11282082432.0, D3 = 87487479700.0 / 32700410799.0,
                    D4 = -10690763975.0 / 1880347072.0, D5 = 701980252875.0 / 199316789632.0,
                    D6 = -1453857185.0 / 822651844.0, D7 = 69997945.0 / 29380423.0;

static void dopri5_trial(const rc_model *A, const double *y, const double *u, double h, rc_work *w,
                         double *Q, double *el_out, int64_t nc)
{
    int64_t m = w->m;
    double *k1 = w->k[0], *k2 = w->k[1], *k3 = w->k[2], *k4 = w->k[3], *k5 = w->k[4],
           *k6 = w->k[5], *k7 = w->k[6], *yt = w->yt, *yn = w->yn;
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * A21 * k1[i];
    rc_rhs_stage(A, yt, u, k2, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i]);
    rc_rhs_stage(A, yt, u, k3, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    rc_rhs_stage(A, yt, u, k4, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    rc_rhs_stage(A, yt, u, k5, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    rc_rhs_stage(A, yt, u, k6, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        yn[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    rc_rhs(A, yn, u, k7, Q, el_out);
    double *ke = w->ke;     /* the error estimate; the stages stay for the continuous extension */
    for (int64_t i = 0; i < nc; i++)
        ke[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
    for (int64_t i = 3 * A->n + 3; i < m; i++)     /* the hysteresis forces' error estimates */
        ke[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
}

/* The fifth term of the accepted step's continuous extension into w->kd. */
static void dopri5_extension(rc_work *w, double h)
{
    const double *k1 = w->k[0], *k3 = w->k[2], *k4 = w->k[3], *k5 = w->k[4], *k6 = w->k[5], *k7 = w->k[6];
    for (int64_t i = 0; i < w->m; i++)
        w->kd[i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
}

/* ---- ROS2 (Verwer et al. 1999) ------------------------------------------ */

#define ROS_G (1.0 + 1.0 / sqrt(2.0))

static void ros2_factor(const rc_model *A, double gh, double *L, const double *K)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < n; i++)        /* a prescribed DOF: an identity row and column */
        for (int64_t j = 0; j < n; j++) {
            double mij = A->coupled ? A->mfull[i * n + j] : (i == j ? A->mass[i] : 0.0);
            L[i * n + j] = A->prescribed[i] || A->prescribed[j] ? (i == j ? 1.0 : 0.0)
                : mij + gh * A->lin_C[i * n + j] + gh * gh * K[i * n + j];
        }
    if (!rc_cholesky(L, n))                /* not positive definite: the trial step goes non-finite */
        for (int64_t i = 0; i < n; i++)
            if (!A->prescribed[i])
                L[i * n + i] = NAN;
}

static void ros2_w_solve(const rc_model *A, const double *L, const double *K, double gh,
                         const double *f, double *out, double *r, int64_t m)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < m; i++)
        out[i] = f[i];
    for (int64_t i = 0; i < n; i++) {
        if (A->prescribed[i])
            continue;
        double acc = 0.0;
        for (int64_t j = 0; j < n; j++) {
            acc -= gh * K[i * n + j] * f[j];
            if (!A->prescribed[j]) {
                double mij = A->coupled ? A->mfull[i * n + j] : (i == j ? A->mass[i] : 0.0);
                acc += mij * f[n + j];
            }
        }
        r[i] = acc;
    }
    for (int64_t i = 0; i < n; i++) {
        if (A->prescribed[i]) {
            r[i] = 0.0;
            continue;
        }
        double acc = r[i];
        for (int64_t k = 0; k < i; k++)
            acc -= L[i * n + k] * r[k];
        r[i] = acc / L[i * n + i];
    }
    for (int64_t i = n - 1; i >= 0; i--) {
        if (A->prescribed[i])
            continue;
        double acc = r[i];
        for (int64_t k = i + 1; k < n; k++)
            acc -= L[k * n + i] * r[k];
        r[i] = acc / L[i * n + i];
    }
    for (int64_t i = 0; i < n; i++) {
        if (!A->prescribed[i]) {
            out[n + i] = r[i];
            out[i] = f[i] + gh * r[i];
        }
    }
}

static void ros2_trial(const rc_model *A, const double *y, const double *u, double h, rc_work *w,
                       double *Q, double *el_out)
{
    int64_t m = w->m, n = A->n;
    double *k1 = w->k[0], *k2 = w->k[1], *k3 = w->k[2], *k4 = w->k[3], *k7 = w->k[6],
           *yt = w->yt, *yn = w->yn;
    rc_elastic_stiffness(A, y, w->el_out0, w->Kc);
    ros2_factor(A, h * ROS_G, w->L, w->Kc);
    ros2_w_solve(A, w->L, w->Kc, h * ROS_G, k1, k2, w->wscr, m);
    for (int64_t i = 0; i < m; i++)
        yt[i] = y[i] + h * k2[i];
    rc_rhs_stage(A, yt, u, k3, Q, el_out);
    for (int64_t i = 0; i < m; i++)
        k3[i] -= 2.0 * k2[i];
    ros2_w_solve(A, w->L, w->Kc, h * ROS_G, k3, k4, w->wscr, m);
    for (int64_t i = 0; i < m; i++) {
        yn[i] = y[i] + 1.5 * h * k2[i] + 0.5 * h * k4[i];
        w->ke[i] = 0.5 * h * (k2[i] + k4[i]);
    }
    rc_rhs(A, yn, u, k7, Q, el_out);
    for (int64_t i = 2 * n; i < m; i++)
        yn[i] = y[i] + 0.5 * h * (k1[i] + k7[i]);
}

/* ---- shared stepping ---------------------------------------------------- */

int rc_clip_step(double t, double t1, double *h, double h_max, double *h_prop, int *last)
{
    *h_prop = fmin(*h, h_max);
    *h = *h_prop;
    *last = 0;
    if (t + *h >= t1 - 1e-15 * fmax(1.0, fabs(t1))) {
        *h = t1 - t;
        *last = 1;
    }
    if (*h < 1e-14)
        return *last ? 1 : 2;
    return 0;
}

int rc_grid_ok(double t0, int64_t n_out, const double *t_out)
{
    if (n_out < 1 || !(t_out[0] > t0))
        return 0;
    for (int64_t k = 1; k < n_out; k++)
        if (!(t_out[k] > t_out[k - 1]))
            return 0;
    return 1;
}

/* Before each trial step of a loop: the step budget, then the step clipped
 * to end exactly at t1 (rc_clip_step). Returns 0 to take the trial step, -1
 * when the interval is done (t set to t1), or the failure status. */
int rc_trial_step(int64_t n_steps, int64_t max_steps, double *t, double t1, double *h, double h_max,
                  double *h_prop, int *last)
{
    if (n_steps >= max_steps)
        return RC_TOO_MANY_STEPS;
    int code = rc_clip_step(*t, t1, h, h_max, h_prop, last);
    if (code == 1) {
        *t = t1;
        return -1;
    }
    return code == 2 ? RC_STEP_UNDERFLOW : 0;
}

/* The branches reg1 of every element from el_out; the elements whose branch
 * differs from reg0 go to changed. Returns their count. */
static int64_t changed_elements(const rc_model *A, const double *el_out, const int64_t *reg0, int64_t *reg1,
                            int64_t *changed)
{
    int64_t k = 0;
    for (int64_t e = 0; e < A->n_el; e++) {
        reg1[e] = (int64_t)el_out[e * RC_N_EL_OUT + RC_EL_REGION];
        if (reg1[e] != reg0[e])
            changed[k++] = e;
    }
    return k;
}

/* The step's cubic Hermite interpolant (y0, f0, y1, f1) at fraction th, first
 * k_end components. */
static void interpolate(double th, double h, const double *y0, const double *f0, const double *y1,
                        const double *f1, double *out, int64_t k_end)
{
    double h00 = (1 + 2 * th) * ((1 - th) * (1 - th));
    double h10 = th * ((1 - th) * (1 - th));
    double h01 = th * th * (3 - 2 * th);
    double h11 = th * th * (th - 1);
    for (int64_t i = 0; i < k_end; i++)
        out[i] = h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i];
}

/* Fraction of the step at which the first of the changed elements leaves its
 * branch reg0, by bisection on the step's cubic Hermite interpolant (y0, f0,
 * y1, f1) to 1e-12 of the step. */
static double locate_switch(const rc_model *A, double h, const double *y0, const double *f0,
                            const double *y1, const double *f1, const int64_t *reg0,
                            const int64_t *changed, int64_t n_changed, double *yh, int64_t *reg1,
                            double *Qs, double *els)
{
    double lo = 0.0, hi = 1.0;
    while (hi - lo > 1e-12) {
        double th = 0.5 * (lo + hi);
        interpolate(th, h, y0, f0, y1, f1, yh, 2 * A->n);
        rc_regions(A, yh, changed, n_changed, reg1, Qs, els);
        int same = 1;
        for (int64_t k = 0; k < n_changed; k++) {
            int64_t e = changed[k];
            if (reg1[e] != reg0[e])
                same = 0;
        }
        if (same)
            lo = th;
        else
            hi = th;
    }
    return hi;
}

/* The state at fraction th of an accepted DOPRI5 step from y0 (slope f0) to
 * y1 (slope f1), kd its continuous extension's fifth term, into out. */
static void dopri5_dense(double th, double h, const double *y0, const double *f0, const double *y1,
                         const double *f1, const double *kd, double *out, int64_t m)
{
    double th1 = 1.0 - th;
    for (int64_t i = 0; i < m; i++) {
        double dy = y1[i] - y0[i], b = h * f0[i] - dy;
        out[i] = y0[i] + th * (dy + th1 * (b + th * ((dy - h * f1[i] - b) + th1 * kd[i])));
    }
}

static int explicit_run(const rc_model *A, rc_work *w_in, double *y, const double *u, double t0, double t1,
                        double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
                        double *out, int64_t *counts, int64_t n_out, const double *t_out, double *y_out)
{
    rc_work *w = w_in ? w_in : rc_work_new(A);
    if (!w)
        return RC_NONFINITE;
    int64_t n = A->n, m = w->m, nc = 2 * n, ne = A->n_el;
    int stiff = A->stiff;
    double expo = stiff ? 0.5 : 0.2;
    double *k1 = w->k[0], *ke = w->ke, *k7 = w->k[6], *yn = w->yn;
    int64_t *reg0 = w->reg0, *reg1 = w->reg1, k_out = 0;
    int retry_event = 0, fresh = 1, status = RC_OK;
    double h_resume = 0.0;
    if (h <= 0.0)
        h = 0.1 * h_max;
    double t = t0;
    int64_t acc = 0, rej = 0;
    double h_next = h;
    rc_rhs(A, y, u, k1, Q, el_out);
    memcpy(w->el_out0, el_out, (size_t)(ne * RC_N_EL_OUT) * sizeof(double));
    for (int64_t e = 0; e < ne; e++) {
        reg0[e] = (int64_t)el_out[e * RC_N_EL_OUT + RC_EL_REGION];
        w->side0[e] = el_out[e * RC_N_EL_OUT + RC_EL_SIDE];
    }
    while (t < t1) {
        double h_prop;
        int last;
        int go = rc_trial_step(acc + rej, max_steps, &t, t1, &h, h_max, &h_prop, &last);
        if (go != 0) {
            status = go < 0 ? RC_OK : go;
            if (go == RC_STEP_UNDERFLOW)
                h_next = h;
            break;
        }
        if (stiff)
            ros2_trial(A, y, u, h, w, Q, el_out);
        else
            dopri5_trial(A, y, u, h, w, Q, el_out, nc);
        double err = 0.0;
        int finite = 1;
        for (int64_t i = 0; i < nc; i++) {
            double sc = i < n ? tol * A->pos_scale[i] : tol * A->vel_scale[i - n];
            double r = ke[i] / sc;
            err += r * r;
            if (!isfinite(yn[i]))
                finite = 0;
        }
        for (int64_t j = 0; j < A->n_hy; j++) {     /* hysteresis forces, on the scale of their saturation */
            int64_t i = 3 * n + 3 + j;
            double r = ke[i] / (tol * rc_hysteresis_fc(A, j));
            err += r * r;
            if (!isfinite(yn[i]))
                finite = 0;
        }
        err = sqrt(err / (double)(nc + A->n_hy));
        if (!finite || !isfinite(err)) {
            if (h < 1e-12) {
                status = RC_NONFINITE;
                h_next = h;
                break;
            }
            h *= 0.1;
            rej++;
            fresh = 0;
            continue;
        }
        if (err <= 1.0) {
            int64_t n_changed = changed_elements(A, el_out, reg0, reg1, w->changed);
            if (n_changed > 0) {
                double hi = locate_switch(A, h, y, k1, yn, k7, reg0, w->changed, n_changed,
                                          w->yh, reg1, w->Qs, w->els);
                if (hi * h > 1e-12 && (1.0 - hi) * h > 1e-12) {
                    if (!retry_event)
                        h_resume = h_prop;
                    retry_event = 1;
                    h = hi * h;
                    rej++;
                    fresh = 0;
                    continue;
                }
            }
        }
        if (err <= 1.0) {
            double t_new = last ? t1 : t + h;
            if (k_out < n_out && t_out[k_out] < t_new)
                dopri5_extension(w, h);
            for (; k_out < n_out && t_out[k_out] <= t_new; k_out++) {
                double *row = y_out + k_out * m;
                if (t_out[k_out] == t_new)
                    memcpy(row, yn, (size_t)m * sizeof(double));
                else
                    dopri5_dense((t_out[k_out] - t) / h, h, y, k1, yn, k7, w->kd, row, m);
            }
            t = t_new;
            memcpy(y, yn, (size_t)m * sizeof(double));
            memcpy(k1, k7, (size_t)m * sizeof(double));
            acc++;
            fresh = 1;
            int contact = 0;    /* a contact changed side in this step: it ends at the located switch */
            for (int64_t e = 0; e < ne; e++) {
                reg0[e] = (int64_t)el_out[e * RC_N_EL_OUT + RC_EL_REGION];
                double side = el_out[e * RC_N_EL_OUT + RC_EL_SIDE];
                contact |= side != w->side0[e] && rc_has_contact(A, e);
                w->side0[e] = side;
            }
            contact &= w->stop_at_contact && n_out == 0;
            if (stiff)
                memcpy(w->el_out0, el_out, (size_t)(ne * RC_N_EL_OUT) * sizeof(double));
            double fac = err == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 * pow(err, -expo)));
            if (retry_event) {
                retry_event = 0;
                h = h_resume;
                h_next = h;
                if (last || contact)
                    break;
                continue;
            }
            if (last) {
                h_next = fmax(h_prop, h * fac);
                break;
            }
            h = h * fac;
            h_next = h;
            if (contact)
                break;
        } else {
            h = h * fmax(0.2, 0.9 * pow(err, -expo));
            retry_event = 0;
            rej++;
            fresh = 0;
        }
    }
    if (!fresh || status != RC_OK) {
        double p[3];
        rc_internal_forces(A, y, Q, el_out, p);
    }
    out[0] = t;
    out[1] = h_next;
    counts[0] = acc;
    counts[1] = rej;
    if (!w_in)
        rc_work_free(w);
    return status;
}

int rc_advance(const rc_model *A, rc_work *w, double *y, const double *u, double t0, double t1,
               double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
               double *out, int64_t *counts)
{
    return explicit_run(A, w, y, u, t0, t1, tol, h, h_max, max_steps, Q, el_out, out, counts, 0, NULL, NULL);
}

int rc_advance_dense(const rc_model *A, rc_work *w, double *y, const double *u, double t0, int64_t n_out,
                     const double *t_out, double *y_out, double tol, double h, double h_max, int64_t max_steps,
                     double *Q, double *el_out, double *out, int64_t *counts)
{
    if (A->stiff)
        return -2;
    if (!rc_grid_ok(t0, n_out, t_out))
        return -1;
    return explicit_run(A, w, y, u, t0, t_out[n_out - 1], tol, h, h_max, max_steps, Q, el_out, out, counts,
                        n_out, t_out, y_out);
}
