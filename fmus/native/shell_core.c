/* The FMI-independent part of the native FMUs (see shell_core.h, block.h). */
#include "shell_core.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SNAPSHOT_MAGIC 0x464C4E31u /* "FLN1" */

/* ---- helpers for the blocks ------------------------------------------------ */

int block_fail(BlockContext *c, const char *format, ...) {
    char line[BLOCK_MESSAGE_MAX]; /* the arguments may be c->message itself */
    va_list args;
    va_start(args, format);
    vsnprintf(line, sizeof line, format, args);
    va_end(args);
    memcpy(c->message, line, sizeof line);
    return -1;
}

/* the shortest of %.15g, %.17g that reads back as the value */
static const char *number(double value, char *text, size_t size) {
    snprintf(text, size, "%.15g", value);
    if (strtod(text, NULL) != value) snprintf(text, size, "%.17g", value);
    return text;
}

char *block_read_resource(BlockContext *c, const char *name, size_t *size) {
    char path[4400];
    FILE *f;
    long length;
    char *content;
    if (!c->resources[0]) {
        block_fail(c, "the host gave no resource location, and %s is in the FMU's resources", name);
        return NULL;
    }
    snprintf(path, sizeof path, "%s/%s", c->resources, name);
    f = fopen(path, "rb");
    if (!f) {
        block_fail(c, "cannot open the resource %s", path);
        return NULL;
    }
    content = NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (length = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (content = malloc((size_t)length + 9)) != NULL) {  /* + 8: room to align, + 1: the NUL */
        if (fread(content, 1, (size_t)length, f) != (size_t)length) {
            free(content);
            content = NULL;
        } else {
            content[length] = '\0';
            if (size) *size = (size_t)length;
        }
    }
    fclose(f);
    if (!content) block_fail(c, "cannot read the resource %s", path);
    return content;
}

int block_find(const char *name) {
    int i;
    for (i = 0; i < BLOCK_NVARIABLES; i++)
        if (strcmp(block_variables[i].name, name) == 0) return i;
    return -1;
}

static int listed(const char *name, const char *const *list) {
    for (; *list; list++)
        if (strcmp(*list, name) == 0) return 1;
    return 0;
}

int block_check_built(BlockContext *c, const char *name, const char *const *only, const char *const *skip) {
    char *content = block_read_resource(c, name, NULL), *line, *next;
    int result = 0;
    if (!content) return -1;
    for (line = content; line && *line && result == 0; line = next) {
        char variable[128];
        double built;
        int vr;
        next = strchr(line, '\n');
        if (next) *next++ = '\0';
        if (sscanf(line, "%127s %lf", variable, &built) != 2) continue;
        vr = block_find(variable);
        if (vr < 0 || (only && !listed(variable, only)) || (skip && listed(variable, skip)) || c->value[vr] == built)
            continue;
        char now[32], then[32];
        result = block_fail(c, "%s = %s, but this FMU's resources were computed for %s = %s: rebuild it "
                            "with that value in its parameter set (flexlambda build)", variable,
                            number(c->value[vr], now, sizeof now), variable, number(built, then, sizeof then));
    }
    free(content);
    return result;
}

/* ---- the resource location --------------------------------------------------- */

