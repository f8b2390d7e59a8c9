/* The FMI 2.0 binary that `supercav build` puts in front of pythonfmu's library.

   pythonfmu's binaries/linux64/<model>.so uses the Python of its host and does not link
   libpython: a host without Python (a C or C++ master) cannot even load it ("undefined
   symbol: _Py_NoneStruct"), and linking libpython into it is not enough, because
   Python's own extension modules resolve their symbols in the global scope. This
   library is the FMU's binary instead; pythonfmu's is beside it under another name.
   On the first fmi2Instantiate it
   1. loads libpython with RTLD_GLOBAL, only when the host has no Python yet
      (Py_IsInitialized is not in the global scope); the library is the first of
      - $SUPERCAV_LIBPYTHON (a path to libpython3.X.so),
      - the library of the `python3` on PATH (asked for LIBDIR / INSTSONAME),
      - the library of the interpreter that built the FMU (recorded at build time);
      with the last two the embedded interpreter is told which executable it is, so
      that it finds that interpreter's prefix, virtual environment and site-packages;
   2. loads pythonfmu's library (RTLD_LOCAL) and forwards every fmi2 function to it.
   Any failure is reported through the FMI logger callback (whatever the logging
   flag) and on stderr, and fmi2Instantiate returns NULL.

   Logging: pythonfmu drops every message, errors included, while logging is off. Its
   library is therefore always instantiated with logging on, and this library filters:
   a message with a status other than fmi2OK always reaches the host, an fmi2OK message
   only when the host switched logging on (and, if it named categories, in one of them).

   Exit: pythonfmu keeps its interpreter state in a static std::shared_ptr, which the
   C++ runtime destroys at exit(); its library destructor (finalizePythonInterpreter,
   run later by _dl_fini) then assigns to that destroyed shared_ptr and decrements a
   reference count in freed heap memory, where malloc may keep a free-list pointer:
   "corrupted double-linked list" at exit, depending on the heap's history. An exit
   handler registered here, after pythonfmu's library is loaded, runs before that
   destructor and releases the state properly, so that both later steps find it empty.
   It is registered again after the first successful instantiation, so that it also
   runs before the exit handlers of the extension modules the model imported (they
   then find their references already released by Py_Finalize). */

#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "loader_config.h" /* LOADER_BUILD_PYTHON, LOADER_BUILD_LIBPYTHON: written by
                              cosim/loader/__init__.py */

#define LIBPYTHON_ENV "SUPERCAV_LIBPYTHON"
#define REAL_SUFFIX ".pythonfmu.so" /* binaries/linux64/<model>.so -> <model>.pythonfmu.so */
#define MESSAGE_SIZE 4096

/* ------------------------------------------------------------ pythonfmu's functions */
#define REAL_FUNCTIONS(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) \
    X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) \
    X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) \
    X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

static struct {
#define FIELD(name) name##TYPE *name;
    REAL_FUNCTIONS(FIELD)
#undef FIELD
    void (*finalize)(void);
} real;

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static pthread_mutex_t exit_handler_lock = PTHREAD_MUTEX_INITIALIZER;
static int loaded_ok = 0;
static int registered_after_instance = 0;
static char load_error[MESSAGE_SIZE];
static char model[256] = "pythonfmu"; /* the FMU's model identifier, from our file name */

/* One instance as the host sees it: pythonfmu's component and what filtering needs. */
typedef struct {
    fmi2CallbackFunctions callbacks; /* given to pythonfmu: our logger, the host's rest */
    fmi2CallbackLogger host_logger;
    fmi2ComponentEnvironment host_environment;
    fmi2Component component;
    int host_logging;
    size_t n_categories;
    char **categories;
    int instantiating;
    int stepping;          /* inside fmi2DoStep */
    int step_interrupted;  /* pythonfmu reported a KeyboardInterrupt from do_step */
    char name[256];        /* the instance name, for our own messages */
    char last_error[MESSAGE_SIZE];
} Instance;

static void append(char *buffer, size_t size, const char *format, ...) {
    size_t used = strlen(buffer);
    if (used + 1 >= size) return;
    va_list args;
    va_start(args, format);
    vsnprintf(buffer + used, size - used, format, args);
    va_end(args);
}

static int is_file(const char *path) {
    struct stat info;
    return path && *path && stat(path, &info) == 0 && S_ISREG(info.st_mode);
}

