/* The master's step loop for FMUs in this process: Jacobi and Gauss-Seidel
 * exchange over the FMI function pointers fmpy resolved.
 *
 * It does what algorithms._exchange_loop does, call for call and operation
 * for operation (inputs = y[index], then * factor + offset unless the
 * connection is plain; outputs read straight into their slice of y), so the
 * results are bit-identical to the Python loop; it only removes the Python
 * interpreter from between the FMI calls. Plain C, no Python C-API: the
 * Python side loads it with ctypes. Compile with -ffp-contract=off, so the
 * input scaling is not fused into an FMA the Python loop does not do.
 */
#define _POSIX_C_SOURCE 199309L /* clock_gettime under -std=c99 */
#include <stddef.h>
#include <stdbool.h>
#ifdef _WIN32
#include <windows.h>
#else
#include <time.h>
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <x86intrin.h>
#define FX_TSC 1
#endif

typedef int (*fmi2_do_step)(void *, double, double, int);
typedef int (*fmi2_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fmi2_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fmi3_do_step)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*fmi3_get_float64)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fmi3_set_float64)(void *, const unsigned int *, size_t, const double *, size_t);

/* One component; the Python side fills it (ctypes Structure of the same layout). */
typedef struct {
    void *instance;
    void *do_step, *get_real, *set_real;
    int fmi3;
    int multiple;               /* steps every multiple-th macro step, by multiple * h */
    size_t n_in;                /* inputs: buffer[i] = y[index[i]] (* factor[i] + offset[i]) */
    const unsigned int *in_vrs;
    const ptrdiff_t *in_index;
    const double *in_factor, *in_offset;
    int in_plain;               /* every factor 1 and offset 0: no scaling */
    double *in_buffer;
    size_t n_out;               /* outputs: y[out_start + i] */
    const unsigned int *out_vrs;
    size_t out_start;
    double set_s, do_step_s, get_s; /* accumulated wall time */
    long calls;
    unsigned long long set_ticks, do_step_ticks, get_ticks; /* this fx_run's, see ticks() */
} fx_component;

/* Which call failed, when one did. */
enum { FX_SET = 1, FX_DO_STEP = 2, FX_GET = 3, FX_TERMINATE = 4 };

typedef struct {
    int call;       /* FX_* */
    int component;  /* its position in the array */
    int status;     /* the FMI status it returned */
    double time;    /* the communication point of the step */
} fx_failure;

/* A monotonic clock in seconds (what time.perf_counter reads). */
static double now(void)
{
#ifdef _WIN32
    LARGE_INTEGER count, frequency;
    QueryPerformanceCounter(&count);
    QueryPerformanceFrequency(&frequency);
    return (double)count.QuadPart / (double)frequency.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
#endif
}

/* A counter for the per-call timing, converted to seconds at the end of
 * fx_run by comparing it with now() over the whole run. A step times about
 * a dozen calls; the time stamp counter costs a third of a clock_gettime here
 * (12 vs 35 ns), which is a percent of a step of four Python FMUs. */
static unsigned long long ticks(void)
{
#if defined(FX_TSC)
    return __rdtsc();
#elif defined(_WIN32)
    LARGE_INTEGER count;
    QueryPerformanceCounter(&count);
    return (unsigned long long)count.QuadPart;
#else
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (unsigned long long)ts.tv_sec * 1000000000ULL + (unsigned long long)ts.tv_nsec;
#endif
}

/* Adds the run's ticks to the components' seconds: the counter's rate is
 * taken from the wall time the run took by now(). */
static void convert_ticks(fx_component *components, int count, double wall0, unsigned long long tick0)
{
    double wall = now() - wall0;
    unsigned long long elapsed = ticks() - tick0;
    double per_tick = elapsed > 0 ? wall / (double)elapsed : 0.0;
    int i;
    for (i = 0; i < count; i++) {
        fx_component *c = &components[i];
        c->set_s += (double)c->set_ticks * per_tick;
        c->do_step_s += (double)c->do_step_ticks * per_tick;
        c->get_s += (double)c->get_ticks * per_tick;
        c->set_ticks = c->do_step_ticks = c->get_ticks = 0;
    }
}

static int set_inputs(fx_component *c, const double *y)
{
    size_t i;
    for (i = 0; i < c->n_in; i++) {
        double v = y[c->in_index[i]];
        if (!c->in_plain) {
            v = v * c->in_factor[i];
            v = v + c->in_offset[i];
        }
        c->in_buffer[i] = v;
    }
    if (c->fmi3)
        return ((fmi3_set_float64)c->set_real)(c->instance, c->in_vrs, c->n_in, c->in_buffer, c->n_in);
    return ((fmi2_set_real)c->set_real)(c->instance, c->in_vrs, c->n_in, c->in_buffer);
}

