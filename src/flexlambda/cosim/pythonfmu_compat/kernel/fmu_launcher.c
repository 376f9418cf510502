/* The binary a pythonfmu FMU ships: it checks for the Python the FMU needs, then forwards every
 * FMI 2.0 function to pythonfmu's own binary, which lies beside it (renamed, see launcher.py).
 *
 * Why: pythonfmu's binary is not linked to libpython. In a Python process that is right (the
 * interpreter is there); in any other host it fails with `undefined symbol: _Py_NoneStruct`, or,
 * with libpython preloaded but no usable Python around it, with `No module named 'encodings'`
 * (a fatal error) or an import error that nobody logs. And once it has started the interpreter
 * itself, its guard finalizes it at exit, which crashes in scipy's module teardown.
 *
 * So, at the first fmi2Instantiate, this launcher reads what the FMU needs from the text file
 * beside it (STEM.needs: the libpython it was built with, the Python version, the packages it
 * imports) and
 *   1. uses the interpreter already in the process if there is one (a Python host); otherwise it
 *      loads libpython from $FLEXLAMBDA_LIBPYTHON, else the build's path, else by its soname;
 *   2. starts the interpreter itself when nobody has (Py_InitializeFromConfig, which reports a
 *      failure instead of aborting), checks the Python version and imports the packages; it never
 *      finalizes that interpreter (the process's exit reclaims it), so the wrapper's guard owns
 *      nothing and there is no teardown to crash in;
 *   3. on any failure reports one line through the FMI logger and stderr that says what the FMU
 *      needs and how to provide it, and fails the instantiation.
 * When the last instance is freed it empties the wrapper's static interpreter guard
 * (finalizePythonInterpreter, see wrapper_guard.py, point 4), so nothing is released at exit.
 *
 * Plain C with libc, libdl and libpthread (all in glibc); the few FMI and CPython types used are
 * declared here. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status; /* fmi2OK 0, fmi2Warning 1, fmi2Discard 2, fmi2Error 3, fmi2Fatal 4 */
typedef int fmi2StatusKind;
typedef int fmi2Type;
enum { fmi2OK = 0, fmi2Warning = 1, fmi2Error = 3 };

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

/* ---- what the FMU needs (STEM.needs, key=value lines written by the builder) ---------------- */
#define TEXT 1024
static struct {
    char wrapped[TEXT];        /* pythonfmu's binary, a file name beside this one */
    char libpython[TEXT];      /* soname, e.g. libpython3.11.so.1.0 */
    char libpython_path[TEXT]; /* where the build's libpython was (tried before the soname) */
    char python[TEXT];         /* major.minor, e.g. 3.11 */
    char packages[TEXT];       /* for the message: "numpy 2.4.6, scipy 1.17.1" */
    char modules[TEXT];        /* imported at start-up, space-separated */
} needs;
static char here[TEXT]; /* this binary's folder */
static char stem[TEXT]; /* this binary's file name without .so */

#define ENV_LIBPYTHON "FLEXLAMBDA_LIBPYTHON"

static int read_needs(char *error, size_t size) {
    Dl_info info;
    if (!dladdr((void *)&read_needs, &info) || !info.dli_fname) {
        snprintf(error, size, "the FMU binary cannot find its own path");
        return 0;
    }
    snprintf(here, sizeof here, "%s", info.dli_fname);
    char *slash = strrchr(here, '/');
    const char *name = slash ? slash + 1 : here;
    snprintf(stem, sizeof stem, "%s", name);
    char *dot = strstr(stem, ".so");
    if (dot)
        *dot = 0;
    if (slash)
        *slash = 0;
    else
        snprintf(here, sizeof here, ".");
    char path[2 * TEXT + 16];
    snprintf(path, sizeof path, "%s/%s.needs", here, stem);
    FILE *file = fopen(path, "r");
    if (!file) {
        snprintf(error, size, "%s is missing: the FMU is incomplete (rebuild it)", path);
        return 0;
    }
    char line[2 * TEXT];
    while (fgets(line, sizeof line, file)) {
        line[strcspn(line, "\r\n")] = 0;
        char *value = strchr(line, '=');
        if (!value)
            continue;
        *value++ = 0;
        char *slot = !strcmp(line, "wrapped") ? needs.wrapped
                     : !strcmp(line, "libpython") ? needs.libpython
                     : !strcmp(line, "libpython_path") ? needs.libpython_path
                     : !strcmp(line, "python") ? needs.python
                     : !strcmp(line, "packages") ? needs.packages
                     : !strcmp(line, "modules") ? needs.modules
                     : NULL;
        if (slot)
            snprintf(slot, TEXT, "%s", value);
    }
    fclose(file);
    if (!needs.wrapped[0]) {
        snprintf(error, size, "%s names no wrapped binary: the FMU is broken (rebuild it)", path);
        return 0;
    }
    return 1;
}

