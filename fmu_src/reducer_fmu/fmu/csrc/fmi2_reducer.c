/* FMI 2.0 co-simulation wrapper around the engine's C core: the native FMU.
 *
 * Everything reducer-specific is data in resources/model.bin, written by
 * reducer_fmu/fmu/native.py: the variable table (role of each value
 * reference, name, start, range) and one packed model per (drive_mode,
 * load_mode) the reducer supports, with its ports, ratio, kinematics,
 * orbits and calculated parameters. The step logic follows
 * reducer_fmu/fmu/slave.py (the pythonfmu FMU), so both flavours give the
 * same outputs: bad values are not stored, one log line names the variable,
 * its value and the allowed range, and fmi2DoStep returns fmi2Discard until
 * the variable is valid again or the instance is reset.
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "reducer_core.h"

enum { ROLE_INPUT, ROLE_OUTPUT, ROLE_SOLVER, ROLE_MODE, ROLE_FIXED_REAL, ROLE_FIXED_INT, ROLE_CALC,
       ROLE_EXTRA_REAL, ROLE_EXTRA_INT, ROLE_STUDY, ROLE_JLOAD };
#define FORMAT 5
#define N_STUDY 3           /* stiffness_scale, backlash_scale, te_scale */
#define N_SCALAR 5          /* h_max, then the N_CALC calculated parameters */
enum { IN_TAU_IN, IN_PHI_OUT, IN_W_OUT, IN_W_IN_REF, IN_TAU_LOAD, IN_TAU_LINK, N_IN };
enum { OUT_TAU_OUT, OUT_PHI_IN, OUT_W_IN, OUT_TE, OUT_TAU_MOTOR, OUT_PHI_LOAD, OUT_W_LOAD, OUT_P_IN,
       OUT_P_OUT, OUT_E_LOSS, OUT_OVERLOAD, N_OUT };
enum { SOLVER_TOL, SOLVER_MAX_STEP };
enum { MODE_DRIVE, MODE_LOAD, MODE_START };
#define N_CALC 4
/* internal steps one doStep may take: STEP_BUDGET + H * STEP_RATE (an average
 * of 10 ns per step over a long communication step; slave.py's step_budget) */
#define STEP_BUDGET 20000
#define STEP_RATE 1e8
#define MSG 512

typedef struct { int64_t role, index, open; double start, lo, hi; char name[64]; } var_t;
/* open: bit 0 the lower bound is excluded, bit 1 the upper */

typedef struct {
    int64_t drive_mode, load_mode, n, i_in, i_fl, nF, nI, n_orb, radau, n_extra, n_rule;
    double ratio, h_max, J_load, calc[N_CALC];
    double h_max0, calc0[N_CALC];       /* at the built study scales */
    double *kin, *F, *F0;               /* F: the model at the instance's scales; F0: as built */
    int64_t *I, *extra;     /* extra outputs: (element, el_out column) pairs */
    int64_t *rule;          /* study power laws: (F entry, scale) pairs, with */
    double *rule_exp;       /*   their exponents; F[i] = F0[i] (s / s_built)^p */
    double sexp[N_SCALAR][N_STUDY];     /* the same for h_max and calc */
    int64_t n_jrule, nf;    /* J_load: n_jrule < 0 fixed; else F[jrule[j]] += dJ jslope[j], */
    int64_t *jrule;         /*   calc += dJ cjslope, then minv, vel_scale, h_max from the */
    double *jslope, cjslope[N_CALC];    /*   mass matrix (rc_mass_derived) with */
    double *K_ff, *K_diag, *K_work;     /*   K_ff, K_diag x the stiffness scale */
    int64_t n_drule, *drule, *dg_idx;   /* damping: F[i]^2 x (1 + beta dJ) / (1 + delta dJ), */
    double *drule_bd, *dg_val;          /*   lin_C[g] += dc x pattern (native.py _damping_rules) */
    rc_orbit *orb;
    rc_model A;
} variant_t;

/* what getFMUstate saves: the engine state and everything the step depends on */
typedef struct {
    double t, h, t_start, tol, fmi_tol, w0, rate_h, solver[2], in[N_IN], study[N_STUDY], J_load;
    int64_t mode[3], initialized, has_fmi_tol, n_state, overload;
} snap_t;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    int n_var, n_variants;
    var_t *vars;
    variant_t *variants, *cur;
    rc_work *work;            /* DOPRI5 / ROS2 scratch, or */
    rc_radau *radau;          /* Radau IIA's workspace carried between steps */
    double radau_coef[RC_RADAU_NCOEF];
    double rated_torque, peak_torque;   /* the reducer's ratings [N*m] (fixed parameters) */
    double study_built[N_STUDY];        /* the scales the model was built at */
    double J_built;                     /* the J_load it was built with */
    double *y, *u, *Q, *el, *dy, *ysave;
    snap_t s;
    char *errors;   /* MSG bytes per value reference; "" = no error */
    int64_t n_max;
} inst_t;

static void logf_(inst_t *c, fmi2Status st, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the text goes in as the format itself (with any % doubled): importers
     * whose logger cannot read C varargs (fmpy's ctypes callback) see it whole */
    char esc[2 * sizeof buf];
    size_t k = 0;
    for (const char *p = buf; *p && k + 2 < sizeof esc; p++) {
        if (*p == '%')
            esc[k++] = '%';
        esc[k++] = *p;
    }
    esc[k] = 0;
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, st,
                     st == fmi2OK ? "logAll" : st == fmi2Warning ? "logStatusWarning" : "logStatusError", esc);
}

static int read_i(FILE *f, int64_t *v, size_t k) { return fread(v, sizeof(int64_t), k, f) == k; }
static int read_d(FILE *f, double *v, size_t k) { return fread(v, sizeof(double), k, f) == k; }

