/* The shim's Python runtime: finding a suitable CPython, starting it in this process, and loading
 * pythonfmu's binary (the inner library), which runs the model in it. (shim_runtime.c)
 *
 * Contract:
 * - shim_start_python() makes a checked interpreter run in this process, or returns 0 after
 *   exactly one fmi2Error message to the host's logger (stderr without one) naming every candidate
 *   tried and why it failed, and what to install. Once one started, later calls return 1 at once.
 *   Candidates (docs/runtime.md, "How an FMU finds its Python"): in a host that already runs
 *   Python (FMPy), that interpreter, once resources/emff_runtime.py confirms it has the packages of
 *   resources/requirements.txt (a second libpython cannot be loaded into a process); otherwise the
 *   first suitable executable of $EMFF_FMI_PYTHON (if set, the only one tried), the build
 *   environment's Python (requirements.txt's "# build-python:" line) and python3 on PATH. Each is
 *   run as `python -I emff_runtime.py requirements.txt`, which checks it and prints its libpython,
 *   prefixes and module search path; that libpython is loaded with RTLD_GLOBAL and started from an
 *   isolated PyConfig (the host's PYTHONHOME/PYTHONPATH are neither read nor changed), and the GIL
 *   is released. Python is never finalised in the host process.
 * - shim_load_inner() loads SHIM_INNER (pythonfmu's binary, next to this library) once, keeps this
 *   library loaded for the life of the process (hosts such as FMPy unload it after every
 *   fmi2FreeInstance) and registers an exit handler that releases pythonfmu's global state before
 *   pythonfmu's own exit-time destructors run (so a host that exits without fmi2FreeInstance exits
 *   cleanly); 0 after one fmi2Error message if it cannot be loaded. INNER(fmi2Xxx) is then the
 *   inner library's function.
 * - shim_inner_instance() gives a pythonfmu instance for a new instance of the shim: a pooled one
 *   of the same FMU, else a new one (pythonfmu's fmi2Instantiate, with logging on: the shim's
 *   logger filters); shim_release_inner() resets one and keeps it in the pool (up to 4) once the
 *   FMU was instantiated more than once in the process (pythonfmu leaks 10-30 kB per
 *   fmi2Instantiate), else frees it.
 * - These take a lock: instances may be created from several threads.
 * - shim_resources_folder() decodes fmi2Instantiate's resource URI; shim_report() logs one
 *   fmi2Error message outside an instance; shim_escape_percent() prepares a text for a logger that
 *   takes it as a format string.
 *
 * Compiled against the build Python's headers (the PyConfig layout of that major.minor, which
 * emff_runtime.py requires of every candidate). Build-time define: SHIM_INNER (file name of the
 * inner library).
 */
#ifndef SHIM_RUNTIME_H
#define SHIM_RUNTIME_H

#include <stddef.h>

#include "fmi2Functions.h"

#define PATH_SIZE 4096

/* The resources folder from fmi2Instantiate's file URI (file:///p, file://localhost/p, file:/p,
 * %-escapes decoded); without one, this library's binaries/linux64/../../resources. 0 if neither. */
int shim_resources_folder(const char *uri, char *out, size_t size);

/* A running Python for the FMU with these resources (see above); 1, else 0 after one message. */
int shim_start_python(fmi2String instance, fmi2String resource_uri, const fmi2CallbackFunctions *functions);

/* pythonfmu's binary loaded (see above); 1, else 0 after one message. */
int shim_load_inner(fmi2String instance, const fmi2CallbackFunctions *functions);

/* One pythonfmu instance, reused after fmi2FreeInstance. */
typedef struct Inner {
    fmi2Component c;
    fmi2CallbackFunctions callbacks;      /* handed to pythonfmu, which keeps a pointer to them */
    void *owner;                          /* the shim's instance; NULL while pooled (messages dropped) */
    const struct Table *table;            /* the FMU's variable table, which identifies the FMU */
    struct Inner *next;                   /* in the pool */
} Inner;

/* A pythonfmu instance of the FMU with `table` (see above), whose messages go to `logger` with
 * the Inner as environment; NULL after a message (pythonfmu's, or "out of memory"). */
Inner *shim_inner_instance(fmi2String name, fmi2String guid, const char *resources, const fmi2CallbackFunctions *functions,
                           fmi2Boolean visible, const struct Table *table, fmi2CallbackLogger logger);

/* Give back a pythonfmu instance that had no fatal error (see above). */
void shim_release_inner(Inner *inner);

/* The inner library's function `name` (of type nameTYPE); valid once shim_load_inner succeeded. */
void *shim_inner_function(const char *name);
#define INNER(name) ((name##TYPE *)shim_inner_function(#name))

/* One fmi2Error message (printf's `format` and arguments) to functions->logger, or to stderr
 * without one. */
void shim_report(fmi2String instance, const fmi2CallbackFunctions *functions, const char *format, ...)
    __attribute__((format(printf, 3, 4)));

/* `text` with '%' doubled into `escaped` (at most `size` bytes): a format without arguments. */
void shim_escape_percent(const char *text, char *escaped, size_t size);

#endif
