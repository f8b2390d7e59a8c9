/* A pitch controller FMU (FMI 2.0 co-simulation) written by hand against the standard's
 * headers, with its own names, units and sign, for testing variable maps:
 *   vr 0  ref_deg       input   deg    pitch command, positive nose up
 *   vr 1  pitch_deg     input   deg    measured pitch, positive nose up
 *   vr 2  q_dps         input   deg/s  measured pitch rate, positive nose up
 *   vr 3  rudder        output  deg    rudder, positive NOSE DOWN (the opposite of delta_h)
 *   vr 4  Kp, 5 Ki, 6 Kd, 7 rudder_max, 8 rudder_rate   parameters (deg, deg/s)
 * The law is pid_law.h; each step integrates over the time the previous output was held.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "pid_law.h"

enum { VR_REF, VR_PITCH, VR_Q, VR_RUDDER, VR_KP, VR_KI, VR_KD, VR_MAX, VR_RATE, N_VR };

typedef struct {
    double v[N_VR];
    double last_step;  /* the previous call's step size, 0 before the first */
    PidLaw law;
    fmi2CallbackFunctions cb;
    char name[64];
} Instance;

static void publish(Instance *c) { c->v[VR_RUDDER] = -c->law.delta; }

static void load_law(Instance *c) {
    c->law.kp = c->v[VR_KP];
    c->law.ki = c->v[VR_KI];
    c->law.kd = c->v[VR_KD];
    c->law.max_deg = c->v[VR_MAX];
    c->law.rate_dps = c->v[VR_RATE];
}

static void defaults(Instance *c) {
    memset(c->v, 0, sizeof c->v);
    c->v[VR_KP] = 0.35;
    c->v[VR_KI] = 0.275;
    c->v[VR_KD] = 0.0;
    c->v[VR_MAX] = 0.35 * 57.29577951308232;
    c->v[VR_RATE] = 20.0 * 57.29577951308232;
    c->last_step = 0.0;
    pid_reset(&c->law);
    load_law(c);
    publish(c);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)resources; (void)visible; (void)logging; (void)guid;
    if (type != fmi2CoSimulation) return NULL;
    Instance *c = calloc(1, sizeof *c);
    if (!c) return NULL;
    if (functions) c->cb = *functions;
    strncpy(c->name, name ? name : "", sizeof c->name - 1);
    defaults(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_on, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stop_on, fmi2Real stop) {
    (void)c; (void)tol_on; (void)tol; (void)start; (void)stop_on; (void)stop;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *s = c;
    load_law(s);
    publish(s);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { defaults(c); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    Instance *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR) return fmi2Error;
        value[i] = s->v[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    Instance *s = c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR || vr[i] == VR_RUDDER) return fmi2Error;
        s->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    (void)t; (void)no_prior;
    Instance *s = c;
    double held = s->last_step > 0.0 ? s->last_step : h;
    pid_step(&s->law, held, s->v[VR_REF], s->v[VR_PITCH], s->v[VR_Q]);
    s->last_step = h;
    publish(s);
    return fmi2OK;
}

/* the rest of the interface: nothing to do, or not supported (declared so in the XML) */
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String v[]) { (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; (void)n; return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n; return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                   fmi2FMUstate *s) {
    (void)c; (void)s; (void)b; (void)n; return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v; return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
