/* reducer_core: the engine's C99 core (kernel, element laws, DOPRI5 and ROS2
 * with event location, Radau IIA, static equilibrium). No dependencies beyond
 * libc and libm.
 *
 * A model is the pair of packed buffers written by engine/layout.py: F
 * (float64) and I (int64), I[3k:3k+3] = (offset, length, buffer 0 = F, 1 = I)
 * of field k in the order of RC_MODEL_FIELDS (reducer_fields.h). rc_model
 * holds pointers into them; it owns nothing.
 *
 * State vector y (length rc_n_state = 3n + 3 + n_hy): q[0:n], v[n:2n], the
 * work done on each DOF [2n:3n], W_diss, W_par, W_frame, then the hysteresis
 * force of each hysteretic element (see engine/model.py). SI units throughout.
 */
#ifndef REDUCER_CORE_H
#define REDUCER_CORE_H

#include <stddef.h>
#include <stdint.h>

#include "reducer_fields.h"

#define RC_PI 3.141592653589793   /* math.pi */

#define RC_N_EL_OUT 11
enum { RC_EL_DEFLECTION, RC_EL_FORCE, RC_EL_SIDE, RC_EL_KSCALE, RC_EL_RATE, RC_EL_STIFFNESS,
       RC_EL_REGION, RC_EL_FX, RC_EL_FY, RC_EL_DEPTH, RC_EL_STIFFNESS_NEG };
enum { RC_KIND_LINEAR, RC_KIND_RADIAL, RC_KIND_ECCENTRIC, RC_KIND_UNBALANCE, RC_KIND_ORBIT_MESH };
enum { RC_OK, RC_NONFINITE, RC_STEP_UNDERFLOW, RC_TOO_MANY_STEPS };

typedef struct {
    int64_t n, n_el, n_fr, n_fm, n_hy;
    int coupled;      /* full mass matrix present */
    int stiff;        /* compiled for ROS2 (lin_K present) */
#define RC_FIELD_POINTER(name, type) const type *name;
    RC_MODEL_FIELDS(RC_FIELD_POINTER)
#undef RC_FIELD_POINTER
} rc_model;

/* Scratch of the step loop, sized for one model (rc_work_new / rc_work_free). */
typedef struct rc_work rc_work;

/* Fill A from the packed buffers; 0 on success, -1 if the header is inconsistent. */
int rc_unpack(const double *F, int64_t nF, const int64_t *I, int64_t nI, rc_model *A);

/* sizeof(rc_model), for bindings that mirror the struct (engine/ccore.py). */
int64_t rc_model_size(void);

/* Length of the state vector y. */
static inline int64_t rc_n_state(const rc_model *A) { return 3 * A->n + 3 + A->n_hy; }

/* Dahl's hysteresis (engine/laws.py hysteresis_rate): the rate of the
 * hysteresis force z [N*m or N] of an element whose deflection changes at
 * ``rate``, saturating at +-fc with initial stiffness sigma:
 * dz/dt = sigma (rate - |rate| z / fc). Rate-independent: z follows the
 * deflection's path, not its speed. The loop of an element of slope k with
 * fc = k w / 2 is w wide at zero force; RC_HYS_SHARPNESS sets sigma = that
 * factor times k (the force saturates within a few tenths of w after a
 * reversal). */
#define RC_HYS_SHARPNESS 10.0
double rc_hysteresis_rate(double z, double rate, double fc, double sigma);
/* The saturation force fc = k1 w / 2 of hysteresis state h, from its
 * element's first slope as the model holds it now (tunables included): the
 * law's and the error control's scale. */
double rc_hysteresis_fc(const rc_model *A, int64_t h);

/* The element laws, one by one (stated in engine/laws.py, which binds them):
 * the three-segment odd stiffness curve (force at elastic deflection s after
 * backlash), its energy and slope, the dead zone (elastic deflection, side
 * +1/0/-1), the ElastoBacklash contact force, the mesh-loss factor and the
 * regularised friction force with its Stribeck breakaway. */
