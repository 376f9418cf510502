/*
 * robot_blocks.h: the robot's blocks as plain C99 + libm, on top of the
 * model kernel (robot_kernel.c).
 *
 * What runs at every sample or step lives here, once: the controller
 * (controller_block.c: all kinds, the drive limit, the anti-windup, the
 * observers), the state estimator (estimator.c: the Kalman filter's
 * predict / correct / delay), nlc-kf's filter of the state and the
 * disturbance (disturbance_filter.c), the sensor model (sensors.c: quantization,
 * counter-based noise, delay line) and the EE load of eq. (19)-(20)
 * (loads.c).  The Python FMUs, the monolithic reference and the native FMUs
 * all call these functions.  What needs design work (the feedforward BVP,
 * the Kalman gain, the FE modes) is computed ahead in Python and handed over
 * in one serialized form, the blob (below); what needs no Python to apply
 * is a setting (lr_controller_settings, lr_sensor_settings, lr_load_settings).
 *
 * Memory: every block is a struct the caller allocates (sizeof, or
 * lr_*_size() from ctypes) and does not move or copy after init; nothing here
 * allocates.  Each block's mutable
 * state is one member `state` of plain doubles and integers without pointers:
 * FMI get/set/serialize state is memcpy of lr_*_state_bytes() bytes at
 * lr_*_state(block).  A controller keeps pointers into its blob: the blob
 * must outlive it and stay where it is.
 *
 * Errors: 0 is success; the negative LR_E_* codes below say what failed
 * (lr_error_text gives one line).
 */
#ifndef ROBOT_BLOCKS_H
#define ROBOT_BLOCKS_H

#include <stddef.h>
#include <stdint.h>

#define LR_NMAX 8                   /* elastic modes at most (robot_kernel.c NMAX) */
#define LR_NQMAX (4 + LR_NMAX)      /* full coordinates q = [s1, s2, alpha1, alpha2, qe] */
#define LR_NXMAX (2 * (2 + LR_NMAX)) /* the plant's independent state x = [s1, s2, qe, s1', s2', qe'] */
#define LR_NZMAX (LR_NXMAX + 2)     /* the estimator's state z = [x, d] */
#define LR_NY 6                     /* sensor channels enc_s1, enc_s2, enc_v1, enc_v2, gauge1, gauge2 */
#define LR_DELAY_MAX 16             /* the estimator's measurement delay, samples at most */
#define LR_SENSOR_HISTORY 256       /* the sensors' delay line, readings at most */

/* error codes */
#define LR_OK 0
#define LR_E_BLOB -101      /* not a blob (magic, version, sizes) */
#define LR_E_SECTION -102   /* a section the settings need is missing or has the wrong shape */
#define LR_E_SETTINGS -103  /* a setting out of range (kind, measurement, u_max, tau, ...) */
#define LR_E_OFF_SAMPLE -104 /* lr_controller_sample at t != k h without a reference row */
#define LR_E_MODEL -105     /* the model could not be evaluated (singular, cannot assemble) */
#define LR_E_HISTORY -106   /* the sensors' delay line is full */
#define LR_E_ALIGN -107     /* the blob is not 8-byte aligned */

const char *lr_error_text(int code);

/* ---- the model kernel (robot_kernel.c), declared for C callers --------- */
/* p is the model vector (the blob's "model_p"); see robot_kernel.c. */
int lr_nparam(void);
int lr_nmax(void);
int lr_expand(const double *p, const double *x, double *q, double *qd);
int lr_plant_step(const double *p, double *x, const double *F, const double *fee, double h, int nsub);
int lr_plant_outputs(const double *p, const double *x, double *q, double *qd, double *ree, double *strain);
int lr_ee(const double *p, const double *q, const double *qd, double *r, double *J, double *Jd_qd);
int lr_constraint(const double *p, const double *q, const double *qd, double *c, double *C, double *gamma);
/* The angle rows of T = dq/dp (C T = 0, T's other rows the identity on p = [s1, s2, qe]) from the
 * constraint Jacobian C (2 x nq): Ta (2 x (nq - 2), row-major) = -C_alpha^-1 C[:, p] by Cramer's rule;
 * -1 where C_alpha is singular (Ta then holds the quotients as computed). */
