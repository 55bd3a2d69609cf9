/* FMI 2.0 shim in front of pythonfmu's binary (compiled by build.py, one per FMU).
 *
 * 1. Python slaves report model errors (bad parameter, collision, ...) by logging a message with
 *    status fmi2Error; pythonfmu itself can only return fmi2Discard for them, which FMPy and other
 *    masters treat as a quiet early stop. The shim returns fmi2Error from any call during which
 *    the instance logged an error, so hosts see a real error together with the message.
 * 2. pythonfmu's binary takes Python's symbols from the host process. Unless the host already
 *    provides them, the shim loads the build environment's libpython with RTLD_GLOBAL first,
 *    sets PYTHONHOME (unless set) to its prefix and puts the build environment's site-packages
 *    on PYTHONPATH, starts the interpreter and
 *    releases the GIL, so C and C++ hosts can load the FMU without any set-up.
 *
 * 3. Warnings and errors always reach the host's logger; OK-status messages only while the host
 *    has logging on (pythonfmu itself drops all messages, errors included, while it is off). The
 *    message is passed formatted, as the format string with '%' doubled and no further arguments.
 *
 * Every other call is forwarded unchanged to <modelIdentifier>_pythonfmu.so next to this file.
 * Build-time defines: SHIM_INNER (file name of the inner library), SHIM_LIBPYTHON (path),
 * SHIM_SITE (the build environment's site-packages, ':'-separated), SHIM_HOME (its base prefix).
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions callbacks;      /* handed to the inner FMU: our logger */
    fmi2CallbackLogger host_logger;
    fmi2ComponentEnvironment host_env;
    int error_logged;
    int host_logging_on;                  /* the host's wish for OK-status (debug) messages */
} Shim;

static void *inner_lib = NULL;
static int live_instances = 0;

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    if (status == fmi2Error) s->error_logged = 1;
    if (!s->host_logger || (status == fmi2OK && !s->host_logging_on)) return;
    char text[8192], escaped[2 * sizeof text];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    /* pass the formatted text as the format, '%' escaped, without variadic arguments: hosts that
     * cannot read varargs (a ctypes callback without FMPy's process-global proxy) still get it */
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    s->host_logger(s->host_env, name, status, category, escaped);
}

static int load_inner(void) {
    if (inner_lib) return 1;
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        /* A host without Python: make libpython's symbols global for pythonfmu and numpy, and let the
         * interpreter pythonfmu starts find the build environment's packages (numpy, scipy). */
        void *python = dlopen(SHIM_LIBPYTHON, RTLD_NOW | RTLD_GLOBAL);
        if (python == NULL) {
            fprintf(stderr, "FMU shim: cannot load %s: %s\n", SHIM_LIBPYTHON, dlerror());
            return 0;
        }
        int (*is_initialized)(void) = (int (*)(void))dlsym(python, "Py_IsInitialized");
        void (*initialize)(int) = (void (*)(int))dlsym(python, "Py_InitializeEx");
        void *(*save_thread)(void) = (void *(*)(void))dlsym(python, "PyEval_SaveThread");
        if (!is_initialized || !initialize || !save_thread) return 0;
        if (!is_initialized()) {
            /* the standard library of the libpython loaded above, whatever python3 is on PATH */
            setenv("PYTHONHOME", SHIM_HOME, 0);
            const char *old = getenv("PYTHONPATH");
            size_t size = strlen(SHIM_SITE) + (old ? strlen(old) + 2 : 1);
            char *path = (char *)malloc(size);
            if (path) {
                snprintf(path, size, old && *old ? "%s:%s" : "%s", SHIM_SITE, old ? old : "");
                setenv("PYTHONPATH", path, 1);
                free(path);
            }
            /* Start the interpreter here and release the GIL: pythonfmu then finds Python running
             * and never finalises it (finalising with numpy loaded corrupts the heap at exit). */
            initialize(0);
            save_thread();
        }
    }
    Dl_info info;
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) return 0;
    char path[4096];
    const char *slash = strrchr(info.dli_fname, '/');
    size_t dir = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
    if (dir + strlen(SHIM_INNER) + 1 > sizeof path) return 0;
    memcpy(path, info.dli_fname, dir);
    strcpy(path + dir, SHIM_INNER);
    inner_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!inner_lib) fprintf(stderr, "FMU shim: cannot load %s: %s\n", path, dlerror());
    return inner_lib != NULL;
}