double rc_curve_force(double s, double k1, double k2, double k3, double s1, double s2);
double rc_curve_energy(double s, double k1, double k2, double k3, double s1, double s2);
double rc_curve_slope(double s, double k1, double k2, double k3, double s1, double s2);
double rc_dead_zone(double d, double gap, int64_t *side);
double rc_contact_force(double fc, double fd, int64_t side, int64_t has_gap);
double rc_onset(double x, double wdt, double *slope);
/* the first element whose contact onset is negative, wider than twice its
 * curve's first break, or on a kind without one; -1 if none */
int64_t rc_onset_misfit(const rc_model *A);
double rc_onset_energy(double x, double wdt, double k1, double k2, double k3, double s1, double s2);
double rc_loss_factor(double force, double drive_speed, double eta, double feps, double veps);
double rc_friction_force(double u, double cv, double tc, double ueps, double ts, double us);

/* Generalised forces Q [n] and element quantities el_out [n_el][11] at y;
 * p[0..2] = dissipated power, parametric power, frame power. */
void rc_internal_forces(const rc_model *A, const double *y, double *Q, double *el_out, double *p);
/* dy = f(y) for external forces u [n]; Q and el_out are left at y. */
void rc_rhs(const rc_model *A, const double *y, const double *u, double *dy, double *Q, double *el_out);
/* rc_rhs for an integrator's stage evaluations: el_out's local stiffnesses
 * (RC_EL_STIFFNESS, RC_EL_STIFFNESS_NEG) and branches (RC_EL_REGION) are
 * left as they were; the rest of el_out, dy and Q are rc_rhs's. */
void rc_rhs_stage(const rc_model *A, const double *y, const double *u, double *dy, double *Q, double *el_out);
/* Kinetic plus potential energy [J]; Q [n] and el_out are scratch. */
double rc_energy(const rc_model *A, const double *y, double *Q, double *el_out);
/* Elastic Jacobian -dQ/dq [n][n] from the current local stiffnesses in el_out. */
void rc_elastic_stiffness(const rc_model *A, const double *y, const double *el_out, double *K);
/* Gradient g [n] of orbit mesh e's deflection on flank +1 or -1 at y (TE left out). */
void rc_orbit_gradient(const rc_model *A, int64_t e, const double *y, double flank, double *g);

/* ---- dense linear algebra (reducer_radau.c) ---- */
/* In-place LU of the n x n matrix S with partial pivoting (row swaps in piv;
 * a zero pivot is left in place: check the diagonal), and the solve with it. */
void rc_lu(double *S, int64_t n, int64_t *piv);
void rc_lu_solve(const double *S, int64_t n, const int64_t *piv, double *b);

/* A translation pair (DOFs x, y) that moves on a circle of ``radius`` about
 * the angle of DOF ``crank`` under rigid kinematics (engine/model.py Orbit). */
typedef struct { int64_t x, y, crank; double radius, phase; } rc_orbit;

/* ---- derived from the mass matrix (reducer_mass.c) ---- */
/* Lower Cholesky factor of the n x n SPD matrix S (row major), in place, the
 * upper triangle zeroed; 0 if S is not positive definite (S then partly
 * factored). Also ROS2's factor of M + g h C + (g h)^2 K (reducer_step.c). */
int rc_cholesky(double *S, int64_t n);
/* Longest integrator step [s] of a model whose highest natural frequency is
 * omega_max [rad/s]. Explicit (DOPRI5): a quarter of the fastest period,
 * inside its stability limit (about 3.3/omega = 0.53 period) so the error
 * estimate stays meaningful for modes that are barely excited. Implicit
 * (stiff: Radau IIA, ROS2): 1e-3 s (chosen: longer than the steps their error
 * control takes at every bench and rattle point measured, docs/engine.md, so
 * that it, not the bound, sets the step). */
double rc_step_limit(int stiff, double omega_max);
/* With A's mass (or mfull) and pos_scale set: the free block of the inverse
 * mass matrix written into minv (n x n; coupled models) and the velocity
 * error scales into vel (n), buffers the caller owns (a model's own minv and
 * vel_scale fields where the caller owns the model's buffer), the highest
 * natural frequency omega_max [rad/s] of K_ff x = w^2 M_ff x and the step
 * limit h_max [s], as builder.compile derives them. K_ff: the free block
 * (nf x nf) of the stiffness at every element's largest slope and ripple
 * peak; K_diag: its full diagonal (n). Returns 0, 1 if M_ff is not positive
 * definite, -1 without memory. */
