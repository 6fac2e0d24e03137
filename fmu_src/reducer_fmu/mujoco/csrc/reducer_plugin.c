/* MuJoCo actuator plugin "reducer_fmu.reducer": one reducer of the
 * co-simulation layer (engine/csrc/reducer_cosim.h) on one joint.
 *
 * Coupling (the layer's load_mode 2, as the co-simulation master's interface
 * coupling): over each MuJoCo step of length h the reducer runs from the
 * joint's angle and speed at the step start, with the control as the motor
 * torque, and moves a copy of the link (inertia J_link) under its own torque
 * plus tau_link, the rest of the link's torque, measured over the previous
 * step as J_link (w_now - w_prev) / h - tau_prev (before the first step: the
 * joint's passive force minus its bias force, qfrc_passive - qfrc_bias). The
 * actuator force is the step's mean reducer torque, held over the step (at
 * every RK4 stage). The reducer sub-steps inside h with its own error control.
 *
 * State: everything lives in mjData's plugin_state (layout RFP_*: a header
 * with the outputs and a token naming the contents, then the layer's state
 * bytes), so mj_getState/setState, mj_resetData, mj_copyData and rollouts
 * carry it; plugin_state is opaque: set only states mj_getState returned.
 * plugin_data holds only a scratch instance and a cache of the step computed
 * from the current state, keyed by its token, the time and the inputs:
 * compute has no side effects on mjData besides actuator_force, and advance
 * commits the cached step into plugin_state.
 *
 * Servo (config drive_mode = 2): the control is the joint angle reference
 * q_ref instead, and the drive's position loop of the layer (kp_servo,
 * kd_servo, servo_rate: motor side) holds the motor at ratio q_ref, its
 * speed reference 0, with the feedforward (qfrc_bias - qfrc_spring) / ratio
 * at the step start when gravcomp = 1 (what holds the joint statically,
 * through the reducer), else none.
 *
 * Config: "model" (path of a co-simulation model file, reducer-fmu build
 * --plugin), "gravcomp" (0 or 1) and any tunable of that model by name. The link inertia J_load
 * defaults to the joint's apparent inertia at the first step's pose
 * (rfp_link_inertia); max_step to the timestep. A bad value
 * fails the compile with a message naming the key, the value and the range.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "reducer_cosim.h"

#define PLUGIN_NAME "reducer_fmu.reducer"
#define MAX_ATTR 255            /* MuJoCo's limit (engine_plugin.cc kMaxAttributes) */

/* plugin_state header (doubles): the outputs (RFP_NOUT entries), then a token
 * (64 bits) that names the state's contents, then the layer's state */
enum { RFP_STATUS, RFP_J_LINK, RFP_W_PREV, RFP_TAU_OUT, RFP_PHI_IN, RFP_W_IN, RFP_TE, RFP_TAU_MOTOR,
       RFP_E_LOSS, RFP_OVERLOAD, RFP_CONTACT, RFP_TAU_LINK, RFP_NOUT, RFP_TOKEN = RFP_NOUT, RFP_HDR };
static const char *const HEADER_NAMES[RFP_NOUT] = {
    "status", "J_link", "w_prev", "tau_out", "phi_in", "w_in", "te", "tau_motor", "E_loss", "overload",
    "contact", "tau_link"};
/* status values */
enum { RFP_NOT_STARTED, RFP_RUNNING, RFP_FAILED };
/* the layer's variables the header reports, from RFP_PHI_IN on (NULL: none) */
static const char *const OUT_VARS[RFP_NOUT] = {
    NULL, NULL, NULL, NULL, "phi_in", "w_in", "te", "tau_motor", "E_loss", "overload", "contact", NULL};

static char *g_attr[MAX_ATTR];
static int g_nattr = 0, g_slot = -1;