/* ------------------------------------------------------------------- finding Python */
/* Ask the python3 on PATH for its shared library and its executable (two lines). */
static int ask_python_on_path(char *library, char *executable, size_t size, char *why,
                              size_t why_size) {
    FILE *pipe = popen(
        "python3 -c 'import os, sys, sysconfig as s; "
        "print(os.path.join(s.get_config_var(\"LIBDIR\") or \"\", "
        "s.get_config_var(\"INSTSONAME\") or \"\")); print(sys.executable)' 2>/dev/null",
        "r");
    if (!pipe) {
        append(why, why_size, "; python3 on PATH: cannot run it");
        return 0;
    }
    int ok = fgets(library, (int)size, pipe) != NULL && fgets(executable, (int)size, pipe) != NULL;
    int status = pclose(pipe);
    if (!ok || status != 0) {
        append(why, why_size, "; python3 on PATH: none, or it did not answer");
        return 0;
    }
    library[strcspn(library, "\n")] = '\0';
    executable[strcspn(executable, "\n")] = '\0';
    if (!is_file(library)) {
        append(why, why_size, "; python3 on PATH (%s) has no shared libpython (%s)",
               executable, library);
        return 0;
    }
    return 1;
}

static int open_libpython(const char *path, const char *executable, char *why,
                          size_t why_size, const char *origin) {
    void *handle = dlopen(path, RTLD_NOW | RTLD_GLOBAL);
    if (!handle) {
        append(why, why_size, "; %s %s: %s", origin, path, dlerror());
        return 0;
    }
    /* tell the interpreter pythonfmu is about to initialise which executable it is, so
       that it computes that interpreter's prefix (and reads its pyvenv.cfg) */
    typedef void (*SetProgramName)(const wchar_t *);
    typedef wchar_t *(*DecodeLocale)(const char *, size_t *);
    typedef int (*IsInitialized)(void);
    SetProgramName set_name = (SetProgramName)dlsym(handle, "Py_SetProgramName");
    DecodeLocale decode = (DecodeLocale)dlsym(handle, "Py_DecodeLocale");
    IsInitialized initialized = (IsInitialized)dlsym(handle, "Py_IsInitialized");
    if (executable && *executable && set_name && decode && initialized && !initialized()) {
        wchar_t *name = decode(executable, NULL);
        if (name) set_name(name); /* kept: Python holds on to the pointer */
    }
    return 1;
}

static int load_libpython(char *why, size_t why_size) {
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized")) return 1; /* the host has Python */
    const char *chosen = getenv(LIBPYTHON_ENV);
    if (chosen && *chosen) /* an explicit choice is not second-guessed */
        return open_libpython(chosen, NULL, why, why_size, "$" LIBPYTHON_ENV " =");
    char library[MESSAGE_SIZE] = "", executable[MESSAGE_SIZE] = "";
    if (ask_python_on_path(library, executable, sizeof library, why, why_size)
        && open_libpython(library, executable, why, why_size, "the library of python3 on PATH,"))
        return 1;
    if (is_file(LOADER_BUILD_LIBPYTHON))
        return open_libpython(LOADER_BUILD_LIBPYTHON, LOADER_BUILD_PYTHON, why, why_size,
                              "the build interpreter's library,");
    append(why, why_size, "; the build interpreter's library %s: no such file",
           LOADER_BUILD_LIBPYTHON);
    return 0;
}

/* --------------------------------------------------------------- loading pythonfmu */
static void release_python_state(void) {
    if (real.finalize) real.finalize();
}

static void load(void) {
    char why[MESSAGE_SIZE] = "";
    Dl_info self;
    if (!dladdr((void *)&load, &self) || !self.dli_fname) {
        snprintf(load_error, sizeof load_error, "cannot find the path of its own binary");
        return;
    }
    /* never unloaded: the exit handler below lives here, and pythonfmu's library (which
       cannot be unloaded either) keeps pointers into our instances */
    dlopen(self.dli_fname, RTLD_NOW | RTLD_NODELETE | RTLD_NOLOAD);
    const char *base = strrchr(self.dli_fname, '/');
    snprintf(model, sizeof model, "%s", base ? base + 1 : self.dli_fname);
    char *ext = strrchr(model, '.');
    if (ext) *ext = '\0';
    if (!load_libpython(why, sizeof why)) {
        snprintf(load_error, sizeof load_error,
                 "no Python 3 library to embed (set " LIBPYTHON_ENV
                 " to a libpython3.X.so, or put a python3 built with --enable-shared "
                 "on PATH)%s", why);
        return;
    }
    char path[MESSAGE_SIZE];
    snprintf(path, sizeof path, "%s", self.dli_fname);
    char *dot = strrchr(path, '.');
    if (!dot || strcmp(dot, ".so") != 0) {
        snprintf(load_error, sizeof load_error, "its binary %s does not end with .so", path);
        return;
    }
    *dot = '\0';
    append(path, sizeof path, "%s", REAL_SUFFIX);
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!handle) {
        snprintf(load_error, sizeof load_error, "cannot load pythonfmu's library: %s",
                 dlerror());
        return;
    }
