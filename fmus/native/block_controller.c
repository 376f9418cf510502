/* The Controller block: the sampled controller of fmus/Controller.py over the kernel's C controller
   (lr_controller_sample: the seven kinds, the drive limit, the observers, the estimator, the filter of
   nlc-kf and lq-kf).

   doStep(t, h) samples the inputs at t and runs every sample instant k Ts in [t, t + h); the
   outputs after it are u, d_hat of the last sample and the desired values at t + h. The
   resources hold one blob per kind (controller-KIND.blob: the feedforward tables, the Kalman
   gain, lq-kf's gain tables, computed by the build; each serves both measurements) and
   controller_built.txt, the parameters they were computed for. The choice of kind and
   measurement, the drive limit, the gains and the observers' time constants (nlc-kf's
   kf_load_tau among them) are applied here; any other change (the robot model, the trajectory,
   the sample time, the estimator's or nlc-kf's noise model, lq-kf's design: its lq_* weights,
   lq_kf_* and lq_design_mass_factor) needs a rebuild. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "block_variables.h"
#include "robot_blocks.h"

static const char *const KIND_NAMES[LR_KINDS] = {"ff", "fl", "nlc", "nlc-dob", "nlc-mdob", "nlc-kf",
                                                 "lq-kf"}; /* LR_KIND_* */
static const char *const MEASUREMENT_NAMES[2] = {"ideal", "sensors"};                     /* LR_MEAS_* */
static const char *const APPLIED[] = {"u_max", "observer_tau", "load_tau", "kf_load_tau", "fl_omega", "fl_zeta",
                                      NULL};

typedef struct {
    char *blob;  /* malloc'ed: block_read_resource's buffer, 8-byte aligned by malloc */
    double Ts, start_time;
    int nq;
    lr_controller ctl; /* keeps pointers into the blob; its member `state` is the FMU state */
} Controller;

size_t block_data_size(void) { return sizeof(Controller); }

void *block_state(void *data, size_t *bytes) {
    *bytes = lr_controller_state_bytes();
    return lr_controller_state_ptr(&((Controller *)data)->ctl);
}

void block_teardown(BlockContext *c) {
    Controller *k = c->data;
    free(k->blob);
    k->blob = NULL;
}

static int choice(const char *value, const char *const *names, int count) {
    int i;
    for (i = 0; i < count; i++)
        if (strcmp(value, names[i]) == 0) return i;
    return -1;
}

/* The matrix NAME_r_c (1-based) of the parameters: 0, or -1 when one is missing */
static int matrix(BlockContext *c, const char *name, int rows, int cols, double *out) {
    char variable[64];
    int r, k, vr;
    for (r = 0; r < rows; r++)
        for (k = 0; k < cols; k++) {
            snprintf(variable, sizeof variable, "%s_%d_%d", name, r + 1, k + 1);
            vr = block_find(variable);
            if (vr < 0) return block_fail(c, "controller: missing gain %s (for a %dx%d %s)", variable, rows, cols, name);
            out[r * cols + k] = c->value[vr];
        }
    return 0;
}

static int is_gain(const char *name) {
    return (name[0] == 'K' && (name[1] == 'P' || name[1] == 'D') && name[2] == '_') ||
           ((name[0] == 'H' || name[0] == 'P') && name[1] == '_');
}

