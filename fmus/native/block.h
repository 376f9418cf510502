/* The interface between the FMI shells (fmi2_shell.c, fmi3_shell.c over shell_core.c) and a block.

   A block is one robot FMU's computation (block_plant.c, block_friction.c,
   block_load.c, block_controller.c) over the kernel. The shells do
   everything FMI: instances, phases, value references, FMU states, the
   resource location, logging. The build (cosim/fmu/native_builder.py) writes
   the variable table from the FMU's variable list into block_variables.h/.c:
   a VR_<name> constant per variable, its type, causality and start value. */
#ifndef NATIVE_BLOCK_H
#define NATIVE_BLOCK_H

#include <stddef.h>

enum { BLOCK_REAL, BLOCK_INTEGER, BLOCK_BOOLEAN, BLOCK_STRING };
enum { BLOCK_PARAMETER, BLOCK_INPUT, BLOCK_OUTPUT, BLOCK_LOCAL, BLOCK_INDEPENDENT /* FMI 3.0's time */ };

typedef struct {
    const char *name;
    int type, causality;
    double start;           /* Real, Integer, Boolean (0 or 1) */
    const char *start_text; /* String */
    int slot;               /* String: its index in BlockContext.text; else -1 */
} BlockVariable;

#define BLOCK_TEXT_MAX 256 /* a String value's bytes at most, with its NUL */
#define BLOCK_MESSAGE_MAX 512

typedef struct {
    double *value;                 /* every variable by value reference; Integer and Boolean as double */
    char (*text)[BLOCK_TEXT_MAX];  /* the String variables' values by slot */
    const char *resources;         /* the FMU's resources folder as a plain path ("" if the host gave none) */
    void *data;                    /* block_data_size() bytes, zeroed before block_setup */
    char message[BLOCK_MESSAGE_MAX]; /* why the last call failed: one line */
} BlockContext;

/* The block's data: what block_setup builds (may point into itself, never copied). */
size_t block_data_size(void);
/* The part of the data that an FMU state saves and restores: plain values, no pointers. */
void *block_state(void *data, size_t *bytes);
/* Build the data from the parameters as set now, at rest at start_time; 0, or -1 with a message. */
int block_setup(BlockContext *c, double start_time);
/* Free what block_setup allocated (called before a new setup and when the instance is freed). */
void block_teardown(BlockContext *c);
/* The outputs before the first step (they may follow the inputs); 0 or -1. */
int block_start_outputs(BlockContext *c);
/* Advance over [t, t + h] with the inputs held, then write the outputs; 0 or -1. */
int block_step(BlockContext *c, double t, double h);

/* block_data_size, block_state and block_teardown of a block whose data is the struct TYPE, with what
   an FMU state saves in its member `state`, and that allocates nothing. */
#define BLOCK_PLAIN_DATA(TYPE)                                                                    \
    size_t block_data_size(void) { return sizeof(TYPE); }                                         \
    void *block_state(void *data, size_t *bytes) {                                                \
        *bytes = sizeof(((TYPE *)data)->state);                                                   \
        return &((TYPE *)data)->state;                                                            \
    }                                                                                             \
    void block_teardown(BlockContext *c) { (void)c; }

/* One line into c->message; returns -1 (for `return block_fail(...)`). */
int block_fail(BlockContext *c, const char *format, ...);
/* The whole content of the resource file `name` (NUL-terminated, free() it), or NULL with a message. */
char *block_read_resource(BlockContext *c, const char *name, size_t *size);

/* The value reference of the variable `name`, or -1. */
int block_find(const char *name);
/* The resource file `name` holds lines "NAME VALUE": the values this FMU's resources were
   computed for. 0 if every parameter named there (those in `only` when not NULL, none in `skip`,
   both NULL-terminated lists) has that value now; else -1 and a message saying to rebuild. */
int block_check_built(BlockContext *c, const char *name, const char *const *only, const char *const *skip);

#endif