static int hex(int ch) {
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

/* file:/p, file:///p, file:////p (Ecos, the FMU container), file://localhost/p; %XX decoded.
   Anything without "file:" is a plain path (FMI 3.0's resourcePath). */
int shell_resource_path(const char *location, char *path, size_t size) {
    const char *p = location;
    size_t n = 0;
    int uri = strncmp(p, "file:", 5) == 0;
    if (uri) {
        p += 5;
        if (strncmp(p, "//localhost/", 12) == 0) p += 11;
        while (p[0] == '/' && p[1] == '/') p++; /* any run of slashes is one: the root */
    }
    for (; *p; p++) {
        int ch = (unsigned char)*p;
        if (uri && ch == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            ch = hex(p[1]) * 16 + hex(p[2]);
            p += 2;
        }
        if (n + 1 >= size) return -1;
        path[n++] = (char)ch;
    }
    while (n > 1 && path[n - 1] == '/') n--;
    path[n] = '\0';
    return n ? 0 : -1;
}

/* ---- instances ------------------------------------------------------------------ */

static void start_values(ShellInstance *s) {
    int i;
    for (i = 0; i < BLOCK_NVARIABLES; i++) {
        const BlockVariable *v = &block_variables[i];
        s->value[i] = v->start;
        if (v->type == BLOCK_STRING) snprintf(s->text[v->slot], BLOCK_TEXT_MAX, "%s", v->start_text);
    }
    s->built = s->held = 0;
    s->time = s->start_time = 0.0;
}

ShellInstance *shell_new(const char *name, const char *resources, ShellLogger logger, void *host, int logging) {
    ShellInstance *s = calloc(1, sizeof *s);
    if (!s) return NULL;
    s->block.data = calloc(1, block_data_size());
    if (!s->block.data) {
        free(s);
        return NULL;
    }
    s->block.value = s->value;
    s->block.text = s->text;
    s->block.resources = s->resources;
    s->logger = logger;
    s->host = host;
    s->logging = logging;
    snprintf(s->name, sizeof s->name, "%s", name ? name : BLOCK_MODEL_IDENTIFIER);
    if (resources && resources[0] && shell_resource_path(resources, s->resources, sizeof s->resources) != 0)
        s->resources[0] = '\0';
    start_values(s);
    s->phase = SHELL_INSTANTIATED;
    return s;
}

void shell_free(ShellInstance *s) {
    if (!s) return;
    block_teardown(&s->block);
    free(s->block.data);
    free(s);
}

void shell_reset(ShellInstance *s) {
    block_teardown(&s->block);
    memset(s->block.data, 0, block_data_size());
    start_values(s);
    s->phase = SHELL_INSTANTIATED;
}

int shell_fail(ShellInstance *s, const char *function, const char *reason) {
    char line[BLOCK_MESSAGE_MAX + 160];
    snprintf(line, sizeof line, "%s: %s", function, reason);
    if (s->logger) s->logger(s->host, s->name, 1, line);
    return -1;
}

static int parameters_changed(const ShellInstance *s) {
    int i;
    for (i = 0; i < BLOCK_NVARIABLES; i++) {
        const BlockVariable *v = &block_variables[i];
        if (v->causality != BLOCK_PARAMETER) continue;
        if (v->type == BLOCK_STRING ? strcmp(s->text[v->slot], s->setup_text[v->slot]) != 0
                                    : memcmp(&s->value[i], &s->setup_value[i], sizeof(double)) != 0)
            return 1;
    }
    return 0;
}

/* The block built for the parameters as they are now (again only if one changed). */
static int ensure_built(ShellInstance *s, const char *function) {
    if (s->built && !parameters_changed(s)) return 0;
    s->built = 0;
    block_teardown(&s->block);
    memset(s->block.data, 0, block_data_size());
    s->block.message[0] = '\0';
    if (block_setup(&s->block, s->start_time) != 0) return shell_fail(s, function, s->block.message);
    memcpy(s->setup_value, s->value, sizeof s->value);
    memcpy(s->setup_text, s->text, sizeof s->text);
    s->built = 1;
    return 0;
}

static int start_outputs(ShellInstance *s, const char *function) {
    if (ensure_built(s, function) != 0) return -1;
    if (block_start_outputs(&s->block) != 0) return shell_fail(s, function, s->block.message);
    return 0;
}

int shell_enter_initialization(ShellInstance *s, const char *function, double start_time) {
    if (s->phase != SHELL_INSTANTIATED) return shell_fail(s, function, "not after instantiation");
    s->start_time = s->time = start_time;
    s->phase = SHELL_INITIALIZATION;
    return 0;
}

int shell_exit_initialization(ShellInstance *s, const char *function) {
    if (s->phase != SHELL_INITIALIZATION) return shell_fail(s, function, "not in initialization mode");
    if (start_outputs(s, function) != 0) {
        s->phase = SHELL_FAILED;
        return -1;
    }
    s->held = 1;
    s->phase = SHELL_STEPPING;
    return 0;
}

int shell_do_step(ShellInstance *s, const char *function, double t, double h) {
    if (s->phase != SHELL_STEPPING) return shell_fail(s, function, "not after initialization");
    if (!(h > 0.0)) return shell_fail(s, function, "the step size must be positive");
    if (block_step(&s->block, t, h) != 0) {
        s->phase = SHELL_FAILED;
        return shell_fail(s, function, s->block.message);
    }
    s->time = t + h;
    return 0;
}

/* ---- values ------------------------------------------------------------------------ */

static const char *type_name(int type) {
    static const char *names[] = {"Real", "Integer", "Boolean", "String"};
    return names[type];
}

static int check_vr(ShellInstance *s, const char *function, unsigned vr, int type) {
    char reason[160];
    if (vr >= BLOCK_NVARIABLES) {
        snprintf(reason, sizeof reason, "no variable has the value reference %u", vr);
        return shell_fail(s, function, reason);
    }
    if (block_variables[vr].type != type) {
        snprintf(reason, sizeof reason, "%s is a %s variable, not a %s one", block_variables[vr].name,
                 type_name(block_variables[vr].type), type_name(type));
        return shell_fail(s, function, reason);
    }
    return 0;
}

static int readable(ShellInstance *s, const char *function, unsigned vr) {
    int causality = block_variables[vr].causality;
    if (s->phase == SHELL_FAILED) return shell_fail(s, function, "the instance failed before");
    if ((causality == BLOCK_OUTPUT || causality == BLOCK_LOCAL) && !s->held) return start_outputs(s, function);
    return 0;
}

static int writable(ShellInstance *s, const char *function, unsigned vr) {
    char reason[200];
    int causality = block_variables[vr].causality;
    if (causality == BLOCK_INPUT) return 0;
    if (causality == BLOCK_PARAMETER) {
        if (s->phase == SHELL_INSTANTIATED || s->phase == SHELL_INITIALIZATION) return 0;
        snprintf(reason, sizeof reason, "the parameter %s is fixed after initialization", block_variables[vr].name);
        return shell_fail(s, function, reason);
    }
    snprintf(reason, sizeof reason, "%s is not an input or a parameter", block_variables[vr].name);
    return shell_fail(s, function, reason);
}

int shell_get(ShellInstance *s, const char *function, unsigned vr, int type, double *value) {
    if (check_vr(s, function, vr, type) != 0 || readable(s, function, vr) != 0) return -1;
    *value = block_variables[vr].causality == BLOCK_INDEPENDENT ? s->time : s->value[vr];
    return 0;
}

int shell_set(ShellInstance *s, const char *function, unsigned vr, int type, double value) {
    if (check_vr(s, function, vr, type) != 0 || writable(s, function, vr) != 0) return -1;
    s->value[vr] = type == BLOCK_BOOLEAN ? (value != 0.0) : value;
    return 0;
}

int shell_get_text(ShellInstance *s, const char *function, unsigned vr, const char **value) {
    if (check_vr(s, function, vr, BLOCK_STRING) != 0 || readable(s, function, vr) != 0) return -1;
    *value = s->text[block_variables[vr].slot];
    return 0;
}

int shell_set_text(ShellInstance *s, const char *function, unsigned vr, const char *value) {
    if (check_vr(s, function, vr, BLOCK_STRING) != 0 || writable(s, function, vr) != 0) return -1;
    if (!value || strlen(value) >= BLOCK_TEXT_MAX) return shell_fail(s, function, "no string, or one too long");
    strcpy(s->text[block_variables[vr].slot], value);
    return 0;
}

/* ---- FMU states ---------------------------------------------------------------------- */

typedef struct {
    unsigned magic;
    int built, held, phase;
    double time, start_time;
    double value[BLOCK_NVARIABLES];
    char text[BLOCK_NTEXTS + 1][BLOCK_TEXT_MAX];
    double state[1]; /* the block's state: block_state() bytes (double: aligned) */
} Snapshot;

static size_t state_bytes(ShellInstance *s) {
    size_t bytes = 0;
    block_state(s->block.data, &bytes);
    return bytes;
}

static size_t snapshot_size(ShellInstance *s) { return offsetof(Snapshot, state) + state_bytes(s); }

static void *snapshot_new(ShellInstance *s) { return calloc(1, snapshot_size(s) + sizeof(double)); }

int shell_snapshot_get(ShellInstance *s, const char *function, void **snapshot) {
    Snapshot *shot;
    size_t bytes;
    void *state;
    if (!*snapshot && !(*snapshot = snapshot_new(s))) return shell_fail(s, function, "out of memory");
    shot = *snapshot;
    state = block_state(s->block.data, &bytes);
    shot->magic = SNAPSHOT_MAGIC;
    shot->built = s->built;
    shot->held = s->held;
    shot->phase = s->phase;
    shot->time = s->time;
    shot->start_time = s->start_time;
    memcpy(shot->value, s->value, sizeof s->value);
    memcpy(shot->text, s->text, sizeof s->text);
    memcpy(shot->state, state, bytes);
    return 0;
}

int shell_snapshot_restore(ShellInstance *s, const char *function, const void *snapshot) {
    const Snapshot *shot = snapshot;
    size_t bytes;
    void *state;
    if (!shot || shot->magic != SNAPSHOT_MAGIC) return shell_fail(s, function, "not a state of this FMU");
    memcpy(s->value, shot->value, sizeof s->value);
    memcpy(s->text, shot->text, sizeof s->text);
    s->time = shot->time;
    s->start_time = shot->start_time;
    s->phase = (ShellPhase)shot->phase;
    s->held = shot->held;
    if (shot->built) {
        if (ensure_built(s, function) != 0) return -1; /* a no-op when the parameters are the ones built */
        state = block_state(s->block.data, &bytes);
        memcpy(state, shot->state, bytes);
    }
    return 0;
}

void shell_snapshot_free(void *snapshot) { free(snapshot); }

size_t shell_serialized_size(ShellInstance *s) { return snapshot_size(s); }

int shell_serialize(ShellInstance *s, const char *function, const void *snapshot, unsigned char *bytes,
                    size_t size) {
    if (!snapshot || size != snapshot_size(s)) return shell_fail(s, function, "no state or a wrong buffer size");
    memcpy(bytes, snapshot, size);
    return 0;
}

int shell_deserialize(ShellInstance *s, const char *function, const unsigned char *bytes, size_t size,
                      void **snapshot) {
    unsigned magic;
    if (size != snapshot_size(s)) return shell_fail(s, function, "not a state of this FMU (wrong size)");
    memcpy(&magic, bytes, sizeof magic);
    if (magic != SNAPSHOT_MAGIC) return shell_fail(s, function, "not a state of this FMU");
    if (!*snapshot && !(*snapshot = snapshot_new(s))) return shell_fail(s, function, "out of memory");
    memcpy(*snapshot, bytes, size);
    return 0;
}
