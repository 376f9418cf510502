/* A minimal FMI 3.0 co-simulation host that is not a Python process (fmi2_host.c's twin): it
 * loads an FMU's binary with dlopen, instantiates it, steps it, frees it, unloads it and exits.
 * Plain C, libc and libdl only; the few FMI types are declared here.
 *
 *   fmi3_host BINARY RESOURCE_PATH TOKEN STEPS STEP_SIZE [VR...]
 *
 * Prints "y VR VALUE" for each value reference after the last step; the FMU's log messages
 * go to stdout as "log STATUS CATEGORY: MESSAGE". Exit status: 0 after a clean run, 2 when
 * the binary does not load, 3 when instantiation fails, 4 when an FMI call fails. */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>

typedef void *fmi3Instance;
typedef unsigned int fmi3ValueReference;
typedef int fmi3Status;

typedef void (*LogMessage)(void *, fmi3Status, const char *, const char *);
typedef fmi3Instance (*Instantiate)(const char *, const char *, const char *, bool, bool, bool, bool,
                                    const fmi3ValueReference *, size_t, void *, LogMessage, void *);
typedef fmi3Status (*EnterInitialization)(fmi3Instance, bool, double, double, bool, double);
typedef fmi3Status (*OneArg)(fmi3Instance);
typedef fmi3Status (*DoStep)(fmi3Instance, double, double, bool, bool *, bool *, bool *, double *);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t, double *, size_t);
typedef void (*FreeInstance)(fmi3Instance);

static void logger(void *env, fmi3Status status, const char *category, const char *message) {
    (void)env;
    printf("log %d %s: %s\n", status, category ? category : "", message);
    fflush(stdout);
}

static void *symbol(void *library, const char *name) {
    void *found = dlsym(library, name);
    if (!found) {
        fprintf(stderr, "host: the FMU binary has no %s\n", name);
        exit(2);
    }
    return found;
}

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: %s BINARY RESOURCE_PATH TOKEN STEPS STEP_SIZE [VR...]\n", argv[0]);
        return 1;
    }
    void *library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "host: cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    fmi3Instance c = ((Instantiate)symbol(library, "fmi3InstantiateCoSimulation"))(
        "host", argv[3], argv[2], false, false, false, false, NULL, 0, NULL, logger, NULL);
    if (!c) {
        fprintf(stderr, "host: fmi3InstantiateCoSimulation failed\n");
        dlclose(library);
        return 3;
    }
    long steps = atol(argv[4]);
    double h = atof(argv[5]);
    bool event, terminate, early;
    double last;
    int ok = ((EnterInitialization)symbol(library, "fmi3EnterInitializationMode"))(c, false, 0.0, 0.0, false, 0.0) == 0
             && ((OneArg)symbol(library, "fmi3ExitInitializationMode"))(c) == 0;
    for (long k = 0; ok && k < steps; k++)
        ok = ((DoStep)symbol(library, "fmi3DoStep"))(c, k * h, h, true, &event, &terminate, &early, &last) == 0;
    for (int i = 6; ok && i < argc; i++) {
        fmi3ValueReference vr = (fmi3ValueReference)atol(argv[i]);
        double value = 0;
        ok = ((GetFloat64)symbol(library, "fmi3GetFloat64"))(c, &vr, 1, &value, 1) == 0;
        if (ok)
            printf("y %u %.17g\n", vr, value);
    }
    ok = ((OneArg)symbol(library, "fmi3Terminate"))(c) == 0 && ok;
    ((FreeInstance)symbol(library, "fmi3FreeInstance"))(c);
    dlclose(library);
    if (!ok) {
        fprintf(stderr, "host: an FMI call failed\n");
        return 4;
    }
    printf("host: done\n");
    fflush(stdout);
    return 0;
}
