/*
 * The state estimator's per-sample part: a Kalman filter with a constant gain
 * on z = [x, d] (x the plant's independent state, d a force on each cart),
 * the nonlinear plant stepper as its predictor, and a predictor through the
 * measurement delay (control/estimators.py documents it and designs K).
 */
#include <string.h>

#include "matvec.h"
#include "robot_blocks.h"

int lr_estimator_init(lr_estimator *e, const double *p, const double *K, const double *C, const double *gauge_inv,
                      int n, double h, int delay_samples) {
    if (n < 1 || n > LR_NMAX || !(h > 0.0) || delay_samples < 0 || delay_samples > LR_DELAY_MAX)
        return LR_E_SETTINGS;
    memset(e, 0, sizeof *e);
    e->p = p;
    e->K = K;
    e->C = C;
    e->gauge_inv = gauge_inv;
    e->n = n;
    e->nx = 2 * (2 + n);
    e->h = h;
    e->delay = delay_samples;
    e->live = &e->state;
    return 0;
}

void lr_first_reading(const double *y, const double *gauge_inv, int n, double *z, int nz) {
    const int m = 2 + n;
    memset(z, 0, sizeof(double) * nz);
    z[0] = y[0]; z[1] = y[1];
    z[m] = y[2]; z[m + 1] = y[3];
    lr_matvec(gauge_inv, n, 2, y + 4, z + 2);
}

/* z advanced over one sample under the drive force u, d held: one RK4 step of the plant */
static int predict(const lr_estimator *e, double *z, const double *u) {
    const int nx = e->nx;
    const double F[2] = {u[0] + z[nx], u[1] + z[nx + 1]}, fee[2] = {0.0, 0.0};
    return lr_plant_step(e->p, z, F, fee, e->h, 1) ? LR_E_MODEL : 0;
}

int lr_estimator_estimate(lr_estimator *e, const double *y, double *q, double *qd) {
    lr_estimator_state *s = e->live;
    const int n = e->n, nx = e->nx, nz = nx + 2;
    double z[LR_NZMAX];
    if (!s->has_z) {
        lr_first_reading(y, e->gauge_inv, n, z, LR_NZMAX);
    } else {
        memcpy(z, s->z, sizeof(double) * nz);
        int err = predict(e, z, s->inputs[0]);
        if (err) return err;
        double innov[LR_NY], gain[LR_NZMAX];
        lr_matvec(e->C, LR_NY, nx, z, innov);
        for (int r = 0; r < LR_NY; ++r) innov[r] = y[r] - innov[r];
        lr_matvec(e->K, nz, LR_NY, innov, gain);
        for (int i = 0; i < nz; ++i) z[i] += gain[i];
    }
    memcpy(s->z, z, sizeof(double) * nz);
    s->has_z = 1;
    for (int k = 1; k <= e->delay; ++k) { /* through the forces applied since the measurement */
        int err = predict(e, z, s->inputs[k]);
        if (err) return err;
    }
    if (lr_expand(e->p, z, s->q_hat, s->qd_hat)) return LR_E_MODEL;
    memcpy(q, s->q_hat, sizeof(double) * (4 + n));
    memcpy(qd, s->qd_hat, sizeof(double) * (4 + n));
    return 0;
}

void lr_estimator_commit(lr_estimator *e, const double *u) {
    lr_estimator_state *s = e->live;
    memmove(s->inputs[0], s->inputs[1], sizeof(double) * 2 * e->delay);
    s->inputs[e->delay][0] = u[0];
    s->inputs[e->delay][1] = u[1];
}

size_t lr_estimator_size(void) { return sizeof(lr_estimator); }
size_t lr_estimator_state_bytes(void) { return sizeof(lr_estimator_state); }
void *lr_estimator_state_ptr(lr_estimator *e) { return e->live; }
