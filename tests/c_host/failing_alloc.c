/* An LD_PRELOAD library for the out-of-memory test: the N-th malloc or calloc called from the
 * library whose path ends with $FAIL_IN (the FMU's shim) returns NULL, N = $FAIL_ALLOCATION; every
 * other allocation, and every one from other libraries (Python, pythonfmu), is glibc's. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);

static long counted = 0;

/* Whether this allocation, called from `caller`, is the one to fail. */
static int fails(void *caller) {
    const char *in = getenv("FAIL_IN"), *nth = getenv("FAIL_ALLOCATION");
    Dl_info info;
    if (!in || !nth || !dladdr(caller, &info) || !info.dli_fname) return 0;
    size_t length = strlen(info.dli_fname), suffix = strlen(in);
    if (length < suffix || strcmp(info.dli_fname + length - suffix, in)) return 0;
    return ++counted == atol(nth);
}

void *malloc(size_t size) {
    return fails(__builtin_return_address(0)) ? NULL : __libc_malloc(size);
}

void *calloc(size_t count, size_t size) {
    return fails(__builtin_return_address(0)) ? NULL : __libc_calloc(count, size);
}
