/* reducer_outputs: the reducer outputs computed from the state (the kinds
 * reducer_cosim.h lists; reducers/base.py builds their parameters). */
#include <math.h>
#include <stdlib.h>

#include "reducer_cosim.h"

int rcs_output_is_rate(int64_t kind) { return kind == RCS_OUT_POINT_ACC; }

int rcs_output_fits(const rc_model *A, int64_t kind, const int64_t *ints, int64_t ni, int64_t nr)
{
    int64_t need_i[] = {2, 1, 2, 1, 1, 5}, need_r[] = {0, 0, 1, 0, 1, 1};
    if (kind < 0 || kind > RCS_OUT_POINT_ACC || ni < need_i[kind] || nr < need_r[kind])
        return 0;
    if (kind == RCS_OUT_EL_SUM && nr != ni - 1)
        return 0;
    if (kind == RCS_OUT_ANGLE || kind == RCS_OUT_POINT_ACC) {
        for (int64_t j = 0; j < (kind == RCS_OUT_ANGLE ? 1 : 4); j++)
            if (ints[j] < 0 || ints[j] >= A->n)
                return 0;
        return kind == RCS_OUT_ANGLE || ints[4] == 0 || ints[4] == 1;
    }
    int64_t col = kind == RCS_OUT_ELEMENT ? ints[1] : ints[0];
    if (col < 0 || col >= RC_N_EL_OUT)
        return 0;
    for (int64_t j = kind == RCS_OUT_ELEMENT ? 0 : 1; j < (kind == RCS_OUT_ELEMENT ? 1 : ni); j++)
        if (ints[j] < 0 || ints[j] >= A->n_el)
            return 0;
    return 1;
}

double rcs_output_eval(const rc_model *A, int64_t kind, const int64_t *ints, int64_t ni,
                       const double *reals, const double *y, const double *u, const double *el,
                           int rate, double *dy, double *Qs, double *els)
{
    int64_t n = A->n;
    switch (kind) {
    case RCS_OUT_ELEMENT:
        return el[ints[0] * RC_N_EL_OUT + ints[1]];
    case RCS_OUT_EL_SUM: {
        double acc = 0.0;
        for (int64_t j = 1; j < ni; j++)
            acc += reals[j - 1] * el[ints[j] * RC_N_EL_OUT + ints[0]];
        return acc;
    }
    case RCS_OUT_SHARE: {
        double tot = 0.0;
        for (int64_t j = 2; j < ni; j++)
            tot += el[ints[j] * RC_N_EL_OUT + ints[0]];
        return tot != 0.0 ? reals[0] * el[ints[1] * RC_N_EL_OUT + ints[0]] / tot : 1.0;
    }
    case RCS_OUT_PEAK_SHARE: {
        double tot = 0.0, big = 0.0;
        for (int64_t j = 1; j < ni; j++) {
            double f = fabs(el[ints[j] * RC_N_EL_OUT + ints[0]]);
            tot += f;
            big = f > big ? f : big;
        }
        return tot > 0.0 ? big / (tot / (double)(ni - 1)) : 1.0;
    }
    case RCS_OUT_ANGLE: {
        /* as Python's float %: the result in [0, 2 pi), +0 for a multiple */
        double two_pi = 2.0 * RC_PI, r = fmod(y[ints[0]] + reals[0], two_pi);
        return r == 0.0 ? 0.0 : r < 0.0 ? r + two_pi : r;
    }
    case RCS_OUT_POINT_ACC: {
        int64_t ix = ints[0], iy = ints[1], rot = ints[2], f = ints[3], axis = ints[4];
        double R = reals[0], th = y[f], w = y[n + f], c = cos(th), s = sin(th);
        double x = y[ix], yy = y[iy], th_r = y[rot], w_r = y[n + rot];
        if (rate) {     /* the point's velocity: frame velocity + W x r, rotated to the fixed frame */
            double vx = y[n + ix] - w * yy, vy = y[n + iy] + w * x;
            return axis == 0 ? c * vx - s * vy - R * cos(th_r) * w_r : s * vx + c * vy - R * sin(th_r) * w_r;
        }
        rc_rhs(A, y, u, dy, Qs, els);
        const double *a = dy + n;
        double vx = y[n + ix], vy = y[n + iy];
        /* frame acceleration + Coriolis + centripetal, rotated to the fixed frame */
        double ax = a[ix] - 2 * w * vy - w * w * x, ay = a[iy] + 2 * w * vx - w * w * yy;
        double axf = c * ax - s * ay, ayf = s * ax + c * ay, al_r = a[rot];
        double cr = cos(th_r), sr = sin(th_r);
        return axis == 0 ? axf + R * (sr * w_r * w_r - cr * al_r) : ayf - R * (cr * w_r * w_r + sr * al_r);
    }
    }
    return NAN;
}

double rcs_output_value(const rc_model *A, int64_t kind, const int64_t *ints, int64_t ni,
                        const double *reals, int64_t nr, const double *y, const double *u,
                        const double *el, int rate)
{
    if (!rcs_output_fits(A, kind, ints, ni, nr))
        return NAN;
    double *dy = NULL, *Qs = NULL, *els = NULL;
    if (kind == RCS_OUT_POINT_ACC && !rate) {
        dy = malloc((size_t)(3 * A->n + 3) * sizeof(double));
        Qs = malloc((size_t)A->n * sizeof(double));
        els = malloc((size_t)(A->n_el * RC_N_EL_OUT + 1) * sizeof(double));
    }
    double v = (kind == RCS_OUT_POINT_ACC && !rate && !(dy && Qs && els)) ? NAN
        : rcs_output_eval(A, kind, ints, ni, reals, y, u, el, rate, dy, Qs, els);
    free(dy); free(Qs); free(els);
    return v;
}