static int load_resources(inst_t *c, const char *dir)
{
    char path[2100];
    snprintf(path, sizeof path, "%s/model.bin", dir);
    FILE *f = fopen(path, "rb");
    if (!f) {
        logf_(c, fmi2Fatal, "cannot open %s", path);
        return 0;
    }
    int64_t hdr[2], nv;
    int ok = read_i(f, hdr, 2) && hdr[0] == 0x52434d4f44454c31LL && hdr[1] == FORMAT && read_i(f, &nv, 1)
        && read_d(f, c->radau_coef, RC_RADAU_NCOEF);
    if (ok) {
        c->n_var = (int)nv;
        c->vars = calloc((size_t)nv, sizeof(var_t));
        ok = c->vars != NULL;
    }
    for (int k = 0; ok && k < c->n_var; k++) {
        var_t *v = &c->vars[k];
        int64_t ln;
        double d[3];
        ok = read_i(f, &v->role, 1) && read_i(f, &v->index, 1) && read_i(f, &v->open, 1) && read_d(f, d, 3)
            && read_i(f, &ln, 1)
            && ln > 0 && ln < 64 && fread(v->name, 1, (size_t)ln, f) == (size_t)ln;
        v->start = d[0]; v->lo = d[1]; v->hi = d[2];
    }
    c->rated_torque = c->peak_torque = -1.0;
    for (int k = 0; ok && k < c->n_var; k++) {
        if (strcmp(c->vars[k].name, "rated_torque") == 0) c->rated_torque = c->vars[k].start;
        if (strcmp(c->vars[k].name, "peak_torque") == 0) c->peak_torque = c->vars[k].start;
    }
    ok = ok && c->peak_torque > 0.0 && c->rated_torque > 0.0;
    int64_t nvar;
    ok = ok && read_i(f, &nvar, 1) && nvar > 0;
    if (ok) {
        c->n_variants = (int)nvar;
        c->variants = calloc((size_t)nvar, sizeof(variant_t));
        ok = c->variants != NULL;
    }
    for (int k = 0; ok && k < c->n_variants; k++) {
        variant_t *m = &c->variants[k];
        int64_t hi[9];
        double hd[3 + N_CALC];
        ok = read_i(f, hi, 9) && read_d(f, hd, 3 + N_CALC);
        if (!ok)
            break;
        m->drive_mode = hi[0]; m->load_mode = hi[1]; m->n = hi[2]; m->i_in = hi[3]; m->i_fl = hi[4];
        m->nF = hi[5]; m->nI = hi[6]; m->n_orb = hi[7]; m->radau = hi[8];
        m->ratio = hd[0]; m->h_max = hd[1]; m->J_load = hd[2];
        memcpy(m->calc, hd + 3, sizeof m->calc);
        ok = read_i(f, &m->n_extra, 1) && m->n_extra >= 0 && m->n_extra < 10000;
        m->extra = ok ? malloc((size_t)(2 * m->n_extra + 1) * sizeof(int64_t)) : NULL;
        ok = ok && m->extra && read_i(f, m->extra, (size_t)(2 * m->n_extra));
        if (!ok)
            break;
        m->kin = malloc((size_t)m->n * sizeof(double));
        m->orb = calloc((size_t)(m->n_orb + 1), sizeof(rc_orbit));
        m->F = malloc((size_t)(m->nF + 1) * sizeof(double));
        m->I = malloc((size_t)m->nI * sizeof(int64_t));
        ok = m->kin && m->orb && m->F && m->I && read_d(f, m->kin, (size_t)m->n);
        for (int64_t o = 0; ok && o < m->n_orb; o++) {
            int64_t oi[3];
            double od[2];
            ok = read_i(f, oi, 3) && read_d(f, od, 2);
            m->orb[o] = (rc_orbit){oi[0], oi[1], oi[2], od[0], od[1]};
        }
        ok = ok && read_d(f, m->F, (size_t)m->nF) && read_i(f, m->I, (size_t)m->nI)
            && rc_unpack(m->F, m->nF, m->I, m->nI, &m->A) == 0 && m->A.n == m->n;
        ok = ok && read_i(f, &m->n_rule, 1) && m->n_rule >= 0 && m->n_rule <= N_STUDY * m->nF;
        if (ok) {
            m->rule = malloc((size_t)(2 * m->n_rule + 1) * sizeof(int64_t));
            m->rule_exp = malloc((size_t)(m->n_rule + 1) * sizeof(double));
            m->F0 = malloc((size_t)(m->nF + 1) * sizeof(double));
            ok = m->rule && m->rule_exp && m->F0 && read_i(f, m->rule, (size_t)(2 * m->n_rule))
                && read_d(f, m->rule_exp, (size_t)m->n_rule) && read_d(f, &m->sexp[0][0], N_SCALAR * N_STUDY);
        }
        for (int64_t r = 0; ok && r < m->n_rule; r++)
            ok = m->rule[2 * r] >= 0 && m->rule[2 * r] < m->nF && m->rule[2 * r + 1] >= 0
                && m->rule[2 * r + 1] < N_STUDY;
        ok = ok && read_i(f, &m->n_jrule, 1) && m->n_jrule >= -1 && m->n_jrule <= m->nF;
        if (ok && m->n_jrule >= 0) {
            m->jrule = malloc((size_t)(m->n_jrule + 1) * sizeof(int64_t));
            m->jslope = malloc((size_t)(m->n_jrule + 1) * sizeof(double));
            ok = m->jrule && m->jslope && read_i(f, m->jrule, (size_t)m->n_jrule)
                && read_d(f, m->jslope, (size_t)m->n_jrule) && read_d(f, m->cjslope, N_CALC)
                && read_i(f, &m->nf, 1) && m->nf >= 0 && m->nf <= m->n;
            if (ok) {
                m->K_ff = malloc((size_t)(m->nf * m->nf + 1) * sizeof(double));
                m->K_diag = malloc((size_t)(m->n + 1) * sizeof(double));
                m->K_work = malloc((size_t)(m->nf * m->nf + m->n + 1) * sizeof(double));
                ok = m->K_ff && m->K_diag && m->K_work && read_d(f, m->K_ff, (size_t)(m->nf * m->nf))
                    && read_d(f, m->K_diag, (size_t)m->n);
            }
            for (int64_t j = 0; ok && j < m->n_jrule; j++)
                ok = m->jrule[j] >= 0 && m->jrule[j] < m->nF;
            ok = ok && read_i(f, &m->n_drule, 1) && m->n_drule >= 0 && m->n_drule <= m->nF;
            int64_t ng = 0;
            if (ok) {
                m->drule = malloc((size_t)(2 * m->n_drule + 1) * sizeof(int64_t));
                m->drule_bd = malloc((size_t)(2 * m->n_drule + 1) * sizeof(double));
                ok = m->drule && m->drule_bd && read_i(f, m->drule, (size_t)(2 * m->n_drule))
                    && read_d(f, m->drule_bd, (size_t)(2 * m->n_drule));
            }
            for (int64_t j = 0; ok && j < m->n_drule; j++) {
                ok = m->drule[2 * j] >= 0 && m->drule[2 * j] < m->nF && m->drule[2 * j + 1] >= 0
                    && m->drule[2 * j + 1] <= m->nF;
                ng += ok ? m->drule[2 * j + 1] : 0;
            }
            if (ok) {
                m->dg_idx = malloc((size_t)(ng + 1) * sizeof(int64_t));
                m->dg_val = malloc((size_t)(ng + 1) * sizeof(double));
                ok = m->dg_idx && m->dg_val && read_i(f, m->dg_idx, (size_t)ng) && read_d(f, m->dg_val, (size_t)ng);
            }
            for (int64_t g = 0; ok && g < ng; g++)
                ok = m->dg_idx[g] >= 0 && m->dg_idx[g] < m->nF;
        }
        if (ok) {
            memcpy(m->F0, m->F, (size_t)m->nF * sizeof(double));
            m->h_max0 = m->h_max;
            memcpy(m->calc0, m->calc, sizeof m->calc);
        }
        for (int64_t e = 0; ok && e < m->n_extra; e++)
            ok = m->extra[2 * e] >= 0 && m->extra[2 * e] < m->A.n_el && m->extra[2 * e + 1] >= 0
                && m->extra[2 * e + 1] < RC_N_EL_OUT;
        if (m->n > c->n_max)
            c->n_max = m->n;
    }
    fclose(f);
    if (!ok)
        logf_(c, fmi2Fatal, "%s is damaged or from another version of reducer-fmu", path);
    return ok;
}