/* What the FMU needs and how to provide it, for the end of every message. */
static void how_to_provide(char *out, size_t size) {
    snprintf(out, size,
             "this FMU runs Python code: it needs %s (Python %s) with %s; start the host with "
             "LD_PRELOAD=/path/to/%s (or %s=that path) and PYTHONHOME=<that Python's prefix>, plus "
             "PYTHONPATH=<a site-packages folder with those packages> if they are not in that prefix",
             needs.libpython[0] ? needs.libpython : "libpython", needs.python[0] ? needs.python : "3",
             needs.packages[0] ? needs.packages : "no third-party packages",
             needs.libpython[0] ? needs.libpython : "libpython", ENV_LIBPYTHON);
}

/* ---- the CPython functions used, looked up at run time ------------------------------------ */
typedef struct { int type; const char *func; const char *err_msg; int exitcode; } PyStatus;
typedef void PyObject;
static struct {
    int (*IsInitialized)(void);
    const char *(*GetVersion)(void);
    void (*ConfigInitPythonConfig)(void *);
    PyStatus (*InitializeFromConfig)(const void *);
    void (*ConfigClear)(void *);
    int (*StatusException)(PyStatus);
    PyObject *(*ImportModule)(const char *);
    void (*DecRef)(PyObject *);
    void (*ErrFetch)(PyObject **, PyObject **, PyObject **);
    PyObject *(*ObjectStr)(PyObject *);
    const char *(*UnicodeAsUTF8)(PyObject *);
    PyObject *(*SysGetObject)(const char *);
    void *(*EvalSaveThread)(void);
} py;

static int bind_python(void *library) {
    void *from = library ? library : RTLD_DEFAULT;
#define BIND(field, name) (*(void **)&py.field = dlsym(from, name))
    BIND(IsInitialized, "Py_IsInitialized");
    BIND(GetVersion, "Py_GetVersion");
    BIND(ConfigInitPythonConfig, "PyConfig_InitPythonConfig");
    BIND(InitializeFromConfig, "Py_InitializeFromConfig");
    BIND(ConfigClear, "PyConfig_Clear");
    BIND(StatusException, "PyStatus_Exception");
    BIND(ImportModule, "PyImport_ImportModule");
    BIND(DecRef, "Py_DecRef");
    BIND(ErrFetch, "PyErr_Fetch");
    BIND(ObjectStr, "PyObject_Str");
    BIND(UnicodeAsUTF8, "PyUnicode_AsUTF8");
    BIND(SysGetObject, "PySys_GetObject");
    BIND(EvalSaveThread, "PyEval_SaveThread");
#undef BIND
    return py.IsInitialized && py.GetVersion && py.ConfigInitPythonConfig && py.InitializeFromConfig &&
           py.ConfigClear && py.StatusException && py.ImportModule && py.DecRef && py.ErrFetch &&
           py.ObjectStr && py.UnicodeAsUTF8 && py.SysGetObject && py.EvalSaveThread;
}

/* Load libpython into the global scope (the wrapper and every extension module link against it
 * by name): the path in $FLEXLAMBDA_LIBPYTHON if set, else the build's path, else the soname. */
static void *load_libpython(char *tried, size_t size) {
    const char *candidates[3];
    int n = 0;
    const char *forced = getenv(ENV_LIBPYTHON);
    if (forced && forced[0])
        candidates[n++] = forced;
    else {
        if (needs.libpython_path[0])
            candidates[n++] = needs.libpython_path;
        if (needs.libpython[0])
            candidates[n++] = needs.libpython;
    }
    tried[0] = 0;
    for (int i = 0; i < n; i++) {
        void *library = dlopen(candidates[i], RTLD_NOW | RTLD_GLOBAL);
        if (library)
            return library;
        size_t used = strlen(tried);
        snprintf(tried + used, size - used, "%s%s", used ? "; " : "", dlerror());
    }
    if (!n)
        snprintf(tried, size, "no libpython recorded and %s not set", ENV_LIBPYTHON);
    return NULL;
}