typedef struct {
    rcs_model *M;
    rcs_inst *c;
    int instance, act, out, jnt, qadr, dadr, nS;
    int v_tau_in, v_phi_out, v_w_out, v_tau_link, v_tau_out, v_J, v_max_step, v_out[RFP_NOUT];
    int v_phi_in_ref, v_w_in_ref, v_drive_mode, v_load_mode;
    int J_given, max_step_given, servo, gravcomp;
    size_t nbytes;            /* the layer's state */
    double *next;             /* cache: the plugin state after the step computed from the state */
    uint64_t src_token;       /*   with this token; */
    int saved;                /*   0: N's layer state is the instance's (advance saves it), 1: N is complete */
    uint64_t config;          /* a hash of the instance's config strings */
    const mjModel *m;         /* the model P was made for */
    int cache_ok;
    double ct, cq, cqd, cu;
    char name[128], err[1024];
} rfp_t;

static void on_log(void *env, int status, const char *msg)
{
    rfp_t *P = env;
    if (status >= RCS_WARNING)
        snprintf(P->err, sizeof P->err, "%s", msg);
    if (status == RCS_WARNING)
        mju_warning("%s '%s': %s", PLUGIN_NAME, P->name, msg);
}

static void inst_name(const mjModel *m, int instance, char *buf, size_t n)
{
    const char *nm = m->names + m->name_pluginadr[instance];
    if (nm[0])
        snprintf(buf, n, "%s", nm);
    else
        snprintf(buf, n, "instance %d", instance);
}

static void free_p(rfp_t *P)
{
    if (!P)
        return;
    rcs_free(P->c);
    rcs_model_free(P->M);
    free(P->next);
    free(P);
}

/* The config applied to P's fresh instance (all but J_load and max_step when
 * they are left to the plugin); 0, or -1 with the reason in err. */
static int apply_config(const mjModel *m, int instance, rfp_t *P, char *err, size_t errn)
{
    for (int a = 1; a < g_nattr; a++) {
        const char *val = mj_getPluginConfig(m, instance, g_attr[a]);
        if (!val || !val[0])
            continue;
        char *end;
        double x = strtod(val, &end);
        while (*end == ' ')
            end++;
        if (end == val || *end) {
            snprintf(err, errn, "config %s = '%s' is not a number", g_attr[a], val);
            return -1;
        }
        int k = rcs_var_find(P->M, g_attr[a]);
        int role = rcs_var_role(P->M, k);
        if (!strcmp(g_attr[a], "gravcomp")) {
            if (x != 0.0 && x != 1.0) {
                snprintf(err, errn, "config gravcomp = %s is outside the allowed values {0, 1}", val);
                return -1;
            }
            P->gravcomp = x == 1.0;
            continue;
        }
        if ((!strcmp(g_attr[a], "drive_mode") && x != 0.0 && x != 2.0) || !strcmp(g_attr[a], "load_mode")) {
            snprintf(err, errn, "config %s = %s: the plugin sets it (the joint is the load; drive_mode 0: "
                     "the control is the motor torque, 2: the joint angle reference of the drive's position "
                     "loop; allowed drive_mode values {0, 2})", g_attr[a], val);
            return -1;
        }
        if (!strcmp(g_attr[a], "drive_mode"))
            P->servo = x == 2.0;
        if (k < 0) {
            snprintf(err, errn, "config %s = %s: the model has no such parameter", g_attr[a], val);
            return -1;
        }
        if (role != RCS_ROLE_STUDY && role != RCS_ROLE_JLOAD && role != RCS_ROLE_LAW &&
            role != RCS_ROLE_SOLVER && role != RCS_ROLE_MODE && role != RCS_ROLE_DRIVE) {
            double built = 0.0;
            rcs_get(P->c, k, &built);
            snprintf(err, errn, "config %s = %s: built into the model (%.9g); bake another value with "
                     "reducer-fmu build --plugin MODEL --set %s=%s", g_attr[a], val, built, g_attr[a], val);
            return -1;
        }
        P->err[0] = 0;
        if (rcs_set(P->c, k, x) != RCS_OK) {
            snprintf(err, errn, "config %s", P->err);
            return -1;
        }
        if (k == P->v_J)
            P->J_given = 1;
        if (k == P->v_max_step)
            P->max_step_given = 1;
    }
    return 0;
}

