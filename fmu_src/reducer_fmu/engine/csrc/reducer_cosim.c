/* reducer_cosim: the co-simulation layer (reducer_cosim.h states the API). */
#include "reducer_cosim.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "reducer_cosim_model.h"

#define STATE_MAGIC "RCSTATE6"

/* what a saved state holds besides the arrays: everything the step depends on */
typedef struct {
    double t, h, t_start, tol, fmi_tol, w0, rate_h, solver[N_SOLVER], in[N_IN], study[N_STUDY], J_load,
        law[RCS_MAX_LAW], t_goal,   /* t_goal: the end of a step that returned early (0: none) */
        drive[N_DRIVE], servo_mean; /* drive_mode 2: gains, rate; the motor torque's mean over the last step */
    int64_t mode[N_MODE], initialized, has_fmi_tol, n_state, overload;
} snap_t;

struct rcs_inst {
    const rcs_model *M;
    rcs_logger log;
    void *env;
    const variant_t *cur;
    double *F;                /* the current variant at the instance's scales and J_load */
    rc_model A;
    double h_max, calc[N_CALC];
    rc_work *work;            /* DOPRI5 / ROS2 scratch, or */
    rc_radau *radau;          /* Radau IIA's workspace carried between steps */
    double *y, *u, *Q, *el, *dy, *ysave, *Qs, *els;
    double *rate_start;       /* rate outputs: their rate_of at the last step's start */
    double applied[N_STUDY + 1 + RCS_MAX_LAW];   /* the tunables F was computed for, */
    int applied_ok;                              /*   if F is current for them */
    int bad_var;                                 /* the tunable that apply_tunables refused, or -1 */
    snap_t s;
    char *errors;   /* MSG bytes per variable; "" = no error */
};

static void logf_(const rcs_inst *c, int st, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (c->log)
        c->log(c->env, st, buf);
}

/* ---- instances ---------------------------------------------------------- */

static void release_variant(rcs_inst *c)
{
    rc_work_free(c->work);
    rc_radau_free(c->radau);
    free(c->F); free(c->el); free(c->els);
    c->work = NULL; c->radau = NULL; c->F = c->el = c->els = NULL;
    c->cur = NULL;
    c->applied_ok = 0;
}

void rcs_free(rcs_inst *c)
{
    if (!c)
        return;
    release_variant(c);
    free(c->errors);
    free(c->y); free(c->u); free(c->Q); free(c->dy); free(c->ysave); free(c->Qs); free(c->rate_start);
    free(c);
}

void rcs_reset(rcs_inst *c)
{
    const rcs_model *M = c->M;
    memset(&c->s, 0, sizeof c->s);
    for (int k = 0; k < M->n_var; k++) {
        const var_t *v = &M->vars[k];
        if (v->role == RCS_ROLE_INPUT) c->s.in[v->index] = v->start;
        if (v->role == RCS_ROLE_SOLVER) c->s.solver[v->index] = v->start;
        if (v->role == RCS_ROLE_MODE) c->s.mode[v->index] = (int64_t)v->start;
        if (v->role == RCS_ROLE_STUDY) c->s.study[v->index] = v->start;
        if (v->role == RCS_ROLE_JLOAD) c->s.J_load = v->start;
        if (v->role == RCS_ROLE_LAW) c->s.law[v->index] = v->start;
        if (v->role == RCS_ROLE_DRIVE) c->s.drive[v->index] = v->start;
        c->errors[(size_t)k * MSG] = 0;
    }
}

rcs_inst *rcs_new(const rcs_model *M, rcs_logger log, void *env)
{
    rcs_inst *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->M = M;
    c->log = log;
    c->env = env;
    size_t n = (size_t)M->n_max, ns = (size_t)M->ny_max;
    c->errors = calloc((size_t)M->n_var, MSG);
    c->y = calloc(ns, sizeof(double));
    c->ysave = calloc(ns, sizeof(double));
    c->dy = calloc(ns, sizeof(double));
    c->u = calloc(n, sizeof(double));
    c->Q = calloc(n, sizeof(double));
    c->Qs = calloc(n, sizeof(double));
    c->rate_start = calloc((size_t)M->n_extra_max + 1, sizeof(double));
    if (!c->errors || !c->y || !c->ysave || !c->dy || !c->u || !c->Q || !c->Qs || !c->rate_start) {
        rcs_free(c);
        return NULL;
    }
    rcs_reset(c);
    return c;
}

void rcs_setup(rcs_inst *c, double t_start, int has_tol, double tol)
{
    c->s.t_start = t_start;
    if (has_tol && tol > 0.0) {
        c->s.fmi_tol = tol;
        c->s.has_fmi_tol = 1;
    }
}

double rcs_time(const rcs_inst *c) { return c->s.t; }
int rcs_initialized(const rcs_inst *c) { return (int)c->s.initialized; }
const double *rcs_y(const rcs_inst *c) { return c->y; }
const double *rcs_u(const rcs_inst *c) { return c->u; }
const double *rcs_Q(const rcs_inst *c) { return c->Q; }
const double *rcs_el(const rcs_inst *c) { return c->el; }
int64_t rcs_n_dof(const rcs_inst *c) { return c->cur ? c->cur->n : 0; }
int64_t rcs_n_state(const rcs_inst *c) { return c->cur ? rc_n_state(&c->A) : 0; }
int64_t rcs_n_el(const rcs_inst *c) { return c->cur ? c->cur->n_el : 0; }

const double *rcs_buffer(const rcs_inst *c, int64_t *nF)
{
    *nF = c->cur ? c->cur->nF : 0;
    return c->cur ? c->F : NULL;
}

/* ---- engine helpers (the rigid assembly and rigid move) -------------------- */

static void refresh(rcs_inst *c)
{
    double p[3];
    rc_internal_forces(&c->A, c->y, c->Q, c->el, p);
}

static void orbit_pos(const rc_orbit *o, double th, double *px, double *py)
{
    *px = o->radius * (cos(th + o->phase) - cos(o->phase));
    *py = o->radius * (sin(th + o->phase) - sin(o->phase));
}

static void orbit_vel(const rc_orbit *o, double th, double w, double *vx, double *vy)
{
    *vx = -o->radius * w * sin(th + o->phase);
    *vy = o->radius * w * cos(th + o->phase);
}

