/* reducer_core: the element laws (stated in engine/laws.py) and the kernel:
 * generalised forces, right-hand side, energy and elastic Jacobian of a
 * packed model. docs/engine.md has the equations and sign conventions: an
 * element's positive force pushes its driven side forward, the generalised
 * force on DOF j is -F dd/dq_j. For every free DOF i,
 * mass[i] dv_i/dt = Q_i(q, v) + u_i; a prescribed DOF has dv/dt = 0 and its
 * source supplies the reaction -(Q_i + u_i). */
#include "reducer_core.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define ELO(e, c) el_out[(e) * RC_N_EL_OUT + (c)]

/* ---- packed buffers ---------------------------------------------------- */

int64_t rc_model_size(void) { return (int64_t)sizeof(rc_model); }

int rc_unpack(const double *F, int64_t nF, const int64_t *I, int64_t nI, rc_model *A)
{
    const void *p[RC_N_FIELDS];
    int64_t len[RC_N_FIELDS];
    if (nI < 3 * RC_N_FIELDS)
        return -1;
    for (int j = 0; j < RC_N_FIELDS; j++) {
        int64_t off = I[3 * j], l = I[3 * j + 1], buf = I[3 * j + 2];
        if (off < 0 || l < 0 || (buf == 0 ? off + l > nF : off + l > nI))
            return -1;
        p[j] = buf == 0 ? (const void *)(F + off) : (const void *)(I + off);
        len[j] = l;
    }
    memset(A, 0, sizeof *A);
    int k = 0;
#define RC_FIELD_SET(name, type) A->name = p[k++];
    RC_MODEL_FIELDS(RC_FIELD_SET)
#undef RC_FIELD_SET
    A->n = len[RC_F_mass];
    A->n_el = len[RC_F_el_eta];
    A->n_fr = len[RC_F_fr_cv];
    A->n_fm = len[RC_F_fm_x];
    A->n_hy = len[RC_F_hy_el];
    A->coupled = len[RC_F_mfull] > 0;
    A->stiff = len[RC_F_lin_K] > 0;
    if (len[RC_F_mfull] != 0 && len[RC_F_mfull] != A->n * A->n)
        return -1;
    if (len[RC_F_el_k] != 3 * A->n_el || len[RC_F_el_par] != 3 * A->n_el || len[RC_F_el_ref] != 3 * A->n_el)
        return -1;
    /* the tunables' fields (what the co-simulation layer recomputes from) */
    int64_t ne = A->n_el, n = A->n, nf = 0;
    for (int64_t i = 0; i < n; i++)
        nf += !A->prescribed[i];
    if (len[RC_F_tn_built] != 4 || len[RC_F_el_gs] != ne || len[RC_F_el_ds] != ne || len[RC_F_el_dsk] != ne
        || len[RC_F_ps_ptr] != n + 1 || len[RC_F_cg_ptr] != ne + 1 || len[RC_F_ld_dof] != 1
        || len[RC_F_dl_par] != 4 * len[RC_F_dl_el] || len[RC_F_kx_diag] != n || len[RC_F_kx_ff] != nf * nf
        || len[RC_F_ps_el] != len[RC_F_ps_g] || A->ps_ptr[0] != 0 || A->ps_ptr[n] != len[RC_F_ps_el]
        || len[RC_F_cg_idx] != len[RC_F_cg_val] || A->cg_ptr[0] != 0 || A->cg_ptr[ne] != len[RC_F_cg_idx]
        || A->ld_dof[0] < -1 || A->ld_dof[0] >= n
        || len[RC_F_tp_fld] != len[RC_F_tp_par] || len[RC_F_tp_idx] != len[RC_F_tp_par]
        || len[RC_F_tp_coef] != len[RC_F_tp_par] || len[RC_F_fg_ptr] != A->n_fr + 1 || A->fg_ptr[0] != 0
        || A->fg_ptr[A->n_fr] != len[RC_F_fg_idx] || len[RC_F_fg_val] != len[RC_F_fg_idx])
        return -1;
    for (int64_t k = 0; k < len[RC_F_tp_par]; k++) {
        int64_t f = A->tp_fld[k];
        if (A->tp_par[k] < 0 || A->tp_par[k] >= len[RC_F_tp_built]
            || !(f == RC_F_el_eta || f == RC_F_fr_cv || f == RC_F_fr_tc || f == RC_F_el_onset) || A->tp_idx[k] < 0
            || A->tp_idx[k] >= len[f])
            return -1;
    }
    for (int64_t r = 0; r < A->n_fr; r++)
        if (A->fg_ptr[r + 1] < A->fg_ptr[r])
            return -1;
    /* hysteresis: explicit integration only (the implicit methods' Jacobians
     * leave it out), on linear elements without a gap, one state each */
    if (len[RC_F_el_hy] != ne || len[RC_F_hy_w] != A->n_hy || (A->n_hy > 0 && A->stiff))
        return -1;
    if (len[RC_F_fr_ts] != A->n_fr || len[RC_F_fr_us] != A->n_fr || len[RC_F_fr_ks] != A->n_fr
        || len[RC_F_el_onset] != ne)
        return -1;
    if (rc_onset_misfit(A) >= 0)
        return -1;
    for (int64_t r = 0; r < A->n_fr; r++)
        if (!(A->fr_ts[r] >= 0.0 && A->fr_us[r] > 0.0))
            return -1;
    for (int64_t e = 0; e < ne; e++)
        if (A->el_hy[e] < -1 || A->el_hy[e] >= A->n_hy)
            return -1;
    for (int64_t h = 0; h < A->n_hy; h++) {
        int64_t e = A->hy_el[h];
        if (e < 0 || e >= ne || A->el_hy[e] != h || A->el_kind[e] != RC_KIND_LINEAR || A->el_gap[e] != 0.0
            || !(A->hy_w[h] > 0.0 && isfinite(A->hy_w[h])))
            return -1;
    }
    for (int64_t k = 0; k < len[RC_F_fg_idx]; k++)
        if (A->fg_idx[k] < 0 || A->fg_idx[k] >= len[RC_F_lin_C])
            return -1;
    for (int64_t i = 0; i < n; i++)
        if (A->ps_ptr[i + 1] < A->ps_ptr[i])
            return -1;
    for (int64_t e = 0; e < ne; e++)
        if (A->cg_ptr[e + 1] < A->cg_ptr[e])
            return -1;
    for (int64_t k = 0; k < len[RC_F_ps_el]; k++)
        if (A->ps_el[k] < 0 || A->ps_el[k] >= ne)
            return -1;
    for (int64_t k = 0; k < len[RC_F_cg_idx]; k++)
        if (A->cg_idx[k] < 0 || A->cg_idx[k] >= len[RC_F_lin_C])
            return -1;
    for (int64_t k = 0; k < len[RC_F_dl_el]; k++)
        if (A->dl_el[k] < 0 || A->dl_el[k] >= ne)
            return -1;
    if (A->coupled) {        /* minv's pattern: row pointers from 0 to the column count, columns in range */
        if (len[RC_F_minv_ptr] != A->n + 1 || A->minv_ptr[0] != 0 || A->minv_ptr[A->n] != len[RC_F_minv_col])
            return -1;
        for (int64_t i = 0; i < A->n; i++)
            if (A->minv_ptr[i + 1] < A->minv_ptr[i])
                return -1;
        for (int64_t k = 0; k < len[RC_F_minv_col]; k++)
            if (A->minv_col[k] < 0 || A->minv_col[k] >= A->n)
                return -1;
    }
    return 0;
}

