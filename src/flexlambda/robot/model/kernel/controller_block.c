/*
 * The sampled controller at one sample: what the reference row is, the law of
 * the kind, the hold correction, the drive limit, the anti-windup and the
 * observers' bookkeeping (control/controllers.py documents the laws; the
 * laws themselves are robot_kernel.c's).  The tables come ahead-computed in
 * the blob; the gains and limits are settings.
 */
#include <math.h>
#include <string.h>

#include "matvec.h"
#include "robot_blocks.h"

/* what lr_controller_sample takes for a sample instant: |t - k h| below this share of the grid step */
#define ON_SAMPLE 1e-9

static const double *section(const void *blob, size_t size, const char *name, int rows, int cols) {
    int r, c;
    const double *data = lr_blob_section(blob, size, name, &r, &c);
    if (!data || (rows >= 0 && r != rows) || (cols >= 0 && c != cols)) return NULL;
    return data;
}

static int section_rows(const void *blob, size_t size, const char *name) {
    int r = 0, c = 0;
    return lr_blob_section(blob, size, name, &r, &c) ? r : -1;
}

/* the 2 x 2 inverse; a diagonal matrix exactly 1 / entry, as LAPACK gives it */
static int inverse2(const double *A, double *out) {
    if (A[1] == 0.0 && A[2] == 0.0) {
        if (A[0] == 0.0 || A[3] == 0.0) return -1;
        out[0] = 1.0 / A[0]; out[1] = 0.0; out[2] = 0.0; out[3] = 1.0 / A[3];
        return 0;
    }
    const double det = A[0] * A[3] - A[1] * A[2];
    if (det == 0.0 || !isfinite(det)) return -1;
    out[0] = A[3] / det; out[1] = -A[1] / det; out[2] = -A[2] / det; out[3] = A[0] / det;
    return 0;
}

/* nlc-kf's filter from the kf_* sections (nlc-kf, lq-kf), its state the controller's, and the gauges for
 * ideal y; delay: the readings' delay in samples (the blob's meta) */
static int filter_init(lr_controller *c, const void *blob, size_t blob_size, int delay) {
    const int n = c->n, m = 2 + n, nx = 2 * m, nz = nx + 2 + n + 4;
    if (n > LR_KF_NMAX) return LR_E_SETTINGS;
    const double *K = section(blob, blob_size, "kf_gain", nz, LR_NY);
    const double *C = section(blob, blob_size, "kf_c", LR_NY, nx);
    const double *sine = section(blob, blob_size, "kf_sine", 4, 4);
    const double *gi = section(blob, blob_size, "kf_gauge_inv", n, 2);
    const double *map0 = section(blob, blob_size, "kf_map0", m, 2);
    c->gauges = section(blob, blob_size, "kf_gauges", 2, n);
    if (!K || !C || !sine || !gi || !map0 || !c->gauges) return LR_E_SECTION;
    int status = lr_kf_init(&c->kf, c->p, K, C, sine, gi, map0, n, c->h);
    if (!status) status = lr_kf_set_delay(&c->kf, delay);
    if (status) return status;
    if (section_rows(blob, blob_size, "kf_gain_rest") > 0) { /* nlc-kf on the sensors: its gain at rest */
        const double *K_rest = section(blob, blob_size, "kf_gain_rest", nz, LR_NY);
        if (!K_rest) return LR_E_SECTION;
        lr_kf_set_rest(&c->kf, K_rest);
    }
    c->kf.live = &c->state.kf; /* its state travels with the controller's */
    lr_kf_reset(&c->kf);
    return 0;
}

/* the kinds whose law is eq. (5) with the gains [K_P, K_D] (on the sensors: scheduled along the path) */
static int gained(int kind) {
    return kind == LR_KIND_NLC || kind == LR_KIND_NLC_DOB || kind == LR_KIND_NLC_MDOB || kind == LR_KIND_NLC_KF;
}

/* the kinds whose filter (nlc-kf's) reads the sensors in place of the state estimator */
static int filtered(int kind) { return kind == LR_KIND_NLC_KF || kind == LR_KIND_LQ_KF; }

