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
 * 4. pythonfmu turns a Python exception into fmi2Fatal and leaves the instance pointing at released
 *    Python objects (the next call corrupts the heap). So every call is checked first against the
 *    FMI 2.0 co-simulation state machine and the FMU's variable table (resources/
 *    emff_variables.tsv, fmi_adapter/shim_table.py): unknown value references, wrong types,
 *    writes to outputs, parameter writes outside the modes their variability allows, calls in the
 *    wrong state or after an error, NULL pointers, non-finite or non-advancing doStep times,
 *    FMU states that are not the instance's. A refused call returns
 *    fmi2Error after one message naming the call and the variable (docs/runtime.md, "What the shim
 *    refuses"); after fmi2Fatal nothing but fmi2FreeInstance is accepted, and that one leaves the
 *    inner instance alone.
 * 5. fmi2FreeInstance resets pythonfmu's instance and keeps it for the next fmi2Instantiate of the
 *    FMU (pythonfmu leaks about 30 kB per instantiation); the shim stays loaded for the life of
 *    the process, and an exit handler releases pythonfmu's global state before its own exit-time
 *    destructors run, so a host that exits without fmi2FreeInstance exits cleanly.
 *
 * The calls are then forwarded to <modelIdentifier>_pythonfmu.so next to this file.
 * Compiled against the build Python's headers (the PyConfig layout of that major.minor, which
 * emff_runtime.py requires of every candidate). Build-time define: SHIM_INNER (file name of the
 * inner library).
 */
#define _GNU_SOURCE   /* memmem */
#include <Python.h>

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <pthread.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "fmi2Functions.h"

extern char **environ;

static void *inner_lib = NULL;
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

/* ---- the variable table (resources/emff_variables.tsv, fmi_adapter/shim_table.py) ---------- */

enum { REAL, INTEGER, BOOLEAN, STRING, ENUMERATION };
static const char *const TYPES[] = {"Real", "Integer", "Boolean", "String", "Enumeration", NULL};
enum { PARAMETER, CALCULATED_PARAMETER, INPUT, OUTPUT, LOCAL, INDEPENDENT };
static const char *const CAUSALITIES[] = {"parameter", "calculatedParameter", "input", "output", "local",
                                          "independent", NULL};
enum { CONSTANT, FIXED, TUNABLE, DISCRETE, CONTINUOUS };
static const char *const VARIABILITIES[] = {"constant", "fixed", "tunable", "discrete", "continuous", NULL};

typedef struct {
    signed char type;                     /* -1: no variable has this value reference */
    signed char causality, variability;
    const char *name;
} Variable;

typedef struct Table {
    struct Table *next;
    char resources[PATH_SIZE];
    char guid[128];
    size_t count;                         /* value references 0..count-1 */
    Variable *variables;
    char *text;                           /* the file, holding the names */
} Table;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;   /* the tables, instances, pool */
static Table *tables = NULL;              /* one per resources folder, for the life of the process */

static int word_index(const char *word, const char *const names[]) {
    for (int i = 0; names[i]; i++)
        if (!strcmp(word, names[i])) return i;
    return -1;
}