/* FNV-1a over the instance's config values, in attribute order */
static uint64_t config_hash(const mjModel *m, int instance)
{
    uint64_t h = 1469598103934665603ULL;
    for (int a = 0; a < g_nattr; a++) {
        const char *v = mj_getPluginConfig(m, instance, g_attr[a]);
        for (const char *c = v ? v : ""; ; c++) {
            h = (h ^ (unsigned char)*c) * 1099511628211ULL;
            if (!*c)
                break;
        }
    }
    return h;
}

/* P for instance (model read, config checked; with_actuator: its actuator
 * found and checked, which nstate cannot: the compiler calls it before the
 * actuators are in the model); NULL with the reason in err. */
static rfp_t *make_p(const mjModel *m, int instance, int with_actuator, char *err, size_t errn)
{
    rfp_t *P = calloc(1, sizeof *P);
    if (!P) {
        snprintf(err, errn, "out of memory");
        return NULL;
    }
    P->instance = instance;
    P->m = m;
    P->config = config_hash(m, instance);
    inst_name(m, instance, P->name, sizeof P->name);
    const char *path = mj_getPluginConfig(m, instance, "model");
    if (!path || !path[0]) {
        snprintf(err, errn, "config 'model' is missing: the path of a model file (reducer-fmu build "
                 "--plugin MODEL)");
        free_p(P);
        return NULL;
    }
    char why[512] = "";
    P->M = rcs_model_read(path, why, sizeof why);
    if (!P->M) {
        snprintf(err, errn, "config model = '%s': %s", path, why);
        free_p(P);
        return NULL;
    }
    P->c = rcs_new(P->M, on_log, P);
    if (!P->c) {
        snprintf(err, errn, "out of memory");
        free_p(P);
        return NULL;
    }
    const char *need[] = {"tau_in", "phi_out", "w_out", "tau_link", "tau_out", "J_load", "max_step",
                          "drive_mode", "load_mode"};
    int idx[9];
    for (int i = 0; i < 9; i++) {
        idx[i] = rcs_var_find(P->M, need[i]);
        if (idx[i] < 0) {
            snprintf(err, errn, "model '%s' has no variable %s (not a reducer model file?)", path, need[i]);
            free_p(P);
            return NULL;
        }
    }
    P->v_tau_in = idx[0]; P->v_phi_out = idx[1]; P->v_w_out = idx[2]; P->v_tau_link = idx[3];
    P->v_tau_out = idx[4]; P->v_J = idx[5]; P->v_max_step = idx[6]; P->v_drive_mode = idx[7];
    P->v_load_mode = idx[8];
    P->v_phi_in_ref = rcs_var_find(P->M, "phi_in_ref");
    P->v_w_in_ref = rcs_var_find(P->M, "w_in_ref");
    for (int i = 0; i < RFP_NOUT; i++)
        P->v_out[i] = OUT_VARS[i] ? rcs_var_find(P->M, OUT_VARS[i]) : -1;
    if (rcs_set(P->c, idx[7], 0.0) != RCS_OK || rcs_set(P->c, idx[8], 2.0) != RCS_OK) {
        snprintf(err, errn, "model '%s' cannot run torque-driven with the joint as its load: %s", path, P->err);
        free_p(P);
        return NULL;
    }
    if (apply_config(m, instance, P, err, errn) < 0) {
        free_p(P);
        return NULL;
    }
    P->nbytes = rcs_state_size(P->c);
    P->nS = RFP_HDR + (int)((P->nbytes + sizeof(mjtNum) - 1) / sizeof(mjtNum));
    if (!with_actuator)
        return P;
    /* the one actuator of this instance */
    P->act = -1;
    for (int i = 0; i < m->nu; i++)
        if (m->actuator_plugin[i] == instance) {
            if (P->act >= 0) {
                snprintf(err, errn, "actuators %d and %d both use it: one reducer per actuator (one "
                         "<instance> each)", P->act, i);
                free_p(P);
                return NULL;
            }
            P->act = i;
        }
    if (P->act < 0) {
        snprintf(err, errn, "no actuator uses it (<actuator><plugin joint=... instance=...>)");
        free_p(P);
        return NULL;
    }
    int a = P->act;
    P->out = m->actuator_outadr[a];
    P->jnt = m->actuator_trnid[2 * a];
    if (m->actuator_trntype[a] != mjTRN_JOINT || P->jnt < 0 ||
        (m->jnt_type[P->jnt] != mjJNT_HINGE && m->jnt_type[P->jnt] != mjJNT_SLIDE)) {
        snprintf(err, errn, "actuator %d must act on a hinge (or slide) joint", a);
        free_p(P);
        return NULL;
    }
    if (m->actuator_gear[6 * P->out] != 1.0) {
        snprintf(err, errn, "actuator %d has gear %g; allowed: 1 (the reducer's torque is the joint's, "
                 "its ratio is inside the model)", a, m->actuator_gear[6 * P->out]);
        free_p(P);
        return NULL;
    }
    if (m->actuator_actnum[a] != 0) {
        snprintf(err, errn, "actuator %d has %d activation(s); allowed: 0 (the control is the motor torque)",
                 a, m->actuator_actnum[a]);
        free_p(P);
        return NULL;
    }
    P->qadr = m->jnt_qposadr[P->jnt];
    P->dadr = m->jnt_dofadr[P->jnt];
    return P;
}

