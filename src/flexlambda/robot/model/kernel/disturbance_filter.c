/*
 * nlc-kf's filter at one sample (control/nlc_kf.py is its Python face; the design, K, is
 * control/disturbance_model.py; docs/control.md §8 derives it).  z = [x, d, e, s, s'/omega]:
 *
 *     z^- = [Phi(x; u + d - cart part of f_e, f_e), d, e, R(omega h) [s, s'/omega]]
 *     z   = z^- + K (y - C x^-),   x^- = z^-[0:nx]
 *
 * Phi one RK4 step of the plant (lr_plant_step), f_e the EE force that applies e and the sine
 * (lr_kf_applied), then (J T)^T at the new estimate for the next sample (lr_kf_map).  The
 * products are summed in the orders numpy took for the statements this replaces (each
 * comment names it), so that the C filter gives their numbers to the bit.
 */
#include <math.h>
#include <string.h>

#include "matvec.h"
#include "robot_blocks.h"

#define KF_NZMAX 64
#define KF_NYMAX 16

/* z += K (y - C z[0:nx]), plain sums */
static void correct(int nz, int ny, int nx, const double *C, const double *K, const double *y, double *z) {
    double innov[KF_NYMAX];
    for (int r = 0; r < ny; ++r) {
        double s = y[r];
        for (int c = 0; c < nx; ++c) s -= C[r * nx + c] * z[c];
        innov[r] = s;
    }
    for (int r = 0; r < nz; ++r) {
        double s = 0.0;
        for (int c = 0; c < ny; ++c) s += K[r * ny + c] * innov[c];
        z[r] += s;
    }
}

/* filter = [nz, ny, nx, C (ny x nx), K (nz x ny)], row-major; 0, or -1 for sizes it cannot hold */
int lr_kf_correct(const double *filter, const double *y, double *z) {
    const int nz = (int)filter[0], ny = (int)filter[1], nx = (int)filter[2];
    if (nz > KF_NZMAX || ny > KF_NYMAX || nx < 1 || nx > nz || ny < 1) return -1;
    const double *C = filter + 3;
    correct(nz, ny, nx, C, C + ny * nx, y, z);
    return 0;
}

int lr_kf_map(const double *p, const double *q, double *map) {
    const int n = (int)p[0], nq = 4 + n, m = 2 + n;
    double zero[LR_NQMAX] = {0.0}, J[2 * LR_NQMAX], C[2 * LR_NQMAX], T[LR_NQMAX * (2 + LR_NMAX)];
    if (n < 1 || n > LR_KF_NMAX) return LR_E_SETTINGS;
    lr_ee(p, q, zero, NULL, J, NULL);
    lr_constraint(p, q, zero, NULL, C, NULL);
    /* T = dq/dp: identity rows for s and qe, the angles' rows lr_angle_rows' (MomentumObserver.coordinate_map) */
    memset(T, 0, sizeof(double) * nq * m);
    for (int j = 0; j < m; ++j) T[(j < 2 ? j : j + 2) * m + j] = 1.0; /* p's coordinate j in q */
    lr_angle_rows(C, nq, T + 2 * m); /* rows 2 and 3 of T, row-major */
    /* (J T)^T: J @ T's order, each entry an FMA chain over q in turn */
    for (int r = 0; r < 2; ++r)
        for (int j = 0; j < m; ++j) {
            double s = 0.0;
            for (int k = 0; k < nq; ++k) s = fma(J[r * nq + k], T[k * m + j], s);
            map[2 * j + r] = s;
        }
    return 0;
}

int lr_kf_applied(int n, const double *map, const double *w, const double *u, double *F, double *f) {
    const double *A = map + 4, *e = w + 2, *s = w + 2 + n; /* A: the modal rows of (J T)^T, n x 2 */
    double x[LR_KF_NMAX];
    if (n < 1 || n > LR_KF_NMAX) return LR_E_SETTINGS;
    /* x = (A A^T)^-1 e, then f = A^T x + s: the EE force of least norm with modal part e */
    if (n == 1) {
        const double g = A[0] * A[0] + A[1] * A[1];
        if (g == 0.0) return LR_E_MODEL;
        x[0] = e[0] / g;
        f[0] = A[0] * x[0] + s[0];
        f[1] = A[1] * x[0] + s[1];
    } else { /* n = 2: Cramer's rule on the 2 x 2 Gram matrix */
        const double g00 = A[0] * A[0] + A[1] * A[1], g01 = A[0] * A[2] + A[1] * A[3],
                     g11 = A[2] * A[2] + A[3] * A[3], det = g00 * g11 - g01 * g01;
        if (det == 0.0 || !isfinite(det)) return LR_E_MODEL;
        x[0] = (g11 * e[0] - g01 * e[1]) / det;
        x[1] = (g00 * e[1] - g01 * e[0]) / det;
        for (int i = 0; i < 2; ++i) f[i] = fma(A[i], x[0], A[2 + i] * x[1]) + s[i];
    }
    /* the cart forces less f's cart part (J T)^T[:2] (f - s), in the order of numpy's column-wise
     * product of that transposed view: plain sums */
    const double v0 = f[0] - s[0], v1 = f[1] - s[1];
    for (int r = 0; r < 2; ++r) F[r] = u[r] + w[r] - (map[2 * r] * v0 + map[2 * r + 1] * v1);
    return 0;
}