void rcs_rigid_move(int64_t n, const double *kin, int64_t n_orb, const rc_orbit *orb, double *y, double dq,
                    double dw)
{
    double th0[64], w0[64];
    for (int64_t o = 0; o < n_orb && o < 64; o++) {
        th0[o] = y[orb[o].crank];
        w0[o] = y[n + orb[o].crank];
    }
    for (int64_t i = 0; i < n; i++) {
        y[i] += kin[i] * dq;
        y[n + i] += kin[i] * dw;
    }
    for (int64_t o = 0; o < n_orb && o < 64; o++) {
        const rc_orbit *b = &orb[o];
        double p0x, p0y, v0x, v0y, p1x, p1y, v1x, v1y;
        orbit_pos(b, th0[o], &p0x, &p0y);
        orbit_vel(b, th0[o], w0[o], &v0x, &v0y);
        orbit_pos(b, y[b->crank], &p1x, &p1y);
        orbit_vel(b, y[b->crank], y[n + b->crank], &v1x, &v1y);
        y[b->x] += p1x - p0x;
        y[b->y] += p1y - p0y;
        y[n + b->x] += v1x - v0x;
        y[n + b->y] += v1y - v0y;
    }
}

void rcs_assemble(int64_t n, const double *kin, int64_t n_orb, const rc_orbit *orb, double phi_out, double w_out,
                  double *y)
{
    memset(y, 0, (size_t)(3 * n + 3) * sizeof(double));
    for (int64_t i = 0; i < n; i++) {
        y[i] = kin[i] * phi_out;
        y[n + i] = kin[i] * w_out;
    }
    for (int64_t o = 0; o < n_orb; o++) {
        const rc_orbit *b = &orb[o];
        orbit_pos(b, y[b->crank], &y[b->x], &y[b->y]);
        orbit_vel(b, y[b->crank], y[n + b->crank], &y[n + b->x], &y[n + b->y]);
    }
}

double rcs_coupled_force(const rc_model *A, const double *y, const double *u, const double *Q, int64_t d,
                         double *dy, double *Qs, double *els)
{
    double f = Q[d];
    if (A->coupled) {
        int64_t n = A->n;
        int any = 0;
        for (int64_t j = 0; j < n; j++)
            if (j != d && A->mfull[d * n + j] != 0.0)
                any = 1;
        if (any) {
            rc_rhs(A, y, u, dy, Qs, els);
            double acc = 0.0;
            for (int64_t j = 0; j < n; j++)
                if (j != d)
                    acc += A->mfull[d * n + j] * dy[n + j];
            f -= acc;
        }
    }
    return f;
}

static void apply_inputs(rcs_inst *c)
{
    const variant_t *m = c->cur;
    int64_t n = m->n;
    for (int64_t i = 0; i < n; i++)
        c->u[i] = 0.0;
    if (m->drive_mode == 0)
        c->u[m->i_in] = c->s.in[IN_TAU_IN];
    else
        c->y[n + m->i_in] = c->s.in[IN_W_IN_REF];
    if (m->load_mode == 0) {
        c->y[m->i_fl] = c->s.in[IN_PHI_OUT];
        c->y[n + m->i_fl] = c->s.in[IN_W_OUT];
    } else if (m->load_mode == 2) {
        /* the step starts where the link is: the whole reducer moved rigidly
         * onto it, so no mesh or bearing deflection jumps */
        rcs_rigid_move(n, m->kin, m->n_orb, m->orb, c->y, c->s.in[IN_PHI_OUT] - c->y[m->i_fl],
                       c->s.in[IN_W_OUT] - c->y[n + m->i_fl]);
    }
    if (m->load_mode == 1)
        c->u[m->i_fl] -= c->s.in[IN_TAU_LOAD];
    else if (m->load_mode == 2)
        c->u[m->i_fl] += c->s.in[IN_TAU_LINK];
}

/* A float field of the instance's buffer, of the built one, an int field
 * (of the variant's I) and a field's length. */
static double *fld(rcs_inst *c, int k) { return c->F + c->cur->I[3 * k]; }
static const double *fld0(const variant_t *m, int k) { return m->F0 + m->I[3 * k]; }
static const int64_t *ifld(const variant_t *m, int k) { return m->I + m->I[3 * k]; }
static int64_t flen(const variant_t *m, int k) { return m->I[3 * k + 1]; }

/* The current variant's buffer, step limit and calculated parameters at the
 * instance's study scales and J_load: the built ones where all are as built,
 * else recomputed from the model's tunable fields (reducer_fields.h) as the
 * builder lays them out: slopes x s, curve breaks / s, damping x sqrt(s)
 * (element dampers and the frictions flagged fr_ks; those set from a damping
 * ratio against an inertia that holds J_load also
 * x sqrt of its change), dead-zone gaps x b, TE amplitudes x te, lin_K x s,
 * lin_C by each element's damping change, J_load on its DOF's inertia, the
 * deflection scales, then minv, the velocity scales and the step limit from
 * the mass matrix (rc_mass_derived). Nonzero if the mass matrix with that
 * J_load is not positive definite or an inertia is not positive. */