int rc_mass_derived(const rc_model *A, const double *K_ff, const double *K_diag, double *minv, double *vel,
                    double *omega_max, double *h_max);

/* ---- static equilibrium (reducer_equilibrium.c) ---- */
enum { RC_EQ_OK, RC_EQ_SINGULAR, RC_EQ_NO_CONVERGENCE, RC_EQ_NO_MEMORY };
/* the defaults the engine uses (engine/codes.py EQ_MAX_ITER, EQ_RTOL) */
#define RC_EQ_MAX_ITER 200
#define RC_EQ_RTOL 1e-10
/* Move y's free coordinates to the equilibrium under u at y's speeds, the
 * n_orbits orbiting pairs at their rigid centripetal accelerations
 * (engine/equilibrium.py states the method): converged when every correction
 * is below rtol deflection scales or four spacings of its coordinate. y is
 * changed only on RC_EQ_OK. iterations: Newton iterations used; worst: the
 * last largest correction in deflection scales (for the message). */
int rc_static_equilibrium(const rc_model *A, double *y, const double *u, int64_t n_orbits,
                          const rc_orbit *orbits, int64_t max_iter, double rtol, int64_t *iterations,
                          double *worst);

rc_work *rc_work_new(const rc_model *A);
void rc_work_free(rc_work *w);
/* on != 0: rc_advance with w returns at the end of the first accepted step
 * in which an element's contact side (RC_EL_SIDE) changed, that step ending
 * at the located switch; out[0] is then the time reached (< t1). */
void rc_work_stop_at_contact(rc_work *w, int on);

/* Integrate y in place from t0 to t1 (DOPRI5, or ROS2 if the model is stiff).
 * h: proposed first step (<= 0: from h_max). On return out[0] = t reached,
 * out[1] = next step proposal, counts[0..1] = accepted, rejected steps.
 * Returns an RC_* status; on failure y holds the last accepted state and Q,
 * el_out describe it. w may be NULL (allocated for the call). */
int rc_advance(const rc_model *A, rc_work *w, double *y, const double *u, double t0, double t1,
               double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
               double *out, int64_t *counts);
/* As rc_advance with DOPRI5 to t1 = t_out[n_out - 1], the steps not cut at
 * the earlier t_out: the state at each t_out[k] (increasing, > t0) from the
 * continuous extension of the step that covers it (order 4; the step's own
 * value at its end) into row k of y_out (n_out x rc_n_state). Contact stops
 * are not taken. Returns -2 for a stiff (ROS2) model, -1 for a grid that
 * does not increase from t0, else as rc_advance (rows past a failure are
 * not written). */
int rc_advance_dense(const rc_model *A, rc_work *w, double *y, const double *u, double t0, int64_t n_out,
                     const double *t_out, double *y_out, double tol, double h, double h_max, int64_t max_steps,
                     double *Q, double *el_out, double *out, int64_t *counts);

/* ---- shared by the step loops (reducer_step.c, reducer_radau.c) ---- */
/* 1 if an output grid t_out[0..n_out-1] is non-empty and increases from t0. */
int rc_grid_ok(double t0, int64_t n_out, const double *t_out);
void rc_regions(const rc_model *A, const double *y, const int64_t *elements, int64_t n_elements,
                int64_t *out, double *Q, double *el_out);
/* 1 if element e can leave contact (a gap, a clearance or a flank): its
 * RC_EL_SIDE changing is a contact event. A linear element without a gap
 * reports the sign of its deflection there, which is not one. */
static inline int rc_has_contact(const rc_model *A, int64_t e)
{
    return A->el_kind[e] != RC_KIND_LINEAR || A->el_gap[e] > 0.0;
}
int rc_clip_step(double t, double t1, double *h, double h_max, double *h_prop, int *last);
int rc_trial_step(int64_t n_steps, int64_t max_steps, double *t, double t1, double *h, double h_max,
                  double *h_prop, int *last);

