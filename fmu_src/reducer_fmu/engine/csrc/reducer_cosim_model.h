/* The co-simulation model's layout in memory, shared by the model-file
 * reader (reducer_cosim_file.c) and the instances (reducer_cosim.c); private
 * to the layer (its API is reducer_cosim.h). */
#ifndef REDUCER_COSIM_MODEL_H
#define REDUCER_COSIM_MODEL_H

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "reducer_core.h"
#include "reducer_cosim.h"

#define MAGIC 0x52434d4f44454c31LL    /* "RCMODEL1" */
#define FORMAT 6
#define N_STUDY 3           /* stiffness_scale, backlash_scale, te_scale */
#define N_SCALAR 5          /* h_max, then the N_CALC calculated parameters */
#define N_CALC 4
enum { IN_TAU_IN, IN_PHI_OUT, IN_W_OUT, IN_W_IN_REF, IN_TAU_LOAD, IN_TAU_LINK, N_IN };
enum { OUT_TAU_OUT, OUT_PHI_IN, OUT_W_IN, OUT_TE, OUT_TAU_MOTOR, OUT_PHI_LOAD, OUT_W_LOAD, OUT_P_IN,
       OUT_P_OUT, OUT_E_LOSS, OUT_OVERLOAD, N_OUT };
enum { SOLVER_TOL, SOLVER_MAX_STEP };
enum { MODE_DRIVE, MODE_LOAD, MODE_START };
/* internal steps one step may take: STEP_BUDGET + H * STEP_RATE (an average
 * of 10 ns per step over a long communication step: a runaway, e.g. far
 * beyond peak_torque, is discarded in seconds instead of running for minutes) */
#define STEP_BUDGET 20000
#define STEP_RATE 1e8
#define MSG 512             /* bytes of one variable's error text */

typedef struct { int64_t role, index, open; double start, lo, hi; char name[64]; } var_t;
/* open: bit 0 the lower bound is excluded, bit 1 the upper */

/* One packed engine model for a (drive_mode, load_mode), as built, with the
 * rules by which the study scales and J_load change it (fmu/native.py). */
typedef struct {
    int64_t drive_mode, load_mode, n, i_in, i_fl, nF, nI, n_orb, radau, n_extra, n_rule;
    double ratio, h_max0, J_load, calc0[N_CALC];
    double *kin, *F0;
    int64_t *I;
    int64_t *out_hdr;       /* extra outputs: (kind, offset in out_i, count, offset in out_r, count) */
    int64_t *out_i;
    double *out_r;
    int64_t *rule;          /* study power laws: (F entry, scale) pairs, with */
    double *rule_exp;       /*   their exponents; F[i] = F0[i] (s / s_built)^p */
    double sexp[N_SCALAR][N_STUDY];     /* the same for h_max and calc */
    int64_t n_jrule, nf;    /* J_load: n_jrule < 0 fixed; else F[jrule[j]] += dJ jslope[j], */
    int64_t *jrule;         /*   calc += dJ cjslope, then minv, vel_scale, h_max from the */
    double *jslope, cjslope[N_CALC];    /*   mass matrix (rc_mass_derived) with */
    double *K_ff, *K_diag;              /*   K_ff, K_diag x the stiffness scale */
    int64_t n_drule, *drule, *dg_idx;   /* damping: F[i]^2 x (1 + beta dJ) / (1 + delta dJ), */
    double *drule_bd, *dg_val;          /*   lin_C[g] += dc x pattern (native.py _damping_rules) */
    rc_orbit *orb;
    int64_t n_el;
    size_t carry;           /* Radau's carried workspace [bytes] */
} variant_t;

struct rcs_model {
    int n_var, n_variants;
    var_t *vars;
    variant_t *variants;
    double radau_coef[RC_RADAU_NCOEF];
    double rated_torque, peak_torque;   /* the reducer's ratings [N*m] (fixed parameters) */
    double study_built[N_STUDY];        /* the scales the model was built at */
    double J_built;                     /* the J_load it was built with */
    int64_t n_max, n_extra_max;
    size_t carry_max;
};

/* room for k + 1 elements of size bytes (NULL for a count out of range) */
static inline void *rcs_alloc(int64_t k, size_t size)
{
    return k >= 0 && k < (1LL << 40) ? malloc((size_t)(k + 1) * size) : NULL;
}

#endif