int lr_angle_rows(const double *C, int nq, double *Ta);
int lr_nlc_law(const double *p, const double *x, const double *ref, const double *gains, const double *Q,
               double *out);
int lr_fl_law(const double *p, const double *x, const double *ref, double kp, double kd, double *u);
int lr_nlc_dob_law(const double *p, const double *x, const double *ref, const double *gains, double *observer,
                   double *out);
int lr_momentum_correct(const double *p, const double *x, double *observer);
int lr_momentum_commit(const double *p, const double *x, double *observer);
int lr_load_reference(const double *p, const double *ref, const double *path, double *load, const double *d_hat,
                      double *out);
/* lq-kf's law, tracking_law.c: u = sat(u_ff + K [x - x_ff; u_last - u_ff_last; w - w_ff]) */
int lr_tracking_law(int nx, int nw, const double *K, const double *x_ff, const double *u_ff,
                    const double *u_ff_last, const double *w_ff, const double *x, const double *u_last,
                    const double *w, double u_max, double *u);

/* ======================================================================
 * The blob: the ahead-computed data, one little-endian binary file.
 *
 *   offset 0   char     magic[8]   "LRBLOB1\0"
 *          8   uint32   version    LR_BLOB_VERSION
 *         12   uint32   count      number of sections
 *         16   sections, one after the other, each:
 *              char     name[16]   NUL-padded ASCII
 *              uint32   rows
 *              uint32   cols
 *              double   data[rows * cols]   row-major IEEE-754 binary64
 *
 * Every header is a multiple of 8 bytes, so in a blob that starts 8-byte
 * aligned (malloc, a numpy array) every section's data is aligned.  Unknown
 * sections are skipped (a reader of this version reads a newer blob's known
 * sections).  The Python writer is flexlambda.robot.control.blob; a
 * controller's blob is build_controller(params).block.blob (a blob built with
 * measurement = sensors carries the estimator's sections and serves both modes).
 *
 * Sections (nq = 4 + n, m = 2 + n, nx = 2 m; R sample rows, S hold rows,
 * G desired rows):
 *   "meta"         1 x 8  [version of the content (1), kind (LR_KIND_*), n, h [s],
 *                          grid t0 [s], grid dt [s], delay_samples, 0]
 *                          kind: the controller the tables are for (fl takes the
 *                          rigid feedforward, the others the flexible one);
 *                          h: the sample time the tables are sampled with;
 *                          grid: the flexible feedforward's time grid (desired);
 *                          delay_samples: the estimator's measurement delay.
 *   "model_p"      1 x lr_nparam()  the kernel's model vector p (robot_kernel.c)
 *   "sample_rows"  R x 3nq  [q_d, qd_d, qdd_d] at t = k h, k = 0..R-2; the last row
 *                          is the table's end (held beyond)
 *   "hold_means"   S x 2  the mean of u_ff over [k h, (k+1) h) (the ff command)
 *   "hold_corr"    S x 2  hold_means - u_ff(k h): what the laws add (0 beyond S)
 *   "path_rows"    R x 6  the EE's [pos, vel, acc] at t = k h (nlc-mdob)
 *   "desired"      G x 3  [x_ee_d, y_ee_d, strain_d] on the flexible table's grid
 *   "trajectory"   1 x 6  [x_start, y_start, x_end, y_end, t_m, T]: the path off the
 *                          samples and the grid (control/trajectory.py)
 *   "kee_inv"      n x n  Kee^-1 (nlc-mdob's load-carrying reference)
 *   "gauges"       2 x n  strain per modal coordinate at the two gauges
 *   -- the estimator, for measurement = sensors:
 *   "est_gain"     (nx+2) x 6  the steady-state Kalman gain K on z = [x, d]
 *   "est_c"        6 x nx      y = C x
 *   "gauge_inv"    n x 2       pinv(gauges): qe of the first reading
 *   "rest_gains"   2nq x nq    [K_P; K_D] at rest at the end pose (eq. (5)'s laws on the sensors)
 *   "gain_blend"   R x 1       w_k: the laws of eq. (5) take (1 - w_k) [K_P; K_D] + w_k rest_gains
 *                              at sample k (control/controllers.py, docs/control.md §4)
 *   -- nlc-kf's filter (nz = nx + 2 + n + 4; control/nlc_kf.py):
 *   "kf_gain"      nz x 6      the steady-state Kalman gain K on z = [x, d, e, s, s'/omega]
 *   "kf_c"         6 x nx      y = C x
 *   "kf_sine"      4 x 4       the sine's [s, s'/omega] over one sample
 *   "kf_gauge_inv" n x 2       pinv(gauges): qe of the first reading
 *   "kf_gauges"    2 x n       the strain per modal coordinate (measurement = ideal reads them)
 *   "kf_map0"      m x 2       (J T)^T at the design pose: the map before the first reading
 *   "kf_gain_rest" nz x 6      optional (nlc-kf on the sensors): the gain for the slower modal load
 *                              that the correction blends into at rest, with gain_blend's w_k
 *   -- lq-kf's law (nw = nz - nx; control/lq_kf.py): its filter is nlc-kf's, kf_* above
 *   "lq_gains"     L x 2(nx+2+nw)  the gain K_k per sample (2 x (nx + 2 + nw), row-major)
 *   "lq_x_ff"      L x nx      the feedforward's state at the sample
 *   "lq_u_ff"      L x 2       the feedforward's force held over the sample
 *   "lq_w_ff"      L x nw      the disturbance the design's model takes along the path
 * ====================================================================== */