static int apply_tunables(rcs_inst *c)
{
    const variant_t *m = c->cur;
    const rcs_model *M = c->M;
    double r[N_STUDY];
    int same = 1;
    for (int k = 0; k < N_STUDY; k++) {
        r[k] = M->study_built[k] > 0.0 ? c->s.study[k] / M->study_built[k] : 1.0;
        same = same && r[k] == 1.0;
    }
    memcpy(c->F, m->F0, (size_t)m->nF * sizeof(double));
    c->h_max = m->h_max0;
    memcpy(c->calc, m->calc0, sizeof c->calc);
    double J0 = M->J_built, dJ = M->has_jload ? c->s.J_load - J0 : 0.0, J = J0 + dJ;
    const double *law0 = fld0(m, RC_F_tp_built);
    double law[RCS_MAX_LAW];                 /* the model's law parameters, in tp_built order */
    for (int64_t j = 0; j < m->n_law; j++) {
        law[j] = c->s.law[M->vars[m->law_var[j]].index];
        same = same && law[j] == law0[j];
    }
    if (same && dJ == 0.0)
        return 0;
    int64_t n = m->n, ne = m->n_el;
    double rs = r[0], rb = r[1], rt = r[2], sq = sqrt(rs);
    double *k = fld(c, RC_F_el_k), *sb = fld(c, RC_F_el_s), *damp = fld(c, RC_F_el_damp);
    double *gap = fld(c, RC_F_el_gap), *te = fld(c, RC_F_te_amp);
    const double *damp0 = fld0(m, RC_F_el_damp);
    for (int64_t i = 0; i < 3 * ne; i++)
        k[i] *= rs;
    for (int64_t i = 0; i < 2 * ne; i++)
        sb[i] /= rs;
    for (int64_t e = 0; e < ne; e++)
        damp[e] *= sq;
    const int64_t *dl = ifld(m, RC_F_dl_el);
    const double *dp = fld0(m, RC_F_dl_par);
    for (int64_t j = 0; j < flen(m, RC_F_dl_el); j++) {
        const double *q = dp + 4 * j;
        double i0 = (q[0] + q[1] * J0) / (q[2] + q[3] * J0), i1 = (q[0] + q[1] * J) / (q[2] + q[3] * J);
        if (!(i0 > 0.0 && i1 > 0.0))
            return 1;
        damp[dl[j]] *= sqrt(i1 / i0);
    }
    const int64_t *gs = ifld(m, RC_F_el_gs);
    for (int64_t e = 0; e < ne; e++)
        if (gs[e])
            gap[e] *= rb;
    for (int64_t i = 0; i < flen(m, RC_F_te_amp); i++)
        te[i] *= rt;
    /* law parameters: each declared entry is coef x its parameter's value */
    const int64_t *tpp = ifld(m, RC_F_tp_par), *tpf = ifld(m, RC_F_tp_fld), *tpi = ifld(m, RC_F_tp_idx);
    const double *tpc = fld0(m, RC_F_tp_coef);
    for (int64_t t = 0; t < flen(m, RC_F_tp_par); t++)
        fld(c, (int)tpf[t])[tpi[t]] = tpc[t] * law[tpp[t]];
    memcpy(fld(c, RC_F_tp_built), law, (size_t)m->n_law * sizeof(double));   /* the values it now holds */
    int64_t bad = rc_onset_misfit(&c->A);      /* c->A reads the fields just written */
    if (bad >= 0) {
        for (int64_t t = 0; t < flen(m, RC_F_tp_par); t++)
            if (tpf[t] == RC_F_el_onset && tpi[t] == bad)
                c->bad_var = (int)m->law_var[tpp[t]];
        return 2;
    }
    /* a friction whose viscous coefficient was set from a damping ratio
     * against the stiffness: x sqrt(s), and so its law factor as the builder
     * lays it out at s */
    const int64_t *ks = ifld(m, RC_F_fr_ks);
    double *cv = fld(c, RC_F_fr_cv), *tpcn = fld(c, RC_F_tp_coef);
    for (int64_t r = 0; r < c->A.n_fr; r++)
        if (ks[r])
            cv[r] *= sq;
    for (int64_t t = 0; t < flen(m, RC_F_tp_par); t++)
        if (tpf[t] == RC_F_fr_cv && ks[tpi[t]])
            tpcn[t] = tpc[t] * sq;
    double *lk = fld(c, RC_F_lin_K), *lc = fld(c, RC_F_lin_C);
    for (int64_t i = 0; i < flen(m, RC_F_lin_K); i++)
        lk[i] *= rs;
    if (flen(m, RC_F_lin_C) > 0) {
        const int64_t *cp = ifld(m, RC_F_cg_ptr), *ci = ifld(m, RC_F_cg_idx);
        const double *cv = fld0(m, RC_F_cg_val);
        for (int64_t e = 0; e < ne; e++)
            for (int64_t j = cp[e]; j < cp[e + 1]; j++)
                lc[ci[j]] += (damp[e] - damp0[e]) * cv[j];
        /* friction, linearised at standstill as the builder assembles it: cv + (tc + ts) / ueps;
         * the breakaway ts is fixed, so a change is cv's and tc's */
        const int64_t *fp = ifld(m, RC_F_fg_ptr), *fi = ifld(m, RC_F_fg_idx);
        const double *fv = fld0(m, RC_F_fg_val), *cv0 = fld0(m, RC_F_fr_cv), *tc0 = fld0(m, RC_F_fr_tc);
        const double *cvn = fld(c, RC_F_fr_cv), *tcn = fld(c, RC_F_fr_tc), *ue = fld0(m, RC_F_fr_ueps);
        for (int64_t r = 0; r < c->A.n_fr; r++) {
            double dc = (cvn[r] - cv0[r]) + (tcn[r] - tc0[r]) / ue[r];
            for (int64_t j = fp[r]; dc != 0.0 && j < fp[r + 1]; j++)
                lc[fi[j]] += dc * fv[j];
        }
    }
    int64_t ld = ifld(m, RC_F_ld_dof)[0];
    if (ld >= 0 && dJ != 0.0) {
        fld(c, RC_F_mass)[ld] += dJ;
        if (c->A.coupled)
            fld(c, RC_F_mfull)[ld * n + ld] += dJ;
        if (ld == m->i_fl)
            c->calc[2] += dJ;                /* the flange inertia */
    }
    /* each element's own deflection scale (a curve break / s), then per DOF
     * the smallest of (that scale against the gap) / |gradient| */
    const int64_t *pp = ifld(m, RC_F_ps_ptr), *pe = ifld(m, RC_F_ps_el), *dsk = ifld(m, RC_F_el_dsk);
    const double *pg = fld0(m, RC_F_ps_g);
    double *ds = fld(c, RC_F_el_ds), *pos = fld(c, RC_F_pos_scale);
    for (int64_t e = 0; e < ne; e++)
        if (dsk[e])
            ds[e] /= rs;
    for (int64_t d = 0; d < n; d++) {
        double best = INFINITY;
        for (int64_t j = pp[d]; j < pp[d + 1]; j++)
            best = fmin(best, fmax(ds[pe[j]], gap[pe[j]]) / pg[j]);
        pos[d] = isfinite(best) ? best : 1.0;
    }
    double *tn = fld(c, RC_F_tn_built);      /* the values the buffer now holds */
    for (int k = 0; k < N_STUDY; k++)
        tn[k] *= r[k];
    if (ld >= 0)
        tn[3] = J;
    c->calc[0] *= rs;                        /* output stiffness */
    c->calc[3] *= rb;                        /* lost motion: the backlash alone */
    double *Kf = fld(c, RC_F_kx_ff), *Kd = fld(c, RC_F_kx_diag), w;
    for (int64_t i = 0; i < m->nf * m->nf; i++)
        Kf[i] *= rs;
    for (int64_t i = 0; i < n; i++)
        Kd[i] *= rs;
    return rc_mass_derived(&c->A, Kf, Kd, fld(c, RC_F_minv), fld(c, RC_F_vel_scale), &w, &c->h_max);
}

/* Index of the variable with this role and index (0 if none): where an
 * error about it is recorded. */
static int var_of(const rcs_inst *c, int64_t role, int64_t index)
{
    for (int k = 0; k < c->M->n_var; k++)
        if (c->M->vars[k].role == role && c->M->vars[k].index == index)
            return k;
    return 0;
}

/* 1: selected and set up; 0: no such variant; -1: no memory; -2: J_load
 * gives no positive definite mass matrix or no positive damping. */