/* ---- laws (stated in engine/laws.py) ---------------------------------- */

static double curve_force(double s, double k1, double k2, double k3, double s1, double s2)
{
    double a = fabs(s), f;
    if (a <= s1)
        f = k1 * a;
    else if (a <= s2)
        f = k1 * s1 + k2 * (a - s1);
    else
        f = k1 * s1 + k2 * (s2 - s1) + k3 * (a - s2);
    return s >= 0.0 ? f : -f;
}

double rc_curve_force(double s, double k1, double k2, double k3, double s1, double s2)
{
    return curve_force(s, k1, k2, k3, s1, s2);
}

static double curve_energy(double s, double k1, double k2, double k3, double s1, double s2)
{
    double a = fabs(s);
    if (a <= s1)
        return 0.5 * k1 * a * a;
    double e1 = 0.5 * k1 * s1 * s1, f1 = k1 * s1;
    if (a <= s2) {
        double x = a - s1;
        return e1 + f1 * x + 0.5 * k2 * x * x;
    }
    double x2 = s2 - s1;
    double e2 = e1 + f1 * x2 + 0.5 * k2 * x2 * x2;
    double f2 = f1 + k2 * x2;
    double x = a - s2;
    return e2 + f2 * x + 0.5 * k3 * x * x;
}

static double curve_slope(double s, double k1, double k2, double k3, double s1, double s2)
{
    double a = fabs(s);
    if (a <= s1)
        return k1;
    if (a <= s2)
        return k2;
    return k3;
}

static double dead_zone(double d, double gap, int *side)
{
    if (d > gap) { *side = 1; return d - gap; }
    if (d < -gap) { *side = -1; return d + gap; }
    *side = 0;
    return 0.0;
}

/* One flank's elastic deflection s at approach x beyond the face-centre's
 * gap (x = d - gap on the forward flank, -d - gap on the reverse) when the
 * contact spreads across the face over an approach of width wdt > 0 (a
 * helix slope deviation): s = (x + wdt/2)^2 / (2 wdt) for |x| < wdt/2, x
 * beyond, so force and stiffness rise continuously from first contact;
 * ds/dx into *slope (the share of the face in contact). */
static double onset(double x, double wdt, double *slope)
{
    double hw = 0.5 * wdt;
    if (x >= hw) {
        *slope = 1.0;
        return x;
    }
    if (x <= -hw) {
        *slope = 0.0;
        return 0.0;
    }
    double u = x + hw;
    *slope = u / wdt;
    return 0.5 * u * u / wdt;
}

int64_t rc_onset_misfit(const rc_model *A)
{
    for (int64_t e = 0; e < A->n_el; e++)
        if (!(A->el_onset[e] >= 0.0) || (A->el_onset[e] > 0.0 && (A->el_s[2 * e] < 0.5 * A->el_onset[e]
            || !(A->el_kind[e] == RC_KIND_LINEAR || A->el_kind[e] == RC_KIND_ORBIT_MESH))))
            return e;
    return -1;
}

/* The onset width a linear element integrates: its el_onset with a gap; none
 * without (a two-sided spring, whose flanks never separate) */
static double linear_onset(const rc_model *A, int64_t e)
{
    return A->el_gap[e] > 0.0 ? A->el_onset[e] : 0.0;
}

/* Potential energy of onset's flank at approach x, its curve linear (k1) over
 * the onset (the builder checks s1 >= wdt / 2) */
static double onset_energy(double x, double wdt, double k1, double k2, double k3, double s1, double s2)
{
    double hw = 0.5 * wdt;
    if (x >= hw)
        return curve_energy(x, k1, k2, k3, s1, s2) + k1 * wdt * wdt / 24.0;
    if (x <= -hw)
        return 0.0;
    double u = x + hw;
    return k1 * u * u * u / (6.0 * wdt);
}

static double contact_force(double fc, double fd, int side, int has_gap)
{
    if (!has_gap)
        return fc + fd;
    if (side > 0) {
        if (fc + fd <= 0.0)
            return 0.0;
        return fc + fmin(fc, fd);
    }
    if (side < 0) {
        if (fc + fd >= 0.0)
            return 0.0;
        return fc + fmax(fc, fd);
    }
    return 0.0;
}

static double loss_factor(double force, double drive_speed, double eta, double feps, double veps)
{
    if (eta == 1.0)
        return 1.0;
    double sigma = tanh(force / feps) * tanh(drive_speed / veps);
    double inv = 1.0 / eta;
    return 0.5 * (inv + eta) + 0.5 * sigma * (inv - eta);
}

static double friction_force(double u, double cv, double tc, double ueps, double ts, double us)
{
    double c = tc;
    if (ts > 0.0) {             /* no exp per call without a breakaway */
        double q = u / us;
        c += ts * exp(-q * q);
    }
    return cv * u + c * tanh(u / ueps);
}

/* the laws exported one by one: engine/laws.py states and binds them */
double rc_hysteresis_rate(double z, double rate, double fc, double sigma)
{
    return sigma * (rate - fabs(rate) * z / fc);
}

double rc_hysteresis_fc(const rc_model *A, int64_t h)
{
    return 0.5 * A->el_k[3 * A->hy_el[h]] * A->hy_w[h];
}

/* Dahl's initial stiffness of hysteresis state h */
static double hysteresis_sigma(const rc_model *A, int64_t h)
{
    return RC_HYS_SHARPNESS * A->el_k[3 * A->hy_el[h]];
}

double rc_curve_energy(double s, double k1, double k2, double k3, double s1, double s2)
{
    return curve_energy(s, k1, k2, k3, s1, s2);
}

double rc_curve_slope(double s, double k1, double k2, double k3, double s1, double s2)
{
    return curve_slope(s, k1, k2, k3, s1, s2);
}

double rc_dead_zone(double d, double gap, int64_t *side)
{
    int sd;
    double r = dead_zone(d, gap, &sd);
    *side = sd;
    return r;
}

double rc_onset(double x, double wdt, double *slope)
{
    return onset(x, wdt, slope);
}