#define LR_BLOB_VERSION 1u
#define LR_BLOB_META 8

/* 0 if blob (size bytes) is a blob of this version, else LR_E_BLOB / LR_E_ALIGN. */
int lr_blob_check(const void *blob, size_t size);
/* The data of section `name` and its shape, or NULL when absent (or the blob is bad). */
const double *lr_blob_section(const void *blob, size_t size, const char *name, int *rows, int *cols);

/* ======================================================================
 * The sensor model (model/sensors.py states it in Python).
 * ====================================================================== */
typedef struct lr_sensor_settings {
    double encoder_resolution;      /* r [m]; 0: exact encoders */
    double encoder_velocity_window; /* T_v [s]: velocity resolution r / T_v */
    double strain_noise;            /* RMS [1]; 0: no noise */
    uint64_t noise_seed;            /* the seed, modulo 2^64 */
    double measurement_delay;       /* [s] */
} lr_sensor_settings;

typedef struct lr_sensors_state {
    int32_t count;                            /* readings in the delay line, oldest first */
    int32_t pad;
    int64_t tick[LR_SENSOR_HISTORY];          /* reading time in whole microseconds */
    double y[LR_SENSOR_HISTORY][LR_NY];
} lr_sensors_state;

typedef struct lr_sensors {
    lr_sensor_settings settings;
    int n;
    double gauges[2 * LR_NMAX];  /* 2 x n, row-major (copied at init) */
    lr_sensors_state state;
} lr_sensors;

/* gauges: 2 x n (the blob's "gauges"); the delay line starts empty. */
int lr_sensors_init(lr_sensors *s, const lr_sensor_settings *settings, const double *gauges, int n);
/* The channels without quantization, noise or delay: y (6) of q, qd (4 + n each). */
void lr_sensors_ideal(const lr_sensors *s, const double *q, const double *qd, double *y);
/* The channels a reading at t reports (the state at t - delay; before the first reading
 * that old, the first reading); reading again at the same t replaces it. y (6). */
int lr_sensors_read(lr_sensors *s, double t, const double *q, const double *qd, double *y);
/* A standard normal number determined by (seed, channel, tick) alone. */
double lr_gaussian(uint64_t seed, int channel, int64_t tick);

/* ======================================================================
 * The EE load, eq. (19)-(20) (model/loads.py states it in Python).
 * ====================================================================== */
typedef struct lr_load_settings {
    double A_sin, omega, A_step, t_on, t_off, t_m, dir_x, dir_y;
    int enabled;
} lr_load_settings;

/* f_ee (2) at time t [N]. */
void lr_load_force(const lr_load_settings *p, double t, double *f);
/* The mean of f_ee over [t, t + h] (2); h = 0 gives the value at t; h < 0 is LR_E_SETTINGS. */
int lr_load_mean(const lr_load_settings *p, double t, double h, double *f);