static int nstate(const mjModel *m, int instance)
{
    char err[1024], nm[128];
    rfp_t *P = make_p(m, instance, 0, err, sizeof err);
    if (!P) {
        inst_name(m, instance, nm, sizeof nm);
        mju_error("%s '%s': %s", PLUGIN_NAME, nm, err);
        return 0;
    }
    int n = P->nS;
    free_p(P);
    return n;
}

static int init(const mjModel *m, mjData *d, int instance)
{
    char err[1024], nm[128];
    rfp_t *P = make_p(m, instance, 1, err, sizeof err);
    if (!P) {
        inst_name(m, instance, nm, sizeof nm);
        mju_warning("%s '%s': %s", PLUGIN_NAME, nm, err);
        return -1;
    }
    size_t nb = (size_t)P->nS * sizeof(double);
    P->next = calloc(1, nb);
    if (!P->next) {
        free_p(P);
        return -1;
    }
    d->plugin_data[instance] = (uintptr_t)P;
    return 0;
}

static void destroy(mjData *d, int instance)
{
    free_p((rfp_t *)d->plugin_data[instance]);
    d->plugin_data[instance] = 0;
}

static void reset(const mjModel *m, mjtNum *plugin_state, void *plugin_data, int instance)
{
    rfp_t *P = plugin_data;
    memset(plugin_state, 0, (size_t)m->plugin_statenum[instance] * sizeof(mjtNum));
    if (P)
        P->cache_ok = 0;
}

static double control(const mjModel *m, const mjData *d, int a)
{
    double u = d->ctrl[a];
    if (m->actuator_ctrllimited[a])
        u = mju_clip(u, m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1]);
    return u;
}

/* The link inertia the interface coupling carries for DOF dof [kg m^2 or
 * kg]: the joint's apparent inertia 1 / (M^-1)_dd at the current pose (every
 * other DOF free, as the reducer's torque first moves it), less its
 * armature; needs mj_fwdPosition's factorisation of M. The joint's diagonal
 * entry M_dd instead (the others held) makes the step-mean torque chatter
 * from step to step on a joint that shares its inertia with the rest of a
 * tree, e.g. a knee below hip joints. */