static int select_variant(rcs_inst *c)
{
    for (int k = 0; k < c->M->n_variants; k++) {
        const variant_t *m = &c->M->variants[k];
        int64_t dm = c->s.mode[MODE_DRIVE] == DRIVE_SERVO ? 0 : c->s.mode[MODE_DRIVE];  /* torque-driven input */
        if (m->drive_mode == dm && m->load_mode == c->s.mode[MODE_LOAD]) {
            if (c->cur != m) {
                release_variant(c);
                c->cur = m;
                c->F = rcs_alloc(m->nF, sizeof(double));
                c->el = calloc((size_t)(m->n_el * RC_N_EL_OUT + 1), sizeof(double));
                c->els = calloc((size_t)(m->n_el * RC_N_EL_OUT + 1), sizeof(double));
                if (!c->F || !c->el || !c->els)
                    return -1;
                memcpy(c->F, m->F0, (size_t)m->nF * sizeof(double));
                if (rc_unpack(c->F, m->nF, m->I, m->nI, &c->A) != 0)
                    return -1;
                if (m->radau)
                    c->radau = rc_radau_new(&c->A, c->M->radau_coef);
                else
                    c->work = rc_work_new(&c->A);
                if (!(c->work || c->radau))
                    return -1;
            }
            /* F is recomputed only when the tunables differ from those it holds
             * (a restored state of this instance finds it current) */
            double key[N_STUDY + 1 + RCS_MAX_LAW];
            memcpy(key, c->s.study, sizeof c->s.study);
            key[N_STUDY] = c->s.J_load;
            memcpy(key + N_STUDY + 1, c->s.law, sizeof c->s.law);
            if (!(c->applied_ok && memcmp(key, c->applied, sizeof key) == 0)) {
                c->applied_ok = 0;
                int bad = apply_tunables(c);
                if (bad != 0)
                    return bad == 2 ? -3 : -2;
                memcpy(c->applied, key, sizeof key);
                c->applied_ok = 1;
            }
            if (c->radau)       /* a fresh start: no carried Jacobian */
                rc_radau_reset(c->radau);
            return 1;
        }
    }
    return 0;
}

/* start_loaded = 2: from the static equilibrium to the periodic steady state
 * of the bench (speed source and brake, every input held): one input
 * revolution, rc_periodic_state */
static int periodic_start(rcs_inst *c)
{
    const variant_t *m = c->cur;
    int vr = var_of(c, RCS_ROLE_MODE, MODE_START);
    double w_in = c->s.in[IN_W_IN_REF];
    if (m->drive_mode != 1 || m->load_mode != 1 || !(fabs(w_in) > 0.0)) {
        snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 2 (the periodic steady state of the "
                 "bench) needs drive_mode = 1, load_mode = 1 and w_in_ref != 0; got drive_mode = %lld, "
                 "load_mode = %lld, w_in_ref = %g rad/s", (long long)c->s.mode[MODE_DRIVE], (long long)m->load_mode,
                 w_in);
        logf_(c, RCS_ERROR, "%s", c->errors + (size_t)vr * MSG);
        return RCS_ERROR;
    }
    double period = 2.0 * RC_PI / fabs(w_in), res;      /* one input revolution */
    int64_t it;
    int st = rc_periodic_state(&c->A, c->work, c->radau, c->y, c->u, m->kin, w_in / m->ratio, period,
                               c->s.tol, c->h_max, RC_PER_MAX_ITER, RC_PER_RTOL, &res, &it);
    if (c->radau)
        rc_radau_reset(c->radau);
    if (st == RC_PER_OK || st == RC_PER_NOT_CONVERGED) {
        logf_(c, st == RC_PER_OK ? RCS_OK : RCS_WARNING, "start_loaded = 2: periodic steady state over one "
              "input revolution (%.6g s) after %lld Newton iterations, largest residual %.3g of its swing%s",
              period, (long long)it, res, st == RC_PER_OK ? "" : " (above 5e-2: excitations not locked "
              "to the input keep the state only nearly periodic; the best start found is used)");
        return RCS_OK;
    }
    snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 2: the periodic steady state was not found (%s)",
             st == RC_PER_DIVERGED ? "one period from the static equilibrium diverged" : "out of memory");
    logf_(c, RCS_ERROR, "%s", c->errors + (size_t)vr * MSG);
    return st == RC_PER_NO_MEMORY ? RCS_FATAL : RCS_ERROR;
}

int rcs_init(rcs_inst *c)
{
    c->bad_var = -1;
    int sel = select_variant(c);
    if (sel == -3 && c->bad_var >= 0) {
        int vr = c->bad_var;
        snprintf(c->errors + (size_t)vr * MSG, MSG, "%s = %g m spreads a contact's onset beyond its stiffness "
                 "curve's first break (allowed: at most twice that break; lower it or stiffness_scale)",
                 c->M->vars[vr].name, c->s.law[c->M->vars[vr].index]);
        logf_(c, RCS_ERROR, "cannot build the model: %s", c->errors + (size_t)vr * MSG);
        return RCS_ERROR;
    }
    if (sel == -2 || sel == -3) {
        int vr = var_of(c, RCS_ROLE_JLOAD, 0);
        snprintf(c->errors + (size_t)vr * MSG, MSG, "J_load = %g kg.m2 gives no positive definite mass "
                 "matrix or no positive damping (allowed: J_load > 0 within its range)", c->s.J_load);
        logf_(c, RCS_ERROR, "cannot build the model: %s", c->errors + (size_t)vr * MSG);
        return RCS_ERROR;
    }
    if (sel <= 0) {
        int vr = var_of(c, RCS_ROLE_MODE, MODE_LOAD);
        snprintf(c->errors + (size_t)vr * MSG, MSG, "drive_mode = %lld with load_mode = %lld: this "
                 "native FMU was built without that combination (rebuild it with reducer-fmu build --native)",
                 (long long)c->s.mode[MODE_DRIVE], (long long)c->s.mode[MODE_LOAD]);
        logf_(c, RCS_ERROR, "cannot build the model: %s", c->errors + (size_t)vr * MSG);
        return sel < 0 ? RCS_FATAL : RCS_ERROR;
    }
    const variant_t *m = c->cur;
    int64_t n = m->n;
    c->s.tol = c->s.has_fmi_tol ? c->s.fmi_tol : c->s.solver[SOLVER_TOL];
    if (c->s.has_fmi_tol)
        logf_(c, RCS_OK, "integrator tolerance %g from setupExperiment", c->s.tol);
    int follows_link = m->load_mode != 1;
    double w_out = follows_link ? c->s.in[IN_W_OUT] : 0.0;
    if (m->drive_mode == 1 && !follows_link)
        w_out = c->s.in[IN_W_IN_REF] / m->ratio;
    double phi_out = follows_link ? c->s.in[IN_PHI_OUT] : 0.0;
    rcs_assemble(n, m->kin, m->n_orb, m->orb, phi_out, w_out, c->y);
    c->s.n_state = rc_n_state(&c->A);
    memset(c->y + 3 * n + 3, 0, (size_t)(c->s.n_state - 3 * n - 3) * sizeof(double));   /* unloaded hysteresis */
    c->s.t = c->s.t_start;
    c->s.h = 0.0;
    apply_inputs(c);
    c->s.w0 = c->y[n + m->i_fl];
    if (c->s.mode[MODE_START]) {    /* start from the static equilibrium under the inputs (1 and 2) */
        int64_t it;
        double worst;
        /* torque in, link inside (drive_mode 0, load_mode 2): both ends are
         * free, a rigid-body mode; the flange is held at phi_out for the
         * equilibrium, so the reducer starts wound up under tau_in */
        rc_model B = c->A;
        int64_t *held = NULL;
        if (m->drive_mode == 0 && m->load_mode == 2) {
            held = malloc((size_t)n * sizeof(int64_t));
            if (!held)
                return RCS_FATAL;
            memcpy(held, c->A.prescribed, (size_t)n * sizeof(int64_t));
            held[m->i_fl] = 1;
            B.prescribed = held;
        }
        int st = rc_static_equilibrium(&B, c->y, c->u, m->n_orb, m->orb, RC_EQ_MAX_ITER, RC_EQ_RTOL,
                                       &it, &worst);
        free(held);
        if (st != RC_EQ_OK) {
            int vr = var_of(c, RCS_ROLE_MODE, MODE_START);
            if (st == RC_EQ_SINGULAR)
                snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 1: the free stiffness matrix "
                         "is singular (a free rigid-body mode): no static equilibrium under load");
            else
                snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 1: Newton's method for the "
                         "static equilibrium did not converge in %d iterations (largest correction %.3g "
                         "deflection scales) (and by load continuation from 100x the load)", RC_EQ_MAX_ITER,
                         worst);
            logf_(c, RCS_ERROR, "%s", c->errors + (size_t)vr * MSG);
            return st == RC_EQ_NO_MEMORY ? RCS_FATAL : RCS_ERROR;
        }
    }
    if (c->s.mode[MODE_START] == 2) {
        int st = periodic_start(c);
        if (st != RCS_OK)
            return st;
    }
    c->s.rate_h = 0.0;
    c->s.initialized = 1;
    refresh(c);
    return RCS_OK;
}

