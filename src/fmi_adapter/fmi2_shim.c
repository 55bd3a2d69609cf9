/* FMI 2.0 shim in front of pythonfmu's binary (compiled by build.py, one per FMU).
 *
 * 1. Python slaves report model errors (bad parameter, collision, ...) by logging a message with
 *    status fmi2Error; pythonfmu itself can only return fmi2Discard for them, which FMPy and other
 *    masters treat as a quiet early stop. The shim returns fmi2Error from any call during which
 *    the instance logged an error, so hosts see a real error together with the message.
 * 2. pythonfmu's binary takes Python's symbols from the host process. The shim finds a Python
 *    runtime (docs/runtime.md) before loading it: in a host that already runs Python (FMPy), that
 *    interpreter, once resources/emff_runtime.py confirms it has the packages of
 *    resources/requirements.txt (a second libpython cannot be loaded into a process); otherwise
 *    the first suitable executable of $EMFF_FMI_PYTHON (if set, the only one tried), the build
 *    environment's Python (requirements.txt's "# build-python:" line) and python3 on PATH. Each is
 *    run as `python -I emff_runtime.py requirements.txt`, which checks it and prints its libpython,
 *    prefixes and module search path; the shim loads that libpython with RTLD_GLOBAL, starts it
 *    from an isolated PyConfig (the host's PYTHONHOME/PYTHONPATH are neither read nor changed) and
 *    releases the GIL, so C and C++ hosts can load the FMU without any set-up. When nothing is
 *    suitable, fmi2Instantiate returns NULL after one fmi2Error message naming each candidate and
 *    why it failed, and what to install.
 * 3. Warnings and errors always reach the host's logger; OK-status messages only while the host
 *    has logging on (pythonfmu itself drops all messages, errors included, while it is off). The
 *    message is passed formatted, as the format string with '%' doubled and no further arguments.
 *
 * Every other call is forwarded unchanged to <modelIdentifier>_pythonfmu.so next to this file.
 * Compiled against the build Python's headers (the PyConfig layout of that major.minor, which
 * emff_runtime.py requires of every candidate). Build-time define: SHIM_INNER (file name of the
 * inner library).
 */
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

extern char **environ;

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
static int python_ready = 0;              /* a checked interpreter runs in this process */

/* '%' doubled: the text passed as a format without variadic arguments */
static void escape_percent(const char *text, char *escaped, size_t size) {
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < size; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
}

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
    /* hosts that cannot read varargs (a ctypes callback without FMPy's process-global proxy) still
     * get the text */
    escape_percent(text, escaped, sizeof escaped);
    s->host_logger(s->host_env, name, status, category, escaped);
}

/* ---- finding the Python runtime ------------------------------------------------------------ */

#define PATH_SIZE 4096
#define OUTPUT_SIZE 65536

typedef struct {
    char resources[PATH_SIZE - 64];       /* the FMU's resources folder */
    char requirements[PATH_SIZE];         /* resources/requirements.txt */
    char script[PATH_SIZE];               /* resources/emff_runtime.py */
    char tried[8192];                     /* "1. candidate: verdict; 2. ..." for the message */
    int count;
} Search;

static void tried(Search *search, const char *candidate, const char *verdict) {
    size_t used = strlen(search->tried);
    snprintf(search->tried + used, sizeof search->tried - used, "%s%d. %s: %s", used ? "; " : "",
             ++search->count, candidate, verdict);
}