/* The current Python exception as text (and cleared). */
static void exception_text(char *out, size_t size) {
    PyObject *type = NULL, *value = NULL, *trace = NULL;
    py.ErrFetch(&type, &value, &trace);
    PyObject *text = value ? py.ObjectStr(value) : NULL;
    const char *utf8 = text ? py.UnicodeAsUTF8(text) : NULL;
    snprintf(out, size, "%s", utf8 ? utf8 : "an error without a message");
    if (text)
        py.DecRef(text);
    if (type)
        py.DecRef(type);
    if (value)
        py.DecRef(value);
    if (trace)
        py.DecRef(trace);
}

static void python_prefix(char *out, size_t size) {
    PyObject *prefix = py.SysGetObject("prefix"); /* borrowed */
    const char *utf8 = prefix ? py.UnicodeAsUTF8(prefix) : NULL;
    snprintf(out, size, "%s", utf8 ? utf8 : "?");
}

/* Where Python looked for its standard library, from its own account of a failed start. */
static void stdlib_dir(FILE *file, char *out, size_t size) {
    static const char key[] = "stdlib dir = ";
    char line[TEXT];
    out[0] = 0;
    rewind(file);
    while (fgets(line, sizeof line, file)) {
        line[strcspn(line, "\r\n")] = 0;
        char *found = strstr(line, key);
        if (found)
            snprintf(out, size, "%s", found + sizeof key - 1);
    }
}

/* Start the interpreter nobody has started, with Python's own report held back: a failed start
 * prints a page of path configuration before the error, and the FMU's message says it in one line. */
static int start_python(char *error, size_t size) {
    static _Alignas(16) unsigned char config[16384]; /* PyConfig is far smaller in every 3.x */
    memset(config, 0, sizeof config);
    py.ConfigInitPythonConfig(config);
    FILE *held = tmpfile();
    int saved = -1;
    if (held) {
        fflush(stderr);
        saved = dup(2);
        dup2(fileno(held), 2);
    }
    PyStatus status = py.InitializeFromConfig(config);
    py.ConfigClear(config);
    char said[TEXT] = "";
    if (held) {
        fflush(stderr);
        dup2(saved, 2);
        close(saved);
        stdlib_dir(held, said, sizeof said);
        if (!py.StatusException(status)) { /* a start that worked passes on what it said */
            char line[TEXT];
            rewind(held);
            while (fgets(line, sizeof line, held))
                fputs(line, stderr);
        }
        fclose(held);
    }
    if (py.StatusException(status)) {
        snprintf(error, size, "Python could not start: %s%s%s%s", status.err_msg ? status.err_msg : "an error",
                 said[0] ? " (no usable standard library at " : "", said, said[0] ? ")" : "");
        return 0;
    }
    return 1;
}

/* Import each needed module; the first that fails is the error. */
static int import_needed(char *error, size_t size) {
    char modules[TEXT];
    snprintf(modules, sizeof modules, "%s", needs.modules);
    for (char *name = strtok(modules, " "); name; name = strtok(NULL, " ")) {
        PyObject *module = py.ImportModule(name);
        if (!module) {
            char why[TEXT], prefix[TEXT];
            exception_text(why, sizeof why);
            python_prefix(prefix, sizeof prefix);
            snprintf(error, size, "the Python at %s (sys.prefix) cannot import %s (%s)", prefix, name, why);
            return 0;
        }
        py.DecRef(module);
    }
    return 1;
}

static int version_fits(char *error, size_t size) {
    const char *running = py.GetVersion();
    size_t n = strlen(needs.python);
    if (!n || (!strncmp(running, needs.python, n) && (running[n] == '.' || running[n] == ' ' || !running[n])))
        return 1;
    char version[64];
    snprintf(version, sizeof version, "%s", running);
    version[strcspn(version, " ")] = 0;
    snprintf(error, size, "the host runs Python %s, and this FMU's compiled parts are for Python %s", version,
             needs.python);
    return 0;
}