int block_setup(BlockContext *c, double start_time) {
    Controller *k = c->data;
    const double *v = c->value;
    static const char *skip[BLOCK_NVARIABLES + 8];
    lr_controller_settings s;
    char resource[96];
    size_t size, n = 0;
    int i, code;
    k->start_time = start_time;
    for (i = 0; APPLIED[i]; i++) skip[n++] = APPLIED[i];
    for (i = 0; i < BLOCK_NVARIABLES; i++)
        if (is_gain(block_variables[i].name)) skip[n++] = block_variables[i].name;
    skip[n] = NULL;
    if (block_check_built(c, "controller_built.txt", NULL, skip) != 0) return block_fail(c, "Controller: %s", c->message);
    memset(&s, 0, sizeof s);
    s.kind = choice(c->text[block_variables[VR_controller].slot], KIND_NAMES, LR_KINDS);
    if (s.kind < 0)
        return block_fail(c, "unknown controller '%s' (choose from ff, fl, nlc, nlc-dob, nlc-mdob, nlc-kf, lq-kf)",
                          c->text[block_variables[VR_controller].slot]);
    s.measurement = choice(c->text[block_variables[VR_measurement].slot], MEASUREMENT_NAMES, 2);
    if (s.measurement < 0)
        return block_fail(c, "controller: unknown measurement '%s' (choose from ideal, sensors)",
                          c->text[block_variables[VR_measurement].slot]);
    s.u_max = v[VR_u_max];
    if (!(s.u_max > 0.0)) return block_fail(c, "controller: u_max must be positive");
    k->nq = 4 + (int)v[VR_n_modes];
    if (s.kind >= LR_KIND_NLC &&
        (matrix(c, "KP", k->nq, k->nq, s.KP) != 0 || matrix(c, "KD", k->nq, k->nq, s.KD) != 0))
        return -1;
    if (s.kind == LR_KIND_NLC_DOB && (matrix(c, "H", 2, 2, s.H) != 0 || matrix(c, "P", 2, 2, s.P) != 0)) return -1;
    s.observer_tau = v[VR_observer_tau];
    /* nlc-kf and lq-kf (its subclass): their own (control/nlc_kf.py); lq-kf's law does not read it */
    s.load_tau = s.kind >= LR_KIND_NLC_KF ? v[VR_kf_load_tau] : v[VR_load_tau];
    s.fl_omega = v[VR_fl_omega];
    s.fl_zeta = v[VR_fl_zeta];
    k->Ts = v[VR_sample_time];
    snprintf(resource, sizeof resource, "controller-%s.blob", KIND_NAMES[s.kind]);
    k->blob = block_read_resource(c, resource, &size);
    if (!k->blob) return -1;
    code = lr_controller_init(&k->ctl, &s, k->blob, size);
    if (code != 0) return block_fail(c, "Controller: %s (%s)", lr_error_text(code), resource);
    return 0;
}

static void desired(BlockContext *c, double t) {
    Controller *k = c->data;
    double d[3];
    lr_controller_desired(&k->ctl, t, d);
    c->value[VR_x_ee_d] = d[0];
    c->value[VR_y_ee_d] = d[1];
    c->value[VR_strain_d] = d[2];
}

/* before the first step: u = d_hat = 0 (the state at rest), the desired values at the start */
int block_start_outputs(BlockContext *c) {
    Controller *k = c->data;
    lr_controller_state *st = lr_controller_state_ptr(&k->ctl);
    c->value[VR_u1] = st->u[0];
    c->value[VR_u2] = st->u[1];
    c->value[VR_d_hat1] = st->d_hat[0];
    c->value[VR_d_hat2] = st->d_hat[1];
    desired(c, k->start_time);
    return 0;
}

int block_step(BlockContext *c, double t, double h) {
    Controller *k = c->data;
    const double Ts = k->Ts;
    /* sample instants k Ts in [t, t + h), with round-off slack on both ends (fmus/Controller.py) */
    const long first = (long)ceil(t / Ts - 1e-6), end = (long)ceil((t + h) / Ts - 1e-6);
    double q[LR_NQMAX], qd[LR_NQMAX], y[LR_NY], u[2], d_hat[2];
    long j;
    int code;
    if (first < end) {
        /* the inputs at t, from s1 on (q, q') and from enc_s1 on (the sensors): interface.py's order */
        memcpy(q, &c->value[VR_s1], sizeof(double) * k->nq);
        memcpy(qd, &c->value[VR_s1 + k->nq], sizeof(double) * k->nq);
        memcpy(y, &c->value[VR_enc_s1], sizeof y);
        for (j = first; j < end; j++) {
            code = lr_controller_sample(&k->ctl, j, j * Ts, NULL, y, q, qd, u, d_hat);
            if (code != 0) return block_fail(c, "Controller at t = %.6g s: %s", j * Ts, lr_error_text(code));
        }
        c->value[VR_u1] = u[0];
        c->value[VR_u2] = u[1];
        c->value[VR_d_hat1] = d_hat[0];
        c->value[VR_d_hat2] = d_hat[1];
    }
    desired(c, t + h);
    return 0;
}