/* The table of the FMU in `resources` (read once per folder); NULL with `why`. */
static const Table *read_table(const char *resources, char *why, size_t size) {
    pthread_mutex_lock(&lock);
    Table *t = tables;
    while (t && strcmp(t->resources, resources)) t = t->next;
    pthread_mutex_unlock(&lock);
    if (t) return t;
    char path[PATH_SIZE + 32];
    snprintf(path, sizeof path, "%s/emff_variables.tsv", resources);
    FILE *file = fopen(path, "rb");
    if (!file) {
        snprintf(why, size, "cannot read %s (%s): this FMU was not built by this project's build.py", path,
                 strerror(errno));
        return NULL;
    }
    t = (Table *)calloc(1, sizeof(Table));
    long length = fseek(file, 0, SEEK_END) == 0 ? ftell(file) : -1;
    rewind(file);
    t->text = length >= 0 ? (char *)malloc((size_t)length + 1) : NULL;
    if (!t->text || fread(t->text, 1, (size_t)length, file) != (size_t)length) {
        fclose(file);
        free(t->text);
        free(t);
        snprintf(why, size, "cannot read %s", path);
        return NULL;
    }
    fclose(file);
    t->text[length] = '\0';
    snprintf(t->resources, sizeof t->resources, "%s", resources);
    size_t lines = 1, max_vr = 0;
    for (char *c = t->text; *c; c++) lines += *c == '\n';
    char **fields = (char **)calloc(lines * 5, sizeof(char *));
    size_t rows = 0;
    for (char *line = t->text; line && *line;) {
        char *end = strchr(line, '\n');
        if (end) *end = '\0';
        if (!strncmp(line, "# guid ", 7)) snprintf(t->guid, sizeof t->guid, "%s", line + 7);
        if (*line && *line != '#') {
            char **row = fields + 5 * rows;
            int n = 0;
            for (char *f = line; f && n < 5; n++) {
                row[n] = f;
                f = strchr(f, '\t');
                if (f) *f++ = '\0';
            }
            if (n < 5 || word_index(row[1], TYPES) < 0 || word_index(row[2], CAUSALITIES) < 0 ||
                word_index(row[3], VARIABILITIES) < 0) {
                snprintf(why, size, "%s: malformed line %zu", path, rows + 1);
                free(fields);
                free(t->text);
                free(t);
                return NULL;
            }
            size_t vr = strtoul(row[0], NULL, 10);
            if (vr > max_vr) max_vr = vr;
            rows++;
        }
        line = end ? end + 1 : NULL;
    }
    t->count = rows ? max_vr + 1 : 0;
    t->variables = (Variable *)malloc((t->count + 1) * sizeof(Variable));
    for (size_t i = 0; i < t->count; i++) t->variables[i].type = -1;
    for (size_t r = 0; r < rows; r++) {
        char **row = fields + 5 * r;
        Variable *v = t->variables + strtoul(row[0], NULL, 10);
        v->type = (signed char)word_index(row[1], TYPES);
        v->causality = (signed char)word_index(row[2], CAUSALITIES);
        v->variability = (signed char)word_index(row[3], VARIABILITIES);
        v->name = row[4];
    }
    free(fields);
    pthread_mutex_lock(&lock);
    t->next = tables;
    tables = t;
    pthread_mutex_unlock(&lock);
    return t;
}

/* ---- instances, their FMI state and the pool of reusable inner instances -------------------- */

/* The FMI 2.0 co-simulation states the shim tracks. */
enum { INSTANTIATED, INITIALIZATION, STEP, TERMINATED, ERROR, FATAL };
static const char *const MODES[] = {"instantiated (before fmi2EnterInitializationMode)", "in Initialization Mode",
                                    "in Step Mode", "terminated", "in the error state", "in the fatal state"};
#define ALL_BUT_FATAL ((1 << INSTANTIATED) | (1 << INITIALIZATION) | (1 << STEP) | (1 << TERMINATED) | (1 << ERROR))

struct Shim;

typedef struct Inner {                    /* one pythonfmu instance, reused after fmi2FreeInstance */
    fmi2Component c;
    fmi2CallbackFunctions callbacks;      /* handed to pythonfmu, which keeps a pointer to them */
    struct Shim *owner;                   /* NULL while pooled: its messages are dropped */
    const Table *table;
    struct Inner *next;                   /* in the pool */
} Inner;

typedef struct State {                    /* an FMU state handed to the host */
    struct State *next;
    fmi2FMUstate inner;
    int mode;                             /* the mode it restores; -1: not initialised (see set) */
} State;

typedef struct Shim {
    struct Shim *next;                    /* live instances */
    Inner *inner;
    fmi2CallbackLogger host_logger;
    fmi2ComponentEnvironment host_env;
    char name[256];
    int error_logged, fatal_logged;
    int host_logging_on;                  /* the host's wish for OK-status (debug) messages */
    int mode;
    char why[512];                        /* the call that put the instance in the error state */
    State *states;
} Shim;