/* ---- forwarding ----------------------------------------------------------------------------- */
static void *wrapped;
static int live; /* instances not freed yet */
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER; /* hosts may instantiate from several threads */
static void (*reset_guard)(void);

#define FORWARDED(X)                                                                                           \
    X(fmi2Status, fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]),    \
      (c, on, n, cats))                                                                                        \
    X(fmi2Status, fmi2SetupExperiment,                                                                         \
      (fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef, fmi2Real t1),       \
      (c, tolDef, tol, t0, stopDef, t1))                                                                       \
    X(fmi2Status, fmi2EnterInitializationMode, (fmi2Component c), (c))                                          \
    X(fmi2Status, fmi2ExitInitializationMode, (fmi2Component c), (c))                                           \
    X(fmi2Status, fmi2Terminate, (fmi2Component c), (c))                                                        \
    X(fmi2Status, fmi2Reset, (fmi2Component c), (c))                                                            \
    X(fmi2Status, fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),        \
      (c, vr, n, v))                                                                                           \
    X(fmi2Status, fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),  \
      (c, vr, n, v))                                                                                           \
    X(fmi2Status, fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),  \
      (c, vr, n, v))                                                                                           \
    X(fmi2Status, fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),    \
      (c, vr, n, v))                                                                                           \
    X(fmi2Status, fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),  \
      (c, vr, n, v))                                                                                           \
    X(fmi2Status, fmi2SetInteger,                                                                              \
      (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]), (c, vr, n, v))        \
    X(fmi2Status, fmi2SetBoolean,                                                                              \
      (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]), (c, vr, n, v))        \
    X(fmi2Status, fmi2SetString,                                                                               \
      (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]), (c, vr, n, v))         \
    X(fmi2Status, fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))                                 \
    X(fmi2Status, fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))                                  \
    X(fmi2Status, fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))                                \
    X(fmi2Status, fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (c, s, n))         \
    X(fmi2Status, fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n),            \
      (c, s, b, n))                                                                                            \
    X(fmi2Status, fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s),   \
      (c, b, n, s))                                                                                            \
    X(fmi2Status, fmi2GetDirectionalDerivative,                                                                \
      (fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz,      \
       const fmi2Real du[], fmi2Real dz[]),                                                                    \
      (c, u, nu, z, nz, du, dz))                                                                               \
    X(fmi2Status, fmi2SetRealInputDerivatives,                                                                 \
      (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],                    \
       const fmi2Real v[]),                                                                                    \
      (c, vr, n, order, v))                                                                                    \
    X(fmi2Status, fmi2GetRealOutputDerivatives,                                                                \
      (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real v[]),     \
      (c, vr, n, order, v))                                                                                    \
    X(fmi2Status, fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior),               \
      (c, t, h, noSetPrior))                                                                                   \
    X(fmi2Status, fmi2CancelStep, (fmi2Component c), (c))                                                      \
    X(fmi2Status, fmi2GetStatus, (fmi2Component c, fmi2StatusKind k, fmi2Status *v), (c, k, v))               \
    X(fmi2Status, fmi2GetRealStatus, (fmi2Component c, fmi2StatusKind k, fmi2Real *v), (c, k, v))             \
    X(fmi2Status, fmi2GetIntegerStatus, (fmi2Component c, fmi2StatusKind k, fmi2Integer *v), (c, k, v))       \
    X(fmi2Status, fmi2GetBooleanStatus, (fmi2Component c, fmi2StatusKind k, fmi2Boolean *v), (c, k, v))       \
    X(fmi2Status, fmi2GetStringStatus, (fmi2Component c, fmi2StatusKind k, fmi2String *v), (c, k, v))