int lr_controller_init(lr_controller *c, const lr_controller_settings *s, const void *blob, size_t blob_size) {
    int status = lr_blob_check(blob, blob_size);
    if (status) return status;
    memset(c, 0, sizeof *c);
    c->settings = *s;
    const double *meta = section(blob, blob_size, "meta", 1, LR_BLOB_META);
    if (!meta || meta[0] != 1.0) return LR_E_SECTION;
    const int n = (int)meta[2], nq = 4 + n;
    if (n < 1 || n > LR_NMAX) return LR_E_SECTION;
    if (s->kind < 0 || s->kind >= LR_KINDS || s->kind != (int)meta[1]) return LR_E_SETTINGS;
    if (s->measurement != LR_MEAS_IDEAL && s->measurement != LR_MEAS_SENSORS) return LR_E_SETTINGS;
    if (!(s->u_max > 0.0)) return LR_E_SETTINGS;
    c->n = n;
    c->nq = nq;
    c->h = meta[3];
    c->ahead = (int)meta[7];
    if (c->ahead < 0 || c->ahead > LR_DELAY_MAX || (c->ahead && s->measurement != LR_MEAS_SENSORS))
        return LR_E_SETTINGS;
    c->grid_t0 = meta[4];
    c->grid_dt = meta[5];
    if (!(c->h > 0.0) || !(c->grid_dt > 0.0)) return LR_E_SECTION;
    c->p = section(blob, blob_size, "model_p", 1, lr_nparam());
    c->rows = section_rows(blob, blob_size, "sample_rows");
    c->sample_rows = section(blob, blob_size, "sample_rows", -1, 3 * nq);
    c->holds = section_rows(blob, blob_size, "hold_means");
    c->hold_means = section(blob, blob_size, "hold_means", -1, 2);
    c->hold_corr = section(blob, blob_size, "hold_corr", c->holds, 2);
    c->path_rows = section(blob, blob_size, "path_rows", c->rows, 6);
    c->grid_size = section_rows(blob, blob_size, "desired");
    c->desired = section(blob, blob_size, "desired", -1, 3);
    c->trajectory = section(blob, blob_size, "trajectory", 1, 6);
    if (!c->p || (int)c->p[0] != n || !c->sample_rows || c->rows < 1 || !c->hold_means || c->holds < 1 ||
        !c->hold_corr || !c->path_rows || !c->desired || c->grid_size < 1 || !c->trajectory)
        return LR_E_SECTION;
    memcpy(c->gains, s->KP, sizeof(double) * nq * nq);
    memcpy(c->gains + nq * nq, s->KD, sizeof(double) * nq * nq);
    if (s->measurement == LR_MEAS_SENSORS && gained(s->kind)) { /* the gains' schedule towards the rest gains */
        c->rest_gains = section(blob, blob_size, "rest_gains", 2 * nq, nq);
        c->gain_blend = section(blob, blob_size, "gain_blend", c->rows, 1);
        if (!c->rest_gains || !c->gain_blend) return LR_E_SECTION;
    }
    const double h = c->h;
    double *obs = c->state.observer;
    switch (s->kind) {
    case LR_KIND_FL:
        c->kp = s->fl_omega * s->fl_omega;
        c->kd = 2.0 * s->fl_zeta * s->fl_omega;
        break;
    case LR_KIND_NLC_DOB: { /* [h H^-1, P, d_hat] */
        double Hi[4];
        if (inverse2(s->H, Hi)) return LR_E_SETTINGS;
        for (int i = 0; i < 4; ++i) { obs[i] = h * Hi[i]; obs[4 + i] = s->P[i]; }
        break;
    }
    case LR_KIND_NLC_MDOB: { /* [h, L, ...] and [h / load_tau, Kee^-1, d_load] */
        if (!(s->observer_tau >= h) || !(s->load_tau >= h)) return LR_E_SETTINGS;
        const double *kinv = section(blob, blob_size, "kee_inv", n, n);
        if (!kinv) return LR_E_SECTION;
        obs[0] = h;
        obs[1] = h / s->observer_tau;
        c->state.load[0] = h / s->load_tau;
        memcpy(c->state.load + 1, kinv, sizeof(double) * n * n);
        break;
    }
    case LR_KIND_NLC_KF: { /* [h / kf_load_tau, Kee^-1, d_load]; the filter and the gauges for ideal y */
        if (!(s->load_tau >= h)) return LR_E_SETTINGS;
        const double *kinv = section(blob, blob_size, "kee_inv", n, n);
        if (!kinv) return LR_E_SECTION;
        c->state.load[0] = h / s->load_tau;
        memcpy(c->state.load + 1, kinv, sizeof(double) * n * n);
        return filter_init(c, blob, blob_size, (int)meta[6]); /* its filter replaces the state estimator */
    }
    case LR_KIND_LQ_KF: { /* the law's tables, one row per sample; the filter and the gauges for ideal y */
        const int nx = 2 * (2 + n), nw = 2 + n + 4;
        c->lq_rows = section_rows(blob, blob_size, "lq_gains");
        c->lq_nw = nw;
        c->lq_gains = section(blob, blob_size, "lq_gains", c->lq_rows, 2 * (nx + 2 + nw));
        c->lq_x_ff = section(blob, blob_size, "lq_x_ff", c->lq_rows, nx);
        c->lq_u_ff = section(blob, blob_size, "lq_u_ff", c->lq_rows, 2);
        c->lq_w_ff = section(blob, blob_size, "lq_w_ff", c->lq_rows, nw);
        if (c->lq_rows < 1 || !c->lq_gains || !c->lq_x_ff || !c->lq_u_ff || !c->lq_w_ff) return LR_E_SECTION;
        return filter_init(c, blob, blob_size, (int)meta[6]); /* its filter replaces the state estimator */
    }
    default: /* ff, nlc: no constants of their own; a new kind sets up its own here */
        break;
    }
    if (s->measurement == LR_MEAS_SENSORS) {
        const int nx = 2 * (2 + n);
        const double *K = section(blob, blob_size, "est_gain", nx + 2, LR_NY);
        const double *C = section(blob, blob_size, "est_c", LR_NY, nx);
        const double *gi = section(blob, blob_size, "gauge_inv", n, 2);
        if (!K || !C || !gi) return LR_E_SECTION;
        status = lr_estimator_init(&c->estimator, c->p, K, C, gi, n, h, (int)meta[6]);
        if (status) return status;
        c->estimator.live = &c->state.estimator; /* its state travels with the controller's */
    }
    return 0;
}