static Shim *live = NULL;
static Inner *pool = NULL;
static int pooled = 0;
static long instantiations = 0;           /* fmi2Instantiate calls of this FMU in this process */
#define POOL_SIZE 4

static int is_live(const Shim *s) {
    pthread_mutex_lock(&lock);
    const Shim *p = live;
    while (p && p != s) p = p->next;
    pthread_mutex_unlock(&lock);
    return s && p == s;
}

static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = ((Inner *)env)->owner;
    (void)name;
    if (!s) return;
    char text[8192], escaped[2 * sizeof text];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    if (status >= fmi2Error && !s->error_logged && !s->fatal_logged && s->mode != ERROR)
        snprintf(s->why, sizeof s->why, "%.500s", text);  /* the reason of the error state */
    if (status == fmi2Error) s->error_logged = 1;
    if (status == fmi2Fatal) s->fatal_logged = 1;
    if (!s->host_logger || (status == fmi2OK && !s->host_logging_on)) return;
    /* hosts that cannot read varargs (a ctypes callback without FMPy's process-global proxy) still
     * get the text */
    escape_percent(text, escaped, sizeof escaped);
    s->host_logger(s->host_env, s->name, status, category, escaped);
}

/* Refuse a call: one fmi2Error message naming it, and the error state (kept by the fatal one). */
static fmi2Status refuse(Shim *s, const char *call, const char *format, ...) {
    char text[4096], escaped[2 * sizeof text];
    va_list args;
    va_start(args, format);
    int used = snprintf(text, sizeof text, "%s: ", call);
    vsnprintf(text + used, sizeof text - (size_t)used, format, args);
    va_end(args);
    if (s->mode != ERROR && s->mode != FATAL) {
        snprintf(s->why, sizeof s->why, "%.500s", text);
        s->mode = ERROR;
    }
    if (s->host_logger) {
        escape_percent(text, escaped, sizeof escaped);
        s->host_logger(s->host_env, s->name, fmi2Error, "logStatusError", escaped);
    }
    return fmi2Error;
}

/* Whether `call` may run in the instance's mode (a bit set of modes); else refused. */
static int allowed(Shim *s, const char *call, int modes, fmi2Status *refused) {
    if (modes & (1 << s->mode)) return 1;
    if (s->mode == FATAL) {
        /* nothing may reach pythonfmu after a fatal error: its Python objects are gone */
        char text[256];
        snprintf(text, sizeof text, "%s: refused: the instance had a fatal error; only fmi2FreeInstance is allowed", call);
        *refused = fmi2Error;
        if (s->host_logger) s->host_logger(s->host_env, s->name, fmi2Error, "logStatusError", text);
        return 0;
    }
    if (s->mode == ERROR)
        *refused = refuse(s, call, "refused: the instance is in the error state since \"%s\"; only get "
                          "calls, FMU states, fmi2Terminate, fmi2Reset and fmi2FreeInstance are allowed", s->why);
    else
        *refused = refuse(s, call, "not allowed while the instance is %s", MODES[s->mode]);
    return 0;
}

/* The inner call's status, with a logged error promoted to fmi2Error; records the mode it leaves. */
static fmi2Status settle(Shim *s, const char *call, fmi2Status status) {
    if (s->error_logged && status < fmi2Error) status = fmi2Error;
    if (s->fatal_logged || status == fmi2Fatal) {
        s->mode = FATAL;
        return fmi2Fatal;
    }
    if (status >= fmi2Discard && s->mode != ERROR) {
        if (!s->error_logged) snprintf(s->why, sizeof s->why, "%s returned status %d", call, status);
        s->mode = ERROR;
    }
    return status;
}

#define BEGIN(call, modes)                                                    \
    Shim *s = (Shim *)c;                                                      \
    fmi2Status refused;                                                       \
    if (!is_live(s)) return fmi2Error;                                        \
    if (!allowed(s, call, modes, &refused)) return refused;                   \
    s->error_logged = s->fatal_logged = 0;

