/* A small FMI 2.0 co-simulation FMU that follows the standard exactly and takes every
 * liberty the standard allows, for testing the compliance checks of cosim/validate.py.
 *
 * Model: x' = k u (forward Euler over each communication step), y = x + u_lim.
 *   vr 0  u      input, Real, no declared range (NaN is accepted: the FMU need not refuse it)
 *   vr 1  u_lim  input, Real, min -1, max 1 (out-of-range values accepted: the FMU decides)
 *   vr 2  k      parameter, fixed (no guard against setting it after initialisation)
 *   vr 3  x      output, calculated
 *   vr 4  y      output, calculated
 *
 * Liberties taken:
 *   - a step that starts in [DISCARD_FROM, DISCARD_TO) and is longer than DISCARD_MAX_STEP
 *     is discarded (fmi2Discard, nothing computed, last successful time = the start);
 *   - with -DENDS_AT=<t>, the step that reaches t is discarded with fmi2Terminated true;
 *   - with -DFIXED_STEP, canHandleVariableCommunicationStepSize is false (in the XML);
 *   - with -DONCE_PER_PROCESS, a second live instance in the process is refused (the
 *     XML declares canBeInstantiatedOnlyOncePerProcess).
 * It checks the calling sequence of FMI 2.0 section 4.2.4 and returns fmi2Error on a call
 * in the wrong state (for example fmi2DoStep after a discard without fmi2SetFMUstate).
 *
 * -DNOISY: every step logs a message at error level and returns fmi2OK (allowed, but
 * an importer takes it for a failure: a warning of the sequence check).
 *
 * Compile-time switches that break exactly one rule (each caught by one check):
 *   -DVIOLATE_RESET        fmi2Reset keeps the integrator state          (sequence)
 *   -DVIOLATE_SHARED       the integrator state is shared by instances   (instances)
 *   -DVIOLATE_LEAK         1 MB per instance never freed                 (memory)
 *   -DVIOLATE_STATE        fmi2SetFMUstate does not restore x            (state)
 *   -DVIOLATE_STATE_OWNER  a state restores only into the instance that saved it
 *                                                                       (state-new-instance)
 *   -DVIOLATE_INIT_OUTPUTS outputs computed only in fmi2ExitInitializationMode
 *                                                                       (init-outputs)
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef DISCARD_FROM
#define DISCARD_FROM 0.2
#endif
#ifndef DISCARD_TO
#define DISCARD_TO 0.3
#endif
#ifndef DISCARD_MAX_STEP
#define DISCARD_MAX_STEP 0.025
#endif

enum { VR_U, VR_U_LIM, VR_K, VR_X, VR_Y, N_VR };
typedef enum { INSTANTIATED, INIT_MODE, STEP_COMPLETE, STEP_FAILED, TERMINATED, ERROR_STATE }
    Mode;

typedef struct {  /* everything an FMU state holds */
    double time, x, u, u_lim, k;
    int terminated;
    Mode mode;
    const void *owner;
} Values;

typedef struct {
    Values v;
    fmi2CallbackFunctions cb;
    fmi2String name;
    int logging;
} Instance;

#ifdef VIOLATE_SHARED
static double shared_x;
#define X(c) shared_x
#else
#define X(c) ((c)->v.x)
#endif

#ifdef ONCE_PER_PROCESS
static int live_instances;
#endif

static void say(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[512];
    va_list ap;
    if (!c->cb.logger || (!c->logging && status == fmi2OK)) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* the text itself is the message: importers written in Python (FMPy) do not expand
     * the logger's varargs, and the texts here hold no '%' */
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, text);
}

static fmi2Status wrong_state(Instance *c, const char *call) {
    say(c, fmi2Error, "logStatusError", "%s is not allowed in this state (%d)", call, c->v.mode);
    c->v.mode = ERROR_STATE;
    return fmi2Error;
}