#define INNER(name) ((name##TYPE *)dlsym(inner_lib, #name))

/* Forward a call on an instance; promote a logged error to fmi2Error. The inner library stays
 * loaded for the life of the process, so each function's address is looked up once. */
#define FORWARD(name, ...)                                                    \
    {                                                                         \
        static name##TYPE *inner_function = NULL;                             \
        Shim *s = (Shim *)c;                                                  \
        if (!s) return fmi2Error;                                             \
        if (!inner_function) inner_function = INNER(name);                    \
        s->error_logged = 0;                                                  \
        fmi2Status status = inner_function(s->inner, ##__VA_ARGS__);          \
        if (s->error_logged && status < fmi2Error) status = fmi2Error;        \
        return status;                                                        \
    }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    if (!load_inner()) return NULL;
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    s->callbacks = *functions;
    s->host_logger = functions->logger;
    s->host_env = functions->componentEnvironment;
    s->callbacks.logger = shim_logger;
    s->callbacks.componentEnvironment = s;
    s->host_logging_on = loggingOn;
    /* pythonfmu drops every message while logging is off, errors included: keep it on and filter
     * OK-status messages here instead. */
    s->inner = INNER(fmi2Instantiate)(instanceName, fmuType, guid, resourceLocation, &s->callbacks,
                                      visible, fmi2True);
    if (!s->inner) {
        free(s);
        return NULL;
    }
    live_instances++;
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!s) return;
    INNER(fmi2FreeInstance)(s->inner);
    free(s);
    /* pythonfmu's exit-time destructor uses its global PyState after the C++ runtime destroyed it
     * (a use-after-free that corrupts the heap when a C host exits): release it with the last
     * instance, so nothing is left for the exit handlers. */
    if (--live_instances == 0) {
        void (*release)(void) = (void (*)(void))dlsym(inner_lib, "finalizePythonInterpreter");
        if (release) release();
    }
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    Shim *s = (Shim *)c;
    if (!s) return fmi2Error;
    (void)n;
    (void)cats;
    s->host_logging_on = on;
    return INNER(fmi2SetDebugLogging)(s->inner, fmi2True, 0, NULL);
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
    FORWARD(fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)
fmi2Status fmi2EnterInitializationMode(fmi2Component c) FORWARD(fmi2EnterInitializationMode)
fmi2Status fmi2ExitInitializationMode(fmi2Component c) FORWARD(fmi2ExitInitializationMode)
fmi2Status fmi2Terminate(fmi2Component c) FORWARD(fmi2Terminate)
fmi2Status fmi2Reset(fmi2Component c) FORWARD(fmi2Reset)
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
    FORWARD(fmi2GetReal, vr, nvr, value)
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
    FORWARD(fmi2GetInteger, vr, nvr, value)
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
    FORWARD(fmi2GetBoolean, vr, nvr, value)
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
    FORWARD(fmi2GetString, vr, nvr, value)
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
    FORWARD(fmi2SetReal, vr, nvr, value)
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
    FORWARD(fmi2SetInteger, vr, nvr, value)
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
    FORWARD(fmi2SetBoolean, vr, nvr, value)
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
    FORWARD(fmi2SetString, vr, nvr, value)
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) FORWARD(fmi2GetFMUstate, state)
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) FORWARD(fmi2SetFMUstate, state)
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) FORWARD(fmi2FreeFMUstate, state)
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
    FORWARD(fmi2SerializedFMUstateSize, state, size)
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
    FORWARD(fmi2SerializeFMUstate, state, bytes, size)
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
    FORWARD(fmi2DeSerializeFMUstate, bytes, size, state)
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
    FORWARD(fmi2GetDirectionalDerivative, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown)
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
    FORWARD(fmi2SetRealInputDerivatives, vr, nvr, order, value)
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
    FORWARD(fmi2GetRealOutputDerivatives, vr, nvr, order, value)
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
    FORWARD(fmi2DoStep, t, h, noSetPrior)
fmi2Status fmi2CancelStep(fmi2Component c) FORWARD(fmi2CancelStep)
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) FORWARD(fmi2GetStatus, k, v)
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) FORWARD(fmi2GetRealStatus, k, v)
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
    FORWARD(fmi2GetIntegerStatus, k, v)
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
    FORWARD(fmi2GetBooleanStatus, k, v)
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
    FORWARD(fmi2GetStringStatus, k, v)