static void free_inst(inst_t *c)
{
    if (!c)
        return;
    for (int k = 0; c->variants && k < c->n_variants; k++) {
        free(c->variants[k].kin); free(c->variants[k].orb);
        free(c->variants[k].F); free(c->variants[k].I); free(c->variants[k].extra);
        free(c->variants[k].F0); free(c->variants[k].rule); free(c->variants[k].rule_exp);
        free(c->variants[k].jrule); free(c->variants[k].jslope); free(c->variants[k].K_ff);
        free(c->variants[k].K_diag); free(c->variants[k].K_work);
        free(c->variants[k].drule); free(c->variants[k].drule_bd);
        free(c->variants[k].dg_idx); free(c->variants[k].dg_val);
    }
    free(c->variants);
    free(c->vars);
    free(c->errors);
    free(c->y); free(c->u); free(c->Q); free(c->el); free(c->dy); free(c->ysave);
    rc_work_free(c->work);
    rc_radau_free(c->radau);
    free(c);
}

static void defaults(inst_t *c)
{
    memset(&c->s, 0, sizeof c->s);
    for (int k = 0; k < c->n_var; k++) {
        var_t *v = &c->vars[k];
        if (v->role == ROLE_INPUT) c->s.in[v->index] = v->start;
        if (v->role == ROLE_SOLVER) c->s.solver[v->index] = v->start;
        if (v->role == ROLE_MODE) c->s.mode[v->index] = (int64_t)v->start;
        if (v->role == ROLE_STUDY) c->s.study[v->index] = c->study_built[v->index] = v->start;
        if (v->role == ROLE_JLOAD) c->s.J_load = c->J_built = v->start;
        c->errors[(size_t)k * MSG] = 0;
    }
    c->cur = NULL;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuGUID; (void)visible; (void)loggingOn;
    inst_t *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    if (functions)
        c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "reducer");
    if (fmuType != fmi2CoSimulation) {
        logf_(c, fmi2Error, "this FMU supports co-simulation only");
        free_inst(c);
        return NULL;
    }
    const char *loc = fmuResourceLocation ? fmuResourceLocation : "";
    if (strncmp(loc, "file://", 7) == 0) {
        loc += 7;
        if (strncmp(loc, "localhost/", 10) == 0)
            loc += 9;
    } else if (strncmp(loc, "file:", 5) == 0) {
        loc += 5;
    }
    char dir[2048];
    size_t k = 0;
    for (const char *p = loc; *p && k + 1 < sizeof dir; p++) {   /* undo %-escapes */
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            dir[k++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            dir[k++] = *p;
        }
    }
    dir[k] = 0;
    if (!load_resources(c, dir)) {
        free_inst(c);
        return NULL;
    }
    int64_t m = 3 * c->n_max + 3;
    c->errors = calloc((size_t)c->n_var, MSG);
    c->y = calloc((size_t)m, sizeof(double));
    c->ysave = calloc((size_t)m, sizeof(double));
    c->dy = calloc((size_t)m, sizeof(double));
    c->u = calloc((size_t)c->n_max, sizeof(double));
    c->Q = calloc((size_t)c->n_max, sizeof(double));
    c->el = NULL;
    if (!c->errors || !c->y || !c->ysave || !c->dy || !c->u || !c->Q) {
        free_inst(c);
        return NULL;
    }
    defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component comp) { free_inst((inst_t *)comp); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[])
{
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real startTime, fmi2Boolean stopDefined, fmi2Real stopTime)
{
    inst_t *c = comp;
    (void)stopDefined; (void)stopTime;
    c->s.t_start = startTime;
    if (tolDefined && tol > 0.0) {
        c->s.fmi_tol = tol;
        c->s.has_fmi_tol = 1;
    }
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }

/* ---- engine helpers (the C side of simulate.py's assembled_state, rigid_move) ---- */

static void refresh(inst_t *c)
{
    double p[3];
    rc_internal_forces(&c->cur->A, c->y, c->Q, c->el, p);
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

static void rigid_move(inst_t *c, double dq, double dw)
{
    variant_t *m = c->cur;
    int64_t n = m->n;
    double th0[64], w0[64];
    for (int64_t o = 0; o < m->n_orb && o < 64; o++) {
        th0[o] = c->y[m->orb[o].crank];
        w0[o] = c->y[n + m->orb[o].crank];
    }
    for (int64_t i = 0; i < n; i++) {
        c->y[i] += m->kin[i] * dq;
        c->y[n + i] += m->kin[i] * dw;
    }
    for (int64_t o = 0; o < m->n_orb && o < 64; o++) {
        const rc_orbit *b = &m->orb[o];
        double p0x, p0y, v0x, v0y, p1x, p1y, v1x, v1y;
        orbit_pos(b, th0[o], &p0x, &p0y);
        orbit_vel(b, th0[o], w0[o], &v0x, &v0y);
        orbit_pos(b, c->y[b->crank], &p1x, &p1y);
        orbit_vel(b, c->y[b->crank], c->y[n + b->crank], &v1x, &v1y);
        c->y[b->x] += p1x - p0x;
        c->y[b->y] += p1y - p0y;
        c->y[n + b->x] += v1x - v0x;
        c->y[n + b->y] += v1y - v0y;
    }
}

static void apply_inputs(inst_t *c)
{
    variant_t *m = c->cur;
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
        rigid_move(c, c->s.in[IN_PHI_OUT] - c->y[m->i_fl], c->s.in[IN_W_OUT] - c->y[n + m->i_fl]);
    }
    if (m->load_mode == 1)
        c->u[m->i_fl] -= c->s.in[IN_TAU_LOAD];
    else if (m->load_mode == 2)
        c->u[m->i_fl] += c->s.in[IN_TAU_LINK];
}

/* The current variant's buffer, step limit and calculated parameters at the
 * instance's study scales and J_load: the built ones where all are as built.
 * Nonzero if the mass matrix with that J_load is not positive definite. */
static int apply_study(inst_t *c)
{
    variant_t *m = c->cur;
    double r[N_STUDY];
    int same = 1;
    for (int k = 0; k < N_STUDY; k++) {
        r[k] = c->study_built[k] > 0.0 ? c->s.study[k] / c->study_built[k] : 1.0;
        same = same && r[k] == 1.0;
    }
    memcpy(m->F, m->F0, (size_t)m->nF * sizeof(double));
    m->h_max = m->h_max0;
    memcpy(m->calc, m->calc0, sizeof m->calc);
    double dJ = m->n_jrule >= 0 ? c->s.J_load - c->J_built : 0.0;
    if (same && dJ == 0.0)
        return 0;
    for (int64_t j = 0; j < m->n_rule; j++)
        m->F[m->rule[2 * j]] *= pow(r[m->rule[2 * j + 1]], m->rule_exp[j]);
    for (int k = 0; k < N_STUDY; k++) {
        m->h_max *= pow(r[k], m->sexp[0][k]);
        for (int i = 0; i < N_CALC; i++)
            m->calc[i] *= pow(r[k], m->sexp[i + 1][k]);
    }
    if (dJ == 0.0)
        return 0;
    for (int64_t j = 0; j < m->n_jrule; j++)
        m->F[m->jrule[j]] += dJ * m->jslope[j];
    const int64_t *g = m->dg_idx;
    const double *gv = m->dg_val;
    for (int64_t j = 0; j < m->n_drule; j++) {
        int64_t i = m->drule[2 * j], ng = m->drule[2 * j + 1];
        double q = (1.0 + m->drule_bd[2 * j] * dJ) / (1.0 + m->drule_bd[2 * j + 1] * dJ);
        if (!(q > 0.0))
            return 1;
        double cj = m->F[i] * sqrt(q);
        for (int64_t k = 0; k < ng; k++)
            m->F[g[k]] += (cj - m->F[i]) * gv[k];
        m->F[i] = cj;
        g += ng;
        gv += ng;
    }
    for (int i = 0; i < N_CALC; i++)
        m->calc[i] += dJ * m->cjslope[i];
    double *Kf = m->K_work, *Kd = m->K_work + m->nf * m->nf, w;
    for (int64_t i = 0; i < m->nf * m->nf; i++)
        Kf[i] = m->K_ff[i] * r[0];          /* r[0]: stiffness_scale / built */
    for (int64_t i = 0; i < m->n; i++)
        Kd[i] = m->K_diag[i] * r[0];
    return rc_mass_derived(&m->A, Kf, Kd, &w, &m->h_max);
}

/* Value reference of the variable with this role and index (0 if none):
 * where an error about it is recorded. */
static int var_of(const inst_t *c, int64_t role, int64_t index)
{
    for (int k = 0; k < c->n_var; k++)
        if (c->vars[k].role == role && c->vars[k].index == index)
            return k;
    return 0;
}