int lr_kf_init(lr_kf *k, const double *p, const double *K, const double *C, const double *sine,
               const double *gauge_inv, const double *map0, int n, double h) {
    if (n < 1 || n > LR_KF_NMAX || !(h > 0.0)) return LR_E_SETTINGS;
    memset(k, 0, sizeof *k);
    k->p = p;
    k->K = K;
    k->C = C;
    k->sine = sine;
    k->gauge_inv = gauge_inv;
    k->map0 = map0;
    k->n = n;
    k->nx = 2 * (2 + n);
    k->nz = k->nx + 2 + n + 4;
    k->h = h;
    k->live = &k->state;
    lr_kf_reset(k);
    return 0;
}

void lr_kf_set_rest(lr_kf *k, const double *K_rest) { k->K_rest = K_rest; }

int lr_kf_set_delay(lr_kf *k, int delay) {
    if (delay < 0 || delay > LR_DELAY_MAX) return LR_E_SETTINGS;
    k->delay = delay;
    return 0;
}

void lr_kf_reset(lr_kf *k) {
    lr_kf_state *s = k->live;
    memset(s, 0, sizeof *s);
    memcpy(s->map, k->map0, sizeof(double) * 2 * (2 + k->n));
    memcpy(s->map_meas, k->map0, sizeof(double) * 2 * (2 + k->n));
}

/* z over one sample under the drive force u with map (J T)^T of its last estimate: the plant's
 * RK4 step under u + the disturbance, the oscillator advanced, w_step (or NULL) added to [d, e] */
static int predict(const lr_kf *k, double *z, const double *map, const double *u, const double *w_step) {
    const int n = k->n;
    double *w = z + k->nx, F[2], f[2], sine[4];
    int err = lr_kf_applied(n, map, w, u, F, f);
    if (err) return err;
    if (lr_plant_step(k->p, z, F, f, k->h, 1)) return LR_E_MODEL;
    lr_matvec(k->sine, 4, 4, w + 2 + n, sine);
    memcpy(w + 2 + n, sine, sizeof sine);
    if (w_step)
        for (int i = 0; i < 2 + n; ++i) w[i] += w_step[i];
    return 0;
}

/* the correction's gain: K, blended into K_rest by its share rest (into out) */
static const double *gain(const lr_kf *k, double rest, double *out) {
    if (!k->K_rest || rest == 0.0) return k->K;
    lr_blend(k->K, k->K_rest, rest, k->nz * LR_NY, out); /* at rest: the gain of the slower modal load */
    return out;
}

/* With a delay of d samples the reading is the state at t_k - d h: the estimate at its instant
 * (z_meas, map_meas) is predicted over the sample with the force applied then and corrected, then
 * predicted to the present through the d forces applied since. Without one z_meas is z itself. */
int lr_kf_estimate(lr_kf *k, const double *y, const double *u_last, const double *w_step, double rest,
                   double *q, double *qd) {
    lr_kf_state *st = k->live;
    const int n = k->n, nz = k->nz, d = k->delay, m = 2 + n;
    double *z = d ? st->z_meas : st->z, *map = d ? st->map_meas : st->map;
    int err;
    if (!st->started) {
        lr_first_reading(y, k->gauge_inv, n, z, nz);
        st->started = 1;
    } else {
        if (d) { /* what acted since the reading's instant, oldest first */
            memmove(st->inputs[0], st->inputs[1], sizeof(double) * 2 * d);
            memmove(st->steps[0], st->steps[1], sizeof(double) * (2 + LR_KF_NMAX) * d);
            memcpy(st->inputs[d], u_last, sizeof(double) * 2);
            for (int i = 0; i < m; ++i) st->steps[d][i] = w_step ? w_step[i] : 0.0;
        }
        double blended[LR_KF_NZMAX * LR_NY];
        if ((err = predict(k, z, map, d ? st->inputs[0] : u_last, d ? st->steps[0] : w_step))) return err;
        correct(nz, LR_NY, k->nx, k->C, gain(k, rest, blended), y, z);
    }
    if (lr_expand(k->p, z, q, qd)) return LR_E_MODEL;
    if ((err = lr_kf_map(k->p, q, map))) return err;
    if (!d) return 0;
    memcpy(st->z, z, sizeof(double) * nz);
    memcpy(st->map, map, sizeof(double) * 2 * m);
    for (int j = 1; j <= d; ++j) {
        if ((err = predict(k, st->z, st->map, st->inputs[j], st->steps[j]))) return err;
        if (lr_expand(k->p, st->z, q, qd)) return LR_E_MODEL;
        if ((err = lr_kf_map(k->p, q, st->map))) return err;
    }
    return 0;
}

size_t lr_kf_size(void) { return sizeof(lr_kf); }
size_t lr_kf_state_bytes(void) { return sizeof(lr_kf_state); }
void *lr_kf_state_ptr(lr_kf *k) { return k->live; }