static void reset_values(Instance *c) {
    c->v.time = 0.0;
    X(c) = 0.0;
    c->v.u = 1.0;
    c->v.u_lim = 0.0;
    c->v.k = 2.0;
    c->v.terminated = 0;
    c->v.mode = INSTANTIATED;
}

static double output(Instance *c, fmi2ValueReference vr) {
#ifdef VIOLATE_INIT_OUTPUTS
    if (c->v.mode == INIT_MODE) return 0.0;  /* stale: computed only on exit */
#endif
    return vr == VR_X ? X(c) : X(c) + c->v.u_lim;
}

/* ---------------------------------------------------------------- common functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n,
                               const fmi2String categories[]) {
    (void)n; (void)categories;
    ((Instance *)comp)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *c;
    (void)resources; (void)visible;
    if (type != fmi2CoSimulation || !cb || !cb->logger) return NULL;
    if (!guid || strcmp(guid, "{6a2f0f3c-3c1e-4d7e-9b51-2c1d4c0e5a11}") != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "wrong GUID %s", guid ? guid : "(null)");
        return NULL;
    }
#ifdef ONCE_PER_PROCESS
    if (live_instances > 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "only one instance per process");
        return NULL;
    }
    live_instances++;
#endif
    c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = *cb;
    c->name = strdup(name ? name : "");
    c->logging = loggingOn;
    reset_values(c);
#ifdef VIOLATE_LEAK
    {   /* 1 MB, touched so that it counts in the RSS, chained where no free reaches it */
        static char *leaked;
        char *block = malloc(1 << 20);
        if (block) {
            memset(block, 1, 1 << 20);
            *(char **)block = leaked;
            leaked = block;
        }
    }
#endif
    return c;
}

void fmi2FreeInstance(fmi2Component comp) {
    Instance *c = comp;
    if (!c) return;
#ifdef ONCE_PER_PROCESS
    live_instances--;
#endif
    free((void *)c->name);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *c = comp;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c->v.mode != INSTANTIATED) return wrong_state(c, "fmi2SetupExperiment");
    c->v.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp) {
    Instance *c = comp;
    if (c->v.mode != INSTANTIATED) return wrong_state(c, "fmi2EnterInitializationMode");
    c->v.mode = INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp) {
    Instance *c = comp;
    if (c->v.mode != INIT_MODE) return wrong_state(c, "fmi2ExitInitializationMode");
    c->v.mode = STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp) {
    Instance *c = comp;
    if (c->v.mode != STEP_COMPLETE && c->v.mode != STEP_FAILED)
        return wrong_state(c, "fmi2Terminate");
    c->v.mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp) {
    Instance *c = comp;
#ifdef VIOLATE_RESET
    double kept = X(c);
    reset_values(c);
    X(c) = kept;
#else
    reset_values(c);
#endif
    return fmi2OK;
}