static int select_variant(inst_t *c)
{
    for (int k = 0; k < c->n_variants; k++) {
        variant_t *m = &c->variants[k];
        if (m->drive_mode == c->s.mode[MODE_DRIVE] && m->load_mode == c->s.mode[MODE_LOAD]) {
            if (c->cur != m) {
                rc_work_free(c->work);
                rc_radau_free(c->radau);
                c->work = NULL;
                c->radau = NULL;
                free(c->el);
                c->cur = m;
                if (m->radau)
                    c->radau = rc_radau_new(&m->A, c->radau_coef);
                else
                    c->work = rc_work_new(&m->A);
                c->el = calloc((size_t)(m->A.n_el * RC_N_EL_OUT + 1), sizeof(double));
                if (!(c->work || c->radau) || !c->el)
                    return -1;
            }
            if (apply_study(c) != 0)
                return -2;
            if (c->radau)       /* a fresh start or a restored state: no carried Jacobian */
                rc_radau_reset(c->radau);
            return 1;
        }
    }
    return 0;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    inst_t *c = comp;
    int sel = select_variant(c);
    if (sel == -2) {
        int vr = var_of(c, ROLE_JLOAD, 0);
        snprintf(c->errors + (size_t)vr * MSG, MSG, "J_load = %g kg.m2 gives no positive definite mass "
                 "matrix or no positive damping (allowed: J_load > 0 within its range)", c->s.J_load);
        logf_(c, fmi2Error, "cannot build the model: %s", c->errors + (size_t)vr * MSG);
        return fmi2Error;
    }
    if (sel <= 0) {
        int vr = var_of(c, ROLE_MODE, MODE_LOAD);
        snprintf(c->errors + (size_t)vr * MSG, MSG, "drive_mode = %lld with load_mode = %lld: this "
                 "native FMU was built without that combination (rebuild it with reducer-fmu build --native)",
                 (long long)c->s.mode[MODE_DRIVE], (long long)c->s.mode[MODE_LOAD]);
        logf_(c, fmi2Error, "cannot build the model: %s", c->errors + (size_t)vr * MSG);
        return sel < 0 ? fmi2Fatal : fmi2Error;
    }
    variant_t *m = c->cur;
    int64_t n = m->n;
    c->s.tol = c->s.has_fmi_tol ? c->s.fmi_tol : c->s.solver[SOLVER_TOL];
    if (c->s.has_fmi_tol)
        logf_(c, fmi2OK, "integrator tolerance %g from setupExperiment", c->s.tol);
    int follows_link = m->load_mode != 1;
    double w_out = follows_link ? c->s.in[IN_W_OUT] : 0.0;
    if (m->drive_mode == 1 && !follows_link)
        w_out = c->s.in[IN_W_IN_REF] / m->ratio;
    double phi_out = follows_link ? c->s.in[IN_PHI_OUT] : 0.0;
    memset(c->y, 0, (size_t)(3 * n + 3) * sizeof(double));
    for (int64_t i = 0; i < n; i++) {
        c->y[i] = m->kin[i] * phi_out;
        c->y[n + i] = m->kin[i] * w_out;
    }
    for (int64_t o = 0; o < m->n_orb; o++) {
        const rc_orbit *b = &m->orb[o];
        orbit_pos(b, c->y[b->crank], &c->y[b->x], &c->y[b->y]);
        orbit_vel(b, c->y[b->crank], c->y[n + b->crank], &c->y[n + b->x], &c->y[n + b->y]);
    }
    c->s.t = c->s.t_start;
    c->s.h = 0.0;
    c->s.n_state = 3 * n + 3;
    apply_inputs(c);
    c->s.w0 = c->y[n + m->i_fl];
    if (c->s.mode[MODE_START]) {    /* start from the static equilibrium under the inputs */
        int64_t it;
        double worst;
        int st = rc_static_equilibrium(&m->A, c->y, c->u, m->n_orb, m->orb, RC_EQ_MAX_ITER, RC_EQ_RTOL,
                                       &it, &worst);
        if (st != RC_EQ_OK) {
            int vr = var_of(c, ROLE_MODE, MODE_START);
            if (st == RC_EQ_SINGULAR)
                snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 1: the free stiffness matrix "
                         "is singular (a free rigid-body mode): no static equilibrium under load");
            else
                snprintf(c->errors + (size_t)vr * MSG, MSG, "start_loaded = 1: Newton's method for the "
                         "static equilibrium did not converge in %d iterations (largest correction %.3g "
                         "deflection scales) (and by load continuation from 100x the load)", RC_EQ_MAX_ITER,
                         worst);
            logf_(c, fmi2Error, "%s", c->errors + (size_t)vr * MSG);
            return st == RC_EQ_NO_MEMORY ? fmi2Fatal : fmi2Error;
        }
    }
    c->s.rate_h = 0.0;
    c->s.initialized = 1;
    refresh(c);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2Reset(fmi2Component comp)
{
    inst_t *c = comp;
    defaults(c);
    return fmi2OK;
}

/* ---- outputs (slave.py's _bind_outputs) ---------------------------------- */

static double coupled_force(inst_t *c, int64_t d)
{
    variant_t *m = c->cur;
    double f = c->Q[d];
    if (m->A.coupled) {
        int64_t n = m->n;
        int any = 0;
        for (int64_t j = 0; j < n; j++)
            if (j != d && m->A.mfull[d * n + j] != 0.0)
                any = 1;
        if (any) {
            double *Qs = malloc((size_t)n * sizeof(double));
            double *els = malloc((size_t)(m->A.n_el * RC_N_EL_OUT + 1) * sizeof(double));
            if (Qs && els) {
                rc_rhs(&m->A, c->y, c->u, c->dy, Qs, els);
                double acc = 0.0;
                for (int64_t j = 0; j < n; j++)
                    if (j != d)
                        acc += m->A.mfull[d * n + j] * c->dy[n + j];
                f -= acc;
            }
            free(Qs);
            free(els);
        }
    }
    return f;
}