double rfp_link_inertia(const mjModel *m, mjData *d, int dof)
{
    mj_markStack(d);
    mjtNum *e = mj_stackAllocNum(d, m->nv), *x = mj_stackAllocNum(d, m->nv);
    memset(e, 0, (size_t)m->nv * sizeof(mjtNum));
    e[dof] = 1.0;
    mj_solveM(m, d, x, e, 1);
    double J = 1.0 / x[dof] - m->dof_armature[dof];
    mj_freeStack(d);
    return J;
}

/* Tokens: a state's contents are named by 64 bits (0: the zero state of
 * mj_resetData), so the cache and the instance recognise a state by 8 bytes
 * instead of comparing all of it. A step's token chains the token of the
 * state it started from, its inputs (time, angle, speed, control) and the
 * instance's configuration: the same start and inputs give the same state
 * and the same token (runs repeat bit for bit, plugin_state included), any
 * other start, input or configuration another token. */
static uint64_t mix64(uint64_t z)
{
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static uint64_t bits(double x)
{
    uint64_t b;
    memcpy(&b, &x, 8);
    return b;
}

static uint64_t token_of(const double *S)
{
    uint64_t t;
    memcpy(&t, S + RFP_TOKEN, 8);
    return t;
}

static void chain_token(double *N, uint64_t from, uint64_t config, double t, double q, double qd, double u,
                        uint64_t what)
{
    uint64_t z = mix64(from ^ config);
    const double in[4] = {t, q, qd, u};
    for (int i = 0; i < 4; i++)
        z = mix64(z ^ bits(in[i]));
    z = mix64(z ^ what);
    if (!z)
        z = 1;
    memcpy(N + RFP_TOKEN, &z, 8);
}

static void fail(rfp_t *P, mjData *d, double *N, double t, const char *what)
{
    N[RFP_STATUS] = RFP_FAILED;
    chain_token(N, P->src_token, P->config, t, 0.0, 0.0, 0.0, 2);
    N[RFP_TAU_OUT] = 0.0;
    d->warning[mjWARN_BADCTRL].number++;
    d->warning[mjWARN_BADCTRL].lastinfo = P->act;
    mju_warning("%s '%s' at t = %.9g s: %s: %s; its actuator force is 0 until mj_resetData", PLUGIN_NAME,
                P->name, t, what, P->err);
}

static uint64_t g_runs, g_loads;    /* reducer steps run and states loaded, for tests */

/* The layer's drive inputs for the control u: the motor torque, or with the
 * servo the loop's reference ratio u (speed reference 0) and its feedforward. */
static void set_drive(const mjModel *m, const mjData *d, rfp_t *P, double u)
{
    if (!P->servo) {
        rcs_set(P->c, P->v_tau_in, u);
        return;
    }
    double r = rcs_model_ratio(P->M);
    rcs_set(P->c, P->v_tau_in, P->gravcomp ? (d->qfrc_bias[P->dadr] - d->qfrc_spring[P->dadr]) / r : 0.0);
    rcs_set(P->c, P->v_phi_in_ref, r * u);
    rcs_set(P->c, P->v_w_in_ref, 0.0);
}

/* The step from the plugin state S at the current inputs, into P->next. */
static void run(const mjModel *m, mjData *d, rfp_t *P, const double *S, double q, double qd, double u)
{
    __atomic_add_fetch(&g_runs, 1, __ATOMIC_RELAXED);
    size_t nb = (size_t)P->nS * sizeof(double);
    double h = m->opt.timestep, *N = P->next;
    int resume = S[RFP_STATUS] == RFP_RUNNING && token_of(S) == token_of(N);   /* the instance holds S */
    P->src_token = token_of(S);
    P->err[0] = 0;
    double tau_link;
    if (S[RFP_STATUS] != RFP_RUNNING)
        memcpy(N, S, nb);       /* a failed state stays; a start writes the header from it */
    P->saved = 1;
    if (S[RFP_STATUS] == RFP_FAILED) {
        N[RFP_TAU_OUT] = 0.0;
        return;
    }
    if (S[RFP_STATUS] == RFP_NOT_STARTED) {
        rcs_reset(P->c);
        char err[1024];
        rcs_set(P->c, P->v_drive_mode, 0.0);
        rcs_set(P->c, P->v_load_mode, 2.0);
        P->J_given = P->max_step_given = P->servo = P->gravcomp = 0;
        if (apply_config(m, P->instance, P, err, sizeof err) < 0) {
            snprintf(P->err, sizeof P->err, "%s", err);
            fail(P, d, N, d->time, "config");
            return;
        }
        double J;
        if (P->J_given) {
            rcs_get(P->c, P->v_J, &J);
        } else {
            J = rfp_link_inertia(m, d, P->dadr);
            if (rcs_set(P->c, P->v_J, J) != RCS_OK) {
                fail(P, d, N, d->time, "the link inertia from the model");
                return;
            }
        }
        if (!P->max_step_given)
            rcs_set(P->c, P->v_max_step, h);
        rcs_setup(P->c, d->time, 0, 0.0);
        set_drive(m, d, P, u);
        rcs_set(P->c, P->v_phi_out, q);
        rcs_set(P->c, P->v_w_out, qd);
        if (rcs_init(P->c) != RCS_OK) {
            fail(P, d, N, d->time, "initialisation");
            return;
        }
        N[RFP_J_LINK] = J;
        tau_link = d->qfrc_passive[P->dadr] - d->qfrc_bias[P->dadr];
    } else {
        if (!resume)
            __atomic_add_fetch(&g_loads, 1, __ATOMIC_RELAXED);
        if (!resume && rcs_state_load(P->c, S + RFP_HDR, P->nbytes) != RCS_OK) {
            fail(P, d, N, d->time, "plugin_state is not this reducer's state");
            return;
        }
        tau_link = S[RFP_J_LINK] * (qd - S[RFP_W_PREV]) / h - S[RFP_TAU_OUT];
        N[RFP_J_LINK] = S[RFP_J_LINK];
    }
    set_drive(m, d, P, u);
    rcs_set(P->c, P->v_phi_out, q);
    rcs_set(P->c, P->v_w_out, qd);
    rcs_set(P->c, P->v_tau_link, tau_link);
    int st = rcs_step(P->c, rcs_time(P->c), h);
    if (st > RCS_WARNING) {
        fail(P, d, N, d->time, "the reducer's step failed");
        return;
    }
    N[RFP_STATUS] = RFP_RUNNING;
    N[RFP_W_PREV] = qd;
    N[RFP_TAU_LINK] = tau_link;
    rcs_get(P->c, P->v_tau_out, &N[RFP_TAU_OUT]);
    for (int i = RFP_PHI_IN; i < RFP_NOUT; i++)
        if (OUT_VARS[i])
            N[i] = P->v_out[i] >= 0 ? (rcs_get(P->c, P->v_out[i], &N[i]), N[i]) : NAN;
    chain_token(N, P->src_token, P->config, d->time, q, qd, u, 1);
    P->saved = 0;       /* the layer's state stays in the instance until advance commits it */
}

/* P for m: a data stepped with another model than the one it was made for
 * (mujoco.rollout over several models, mj_step with another model) keeps
 * its P if that model's config of the instance is the same, else gets a new
 * one; NULL if it cannot be made (warned). */
static rfp_t *p_for(const mjModel *m, mjData *d, int instance)
{
    rfp_t *P = (rfp_t *)d->plugin_data[instance];
    if (P->m == m)
        return P;
    if (config_hash(m, instance) == P->config) {
        P->m = m;
        return P;
    }
    char err[1024];
    rfp_t *Q = make_p(m, instance, 1, err, sizeof err);
    if (!Q || !(Q->next = calloc(1, (size_t)Q->nS * sizeof(double)))) {
        mju_warning("%s '%s': another model's config: %s", PLUGIN_NAME, P->name, Q ? "out of memory" : err);
        free_p(Q);
        return NULL;
    }
    free_p(P);
    d->plugin_data[instance] = (uintptr_t)Q;
    return Q;
}

static void compute(const mjModel *m, mjData *d, int instance, int capability_bit)
{
    (void)capability_bit;
    rfp_t *P = p_for(m, d, instance);
    if (!P)
        return;
    double *S = d->plugin_state + m->plugin_stateadr[instance];
    double q = d->qpos[P->qadr], qd = d->qvel[P->dadr], u = control(m, d, P->act), t = d->time;
    double h = m->opt.timestep;
    int same = P->cache_ok && token_of(S) == P->src_token;
    /* the step start again with the same inputs, or a later stage of the same step (RK4) */
    int hit = same && ((t == P->ct && q == P->cq && qd == P->cqd && u == P->cu) ||
                       (t > P->ct && t <= P->ct + h * (1.0 + 1e-9)));
    if (!hit) {
        run(m, d, P, S, q, qd, u);
        P->cache_ok = 1;
        P->ct = t; P->cq = q; P->cqd = qd; P->cu = u;
    }
    d->actuator_force[P->out] = P->next[RFP_TAU_OUT];
}

static void advance(const mjModel *m, mjData *d, int instance)
{
    rfp_t *P = p_for(m, d, instance);
    if (!P)
        return;
    double *S = d->plugin_state + m->plugin_stateadr[instance];
    if (!(P->cache_ok && token_of(S) == P->src_token))
        return;
    if (P->saved) {             /* a failed or unchanged state: N holds all of it */
        memcpy(S, P->next, (size_t)P->nS * sizeof(double));
    } else {                    /* the header from N, the layer's state straight from the instance */
        memcpy(S, P->next, RFP_HDR * sizeof(double));
        rcs_state_save(P->c, S + RFP_HDR, P->nbytes);
    }
}

/* ---- exported to reducer_fmu/mujoco (ctypes) ---------------------------------- */

/* Register the plugin with config attributes "model" and attrs (the tunables'
 * names); its slot, or the slot it already has. */
int rfp_register(const char *const *attrs, int n)
{
    int slot;
    if (mjp_getPlugin(PLUGIN_NAME, &slot))
        return slot;
    if (n + 1 > MAX_ATTR)
        return -1;
    g_attr[0] = "model";
    for (int i = 0; i < n; i++) {
        g_attr[i + 1] = malloc(strlen(attrs[i]) + 1);
        if (!g_attr[i + 1])
            return -1;
        strcpy(g_attr[i + 1], attrs[i]);
    }
    g_nattr = n + 1;
    mjpPlugin p;
    mjp_defaultPlugin(&p);
    p.name = PLUGIN_NAME;
    p.capabilityflags = mjPLUGIN_ACTUATOR;
    p.nattribute = g_nattr;
    p.attributes = (const char *const *)g_attr;
    p.nstate = nstate;
    p.init = init;
    p.destroy = destroy;
    p.reset = reset;
    p.compute = compute;
    p.advance = advance;
    g_slot = mjp_registerPlugin(&p);
    return g_slot;
}

/* reducer steps the plugin has run, and of them those that first loaded a
 * state into the instance, in this process */
void rfp_counts(uint64_t *runs, uint64_t *loads)
{
    *runs = __atomic_load_n(&g_runs, __ATOMIC_RELAXED);
    *loads = __atomic_load_n(&g_loads, __ATOMIC_RELAXED);
}

/* MuJoCo's version these headers declare (mjVERSION_HEADER) */
int rfp_mujoco_version(void) { return mjVERSION_HEADER; }

/* the plugin_state header: its length and the name of entry i */
int rfp_header_size(void) { return RFP_NOUT; }
const char *rfp_header_name(int i) { return i >= 0 && i < RFP_NOUT ? HEADER_NAMES[i] : NULL; }