/* min(max(v, -m), m) as Python's builtins take it (NaN passes through) */
static double limit(double v, double m) {
    if (-m > v) v = -m;
    if (m < v) v = m;
    return v;
}

void lr_trajectory_path(const double *tr, double t, double *out) {
    /* s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7 and its derivatives, by Horner, highest power first */
    double law[3] = {0.0, 0.0, 0.0}, coef[8] = {0, 0, 0, 0, 35, -84, 70, -20};
    const double x0 = tr[0], y0 = tr[1], x1 = tr[2], y1 = tr[3], T = tr[5], tau = (t - tr[4]) / T;
    if (tau >= 1.0) law[0] = 1.0;
    for (int k = 0; k < 3 && tau > 0.0 && tau < 1.0; ++k) {
        double acc = 0.0;
        for (int j = 7; j >= 0; --j) acc = acc * tau + coef[j];
        law[k] = acc;
        for (int j = 0; j < 7; ++j) coef[j] = coef[j + 1] * (j + 1);
        coef[7] = 0.0;
    }
    const double s = law[0], dx = x1 - x0, dy = y1 - y0;
    out[0] = (1.0 - s) * x0 + s * x1;
    out[1] = (1.0 - s) * y0 + s * y1;
    double scale = 1.0;
    for (int k = 1; k < 3; ++k) {
        scale /= T;
        out[2 * k] = law[k] * scale * dx;
        out[2 * k + 1] = law[k] * scale * dy;
    }
}

/* row k of a table of `rows` rows per sample, clamped to it (its first before, its last after) */
static long clamped_row(long k, long rows) { return k < 0 ? 0 : (k > rows - 1 ? rows - 1 : k); }

/* the reference row of sample k at t (ref, or the table's at a sample instant); NULL off the samples */
static const double *reference(const lr_controller *c, long k, double t, const double *ref, int *on_sample) {
    *on_sample = k >= 0 && fabs(t - (double)k * c->h) < ON_SAMPLE * c->grid_dt;
    if (ref) return ref;
    if (!*on_sample) return NULL;
    return c->sample_rows + clamped_row(k, c->rows) * 3 * c->nq;
}

/* the EE's [pos, vel, acc] at t: the table's row at a sample instant, else the path evaluated into off */
static const double *path_at(const lr_controller *c, long k, double t, int on_sample, double *off) {
    if (k >= 0 && k <= c->rows - 1 && on_sample) return c->path_rows + 6 * k;
    lr_trajectory_path(c->trajectory, t, off);
    return off;
}

