/* The LambdaRobot block: the plant of fmus/LambdaRobot.py over the kernel (lr_plant_step) and the
   sensor model (lr_sensors_read). Each step advances the independent state x with the cart
   forces u + F_fric and the EE force held, in ceil(h / internal_step) Runge-Kutta substeps.

   The resources hold what needs the modal reduction (Python, at build time): plant.blob with
   the model vector p ("model_p"), the start state at rest ("x0") and the gauges' strain per
   modal coordinate ("gauges"); plant_built.txt the parameter values they were computed for.
   Cart masses, the short link (L2, m_short) and g_y enter p as they are and are applied here;
   with g_y = 0 the start state follows from the kernel's output inversion for any start point.
   Any other change (the link, m_ee, the gauges, n_modes) needs a rebuild: said at initialization. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "block_variables.h"
#include "robot_blocks.h"

int lr_servo(const double *p, const double *qe, const double *qed, const double *yd, const double *yd_d,
             const double *yd_dd, const double *Qext, double *q, double *qd, double *qdd, double *u);

#define PMAX 512

typedef struct {
    double p[PMAX];
    int n, nq, nx, nsub;
    double internal_step, last_h;
    struct {
        double x[LR_NXMAX];
        double time;
        lr_sensors sensors; /* its settings and gauges ride along: equal whenever a state is restored */
    } state;
} Plant;

/* what the start state at rest depends on, besides the link itself (with g_y != 0: an equilibrium) */
static const char *const EQUILIBRIUM[] = {"m_cart1", "m_cart2", "L2", "m_short", "g_y", "x_ee_start",
                                          "y_ee_start", NULL};
/* applied here, so never checked against the built values */
static const char *const APPLIED[] = {"m_cart1", "m_cart2", "L2", "m_short", "g_y", "x_ee_start", "y_ee_start",
                                      "internal_step", "encoder_resolution", "encoder_velocity_window",
                                      "strain_noise", "noise_seed", "measurement_delay", NULL};

BLOCK_PLAIN_DATA(Plant)

static const double *section(BlockContext *c, const char *blob, size_t size, const char *name, int rows,
                             int cols) {
    int r, k;
    const double *data = lr_blob_section(blob, size, name, &r, &k);
    if (!data || r != rows || k != cols) {
        block_fail(c, "LambdaRobot: plant.blob has no section %s of %d x %d", name, rows, cols);
        return NULL;
    }
    return data;
}

static int start_state(BlockContext *c, Plant *pl, const double *x0) {
    const double *v = c->value;
    double zeros[LR_NQMAX] = {0.0}, yd[2], q[LR_NQMAX], qd[LR_NQMAX], qdd[LR_NQMAX], u[2];
    int i;
    if (block_check_built(c, "plant_built.txt", EQUILIBRIUM, NULL) == 0) {
        memcpy(pl->state.x, x0, sizeof(double) * pl->nx); /* the built equilibrium */
        return 0;
    }
    if (v[VR_g_y] != 0.0)
        return block_fail(c, "LambdaRobot: %s; under in-plane gravity (g_y != 0) the start equilibrium is "
                          "computed at build time", c->message);
    /* no gravity: the strip is straight (qe = 0), at rest at the start point (model/plant.py) */
    yd[0] = v[VR_x_ee_start];
    yd[1] = v[VR_y_ee_start];
    if (lr_servo(pl->p, zeros, zeros, yd, zeros, zeros, NULL, q, qd, qdd, u) != 0)
        return block_fail(c, "LambdaRobot: the start point (%g, %g) m is out of reach", yd[0], yd[1]);
    memset(pl->state.x, 0, sizeof pl->state.x);
    pl->state.x[0] = q[0];
    pl->state.x[1] = q[1];
    for (i = 0; i < pl->n; i++) pl->state.x[2 + i] = q[4 + i];
    return 0;
}