#define RESOLVE(name)                                                                   \
    real.name = (name##TYPE *)dlsym(handle, #name);                                     \
    if (!real.name) {                                                                   \
        snprintf(load_error, sizeof load_error, "%s has no %s", path, #name);           \
        return;                                                                         \
    }
    REAL_FUNCTIONS(RESOLVE)
#undef RESOLVE
    real.finalize = (void (*)(void))dlsym(handle, "finalizePythonInterpreter");
    atexit(release_python_state);
    loaded_ok = 1;
}

/* ------------------------------------------------------------------------ logging */
static int category_wanted(const Instance *inst, fmi2String category) {
    if (inst->n_categories == 0) return 1;
    for (size_t i = 0; i < inst->n_categories; i++)
        if (category && strcmp(inst->categories[i], category) == 0) return 1;
    return 0;
}

static void forward_log(fmi2ComponentEnvironment environment, fmi2String instance_name,
                        fmi2Status status, fmi2String category, fmi2String message, ...) {
    Instance *inst = (Instance *)environment;
    if (!inst) return;
    /* pythonfmu's report of an exception from do_step that its message cannot name: the
       KeyboardInterrupt that Python's signal handling raises carries no value ("unknown
       error"), any exception of the model's code is caught by the FMU base or named */
    if (inst->stepping && status >= fmi2Error && message
        && strstr(message, "[doStep] PyObject_CallMethod")
        && (strstr(message, "KeyboardInterrupt") || strstr(message, "unknown error"))) {
        inst->step_interrupted = 1; /* fmi2DoStep says what happened instead */
        return;
    }
    if (status >= fmi2Error && message) {
        snprintf(inst->last_error, sizeof inst->last_error, "%s", message);
    }
    int wanted = status != fmi2OK || (inst->host_logging && category_wanted(inst, category));
    if (wanted && inst->host_logger)
        inst->host_logger(inst->host_environment, instance_name, status, category, message);
}

static void report(const fmi2CallbackFunctions *functions, fmi2String instance_name,
                   const char *message) {
    fprintf(stderr, "%s FMU (%s): %s\n", model, instance_name ? instance_name : "?",
            message);
    fflush(stderr);
    if (functions && functions->logger)
        functions->logger(functions->componentEnvironment, instance_name, fmi2Fatal,
                          "logStatusFatal", message);
}

static void free_categories(Instance *inst) {
    for (size_t i = 0; i < inst->n_categories; i++) free(inst->categories[i]);
    free(inst->categories);
    inst->categories = NULL;
    inst->n_categories = 0;
}

/* ------------------------------------------------------------- the FMI 2.0 functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instance_name, fmi2Type fmu_type, fmi2String guid,
                              fmi2String resource_location,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean logging_on) {
    pthread_once(&load_once, load);
    if (!loaded_ok) {
        report(functions, instance_name, load_error);
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) {
        report(functions, instance_name, "out of memory");
        return NULL;
    }
    if (functions) {
        inst->callbacks = *functions;
        inst->host_logger = functions->logger;
        inst->host_environment = functions->componentEnvironment;
    }
    inst->callbacks.logger = forward_log;
    inst->callbacks.componentEnvironment = inst;
    snprintf(inst->name, sizeof inst->name, "%s", instance_name ? instance_name : "");
    inst->host_logging = logging_on == fmi2True;
    inst->instantiating = 1;
    inst->component = real.fmi2Instantiate(instance_name, fmu_type, guid, resource_location,
                                           &inst->callbacks, visible, fmi2True);
    inst->instantiating = 0;
    if (!inst->component) {
        /* the reason reached the host's logger already (status fatal): stderr only */
        fprintf(stderr, "%s FMU (%s): fmi2Instantiate failed: %s\n", model,
                instance_name ? instance_name : "?",
                inst->last_error[0] ? inst->last_error : "pythonfmu gave no reason");
        fflush(stderr);
        free(inst);
        return NULL;
    }
    pthread_mutex_lock(&exit_handler_lock);
    if (!registered_after_instance) { /* after the exit handlers of what the model loaded */
        registered_after_instance = 1;
        atexit(release_python_state);
    }
    pthread_mutex_unlock(&exit_handler_lock);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    real.fmi2FreeInstance(inst->component);
    free_categories(inst);
    free(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean logging_on, size_t n_categories,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    free_categories(inst);
    inst->host_logging = logging_on == fmi2True;
    if (logging_on == fmi2True && n_categories > 0 && categories) {
        inst->categories = calloc(n_categories, sizeof *inst->categories);
        if (inst->categories) {
            for (size_t i = 0; i < n_categories; i++)
                if (categories[i] && (inst->categories[inst->n_categories] = strdup(categories[i])))
                    inst->n_categories++;
        }
    }
    /* pythonfmu keeps logging everything; the filter above decides */
    return real.fmi2SetDebugLogging(inst->component, fmi2True, 0, NULL);
}