/* ---------------------------------------------------------------- values */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    Instance *c = comp;
    size_t i;
    if (c->v.mode == INSTANTIATED) return wrong_state(c, "fmi2GetReal");
    for (i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_U: value[i] = c->v.u; break;
        case VR_U_LIM: value[i] = c->v.u_lim; break;
        case VR_K: value[i] = c->v.k; break;
        case VR_X: case VR_Y: value[i] = output(c, vr[i]); break;
        default:
            say(c, fmi2Error, "logStatusError", "no Real with value reference %u", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    Instance *c = comp;
    size_t i;
    if (c->v.mode != INSTANTIATED && c->v.mode != INIT_MODE && c->v.mode != STEP_COMPLETE)
        return wrong_state(c, "fmi2SetReal");
    for (i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_U: c->v.u = value[i]; break;
        case VR_U_LIM: c->v.u_lim = value[i]; break;
        case VR_K: c->v.k = value[i]; break;  /* no guard: the importer must not */
        default:
            say(c, fmi2Error, "logStatusError", "cannot set value reference %u", vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

static fmi2Status no_such(fmi2Component comp, size_t n, const char *what) {
    if (n == 0) return fmi2OK;
    say(comp, fmi2Error, "logStatusError", "this FMU has no %s variables", what);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) { (void)vr; (void)v; return no_such(c, n, "Integer"); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) { (void)vr; (void)v; return no_such(c, n, "Boolean"); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) { (void)vr; (void)v; return no_such(c, n, "String"); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) { (void)vr; (void)v; return no_such(c, n, "Integer"); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) { (void)vr; (void)v; return no_such(c, n, "Boolean"); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) { (void)vr; (void)v; return no_such(c, n, "String"); }

/* ---------------------------------------------------------------- FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    Instance *c = comp;
    Values *copy = *state ? *state : malloc(sizeof(Values));
    if (!copy) return fmi2Error;
    *copy = c->v;
#ifdef VIOLATE_SHARED
    copy->x = shared_x;
#endif
    copy->owner = c;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state) {
    Instance *c = comp;
    const Values *saved = state;
#ifdef VIOLATE_STATE_OWNER
    if (saved->owner != c) {
        say(c, fmi2Error, "logStatusError", "this FMU state belongs to another instance");
        return fmi2Error;
    }
#endif
#ifdef VIOLATE_STATE
    {
        double x = c->v.x;
        c->v = *saved;
        c->v.x = x;
    }
#else
    c->v = *saved;
#endif
#ifdef VIOLATE_SHARED
    shared_x = saved->x;
#endif
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state) {
    (void)comp;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size) {
    (void)comp; (void)state;
    *size = sizeof(Values);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    if (size < sizeof(Values)) {
        say(comp, fmi2Error, "logStatusError", "serialization buffer too small");
        return fmi2Error;
    }
    memcpy(bytes, state, sizeof(Values));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    Values *copy;
    if (size != sizeof(Values)) {
        say(comp, fmi2Error, "logStatusError", "a serialized state has %zu bytes, not %zu",
            size, sizeof(Values));
        return fmi2Error;
    }
    copy = malloc(sizeof(Values));
    if (!copy) return fmi2Error;
    memcpy(copy, bytes, sizeof(Values));
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    say(c, fmi2Error, "logStatusError", "no directional derivatives");
    return fmi2Error;
}

/* ---------------------------------------------------------------- co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    say(c, fmi2Error, "logStatusError", "canInterpolateInputs is false");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    say(c, fmi2Error, "logStatusError", "maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *c = comp;
    (void)noSetPrior;
    if (c->v.mode != STEP_COMPLETE) return wrong_state(c, "fmi2DoStep");
    if (!(h > 0.0) || fabs(t - c->v.time) > 1e-9 * (1.0 + fabs(t))) {
        say(c, fmi2Error, "logStatusError", "fmi2DoStep(%.17g, %.17g) but the FMU is at %.17g",
            t, h, c->v.time);
        c->v.mode = ERROR_STATE;
        return fmi2Error;
    }
#ifdef ENDS_AT
    if (t + h >= ENDS_AT - 1e-12) {
        say(c, fmi2Discard, "logEvents", "the simulation ends at t = %g", t);
        c->v.terminated = 1;
        c->v.mode = STEP_FAILED;
        return fmi2Discard;
    }
#endif
    if (t >= DISCARD_FROM - 1e-12 && t < DISCARD_TO - 1e-12 && h > DISCARD_MAX_STEP + 1e-12) {
        say(c, fmi2Discard, "logEvents", "a step of %g s at t = %g is too long for the "
            "transient here (at most %g s)", h, t, DISCARD_MAX_STEP);
        c->v.mode = STEP_FAILED;
        return fmi2Discard;
    }
    X(c) += c->v.k * c->v.u * h;
    c->v.time = t + h;
#ifdef NOISY
    say(c, fmi2Error, "logStatusError", "a step like any other (this message is noise)");
#endif
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { return wrong_state(c, "fmi2CancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    say(c, fmi2Discard, "logStatusError", "no asynchronous steps");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value) {
    Instance *c = comp;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->v.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                fmi2Boolean *value) {
    Instance *c = comp;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = c->v.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