int block_setup(BlockContext *c, double start_time) {
    Plant *pl = c->data;
    const double *v = c->value;
    const double *p, *x0, *gauges;
    lr_sensor_settings sensing;
    size_t size;
    int np = lr_nparam(), code;
    char *blob;
    if (block_check_built(c, "plant_built.txt", NULL, APPLIED) != 0) return block_fail(c, "LambdaRobot: %s", c->message);
    if (!(v[VR_internal_step] > 0.0)) return block_fail(c, "LambdaRobot: internal_step must be positive");
    if (np > PMAX) return block_fail(c, "LambdaRobot: the kernel's model vector is larger than %d", PMAX);
    pl->n = (int)v[VR_n_modes];
    pl->nq = 4 + pl->n;
    pl->nx = 2 * (2 + pl->n);
    blob = block_read_resource(c, "plant.blob", &size);
    if (!blob) return -1;
    if (lr_blob_check(blob, size) != 0) {
        free(blob);
        return block_fail(c, "LambdaRobot: plant.blob is not a blob of this version");
    }
    p = section(c, blob, size, "model_p", 1, np);
    x0 = p ? section(c, blob, size, "x0", 1, pl->nx) : NULL;
    gauges = x0 ? section(c, blob, size, "gauges", 2, pl->n) : NULL;
    if (!gauges) {
        free(blob);
        return -1;
    }
    memcpy(pl->p, p, sizeof(double) * np);
    /* what enters p as it is (robot/model/robot.py's _parameter_vector) */
    pl->p[1] = v[VR_m_cart1];
    pl->p[2] = v[VR_m_cart2];
    pl->p[5] = v[VR_L2];
    pl->p[6] = v[VR_m_short];
    pl->p[7] = v[VR_m_short] * (v[VR_L2] * v[VR_L2]) / 3.0;
    pl->p[8] = v[VR_g_y];
    sensing.encoder_resolution = v[VR_encoder_resolution];
    sensing.encoder_velocity_window = v[VR_encoder_velocity_window];
    sensing.strain_noise = v[VR_strain_noise];
    sensing.noise_seed = (uint64_t)(int64_t)v[VR_noise_seed];
    sensing.measurement_delay = v[VR_measurement_delay];
    code = lr_sensors_init(&pl->state.sensors, &sensing, gauges, pl->n);
    if (code == 0) code = start_state(c, pl, x0) ? 1 : 0;
    free(blob);
    if (code < 0) return block_fail(c, "LambdaRobot: the sensor parameters: %s", lr_error_text(code));
    if (code > 0) return -1;
    pl->internal_step = v[VR_internal_step];
    pl->last_h = -1.0;
    pl->state.time = start_time;
    return 0;
}

/* q, q', r_ee, strain, then the sensor channels: the order of the outputs from VR_s1 on (interface.py) */
static int outputs(BlockContext *c, Plant *pl) {
    double *out = &c->value[VR_s1];
    int code;
    if (lr_plant_outputs(pl->p, pl->state.x, out, out + pl->nq, out + 2 * pl->nq, out + 2 * pl->nq + 2) != 0)
        return block_fail(c, "LambdaRobot: the mechanism cannot close at t = %.6g s", pl->state.time);
    code = lr_sensors_read(&pl->state.sensors, pl->state.time, out, out + pl->nq, out + 2 * pl->nq + 3);
    if (code != 0) return block_fail(c, "LambdaRobot: sensors: %s", lr_error_text(code));
    return 0;
}

int block_start_outputs(BlockContext *c) { return outputs(c, c->data); }

int block_step(BlockContext *c, double t, double h) {
    Plant *pl = c->data;
    const double *v = c->value;
    double F[2], fee[2];
    (void)t;
    if (h != pl->last_h) {
        int nsub = (int)ceil(h / pl->internal_step - 1e-9);
        pl->nsub = nsub > 1 ? nsub : 1;
        pl->last_h = h;
    }
    F[0] = v[VR_u1] + v[VR_F_fric1];
    F[1] = v[VR_u2] + v[VR_F_fric2];
    fee[0] = v[VR_f_ee_x];
    fee[1] = v[VR_f_ee_y];
    if (lr_plant_step(pl->p, pl->state.x, F, fee, h, pl->nsub) != 0)
        return block_fail(c, "LambdaRobot: the mechanism cannot close at t = %.6g s", pl->state.time + h);
    pl->state.time += h;
    return outputs(c, pl);
}