/* the kinds whose law reads no reference row (ff: the hold means; lq-kf: its own tables) */
static int tableless(int kind) { return kind == LR_KIND_FF || kind == LR_KIND_LQ_KF; }

/* the law of the kind at x = [q, qd] (c->scratch), the command limited into the state */
static int law_step(lr_controller *c, long k, double t, const double *ref, int on_sample);

/* lq-kf: the tables' row of sample k, clamped to them (their last after the motion) */
static long lq_row(const lr_controller *c, long k) { return clamped_row(k, c->lq_rows); }

/* lq-kf: the change over the sample that ends at k of what the design's model takes for a
 * disturbance along the path (the lq_w_ff rows' [d, e]), which its filter predicts rather than
 * learns; NULL for the other kinds and before the first sample */
static const double *known_step(const lr_controller *c, long k, double *step) {
    if (c->settings.kind != LR_KIND_LQ_KF || k < 1) return NULL;
    const double *now = c->lq_w_ff + lq_row(c, k) * c->lq_nw, *before = c->lq_w_ff + lq_row(c, k - 1) * c->lq_nw;
    for (int i = 0; i < 2 + c->n; ++i) step[i] = now[i] - before[i];
    return step;
}

/* the gains' schedule's weight w_k at sample k (clamped to its rows); 0 without a schedule */
static double schedule_at(const lr_controller *c, long k) {
    return c->gain_blend ? c->gain_blend[clamped_row(k, c->rows)] : 0.0;
}

/* nlc-kf on the sensors: the share of its filter's rest gain at sample k, the gains' schedule's */
static double rest_share(const lr_controller *c, long k) { return c->kf.K_rest ? schedule_at(c, k) : 0.0; }

int lr_controller_sample(lr_controller *c, long k, double t, const double *ref, const double *y, const double *q,
                         const double *qd, double *u, double *d_hat) {
    const int nq = c->nq;
    int on_sample;
    if (c->ahead) { /* the command takes effect ahead samples from now: computed for then */
        k += c->ahead;
        t += c->ahead * c->h;
    }
    ref = reference(c, k, t, ref, &on_sample);
    if (!ref && !tableless(c->settings.kind)) return LR_E_OFF_SAMPLE; /* before any state moves */
    double *x = c->scratch;
    if (filtered(c->settings.kind)) { /* its filter reads the sensors, or their ideal values */
        double ideal[LR_NY];
        if (c->settings.measurement == LR_MEAS_IDEAL) {
            ideal[0] = q[0]; ideal[1] = q[1]; ideal[2] = qd[0]; ideal[3] = qd[1];
            lr_matvec(c->gauges, 2, c->n, q + 4, ideal + 4); /* the gauges' strain, numpy's gauges @ qe */
            y = ideal;
        }
        double step[2 + LR_KF_NMAX];
        const int err = lr_kf_estimate(&c->kf, y, c->state.u, known_step(c, k, step), rest_share(c, k), x, x + nq);
        if (err) return err;
    } else if (c->settings.measurement == LR_MEAS_SENSORS) {
        const int err = lr_estimator_estimate(&c->estimator, y, x, x + nq);
        if (err) return err;
    } else {
        memcpy(x, q, sizeof(double) * nq);
        memcpy(x + nq, qd, sizeof(double) * nq);
    }
    const int err = law_step(c, k, t, ref, on_sample);
    if (err) return err;
    if (c->settings.measurement == LR_MEAS_SENSORS && !filtered(c->settings.kind))
        lr_estimator_commit(&c->estimator, c->state.u);
    u[0] = c->state.u[0];
    u[1] = c->state.u[1];
    if (d_hat) { d_hat[0] = c->state.d_hat[0]; d_hat[1] = c->state.d_hat[1]; }
    return 0;
}

int lr_controller_update(lr_controller *c, long k, double t, const double *ref, const double *q, const double *qd,
                         double *u, double *d_hat) {
    const int nq = c->nq;
    int on_sample;
    if (c->ahead) { /* as lr_controller_sample: the law of the instant the command takes effect */
        k += c->ahead;
        t += c->ahead * c->h;
    }
    ref = reference(c, k, t, ref, &on_sample);
    if (!ref && !tableless(c->settings.kind)) return LR_E_OFF_SAMPLE;
    memcpy(c->scratch, q, sizeof(double) * nq);
    memcpy(c->scratch + nq, qd, sizeof(double) * nq);
    const int err = law_step(c, k, t, ref, on_sample);
    if (err) return err;
    u[0] = c->state.u[0];
    u[1] = c->state.u[1];
    if (d_hat) { d_hat[0] = c->state.d_hat[0]; d_hat[1] = c->state.d_hat[1]; }
    return 0;
}

