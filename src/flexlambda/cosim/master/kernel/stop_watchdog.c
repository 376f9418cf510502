/* The stop-request watchdog of the compiled step loop.
 *
 * The compiled loop holds the GIL for a whole chunk (see native_loop.py), so
 * while an FMU hangs inside a step no Python code runs at all, not even a
 * signal handler. Python's C-level signal handler still writes each signal's
 * number to the interpreter's wakeup fd (signal.set_wakeup_fd); this thread
 * reads it. When the loop has not taken a request within `grace` seconds (the
 * Python side calls fx_watchdog_taken when it does), or at a second request,
 * the thread writes the run's last words prepared in advance (summary.json,
 * replaced atomically, and one line on stderr, each with the signal's name
 * for %s) and ends the process with 128 + the signal's number. The rows are
 * already on disk: they are streamed while the run goes.
 *
 * POSIX threads; elsewhere fx_watchdog_start returns 0 and nothing watches.
 */
#define _POSIX_C_SOURCE 200809L
#include <stddef.h>

#ifndef _WIN32
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static pthread_t watchdog;
static int watching = 0;
static int request_fd = -1;
static double grace_s = 3.0;
static volatile sig_atomic_t taken = 0, stopping = 0;
static char *line_format = NULL, *summary_path = NULL, *summary_format = NULL;

static double seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static const char *signal_name(int signum)
{
    switch (signum) {
    case SIGINT: return "Ctrl-C";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    default: return "a signal";
    }
}

static void write_all(int fd, const char *text, size_t length)
{
    while (length > 0) {
        ssize_t done = write(fd, text, length);
        if (done < 0 && errno == EINTR) continue;
        if (done <= 0) return;
        text += done;
        length -= (size_t)done;
    }
}

/* The last words with %s replaced by the signal's name (the formats hold one %s each, '%' doubled). */
static void last_words(int signum)
{
    char text[65536];
    const char *name = signal_name(signum);
    if (summary_path && summary_format) {
        int length = snprintf(text, sizeof text, summary_format, name);
        char temporary[4096];
        snprintf(temporary, sizeof temporary, "%s.hang", summary_path);
        int fd = open(temporary, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0 && length > 0) {
            write_all(fd, text, (size_t)(length < (int)sizeof text ? length : (int)sizeof text - 1));
            fsync(fd);
            close(fd);
            rename(temporary, summary_path);
        }
    }
    if (line_format) {
        int length = snprintf(text, sizeof text - 1, line_format, name);
        if (length > 0) {
            if (length > (int)sizeof text - 2) length = (int)sizeof text - 2;
            text[length] = '\n';
            write_all(2, text, (size_t)length + 1);
        }
    }
    _exit(128 + signum);
}

static int ours(int signum) { return signum == SIGINT || signum == SIGTERM || signum == SIGHUP; }

static void *watch(void *unused)
{
    (void)unused;
    int requested = 0;
    double deadline = 0.0;
    while (!stopping) {
        int wait_ms = 50;
        if (requested) {
            if (taken) return NULL;
            double left = deadline - seconds();
            if (left <= 0.0) last_words(requested);
            if (left * 1e3 < wait_ms) wait_ms = (int)(left * 1e3) + 1;
        }
        struct pollfd pfd = {request_fd, POLLIN, 0};
        int ready = poll(&pfd, 1, wait_ms);
        if (ready <= 0) continue;
        unsigned char bytes[64];
        ssize_t n = read(request_fd, bytes, sizeof bytes);
        if (n == 0) return NULL; /* the writing end closed: the loop is over */
        for (ssize_t i = 0; i < n; i++) {
            if (!ours(bytes[i]) || taken) continue;
            if (requested) last_words(requested); /* asked twice: do not wait */
            requested = bytes[i];
            deadline = seconds() + grace_s;
        }
    }
    return NULL;
}

static char *copy(const char *text) { return text ? strdup(text) : NULL; }

/* Watch `fd` (the wakeup fd's reading end); 1 when the thread runs. */
int fx_watchdog_start(int fd, double grace, const char *line, const char *summary_file, const char *summary)
{
    if (watching) return 0;
    request_fd = fd;
    grace_s = grace;
    taken = stopping = 0;
    line_format = copy(line);
    summary_path = copy(summary_file);
    summary_format = copy(summary);
    if (pthread_create(&watchdog, NULL, watch, NULL) != 0) return 0;
    watching = 1;
    return 1;
}

/* The loop took the request: the run ends the ordinary way. */
void fx_watchdog_taken(void) { taken = 1; }

/* The loop is over (call before closing the fd). */
void fx_watchdog_stop(void)
{
    if (!watching) return;
    stopping = 1;
    pthread_join(watchdog, NULL);
    watching = 0;
    free(line_format);
    free(summary_path);
    free(summary_format);
    line_format = summary_path = summary_format = NULL;
}
#else
int fx_watchdog_start(int fd, double grace, const char *line, const char *summary_file, const char *summary)
{
    (void)fd; (void)grace; (void)line; (void)summary_file; (void)summary;
    return 0;
}
void fx_watchdog_taken(void) {}
void fx_watchdog_stop(void) {}
#endif