/* ======================================================================
 * The state estimator (control/estimators.py states it in Python).
 * ====================================================================== */
typedef struct lr_estimator_state {
    int32_t has_z;                    /* a reading was taken */
    int32_t pad;
    double z[LR_NZMAX];               /* [x, d] at the latest reading's instant */
    double inputs[LR_DELAY_MAX + 1][2]; /* the drive forces applied since, oldest first */
    double q_hat[LR_NQMAX], qd_hat[LR_NQMAX]; /* the last estimate handed to the laws */
} lr_estimator_state;

typedef struct lr_estimator {
    const double *p;        /* model_p */
    const double *K;        /* est_gain (nx + 2) x 6 */
    const double *C;        /* est_c 6 x nx */
    const double *gauge_inv; /* n x 2 */
    int n, nx, delay;
    double h;
    lr_estimator_state state;  /* a stand-alone estimator's state */
    lr_estimator_state *live;  /* the state it works on: &state, or the controller's (do not copy the struct) */
} lr_estimator;

/* The arrays are kept by pointer (they must outlive the estimator). */
int lr_estimator_init(lr_estimator *e, const double *p, const double *K, const double *C, const double *gauge_inv,
                      int n, double h, int delay_samples);
/* The state a filter starts from at its first reading y (6): s and s' from the encoders, qe from
 * the gauges (gauge_inv, n x 2), the rest of z (nz) zero: the robot starts at rest. */
void lr_first_reading(const double *y, const double *gauge_inv, int n, double *z, int nz);
/* q, qd (nq each) at this sample from its reading y (6). */
int lr_estimator_estimate(lr_estimator *e, const double *y, double *q, double *qd);
/* The drive force u (2) applied from this sample on (after the limit). */
void lr_estimator_commit(lr_estimator *e, const double *u);

/* ======================================================================
 * nlc-kf's filter: the plant's state and the disturbance [d, e, s, s'/omega]
 * (disturbance_filter.c; control/nlc_kf.py is its Python face).
 * ====================================================================== */
#define LR_KF_NMAX 2  /* the disturbance model spans two modes at most (control/disturbance_model.py) */
#define LR_KF_NZMAX (2 * (2 + LR_KF_NMAX) + 2 + LR_KF_NMAX + 4)

typedef struct lr_kf_state {
    int32_t started;                  /* a reading was taken */
    int32_t pad;
    double z[LR_KF_NZMAX];            /* [x, d (2), e (n), s (2), s'/omega (2)] at the latest sample */
    double map[2 * (2 + LR_KF_NMAX)]; /* (J T)^T (m x 2, row-major) at the latest estimate */
    /* with a measurement delay of d samples: z and map at the latest reading's instant t_k - d h,
     * and what acted since, oldest first (the drive forces, the known changes of [d, e]) */
    double z_meas[LR_KF_NZMAX];
    double map_meas[2 * (2 + LR_KF_NMAX)];
    double inputs[LR_DELAY_MAX + 1][2];
    double steps[LR_DELAY_MAX + 1][2 + LR_KF_NMAX];
} lr_kf_state;

typedef struct lr_kf {
    const double *p, *K, *C, *sine, *gauge_inv, *map0; /* the blob's model_p and kf_* sections */
    const double *K_rest; /* kf_gain_rest, or NULL: the gain the filter blends into at rest */
    int n, nx, nz;
    int delay;          /* the readings' delay [samples] (lr_kf_set_delay) */
    double h;
    lr_kf_state state;  /* a stand-alone filter's state */
    lr_kf_state *live;  /* the state it works on: &state, or the controller's (do not copy the struct) */
} lr_kf;

/* The arrays are kept by pointer (they must outlive the filter); starts as lr_kf_reset. */
int lr_kf_init(lr_kf *k, const double *p, const double *K, const double *C, const double *sine,
               const double *gauge_inv, const double *map0, int n, double h);
/* No reading yet: z = 0, the map the design pose's. */
void lr_kf_reset(lr_kf *k);
/* The gain (nz x 6, kept by pointer) the correction blends into at rest, or NULL for none. */
void lr_kf_set_rest(lr_kf *k, const double *K_rest);
/* Readings delayed by delay samples (y_k is the state at t_k - delay h, 0 <= delay <= LR_DELAY_MAX):
 * the filter corrects its estimate at that instant and predicts it to t_k through the drive forces
 * applied since, as the state estimator does (docs/control.md §6). LR_E_SETTINGS beyond the range. */