/* ---- outputs -------------------------------------------------------------- */

static double coupled_force(rcs_inst *c, int64_t d)
{
    return rcs_coupled_force(&c->A, c->y, c->u, c->Q, d, c->dy, c->Qs, c->els);
}

/* load_mode 2: torque the reducer applied to the link (inertia J_load): over
 * the last step the mean, J_load (w_end - w_start) / H - tau_link; before
 * any step the instantaneous J_load a - tau_link. */
static double link_torque(rcs_inst *c)
{
    const variant_t *m = c->cur;
    int64_t n = m->n;
    double acc;
    if (c->s.rate_h > 0.0) {
        acc = (c->y[n + m->i_fl] - c->s.w0) / c->s.rate_h;
    } else {
        rc_rhs(&c->A, c->y, c->u, c->dy, c->Qs, c->els);
        acc = c->dy[n + m->i_fl];
    }
    return (c->M->has_jload ? c->s.J_load : m->J_load) * acc - c->s.in[IN_TAU_LINK];
}

/* drive_mode 2: the motor torque the position loop commands at time dt into
 * the step: tau_in + kp (phi_in_ref + w_in_ref dt - phi_in) + kd (w_in_ref - w_in),
 * the reference moving at w_in_ref over the step */
static double servo_torque(const rcs_inst *c, double dt)
{
    const variant_t *m = c->cur;
    double w_ref = c->s.in[IN_W_IN_REF];
    return c->s.in[IN_TAU_IN] + c->s.drive[DRIVE_KP] * (c->s.in[IN_PHI_IN_REF] + w_ref * dt - c->y[m->i_in])
        + c->s.drive[DRIVE_KD] * (w_ref - c->y[m->n + m->i_in]);
}

static double tau_motor(rcs_inst *c)
{
    const variant_t *m = c->cur;
    if (m->drive_mode == 1)     /* what holds the input at the commanded speed */
        return -(coupled_force(c, m->i_in) + c->u[m->i_in]);
    if (c->s.mode[MODE_DRIVE] == DRIVE_SERVO)   /* the last step's mean; before any, the loop's torque now */
        return c->s.rate_h > 0.0 ? c->s.servo_mean : servo_torque(c, 0.0);
    return c->s.in[IN_TAU_IN];
}

static double tau_out(rcs_inst *c)
{
    return c->cur->load_mode == 2 ? link_torque(c) : coupled_force(c, c->cur->i_fl);
}

static double output(rcs_inst *c, int64_t k)
{
    if (!c->s.initialized)
        return 0.0;
    const variant_t *m = c->cur;
    int64_t n = m->n;
    switch (k) {
    case OUT_TAU_OUT: return tau_out(c);
    case OUT_PHI_IN: return c->y[m->i_in];
    case OUT_W_IN: return c->y[n + m->i_in];
    case OUT_TE: return c->y[m->i_fl] - c->y[m->i_in] / m->ratio;
    case OUT_TAU_MOTOR: return tau_motor(c);
    case OUT_PHI_LOAD: return c->y[m->i_fl];
    case OUT_W_LOAD: return c->y[n + m->i_fl];
    case OUT_P_IN: return tau_motor(c) * c->y[n + m->i_in];
    case OUT_P_OUT: return tau_out(c) * c->y[n + m->i_fl];
    case OUT_E_LOSS: return c->y[3 * n];
    case OUT_OVERLOAD: return (double)c->s.overload;
    }
    return 0.0;
}

/* extra output k at the current state: for a rate output its rate_of */
static double extra_value(rcs_inst *c, int64_t k, int rate)
{
    const variant_t *m = c->cur;
    const int64_t *o = m->out_hdr + 5 * k;
    return rcs_output_eval(&c->A, o[0], m->out_i + o[1], o[2], m->out_r + o[3], c->y, c->u, c->el, rate,
                           c->dy, c->Qs, c->els);
}

/* extra output k: a rate output's step mean over the last step
 * (instantaneous before any step), any other its value at the state */
static double extra_output(rcs_inst *c, int64_t k)
{
    if (!c->s.initialized)
        return 0.0;
    if (rcs_output_is_rate(c->cur->out_hdr[5 * k]) && c->s.rate_h > 0.0)
        return (extra_value(c, k, 1) - c->rate_start[k]) / c->s.rate_h;
    return extra_value(c, k, 0);
}

static const var_t *lookup(rcs_inst *c, int k)
{
    if (k < 0 || k >= c->M->n_var) {
        logf_(c, RCS_ERROR, "value reference %d is not a variable of this FMU (0..%d)", k, c->M->n_var - 1);
        return NULL;
    }
    return &c->M->vars[k];
}

