/* Three small FMI 2.0 co-simulation FMUs written in C (not by pythonfmu), one per -DMODEL_<name>, for
   testing the master with foreign FMUs:

   STAIR     Integer output `counter` = number of whole `period`s elapsed, Boolean output `odd` (counter
             odd). Like the Modelica Reference FMU Stair it ends the simulation itself: the doStep that
             would pass `stop` returns fmi2Discard and fmi2Terminated is then true.
             vr 0 counter, 1 odd, 2 period (s), 3 stop (s).
   LISTENER  Integer input `n`, Boolean input `flag`; Real output `x` = n + 0.5 flag (direct
             feedthrough). vr 0 n, 1 flag, 2 x.
   GAIN      Real input `u`, Real output `y` = k u + b (direct feedthrough), state get/set supported
             (the implicit coupling rolls it back). vr 0 u, 1 y, 2 k, 3 b.

   Values live in one array per type; vr indexes it. Unsupported calls return fmi2Error. */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define NR 4
#define NI 2
#define NB 2
typedef struct {
    double r[NR];
    int i[NI];
    int b[NB];
    double time;
    int terminated;
    const fmi2CallbackFunctions *cb;
    char name[64];
} Model;

static void update(Model *m) {
#if defined(MODEL_STAIR)
    m->i[0] = (int)floor(m->time / m->r[2] + 1e-9);
    m->b[1] = m->i[0] % 2;
#elif defined(MODEL_LISTENER)
    m->r[2] = m->i[0] + 0.5 * (m->b[1] != 0);
#elif defined(MODEL_GAIN)
    m->r[1] = m->r[2] * m->r[0] + m->r[3];
#endif
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Model *m = calloc(1, sizeof(Model));
    m->cb = cb;
    strncpy(m->name, name, sizeof(m->name) - 1);
#if defined(MODEL_STAIR)
    m->r[2] = 0.1;
    m->r[3] = 1e300;
#elif defined(MODEL_GAIN)
    m->r[2] = 1.0;
#endif
    update(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd, fmi2Real t1) {
    ((Model *)c)->time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { update((Model *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2OK; }

#define ACCESS(T, field, N, GET, SET)                                                                  \
    fmi2Status GET(fmi2Component c, const fmi2ValueReference vr[], size_t n, T v[]) {                  \
        Model *m = c; update(m);                                                                        \
        for (size_t k = 0; k < n; k++) { if (vr[k] >= N) return fmi2Error; v[k] = m->field[vr[k]]; }   \
        return fmi2OK;                                                                                  \
    }                                                                                                   \
    fmi2Status SET(fmi2Component c, const fmi2ValueReference vr[], size_t n, const T v[]) {            \
        Model *m = c;                                                                                   \
        for (size_t k = 0; k < n; k++) { if (vr[k] >= N) return fmi2Error; m->field[vr[k]] = v[k]; }   \
        return fmi2OK;                                                                                  \
    }
ACCESS(fmi2Real, r, NR, fmi2GetReal, fmi2SetReal)
ACCESS(fmi2Integer, i, NI, fmi2GetInteger, fmi2SetInteger)
ACCESS(fmi2Boolean, b, NB, fmi2GetBoolean, fmi2SetBoolean)

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Model *m = c;
#if defined(MODEL_STAIR)
    if (t + h > m->r[3] + 1e-12) {
        m->terminated = 1;
        if (m->cb && m->cb->logger)
            m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Discard, "logStatusDiscard",
                          "stop time of the stair reached");
        return fmi2Discard;
    }
#endif
    m->time = t + h;
    update(m);
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Model *)c)->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Model *copy = *s ? (Model *)*s : malloc(sizeof(Model));
    memcpy(copy, c, sizeof(Model));
    *s = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { memcpy(c, s, sizeof(Model)); return fmi2OK; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { free(*s); *s = NULL; return fmi2OK; }

#define UNSUPPORTED(decl) decl { return fmi2Error; }
UNSUPPORTED(fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]))
UNSUPPORTED(fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]))
UNSUPPORTED(fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n))
UNSUPPORTED(fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n))
UNSUPPORTED(fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s))
UNSUPPORTED(fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu, const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real df[]))
UNSUPPORTED(fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], const fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[], fmi2Real v[]))
UNSUPPORTED(fmi2Status fmi2CancelStep(fmi2Component c))
UNSUPPORTED(fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v))
UNSUPPORTED(fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v))
UNSUPPORTED(fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v))
UNSUPPORTED(fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v))