/* [K_P, K_D] of sample k: the settings' where no schedule blends them (ideal measurement, w_k = 0) */
static const double *gains_at(lr_controller *c, long k) {
    const double w = schedule_at(c, k);
    if (w == 0.0) return c->gains;
    lr_blend(c->gains, c->rest_gains, w, 2 * c->nq * c->nq, c->blended);
    return c->blended;
}

static int law_step(lr_controller *c, long k, double t, const double *ref, int on_sample) {
    const int nq = c->nq, kind = c->settings.kind;
    const double m = c->settings.u_max;
    lr_controller_state *st = &c->state;
    const double *x = c->scratch;
    const double *hold = (k >= 0 && k < c->holds) ? c->hold_corr + 2 * k : NULL;
    const double h1 = hold ? hold[0] : 0.0, h2 = hold ? hold[1] : 0.0;
    const double *gains = gains_at(c, k); /* eq. (5)'s kinds: on the sensors, scheduled */
    double law[8], u1, u2;
    switch (kind) {
    case LR_KIND_FF: {
        const double *mean = c->hold_means + 2 * (k < c->holds - 1 ? (k < 0 ? 0 : k) : c->holds - 1);
        st->u[0] = limit(mean[0], m);
        st->u[1] = limit(mean[1], m);
        break;
    }
    case LR_KIND_FL:
        if (lr_fl_law(c->p, x, ref, c->kp, c->kd, law)) return LR_E_MODEL;
        st->u[0] = limit(law[0] + h1, m);
        st->u[1] = limit(law[1] + h2, m);
        break;
    case LR_KIND_NLC:
        if (lr_nlc_law(c->p, x, ref, gains, NULL, law)) return LR_E_MODEL;
        st->u[0] = limit(law[0] + h1, m);
        st->u[1] = limit(law[1] + h2, m);
        break;
    case LR_KIND_NLC_DOB: {
        /* u = law - d_hat, then the kernel advances d_hat (eq. 15) over the sample that starts now */
        double *d = st->observer + 8;
        const double before[2] = {d[0], d[1]};
        if (lr_nlc_dob_law(c->p, x, ref, gains, st->observer, law)) return LR_E_MODEL;
        u1 = law[0] + h1;
        u2 = law[1] + h2;
        st->u[0] = limit(u1, m);
        st->u[1] = limit(u2, m);
        /* anti-windup (conditional integration): a drive at its limit keeps its estimate where it
         * was if the advance would drive the command (law - d_hat) further into it */
        const double ui[2] = {u1, u2};
        for (int i = 0; i < 2; ++i)
            if ((ui[i] > m && d[i] < before[i]) || (ui[i] < -m && d[i] > before[i])) d[i] = before[i];
        st->d_hat[0] = law[2];
        st->d_hat[1] = law[3];
        break;
    }
    case LR_KIND_NLC_MDOB: {
        const int n = c->n, mm = 2 + n;
        double *obs = st->observer;
        double *est = obs + 4 + 2 * nq + mm, *Q = est + mm;
        if (st->has_last && k > 0) { /* correct with this measurement, the held command in the model */
            obs[2] = st->u[0];
            obs[3] = st->u[1];
            if (lr_momentum_correct(c->p, x, obs)) return LR_E_MODEL;
        }
        double path_off[6];
        const double *path = path_at(c, k, t, on_sample, path_off);
        /* the desired state re-solved for the filtered load, then the law with the estimate as a known force */
        if (lr_load_reference(c->p, ref, path, st->load, est, c->ref_row)) return LR_E_MODEL;
        if (lr_nlc_law(c->p, x, c->ref_row, gains, Q, law)) return LR_E_MODEL;
        /* the observer commits the applied (limited) force, so a saturated drive does not wind it up */
        st->u[0] = limit(law[0] + h1, m);
        st->u[1] = limit(law[1] + h2, m);
        st->d_hat[0] = est[0];
        st->d_hat[1] = est[1];
        obs[2] = st->u[0];
        obs[3] = st->u[1];
        if (lr_momentum_commit(c->p, x, obs)) return LR_E_MODEL;
        st->has_last = 1;
        break;
    }
    case LR_KIND_NLC_KF: {
        /* nlc-mdob's law on the filter's estimate: the desired state re-solved for the modal load e
         * (low-passed in st->load), the law with the known force [d_load + d, e part] + (J T)^T s */
        const int n = c->n, mm = 2 + n;
        const double *w = st->kf.z + 2 * mm, *sine = w + mm, *map = st->kf.map;
        double load[2 + LR_NMAX] = {0.0}, Q[LR_NQMAX] = {0.0}, path_off[6];
        memcpy(load + 2, w + 2, sizeof(double) * n);
        const double *path = path_at(c, k, t, on_sample, path_off);
        if (lr_load_reference(c->p, ref, path, st->load, load, c->ref_row)) return LR_E_MODEL;
        const double *d_load = st->load + 1 + n * n;
        for (int i = 0; i < mm; ++i) {
            double known = d_load[i];
            if (i < 2) known += w[i];
            known += map[2 * i] * sine[0] + map[2 * i + 1] * sine[1]; /* numpy's map @ s: plain sums */
            Q[i < 2 ? i : i + 2] = known;
        }
        if (lr_nlc_law(c->p, x, c->ref_row, gains, Q, law)) return LR_E_MODEL;
        st->u[0] = limit(law[0] + h1, m);
        st->u[1] = limit(law[1] + h2, m);
        st->d_hat[0] = w[0];
        st->d_hat[1] = w[1];
        break;
    }
    case LR_KIND_LQ_KF: {
        /* the LQ law (tracking_law.c) with the tables' row of sample k (clamped to them, as
         * control/lq_kf.py's law), on the independent state [s, qe, s', qe'] of x, the filter's
         * disturbance w and the force applied over the last sample */
        const int n = c->n, mm = 2 + n, nx = 2 * mm, nw = c->lq_nw;
        const long r = lq_row(c, k), before = r > 0 ? r - 1 : 0;
        const double *qd = x + nq, *w = st->kf.z + nx;
        double xi[LR_NXMAX], u_last[2] = {st->u[0], st->u[1]};
        xi[0] = x[0]; xi[1] = x[1]; xi[mm] = qd[0]; xi[mm + 1] = qd[1];
        memcpy(xi + 2, x + 4, sizeof(double) * n);
        memcpy(xi + mm + 2, qd + 4, sizeof(double) * n);
        if (lr_tracking_law(nx, nw, c->lq_gains + r * 2 * (nx + 2 + nw), c->lq_x_ff + r * nx, c->lq_u_ff + 2 * r,
                            c->lq_u_ff + 2 * before, c->lq_w_ff + r * nw, xi, u_last, w, m, st->u))
            return LR_E_SETTINGS;
        st->d_hat[0] = w[0];
        st->d_hat[1] = w[1];
        break;
    }
    default: /* a new kind: its law on (x, ref), then st->u limited, as above */
        return LR_E_SETTINGS;
    }
    return 0;
}