int rcs_var_typed(rcs_inst *c, unsigned k, int integer, const char *real_type, const char *int_type)
{
    const rcs_model *M = c->M;
    if (k >= (unsigned)M->n_var) {
        logf_(c, RCS_ERROR, "value reference %u is not a variable of this FMU (0..%d)", k, M->n_var - 1);
        return 0;
    }
    if (rcs_var_integer(M, (int)k) != integer) {
        const char *t = integer ? real_type : int_type;
        logf_(c, RCS_ERROR, "%s is a%s %s variable", rcs_var_name(M, (int)k), strchr("AEIOU", t[0]) ? "n" : "", t);
        return 0;
    }
    return 1;
}

int rcs_get(rcs_inst *c, int k, double *x)
{
    const var_t *v = lookup(c, k);
    if (!v)
        return RCS_ERROR;
    switch (v->role) {
    case RCS_ROLE_INPUT: *x = c->s.in[v->index]; break;
    case RCS_ROLE_OUTPUT: *x = output(c, v->index); break;
    case RCS_ROLE_SOLVER: *x = c->s.solver[v->index]; break;
    case RCS_ROLE_STUDY: *x = c->s.study[v->index]; break;
    case RCS_ROLE_JLOAD: *x = c->s.J_load; break;
    case RCS_ROLE_LAW: *x = c->s.law[v->index]; break;
    case RCS_ROLE_DRIVE: *x = c->s.drive[v->index]; break;
    case RCS_ROLE_FIXED_REAL: case RCS_ROLE_FIXED_INT: *x = v->start; break;
    case RCS_ROLE_CALC: *x = c->s.initialized ? c->calc[v->index] : 0.0; break;
    case RCS_ROLE_EXTRA_REAL: case RCS_ROLE_EXTRA_INT: *x = extra_output(c, v->index); break;
    case RCS_ROLE_MODE: *x = (double)c->s.mode[v->index]; break;
    default: return RCS_ERROR;
    }
    return RCS_OK;
}

static int reject(rcs_inst *c, int k, const char *fmt, double x)
{
    char *msg = c->errors + (size_t)k * MSG;
    const var_t *v = &c->M->vars[k];
    snprintf(msg, MSG, fmt, v->name, x, v->lo, v->hi);
    logf_(c, RCS_ERROR, "%s", msg);
    return RCS_ERROR;
}

int rcs_set(rcs_inst *c, int k, double x)
{
    const var_t *v = lookup(c, k);
    if (!v)
        return RCS_ERROR;
    if (v->role == RCS_ROLE_INPUT) {
        if (!isfinite(x))
            return reject(c, k, "%s = %g is outside the allowed range (%g, %g): inputs must be finite; "
                          "value not applied", x);
        c->s.in[v->index] = x;
    } else if (v->role == RCS_ROLE_OUTPUT || v->role == RCS_ROLE_CALC || v->role == RCS_ROLE_EXTRA_REAL
               || v->role == RCS_ROLE_EXTRA_INT) {
        logf_(c, RCS_ERROR, "%s is not settable (causality output or calculatedParameter)", v->name);
        return RCS_ERROR;
    } else if (c->s.initialized) {
        return reject(c, k, "%s = %g: parameter is fixed after initialization (set it before "
                      "fmi2EnterInitializationMode or call fmi2Reset); allowed range [%g, %g]", x);
    } else if (v->role == RCS_ROLE_FIXED_REAL || v->role == RCS_ROLE_FIXED_INT) {
        if (x != v->start) {
            char fmt[MSG];
            snprintf(fmt, sizeof fmt, "%%s = %%g: fixed at %.17g in this native FMU, allowed range "
                     "[%%g, %%g] at build time (bake another value with reducer-fmu build --native "
                     "--set %s=VALUE, or use the Python FMU); value not applied", v->start, v->name);
            return reject(c, k, fmt, x);
        }
    } else {
        int lo_ok = (v->open & 1) ? x > v->lo : x >= v->lo, hi_ok = (v->open & 2) ? x < v->hi : x <= v->hi;
        if (!(lo_ok && hi_ok) || (v->role == RCS_ROLE_MODE && x != floor(x))) {
            char fmt[MSG];
            snprintf(fmt, sizeof fmt, "%%s = %%g is outside the allowed range %c%%g, %%g%c; value not applied",
                     (v->open & 1) ? '(' : '[', (v->open & 2) ? ')' : ']');
            return reject(c, k, fmt, x);
        }
        if (v->role == RCS_ROLE_SOLVER)
            c->s.solver[v->index] = x;
        else if (v->role == RCS_ROLE_STUDY)
            c->s.study[v->index] = x;
        else if (v->role == RCS_ROLE_JLOAD)
            c->s.J_load = x;
        else if (v->role == RCS_ROLE_LAW)
            c->s.law[v->index] = x;
        else if (v->role == RCS_ROLE_DRIVE)
            c->s.drive[v->index] = x;
        else
            c->s.mode[v->index] = (int64_t)x;
    }
    c->errors[(size_t)k * MSG] = 0;
    return RCS_OK;
}

/* ---- stepping ------------------------------------------------------------- */

static const char *status_text(int st)
{
    switch (st) {
    case RC_NONFINITE: return "state became non-finite (simulation diverged)";
    case RC_STEP_UNDERFLOW: return "step size fell below 1e-14 s (simulation diverged or is too stiff)";
    case RC_TOO_MANY_STEPS: return "step budget exhausted before the end of the interval";
    }
    return "ok";
}

/* The torque beyond the peak rating written to buf as the line naming it,
 * its value and the allowed range (0: within): tau_out, what the reducer
 * carried, or with with_out = 0 (a step that failed) the load the inputs put
 * on it (tau_load or tau_link, tau_in x |ratio|). */
static int overload_text(rcs_inst *c, int with_out, char *buf, size_t size)
{
    const variant_t *m = c->cur;
    const char *names[3];
    double vals[3], lims[3], peak = c->M->peak_torque;
    int k = 0;
    if (with_out) {
        names[k] = "tau_out";
        vals[k] = tau_out(c);
        lims[k++] = peak;
    } else {
        if (m->load_mode == 1 || m->load_mode == 2) {
            names[k] = m->load_mode == 1 ? "tau_load" : "tau_link";
            vals[k] = c->s.in[m->load_mode == 1 ? IN_TAU_LOAD : IN_TAU_LINK];
            lims[k++] = peak;
        }
        if (m->drive_mode == 0) {
            names[k] = "tau_in";
            vals[k] = c->s.in[IN_TAU_IN];
            lims[k++] = peak / fabs(m->ratio);
        }
    }
    for (int j = 0; j < k; j++)
        if (fabs(vals[j]) > lims[j]) {
            snprintf(buf, size, "overload: %s = %g N.m is outside the allowed range [%g, %g] N.m "
                     "(peak_torque = %g N.m at the output, rated %g N.m): the results are outside the "
                     "model's validity (tooth breakage, bearing damage)", names[j], vals[j], -lims[j],
                     lims[j], peak, c->M->rated_torque);
            return 1;
        }
    return 0;
}