/* ---- periodic steady state (reducer_periodic.c) ---- */
enum { RC_PER_OK, RC_PER_NOT_CONVERGED, RC_PER_DIVERGED, RC_PER_NO_MEMORY, RC_PER_BAD_INPUT };
/* the defaults the engine uses (engine/codes.py PER_MAX_ITER, PER_RTOL) */
#define RC_PER_MAX_ITER 8
#define RC_PER_RTOL 5e-2
/* the loosest integrator tolerance the shooting runs at, whatever tol it is
 * given: its difference quotients perturb each coordinate by 1e-4 of its
 * scale, which must stand well above the integration error and its
 * step-to-step noise (at 1e-6 the ring-plate's Jacobian was noise unless the
 * period was a whole number of steps) */
#define RC_PER_TOL 1e-7
typedef struct rc_radau rc_radau;
/* Move y (at t = 0, e.g. the static equilibrium) to the periodic steady state
 * of period ``period`` [s] under the constant forces u and prescribed speeds:
 * Newton shooting on the free coordinates relative to the rigid motion
 * kin_i w_ref t, their speeds and the hysteresis forces, with the model's
 * integrator (work for DOPRI5/ROS2 or radau for Radau IIA: exactly one
 * non-NULL; tol, h_max as for rc_advance, tol used at most RC_PER_TOL).
 * Converged when every component of x(T) - x(0) is below rtol of the larger
 * of its scale (pos_scale, vel_scale, the hysteresis saturation) and its
 * swing over the period; at most max_iter Newton iterations. On RC_PER_OK
 * and RC_PER_NOT_CONVERGED y is the best start found (the works zeroed) and
 * residual its largest scaled component; RC_PER_DIVERGED: the start's own
 * period diverged, y is unchanged. */
int rc_periodic_state(const rc_model *A, rc_work *work, rc_radau *radau, double *y, const double *u,
                      const double *kin, double w_ref, double period, double tol, double h_max,
                      int64_t max_iter, double rtol, double *residual, int64_t *iterations);

/* ---- Radau IIA (reducer_radau.c) ---- */
/* Coefficients of the method as radau_tableau.py computes them (its eigenbasis of
 * A^-1 comes from LAPACK, so the core takes them as data): c1, c2, T[9],
 * TI[9] (row major), u1, alpha, beta, dd[3]. */
#define RC_RADAU_NCOEF 26
/* Workspace carried from one call to the next (the Jacobian, factorisations,
 * last stages); NULL on allocation failure. */
rc_radau *rc_radau_new(const rc_model *A, const double *coef);
void rc_radau_free(rc_radau *w);
/* Forget the carried Jacobian and stages (a restored state starts afresh). */
void rc_radau_reset(rc_radau *w);
/* What w carries from one call to the next (Jacobian, last stages,
 * step-size history) as rc_radau_carry_size(w) bytes; a load recomputes the
 * factorisations from them for A (the model the state was saved with), so a
 * restored state continues bit for bit. */
size_t rc_radau_carry_size(const rc_radau *w);
void rc_radau_carry_save(const rc_radau *w, void *buf);
void rc_radau_carry_load(const rc_model *A, rc_radau *w, const void *buf);
/* As rc_work_stop_at_contact, for rc_radau_advance; Radau does not locate
 * the switch, so that step ends where its error control put it. */
void rc_radau_stop_at_contact(rc_radau *w, int on);
/* As rc_advance, with Radau IIA and the carried workspace w. */
int rc_radau_advance(const rc_model *A, rc_radau *w, double *y, const double *u, double t0, double t1,
                     double tol, double h, double h_max, int64_t max_steps, double *Q, double *el_out,
                     double *out, int64_t *counts);
/* As rc_radau_advance to t1 = t_out[n_out - 1], the steps not cut at the
 * earlier t_out: the state at each t_out[k] (increasing, > t0) from the
 * collocation polynomial of the step that covers it (order 3 between the
 * step's points, the step's own value at its end) into row k of y_out
 * (n_out x rc_n_state). Contact stops are not taken. Returns -1 for a grid
 * that does not increase from t0, else as rc_radau_advance (rows past a
 * failure are not written). */
int rc_radau_dense(const rc_model *A, rc_radau *w, double *y, const double *u, double t0, int64_t n_out,
                   const double *t_out, double *y_out, double tol, double h, double h_max, int64_t max_steps,
                   double *Q, double *el_out, double *out, int64_t *counts);

#endif