/* Forward a call on an instance (its mode checked first); promote a logged error to fmi2Error.
 * The inner library stays loaded for the life of the process, so each function's address is
 * looked up once. */
#define FORWARD(name, modes, ...)                                             \
    {                                                                         \
        static name##TYPE *inner_function = NULL;                             \
        BEGIN(#name, modes)                                                   \
        if (!inner_function) inner_function = INNER(name);                   \
        return settle(s, #name, inner_function(s->inner->c, ##__VA_ARGS__));  \
    }

/* ---- argument checks ------------------------------------------------------------------------ */

/* The value references of a get or set: known, of `type` and, for a set, settable now. */
static int check_references(Shim *s, const char *call, const fmi2ValueReference vr[], size_t nvr,
                            const void *values, int type, int set, fmi2Status *refused) {
    if (nvr == 0) return 1;
    if (!vr || !values) {
        *refused = refuse(s, call, "nvr = %zu with a NULL %s array", nvr, !vr ? "value reference" : "value");
        return 0;
    }
    const Table *t = s->inner->table;
    for (size_t i = 0; i < nvr; i++) {
        const Variable *v = vr[i] < t->count ? &t->variables[vr[i]] : NULL;
        if (!v || v->type < 0) {
            *refused = refuse(s, call, "value reference %u (element %zu of %zu) is not a variable of this FMU "
                              "(its value references are 0..%zu)", vr[i], i + 1, nvr, t->count ? t->count - 1 : 0);
            return 0;
        }
        if (v->type != type) {
            *refused = refuse(s, call, "%s (value reference %u) is a%s %s variable, not %s", v->name, vr[i],
                              v->type == INTEGER ? "n" : "", TYPES[v->type], TYPES[type]);
            return 0;
        }
        if (!set) continue;
        const char *rule = NULL;
        int timing = 1;                   /* the rule depends on the mode */
        if (v->variability == CONSTANT) rule = "is a constant", timing = 0;
        else if (v->causality == INPUT) rule = s->mode <= STEP ? NULL : "is an input: inputs can be set from "
                                              "fmi2Instantiate until fmi2Terminate";
        else if (v->causality == PARAMETER && v->variability == TUNABLE)
            rule = s->mode <= STEP ? NULL : "is a tunable parameter: it can be set until fmi2Terminate";
        else if (v->causality == PARAMETER)
            rule = s->mode <= INITIALIZATION ? NULL : "is a fixed parameter: it can be set only before "
                                                      "fmi2ExitInitializationMode";
        else rule = v->causality == OUTPUT ? "is an output: only inputs and parameters can be set"
                  : "is neither an input nor a parameter: it cannot be set", timing = 0;
        if (rule) {
            *refused = refuse(s, call, "%s (value reference %u) %s%s%s%s", v->name, vr[i], rule,
                              timing ? " (the instance is " : "", timing ? MODES[s->mode] : "", timing ? ")" : "");
            return 0;
        }
    }
    return 1;
}

#define GET(name, type, ctype)                                                                        \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, ctype value[]) {      \
        static name##TYPE *inner_function = NULL;                                                     \
        BEGIN(#name, ALL_BUT_FATAL)                                                                   \
        if (!check_references(s, #name, vr, nvr, value, type, 0, &refused)) return refused;           \
        if (!inner_function) inner_function = INNER(name);                                            \
        return settle(s, #name, inner_function(s->inner->c, vr, nvr, value));                         \
    }
#define SET(name, type, ctype)                                                                        \
    fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const ctype value[]) {\
        static name##TYPE *inner_function = NULL;                                                     \
        BEGIN(#name, (1 << INSTANTIATED) | (1 << INITIALIZATION) | (1 << STEP))                       \
        if (!check_references(s, #name, vr, nvr, value, type, 1, &refused)) return refused;           \
        if (!inner_function) inner_function = INNER(name);                                            \
        return settle(s, #name, inner_function(s->inner->c, vr, nvr, value));                         \
    }

/* ---- the host's view of FMU states ---------------------------------------------------------- */

static State *own_state(Shim *s, fmi2FMUstate state) {
    State *p = s->states;
    while (p && (fmi2FMUstate)p != state) p = p->next;
    return p;
}

/* ---- the FMI functions ---------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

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

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid,
                              fmi2String resourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    char resources[PATH_SIZE], why[PATH_SIZE + 256];
    const char *name = instanceName ? instanceName : "";
    if (!functions) {
        fprintf(stderr, "fmi2Instantiate: functions is NULL (FMI 2.0 requires the callback functions)\n");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        report(name, functions, "fmi2Instantiate: this FMU supports co-simulation only (fmuType = fmi2CoSimulation)");
        return NULL;
    }
    if (!resources_folder(resourceLocation, resources, sizeof resources)) snprintf(resources, sizeof resources, "resources");
    const Table *table = read_table(resources, why, sizeof why);
    if (!table) {
        char message[sizeof why + 64];
        snprintf(message, sizeof message, "fmi2Instantiate: %s", why);
        report(name, functions, message);
        return NULL;
    }
    if (table->guid[0] && (!guid || strcmp(guid, table->guid))) {
        char message[512];
        snprintf(message, sizeof message, "fmi2Instantiate: GUID %s is not this FMU's %s (modelDescription.xml)",
                 guid ? guid : "NULL", table->guid);
        report(name, functions, message);
        return NULL;
    }
    if (!find_python(name, resourceLocation, functions)) return NULL;
    if (!inner_lib) {
        if (!load_inner(name, functions)) return NULL;
        pin_shim();
        atexit(release_python_state);
    }
    Shim *s = (Shim *)calloc(1, sizeof(Shim));
    if (!s) return NULL;
    snprintf(s->name, sizeof s->name, "%s", name);
    s->host_logger = functions->logger;
    s->host_env = functions->componentEnvironment;
    s->host_logging_on = loggingOn;
    s->mode = INSTANTIATED;
    pthread_mutex_lock(&lock);
    instantiations++;
    Inner **p = &pool;
    while (*p && (*p)->table != table) p = &(*p)->next;
    Inner *inner = *p;
    if (inner) {
        *p = inner->next;
        pooled--;
    }
    pthread_mutex_unlock(&lock);
    if (!inner) {
        inner = (Inner *)calloc(1, sizeof(Inner));
        inner->callbacks = *functions;
        inner->callbacks.logger = shim_logger;
        inner->callbacks.componentEnvironment = inner;
        inner->table = table;
        inner->owner = s;
        /* pythonfmu drops every message while logging is off, errors included: keep it on and
         * filter OK-status messages here instead. */
        /* the folder as decoded here (pythonfmu decodes only %20 and plain file://) */
        char uri[PATH_SIZE + 8];
        snprintf(uri, sizeof uri, "file://%s", resources);
        inner->c = INNER(fmi2Instantiate)(name, fmuType, guid, uri, &inner->callbacks, visible, fmi2True);
        if (!inner->c) {
            free(inner);
            free(s);
            return NULL;
        }
    }
    inner->owner = s;
    s->inner = inner;
    pthread_mutex_lock(&lock);
    s->next = live;
    live = s;
    pthread_mutex_unlock(&lock);
    return s;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!is_live(s)) return;
    pthread_mutex_lock(&lock);
    Shim **p = &live;
    while (*p != s) p = &(*p)->next;
    *p = s->next;
    pthread_mutex_unlock(&lock);
    Inner *inner = s->inner;
    if (s->mode != FATAL) {
        for (State *state = s->states, *next; state; state = next) {
            next = state->next;
            INNER(fmi2FreeFMUstate)(inner->c, &state->inner);
            free(state);
        }
        /* pythonfmu leaks 10-30 kB per fmi2Instantiate (its findClass, sys.path): once this FMU
         * was instantiated more than once (a host that cycles; an FMU extracted for one use, as
         * the scenario FMUs' components are, never is), keep the instance, reset (a new Python
         * slave object), for the next fmi2Instantiate */
        inner->owner = NULL;
        pthread_mutex_lock(&lock);
        int keep = pooled < POOL_SIZE && instantiations > 1;
        pooled += keep;
        pthread_mutex_unlock(&lock);
        fmi2Status reset = keep ? INNER(fmi2Reset)(inner->c) : fmi2OK;
        pthread_mutex_lock(&lock);
        if (keep && reset == fmi2OK) {
            inner->next = pool;
            pool = inner;
        }
        pooled -= keep && reset != fmi2OK;
        pthread_mutex_unlock(&lock);
        if (!keep || (reset != fmi2OK && reset != fmi2Fatal)) {
            INNER(fmi2FreeInstance)(inner->c);   /* not after fmi2Fatal, see below */
            free(inner);
        }
    }
    /* after a fatal error pythonfmu has released the instance's Python objects but not forgotten
     * them: freeing it would release them again, so it is left (a true internal error) */
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    BEGIN("fmi2SetDebugLogging", ALL_BUT_FATAL)
    (void)n;
    (void)cats;
    s->host_logging_on = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    static fmi2SetupExperimentTYPE *inner_function = NULL;
    BEGIN("fmi2SetupExperiment", 1 << INSTANTIATED)
    if (!isfinite(startTime)) return refuse(s, "fmi2SetupExperiment", "startTime = %g s must be finite", startTime);
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return refuse(s, "fmi2SetupExperiment", "stopTime = %g s must be finite and not before startTime = %g s",
                      stopTime, startTime);
    if (toleranceDefined && !(isfinite(tolerance) && tolerance > 0.0))
        return refuse(s, "fmi2SetupExperiment", "tolerance = %g must be finite and positive", tolerance);
    if (!inner_function) inner_function = INNER(fmi2SetupExperiment);
    return settle(s, "fmi2SetupExperiment",
                  inner_function(s->inner->c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    static fmi2EnterInitializationModeTYPE *inner_function = NULL;
    BEGIN("fmi2EnterInitializationMode", 1 << INSTANTIATED)
    if (!inner_function) inner_function = INNER(fmi2EnterInitializationMode);
    fmi2Status status = settle(s, "fmi2EnterInitializationMode", inner_function(s->inner->c));
    if (s->mode == INSTANTIATED) s->mode = INITIALIZATION;
    return status;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    static fmi2ExitInitializationModeTYPE *inner_function = NULL;
    BEGIN("fmi2ExitInitializationMode", 1 << INITIALIZATION)
    if (!inner_function) inner_function = INNER(fmi2ExitInitializationMode);
    fmi2Status status = settle(s, "fmi2ExitInitializationMode", inner_function(s->inner->c));
    if (s->mode == INITIALIZATION) s->mode = STEP;
    return status;
}

/* fmi2Terminate is also accepted in the error state, so that a host can release what the model
 * holds (the scenario FMUs' component FMUs) before fmi2FreeInstance. */
fmi2Status fmi2Terminate(fmi2Component c) {
    static fmi2TerminateTYPE *inner_function = NULL;
    BEGIN("fmi2Terminate", (1 << STEP) | (1 << ERROR))
    if (!inner_function) inner_function = INNER(fmi2Terminate);
    int mode = s->mode;
    fmi2Status status = settle(s, "fmi2Terminate", inner_function(s->inner->c));
    if (s->mode == STEP || (mode == ERROR && s->mode == ERROR && status <= fmi2Warning)) s->mode = TERMINATED;
    return status;
}

fmi2Status fmi2Reset(fmi2Component c) {
    static fmi2ResetTYPE *inner_function = NULL;
    BEGIN("fmi2Reset", ALL_BUT_FATAL)
    if (!inner_function) inner_function = INNER(fmi2Reset);
    s->mode = INSTANTIATED;
    return settle(s, "fmi2Reset", inner_function(s->inner->c));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    static fmi2DoStepTYPE *inner_function = NULL;
    BEGIN("fmi2DoStep", 1 << STEP)
    if (!isfinite(t)) return refuse(s, "fmi2DoStep", "currentCommunicationPoint = %g s must be finite", t);
    if (!(isfinite(h) && h > 0.0))
        return refuse(s, "fmi2DoStep", "communicationStepSize = %g s must be finite and positive", h);
    if (!isfinite(t + h) || t + h == t)
        return refuse(s, "fmi2DoStep", "currentCommunicationPoint + communicationStepSize = %g + %g s must be "
                      "finite and after currentCommunicationPoint", t, h);
    if (!inner_function) inner_function = INNER(fmi2DoStep);
    return settle(s, "fmi2DoStep", inner_function(s->inner->c, t, h, noSetPrior));
}

GET(fmi2GetReal, REAL, fmi2Real)
GET(fmi2GetInteger, INTEGER, fmi2Integer)
GET(fmi2GetBoolean, BOOLEAN, fmi2Boolean)
GET(fmi2GetString, STRING, fmi2String)
SET(fmi2SetReal, REAL, fmi2Real)
SET(fmi2SetInteger, INTEGER, fmi2Integer)
SET(fmi2SetBoolean, BOOLEAN, fmi2Boolean)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    static fmi2SetStringTYPE *inner_function = NULL;
    BEGIN("fmi2SetString", (1 << INSTANTIATED) | (1 << INITIALIZATION) | (1 << STEP))
    if (!check_references(s, "fmi2SetString", vr, nvr, value, STRING, 1, &refused)) return refused;
    for (size_t i = 0; i < nvr; i++)
        if (!value[i]) return refuse(s, "fmi2SetString", "value %zu of %zu is NULL", i + 1, nvr);
    if (!inner_function) inner_function = INNER(fmi2SetString);
    return settle(s, "fmi2SetString", inner_function(s->inner->c, vr, nvr, value));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN("fmi2GetFMUstate", ALL_BUT_FATAL)
    if (!state) return refuse(s, "fmi2GetFMUstate", "FMUstate is NULL");
    State *own = *state ? own_state(s, *state) : NULL;
    if (*state && !own) return refuse(s, "fmi2GetFMUstate", "*FMUstate is neither NULL nor a state of this instance");
    fmi2FMUstate inner = NULL;
    int mode = s->mode;
    fmi2Status status = settle(s, "fmi2GetFMUstate", INNER(fmi2GetFMUstate)(s->inner->c, &inner));
    if (status > fmi2Warning || !inner)
        return status > fmi2Warning ? status : refuse(s, "fmi2GetFMUstate", "no state was returned");
    if (own) {
        INNER(fmi2FreeFMUstate)(s->inner->c, &own->inner);
    } else {
        own = (State *)calloc(1, sizeof(State));
        own->next = s->states;
        s->states = own;
    }
    own->inner = inner;
    own->mode = mode;
    *state = (fmi2FMUstate)own;
    return status;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    BEGIN("fmi2SetFMUstate", ALL_BUT_FATAL)
    State *own = own_state(s, state);
    if (!own) return refuse(s, "fmi2SetFMUstate", "FMUstate is not a state of this instance (from its fmi2GetFMUstate "
                            "or fmi2DeSerializeFMUstate, not freed)");
    fmi2Status status = settle(s, "fmi2SetFMUstate", INNER(fmi2SetFMUstate)(s->inner->c, own->inner));
    if (status <= fmi2Warning)
        s->mode = own->mode >= 0 ? own->mode : s->mode == INITIALIZATION ? INITIALIZATION : INSTANTIATED;
    return status;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    BEGIN("fmi2FreeFMUstate", ALL_BUT_FATAL)
    if (!state || !*state) return fmi2OK;
    State **p = &s->states;
    while (*p && (fmi2FMUstate)*p != *state) p = &(*p)->next;
    if (!*p) return refuse(s, "fmi2FreeFMUstate", "*FMUstate is not a state of this instance");
    State *own = *p;
    *p = own->next;
    INNER(fmi2FreeFMUstate)(s->inner->c, &own->inner);
    free(own);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    BEGIN("fmi2SerializedFMUstateSize", ALL_BUT_FATAL)
    State *own = own_state(s, state);
    if (!own) return refuse(s, "fmi2SerializedFMUstateSize", "FMUstate is not a state of this instance");
    if (!size) return refuse(s, "fmi2SerializedFMUstateSize", "size is NULL");
    return settle(s, "fmi2SerializedFMUstateSize", INNER(fmi2SerializedFMUstateSize)(s->inner->c, own->inner, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    BEGIN("fmi2SerializeFMUstate", ALL_BUT_FATAL)
    State *own = own_state(s, state);
    if (!own) return refuse(s, "fmi2SerializeFMUstate", "FMUstate is not a state of this instance");
    size_t needed = 0;
    fmi2Status status = settle(s, "fmi2SerializeFMUstate", INNER(fmi2SerializedFMUstateSize)(s->inner->c, own->inner, &needed));
    if (status > fmi2Warning) return status;
    if (size != needed)
        return refuse(s, "fmi2SerializeFMUstate", "size = %zu bytes, but the state serializes to %zu "
                      "(fmi2SerializedFMUstateSize)", size, needed);
    if (!bytes && size) return refuse(s, "fmi2SerializeFMUstate", "serializedState is NULL");
    return settle(s, "fmi2SerializeFMUstate", INNER(fmi2SerializeFMUstate)(s->inner->c, own->inner, bytes, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    BEGIN("fmi2DeSerializeFMUstate", ALL_BUT_FATAL)
    if (!state) return refuse(s, "fmi2DeSerializeFMUstate", "FMUstate is NULL");
    if (!bytes && size) return refuse(s, "fmi2DeSerializeFMUstate", "serializedState is NULL");
    fmi2FMUstate inner = NULL;
    fmi2Status status = settle(s, "fmi2DeSerializeFMUstate", INNER(fmi2DeSerializeFMUstate)(s->inner->c, bytes, size, &inner));
    if (status > fmi2Warning || !inner) return status > fmi2Warning ? status : refuse(s, "fmi2DeSerializeFMUstate", "no state");
    State *own = (State *)calloc(1, sizeof(State));
    own->inner = inner;
    /* the slave's lifecycle record (fmi_adapter/slave.py, written by json.dumps) says whether it was
     * initialised; the slave checks the bytes themselves (its _fmu_state_from_bytes never raises) */
    static const char initialised[] = "\"initialised\": true";
    own->mode = memmem(bytes, size, initialised, sizeof initialised - 1) ? STEP : -1;
    own->next = s->states;
    s->states = own;
    *state = (fmi2FMUstate)own;
    return status;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
    FORWARD(fmi2GetDirectionalDerivative, ALL_BUT_FATAL, vUnknown, nUnknown, vKnown, nKnown, dvKnown, dvUnknown)
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
    FORWARD(fmi2SetRealInputDerivatives, ALL_BUT_FATAL, vr, nvr, order, value)
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
    FORWARD(fmi2GetRealOutputDerivatives, ALL_BUT_FATAL, vr, nvr, order, value)
fmi2Status fmi2CancelStep(fmi2Component c) FORWARD(fmi2CancelStep, ALL_BUT_FATAL)

/* Status inquiries: forwarded, with the pointer checked; an unsupported kind is fmi2Discard and
 * leaves the instance's state as it was. */
#define STATUS(name, ctype)                                                                           \
    fmi2Status name(fmi2Component c, const fmi2StatusKind k, ctype *v) {                              \
        BEGIN(#name, ALL_BUT_FATAL)                                                                   \
        if (!v) return refuse(s, #name, "value is NULL");                                             \
        int mode = s->mode;                                                                           \
        fmi2Status status = settle(s, #name, INNER(name)(s->inner->c, k, v));                         \
        if (s->mode != FATAL && status <= fmi2Discard) s->mode = mode;                                \
        return status;                                                                                \
    }
STATUS(fmi2GetStatus, fmi2Status)
STATUS(fmi2GetRealStatus, fmi2Real)
STATUS(fmi2GetIntegerStatus, fmi2Integer)
STATUS(fmi2GetBooleanStatus, fmi2Boolean)
STATUS(fmi2GetStringStatus, fmi2String)