double rc_onset_energy(double x, double wdt, double k1, double k2, double k3, double s1, double s2)
{
    return onset_energy(x, wdt, k1, k2, k3, s1, s2);
}

double rc_contact_force(double fc, double fd, int64_t side, int64_t has_gap)
{
    return contact_force(fc, fd, (int)side, (int)has_gap);
}

double rc_loss_factor(double force, double drive_speed, double eta, double feps, double veps)
{
    return loss_factor(force, drive_speed, eta, feps, veps);
}

double rc_friction_force(double u, double cv, double tc, double ueps, double ts, double us)
{
    return friction_force(u, cv, tc, ueps, ts, us);
}

static int law_region(double s, int side, double fc, double fd, int has_gap, double s1, double s2)
{
    double a = fabs(s);
    int seg = a <= s1 ? 0 : (a <= s2 ? 1 : 2);
    if (!has_gap)
        return seg;
    int mode = 0;
    if (side > 0)
        mode = fc + fd <= 0.0 ? 0 : (fd < fc ? 1 : 2);
    else if (side < 0)
        mode = fc + fd >= 0.0 ? 0 : (fd > fc ? 1 : 2);
    return 9 * (side + 1) + 3 * mode + seg;
}

/* ---- kernel ------------------------------------------------------------ */

static inline void combination(const rc_model *A, int64_t c, const double *y, int64_t n,
                               double *val, double *rate)
{
    double v = A->cmb_off[c], r = 0.0;
    for (int64_t j = A->cmb_ptr[c]; j < A->cmb_ptr[c + 1]; j++) {
        int64_t d = A->cmb_dof[j];
        v += A->cmb_coef[j] * y[d];
        r += A->cmb_coef[j] * y[n + d];
    }
    *val = v;
    *rate = r;
}

/* The TE gradients of an element are kept from its deflection pass for its
 * force pass; terms beyond the first TE_KEEP are recomputed (te_gradient). */
#define TE_KEEP 16

/* d(te_amp sin(order (psi + shift) + ph)) / d psi of TE term r. */
static double te_gradient(const rc_model *A, int64_t r, const double *y, int64_t n, double shift)
{
    double psi, psid;
    combination(A, A->te_cmb[r], y, n, &psi, &psid);
    return A->te_amp[r] * A->te_order[r] * cos(A->te_order[r] * (psi + shift) + A->te_ph[r]);
}

/* te_deflection is inlined into its two callers: a call per element and
 * right-hand side cost the compact's DOPRI5 about 5 % (benchmarks/bench_limit.py) */
#if defined(__GNUC__)
#define RC_ALWAYS_INLINE static inline __attribute__((always_inline))
#else
#define RC_ALWAYS_INLINE static inline
#endif

/* The TE terms of element e at shifted phase psi + shift (rate psid +
 * shift_rate): adds te_amp sin(order (psi + shift) + ph) to *d, its rate to
 * *dd and w x each term's gradient to *wsum; keeps the first TE_KEEP
 * gradients in grad for the force pass. Zero-amplitude terms are skipped. */
RC_ALWAYS_INLINE void te_deflection(const rc_model *A, int64_t e, const double *y, int64_t n, double shift,
                                     double shift_rate, double w, double *d, double *dd, double *wsum, double *grad)
{
    int64_t te0 = A->el_te_ptr[e];
    for (int64_t r = te0; r < A->el_te_ptr[e + 1]; r++) {
        if (A->te_amp[r] == 0.0)
            continue;
        double psi, psid;
        combination(A, A->te_cmb[r], y, n, &psi, &psid);
        double arg = A->te_order[r] * (psi + shift) + A->te_ph[r];
        double gr = A->te_amp[r] * A->te_order[r] * cos(arg);
        if (r - te0 < TE_KEEP)
            grad[r - te0] = gr;
        *d += A->te_amp[r] * sin(arg);
        *dd += gr * (psid + shift_rate);
        *wsum += gr * w;
    }
}

static void radial_bearing(const rc_model *A, int64_t e, const double *y, int64_t n, double *Q,
                           double *el_out, double *pd, double *pp, int full)
{
    double dx = A->el_e0[e], dxd = 0.0, dy, dyd;
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++) {
        dx += A->el_coef[j] * y[A->el_dof[j]];
        dxd += A->el_coef[j] * y[n + A->el_dof[j]];
    }
    int64_t c = A->el_ycmb[e];
    combination(A, c, y, n, &dy, &dyd);
    int64_t crank = -1;
    double gxc = 0.0, gyc = 0.0;
    int64_t kind = A->el_kind[e];
    if (kind == RC_KIND_ECCENTRIC) {
        crank = A->el_ref[3 * e];
        double ecc = A->el_par[3 * e];
        double ang = y[crank] + A->el_par[3 * e + 1];
        double ca = cos(ang), sa = sin(ang);
        gxc = ecc * sa;
        gyc = -ecc * ca;
        dx -= ecc * ca;
        dy -= ecc * sa;
        dxd += gxc * y[n + crank];
        dyd += gyc * y[n + crank];
    }
    int64_t frame = kind == RC_KIND_RADIAL ? A->el_ref[3 * e] : -1;
    if (frame >= 0) {
        double th, om;
        combination(A, frame, y, n, &th, &om);
        dxd -= om * dy;
        dyd += om * dx;
    }
    double r = sqrt(dx * dx + dy * dy);
    double gap = A->el_gap[e], k = A->el_k[3 * e], damp = A->el_damp[e];
    double rd = r > 0.0 ? (dx * dxd + dy * dyd) / r : 0.0;
    double fx, fy, f, s, p_diss;
    int side, region;
    if (gap > 0.0) {
        s = dead_zone(r, gap, &side);
        double fc = k * s;
        double fd = side == 0 ? 0.0 : damp * rd;
        f = contact_force(fc, fd, side, 1);
        fx = side != 0 ? f * dx / r : 0.0;
        fy = side != 0 ? f * dy / r : 0.0;
        p_diss = (f - fc) * rd;
        region = full ? law_region(s, side, fc, fd, 1, INFINITY, INFINITY) : 0;
    } else {
        side = 1;
        s = r;
        fx = k * dx + damp * dxd;
        fy = k * dy + damp * dyd;
        f = sqrt(fx * fx + fy * fy);
        p_diss = damp * (dxd * dxd + dyd * dyd);
        region = 0;
    }
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++)
        Q[A->el_dof[j]] -= fx * A->el_coef[j];
    for (int64_t j = A->cmb_ptr[c]; j < A->cmb_ptr[c + 1]; j++)
        Q[A->cmb_dof[j]] -= fy * A->cmb_coef[j];
    if (crank >= 0)
        Q[crank] -= fx * gxc + fy * gyc;
    if (frame >= 0) {
        double tq = dx * fy - dy * fx;
        for (int64_t j = A->cmb_ptr[frame]; j < A->cmb_ptr[frame + 1]; j++)
            Q[A->cmb_dof[j]] -= tq * A->cmb_coef[j];
    }
    ELO(e, RC_EL_FX) = fx;
    ELO(e, RC_EL_FY) = fy;
    ELO(e, RC_EL_DEFLECTION) = r;
    ELO(e, RC_EL_FORCE) = f;
    ELO(e, RC_EL_SIDE) = side;
    ELO(e, RC_EL_KSCALE) = 1.0;
    ELO(e, RC_EL_RATE) = rd;
    if (full) {
        ELO(e, RC_EL_STIFFNESS) = side == 0 ? 0.0 : k;
        ELO(e, RC_EL_REGION) = region;
    }
    *pd = p_diss;
    *pp = 0.0;
}