/* Python's round(): half to even */
static long round_even(double x) { return (long)nearbyint(x); }

void lr_controller_desired(const lr_controller *c, double t, double *out) {
    const double x = (t - c->grid_t0) / c->grid_dt;
    const long k = round_even(x), last = c->grid_size - 1;
    if (k >= last) { memcpy(out, c->desired + 3 * last, sizeof(double) * 3); return; }
    if (k >= 0 && fabs(x - (double)k) < 1e-9) { memcpy(out, c->desired + 3 * k, sizeof(double) * 3); return; }
    double path[6];
    lr_trajectory_path(c->trajectory, t, path);
    out[0] = path[0];
    out[1] = path[1];
    out[2] = c->desired[3 * (k < 0 ? 0 : k) + 2]; /* the nearest grid point's strain */
}

size_t lr_controller_size(void) { return sizeof(lr_controller); }
size_t lr_controller_settings_size(void) { return sizeof(lr_controller_settings); }
size_t lr_sensor_settings_size(void) { return sizeof(lr_sensor_settings); }
size_t lr_load_settings_size(void) { return sizeof(lr_load_settings); }
size_t lr_controller_state_bytes(void) { return sizeof(lr_controller_state); }
void *lr_controller_state_ptr(lr_controller *c) { return &c->state; }
lr_estimator *lr_controller_estimator(lr_controller *c) { return &c->estimator; }
lr_kf *lr_controller_kf(lr_controller *c) { return &c->kf; }
