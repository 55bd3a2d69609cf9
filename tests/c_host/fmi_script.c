/* A scriptable FMI 2.0 co-simulation host in C, for the misuse, fuzz and memory tests: no Python.
 *
 *   fmi_script BINARY RESOURCE_URI GUID < SCRIPT
 *
 * Runs one FMI call per line of SCRIPT on one instance, in order, and prints (flushed) every log
 * message as "log STATUS MESSAGE" and every call's result as "= CALL STATUS" (values read as
 * "v VR VALUE", %.17g). Each call has 10 s (SIGALRM ends the process: a hang). Lines:
 *
 *   instantiate            fmi2Instantiate (a failure prints "= instantiate NULL")
 *   setup START            fmi2SetupExperiment (no tolerance, no stop time)
 *   enter | exit | terminate | reset | free
 *   step T H               fmi2DoStep(T, H)
 *   getr|geti|getb|gets VR...      fmi2GetXxx of those value references
 *   setr|seti|setb|sets VR VALUE ...   fmi2SetXxx (Real: strtod, so nan, inf, 1e300)
 *   getr_null N | setr_null N      fmi2GetReal/fmi2SetReal with NULL arrays and nvr = N
 *   getstate | setstate K | freestate K    FMU state K (0-based, in the order of getstate)
 *   serialize K            fmi2SerializedFMUstateSize + fmi2SerializeFMUstate of state K (kept; one
 *                          result line, the first failing call's)
 *   deserialize [CUT]      fmi2DeSerializeFMUstate of the last serialized bytes, less CUT bytes
 *   deserialize_hex HEX    fmi2DeSerializeFMUstate of these bytes
 *   debug | cancel         fmi2SetDebugLogging(on, no categories) | fmi2CancelStep
 *   status KIND            fmi2GetStatus (KIND s), fmi2GetRealStatus (r), ...Integer (i), ...Boolean (b),
 *                          ...String (t), of fmi2DoStepStatus
 *   dirder | setder | getder   fmi2GetDirectionalDerivative | fmi2SetRealInputDerivatives |
 *                          fmi2GetRealOutputDerivatives, of no variables
 *   rss                    prints "rss KB" (resident set size; no result line)
 *   cycles N               N times instantiate + free, silently (for the memory test)
 *   quit                   exit(0) at once, without fmi2FreeInstance (no result line)
 * At the end of the script: exit(0), also without fmi2FreeInstance unless the script freed.
 */
#include <dlfcn.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

#define MAX_STATES 64
#define MAX_VALUES 4096

static void log_message(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                        fmi2String message, ...) {
    va_list args;
    char text[16384];
    (void)env;
    (void)name;
    (void)category;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    for (char *c = text; *c; c++)
        if (*c == '\n') *c = ' ';
    printf("log %d %s\n", status, text);
    fflush(stdout);
}