/* Unbalance e's forces at its angle's cosine ca and sine sa (the caller's:
 * rc_rhs's second pass reuses them for the centrifugal terms it replaces). */
static void unbalance(const rc_model *A, int64_t e, const double *y, int64_t n, double *Q,
                      double *el_out, const double *acc, int with_acc, double ca, double sa)
{
    int64_t th = A->el_ref[3 * e], cx = A->el_ref[3 * e + 1], cy = A->el_ref[3 * e + 2];
    double mr = A->el_par[3 * e];
    double w = y[n + th];
    double fx = mr * w * w * ca;
    double fy = mr * w * w * sa;
    if (with_acc) {
        double al = acc[th];
        fx += mr * al * sa;
        fy -= mr * al * ca;
    }
    if (cx >= 0) {
        Q[cx] += fx;
        Q[cy] += fy;
        if (with_acc)
            Q[th] += mr * (acc[cx] * sa - acc[cy] * ca);
    }
    ELO(e, RC_EL_FX) = fx;
    ELO(e, RC_EL_FY) = fy;
    ELO(e, RC_EL_DEFLECTION) = 0.0;
    ELO(e, RC_EL_FORCE) = sqrt(fx * fx + fy * fy);
    ELO(e, RC_EL_SIDE) = 1;
    ELO(e, RC_EL_KSCALE) = 1.0;
    ELO(e, RC_EL_RATE) = 0.0;
    ELO(e, RC_EL_STIFFNESS) = 0.0;
    ELO(e, RC_EL_REGION) = 0;
}

typedef struct { double rx, ry, a, beta, ad, bd, ca, sa, rel; } orbit_geo;

static orbit_geo orbit_geometry(const rc_model *A, int64_t e, const double *y, int64_t n)
{
    orbit_geo g;
    double rxd, ryd, ref, refd;
    combination(A, A->el_ref[3 * e], y, n, &g.rx, &rxd);
    combination(A, A->el_ref[3 * e + 1], y, n, &g.ry, &ryd);
    combination(A, A->el_ref[3 * e + 2], y, n, &ref, &refd);
    double a2 = g.rx * g.rx + g.ry * g.ry;
    g.a = sqrt(a2);
    double rel = atan2(g.ry, g.rx) - ref;
    rel -= 2.0 * RC_PI * floor(rel / (2.0 * RC_PI) + 0.5);
    g.beta = ref + rel;
    g.ad = (g.rx * rxd + g.ry * ryd) / g.a;
    g.bd = (g.rx * ryd - g.ry * rxd) / a2;
    g.ca = A->el_par[3 * e] / g.a;
    g.sa = g.ca < 1.0 ? sqrt(1.0 - g.ca * g.ca) : NAN;
    g.rel = rel;
    return g;
}

/* The stiffness ripple of element e at phase psi (rate psid): kscale = 1 +
 * sum amp cos(order psi + ph), kdot its rate. A term whose order is k times
 * the element's first order (k = 1 .. RP_HARM) takes cos and sin of k x from
 * those of x = first order x psi by the angle-sum recurrence, and the phase
 * by the model's rp_cph, rp_sph: one sine and cosine per element instead of
 * per harmonic; rounding grows as k x 1e-16. */
#define RP_HARM 32
static void ripple(const rc_model *A, int64_t e, double psi, double psid, double *kscale, double *kdot)
{
    int64_t r0 = A->el_rp_ptr[e], r1 = A->el_rp_ptr[e + 1];
    double base = A->rp_order[r0], ck[RP_HARM + 1], sk[RP_HARM + 1];
    int top = 0;
    for (int64_t r = r0; r < r1; r++) {
        double amp = A->rp_amp[r], order = A->rp_order[r];
        if (amp == 0.0)
            continue;
        double q = base != 0.0 ? order / base : 0.0, c, sn;
        if (q >= 1.0 && q <= RP_HARM && q == floor(q)) {
            int k = (int)q;
            if (top == 0) {
                ck[1] = cos(base * psi);
                sk[1] = sin(base * psi);
                top = 1;
            }
            for (; top < k; top++) {
                ck[top + 1] = ck[top] * ck[1] - sk[top] * sk[1];
                sk[top + 1] = sk[top] * ck[1] + ck[top] * sk[1];
            }
            c = ck[k] * A->rp_cph[r] - sk[k] * A->rp_sph[r];
            sn = sk[k] * A->rp_cph[r] + ck[k] * A->rp_sph[r];
        } else {
            double arg = order * psi + A->rp_ph[r];
            c = cos(arg);
            sn = sin(arg);
        }
        *kscale += amp * c;
        *kdot -= amp * order * sn * psid;
    }
}