static int hex(char c) {
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10
         : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

/* resources folder from fmi2Instantiate's file URI (file:///p, file://localhost/p, file:/p); else
 * from this library's location, binaries/linux64/../../resources */
static int resources_folder(const char *uri, char *out, size_t size) {
    const char *p = NULL;
    if (uri && strncmp(uri, "file://localhost/", 17) == 0) p = uri + 16;
    else if (uri && strncmp(uri, "file:///", 8) == 0) p = uri + 7;
    else if (uri && strncmp(uri, "file:/", 6) == 0) p = uri + 5;
    if (p) {
        size_t j = 0;
        for (; *p && j + 1 < size; p++) {
            if (*p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
                out[j++] = (char)(hex(p[1]) * 16 + hex(p[2]));
                p += 2;
            } else out[j++] = *p;
        }
        while (j > 1 && out[j - 1] == '/') j--;
        out[j] = '\0';
        return 1;
    }
    Dl_info info;
    if (!dladdr((void *)&resources_folder, &info) || !info.dli_fname) return 0;
    snprintf(out, size, "%s", info.dli_fname);
    for (int up = 0; up < 3; up++) {
        char *slash = strrchr(out, '/');
        if (!slash) return 0;
        *slash = '\0';
    }
    size_t used = strlen(out);
    snprintf(out + used, size - used, "/resources");
    return 1;
}

/* the value of requirements.txt's "# build-python: PATH" line, or "" */
static void build_python(const char *requirements, char *out, size_t size) {
    static const char key[] = "# build-python: ";
    char line[PATH_SIZE];
    out[0] = '\0';
    FILE *file = fopen(requirements, "r");
    if (!file) return;
    while (fgets(line, sizeof line, file)) {
        if (strncmp(line, key, sizeof key - 1) == 0) {
            line[strcspn(line, "\r\n")] = '\0';
            snprintf(out, size, "%s", line + sizeof key - 1);
            break;
        }
    }
    fclose(file);
}

/* Run `EXECUTABLE -I emff_runtime.py requirements.txt` (no shell; `search_path`: look it up on
 * PATH), its stdout and stderr into `out`. Returns its exit status, or -1 with `out` saying why it
 * could not run. */
static int run_check(const Search *search, const char *executable, int search_path, char *out, size_t size) {
    char *argv[] = {(char *)executable, "-I", (char *)search->script, (char *)search->requirements, NULL};
    int fds[2];
    out[0] = '\0';
    if (pipe2(fds, O_CLOEXEC) != 0) {
        snprintf(out, size, "cannot create a pipe: %s", strerror(errno));
        return -1;
    }
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
    posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
    pid_t pid;
    int failed = (search_path ? posix_spawnp : posix_spawn)(&pid, executable, &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    close(fds[1]);
    if (failed) {
        close(fds[0]);
        snprintf(out, size, "%s", failed == ENOENT ? "not found" : strerror(failed));
        return -1;
    }
    size_t used = 0;
    for (;;) {
        ssize_t n = read(fds[0], out + used, size - 1 - used);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) break;
        used += (size_t)n;
        if (used + 1 >= size) break;
    }
    out[used] = '\0';
    close(fds[0]);
    int status;
    while (waitpid(pid, &status, 0) < 0)
        if (errno != EINTR) return -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
}

/* The verdict of a check's output: its problem= lines joined, or its last line if it failed
 * without any (e.g. a Python too old to parse the script). */
static void problems_of(char *output, int status, char *verdict, size_t size) {
    const char *last = NULL;
    verdict[0] = '\0';
    for (char *line = strtok(output, "\n"); line; line = strtok(NULL, "\n")) {
        size_t used = strlen(verdict);
        if (strncmp(line, "problem=", 8) == 0)
            snprintf(verdict + used, size - used, "%s%s", used ? ", " : "", line + 8);
        else
            last = line;
    }
    if (!verdict[0])
        snprintf(verdict, size, "the check failed (status %d)%s%s", status, last ? ": " : "", last ? last : "");
}

typedef PyStatus (*SetString)(PyConfig *, wchar_t **, const char *);
typedef PyStatus (*Append)(PyWideStringList *, const wchar_t *);
typedef wchar_t *(*Decode)(const char *, size_t *);

/* Start the interpreter a successful check describes (`output`, its key=value lines) in this
 * process; 1 on success, else 0 with `why`. */
static int start_python(char *output, char *why, size_t size) {
    const char *lib = NULL;
    for (char *line = output; line && *line; line = strchr(line, '\n') ? strchr(line, '\n') + 1 : NULL)
        if (strncmp(line, "libpython=", 10) == 0) {
            lib = line + 10;
            break;
        }
    const char *end = output + strlen(output);
    for (char *c = output; *c; c++)
        if (*c == '\n') *c = '\0';
    if (!lib) {
        snprintf(why, size, "the check printed no libpython");
        return 0;
    }
    /* local until it runs: a candidate that fails to start must not lend its symbols to pythonfmu */
    void *python = dlopen(lib, RTLD_NOW | RTLD_LOCAL);
    if (!python) {
        snprintf(why, size, "cannot load %s: %s", lib, dlerror());
        return 0;
    }
    void (*init_isolated)(PyConfig *) = (void (*)(PyConfig *))dlsym(python, "PyConfig_InitIsolatedConfig");
    SetString set_string = (SetString)dlsym(python, "PyConfig_SetBytesString");
    Append append = (Append)dlsym(python, "PyWideStringList_Append");
    Decode decode = (Decode)dlsym(python, "Py_DecodeLocale");
    void (*raw_free)(void *) = (void (*)(void *))dlsym(python, "PyMem_RawFree");
    PyStatus (*initialize)(const PyConfig *) = (PyStatus(*)(const PyConfig *))dlsym(python, "Py_InitializeFromConfig");
    int (*exception)(PyStatus) = (int (*)(PyStatus))dlsym(python, "PyStatus_Exception");
    void (*clear)(PyConfig *) = (void (*)(PyConfig *))dlsym(python, "PyConfig_Clear");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(python, "PyEval_SaveThread");
    if (!init_isolated || !set_string || !append || !decode || !raw_free || !initialize || !exception ||
        !clear || !save_thread) {
        snprintf(why, size, "%s lacks the PyConfig API (Python >= 3.8)", lib);
        dlclose(python);
        return 0;
    }
    PyConfig config;
    init_isolated(&config);
    config.site_import = 0;               /* the path below already holds what site added */
    config.module_search_paths_set = 1;
    PyStatus status = {0};
    for (const char *line = output; !exception(status) && line < end; line += strlen(line) + 1) {
        const char *value = strchr(line, '=');
        if (!value) continue;
        size_t key = (size_t)(value++ - line);
#define FIELD(name)                                                                           \
        if (key == sizeof #name - 1 && strncmp(line, #name, key) == 0)                        \
            status = set_string(&config, &config.name, value);
        FIELD(home) FIELD(prefix) FIELD(exec_prefix) FIELD(base_prefix) FIELD(base_exec_prefix)
        FIELD(executable)
#undef FIELD
        if (key == 4 && strncmp(line, "path", 4) == 0) {
            wchar_t *entry = decode(value, NULL);
            if (entry) {
                status = append(&config.module_search_paths, entry);
                raw_free(entry);
            }
        }
    }
    if (!exception(status)) status = initialize(&config);
    clear(&config);
    if (exception(status)) {
        snprintf(why, size, "starting Python %s failed: %s%s%s", lib, status.func ? status.func : "",
                 status.func ? ": " : "", status.err_msg ? status.err_msg : "");
        return 0;
    }
    /* now global, for pythonfmu and the extension modules (numpy, ...) */
    if (!dlopen(lib, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL)) {
        snprintf(why, size, "cannot make %s global: %s", lib, dlerror());
        return 0;
    }
    /* release the GIL: pythonfmu then finds Python running and never finalises it (finalising
     * with numpy loaded corrupts the heap at exit) */
    save_thread();
    return 1;
}

/* An executable candidate: check it and start it; 1 if Python now runs. */
static int try_executable(Search *search, const char *label, const char *executable, int search_path) {
    static char output[OUTPUT_SIZE];
    char verdict[2048];
    int status = run_check(search, executable, search_path, output, sizeof output);
    if (status == -1) {
        snprintf(verdict, sizeof verdict, "%s", output);
    } else if (status != 0) {
        problems_of(output, status, verdict, sizeof verdict);
    } else if (start_python(output, verdict, sizeof verdict)) {
        return 1;
    }
    tried(search, label, verdict);
    return 0;
}

/* Python already runs in the host: check it under the GIL; 1 if suitable, else 0 with `why`. */
static int check_host_python(const Search *search, char *why, size_t size) {
#define SYMBOL(result, name, arguments) result(*p_##name) arguments = (result(*) arguments)dlsym(RTLD_DEFAULT, #name)
    SYMBOL(int, PyGILState_Ensure, (void));
    SYMBOL(void, PyGILState_Release, (int));
    SYMBOL(PyObject *, PyDict_New, (void));
    SYMBOL(int, PyDict_SetItemString, (PyObject *, const char *, PyObject *));
    SYMBOL(PyObject *, PyDict_GetItemString, (PyObject *, const char *));
    SYMBOL(PyObject *, PyUnicode_FromString, (const char *));
    SYMBOL(const char *, PyUnicode_AsUTF8, (PyObject *));
    SYMBOL(PyObject *, PyEval_GetBuiltins, (void));
    SYMBOL(PyObject *, PyRun_String, (const char *, int, PyObject *, PyObject *));
    SYMBOL(void, Py_DecRef, (PyObject *));
    SYMBOL(void, PyErr_Clear, (void));
#undef SYMBOL
    if (!p_PyGILState_Ensure || !p_PyGILState_Release || !p_PyDict_New || !p_PyDict_SetItemString ||
        !p_PyDict_GetItemString || !p_PyUnicode_FromString || !p_PyUnicode_AsUTF8 || !p_PyEval_GetBuiltins ||
        !p_PyRun_String || !p_Py_DecRef || !p_PyErr_Clear) {
        snprintf(why, size, "its libpython lacks the C API the check needs");
        return 0;
    }
    static const char code[] =
        "import runpy\n"
        "problems = '; '.join(runpy.run_path(script, run_name='emff_runtime_check')['problems'](requirements))\n";
    int gil = p_PyGILState_Ensure();
    PyObject *scope = p_PyDict_New();
    PyObject *script = p_PyUnicode_FromString(search->script);
    PyObject *requirements = p_PyUnicode_FromString(search->requirements);
    int ok = 0;
    snprintf(why, size, "the check could not run (is %s there?)", search->script);
    if (scope && script && requirements && p_PyDict_SetItemString(scope, "__builtins__", p_PyEval_GetBuiltins()) == 0 &&
        p_PyDict_SetItemString(scope, "script", script) == 0 &&
        p_PyDict_SetItemString(scope, "requirements", requirements) == 0) {
        PyObject *result = p_PyRun_String(code, Py_file_input, scope, scope);
        PyObject *found = result ? p_PyDict_GetItemString(scope, "problems") : NULL;   /* borrowed */
        const char *text = found ? p_PyUnicode_AsUTF8(found) : NULL;
        if (text) {
            ok = !*text;
            snprintf(why, size, "%s", text);
        }
        if (result) p_Py_DecRef(result);
        else p_PyErr_Clear();
    }
    if (scope) p_Py_DecRef(scope);
    if (script) p_Py_DecRef(script);
    if (requirements) p_Py_DecRef(requirements);
    p_PyGILState_Release(gil);
    return ok;
}

/* One fmi2Error message to the host's logger (stderr without one). */
static void report(fmi2String instance, const fmi2CallbackFunctions *functions, const char *message) {
    static char escaped[2 * 16384];
    if (functions && functions->logger) {
        escape_percent(message, escaped, sizeof escaped);
        functions->logger(functions->componentEnvironment, instance, fmi2Error, "logStatusError", escaped);
    } else {
        fprintf(stderr, "%s\n", message);
    }
}

/* Make a suitable Python run in this process (see the top of this file); 1 on success, else 0
 * after one fmi2Error message to the host's logger. */
static int find_python(fmi2String instance, fmi2String resource_uri, const fmi2CallbackFunctions *functions) {
    if (python_ready) return 1;
    Search search = {{0}};
    char why[2 * PATH_SIZE], python[PATH_SIZE];
    const char *chosen = getenv("EMFF_FMI_PYTHON");
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int host = is_initialized && is_initialized();
    if (!resources_folder(resource_uri, search.resources, sizeof search.resources))
        snprintf(search.resources, sizeof search.resources, "resources");
    snprintf(search.requirements, sizeof search.requirements, "%s/requirements.txt", search.resources);
    snprintf(search.script, sizeof search.script, "%s/emff_runtime.py", search.resources);
    if (host) {
        if (check_host_python(&search, why, sizeof why)) return python_ready = 1;
        tried(&search, "the Python running in the host process (a second libpython cannot be loaded into "
                       "it, so EMFF_FMI_PYTHON and other Pythons do not apply)", why);
    } else if (chosen && *chosen) {
        char label[PATH_SIZE + 32];
        snprintf(label, sizeof label, "EMFF_FMI_PYTHON=%s (when set, the only Python tried)", chosen);
        if (try_executable(&search, label, chosen, 0)) return python_ready = 1;
    } else {
        tried(&search, "EMFF_FMI_PYTHON", "not set");
        tried(&search, "the host process", "runs no Python");
        build_python(search.requirements, python, sizeof python);
        char label[PATH_SIZE + 32];
        snprintf(label, sizeof label, "the build environment's Python %s", python[0] ? python : "(not recorded)");
        if (python[0] && try_executable(&search, label, python, 0)) return python_ready = 1;
        if (!python[0]) tried(&search, label, "no '# build-python:' line in requirements.txt");
        if (try_executable(&search, "python3 on PATH", "python3", 1)) return python_ready = 1;
    }
    char message[16384];
    snprintf(message, sizeof message,
             "No suitable Python runtime for this FMU: it needs CPython %d.%d with a shared libpython and the "
             "packages of %s. Tried: %s. Fix: pip install -r requirements.txt (the FMU's resources/requirements.txt) "
             "%s.",
             PY_MAJOR_VERSION, PY_MINOR_VERSION, search.requirements, search.tried,
             host ? "into the Python this host runs"
                  : "into a Python with a shared libpython of that version, then set EMFF_FMI_PYTHON to its python "
                    "executable (or put it first on PATH as python3)");
    report(instance, functions, message);
    return 0;
}

static int load_inner(fmi2String instance, const fmi2CallbackFunctions *functions) {
    if (inner_lib) return 1;
    Dl_info info;
    if (!dladdr((void *)&load_inner, &info) || !info.dli_fname) return 0;
    char path[PATH_SIZE];
    const char *slash = strrchr(info.dli_fname, '/');
    size_t dir = slash ? (size_t)(slash - info.dli_fname + 1) : 0;
    if (dir + strlen(SHIM_INNER) + 1 > sizeof path) return 0;
    memcpy(path, info.dli_fname, dir);
    strcpy(path + dir, SHIM_INNER);
    inner_lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!inner_lib) {
        char message[PATH_SIZE + 1024];
        snprintf(message, sizeof message, "FMU shim: cannot load %s: %s", path, dlerror());
        report(instance, functions, message);
    }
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
    if (!find_python(instanceName, resourceLocation, functions) || !load_inner(instanceName, functions)) return NULL;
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
