/*
 * C half of the master's FMI 2.0 callback functions.
 *
 * The FMI 2.0 logger callback is C-variadic: `message` is a printf format and the
 * variadic arguments fill it. Stable Rust cannot define a variadic function, so
 * this shim does the formatting and hands the finished string to the Rust side,
 * `cosim_fmi2_log_sink` in src/fmu/logging.rs.
 *
 * Guarantees towards the Rust side:
 *  - `message` passed to the sink is NULL only if the FMU passed a NULL format;
 *    otherwise it is a NUL-terminated string valid for the duration of the call.
 *  - A message is never cut short without saying so: it is formatted into a
 *    stack buffer if it fits, otherwise into a heap buffer of the measured size;
 *    only if that allocation fails is the stack-buffer text delivered, ending in
 *    an explicit truncation marker.
 *  - `instanceName` and `category` are passed through untouched (maybe NULL).
 *
 * The memory callbacks (`allocateMemory`, `freeMemory`) are thin wrappers of the
 * C library's calloc/free so that the FMU and the master agree on the allocator.
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2ComponentEnvironment;

/* The Rust side (src/fmu/logging.rs), given by cosim_fmi2_set_log_sink before any
 * callback is handed out. A pointer rather than an extern symbol: a Rust symbol the
 * C side names must be exported (#[no_mangle]), and a library that links the master
 * (an FMU that runs a co-simulation inside) would then export it beside its fmi2
 * functions. */
typedef void (*cosim_log_sink_fn)(fmi2ComponentEnvironment env, const char *instanceName,
                                  int status, const char *category, const char *message);

static cosim_log_sink_fn log_sink_fn = NULL;

void cosim_fmi2_set_log_sink(cosim_log_sink_fn sink) {
    __atomic_store_n(&log_sink_fn, sink, __ATOMIC_RELEASE);
}

static void cosim_fmi2_log_sink(fmi2ComponentEnvironment env, const char *instanceName,
                                int status, const char *category, const char *message) {
    cosim_log_sink_fn sink = __atomic_load_n(&log_sink_fn, __ATOMIC_ACQUIRE);
    if (sink != NULL) {
        sink(env, instanceName, status, category, message);
    }
}

#if defined(__GNUC__) || defined(__clang__)
#define COSIM_PRINTF_FORMAT(fmt_index, first_arg) \
    __attribute__((format(printf, fmt_index, first_arg)))
#else
#define COSIM_PRINTF_FORMAT(fmt_index, first_arg)
#endif

void cosim_fmi2_logger(fmi2ComponentEnvironment env, const char *instanceName, int status,
                       const char *category, const char *message, ...)
    COSIM_PRINTF_FORMAT(5, 6);

#define COSIM_STACK_BUFFER 512

static const char TRUNCATED_MARKER[] = " [cosim: log message truncated: out of memory]";
static const char UNFORMATTABLE_PREFIX[] =
    "[cosim: the FMU sent a log message printf could not format; its raw format string "
    "follows] ";

/* Overwrites the end of `buffer` (a full, NUL-terminated buffer of `size` bytes)
 * with TRUNCATED_MARKER, so that the cut is visible to the reader. */
static void mark_truncated(char *buffer, size_t size) {
    size_t marker_len = sizeof TRUNCATED_MARKER - 1;
    if (size > marker_len) {
        memcpy(buffer + size - 1 - marker_len, TRUNCATED_MARKER, marker_len);
        buffer[size - 1] = '\0';
    }
}

/* Delivers `prefix` followed by `text`, without formatting either. */
static void deliver_concatenated(fmi2ComponentEnvironment env, const char *instanceName,
                                 int status, const char *category, const char *prefix,
                                 const char *text) {
    size_t prefix_len = strlen(prefix);
    size_t text_len = strlen(text);
    char *heap = malloc(prefix_len + text_len + 1);
    if (heap != NULL) {
        memcpy(heap, prefix, prefix_len);
        memcpy(heap + prefix_len, text, text_len + 1);
        cosim_fmi2_log_sink(env, instanceName, status, category, heap);
        free(heap);
    } else {
        char stack[COSIM_STACK_BUFFER];
        size_t copied;
        memset(stack, 0, sizeof stack);
        copied = prefix_len < sizeof stack - 1 ? prefix_len : sizeof stack - 1;
        memcpy(stack, prefix, copied);
        strncat(stack, text, sizeof stack - 1 - copied);
        if (prefix_len + text_len > sizeof stack - 1) {
            mark_truncated(stack, sizeof stack);
        }
        cosim_fmi2_log_sink(env, instanceName, status, category, stack);
    }
}

void cosim_fmi2_logger(fmi2ComponentEnvironment env, const char *instanceName, int status,
                       const char *category, const char *message, ...) {
    char stack[COSIM_STACK_BUFFER];
    va_list args;
    int needed;
    char *heap;

    if (message == NULL) {
        cosim_fmi2_log_sink(env, instanceName, status, category, NULL);
        return;
    }

    /* First pass: format into the stack buffer and measure. */
    va_start(args, message);
    needed = vsnprintf(stack, sizeof stack, message, args);
    va_end(args);

    if (needed < 0) {
        deliver_concatenated(env, instanceName, status, category, UNFORMATTABLE_PREFIX,
                             message);
        return;
    }
    if ((size_t)needed < sizeof stack) {
        cosim_fmi2_log_sink(env, instanceName, status, category, stack);
        return;
    }

    /* Second pass: the message is longer than the stack buffer. */
    heap = malloc((size_t)needed + 1);
    if (heap == NULL) {
        mark_truncated(stack, sizeof stack);
        cosim_fmi2_log_sink(env, instanceName, status, category, stack);
        return;
    }
    va_start(args, message);
    needed = vsnprintf(heap, (size_t)needed + 1, message, args);
    va_end(args);
    if (needed < 0) {
        free(heap);
        deliver_concatenated(env, instanceName, status, category, UNFORMATTABLE_PREFIX,
                             message);
        return;
    }
    cosim_fmi2_log_sink(env, instanceName, status, category, heap);
    free(heap);
}

/* fmi2CallbackAllocateMemory: zero-initialised, as the standard requires. */
void *cosim_fmi2_calloc(size_t nobj, size_t size) {
    if (nobj == 0 || size == 0) {
        /* calloc(0, ..) may return NULL, which an FMU would take for failure. */
        return calloc(1, 1);
    }
    return calloc(nobj, size);
}

/* fmi2CallbackFreeMemory: NULL is allowed and ignored. */
void cosim_fmi2_free(void *obj) {
    free(obj);
}