static long rss_kb(void) {
    long pages = 0, resident = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (f) {
        if (fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
        fclose(f);
    }
    return resident * (sysconf(_SC_PAGESIZE) / 1024);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(lib, #name);
#define RESULT(what, call)                                                    \
    do {                                                                      \
        alarm(10);                                                            \
        fmi2Status status_ = (call);                                          \
        alarm(0);                                                             \
        printf("= %s %d\n", what, status_);                                   \
        fflush(stdout);                                                       \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 4) {
        fprintf(stderr, "usage: fmi_script BINARY RESOURCE_URI GUID < SCRIPT\n");
        return 1;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationMode) LOAD(fmi2DoStep) LOAD(fmi2Terminate) LOAD(fmi2Reset) LOAD(fmi2FreeInstance)
    LOAD(fmi2GetReal) LOAD(fmi2GetInteger) LOAD(fmi2GetBoolean) LOAD(fmi2GetString)
    LOAD(fmi2SetReal) LOAD(fmi2SetInteger) LOAD(fmi2SetBoolean) LOAD(fmi2SetString)
    LOAD(fmi2GetFMUstate) LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate)
    LOAD(fmi2SerializedFMUstateSize) LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate)
    LOAD(fmi2SetDebugLogging) LOAD(fmi2CancelStep) LOAD(fmi2GetStatus) LOAD(fmi2GetRealStatus)
    LOAD(fmi2GetIntegerStatus) LOAD(fmi2GetBooleanStatus) LOAD(fmi2GetStringStatus)
    LOAD(fmi2GetDirectionalDerivative) LOAD(fmi2SetRealInputDerivatives) LOAD(fmi2GetRealOutputDerivatives)
    fmi2CallbackFunctions callbacks = {log_message, calloc, free, NULL, NULL};
    fmi2Component c = NULL;
    fmi2FMUstate states[MAX_STATES] = {0};
    int n_states = 0;
    char *blob = NULL;
    size_t blob_size = 0;
    static fmi2ValueReference vr[MAX_VALUES];
    static fmi2Real reals[MAX_VALUES];
    static fmi2Integer ints[MAX_VALUES];
    static fmi2String strings[MAX_VALUES];
    static char line[1 << 20];
    while (fgets(line, sizeof line, stdin)) {
        char *words[2 * MAX_VALUES + 2];
        int n = 0;
        for (char *w = strtok(line, " \t\r\n"); w && n < 2 * MAX_VALUES + 1; w = strtok(NULL, " \t\r\n")) words[n++] = w;
        if (n == 0) continue;
        const char *cmd = words[0];
        if (!strcmp(cmd, "instantiate")) {
            alarm(60);
            c = fmi2Instantiate("script", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False, fmi2False);
            alarm(0);
            printf("= instantiate %s\n", c ? "ok" : "NULL");
        } else if (!strcmp(cmd, "cycles") && n > 1) {
            for (long k = atol(words[1]); k > 0; k--) {
                fmi2Component d = fmi2Instantiate("cycle", fmi2CoSimulation, argv[3], argv[2], &callbacks, fmi2False,
                                                  fmi2False);
                if (!d) {
                    printf("= cycles NULL\n");
                    break;
                }
                fmi2FreeInstance(d);
            }
            printf("= cycles done\n");
        } else if (!strcmp(cmd, "rss")) {
            printf("rss %ld\n", rss_kb());
        } else if (!strcmp(cmd, "quit")) {
            fflush(stdout);
            exit(0);
        } else if (!strcmp(cmd, "setup") && n > 1) {
            RESULT("setup", fmi2SetupExperiment(c, fmi2False, 0.0, strtod(words[1], NULL), fmi2False, 0.0));
        } else if (!strcmp(cmd, "enter")) {
            RESULT("enter", fmi2EnterInitializationMode(c));
        } else if (!strcmp(cmd, "exit")) {
            RESULT("exit", fmi2ExitInitializationMode(c));
        } else if (!strcmp(cmd, "terminate")) {
            RESULT("terminate", fmi2Terminate(c));
        } else if (!strcmp(cmd, "reset")) {
            RESULT("reset", fmi2Reset(c));
        } else if (!strcmp(cmd, "free")) {
            alarm(10);
            fmi2FreeInstance(c);
            alarm(0);
            c = NULL;
            printf("= free done\n");
        } else if (!strcmp(cmd, "step") && n > 2) {
            RESULT("step", fmi2DoStep(c, strtod(words[1], NULL), strtod(words[2], NULL), fmi2True));
        } else if (cmd[0] == 'g' && cmd[1] == 'e' && cmd[2] == 't' && strlen(cmd) == 4) {
            size_t m = (size_t)(n - 1);
            for (size_t i = 0; i < m; i++) vr[i] = (fmi2ValueReference)strtoul(words[i + 1], NULL, 10);
            fmi2Status s;
            alarm(10);
            if (cmd[3] == 'r') s = fmi2GetReal(c, vr, m, reals);
            else if (cmd[3] == 'i') s = fmi2GetInteger(c, vr, m, ints);
            else if (cmd[3] == 'b') s = fmi2GetBoolean(c, vr, m, ints);
            else s = fmi2GetString(c, vr, m, strings);
            alarm(0);
            printf("= %s %d\n", cmd, s);
            for (size_t i = 0; s <= fmi2Warning && i < m; i++) {
                if (cmd[3] == 'r') printf("v %u %.17g\n", vr[i], reals[i]);
                else if (cmd[3] == 's') printf("v %u %s\n", vr[i], strings[i] ? strings[i] : "(null)");
                else printf("v %u %d\n", vr[i], ints[i]);
            }
        } else if (cmd[0] == 's' && cmd[1] == 'e' && cmd[2] == 't' && strlen(cmd) == 4) {
            size_t m = (size_t)(n - 1) / 2;
            for (size_t i = 0; i < m; i++) {
                vr[i] = (fmi2ValueReference)strtoul(words[2 * i + 1], NULL, 10);
                reals[i] = strtod(words[2 * i + 2], NULL);
                ints[i] = (fmi2Integer)strtol(words[2 * i + 2], NULL, 10);
                strings[i] = words[2 * i + 2];
            }
            if (cmd[3] == 'r') RESULT(cmd, fmi2SetReal(c, vr, m, reals));
            else if (cmd[3] == 'i') RESULT(cmd, fmi2SetInteger(c, vr, m, ints));
            else if (cmd[3] == 'b') RESULT(cmd, fmi2SetBoolean(c, vr, m, ints));
            else RESULT(cmd, fmi2SetString(c, vr, m, strings));
        } else if (!strcmp(cmd, "getr_null") && n > 1) {
            RESULT(cmd, fmi2GetReal(c, NULL, (size_t)atol(words[1]), NULL));
        } else if (!strcmp(cmd, "setr_null") && n > 1) {
            RESULT(cmd, fmi2SetReal(c, NULL, (size_t)atol(words[1]), NULL));
        } else if (!strcmp(cmd, "getstate")) {
            fmi2FMUstate state = NULL;
            RESULT(cmd, fmi2GetFMUstate(c, &state));
            if (state && n_states < MAX_STATES) states[n_states++] = state;
        } else if ((!strcmp(cmd, "setstate") || !strcmp(cmd, "freestate") || !strcmp(cmd, "serialize")) && n > 1) {
            int k = atoi(words[1]);
            fmi2FMUstate state = k >= 0 && k < n_states ? states[k] : (fmi2FMUstate)(size_t)0x1234;
            if (!strcmp(cmd, "setstate")) {
                RESULT(cmd, fmi2SetFMUstate(c, state));
            } else if (!strcmp(cmd, "freestate")) {
                RESULT(cmd, fmi2FreeFMUstate(c, &state));
                if (k >= 0 && k < n_states) states[k] = state;
            } else {
                size_t size = 0;
                alarm(10);
                fmi2Status s = fmi2SerializedFMUstateSize(c, state, &size);
                alarm(0);
                if (s > fmi2Warning || size == 0 || size >= ((size_t)1 << 30)) {
                    printf("= %s %d\n", cmd, s > fmi2Warning ? s : fmi2Error);
                } else {
                    free(blob);
                    blob = malloc(size);
                    blob_size = size;
                    RESULT(cmd, fmi2SerializeFMUstate(c, state, (fmi2Byte *)blob, size));
                }
            }
        } else if (!strcmp(cmd, "deserialize")) {
            size_t cut = n > 1 ? (size_t)atol(words[1]) : 0;
            fmi2FMUstate state = NULL;
            RESULT(cmd, fmi2DeSerializeFMUstate(c, (fmi2Byte *)blob, blob_size > cut ? blob_size - cut : 0, &state));
            if (state && n_states < MAX_STATES) states[n_states++] = state;
        } else if (!strcmp(cmd, "deserialize_hex") && n > 1) {
            size_t size = strlen(words[1]) / 2;
            char *bytes = malloc(size + 1);
            for (size_t i = 0; i < size; i++) {
                unsigned byte = 0;
                sscanf(words[1] + 2 * i, "%2x", &byte);
                bytes[i] = (char)byte;
            }
            fmi2FMUstate state = NULL;
            RESULT(cmd, fmi2DeSerializeFMUstate(c, (fmi2Byte *)bytes, size, &state));
            if (state && n_states < MAX_STATES) states[n_states++] = state;
            free(bytes);
        } else if (!strcmp(cmd, "debug")) {
            RESULT(cmd, fmi2SetDebugLogging(c, fmi2True, 0, NULL));
        } else if (!strcmp(cmd, "cancel")) {
            RESULT(cmd, fmi2CancelStep(c));
        } else if (!strcmp(cmd, "status") && n > 1) {
            fmi2Status status = fmi2OK;
            fmi2Real real = 0.0;
            fmi2Integer integer = 0;
            fmi2Boolean boolean = fmi2False;
            fmi2String string = NULL;
            char kind = words[1][0];
            if (kind == 's') RESULT(cmd, fmi2GetStatus(c, fmi2DoStepStatus, &status));
            else if (kind == 'r') RESULT(cmd, fmi2GetRealStatus(c, fmi2DoStepStatus, &real));
            else if (kind == 'i') RESULT(cmd, fmi2GetIntegerStatus(c, fmi2DoStepStatus, &integer));
            else if (kind == 'b') RESULT(cmd, fmi2GetBooleanStatus(c, fmi2DoStepStatus, &boolean));
            else RESULT(cmd, fmi2GetStringStatus(c, fmi2DoStepStatus, &string));
        } else if (!strcmp(cmd, "dirder")) {
            RESULT(cmd, fmi2GetDirectionalDerivative(c, vr, 0, vr, 0, reals, reals));
        } else if (!strcmp(cmd, "setder")) {
            RESULT(cmd, fmi2SetRealInputDerivatives(c, vr, 0, ints, reals));
        } else if (!strcmp(cmd, "getder")) {
            RESULT(cmd, fmi2GetRealOutputDerivatives(c, vr, 0, ints, reals));
        } else {
            printf("= %s unknown\n", cmd);
        }
        fflush(stdout);
    }
    fflush(stdout);
    return 0;
}