int lr_kf_set_delay(lr_kf *k, int delay);
/* q, qd (nq each) at this sample from its reading y (6); u_last (2) the drive force applied
 * over the last sample; w_step (2 + n), or NULL, the known change of [d, e] over it (added to
 * the prediction of the random walk); rest in [0, 1] the share of K_rest in the gain
 * (K + rest (K_rest - K); 0 without K_rest). */
int lr_kf_estimate(lr_kf *k, const double *y, const double *u_last, const double *w_step, double rest,
                   double *q, double *qd);
/* map (m x 2) = (J T)^T at q: the generalized force on p = [s1, s2, qe] per EE force. */
int lr_kf_map(const double *p, const double *q, double *map);
/* The cart forces F (2) and the EE force f (2) that apply u, d, e and the sine w = [d, e, s, .]
 * to the plant, with the map (m x 2) of the last estimate. */
int lr_kf_applied(int n, const double *map, const double *w, const double *u, double *F, double *f);
/* z += K (y - C z[0:nx]); filter = [nz, ny, nx, C (ny x nx), K (nz x ny)]; -1 for sizes beyond it. */
int lr_kf_correct(const double *filter, const double *y, double *z);
size_t lr_kf_size(void);
size_t lr_kf_state_bytes(void);
void *lr_kf_state_ptr(lr_kf *k);

/* ======================================================================
 * The controller (control/controllers.py states the laws).
 * ====================================================================== */
#define LR_KIND_FF 0
#define LR_KIND_FL 1
#define LR_KIND_NLC 2
#define LR_KIND_NLC_DOB 3
#define LR_KIND_NLC_MDOB 4
#define LR_KIND_NLC_KF 5    /* nlc-mdob's law on nlc-kf's filter (control/nlc_kf.py) */
#define LR_KIND_LQ_KF 6     /* the LQ tracking law on nlc-kf's filter (control/lq_kf.py) */
#define LR_KINDS 7          /* a new kind: the next number, a case in controller_block.c */
#define LR_MEAS_IDEAL 0     /* the laws read the plant's q, qd */
#define LR_MEAS_SENSORS 1   /* the laws read what the estimator makes of y */

typedef struct lr_controller_settings {
    int kind;                         /* LR_KIND_*, must match the blob's meta */
    int measurement;                  /* LR_MEAS_* (sensors needs the est_* sections) */
    double u_max;                     /* drive limit [N], > 0 */
    double KP[LR_NQMAX * LR_NQMAX];   /* nq x nq row-major (nlc kinds) */
    double KD[LR_NQMAX * LR_NQMAX];
    double H[4], P[4];                /* 2 x 2 row-major (nlc-dob) */
    double observer_tau;              /* [s] >= h (nlc-mdob) */
    double load_tau;                  /* [s] >= h (nlc-mdob; nlc-kf: kf_load_tau) */
    double fl_omega, fl_zeta;         /* fl: kp = omega^2, kd = 2 zeta omega */
} lr_controller_settings;

/* Sizes of the observer blocks the kernel laws update in place (robot_kernel.c). */
#define LR_DOB_BLOCK 10                                           /* [h H^-1, P, d_hat] */
#define LR_MDOB_BLOCK (4 + 2 * LR_NQMAX + 2 * (2 + LR_NMAX) + LR_NQMAX) /* [h, L, u, x0, a0, d_hat, Q] */
#define LR_LOAD_BLOCK (1 + LR_NMAX * LR_NMAX + 2 + LR_NMAX)       /* [gain, Kee^-1, d_load] */

typedef struct lr_controller_state {
    double u[2];                      /* the command held (limited) */
    double d_hat[2];                  /* the estimate that command used (the d_hat output) */
    double observer[LR_MDOB_BLOCK];   /* nlc-dob: LR_DOB_BLOCK used; nlc-mdob: the momentum block */
    double load[LR_LOAD_BLOCK];       /* nlc-mdob: the load filter */
    int32_t has_last;                 /* nlc-mdob: a sample was committed */
    int32_t pad;
    lr_estimator_state estimator;     /* measurement = sensors: the estimator's state */
    lr_kf_state kf;                   /* nlc-kf, lq-kf: the filter's state */
} lr_controller_state;