static void orbit_mesh(const rc_model *A, int64_t e, const double *y, int64_t n, double *Q,
                       double *el_out, double *pd, double *pp, int full)
{
    double c_rb = A->el_par[3 * e], zb = A->el_par[3 * e + 2];
    orbit_geo g = orbit_geometry(A, e, y, n);
    double w;
    if (g.ca < 1.0) {
        double alpha = acos(g.ca);
        w = c_rb * (tan(alpha) - alpha - A->el_par[3 * e + 1]);
    } else {
        w = NAN;
    }
    double wd = g.sa * g.ad;
    double kscale = 1.0, kdot = 0.0;
    if (A->el_rp_ptr[e + 1] > A->el_rp_ptr[e]) {
        double psi, psid;
        combination(A, A->el_phase[e], y, n, &psi, &psid);
        psi += zb * g.rel;
        ripple(A, e, psi, psid, &kscale, &kdot);
    }
    double d = A->el_e0[e] + c_rb * g.beta;
    double dd = c_rb * g.bd;
    double te_b = 0.0;
    double grad[TE_KEEP];
    int64_t te0 = A->el_te_ptr[e];
    te_deflection(A, e, y, n, zb * g.rel, zb * g.bd, zb, &d, &dd, &te_b, grad);
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++) {
        d += A->el_coef[j] * y[A->el_dof[j]];
        dd += A->el_coef[j] * y[n + A->el_dof[j]];
    }
    double gap = A->el_gap[e];
    double k1 = A->el_k[3 * e] * kscale, k2 = A->el_k[3 * e + 1] * kscale, k3 = A->el_k[3 * e + 2] * kscale;
    double s1 = A->el_s[2 * e], s2 = A->el_s[2 * e + 1];
    double damp = A->el_damp[e];
    double dp = d + w, dm = d - w, wdt = A->el_onset[e], slp = 1.0, slm = 1.0;
    double sp, sm;
    int side_p, side_m;
    if (wdt > 0.0) {
        sp = onset(dp - gap, wdt, &slp);
        sm = -onset(-dm - gap, wdt, &slm);
        side_p = sp > 0.0 ? 1 : 0;
        side_m = sm < 0.0 ? -1 : 0;
    } else {
        sp = dp > gap ? dp - gap : 0.0;
        sm = dm < -gap ? dm + gap : 0.0;
        side_p = dp > gap ? 1 : 0;
        side_m = dm < -gap ? -1 : 0;
    }
    double fcp = curve_force(sp, k1, k2, k3, s1, s2);
    double fcm = curve_force(sm, k1, k2, k3, s1, s2);
    double fdp = side_p != 0 ? damp * (dd + wd) * slp : 0.0;
    double fdm = side_m != 0 ? damp * (dd - wd) * slm : 0.0;
    double fp = contact_force(fcp, fdp, side_p, 1);
    double fm = contact_force(fcm, fdm, side_m, 1);
    double f = fp + fm;
    double cb = (c_rb + te_b) / (g.a * g.a);
    double frx = f * cb * (-g.ry) + (fp - fm) * g.sa * g.rx / g.a;
    double fry = f * cb * g.rx + (fp - fm) * g.sa * g.ry / g.a;
    int64_t cx = A->el_ref[3 * e], cy = A->el_ref[3 * e + 1], cr = A->el_ref[3 * e + 2];
    for (int64_t j = A->cmb_ptr[cx]; j < A->cmb_ptr[cx + 1]; j++)
        Q[A->cmb_dof[j]] -= frx * A->cmb_coef[j];
    for (int64_t j = A->cmb_ptr[cy]; j < A->cmb_ptr[cy + 1]; j++)
        Q[A->cmb_dof[j]] -= fry * A->cmb_coef[j];
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++)
        Q[A->el_dof[j]] -= f * A->el_coef[j];
    for (int64_t r = te0; r < A->el_te_ptr[e + 1]; r++) {
        if (A->te_amp[r] == 0.0)
            continue;
        int64_t c = A->te_cmb[r];
        double gr = r - te0 < TE_KEEP ? grad[r - te0] : te_gradient(A, r, y, n, zb * g.rel);
        for (int64_t j = A->cmb_ptr[c]; j < A->cmb_ptr[c + 1]; j++)
            Q[A->cmb_dof[j]] -= f * gr * A->cmb_coef[j];
        for (int64_t j = A->cmb_ptr[cr]; j < A->cmb_ptr[cr + 1]; j++)
            Q[A->cmb_dof[j]] += f * gr * zb * A->cmb_coef[j];
    }
    *pd = (fp - fcp) * (dd + wd) + (fm - fcm) * (dd - wd);
    *pp = 0.0;
    if (kdot != 0.0)
        *pp = kdot / kscale * (wdt > 0.0 ? onset_energy(dp - gap, wdt, k1, k2, k3, s1, s2) +
                                           onset_energy(-dm - gap, wdt, k1, k2, k3, s1, s2)
                                         : curve_energy(sp, k1, k2, k3, s1, s2) + curve_energy(sm, k1, k2, k3, s1, s2));
    ELO(e, RC_EL_DEFLECTION) = d;
    ELO(e, RC_EL_FORCE) = f;
    ELO(e, RC_EL_SIDE) = side_p != 0 ? side_p : side_m;
    ELO(e, RC_EL_KSCALE) = kscale;
    ELO(e, RC_EL_RATE) = dd;
    ELO(e, RC_EL_DEPTH) = w;
    if (full) {
        ELO(e, RC_EL_STIFFNESS) = side_p != 0 ? curve_slope(sp, k1, k2, k3, s1, s2) * slp : 0.0;
        ELO(e, RC_EL_STIFFNESS_NEG) = side_m != 0 ? curve_slope(sm, k1, k2, k3, s1, s2) * slm : 0.0;
        ELO(e, RC_EL_REGION) = wdt > 0.0 ? 3 * law_region(sp, 0, 0.0, 0.0, 0, s1, s2) + law_region(sm, 0, 0.0, 0.0, 0, s1, s2)
                                         : 32 * law_region(sp, side_p, fcp, fdp, 1, s1, s2) +
                                           law_region(sm, side_m, fcm, fdm, 1, s1, s2);
    }
    ELO(e, RC_EL_FX) = frx;
    ELO(e, RC_EL_FY) = fry;
}

