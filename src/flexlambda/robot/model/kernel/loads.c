/*
 * The EE load of eq. (19)-(20): f_ee(tau) = dir (A_sin sin(omega tau) + A_step g(tau)),
 * tau = t - t_m, zero before the motion start (model/loads.py documents it).
 * The plant FMU's load, the EE load FMU and the monolithic reference call these.
 */
#include <math.h>

#include "robot_blocks.h"

static double magnitude(const lr_load_settings *p, double t) {
    const double tau = t - p->t_m;
    if (!p->enabled || tau < 0.0) return 0.0;
    /* the window edges compared on the simulation's axis: t = t_m + t_on is then exactly on it */
    const double window = (p->t_m + p->t_on <= t && t <= p->t_m + p->t_off) ? p->A_step : 0.0;
    return p->A_sin * sin(p->omega * tau) + window;
}

void lr_load_force(const lr_load_settings *p, double t, double *f) {
    const double m = magnitude(p, t);
    f[0] = p->dir_x * m;
    f[1] = p->dir_y * m;
}

/* The held force with the impulse of the true one over [t, t + h]: the sine
 * integrates to a product of sines (accurate for h << 1 / omega), the window
 * contributes its overlap with the step. */
int lr_load_mean(const lr_load_settings *p, double t, double h, double *f) {
    if (h < 0.0) return LR_E_SETTINGS;
    if (h == 0.0) {
        lr_load_force(p, t, f);
        return 0;
    }
    f[0] = f[1] = 0.0;
    if (!p->enabled) return 0;
    const double tau = t - p->t_m;
    const double lo = 0.0 > tau ? 0.0 : tau, hi = tau + h;
    if (hi <= lo) return 0;
    const double w = p->omega;
    const double sine = w == 0.0 ? 0.0 : 2.0 * sin(0.5 * w * (lo + hi)) * sin(0.5 * w * (hi - lo)) / w;
    double overlap = (p->t_off < hi ? p->t_off : hi) - (p->t_on > lo ? p->t_on : lo);
    if (!(overlap > 0.0)) overlap = 0.0;
    const double m = (p->A_sin * sine + p->A_step * overlap) / h;
    f[0] = p->dir_x * m;
    f[1] = p->dir_y * m;
    return 0;
}
