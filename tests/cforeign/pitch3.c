/* The pitch controller of pitch2.c as an FMI 3.0 co-simulation FMU (Float64 variables;
 * the same names, units, sign and law; see pitch2.c). Functions for what it does not
 * support are in pitch3_stubs.c.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "pid_law.h"

enum { VR_REF, VR_PITCH, VR_Q, VR_RUDDER, VR_KP, VR_KI, VR_KD, VR_MAX, VR_RATE, N_VR };

typedef struct {
    double v[N_VR];
    double last_step;
    PidLaw law;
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

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean logging, fmi3Boolean event_mode, fmi3Boolean early_return,
    const fmi3ValueReference required[], size_t n_required, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging;
    (void)early_return; (void)required; (void)n_required; (void)env; (void)log; (void)update;
    if (event_mode) return NULL;  /* no event mode in this FMU */
    Instance *c = calloc(1, sizeof *c);
    if (c) defaults(c);
    return c;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                               const fmi3String cats[]) {
    (void)c; (void)on; (void)n; (void)cats;
    return fmi3OK;
}
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tol_on, fmi3Float64 tol,
                                       fmi3Float64 start, fmi3Boolean stop_on,
                                       fmi3Float64 stop) {
    (void)c; (void)tol_on; (void)tol; (void)start; (void)stop_on; (void)stop;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    load_law(c);
    publish(c);
    return fmi3OK;
}
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { defaults(c); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 values[], size_t n_values) {
    Instance *s = c;
    if (n_values != n) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR) return fmi3Error;
        values[i] = s->v[vr[i]];
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 values[], size_t n_values) {
    Instance *s = c;
    if (n_values != n) return fmi3Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VR || vr[i] == VR_RUDDER) return fmi3Error;
        s->v[vr[i]] = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior,
                      fmi3Boolean *event_needed, fmi3Boolean *terminate,
                      fmi3Boolean *early_return, fmi3Float64 *last_time) {
    (void)no_prior;
    Instance *s = c;
    double held = s->last_step > 0.0 ? s->last_step : h;
    pid_step(&s->law, held, s->v[VR_REF], s->v[VR_PITCH], s->v[VR_Q]);
    s->last_step = h;
    publish(s);
    *event_needed = fmi3False;
    *terminate = fmi3False;
    *early_return = fmi3False;
    *last_time = t + h;
    return fmi3OK;
}