/* The outputs into their slice of y, timed from *mark, which moves to the end of the call. */
static int get_outputs(fx_component *c, double *y, unsigned long long *mark)
{
    int status;
    unsigned long long end;
    if (c->fmi3)
        status = ((fmi3_get_float64)c->get_real)(c->instance, c->out_vrs, c->n_out, y + c->out_start, c->n_out);
    else
        status = ((fmi2_get_real)c->get_real)(c->instance, c->out_vrs, c->n_out, y + c->out_start);
    end = ticks();
    c->get_ticks += end - *mark;
    *mark = end;
    return status;
}

/* 0, or FX_TERMINATE when an FMI 3.0 FMU asked to end the simulation. */
static int do_step(fx_component *c, double t, double h, int *status)
{
    if (c->fmi3) {
        bool event = false, terminate = false, early = false;
        double last = t;
        *status = ((fmi3_do_step)c->do_step)(c->instance, t, h, true, &event, &terminate, &early, &last);
        return (*status <= 1 && terminate) ? FX_TERMINATE : 0;
    }
    *status = ((fmi2_do_step)c->do_step)(c->instance, t, h, 1);
    return 0;
}

static long fail(fx_failure *failure, int call, int component, int status, double t, long completed)
{
    failure->call = call;
    failure->component = component;
    failure->status = status;
    failure->time = t;
    return completed;
}

/* Macro steps first_step .. first_step + n_steps - 1 of size h from start.
 * After step n, row (n - first_step) of `rows` (1 + n_record columns) holds
 * the time and y[record[j]]; rows may be NULL. Returns the steps completed:
 * n_steps, or fewer with `failure` filled (a status worse than warning). */
long fx_run(fx_component *components, int count, double *y, int jacobi, double start, double h,
            long first_step, long n_steps, const ptrdiff_t *record, size_t n_record, double *rows,
            fx_failure *failure)
{
    long s, done = n_steps;
    int i, status, asked;
    double wall0 = now();
    unsigned long long tick0 = ticks();
    failure->call = 0;
    for (s = 0; s < n_steps; s++) {
        long n = first_step + s;
        double t = start + (double)n * h;
        /* One time stamp between two calls: the end of one is the start of the next. */
        unsigned long long mark = ticks();
        for (i = 0; i < count; i++) {
            fx_component *c = &components[i];
            int k = c->multiple;
            int stepped = (n % k) == 0, published = ((n + 1) % k) == 0;
            if (stepped) {
                unsigned long long set_end, step_end;
                if (c->n_in) {
                    status = set_inputs(c, y);
                    if (status > 1) {
                        done = fail(failure, FX_SET, i, status, t, s);
                        goto finish;
                    }
                }
                set_end = ticks();
                asked = do_step(c, t, h * (double)k, &status);
                step_end = ticks();
                c->set_ticks += set_end - mark;
                c->do_step_ticks += step_end - set_end;
                mark = step_end;
                c->calls += 1;
                if (status > 1) {
                    done = fail(failure, FX_DO_STEP, i, status, t, s);
                    goto finish;
                }
                if (asked) {
                    done = fail(failure, asked, i, status, t, s);
                    goto finish;
                }
            }
            if (!jacobi && published && c->n_out) {
                status = get_outputs(c, y, &mark);
                if (status > 1) {
                    done = fail(failure, FX_GET, i, status, t, s);
                    goto finish;
                }
            }
        }
        if (jacobi) {  /* every component stepped on the previous exchange's values: publish now */
            mark = ticks();
            for (i = 0; i < count; i++) {
                fx_component *c = &components[i];
                if (((n + 1) % c->multiple) == 0 && c->n_out) {
                    status = get_outputs(c, y, &mark);
                    if (status > 1) {
                        done = fail(failure, FX_GET, i, status, t, s);
                        goto finish;
                    }
                }
            }
        }
        if (rows) {
            double *row = rows + (size_t)s * (1 + n_record);
            size_t j;
            row[0] = start + (double)(n + 1) * h;
            for (j = 0; j < n_record; j++)
                row[1 + j] = y[record[j]];
        }
    }
finish:
    convert_ticks(components, count, wall0, tick0);
    return done;
}
