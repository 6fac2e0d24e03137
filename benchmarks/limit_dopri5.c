/* The limit row of benchmarks/bench_limit.py: a minimal hand-written DOPRI5
 * for the linear compact bench case (input at a prescribed speed, output
 * inertia braked through the mesh: the catalogue's three-slope curve and
 * damping), with the engine's error norm (RMS of err_i / (tol scale_i) over
 * q and v) and step control, no event location and no energy accumulators.
 * The mesh loss factor and the input friction act only on the prescribed
 * input (its reaction torque), so they are not part of the integrated
 * equations. Built as a shared library and called through ctypes, the way
 * the benchmark calls the engine's core, so that the two are timed
 * alternately in one process.
 *
 *   long limit_dopri5(const double p[10], const double y0[4], const double sc[4],
 *                     double h_max, double tol, double T, double y[4])
 *   p = m1 k1 k2 k3 s1 s2 c cin w tau; y0 = q0 q1 w v1; sc = the four error scales.
 *   Returns the accepted steps; y is the final state.
 */
#include <math.h>

#define NP 10
static double P[NP];   /* the case, set by limit_dopri5 */
enum { M1, K1, K2, K3, S1, S2, C, CIN, W, TAU };

static double curve(double s)
{
    double a = fabs(s), f;
    if (a <= P[S1])
        f = P[K1] * a;
    else if (a <= P[S2])
        f = P[K1] * P[S1] + P[K2] * (a - P[S1]);
    else
        f = P[K1] * P[S1] + P[K2] * (P[S2] - P[S1]) + P[K3] * (a - P[S2]);
    return s >= 0.0 ? f : -f;
}

/* y = (q0, q1, v0, v1); q0 turns at the prescribed speed v0 */
static void f(const double *y, double *dy)
{
    double d = P[CIN] * y[0] - y[1], dd = P[CIN] * y[2] - y[3];
    double F = curve(d) + P[C] * dd;
    dy[0] = y[2];
    dy[1] = y[3];
    dy[2] = 0.0;
    dy[3] = (F + P[TAU]) / P[M1];
}

long limit_dopri5(const double *p, const double *y0, const double *sc, double h_max, double tol, double T,
                  double *y)
{
    for (int i = 0; i < NP; i++)
        P[i] = p[i];
    double k1[4], k2[4], k3[4], k4[4], k5[4], k6[4], k7[4], yt[4], yn[4];
    for (int i = 0; i < 4; i++)
        y[i] = y0[i];
    double t = 0.0, h = 0.1 * h_max;
    long steps = 0;
    f(y, k1);
    while (t < T) {
        h = fmin(h, h_max);
        int last = t + h >= T;
        if (last)
            h = T - t;
        for (int i = 0; i < 4; i++) yt[i] = y[i] + h * (1.0 / 5.0) * k1[i];
        f(yt, k2);
        for (int i = 0; i < 4; i++) yt[i] = y[i] + h * (3.0 / 40.0 * k1[i] + 9.0 / 40.0 * k2[i]);
        f(yt, k3);
        for (int i = 0; i < 4; i++)
            yt[i] = y[i] + h * (44.0 / 45.0 * k1[i] - 56.0 / 15.0 * k2[i] + 32.0 / 9.0 * k3[i]);
        f(yt, k4);
        for (int i = 0; i < 4; i++)
            yt[i] = y[i] + h * (19372.0 / 6561.0 * k1[i] - 25360.0 / 2187.0 * k2[i]
                                + 64448.0 / 6561.0 * k3[i] - 212.0 / 729.0 * k4[i]);
        f(yt, k5);
        for (int i = 0; i < 4; i++)
            yt[i] = y[i] + h * (9017.0 / 3168.0 * k1[i] - 355.0 / 33.0 * k2[i] + 46732.0 / 5247.0 * k3[i]
                                + 49.0 / 176.0 * k4[i] - 5103.0 / 18656.0 * k5[i]);
        f(yt, k6);
        for (int i = 0; i < 4; i++)
            yn[i] = y[i] + h * (35.0 / 384.0 * k1[i] + 500.0 / 1113.0 * k3[i] + 125.0 / 192.0 * k4[i]
                                - 2187.0 / 6784.0 * k5[i] + 11.0 / 84.0 * k6[i]);
        f(yn, k7);
        double err = 0.0;
        for (int i = 0; i < 4; i++) {
            double e = h * (71.0 / 57600.0 * k1[i] - 71.0 / 16695.0 * k3[i] + 71.0 / 1920.0 * k4[i]
                            - 17253.0 / 339200.0 * k5[i] + 22.0 / 525.0 * k6[i] - 1.0 / 40.0 * k7[i]);
            double q = e / (tol * sc[i]);
            err += q * q;
        }
        err = sqrt(err / 4.0);
        double fac = err == 0.0 ? 5.0 : fmin(5.0, fmax(0.2, 0.9 * pow(err, -0.2)));
        if (err <= 1.0) {
            t = last ? T : t + h;
            for (int i = 0; i < 4; i++) {
                y[i] = yn[i];
                k1[i] = k7[i];
            }
            steps++;
        }
        h *= fac;
    }
    return steps;
}
