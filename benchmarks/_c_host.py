"""The common head of the benchmarks' C timing hosts: FMI 2 logger, a monotonic clock and
LOAD(f), which binds fmi2 function f from the dlopen'ed FMU library."""

HOST_PREAMBLE = r"""
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)status;
    fprintf(stderr, "[%s] %s\n", category, message);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

#define LOAD(f) f##TYPE *f; *(void **)&f = dlsym(lib, #f); if (!f) return 2
"""

#: C: cpu_now(), for hosts that time themselves
CPU_CLOCK = r"""
/* CPU time of this process: robust to a loaded machine, where wall time includes waiting for a core */
static double cpu_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
"""