/* after a step: sets overload; its onset logs one warning */
static int overload_check(rcs_inst *c)
{
    char msg[MSG];
    if (!overload_text(c, 1, msg, sizeof msg)) {
        c->s.overload = 0;
        return RCS_OK;
    }
    if (!c->s.overload)
        logf_(c, RCS_WARNING, "%s", msg);
    c->s.overload = 1;
    return RCS_WARNING;
}

int rcs_step(rcs_inst *c, double t, double H) { return rcs_step_until(c, t, H, 0, NULL); }

/* the engine from t0 to t1 with the inputs in c->u (out: time reached, next step) */
static int advance(rcs_inst *c, double t0, double t1, double h_max, int64_t budget, double *out, int64_t *counts)
{
    if (budget < 1)
        budget = 1;
    return c->cur->radau ? rc_radau_advance(&c->A, c->radau, c->y, c->u, t0, t1, c->s.tol, c->s.h, h_max,
                                            budget, c->Q, c->el, out, counts)
                         : rc_advance(&c->A, c->work, c->y, c->u, t0, t1, c->s.tol, c->s.h, h_max,
                                      budget, c->Q, c->el, out, counts);
}

int rcs_step_args(rcs_inst *c, double t, double H)
{
    if (!(H > 0.0 && isfinite(H))) {
        logf_(c, RCS_ERROR, "communicationStepSize = %g is outside the allowed range (0, inf)", H);
        return RCS_ERROR;
    }
    if (fabs(t - c->s.t) > 1e-9 * fmax(1.0, fabs(t))) {
        logf_(c, RCS_ERROR, "currentCommunicationPoint = %.17g does not continue from the FMU time "
              "%.17g (steps must be consecutive; restore a state to go back)", t, c->s.t);
        return RCS_ERROR;
    }
    return RCS_OK;
}

int rcs_step_until(rcs_inst *c, double t, double H, int stop_at_contact, double *reached)
{
    if (reached)
        *reached = c->s.t;
    int blocked = 0;
    for (int k = 0; k < c->M->n_var; k++)
        if (c->errors[(size_t)k * MSG]) {
            logf_(c, RCS_ERROR, "refusing to step: %s", c->errors + (size_t)k * MSG);
            blocked = 1;
        }
    if (blocked)
        return RCS_DISCARD;
    if (!c->s.initialized) {
        logf_(c, RCS_ERROR, "doStep called before initialization");
        return RCS_ERROR;
    }
    if (rcs_step_args(c, t, H) != RCS_OK)
        return RCS_DISCARD;
    const variant_t *m = c->cur;
    int64_t n = m->n, ns = rc_n_state(&c->A);
    memcpy(c->ysave, c->y, (size_t)ns * sizeof(double));
    double t_save = c->s.t, h_save = c->s.h;
    for (int64_t k = 0; k < m->n_extra; k++)
        if (rcs_output_is_rate(m->out_hdr[5 * k]))
            c->rate_start[k] = extra_value(c, k, 1);
    c->s.rate_h = 0.0;
    apply_inputs(c);
    c->s.w0 = c->y[n + m->i_fl];
    c->s.t = t;
    double h_max = c->s.solver[SOLVER_MAX_STEP] > 0.0 ? c->s.solver[SOLVER_MAX_STEP] : c->h_max;
    if (!c->A.stiff && h_max > c->h_max)
        h_max = c->h_max;        /* DOPRI5 keeps its stability limit */
    double out[2];
    int64_t counts[2];
    int64_t budget = STEP_BUDGET + (int64_t)fmin(H * STEP_RATE, 1e15);
    /* a step continuing one that returned early ends where that one would have
     * (t + H can miss it by rounding): its result is the uninterrupted run's */
    double t1 = t + H;
    if (c->s.t_goal > 0.0 && fabs(t1 - c->s.t_goal) <= 1e-12 * fmax(1.0, fabs(c->s.t_goal)))
        t1 = c->s.t_goal;
    int servo = c->s.mode[MODE_DRIVE] == DRIVE_SERVO;
    if (servo)      /* the loop's samples span the whole step: no early return */
        stop_at_contact = 0;
    if (m->radau)
        rc_radau_stop_at_contact(c->radau, stop_at_contact);
    else
        rc_work_stop_at_contact(c->work, stop_at_contact);
    int st;
    if (!servo) {
        st = advance(c, t, t1, h_max, budget, out, counts);
    } else {
        /* the position loop samples at the step start and then at equal
         * intervals no longer than 1/servo_rate, its torque held in between */
        int64_t k_n = (int64_t)ceil((t1 - t) * c->s.drive[DRIVE_RATE] - 1e-9);
        if (k_n < 1)
            k_n = 1;
        double impulse = 0.0, ta = t;
        st = RC_OK;
        for (int64_t k = 0; k < k_n && st == RC_OK; k++) {
            double tb = k == k_n - 1 ? t1 : t + (t1 - t) * (double)(k + 1) / (double)k_n;
            double u = servo_torque(c, ta - t);
            c->u[m->i_in] = u;
            st = advance(c, ta, tb, h_max, budget, out, counts);
            budget -= counts[0] + counts[1];
            c->s.h = out[1];
            impulse += u * (tb - ta);
            ta = tb;
        }
        c->s.servo_mean = impulse / (t1 - t);
    }
    if (m->radau)
        rc_radau_stop_at_contact(c->radau, 0);
    else
        rc_work_stop_at_contact(c->work, 0);
    if (st != RC_OK) {
        memcpy(c->y, c->ysave, (size_t)ns * sizeof(double));
        c->s.t = t_save;
        c->s.h = h_save;
        refresh(c);
        char over[MSG] = "";
        if (overload_text(c, 0, over + 2, sizeof over - 2))
            memcpy(over, "; ", 2);
        logf_(c, RCS_ERROR, "simulation diverged: %s at t = %.9g s (step from %.9g s of %g s); state "
              "kept at the step start%s", status_text(st), out[0], t, H, over);
        return RCS_DISCARD;
    }
    int early = out[0] < t1;             /* returned at a contact switch (stop_at_contact) */
    c->s.t = early ? out[0] : t1;
    c->s.t_goal = early ? t1 : 0.0;
    c->s.h = out[1];
    c->s.rate_h = c->s.t - t;
    if (reached)
        *reached = c->s.t;
    return overload_check(c);
}


/* ---- state: everything the next steps depend on, bit for bit -------------- */

/* magic, n_var, snap, y (ny_max), u (n_max), errors, rate starts, Radau's carry.
 * The errors are packed into ERR_AREA bytes, (int32 variable, text with its
 * NUL) after each other, an int32 -1 at the end: an instance rarely holds
 * one, and MSG bytes per variable would make most of a host's state (MuJoCo
 * copies it every step and into every rollout sample). A text that does not
 * fit is cut, its variable still refused. */
