/* A minimal FMI 2.0 co-simulation host in C, for tests: no Python, no LD_PRELOAD.
 *
 *   fmu_host BINARY RESOURCE_URI GUID STEP_SIZE STEPS VR [VR ...]
 *
 * Instantiates, initialises, takes STEPS steps of STEP_SIZE from t = 0, prints "vr value" for
 * every VR (Real), terminates and frees. Exit code 0 on success, non-zero naming the failing call.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list args;
    (void)env;
    (void)category;
    va_start(args, message);
    fprintf(stderr, "[%d] %s: ", status, name);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

#define LOAD(name)                                                  \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);             \
    if (!name) {                                                    \
        fprintf(stderr, "missing %s\n", #name);                     \
        return 2;                                                   \
    }
#define CHECK(call)                                                 \
    if ((call) > fmi2Warning) {                                     \
        fprintf(stderr, "%s failed\n", #call);                      \
        return 4;                                                   \
    }

int main(int argc, char **argv) {
    if (argc < 7) {
        fprintf(stderr, "usage: fmu_host BINARY RESOURCE_URI GUID STEP_SIZE STEPS VR [VR ...]\n");
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2GetReal) LOAD(fmi2Terminate) LOAD(fmi2FreeInstance)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("c_host", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        return 3;
    }
    double h = atof(argv[4]);
    int steps = atoi(argv[5]);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k < steps; k++) CHECK(fmi2DoStep(c, k * h, h, fmi2True))
    for (int i = 6; i < argc; i++) {
        fmi2ValueReference vr = (fmi2ValueReference)atoi(argv[i]);
        fmi2Real value;
        CHECK(fmi2GetReal(c, &vr, 1, &value))
        printf("%u %.17g\n", vr, value);
    }
    CHECK(fmi2Terminate(c))
    fmi2FreeInstance(c);
    dlclose(lib);
    return 0;
}
