/* A minimal FMI 2.0 co-simulation host in C, with no Python in its process.

   usage: fmi2_host FMU_DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE LOGGING
                    IN_VRS IN_VALUES OUT_VRS
     FMU_DIR     the unzipped FMU
     LOGGING     1 or 0: the loggingOn argument of fmi2Instantiate
     IN_VRS      comma-separated Real value references held at IN_VALUES (may be "-")
     OUT_VRS     comma-separated Real value references to print

   It runs the FMI 2.0 co-simulation calling sequence: instantiate, setupExperiment,
   enter initialisation, set the inputs, exit; STEPS steps at t = k * STEP_SIZE with
   the inputs set before each, the state taken before step STEPS / 2; then the state
   restored and the second half run again; then fmi2Reset and the whole run again;
   freeFMUstate, terminate, freeInstance. Every row is printed as
     <phase> <k> <output values with %.17g>
   with phase "run", "restored" or "reset" and k the number of steps taken. Log
   messages go to stderr as "log <status> <category>: <message>". Exit status 0 when
   every call returned fmi2OK, 2 when fmi2Instantiate returned NULL, 3 when another
   call failed, 1 for a usage or loading error. */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) \
    X(fmi2Reset) X(fmi2GetReal) X(fmi2SetReal) X(fmi2DoStep) X(fmi2GetFMUstate) \
    X(fmi2SetFMUstate) X(fmi2FreeFMUstate)

static struct {
#define FIELD(name) name##TYPE *name;
    FUNCTIONS(FIELD)
#undef FIELD
} fmi;

static const char *status_name(fmi2Status status) {
    static const char *names[] = {"ok", "warning", "discard", "error", "fatal", "pending"};
    return status >= 0 && status <= 5 ? names[status] : "?";
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)instance;
    char text[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message ? message : "", args);
    va_end(args);
    fprintf(stderr, "log %s %s: %s\n", status_name(status), category ? category : "", text);
}

static size_t parse_list(const char *text, double **out) {
    size_t n = 0, capacity = 8;
    double *values = malloc(capacity * sizeof *values);
    if (strcmp(text, "-") != 0) {
        const char *p = text;
        while (*p) {
            char *end;
            double v = strtod(p, &end);
            if (end == p) break;
            if (n == capacity) values = realloc(values, (capacity *= 2) * sizeof *values);
            values[n++] = v;
            p = *end == ',' ? end + 1 : end;
        }
    }
    *out = values;
    return n;
}

static fmi2Component c;
static int failed = 0;

static void check(fmi2Status status, const char *call) {
    if (status != fmi2OK) {
        fprintf(stderr, "host: %s returned %s\n", call, status_name(status));
        failed = 1;
    }
}

static fmi2ValueReference *in_vr, *out_vr;
static double *in_value, *out_value;
static size_t n_in, n_out;

static void set_inputs(void) {
    if (n_in) check(fmi.fmi2SetReal(c, in_vr, n_in, in_value), "fmi2SetReal");
}

static void print_row(const char *phase, int k) {
    if (n_out) check(fmi.fmi2GetReal(c, out_vr, n_out, out_value), "fmi2GetReal");
    printf("%s %d", phase, k);
    for (size_t i = 0; i < n_out; i++) printf(" %.17g", out_value[i]);
    printf("\n");
}

static void initialise(void) {
    check(fmi.fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
          "fmi2SetupExperiment");
    check(fmi.fmi2EnterInitializationMode(c), "fmi2EnterInitializationMode");
    set_inputs();
    check(fmi.fmi2ExitInitializationMode(c), "fmi2ExitInitializationMode");
}

static void step(int k, double h) {
    set_inputs();
    check(fmi.fmi2DoStep(c, k * h, h, fmi2True), "fmi2DoStep");
}

static fmi2ValueReference *to_vrs(const double *values, size_t n) {
    fmi2ValueReference *vrs = malloc((n ? n : 1) * sizeof *vrs);
    for (size_t i = 0; i < n; i++) vrs[i] = (fmi2ValueReference)values[i];
    return vrs;
}

int main(int argc, char **argv) {
    if (argc != 10) {
        fprintf(stderr, "usage: %s FMU_DIR MODEL_IDENTIFIER GUID STEPS STEP_SIZE LOGGING "
                        "IN_VRS IN_VALUES OUT_VRS\n", argv[0]);
        return 1;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    int steps = atoi(argv[4]);
    double h = strtod(argv[5], NULL);
    int logging = atoi(argv[6]);
    double *vr_values;
    n_in = parse_list(argv[7], &vr_values);
    in_vr = to_vrs(vr_values, n_in);
    free(vr_values);
    if (parse_list(argv[8], &in_value) != n_in) {
        fprintf(stderr, "host: %zu input references but another number of values\n", n_in);
        return 1;
    }
    n_out = parse_list(argv[9], &vr_values);
    out_vr = to_vrs(vr_values, n_out);
    free(vr_values);
    out_value = malloc((n_out ? n_out : 1) * sizeof *out_value);

    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, model);
    snprintf(resources, sizeof resources, "file://%s/resources", dir);
    void *library = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "host: dlopen failed: %s\n", dlerror());
        return 1;
    }
#define RESOLVE(name)                                                          \
    if (!(fmi.name = (name##TYPE *)dlsym(library, #name))) {                   \
        fprintf(stderr, "host: %s has no %s\n", path, #name);                  \
        return 1;                                                              \
    }
    FUNCTIONS(RESOLVE)
#undef RESOLVE

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    c = fmi.fmi2Instantiate("instance", fmi2CoSimulation, guid, resources, &callbacks,
                            fmi2False, logging ? fmi2True : fmi2False);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate returned NULL\n");
        return 2;
    }
    initialise();
    print_row("run", 0);
    int half = steps / 2;
    fmi2FMUstate state = NULL;
    for (int k = 0; k < steps; k++) {
        if (k == half) check(fmi.fmi2GetFMUstate(c, &state), "fmi2GetFMUstate");
        step(k, h);
        print_row("run", k + 1);
    }
    check(fmi.fmi2SetFMUstate(c, state), "fmi2SetFMUstate");
    for (int k = half; k < steps; k++) {
        step(k, h);
        print_row("restored", k + 1);
    }
    check(fmi.fmi2Reset(c), "fmi2Reset");
    initialise();
    print_row("reset", 0);
    for (int k = 0; k < steps; k++) {
        step(k, h);
        print_row("reset", k + 1);
    }
    check(fmi.fmi2FreeFMUstate(c, &state), "fmi2FreeFMUstate");
    check(fmi.fmi2Terminate(c), "fmi2Terminate");
    fmi.fmi2FreeInstance(c);
    free(in_vr);
    free(out_vr);
    free(in_value);
    free(out_value);
    return failed ? 3 : 0;
}