static double link_torque(inst_t *c)
{
    variant_t *m = c->cur;
    int64_t n = m->n;
    double acc;
    if (c->s.rate_h > 0.0) {
        acc = (c->y[n + m->i_fl] - c->s.w0) / c->s.rate_h;
    } else {
        double *Qs = malloc((size_t)n * sizeof(double));
        double *els = malloc((size_t)(m->A.n_el * RC_N_EL_OUT + 1) * sizeof(double));
        acc = 0.0;
        if (Qs && els) {
            rc_rhs(&m->A, c->y, c->u, c->dy, Qs, els);
            acc = c->dy[n + m->i_fl];
        }
        free(Qs);
        free(els);
    }
    return (m->n_jrule >= 0 ? c->s.J_load : m->J_load) * acc - c->s.in[IN_TAU_LINK];
}

static double tau_motor(inst_t *c)
{
    variant_t *m = c->cur;
    if (m->drive_mode == 1)
        return -(coupled_force(c, m->i_in) + c->u[m->i_in]);
    return c->s.in[IN_TAU_IN];
}

static double tau_out(inst_t *c)
{
    return c->cur->load_mode == 2 ? link_torque(c) : coupled_force(c, c->cur->i_fl);
}

static double output(inst_t *c, int64_t k)
{
    if (!c->s.initialized)
        return 0.0;
    variant_t *m = c->cur;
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

static double extra_output(inst_t *c, int64_t k)
{
    if (!c->s.initialized)
        return 0.0;
    const int64_t *p = c->cur->extra + 2 * k;
    return c->el[p[0] * RC_N_EL_OUT + p[1]];
}

/* ---- get/set ------------------------------------------------------------ */

static var_t *lookup(inst_t *c, fmi2ValueReference vr)
{
    if ((int)vr >= c->n_var) {
        logf_(c, fmi2Error, "value reference %u is not a variable of this FMU (0..%d)", vr, c->n_var - 1);
        return NULL;
    }
    return &c->vars[vr];
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    inst_t *c = comp;
    for (size_t k = 0; k < nvr; k++) {
        var_t *v = lookup(c, vr[k]);
        if (!v)
            return fmi2Error;
        switch (v->role) {
        case ROLE_INPUT: value[k] = c->s.in[v->index]; break;
        case ROLE_OUTPUT:
            if (v->index == OUT_OVERLOAD) {
                logf_(c, fmi2Error, "%s is an Integer variable", v->name);
                return fmi2Error;
            }
            value[k] = output(c, v->index);
            break;
        case ROLE_SOLVER: value[k] = c->s.solver[v->index]; break;
        case ROLE_STUDY: value[k] = c->s.study[v->index]; break;
        case ROLE_JLOAD: value[k] = c->s.J_load; break;
        case ROLE_FIXED_REAL: value[k] = v->start; break;
        case ROLE_CALC: value[k] = c->s.initialized ? c->cur->calc[v->index] : 0.0; break;
        case ROLE_EXTRA_REAL: value[k] = extra_output(c, v->index); break;
        default:
            logf_(c, fmi2Error, "%s is an Integer variable", v->name);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    inst_t *c = comp;
    for (size_t k = 0; k < nvr; k++) {
        var_t *v = lookup(c, vr[k]);
        if (!v)
            return fmi2Error;
        if (v->role == ROLE_MODE)
            value[k] = (fmi2Integer)c->s.mode[v->index];
        else if (v->role == ROLE_FIXED_INT)
            value[k] = (fmi2Integer)v->start;
        else if (v->role == ROLE_EXTRA_INT)
            value[k] = (fmi2Integer)extra_output(c, v->index);
        else if (v->role == ROLE_OUTPUT && v->index == OUT_OVERLOAD)
            value[k] = (fmi2Integer)c->s.overload;
        else {
            logf_(c, fmi2Error, "%s is a Real variable", v->name);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

static fmi2Status reject(inst_t *c, fmi2ValueReference vr, const char *fmt, double x)
{
    char *msg = c->errors + (size_t)vr * MSG;
    snprintf(msg, MSG, fmt, c->vars[vr].name, x, c->vars[vr].lo, c->vars[vr].hi);
    logf_(c, fmi2Error, "%s", msg);
    return fmi2Error;
}

static fmi2Status set_value(inst_t *c, fmi2ValueReference vr, double x)
{
    var_t *v = lookup(c, vr);
    if (!v)
        return fmi2Error;
    if (v->role == ROLE_INPUT) {
        if (!isfinite(x))
            return reject(c, vr, "%s = %g is outside the allowed range (%g, %g): inputs must be finite; "
                          "value not applied", x);
        c->s.in[v->index] = x;
    } else if (v->role == ROLE_OUTPUT || v->role == ROLE_CALC || v->role == ROLE_EXTRA_REAL
               || v->role == ROLE_EXTRA_INT) {
        logf_(c, fmi2Error, "%s is not settable (causality output or calculatedParameter)", v->name);
        return fmi2Error;
    } else if (c->s.initialized) {
        return reject(c, vr, "%s = %g: parameter is fixed after initialization (set it before "
                      "fmi2EnterInitializationMode or call fmi2Reset); allowed range [%g, %g]", x);
    } else if (v->role == ROLE_FIXED_REAL || v->role == ROLE_FIXED_INT) {
        if (x != v->start) {
            char fmt[MSG];
            snprintf(fmt, sizeof fmt, "%%s = %%g: fixed at %.17g in this native FMU, allowed range "
                     "[%%g, %%g] at build time (bake another value with reducer-fmu build --native "
                     "--set %s=VALUE, or use the Python FMU); value not applied", v->start, v->name);
            return reject(c, vr, fmt, x);
        }
    } else {
        int lo_ok = (v->open & 1) ? x > v->lo : x >= v->lo, hi_ok = (v->open & 2) ? x < v->hi : x <= v->hi;
        if (!(lo_ok && hi_ok) || (v->role == ROLE_MODE && x != floor(x))) {
            char fmt[MSG];
            snprintf(fmt, sizeof fmt, "%%s = %%g is outside the allowed range %c%%g, %%g%c; value not applied",
                     (v->open & 1) ? '(' : '[', (v->open & 2) ? ')' : ']');
            return reject(c, vr, fmt, x);
        }
        if (v->role == ROLE_SOLVER)
            c->s.solver[v->index] = x;
        else if (v->role == ROLE_STUDY)
            c->s.study[v->index] = x;
        else if (v->role == ROLE_JLOAD)
            c->s.J_load = x;
        else
            c->s.mode[v->index] = (int64_t)x;
    }
    c->errors[(size_t)vr * MSG] = 0;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < nvr; k++)
        if (set_value(comp, vr[k], value[k]) != fmi2OK)
            st = fmi2Error;
    return st;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    fmi2Status st = fmi2OK;
    for (size_t k = 0; k < nvr; k++)
        if (set_value(comp, vr[k], (double)value[k]) != fmi2OK)
            st = fmi2Error;
    return st;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
{ (void)vr; (void)v; if (n) { logf_(c, fmi2Error, "this FMU has no Boolean variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
{ (void)vr; (void)v; if (n) { logf_(c, fmi2Error, "this FMU has no Boolean variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
{ (void)vr; (void)v; if (n) { logf_(c, fmi2Error, "this FMU has no String variables"); return fmi2Error; } return fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
{ (void)vr; (void)v; if (n) { logf_(c, fmi2Error, "this FMU has no String variables"); return fmi2Error; } return fmi2OK; }

/* ---- stepping ----------------------------------------------------------- */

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
 * its value and the allowed range (0: within; slave.py's _overload_message):
 * tau_out, what the reducer carried, or with with_out = 0 (a step that
 * failed) the load the inputs put on it. */
static int overload_text(inst_t *c, int with_out, char *buf, size_t size)
{
    variant_t *m = c->cur;
    const char *names[3];
    double vals[3], lims[3];
    int k = 0;
    if (with_out) {
        names[k] = "tau_out";
        vals[k] = tau_out(c);
        lims[k++] = c->peak_torque;
    } else {
        if (m->load_mode == 1 || m->load_mode == 2) {
            names[k] = m->load_mode == 1 ? "tau_load" : "tau_link";
            vals[k] = c->s.in[m->load_mode == 1 ? IN_TAU_LOAD : IN_TAU_LINK];
            lims[k++] = c->peak_torque;
        }
        if (m->drive_mode == 0) {
            names[k] = "tau_in";
            vals[k] = c->s.in[IN_TAU_IN];
            lims[k++] = c->peak_torque / fabs(m->ratio);
        }
    }
    for (int j = 0; j < k; j++)
        if (fabs(vals[j]) > lims[j]) {
            snprintf(buf, size, "overload: %s = %g N.m is outside the allowed range [%g, %g] N.m "
                     "(peak_torque = %g N.m at the output, rated %g N.m): the results are outside the "
                     "model's validity (tooth breakage, bearing damage)", names[j], vals[j], -lims[j],
                     lims[j], c->peak_torque, c->rated_torque);
            return 1;
        }
    return 0;
}

/* after a step: sets overload; its onset logs one warning */
static fmi2Status overload_check(inst_t *c)
{
    char msg[MSG];
    if (!overload_text(c, 1, msg, sizeof msg)) {
        c->s.overload = 0;
        return fmi2OK;
    }
    if (!c->s.overload)
        logf_(c, fmi2Warning, "%s", msg);
    c->s.overload = 1;
    return fmi2Warning;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real H, fmi2Boolean noSetPrior)
{
    inst_t *c = comp;
    (void)noSetPrior;
    int blocked = 0;
    for (int k = 0; k < c->n_var; k++)
        if (c->errors[(size_t)k * MSG]) {
            logf_(c, fmi2Error, "refusing to step: %s", c->errors + (size_t)k * MSG);
            blocked = 1;
        }
    if (blocked)
        return fmi2Discard;
    if (!c->s.initialized) {
        logf_(c, fmi2Error, "doStep called before initialization");
        return fmi2Error;
    }
    if (!(H > 0.0 && isfinite(H))) {
        logf_(c, fmi2Error, "communicationStepSize = %g is outside the allowed range (0, inf)", H);
        return fmi2Discard;
    }
    if (fabs(t - c->s.t) > 1e-9 * fmax(1.0, fabs(t))) {
        logf_(c, fmi2Error, "currentCommunicationPoint = %.17g does not continue from the FMU time "
              "%.17g (steps must be consecutive; restore a state to go back)", t, c->s.t);
        return fmi2Discard;
    }
    variant_t *m = c->cur;
    int64_t n = m->n, ns = 3 * n + 3;
    memcpy(c->ysave, c->y, (size_t)ns * sizeof(double));
    double t_save = c->s.t, h_save = c->s.h;
    c->s.rate_h = 0.0;
    apply_inputs(c);
    c->s.w0 = c->y[n + m->i_fl];
    c->s.t = t;
    double h_max = c->s.solver[SOLVER_MAX_STEP] > 0.0 ? c->s.solver[SOLVER_MAX_STEP] : m->h_max;
    if (!m->A.stiff && h_max > m->h_max)
        h_max = m->h_max;        /* DOPRI5 keeps its stability limit */
    double out[2];
    int64_t counts[2];
    int64_t budget = STEP_BUDGET + (int64_t)fmin(H * STEP_RATE, 1e15);
    int st = m->radau ? rc_radau_advance(&m->A, c->radau, c->y, c->u, t, t + H, c->s.tol, c->s.h, h_max,
                                         budget, c->Q, c->el, out, counts)
                      : rc_advance(&m->A, c->work, c->y, c->u, t, t + H, c->s.tol, c->s.h, h_max,
                                   budget, c->Q, c->el, out, counts);
    if (st != RC_OK) {
        memcpy(c->y, c->ysave, (size_t)ns * sizeof(double));
        c->s.t = t_save;
        c->s.h = h_save;
        refresh(c);
        char over[MSG] = "";
        if (overload_text(c, 0, over + 2, sizeof over - 2))
            memcpy(over, "; ", 2);
        logf_(c, fmi2Error, "simulation diverged: %s at t = %.9g s (step from %.9g s of %g s); state "
              "kept at the step start%s", status_text(st), out[0], t, H, over);
        return fmi2Discard;
    }
    c->s.t = t + H;
    c->s.h = out[1];
    c->s.rate_h = H;
    return overload_check(c);
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{ (void)c; (void)s; *v = fmi2OK; return fmi2OK; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{ inst_t *i = c; if (s == fmi2LastSuccessfulTime) { *v = i->s.t; return fmi2OK; } return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{ (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{ (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{ (void)c; (void)s; (void)v; return fmi2Discard; }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[])
{ (void)vr; (void)n; (void)o; (void)v; logf_(c, fmi2Error, "input derivatives are not supported"); return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[])
{ (void)vr; (void)n; (void)o; (void)v; logf_(c, fmi2Error, "output derivatives are not supported"); return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
{ (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; logf_(c, fmi2Error, "directional derivatives are not supported"); return fmi2Error; }

/* ---- FMU state: everything the next steps depend on, bit for bit --------- */

/* y (3 n + 3) then u (n), at the largest variant's size */
typedef struct { snap_t s; double *y; char *errors; } fmu_state_t;
#define YU_LEN(c) ((size_t)(4 * (c)->n_max + 3))

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *out)
{
    inst_t *c = comp;
    fmu_state_t *f = *out ? (fmu_state_t *)*out : calloc(1, sizeof *f);
    if (!f)
        return fmi2Error;
    if (!f->y)
        f->y = calloc(YU_LEN(c), sizeof(double));
    if (!f->errors)
        f->errors = calloc((size_t)c->n_var, MSG);
    if (!f->y || !f->errors)
        return fmi2Error;
    f->s = c->s;
    memcpy(f->y, c->y, (size_t)(3 * c->n_max + 3) * sizeof(double));
    memcpy(f->y + 3 * c->n_max + 3, c->u, (size_t)c->n_max * sizeof(double));
    memcpy(f->errors, c->errors, (size_t)c->n_var * MSG);
    *out = f;
    return fmi2OK;
}

static fmi2Status restore(inst_t *c, const snap_t *s, const double *yu, const char *errors)
{
    c->s = *s;
    if (c->s.initialized && select_variant(c) <= 0)   /* modes are fixed after initialization */
        return fmi2Error;
    memcpy(c->y, yu, (size_t)(3 * c->n_max + 3) * sizeof(double));
    memcpy(c->u, yu + 3 * c->n_max + 3, (size_t)c->n_max * sizeof(double));
    memcpy(c->errors, errors, (size_t)c->n_var * MSG);
    if (c->s.initialized)
        refresh(c);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate st)
{
    fmu_state_t *f = st;
    if (!f)
        return fmi2Error;
    return restore(comp, &f->s, f->y, f->errors);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st)
{
    (void)c;
    if (st && *st) {
        fmu_state_t *f = *st;
        free(f->y);
        free(f->errors);
        free(f);
        *st = NULL;
    }
    return fmi2OK;
}

static size_t ser_size(inst_t *c)
{
    return 16 + sizeof(snap_t) + YU_LEN(c) * sizeof(double) + (size_t)c->n_var * MSG;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *size)
{
    (void)st;
    *size = ser_size(c);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate st, fmi2Byte buf[], size_t size)
{
    inst_t *c = comp;
    fmu_state_t *f = st;
    if (!f || size < ser_size(c))
        return fmi2Error;
    memset(buf, 0, 16);
    memcpy(buf, "RCSTATE1", 8);
    int64_t nv = c->n_var;
    memcpy(buf + 8, &nv, 8);
    char *p = buf + 16;
    memcpy(p, &f->s, sizeof(snap_t)); p += sizeof(snap_t);
    memcpy(p, f->y, YU_LEN(c) * sizeof(double)); p += YU_LEN(c) * sizeof(double);
    memcpy(p, f->errors, (size_t)c->n_var * MSG);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte buf[], size_t size, fmi2FMUstate *st)
{
    inst_t *c = comp;
    int64_t nv;
    if (size < ser_size(c) || memcmp(buf, "RCSTATE1", 8) != 0) {
        logf_(c, fmi2Error, "serialized state of %zu bytes is not a state of this FMU", size);
        return fmi2Error;
    }
    memcpy(&nv, buf + 8, 8);
    if (nv != c->n_var) {
        logf_(c, fmi2Error, "serialized state belongs to another FMU");
        return fmi2Error;
    }
    fmu_state_t *f = calloc(1, sizeof *f);
    if (!f)
        return fmi2Error;
    f->y = calloc(YU_LEN(c), sizeof(double));
    f->errors = calloc((size_t)c->n_var, MSG);
    if (!f->y || !f->errors) {
        fmi2FreeFMUstate(comp, (fmi2FMUstate *)&f);
        return fmi2Error;
    }
    const char *p = buf + 16;
    memcpy(&f->s, p, sizeof(snap_t)); p += sizeof(snap_t);
    memcpy(f->y, p, YU_LEN(c) * sizeof(double)); p += YU_LEN(c) * sizeof(double);
    memcpy(f->errors, p, (size_t)c->n_var * MSG);
    if (*st)
        fmi2FreeFMUstate(comp, st);
    *st = f;
    return fmi2OK;
}