#define ERR_AREA 2048
static size_t y_len(const rcs_model *M) { return (size_t)M->ny_max; }

size_t rcs_state_size(const rcs_inst *c)
{
    const rcs_model *M = c->M;
    return 16 + sizeof(snap_t) + (y_len(M) + (size_t)(M->n_max + M->n_extra_max)) * sizeof(double)
        + ERR_AREA + M->carry_max;
}

static void pack_errors(const rcs_inst *c, char *p)
{
    size_t used = 0;
    for (int32_t k = 0; k < c->M->n_var; k++) {
        const char *e = c->errors + (size_t)k * MSG;
        if (!e[0])
            continue;
        if (used + 4 + 2 + 4 > ERR_AREA)    /* room for this one's index, 1 character and the end mark */
            break;
        size_t room = ERR_AREA - used - 4 - 4 - 1, len = strlen(e);
        if (len > room)
            len = room;
        memcpy(p + used, &k, 4);
        memcpy(p + used + 4, e, len);
        p[used + 4 + len] = 0;
        used += 4 + len + 1;
    }
    int32_t end = -1;
    memcpy(p + used, &end, 4);
    memset(p + used + 4, 0, ERR_AREA - used - 4);
}

static void unpack_errors(rcs_inst *c, const char *p)
{
    memset(c->errors, 0, (size_t)c->M->n_var * MSG);
    size_t used = 0;
    while (used + 4 <= ERR_AREA) {
        int32_t k;
        memcpy(&k, p + used, 4);
        if (k < 0 || k >= c->M->n_var)
            break;
        const char *e = p + used + 4;
        size_t len = 0, most = ERR_AREA - used - 4;
        while (len < most && e[len])
            len++;
        snprintf(c->errors + (size_t)k * MSG, MSG, "%.*s", (int)len, e);
        used += 4 + len + 1;
    }
}

int rcs_state_save(const rcs_inst *c, void *buf, size_t size)
{
    const rcs_model *M = c->M;
    if (size < rcs_state_size(c))
        return RCS_ERROR;
    char *p = buf;      /* every byte written (no memset of the whole: hosts save a state every step) */
    memcpy(p, STATE_MAGIC, 8);
    int64_t nv = M->n_var;
    memcpy(p + 8, &nv, 8);
    p += 16;
    memcpy(p, &c->s, sizeof(snap_t)); p += sizeof(snap_t);
    memcpy(p, c->y, y_len(M) * sizeof(double)); p += y_len(M) * sizeof(double);
    memcpy(p, c->u, (size_t)M->n_max * sizeof(double)); p += (size_t)M->n_max * sizeof(double);
    pack_errors(c, p); p += ERR_AREA;
    memcpy(p, c->rate_start, (size_t)M->n_extra_max * sizeof(double));
    p += (size_t)M->n_extra_max * sizeof(double);
    size_t carried = 0;
    if (c->s.initialized && c->radau) {
        rc_radau_carry_save(c->radau, p);
        carried = c->cur->carry;
    }
    memset(p + carried, 0, M->carry_max - carried);
    return RCS_OK;
}

int rcs_state_check(rcs_inst *c, const void *buf, size_t size)
{
    int64_t nv;
    if (size < rcs_state_size(c) || memcmp(buf, STATE_MAGIC, 8) != 0) {
        logf_(c, RCS_ERROR, "serialized state of %zu bytes is not a state of this FMU", size);
        return RCS_ERROR;
    }
    memcpy(&nv, (const char *)buf + 8, 8);
    if (nv != c->M->n_var) {
        logf_(c, RCS_ERROR, "serialized state belongs to another FMU");
        return RCS_ERROR;
    }
    return RCS_OK;
}

int rcs_state_load(rcs_inst *c, const void *buf, size_t size)
{
    const rcs_model *M = c->M;
    if (rcs_state_check(c, buf, size) != RCS_OK)
        return RCS_ERROR;
    const char *p = (const char *)buf + 16;
    memcpy(&c->s, p, sizeof(snap_t)); p += sizeof(snap_t);
    if (c->s.initialized && select_variant(c) <= 0)   /* modes are fixed after initialization */
        return RCS_ERROR;
    memcpy(c->y, p, y_len(M) * sizeof(double)); p += y_len(M) * sizeof(double);
    memcpy(c->u, p, (size_t)M->n_max * sizeof(double)); p += (size_t)M->n_max * sizeof(double);
    unpack_errors(c, p); p += ERR_AREA;
    memcpy(c->rate_start, p, (size_t)M->n_extra_max * sizeof(double));
    p += (size_t)M->n_extra_max * sizeof(double);
    if (c->s.initialized) {
        if (c->radau)
            rc_radau_carry_load(&c->A, c->radau, p);
        refresh(c);
    }
    return RCS_OK;
}

/* ---- FMU state blobs (the FMI shells' fmiXGetFMUstate and friends) -------- */

int rcs_blob_save(rcs_inst *c, void **blob)
{
    size_t size = rcs_state_size(c);
    void *buf = *blob ? *blob : malloc(size);
    if (!buf) {
        logf_(c, RCS_ERROR, "no memory for an FMU state of %zu bytes", size);
        return RCS_ERROR;
    }
    *blob = buf;
    return rcs_state_save(c, buf, size);
}

int rcs_blob_load(rcs_inst *c, const void *blob)
{
    if (!blob) {
        logf_(c, RCS_ERROR, "the FMU state to set is NULL");
        return RCS_ERROR;
    }
    return rcs_state_load(c, blob, rcs_state_size(c));
}

void rcs_blob_free(void **blob)
{
    if (blob && *blob) {
        free(*blob);
        *blob = NULL;
    }
}

int rcs_blob_serialize(rcs_inst *c, const void *blob, void *buf, size_t size)
{
    size_t n = rcs_state_size(c);
    if (!blob || size < n) {
        logf_(c, RCS_ERROR, "serializing an FMU state: %s (it takes %zu bytes, %zu given)",
              blob ? "the buffer is too small" : "the state is NULL", n, size);
        return RCS_ERROR;
    }
    memcpy(buf, blob, n);
    return RCS_OK;
}

int rcs_blob_deserialize(rcs_inst *c, const void *buf, size_t size, void **blob)
{
    size_t n = rcs_state_size(c);
    if (rcs_state_check(c, buf, size) != RCS_OK)
        return RCS_ERROR;
    void *copy = *blob ? *blob : malloc(n);
    if (!copy) {
        logf_(c, RCS_ERROR, "no memory for an FMU state of %zu bytes", n);
        return RCS_ERROR;
    }
    memcpy(copy, buf, n);
    *blob = copy;
    return RCS_OK;
}
