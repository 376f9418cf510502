/* What the FMI 2.0 and FMI 3.0 shells share: one instance of a block, its
   phases, values, snapshots (FMU states) and the resource location. */
#ifndef NATIVE_SHELL_CORE_H
#define NATIVE_SHELL_CORE_H

#include <stddef.h>

#include "block.h"
#include "block_variables.h"

typedef enum { SHELL_INSTANTIATED, SHELL_INITIALIZATION, SHELL_STEPPING, SHELL_TERMINATED, SHELL_FAILED } ShellPhase;

/* the host's logger, wrapped by each shell: error != 0 for an error, else an info line */
typedef void (*ShellLogger)(void *host, const char *instance, int error, const char *message);

typedef struct {
    BlockContext block;
    double value[BLOCK_NVARIABLES];
    char text[BLOCK_NTEXTS + 1][BLOCK_TEXT_MAX];  /* + 1: C has no empty arrays */
    double setup_value[BLOCK_NVARIABLES]; /* the parameters block_setup last built from */
    char setup_text[BLOCK_NTEXTS + 1][BLOCK_TEXT_MAX];
    int built;      /* block_setup succeeded for setup_value */
    int held;       /* initialization ended: the outputs are held (or a step's), no longer computed on reading */
    double time, start_time;
    ShellPhase phase;
    int logging;
    char name[128];
    char resources[4096];
    ShellLogger logger;
    void *host;
} ShellInstance;

/* NULL on failure; resources: an FMI 2.0 URI or an FMI 3.0 path (NULL: none) */
ShellInstance *shell_new(const char *name, const char *resources, ShellLogger logger, void *host, int logging);
void shell_free(ShellInstance *s);
void shell_reset(ShellInstance *s);
/* 0, or -1 after logging why (function: the FMI call's name) */
int shell_fail(ShellInstance *s, const char *function, const char *reason);
int shell_enter_initialization(ShellInstance *s, const char *function, double start_time);
int shell_exit_initialization(ShellInstance *s, const char *function);
int shell_do_step(ShellInstance *s, const char *function, double t, double h);

/* The variable's value, of the given BLOCK_* type (0 or -1) */
int shell_get(ShellInstance *s, const char *function, unsigned vr, int type, double *value);
int shell_set(ShellInstance *s, const char *function, unsigned vr, int type, double value);
int shell_get_text(ShellInstance *s, const char *function, unsigned vr, const char **value);
int shell_set_text(ShellInstance *s, const char *function, unsigned vr, const char *value);

/* FMU states: an opaque snapshot of the instance's values and the block's state */
/* the instance now into *snapshot, allocated when NULL; 0 or -1 */
int shell_snapshot_get(ShellInstance *s, const char *function, void **snapshot);
int shell_snapshot_restore(ShellInstance *s, const char *function, const void *snapshot);
void shell_snapshot_free(void *snapshot);
/* serialized: the snapshot's bytes after a magic number; 0 or -1 */
size_t shell_serialized_size(ShellInstance *s);
int shell_serialize(ShellInstance *s, const char *function, const void *snapshot, unsigned char *bytes, size_t size);
/* into *snapshot, allocated when NULL */
int shell_deserialize(ShellInstance *s, const char *function, const unsigned char *bytes, size_t size, void **snapshot);

/* The folder a resource URI or path names, as a plain path without a trailing '/' (0, or -1: not a file location) */
int shell_resource_path(const char *location, char *path, size_t size);

#endif
