/* The shim's variable table: resources/emff_variables.tsv, which build.py writes into every FMU
 * from its final model description (fmi_adapter/shim_table.py gives the format), and the checks of
 * a get or set's value references against it. (shim_table.c)
 *
 * Contract:
 * - shim_table() returns the table of the FMU in a resources folder, read at its first
 *   fmi2Instantiate and kept for the life of the process (one per folder). It takes its own lock:
 *   instances of the FMU may be created from several threads. NULL, with the reason, for a
 *   missing or malformed file, when memory runs out, or for a GUID other than the table's (the
 *   model description's).
 * - A table is never changed once returned: reading it needs no lock.
 * - shim_refused_references() says why a get or set of some value references is refused (unknown
 *   value references, the wrong type, NULL arrays or strings, a set of a variable that cannot be set in the
 *   instance's state: the rules of src/modelbase/fmi2_states.py, SETTABLE), or returns 0.
 */
#ifndef SHIM_TABLE_H
#define SHIM_TABLE_H

#include <stddef.h>

#include "fmi2Functions.h"

enum { REAL, INTEGER, BOOLEAN, STRING, ENUMERATION };   /* the type of a variable */

typedef struct {
    signed char type;                     /* -1: no variable has this value reference */
    signed char causality, variability;
    const char *name;
} Variable;

typedef struct Table {
    struct Table *next;                   /* the next folder's */
    char resources[4096];
    char guid[128];                       /* "" if the file names none */
    size_t count;                         /* value references 0..count-1 */
    Variable *variables;
    char *text;                           /* the file, holding the names */
} Table;

/* The table of the FMU in the folder `resources`, for an instance of GUID `guid`; NULL with `why`
 * (see above). */
const Table *shim_table(const char *resources, const char *guid, char *why, size_t size);

/* 1 with the reason in `why` if a get (`set` 0) or set (`set` 1) of the `nvr` value references
 * `vr` of variables of `type`, with the value array `values`, is refused while the instance is in
 * the state `state` (described as `state_text`); else 0. */
int shim_refused_references(const Table *t, const fmi2ValueReference vr[], size_t nvr, const void *values,
                            int type, int set, int state, const char *state_text, char *why, size_t size);

#endif