static void linear_element(const rc_model *A, int64_t e, const double *y, int64_t n, double *Q,
                           double *el_out, double *pd, double *pp, int full)
{
    double kscale = 1.0, kdot = 0.0;
    if (A->el_rp_ptr[e + 1] > A->el_rp_ptr[e]) {
        double psi, psid;
        combination(A, A->el_phase[e], y, n, &psi, &psid);
        ripple(A, e, psi, psid, &kscale, &kdot);
    }
    double d = A->el_e0[e], dd = 0.0, unused = 0.0;
    double grad[TE_KEEP];
    int64_t te0 = A->el_te_ptr[e];
    te_deflection(A, e, y, n, 0.0, 0.0, 0.0, &d, &dd, &unused, grad);
    double wdrive = 0.0;
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++) {
        int64_t k = A->el_dof[j];
        d += A->el_coef[j] * y[k];
        dd += A->el_coef[j] * y[n + k];
        if (A->el_drive[j])
            wdrive += A->el_coef[j] * y[n + k];
    }
    double gap = A->el_gap[e];
    int has_gap = gap > 0.0, side;
    double s = dead_zone(d, gap, &side);
    if (!has_gap)
        side = d >= 0.0 ? 1 : -1;
    double k1 = A->el_k[3 * e] * kscale, k2 = A->el_k[3 * e + 1] * kscale, k3 = A->el_k[3 * e + 2] * kscale;
    double s1 = A->el_s[2 * e], s2 = A->el_s[2 * e + 1];
    double fc, fd, f, wdt = linear_onset(A, e), k_loc = 0.0;
    if (wdt > 0.0) {
        /* each flank on its own onset (with a wide onset both may touch) */
        double slp, slm, sp = onset(d - gap, wdt, &slp), sm = onset(-d - gap, wdt, &slm);
        double fcp = curve_force(sp, k1, k2, k3, s1, s2), fcm = curve_force(sm, k1, k2, k3, s1, s2);
        double fp = contact_force(fcp, A->el_damp[e] * dd * slp, sp > 0.0, 1);
        double fm = contact_force(fcm, -A->el_damp[e] * dd * slm, sm > 0.0, 1);
        s = sp - sm;
        fc = fcp - fcm;
        fd = 0.0;
        f = fp - fm;
        side = sp > 0.0 ? 1 : (sm > 0.0 ? -1 : 0);
        k_loc = curve_slope(sp, k1, k2, k3, s1, s2) * slp + curve_slope(sm, k1, k2, k3, s1, s2) * slm;
    } else {
        fc = curve_force(s, k1, k2, k3, s1, s2);
        fd = (has_gap && side == 0) ? 0.0 : A->el_damp[e] * dd;
        f = contact_force(fc, fd, side, has_gap);
    }
    /* Dahl's hysteresis force z acts with the spring and damper; of its power
     * z dd, which (f - fc) dd below counts whole, z^2 |dd| / fc is dissipated
     * and the rest stored (rc_energy) */
    double p_hys = 0.0;
    if (A->el_hy[e] >= 0) {
        double z = y[3 * n + 3 + A->el_hy[e]];
        f += z;
        p_hys = fabs(dd) * z * z / rc_hysteresis_fc(A, A->el_hy[e]) - z * dd;
    }
    double g = loss_factor(f, wdrive, A->el_eta[e], A->el_feps[e], A->el_veps[e]);
    for (int64_t j = A->el_ptr[e]; j < A->el_ptr[e + 1]; j++) {
        int64_t k = A->el_dof[j];
        if (A->el_drive[j])
            Q[k] -= f * g * A->el_coef[j];
        else
            Q[k] -= f * A->el_coef[j];
    }
    for (int64_t r = te0; r < A->el_te_ptr[e + 1]; r++) {
        if (A->te_amp[r] == 0.0)
            continue;
        int64_t c = A->te_cmb[r];
        double gr = r - te0 < TE_KEEP ? grad[r - te0] : te_gradient(A, r, y, n, 0.0);
        for (int64_t j = A->cmb_ptr[c]; j < A->cmb_ptr[c + 1]; j++)
            Q[A->cmb_dof[j]] -= f * gr * A->cmb_coef[j];
    }
    *pd = (f - fc) * dd + (g - 1.0) * f * wdrive + p_hys;
    if (kdot == 0.0)
        *pp = 0.0;
    else if (wdt > 0.0)
        *pp = kdot / kscale * (onset_energy(d - gap, wdt, k1, k2, k3, s1, s2) +
                               onset_energy(-d - gap, wdt, k1, k2, k3, s1, s2));
    else
        *pp = kdot / kscale * curve_energy(s, k1, k2, k3, s1, s2);
    ELO(e, RC_EL_DEFLECTION) = d;
    ELO(e, RC_EL_FORCE) = f;
    ELO(e, RC_EL_SIDE) = side;
    ELO(e, RC_EL_KSCALE) = kscale;
    ELO(e, RC_EL_RATE) = dd;
    if (full) {
        if (wdt > 0.0) {
            ELO(e, RC_EL_STIFFNESS) = k_loc;
            ELO(e, RC_EL_REGION) = law_region(s, side, 0.0, 0.0, 0, s1, s2);
        } else {
            ELO(e, RC_EL_STIFFNESS) = (has_gap && side == 0) ? 0.0 : curve_slope(s, k1, k2, k3, s1, s2);
            ELO(e, RC_EL_REGION) = law_region(s, side, fc, fd, has_gap, s1, s2);
        }
    }
    ELO(e, RC_EL_FX) = f;
    ELO(e, RC_EL_FY) = 0.0;
}

/* Element e's forces into Q, its outputs into el_out, its dissipated and
 * parametric powers into *pd, *pp; with full = 0 (rc_rhs_stage) its local
 * stiffnesses and branch are not computed and el_out keeps the old ones. */
static void force_element(const rc_model *A, int64_t e, const double *y, int64_t n, double *Q,
                          double *el_out, double *pd, double *pp, int full)
{
    int64_t kind = A->el_kind[e];
    if (kind == RC_KIND_RADIAL || kind == RC_KIND_ECCENTRIC)
        radial_bearing(A, e, y, n, Q, el_out, pd, pp, full);
    else if (kind == RC_KIND_UNBALANCE) {
        double ang = y[A->el_ref[3 * e]] + A->el_par[3 * e + 1];
        unbalance(A, e, y, n, Q, el_out, y, 0, cos(ang), sin(ang));
        *pd = 0.0;
        *pp = 0.0;
    } else if (kind == RC_KIND_ORBIT_MESH)
        orbit_mesh(A, e, y, n, Q, el_out, pd, pp, full);
    else
        linear_element(A, e, y, n, Q, el_out, pd, pp, full);
}

static void internal_forces(const rc_model *A, const double *y, double *Q, double *el_out, double *p,
                            int full)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < n; i++)
        Q[i] = A->bias[i];
    double p_diss = 0.0, p_par = 0.0;
    for (int64_t e = 0; e < A->n_el; e++) {
        double pd, pp;
        force_element(A, e, y, n, Q, el_out, &pd, &pp, full);
        p_diss += pd;
        p_par += pp;
    }
    for (int64_t r = 0; r < A->n_fr; r++) {
        double w = 0.0;
        for (int64_t j = A->fr_ptr[r]; j < A->fr_ptr[r + 1]; j++)
            w += A->fr_coef[j] * y[n + A->fr_dof[j]];
        double tau = friction_force(w, A->fr_cv[r], A->fr_tc[r], A->fr_ueps[r], A->fr_ts[r], A->fr_us[r]);
        for (int64_t j = A->fr_ptr[r]; j < A->fr_ptr[r + 1]; j++)
            Q[A->fr_dof[j]] -= tau * A->fr_coef[j];
        p_diss += tau * w;
    }
    /* rotating frames: Coriolis and centrifugal forces from the frame's actual
     * speed, and the reaction -2 m W r.v_rel on the frame's rotation */
    double p_frame = 0.0;
    for (int64_t r = 0; r < A->n_fm; r++) {
        int64_t c = A->fm_cmb[r];
        double th, om;
        combination(A, c, y, n, &th, &om);
        int64_t ix = A->fm_x[r], iy = A->fm_y[r];
        double px = y[ix] + A->fm_ox[r], py = y[iy] + A->fm_oy[r];
        double vx = y[n + ix], vy = y[n + iy];
        double m = A->fm_mass[r];
        double fx = m * (2.0 * om * vy + om * om * px);
        double fy = m * (-2.0 * om * vx + om * om * py);
        Q[ix] += fx;
        Q[iy] += fy;
        double tau = -2.0 * m * om * (px * vx + py * vy);
        for (int64_t j = A->cmb_ptr[c]; j < A->cmb_ptr[c + 1]; j++)
            Q[A->cmb_dof[j]] += tau * A->cmb_coef[j];
        p_frame += fx * vx + fy * vy + tau * om;
    }
    p[0] = p_diss;
    p[1] = p_par;
    p[2] = p_frame;
}

