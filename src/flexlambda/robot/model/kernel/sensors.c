/*
 * The sensor model: two encoders (quantized positions and velocities) and two
 * strain gauges (noisy), optionally delayed (model/sensors.py documents it).
 * The noise is a function of (seed, channel, reading time in whole
 * microseconds) alone, so a rollback replays it: the delay line is the only state.
 */
#include <math.h>
#include <string.h>

#include "matvec.h"
#include "robot_blocks.h"

#define PI 3.14159265358979323846

/* splitmix64's finalizer: a bijection on 64-bit integers that scrambles every bit */
static uint64_t mix(uint64_t x) {
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31);
}

/* Box-Muller on two hashes of (seed, channel, tick) */
double lr_gaussian(uint64_t seed, int channel, int64_t tick) {
    const uint64_t base = mix(seed ^ 0x9E3779B97F4A7C15ULL);
    const uint64_t key = mix(base ^ ((((uint64_t)tick & 0xFFFFFFFFFFFFULL) << 8) | ((uint64_t)channel & 0xFFu)));
    const double u1 = (double)((key >> 11) + 1) * 0x1p-53; /* (0, 1] */
    const double u2 = (double)(mix(key ^ 0xD1B54A32D192ED03ULL) >> 11) * 0x1p-53;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * PI * u2);
}

int lr_sensors_init(lr_sensors *s, const lr_sensor_settings *settings, const double *gauges, int n) {
    if (n < 1 || n > LR_NMAX) return LR_E_SETTINGS;
    const lr_sensor_settings *p = settings;
    if (!(p->encoder_resolution >= 0.0) || !(p->strain_noise >= 0.0) || !(p->measurement_delay >= 0.0) ||
        !(p->encoder_velocity_window > 0.0))
        return LR_E_SETTINGS;
    memset(s, 0, sizeof *s);
    s->settings = *settings;
    s->n = n;
    memcpy(s->gauges, gauges, sizeof(double) * 2 * n);
    return 0;
}

void lr_sensors_ideal(const lr_sensors *s, const double *q, const double *qd, double *y) {
    double eps[2];
    lr_matvec(s->gauges, 2, s->n, q + 4, eps); /* numpy's gauges @ qe */
    y[0] = q[0]; y[1] = q[1]; y[2] = qd[0]; y[3] = qd[1]; y[4] = eps[0]; y[5] = eps[1];
}

static void measure(const lr_sensors *s, int64_t tick, const double *q, const double *qd, double *y) {
    const lr_sensor_settings *p = &s->settings;
    lr_sensors_ideal(s, q, qd, y);
    const double r = p->encoder_resolution, rv = r / p->encoder_velocity_window;
    if (r > 0.0) {
        y[0] = r * floor(y[0] / r + 0.5);
        y[1] = r * floor(y[1] / r + 0.5);
        y[2] = rv * floor(y[2] / rv + 0.5);
        y[3] = rv * floor(y[3] / rv + 0.5);
    }
    if (p->strain_noise > 0.0) {
        y[4] += p->strain_noise * lr_gaussian(p->noise_seed, 1, tick);
        y[5] += p->strain_noise * lr_gaussian(p->noise_seed, 2, tick);
    }
}

/* round half to even, as Python's round() does */
static int64_t round_even(double x) {
    const double r = nearbyint(x);
    return (int64_t)r;
}

int lr_sensors_read(lr_sensors *s, double t, const double *q, const double *qd, double *y) {
    lr_sensors_state *h = &s->state;
    const int64_t tick = round_even(t * 1e6);
    while (h->count > 0 && h->tick[h->count - 1] >= tick) --h->count; /* a repeated or rolled-back reading */
    if (h->count == LR_SENSOR_HISTORY) return LR_E_HISTORY;
    h->tick[h->count] = tick;
    measure(s, tick, q, qd, h->y[h->count]);
    ++h->count;
    const int64_t due = tick - round_even(s->settings.measurement_delay * 1e6);
    int drop = 0;
    while (h->count - drop > 1 && h->tick[drop + 1] <= due) ++drop;
    if (drop) {
        h->count -= drop;
        memmove(h->tick, h->tick + drop, sizeof(int64_t) * h->count);
        memmove(h->y, h->y + drop, sizeof(double) * LR_NY * h->count);
    }
    memcpy(y, h->y[0], sizeof(double) * LR_NY);
    return 0;
}

size_t lr_sensors_size(void) { return sizeof(lr_sensors); }
size_t lr_sensors_state_bytes(void) { return sizeof(lr_sensors_state); }
void *lr_sensors_state_ptr(lr_sensors *s) { return &s->state; }
