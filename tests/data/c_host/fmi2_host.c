/* A minimal FMI 2.0 co-simulation host that is not a Python process: it loads an FMU's
 * binary with dlopen, instantiates it, steps it, frees it, unloads it and exits, the way a
 * C or C++ tool would. Plain C, libc and libdl only; the few FMI types are declared here.
 *
 *   fmi2_host BINARY RESOURCE_URI GUID STEPS STEP_SIZE [VR...]
 *
 * Prints "y VR VALUE" for each value reference after the last step; the FMU's log messages
 * go to stdout as "log STATUS CATEGORY: MESSAGE". Exit status: 0 after a clean run, 2 when
 * the binary does not load, 3 when instantiation fails, 4 when an FMI call fails. */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef const char *fmi2String;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*OneArg)(fmi2Component);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef void (*FreeInstance)(fmi2Component);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)name;
    printf("log %d %s: ", status, category ? category : "");
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
    fflush(stdout);
}

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (!found) {
        fprintf(stderr, "host: %s has no %s\n", "the FMU binary", name);
        exit(2);
    }
    return found;
}

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_URI GUID STEPS STEP_SIZE [VR...]\n", argv[0]);
        return 1;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "host: cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = ((Instantiate)symbol(library, "fmi2Instantiate"))("host", 1, argv[3], argv[2], &callbacks,
                                                                        0, 0);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        dlclose(library);
        return 3;
    }
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    int ok = ((SetupExperiment)symbol(library, "fmi2SetupExperiment"))(c, 0, 0.0, 0, 0.0, 0) == 0
             && ((OneArg)symbol(library, "fmi2EnterInitializationMode"))(c) == 0
             && ((OneArg)symbol(library, "fmi2ExitInitializationMode"))(c) == 0;
    for (long k = 0; ok && k < steps; k++)
        ok = ((DoStep)symbol(library, "fmi2DoStep"))(c, k * h, h, 1) == 0;
    for (int i = 6; ok && i < argc; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)atol(argv[i]);
        fmi2Real value = 0;
        ok = ((GetReal)symbol(library, "fmi2GetReal"))(c, &vr, 1, &value) == 0;
        if (ok)
            printf("y %u %.17g\n", vr, value);
    }
    ok = ((OneArg)symbol(library, "fmi2Terminate"))(c) == 0 && ok;
    ((FreeInstance)symbol(library, "fmi2FreeInstance"))(c);
    dlclose(library);
    if (!ok) {
        fprintf(stderr, "host: an FMI call failed\n");
        return 4;
    }
    printf("host: done\n");
    fflush(stdout); /* before exit: what follows is the FMU's teardown, which may crash */
    return 0;
}