/* The product with minv visits its structural nonzeros (minv_ptr, minv_col:
 * free columns only, ascending), the terms a dense product over the free
 * columns would add in the same order less the zero ones: the same sum. */
static void coupled_accelerations(const rc_model *A, const double *y, const double *u,
                                  const double *Q, double *dy)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < n; i++) {
        dy[i] = y[n + i];
        if (A->prescribed[i]) {
            dy[n + i] = 0.0;
            continue;
        }
        const double *row = A->minv + i * n;
        double acc = 0.0;
        for (int64_t k = A->minv_ptr[i]; k < A->minv_ptr[i + 1]; k++) {
            int64_t j = A->minv_col[k];
            acc += row[j] * (Q[j] + u[j]);
        }
        dy[n + i] = acc;
    }
    for (int64_t i = 0; i < n; i++) {
        double v = y[n + i];
        if (A->prescribed[i]) {
            double ma = 0.0;
            for (int64_t j = 0; j < n; j++)
                ma += A->mfull[i * n + j] * dy[n + j];
            dy[2 * n + i] = (ma - Q[i]) * v;
        } else {
            dy[2 * n + i] = u[i] * v;
        }
    }
}

static void accelerations(const rc_model *A, const double *y, const double *u, const double *Q, double *dy)
{
    int64_t n = A->n;
    if (A->coupled) {
        coupled_accelerations(A, y, u, Q, dy);
        return;
    }
    for (int64_t i = 0; i < n; i++) {
        double v = y[n + i];
        dy[i] = v;
        if (A->prescribed[i]) {
            dy[n + i] = 0.0;
            dy[2 * n + i] = -Q[i] * v;
        } else {
            dy[n + i] = (Q[i] + u[i]) / A->mass[i];
            dy[2 * n + i] = u[i] * v;
        }
    }
}

void rc_internal_forces(const rc_model *A, const double *y, double *Q, double *el_out, double *p)
{
    internal_forces(A, y, Q, el_out, p, 1);
}

static void rhs(const rc_model *A, const double *y, const double *u, double *dy, double *Q, double *el_out,
                int full)
{
    int64_t n = A->n;
    double p[3];
    internal_forces(A, y, Q, el_out, p, full);
    dy[3 * n] = p[0];
    dy[3 * n + 1] = p[1];
    dy[3 * n + 2] = p[2];
    for (int64_t h = 0; h < A->n_hy; h++)
        dy[3 * n + 3 + h] = rc_hysteresis_rate(y[3 * n + 3 + h], ELO(A->hy_el[h], RC_EL_RATE),
                                               rc_hysteresis_fc(A, h), hysteresis_sigma(A, h));
    accelerations(A, y, u, Q, dy);
    /* unbalances: their acceleration terms from the first pass's accelerations
     * (dy[n:2n] is not written until the second pass) */
    int again = 0;
    for (int64_t e = 0; e < A->n_el; e++) {
        if (A->el_kind[e] != RC_KIND_UNBALANCE)
            continue;
        int64_t th = A->el_ref[3 * e], cx = A->el_ref[3 * e + 1], cy = A->el_ref[3 * e + 2];
        double mr = A->el_par[3 * e], ang = y[th] + A->el_par[3 * e + 1];
        double ca = cos(ang), sa = sin(ang);
        if (cx >= 0) {
            double w = y[n + th];
            Q[cx] -= mr * w * w * ca;
            Q[cy] -= mr * w * w * sa;
        }
        unbalance(A, e, y, n, Q, el_out, dy + n, 1, ca, sa);
        again = again || cx >= 0;
    }
    if (again)
        accelerations(A, y, u, Q, dy);
}

void rc_rhs(const rc_model *A, const double *y, const double *u, double *dy, double *Q, double *el_out)
{
    rhs(A, y, u, dy, Q, el_out, 1);
}

void rc_rhs_stage(const rc_model *A, const double *y, const double *u, double *dy, double *Q, double *el_out)
{
    rhs(A, y, u, dy, Q, el_out, 0);
}

double rc_energy(const rc_model *A, const double *y, double *Q, double *el_out)
{
    int64_t n = A->n, n_el = A->n_el;
    double p[3];
    rc_internal_forces(A, y, Q, el_out, p);
    double t_kin = 0.0;
    if (A->coupled) {
        for (int64_t i = 0; i < n; i++)
            for (int64_t j = 0; j < n; j++)
                t_kin += 0.5 * y[n + i] * A->mfull[i * n + j] * y[n + j];
    } else {
        for (int64_t i = 0; i < n; i++)
            t_kin += 0.5 * A->mass[i] * (y[n + i] * y[n + i]);
    }
    for (int64_t e = 0; e < n_el; e++) {
        if (A->el_kind[e] == RC_KIND_UNBALANCE && A->el_ref[3 * e + 1] >= 0) {
            int64_t th = A->el_ref[3 * e], cx = A->el_ref[3 * e + 1], cy = A->el_ref[3 * e + 2];
            double ang = y[th] + A->el_par[3 * e + 1];
            t_kin += A->el_par[3 * e] * y[n + th] * (y[n + cy] * cos(ang) - y[n + cx] * sin(ang));
        }
    }
    double v_pot = 0.0;
    for (int64_t i = 0; i < n; i++)
        v_pot -= A->bias[i] * y[i];
    for (int64_t h = 0; h < A->n_hy; h++) {       /* Dahl's stored energy z^2 / (2 sigma) */
        double z = y[3 * n + 3 + h];
        v_pot += 0.5 * z * z / hysteresis_sigma(A, h);
    }
    for (int64_t e = 0; e < n_el; e++) {
        double ks = ELO(e, RC_EL_KSCALE);
        double k1 = A->el_k[3 * e] * ks, k2 = A->el_k[3 * e + 1] * ks, k3 = A->el_k[3 * e + 2] * ks;
        double s1 = A->el_s[2 * e], s2 = A->el_s[2 * e + 1];
        if (A->el_kind[e] == RC_KIND_ORBIT_MESH) {
            double d = ELO(e, RC_EL_DEFLECTION), w = ELO(e, RC_EL_DEPTH), gap = A->el_gap[e];
            double wdt = A->el_onset[e];
            if (wdt > 0.0) {
                v_pot += onset_energy(d + w - gap, wdt, k1, k2, k3, s1, s2);
                v_pot += onset_energy(-(d - w) - gap, wdt, k1, k2, k3, s1, s2);
                continue;
            }
            double sp = d + w > gap ? d + w - gap : 0.0;
            double sm = d - w < -gap ? d - w + gap : 0.0;
            v_pot += curve_energy(sp, k1, k2, k3, s1, s2);
            v_pot += curve_energy(sm, k1, k2, k3, s1, s2);
            continue;
        }
        double d = ELO(e, RC_EL_DEFLECTION), gap = A->el_gap[e], wdt = linear_onset(A, e);
        if (wdt > 0.0) {
            v_pot += onset_energy(d - gap, wdt, k1, k2, k3, s1, s2) + onset_energy(-d - gap, wdt, k1, k2, k3, s1, s2);
            continue;
        }
        int side;
        double s = dead_zone(d, gap, &side);
        v_pot += curve_energy(s, k1, k2, k3, s1, s2);
    }
    return t_kin + v_pot;
}