typedef struct lr_controller {
    lr_controller_settings settings;
    int n, nq, rows, holds, grid_size;
    int ahead;                        /* the actuation delay [samples] (the blob's meta): sample k computes k + ahead */
    double h, grid_t0, grid_dt, kp, kd;
    const double *p, *sample_rows, *hold_means, *hold_corr, *path_rows, *desired, *trajectory;
    const double *gauges;             /* nlc-kf, lq-kf, measurement = ideal: kf_gauges (2 x n) */
    const double *lq_gains, *lq_x_ff, *lq_u_ff, *lq_w_ff; /* lq-kf: the lq_* sections, lq_rows each */
    int lq_rows, lq_nw;
    double gains[2 * LR_NQMAX * LR_NQMAX]; /* [KP, KD] as the kernel takes them */
    const double *rest_gains, *gain_blend; /* measurement = sensors, eq. (5)'s kinds: the gains' schedule */
    double blended[2 * LR_NQMAX * LR_NQMAX]; /* the gains of this sample where the schedule blends them */
    lr_estimator estimator;
    lr_kf kf;                         /* nlc-kf's and lq-kf's filter (its state: state.kf) */
    double scratch[4 * LR_NQMAX];     /* x = [q, qd] and the load's reference row */
    double ref_row[3 * LR_NQMAX];
    lr_controller_state state;
} lr_controller;

/* Checks the settings against the blob, keeps pointers into it, computes the
 * gains' forms (h H^-1, L = h / observer_tau, h / load_tau, kp, kd) and
 * starts at rest: u = d_hat = 0, observers empty. */
int lr_controller_init(lr_controller *c, const lr_controller_settings *s, const void *blob, size_t blob_size);
/* One sample k at time t = k h: the law on what `measurement` reads, the
 * command limited to u_max; u (2) is applied from now on (with an actuation
 * delay of `ahead` samples: from sample k + ahead on, for which the block
 * computes it, with t + ahead h and its estimate predicted there), d_hat (2) the
 * estimate it used (zeros without an observer).  y (6) is needed with
 * sensors, q and qd (nq each) with ideal (the other may be NULL).
 * ref (3 nq) is [q_d, qd_d, qdd_d] at t when t is not a sample instant
 * (the table interpolated by the caller); NULL at a sample instant (else
 * LR_E_OFF_SAMPLE). */
int lr_controller_sample(lr_controller *c, long k, double t, const double *ref, const double *y, const double *q,
                         const double *qd, double *u, double *d_hat);
/* The law alone at sample k on given q, qd (nq each), whatever `measurement`
 * says: lr_controller_sample without the estimator (a test's or a design
 * tool's entry point); ref as there. */
int lr_controller_update(lr_controller *c, long k, double t, const double *ref, const double *q, const double *qd,
                         double *u, double *d_hat);
/* [x_ee_d, y_ee_d, strain_d] at t: the grid's row, the end row beyond it;
 * off the grid the path evaluated and the strain of the nearest grid point. */
void lr_controller_desired(const lr_controller *c, double t, double *out3);
/* The EE's [pos, vel, acc] (6) at t, the trajectory's law (control/trajectory.py). */
void lr_trajectory_path(const double *trajectory, double t, double *out6);

/* ---- sizes and state access (for ctypes callers and FMI state) ---------- */
size_t lr_controller_size(void);
size_t lr_controller_settings_size(void);
size_t lr_sensor_settings_size(void);
size_t lr_load_settings_size(void);
size_t lr_controller_state_bytes(void);
void *lr_controller_state_ptr(lr_controller *c);
lr_estimator *lr_controller_estimator(lr_controller *c);
lr_kf *lr_controller_kf(lr_controller *c);
size_t lr_estimator_size(void);
size_t lr_estimator_state_bytes(void);
void *lr_estimator_state_ptr(lr_estimator *e);
size_t lr_sensors_size(void);
size_t lr_sensors_state_bytes(void);
void *lr_sensors_state_ptr(lr_sensors *s);

#endif
