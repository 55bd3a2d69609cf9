/* The shim's Python runtime (contract: shim_runtime.h): finding a suitable CPython, starting it in
 * this process, and loading pythonfmu's binary. */
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "shim_runtime.h"

extern char **environ;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;   /* the two below */
static int python_ready = 0;              /* a checked interpreter runs in this process */
static void *inner_lib = NULL;            /* pythonfmu's binary, loaded for the life of the process */

void shim_escape_percent(const char *text, char *escaped, size_t size) {
    size_t j = 0;
    for (size_t i = 0; text[i] && j + 2 < size; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
}

/* ---- candidates and their checks ----------------------------------------------------------- */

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

int shim_resources_folder(const char *uri, char *out, size_t size) {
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
    if (!dladdr((void *)&shim_resources_folder, &info) || !info.dli_fname) return 0;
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

/* The part of a libpython's API that starts it. */
typedef struct {
    void (*init_isolated)(PyConfig *);
    PyStatus (*set_string)(PyConfig *, wchar_t **, const char *);
    PyStatus (*append)(PyWideStringList *, const wchar_t *);
    wchar_t *(*decode)(const char *, size_t *);
    void (*raw_free)(void *);
    PyStatus (*initialize)(const PyConfig *);
    int (*exception)(PyStatus);
    void (*clear)(PyConfig *);
    void *(*save_thread)(void);
} Starter;

/* The starting API of the library `python`; 0 if it lacks a part. */
static int starter_of(void *python, Starter *api) {
#define PART(field, name) *(void **)&api->field = dlsym(python, name);
    PART(init_isolated, "PyConfig_InitIsolatedConfig") PART(set_string, "PyConfig_SetBytesString")
    PART(append, "PyWideStringList_Append") PART(decode, "Py_DecodeLocale") PART(raw_free, "PyMem_RawFree")
    PART(initialize, "Py_InitializeFromConfig") PART(exception, "PyStatus_Exception") PART(clear, "PyConfig_Clear")
    PART(save_thread, "PyEval_SaveThread")
#undef PART
    return api->init_isolated && api->set_string && api->append && api->decode && api->raw_free && api->initialize &&
           api->exception && api->clear && api->save_thread;
}

/* An isolated configuration from a check's key=value lines (NUL-separated, `output` to `end`). */
static PyStatus configure(const Starter *api, PyConfig *config, const char *output, const char *end) {
    PyStatus status = {0};
    api->init_isolated(config);
    config->site_import = 0;              /* the path below already holds what site added */
    config->module_search_paths_set = 1;
    for (const char *line = output; !api->exception(status) && line < end; line += strlen(line) + 1) {
        const char *value = strchr(line, '=');
        if (!value) continue;
        size_t key = (size_t)(value++ - line);
#define FIELD(name)                                                                           \
        if (key == sizeof #name - 1 && strncmp(line, #name, key) == 0)                        \
            status = api->set_string(config, &config->name, value);
        FIELD(home) FIELD(prefix) FIELD(exec_prefix) FIELD(base_prefix) FIELD(base_exec_prefix)
        FIELD(executable)
#undef FIELD
        if (key == 4 && strncmp(line, "path", 4) == 0) {
            wchar_t *entry = api->decode(value, NULL);
            if (entry) {
                status = api->append(&config->module_search_paths, entry);
                api->raw_free(entry);
            }
        }
    }
    return status;
}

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
    Starter api;
    if (!starter_of(python, &api)) {
        snprintf(why, size, "%s lacks the PyConfig API (Python >= 3.8)", lib);
        dlclose(python);
        return 0;
    }
    PyConfig config;
    PyStatus status = configure(&api, &config, output, end);
    if (!api.exception(status)) status = api.initialize(&config);
    api.clear(&config);
    if (api.exception(status)) {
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
    api.save_thread();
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
    SYMBOL(int, PyGILState_Ensure, (void)); SYMBOL(void, PyGILState_Release, (int));
    SYMBOL(PyObject *, PyDict_New, (void)); SYMBOL(int, PyDict_SetItemString, (PyObject *, const char *, PyObject *));
    SYMBOL(PyObject *, PyDict_GetItemString, (PyObject *, const char *));
    SYMBOL(PyObject *, PyUnicode_FromString, (const char *)); SYMBOL(const char *, PyUnicode_AsUTF8, (PyObject *));
    SYMBOL(PyObject *, PyEval_GetBuiltins, (void));
    SYMBOL(PyObject *, PyRun_String, (const char *, int, PyObject *, PyObject *));
    SYMBOL(void, Py_DecRef, (PyObject *)); SYMBOL(void, PyErr_Clear, (void));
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

void shim_report(fmi2String instance, const fmi2CallbackFunctions *functions, const char *format, ...) {
    char message[16384], escaped[2 * sizeof message];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    if (functions && functions->logger) {
        shim_escape_percent(message, escaped, sizeof escaped);
        functions->logger(functions->componentEnvironment, instance, fmi2Error, "logStatusError", escaped);
    } else {
        fprintf(stderr, "%s\n", message);
    }
}

/* Make a suitable Python run in this process (shim_runtime.h); 1 on success, else 0
 * after one fmi2Error message to the host's logger. */
static int find_python(fmi2String instance, fmi2String resource_uri, const fmi2CallbackFunctions *functions) {
    Search search = {{0}};
    char why[2 * PATH_SIZE], python[PATH_SIZE];
    const char *chosen = getenv("EMFF_FMI_PYTHON");
    int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    int host = is_initialized && is_initialized();
    if (!shim_resources_folder(resource_uri, search.resources, sizeof search.resources))
        snprintf(search.resources, sizeof search.resources, "resources");
    snprintf(search.requirements, sizeof search.requirements, "%s/requirements.txt", search.resources);
    snprintf(search.script, sizeof search.script, "%s/emff_runtime.py", search.resources);
    if (host) {
        if (check_host_python(&search, why, sizeof why)) return 1;
        tried(&search, "the Python running in the host process (a second libpython cannot be loaded into "
                       "it, so EMFF_FMI_PYTHON and other Pythons do not apply)", why);
    } else if (chosen && *chosen) {
        char label[PATH_SIZE + 32];
        snprintf(label, sizeof label, "EMFF_FMI_PYTHON=%s (when set, the only Python tried)", chosen);
        if (try_executable(&search, label, chosen, 0)) return 1;
    } else {
        tried(&search, "EMFF_FMI_PYTHON", "not set");
        tried(&search, "the host process", "runs no Python");
        build_python(search.requirements, python, sizeof python);
        char label[PATH_SIZE + 32];
        snprintf(label, sizeof label, "the build environment's Python %s", python[0] ? python : "(not recorded)");
        if (python[0] && try_executable(&search, label, python, 0)) return 1;
        if (!python[0]) tried(&search, label, "no '# build-python:' line in requirements.txt");
        if (try_executable(&search, "python3 on PATH", "python3", 1)) return 1;
    }
    shim_report(instance, functions,
             "No suitable Python runtime for this FMU: it needs CPython %d.%d with a shared libpython and the "
             "packages of %s. Tried: %s. Fix: pip install -r requirements.txt (the FMU's resources/requirements.txt) "
             "%s.",
             PY_MAJOR_VERSION, PY_MINOR_VERSION, search.requirements, search.tried,
             host ? "into the Python this host runs"
                  : "into a Python with a shared libpython of that version, then set EMFF_FMI_PYTHON to its python "
                    "executable (or put it first on PATH as python3)");
    return 0;
}

int shim_start_python(fmi2String instance, fmi2String resource_uri, const fmi2CallbackFunctions *functions) {
    pthread_mutex_lock(&lock);
    int ready = python_ready || (python_ready = find_python(instance, resource_uri, functions));
    pthread_mutex_unlock(&lock);
    return ready;
}

/* ---- pythonfmu's binary ---------------------------------------------------------------------- */

/* At exit: pythonfmu's exit-time destructor (onLibraryUnload) assigns its global PyState after
 * the C++ runtime destroyed it (a double free that corrupts the heap when a host exits without
 * fmi2FreeInstance); release it first, registered after pythonfmu's static destructors so that
 * it runs before them. Python itself is never finalised (see start_python). */
static void release_python_state(void) {
    void (*release)(void) = (void (*)(void))dlsym(inner_lib, "finalizePythonInterpreter");
    if (release) release();
}

/* Keep this library loaded for the life of the process (hosts such as FMPy unload it after every
 * fmi2FreeInstance): its Python check, variable tables and pool of inner instances stay, and the
 * exit handler above stays valid. */
static void pin_shim(void) {
    Dl_info info;
    if (dladdr((void *)&pin_shim, &info) && info.dli_fname) dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
}

static int load_inner(fmi2String instance, const fmi2CallbackFunctions *functions) {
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
        shim_report(instance, functions, "FMU shim: cannot load %s: %s", path, dlerror());
        return 0;
    }
    pin_shim();
    atexit(release_python_state);
    return 1;
}

int shim_load_inner(fmi2String instance, const fmi2CallbackFunctions *functions) {
    pthread_mutex_lock(&lock);
    int loaded = inner_lib || load_inner(instance, functions);
    pthread_mutex_unlock(&lock);
    return loaded;
}

void *shim_inner_function(const char *name) { return dlsym(inner_lib, name); }

/* ---- pythonfmu's instances and their pool ---------------------------------------------------- */

static pthread_mutex_t pool_lock = PTHREAD_MUTEX_INITIALIZER;   /* the three below */
static Inner *pool = NULL;
static int pooled = 0;
static long instantiations = 0;           /* fmi2Instantiate calls of this FMU in this process */
#define POOL_SIZE 4

/* A pooled instance of the FMU with `table`, or NULL; counts the instantiation. */
static Inner *take_pooled(const struct Table *table) {
    pthread_mutex_lock(&pool_lock);
    instantiations++;
    Inner **p = &pool;
    while (*p && (*p)->table != table) p = &(*p)->next;
    Inner *inner = *p;
    if (inner) {
        *p = inner->next;
        pooled--;
    }
    pthread_mutex_unlock(&pool_lock);
    return inner;
}

Inner *shim_inner_instance(fmi2String name, fmi2String guid, const char *resources, const fmi2CallbackFunctions *functions,
                           fmi2Boolean visible, const struct Table *table, fmi2CallbackLogger logger) {
    Inner *inner = take_pooled(table);
    if (inner) return inner;
    inner = (Inner *)calloc(1, sizeof(Inner));
    if (!inner) {
        shim_report(name, functions, "fmi2Instantiate: out of memory");
        return NULL;
    }
    inner->callbacks = *functions;
    inner->callbacks.logger = logger;
    inner->callbacks.componentEnvironment = inner;
    inner->table = table;
    /* pythonfmu drops every message while logging is off, errors included: keep it on and filter
     * OK-status messages in `logger` instead; the folder as decoded here (pythonfmu decodes only
     * %20 and plain file://) */
    char uri[PATH_SIZE + 8];
    snprintf(uri, sizeof uri, "file://%s", resources);
    inner->c = INNER(fmi2Instantiate)(name, fmi2CoSimulation, guid, uri, &inner->callbacks, visible, fmi2True);
    if (!inner->c) {
        free(inner);
        return NULL;
    }
    return inner;
}

/* Reused once this FMU was instantiated more than once: a host that cycles; an FMU extracted for
 * one use, as the scenario FMUs' components are, never is. The reset makes a new Python slave. */
void shim_release_inner(Inner *inner) {
    inner->owner = NULL;
    pthread_mutex_lock(&pool_lock);
    int keep = pooled < POOL_SIZE && instantiations > 1;
    pooled += keep;
    pthread_mutex_unlock(&pool_lock);
    fmi2Status reset = keep ? INNER(fmi2Reset)(inner->c) : fmi2OK;
    pthread_mutex_lock(&pool_lock);
    if (keep && reset == fmi2OK) {
        inner->next = pool;
        pool = inner;
    }
    pooled -= keep && reset != fmi2OK;
    pthread_mutex_unlock(&pool_lock);
    if (!keep || (reset != fmi2OK && reset != fmi2Fatal)) {
        INNER(fmi2FreeInstance)(inner->c);   /* not after fmi2Fatal: its Python objects are gone */
        free(inner);
    }
}
