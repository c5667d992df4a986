"""The common head of the small C programs the tests compile to drive an FMU with no Python:
a printf-style FMI 2 logger and LOAD(f), which binds fmi2 function f from the dlopen'ed library."""

HOST_PREAMBLE = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env; (void)name; (void)status;
    va_start(args, message);
    fprintf(stderr, "[%s] ", category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

#define LOAD(f) f##TYPE *f; *(void **)&f = dlsym(lib, #f); if (!f) return 2
"""