#define POINTER(ret, name, params, args) static ret(*real_##name) params;
FORWARDED(POINTER)
static fmi2Component (*real_fmi2Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
static void (*real_fmi2FreeInstance)(fmi2Component);

#define DEFINE(ret, name, params, args)                                                                        \
    __attribute__((visibility("default"))) ret name params {                                                   \
        return real_##name ? real_##name args : fmi2Error;                                                      \
    }
FORWARDED(DEFINE)

/* Load pythonfmu's binary beside this one, once the interpreter is there. */
static int load_wrapped(char *error, size_t size) {
    char path[2 * TEXT + 2];
    snprintf(path, sizeof path, "%s/%s", here, needs.wrapped);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        snprintf(error, size, "cannot load %s: %s", path, dlerror());
        return 0;
    }
#define RESOLVE(ret, name, params, args) *(void **)&real_##name = dlsym(library, #name);
    FORWARDED(RESOLVE)
#undef RESOLVE
    *(void **)&real_fmi2Instantiate = dlsym(library, "fmi2Instantiate");
    *(void **)&real_fmi2FreeInstance = dlsym(library, "fmi2FreeInstance");
    *(void **)&reset_guard = dlsym(library, "finalizePythonInterpreter");
    if (!real_fmi2Instantiate || !real_fmi2FreeInstance) {
        snprintf(error, size, "%s is not an FMI 2.0 binary", path);
        return 0;
    }
    wrapped = library;
    return 1;
}

/* Everything before the first instantiation; 0 with `error` set when the FMU cannot run here. */
static int prepare(char *error, size_t size) {
    if (wrapped)
        return 1;
    char why[3 * TEXT];
    if (!needs.wrapped[0] && !read_needs(error, size))
        return 0;
    void *library = NULL;
    if (!bind_python(NULL)) { /* no interpreter in the process: load the FMU's libpython */
        library = load_libpython(why, sizeof why);
        if (!library) {
            snprintf(error, size, "no Python in this host process and none could be loaded (%s)", why);
            return 0;
        }
        if (!bind_python(library)) {
            snprintf(error, size, "the libpython loaded lacks the functions of Python 3.8 or later");
            return 0;
        }
    }
    if (!version_fits(error, size))
        return 0;
    if (!py.IsInitialized()) {
        /* Ours to start and never to finalize; the wrapper's guard then owns nothing. */
        if (!start_python(error, size) || !import_needed(error, size))
            return 0;
        py.EvalSaveThread(); /* the wrapper takes the GIL at every call, from any thread */
    }
    return load_wrapped(error, size);
}

static void report(const fmi2CallbackFunctions *callbacks, fmi2String instance, const char *error) {
    char help[4 * TEXT], line[10 * TEXT];
    how_to_provide(help, sizeof help);
    snprintf(line, sizeof line, "%s: %s; %s", stem[0] ? stem : "FMU", error, help);
    fprintf(stderr, "%s\n", line);
    fflush(stderr);
    if (callbacks && callbacks->logger)
        callbacks->logger(callbacks->componentEnvironment, instance ? instance : "", fmi2Error, "logStatusError",
                          "%s", line);
}

__attribute__((visibility("default"))) fmi2Component
fmi2Instantiate(fmi2String instance, fmi2Type type, fmi2String guid, fmi2String resources,
                const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging) {
    char error[4 * TEXT];
    pthread_mutex_lock(&lock);
    int ready = prepare(error, sizeof error);
    pthread_mutex_unlock(&lock);
    if (!ready) {
        report(callbacks, instance, error);
        return NULL;
    }
    fmi2Component c = real_fmi2Instantiate(instance, type, guid, resources, callbacks, visible, logging);
    if (c) {
        pthread_mutex_lock(&lock);
        live++;
        pthread_mutex_unlock(&lock);
    }
    return c;
}

__attribute__((visibility("default"))) void fmi2FreeInstance(fmi2Component c) {
    if (!real_fmi2FreeInstance || !c)
        return;
    real_fmi2FreeInstance(c);
    pthread_mutex_lock(&lock);
    if (--live == 0 && reset_guard)
        reset_guard(); /* the wrapper's static guard emptied while it is alive (wrapper_guard.py, 4) */
    pthread_mutex_unlock(&lock);
}

__attribute__((visibility("default"))) const char *fmi2GetTypesPlatform(void) { return "default"; }
__attribute__((visibility("default"))) const char *fmi2GetVersion(void) { return "2.0"; }

/* Hosts that know pythonfmu (our master, wrapper_guard.reset_guard) call this before unloading. */
__attribute__((visibility("default"))) void finalizePythonInterpreter(void) {
    if (reset_guard)
        reset_guard();
}

__attribute__((destructor)) static void unload_wrapped(void) {
    if (wrapped && live == 0)
        dlclose(wrapped);
}