/* k g g^T of one flank of an orbit mesh (TE gradients left out). Parts of
 * the gradient: 0 the element's own terms (weight 1), 1 the x combination
 * (gx), 2 the y combination (gy). */
static void orbit_stiffness(const rc_model *A, int64_t e, const double *y, int64_t n, double k,
                            double sign, double *K)
{
    if (k == 0.0)
        return;
    orbit_geo g = orbit_geometry(A, e, y, n);
    double cb = A->el_par[3 * e] / (g.a * g.a);
    double gx = -cb * g.ry + sign * g.sa * g.rx / g.a;
    double gy = cb * g.rx + sign * g.sa * g.ry / g.a;
    int64_t lo[3], hi[3];
    double wt[3] = {1.0, gx, gy};
    const int64_t *dof[3];
    const double *coef[3];
    lo[0] = A->el_ptr[e]; hi[0] = A->el_ptr[e + 1]; dof[0] = A->el_dof; coef[0] = A->el_coef;
    for (int p = 1; p < 3; p++) {
        int64_t c = A->el_ref[3 * e + p - 1];
        lo[p] = A->cmb_ptr[c]; hi[p] = A->cmb_ptr[c + 1]; dof[p] = A->cmb_dof; coef[p] = A->cmb_coef;
    }
    for (int p = 0; p < 3; p++)
        for (int64_t ja = lo[p]; ja < hi[p]; ja++)
            for (int q = 0; q < 3; q++)
                for (int64_t jb = lo[q]; jb < hi[q]; jb++)
                    K[dof[p][ja] * n + dof[q][jb]] += k * wt[p] * coef[p][ja] * wt[q] * coef[q][jb];
}

void rc_orbit_gradient(const rc_model *A, int64_t e, const double *y, double flank, double *g)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < n; i++)
        g[i] = 0.0;
    orbit_geo geo = orbit_geometry(A, e, y, n);
    double cb = A->el_par[3 * e] / (geo.a * geo.a);
    double sa = sqrt(fmax(0.0, 1.0 - geo.ca * geo.ca));
    double wt[3] = {1.0, -cb * geo.ry + flank * sa * geo.rx / geo.a, cb * geo.rx + flank * sa * geo.ry / geo.a};
    for (int64_t a = A->el_ptr[e]; a < A->el_ptr[e + 1]; a++)
        g[A->el_dof[a]] += A->el_coef[a];
    for (int p = 1; p < 3; p++) {
        int64_t c = A->el_ref[3 * e + p - 1];
        for (int64_t a = A->cmb_ptr[c]; a < A->cmb_ptr[c + 1]; a++)
            g[A->cmb_dof[a]] += wt[p] * A->cmb_coef[a];
    }
}

void rc_elastic_stiffness(const rc_model *A, const double *y, const double *el_out, double *K)
{
    int64_t n = A->n;
    for (int64_t i = 0; i < n * n; i++)
        K[i] = 0.0;
    for (int64_t e = 0; e < A->n_el; e++) {
        double k = ELO(e, RC_EL_STIFFNESS);
        int64_t kind = A->el_kind[e];
        if (kind == RC_KIND_ORBIT_MESH) {
            orbit_stiffness(A, e, y, n, k, 1.0, K);
            orbit_stiffness(A, e, y, n, ELO(e, RC_EL_STIFFNESS_NEG), -1.0, K);
            continue;
        }
        if (k == 0.0 || kind == RC_KIND_UNBALANCE)
            continue;
        for (int64_t a = A->el_ptr[e]; a < A->el_ptr[e + 1]; a++)
            for (int64_t b = A->el_ptr[e]; b < A->el_ptr[e + 1]; b++)
                K[A->el_dof[a] * n + A->el_dof[b]] += k * A->el_coef[a] * A->el_coef[b];
        int64_t c = A->el_ycmb[e];
        if (kind == RC_KIND_RADIAL || kind == RC_KIND_ECCENTRIC)
            for (int64_t a = A->cmb_ptr[c]; a < A->cmb_ptr[c + 1]; a++)
                for (int64_t b = A->cmb_ptr[c]; b < A->cmb_ptr[c + 1]; b++)
                    K[A->cmb_dof[a] * n + A->cmb_dof[b]] += k * A->cmb_coef[a] * A->cmb_coef[b];
        if (kind == RC_KIND_ECCENTRIC) {
            int64_t cr = A->el_ref[3 * e];
            double ang = y[cr] + A->el_par[3 * e + 1];
            double gx = A->el_par[3 * e] * sin(ang);
            double gy = -A->el_par[3 * e] * cos(ang);
            for (int64_t a = A->el_ptr[e]; a < A->el_ptr[e + 1]; a++) {
                K[A->el_dof[a] * n + cr] += k * A->el_coef[a] * gx;
                K[cr * n + A->el_dof[a]] += k * A->el_coef[a] * gx;
            }
            for (int64_t a = A->cmb_ptr[c]; a < A->cmb_ptr[c + 1]; a++) {
                K[A->cmb_dof[a] * n + cr] += k * A->cmb_coef[a] * gy;
                K[cr * n + A->cmb_dof[a]] += k * A->cmb_coef[a] * gy;
            }
            K[cr * n + cr] += k * (gx * gx + gy * gy);
        }
    }
}

/* Branch index of the listed elements at y into out[e] (Q, el_out scratch). */
void rc_regions(const rc_model *A, const double *y, const int64_t *elements, int64_t n_elements,
                int64_t *out, double *Q, double *el_out)
{
    for (int64_t k = 0; k < n_elements; k++) {
        int64_t e = elements[k];
        double pd, pp;
        force_element(A, e, y, A->n, Q, el_out, &pd, &pp, 1);
        out[e] = (int64_t)ELO(e, RC_EL_REGION);
    }
}