/* Every other function: the same call on pythonfmu's component. */
#define FORWARD(name, params, args)                                                     \
    fmi2Status name params {                                                            \
        Instance *inst = (Instance *)c;                                                 \
        if (!inst) return fmi2Error;                                                    \
        return real.name args;                                                          \
    }

FORWARD(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
         fmi2Real start_time, fmi2Boolean stop_time_defined, fmi2Real stop_time),
        (inst->component, tolerance_defined, tolerance, start_time, stop_time_defined,
         stop_time))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (inst->component))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (inst->component))
FORWARD(fmi2Terminate, (fmi2Component c), (inst->component))
FORWARD(fmi2Reset, (fmi2Component c), (inst->component))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2GetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2GetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2GetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2SetReal,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2SetInteger,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2SetBoolean,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2SetString,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (inst->component, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (inst->component, state))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate state), (inst->component, state))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), (inst->component, state))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size),
        (inst->component, state, size))
FORWARD(fmi2SerializeFMUstate,
        (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size),
        (inst->component, state, bytes, size))
FORWARD(fmi2DeSerializeFMUstate,
        (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state),
        (inst->component, bytes, size, state))
FORWARD(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference unknowns[], size_t n_unknowns,
         const fmi2ValueReference knowns[], size_t n_knowns, const fmi2Real dv_known[],
         fmi2Real dv_unknown[]),
        (inst->component, unknowns, n_unknowns, knowns, n_knowns, dv_known, dv_unknown))
FORWARD(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         const fmi2Real value[]),
        (inst->component, vr, n, order, value))
FORWARD(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[],
         fmi2Real value[]),
        (inst->component, vr, n, order, value))
/* Ctrl-C in a Python host: Python raises KeyboardInterrupt at the next check of its
   pending signals. Inside the model's do_step that is caught by the FMU base, but the
   check made on entering do_step comes before any handler of the model's, and pythonfmu
   turns the exception into fmi2Fatal. The model did nothing then: the step is discarded
   instead, and the interrupt is raised again for the host (PyErr_SetInterrupt needs no
   lock and does nothing where Python does not handle SIGINT). */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real current_time, fmi2Real step,
                      fmi2Boolean no_prior_state) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    inst->stepping = 1;
    inst->step_interrupted = 0;
    fmi2Status status = real.fmi2DoStep(inst->component, current_time, step, no_prior_state);
    inst->stepping = 0;
    if (inst->step_interrupted && status == fmi2Fatal) {
        if (inst->host_logger) /* before the interrupt, which a Python logger would get */
            inst->host_logger(inst->host_environment, inst->name, fmi2Discard,
                              "logStatusDiscard",
                              "the step was interrupted (Ctrl-C in the host) before the model "
                              "began it: nothing was computed; the interrupt is passed on to "
                              "the host");
        void (*set_interrupt)(void) = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_SetInterrupt");
        if (set_interrupt) set_interrupt();
        return fmi2Discard;
    }
    return status;
}
FORWARD(fmi2CancelStep, (fmi2Component c), (inst->component))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Status *value),
        (inst->component, kind, value))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Real *value),
        (inst->component, kind, value))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value),
        (inst->component, kind, value))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value),
        (inst->component, kind, value))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2String *value),
        (inst->component, kind, value))
