/* NativePdController: the EMFF conventional comparison law (paper eq. 4-2; the project's
   src/emff_controller/conventional.py) as a plain C FMI 2.0 co-simulation FMU, for a compile-time
   number of satellites N_SAT (5, the paper's).

   model_variables.h is written by build.py from the project's declarations: the value references
   (VR_<name> is the first element of an array, row-major, 1-based structured names), each
   variable's type, causality, name and start value, and the constants MU_EARTH, R_EARTH.

   Law, at the start of each step (time t = base + k h, from the FMU's own step count):
     f_cmd_j    = -f_g,j + m_j [lp1 lp2 (r_d,j - r_j) - (lp1 + lp2) v_j],  f_cmd_1 = -sum_{j>=2} f_cmd_j
                  f_g,j = m_j n^2 (3 o o^T - E) r_j, o(t) = [cos(n t + phase0), sin(n t + phase0), 0]  (frame I)
     tau_cmd_j  = 0
     hdot_cmd_j = C^{B_j/I} tau_em_j - omega_j x (J_j omega_j + h_j) + la1 dsigma_j + la2 omega_j      (B_j)
                  (0 for j > rw_count)
   The outputs are held over the step; they are zero until the first doStep.

   Errors: a call in the wrong state or with bad arguments (unknown value reference, wrong type,
   NULL pointers, a parameter set after initialisation) is refused: fmi2Error and a logged message,
   the instance unchanged. A model error (a non-finite value set, bad parameters at
   exitInitializationMode, a non-contiguous or non-positive step) fails the instance: fmi2Error, and
   every later call that would use the model is refused naming the first reason, until fmi2Reset or
   fmi2SetFMUstate with a state saved before the failure. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_variables.h"

typedef enum { INSTANTIATED, INITIALIZATION_MODE, STEP_COMPLETE, TERMINATED } Mode;
static const char *const MODE_NAME[] = {"Instantiated", "Initialization Mode", "Step Complete", "Terminated"};

typedef struct {              /* everything fmi2GetFMUstate saves */
    Mode mode;
    int failed;               /* a model error happened; reason says which */
    char reason[512];
    double base, h;           /* communication time t = base + k h, never accumulated */
    long long k;
    double v[N_VARS];         /* every variable by value reference; Integer and Boolean as double */
} State;

typedef struct {
    State s;
    fmi2CallbackFunctions cb;
    char name[256];
    int debug_logging;
} Model;

#define STATE_MAGIC "NPDC0001"   /* serialized state: magic, then the State struct */

#define MAGIC_SIZE 8

/* Log "function: message" (fmt is printf-style) with status; fmi2OK messages only with debug logging.
   The logger gets the formatted text as its message: the texts contain no '%'. */
static void say(Model *m, fmi2Status status, const char *function, const char *fmt, va_list args) {
    char text[1024];
    int used;
    if (m->cb.logger == NULL || (status == fmi2OK && !m->debug_logging)) return;
    used = snprintf(text, sizeof text, "%s: ", function);
    vsnprintf(text + used, sizeof text - (size_t)used, fmt, args);
    m->cb.logger(m->cb.componentEnvironment, m->name, status, status == fmi2OK ? "logAll" : "logStatusError", text);
}

/* A call the instance refuses (wrong state, bad arguments): fmi2Error, logged, instance unchanged. */
static fmi2Status refuse(Model *m, const char *function, const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    say(m, fmi2Error, function, fmt, args);
    va_end(args);
    return fmi2Error;
}

/* A model error: fmi2Error, logged; the instance keeps its first reason and refuses further work. */
static fmi2Status fail(Model *m, const char *function, const char *fmt, ...) {
    va_list args;
    if (!m->s.failed) {
        va_start(args, fmt);
        vsnprintf(m->s.reason, sizeof m->s.reason, fmt, args);
        va_end(args);
        m->s.failed = 1;
    }
    va_start(args, fmt);
    say(m, fmi2Error, function, fmt, args);
    va_end(args);
    return fmi2Error;
}

/* fmi2Error unless the instance is in one of the allowed modes (a bit mask of 1 << Mode) and has not failed. */
static fmi2Status check_mode(Model *m, const char *function, unsigned allowed) {
    if (m->s.failed) return refuse(m, function, "refused, the instance failed earlier: %s", m->s.reason);
    if (!(allowed & (1u << m->s.mode)))
        return refuse(m, function, "not allowed in %s (FMI 2.0 co-simulation state machine)", MODE_NAME[m->s.mode]);
    return fmi2OK;
}

#define IN(mode) (1u << (mode))

static void set_start_values(State *s) {
    memset(s, 0, sizeof *s);
    s->mode = INSTANTIATED;
    memcpy(s->v, VAR_START, sizeof s->v);
}

/* ---- the law ------------------------------------------------------------------------------ */

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double *a, const double *b, double *out) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* C^{B/I} = E + (8 s~^2 - 4 (1 - s.s) s~) / (1 + s.s)^2 of the MRP s of B relative to I. */
static void dcm_from_mrp(const double *s, double C[3][3]) {
    double s2 = dot3(s, s), a = 8.0 / pow(1.0 + s2, 2.0), b = 4.0 * (1.0 - s2) / pow(1.0 + s2, 2.0);
    int i, k;
    for (i = 0; i < 3; i++) {
        for (k = 0; k < 3; k++) C[i][k] = a * s[i] * s[k];
        C[i][i] += 1.0 - a * s2;
    }
    C[0][1] += b * s[2];
    C[0][2] -= b * s[1];
    C[1][0] -= b * s[2];
    C[1][2] += b * s[0];
    C[2][0] += b * s[1];
    C[2][1] -= b * s[0];
}

/* MRP of B relative to D from sigma_B, sigma_D (both relative to I), the short set. */
static void mrp_error(const double *sb, const double *sd_given, double *out) {
    double sd[3], c[3], nb = dot3(sb, sb), nd = dot3(sd_given, sd_given), den, e2;
    int k;
    memcpy(sd, sd_given, sizeof sd);
    den = 1.0 + nd * nb + 2.0 * dot3(sd, sb);
    if (fabs(den) < 1e-12) {   /* B and D 360 deg apart on opposite shadow sets: use D's shadow */
        for (k = 0; k < 3; k++) sd[k] = -sd[k] / fmax(nd, 1e-300);
        nd = dot3(sd, sd);
        den = 1.0 + nd * nb + 2.0 * dot3(sd, sb);
    }
    cross3(sb, sd, c);
    for (k = 0; k < 3; k++) out[k] = ((1.0 - nd) * sb[k] - (1.0 - nb) * sd[k] + 2.0 * c[k]) / den;
    e2 = dot3(out, out);
    if (e2 > 1.0)
        for (k = 0; k < 3; k++) out[k] = -out[k] / e2;
}

/* The commands at time t (s) from the inputs, into the outputs. */
static void commands(State *s, double t) {
    const double *v = s->v, *mass = v + VR_mass, *inertia = v + VR_inertia, *r_d = v + VR_r_d;
    const double *sigma_d = v + VR_sigma_d, *r = v + VR_r, *vel = v + VR_v, *sigma = v + VR_sigma;
    const double *omega = v + VR_omega, *h = v + VR_h, *tau_em = v + VR_tau_em;
    double *f = s->v + VR_f_cmd, *tau = s->v + VR_tau_cmd, *hdot = s->v + VR_hdot_cmd;
    const double lp1 = v[VR_lambda_p1], lp2 = v[VR_lambda_p2], la1 = v[VR_lambda_a1], la2 = v[VR_lambda_a2];
    const int rw_count = (int)v[VR_rw_count], gravity_gradient = v[VR_gravity_gradient] != 0.0;
    const double mean_motion = sqrt(MU_EARTH / pow(R_EARTH + v[VR_altitude], 3.0));
    const double angle = mean_motion * t + v[VR_phase0], o[3] = {cos(angle), sin(angle), 0.0};
    int j, k, l;
    for (j = 0; j < N_SAT; j++) {
        const double *rj = r + 3 * j, *wj = omega + 3 * j;
        double ro = 3.0 * dot3(rj, o), C[3][3], Jw_h[3], gyro[3], err[3], tau_B;
        for (k = 0; k < 3; k++) {
            double f_g = gravity_gradient ? mass[j] * (mean_motion * mean_motion * (ro * o[k] - rj[k])) : 0.0;
            f[3 * j + k] = -f_g + mass[j] * (lp1 * lp2 * (r_d[3 * j + k] - rj[k]) - (lp1 + lp2) * vel[3 * j + k]);
            tau[3 * j + k] = 0.0;
        }
        dcm_from_mrp(sigma + 3 * j, C);
        for (k = 0; k < 3; k++) {
            Jw_h[k] = 0.0;
            for (l = 0; l < 3; l++) Jw_h[k] += inertia[9 * j + 3 * k + l] * wj[l];
            Jw_h[k] += h[3 * j + k];
        }
        cross3(wj, Jw_h, gyro);
        mrp_error(sigma + 3 * j, sigma_d + 3 * j, err);
        for (k = 0; k < 3; k++) {
            tau_B = C[k][0] * tau_em[3 * j] + C[k][1] * tau_em[3 * j + 1] + C[k][2] * tau_em[3 * j + 2];
            hdot[3 * j + k] = j < rw_count ? tau_B - gyro[k] + la1 * err[k] + la2 * wj[k] : 0.0;
        }
    }
    for (k = 0; k < 3; k++) {   /* exact sum f = 0 */
        double others = 0.0;
        for (j = 1; j < N_SAT; j++) others += f[3 * j + k];
        f[k] = -others;
    }
}

/* NULL if the parameters are valid, else why not (into text). */
static const char *invalid_parameters(const State *s, char *text, size_t size) {
    const double *v = s->v, *mass = v + VR_mass, *r_d = v + VR_r_d;
    static const struct { int vr; const char *name; } gains[] = {
        {VR_lambda_p1, "lambda_p1"}, {VR_lambda_p2, "lambda_p2"}, {VR_lambda_a1, "lambda_a1"}, {VR_lambda_a2, "lambda_a2"}};
    double total = 0.0, com[3] = {0.0, 0.0, 0.0}, largest = 1.0;
    int rw_count = (int)v[VR_rw_count], j, k, l;
    if (rw_count < 1 || rw_count > N_SAT) {
        snprintf(text, size, "rw_count = %d must lie in 1..%d", rw_count, N_SAT);
        return text;
    }
    for (j = 0; j < N_SAT; j++) {
        const double *J = v + VR_inertia + 9 * j;
        double L[3][3], biggest = 0.0;
        if (!(mass[j] > 0.0)) {
            snprintf(text, size, "mass[%d] = %.17g kg of satellite %d must be finite and positive", j + 1, mass[j], j + 1);
            return text;
        }
        for (k = 0; k < 9; k++) biggest = fmax(biggest, fabs(J[k]));
        for (k = 0; k < 3; k++)
            for (l = 0; l < 3; l++)
                if (fabs(J[3 * k + l] - J[3 * l + k]) > 1e-12 * biggest + 1e-12 * fabs(J[3 * l + k])) {
                    snprintf(text, size, "inertia[%d,*,*] of satellite %d is not symmetric", j + 1, j + 1);
                    return text;
                }
        for (k = 0; k < 3; k++) {   /* Cholesky: positive definite iff every pivot is positive */
            for (l = 0; l <= k; l++) {
                double sum = J[3 * k + l];
                int i;
                for (i = 0; i < l; i++) sum -= L[k][i] * L[l][i];
                if (l < k) {
                    L[k][l] = sum / L[l][l];
                } else if (!(sum > 0.0)) {
                    snprintf(text, size, "inertia[%d,*,*] of satellite %d is not positive definite", j + 1, j + 1);
                    return text;
                } else {
                    L[k][k] = sqrt(sum);
                }
            }
        }
        total += mass[j];
        for (k = 0; k < 3; k++) {
            com[k] += mass[j] * r_d[3 * j + k];
            largest = fmax(largest, fabs(r_d[3 * j + k]));
        }
    }
    if (!(v[VR_altitude] > 0.0)) {
        snprintf(text, size, "altitude = %.17g m must be positive", v[VR_altitude]);
        return text;
    }
    for (k = 0; k < 3; k++) com[k] /= total;
    if (sqrt(dot3(com, com)) > 1e-6 * largest) {
        snprintf(text, size, "the targets r_d have their centre of mass at [%.6g, %.6g, %.6g] m; it must be the "
                 "origin of frame I (EM forces are internal)", com[0], com[1], com[2]);
        return text;
    }
    for (k = 0; k < 4; k++)
        if (!(v[gains[k].vr] >= 0.0)) {
            snprintf(text, size, "%s = %.17g must be finite and non-negative", gains[k].name, v[gains[k].vr]);
            return text;
        }
    return NULL;
}

/* ---- FMI: instance and modes ------------------------------------------------------------------ */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Model probe, *m;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;   /* nowhere to report it */
    memset(&probe, 0, sizeof probe);
    probe.cb = *functions;
    snprintf(probe.name, sizeof probe.name, "%s", instanceName != NULL ? instanceName : "");
    if (instanceName == NULL || instanceName[0] == '\0') {
        refuse(&probe, "fmi2Instantiate", "instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        refuse(&probe, "fmi2Instantiate", "fmuType must be fmi2CoSimulation: this FMU has no Model Exchange interface");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_GUID) != 0) {
        refuse(&probe, "fmi2Instantiate", "fmuGUID %s is not this FMU's %s (modelDescription.xml and binary differ)",
               fmuGUID != NULL ? fmuGUID : "(NULL)", MODEL_GUID);
        return NULL;
    }
    m = calloc(1, sizeof *m);
    if (m == NULL) {
        refuse(&probe, "fmi2Instantiate", "out of memory");
        return NULL;
    }
    *m = probe;
    m->debug_logging = loggingOn;
    set_start_values(&m->s);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    Model *m = c;
    (void)categories;
    if (m == NULL) return fmi2Error;
    (void)nCategories;
    m->debug_logging = loggingOn;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Model *m = c;
    (void)toleranceDefined;
    (void)tolerance;
    if (m == NULL) return fmi2Error;
    if (check_mode(m, "fmi2SetupExperiment", IN(INSTANTIATED)) != fmi2OK) return fmi2Error;
    if (!isfinite(startTime)) return refuse(m, "fmi2SetupExperiment", "startTime = %g s is not finite", startTime);
    if (stopTimeDefined && !(stopTime >= startTime))
        return refuse(m, "fmi2SetupExperiment", "stopTime = %.17g s is before startTime = %.17g s", stopTime, startTime);
    m->s.base = startTime;
    m->s.k = 0;
    m->s.h = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    if (check_mode(m, "fmi2EnterInitializationMode", IN(INSTANTIATED)) != fmi2OK) return fmi2Error;
    m->s.mode = INITIALIZATION_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = c;
    char text[512];
    if (m == NULL) return fmi2Error;
    if (check_mode(m, "fmi2ExitInitializationMode", IN(INITIALIZATION_MODE)) != fmi2OK) return fmi2Error;
    if (invalid_parameters(&m->s, text, sizeof text) != NULL) return fail(m, "fmi2ExitInitializationMode", "%s", text);
    m->s.mode = STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    if (!m->s.failed && m->s.mode != STEP_COMPLETE)
        return refuse(m, "fmi2Terminate", "not allowed in %s (FMI 2.0 co-simulation state machine)", MODE_NAME[m->s.mode]);
    m->s.mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    set_start_values(&m->s);
    return fmi2OK;
}

/* ---- FMI: values ------------------------------------------------------------------------------- */

/* fmi2OK if every value reference names a variable of the given type ('R', 'I', 'B'). */
static fmi2Status check_references(Model *m, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                   const void *values, char type) {
    size_t i;
    if (nvr > 0 && (vr == NULL || values == NULL)) return refuse(m, function, "NULL value reference or value array");
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_VARS) return refuse(m, function, "value reference %u is not a variable of this FMU", vr[i]);
        if (VAR_TYPE[vr[i]] != type)
            return refuse(m, function, "value reference %u is %s, of another type", vr[i], VAR_NAME[vr[i]]);
    }
    return fmi2OK;
}

static fmi2Status get_values(Model *m, const char *function, const fmi2ValueReference vr[], size_t nvr,
                             const void *values, char type) {
    if (m->s.mode == INSTANTIATED)
        return refuse(m, function, "not allowed in Instantiated (FMI 2.0 co-simulation state machine)");
    return check_references(m, function, vr, nvr, values, type);
}

/* fmi2OK if the variables may be set now: parameters before exitInitializationMode, inputs until terminate. */
static fmi2Status check_settable(Model *m, const char *function, const fmi2ValueReference vr[], size_t nvr,
                                 const void *values, char type) {
    size_t i;
    if (check_mode(m, function, IN(INSTANTIATED) | IN(INITIALIZATION_MODE) | IN(STEP_COMPLETE)) != fmi2OK)
        return fmi2Error;
    if (check_references(m, function, vr, nvr, values, type) != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        char kind = VAR_CAUSALITY[vr[i]];
        if (kind == 'o') return refuse(m, function, "%s is an output: it cannot be set", VAR_NAME[vr[i]]);
        if (kind == 'p' && m->s.mode == STEP_COMPLETE)
            return refuse(m, function, "%s is a fixed parameter: it cannot be set after exitInitializationMode",
                          VAR_NAME[vr[i]]);
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (get_values(m, "fmi2GetReal", vr, nvr, value, 'R') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = m->s.v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (get_values(m, "fmi2GetInteger", vr, nvr, value, 'I') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)m->s.v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (get_values(m, "fmi2GetBoolean", vr, nvr, value, 'B') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) value[i] = m->s.v[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    return get_values(m, "fmi2GetString", vr, nvr, value, 'S');
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (check_settable(m, "fmi2SetReal", vr, nvr, value, 'R') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++)
        if (!isfinite(value[i])) return fail(m, "fmi2SetReal", "%s = %g is not finite", VAR_NAME[vr[i]], value[i]);
    for (i = 0; i < nvr; i++) m->s.v[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (check_settable(m, "fmi2SetInteger", vr, nvr, value, 'I') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) m->s.v[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    Model *m = c;
    size_t i;
    if (m == NULL) return fmi2Error;
    if (check_settable(m, "fmi2SetBoolean", vr, nvr, value, 'B') != fmi2OK) return fmi2Error;
    for (i = 0; i < nvr; i++) m->s.v[vr[i]] = value[i] ? 1.0 : 0.0;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    return check_settable(m, "fmi2SetString", vr, nvr, value, 'S');
}

/* ---- FMI: stepping ----------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Model *m = c;
    double t;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m == NULL) return fmi2Error;
    if (check_mode(m, "fmi2DoStep", IN(STEP_COMPLETE)) != fmi2OK) return fmi2Error;
    if (!(communicationStepSize > 0.0))
        return fail(m, "fmi2DoStep", "communicationStepSize = %.17g s must be positive", communicationStepSize);
    t = m->s.base + (double)m->s.k * m->s.h;
    if (!(fabs(currentCommunicationPoint - t) <= 1e-9 * fmax(1.0, fabs(t)) + 1e-12))
        return fail(m, "fmi2DoStep", "doStep at currentCommunicationPoint = %.17g s, but the FMU is at t = %.17g s "
                    "(steps must be contiguous)", currentCommunicationPoint, t);
    if (communicationStepSize != m->s.h) {   /* a new step size rebases the count at the host's time */
        m->s.base = t = currentCommunicationPoint;
        m->s.k = 0;
        m->s.h = communicationStepSize;
    }
    commands(&m->s, t);
    m->s.k += 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    return refuse(m, "fmi2CancelStep", "not supported: doStep always completes synchronously");
}

static fmi2Status no_status(fmi2Component c, const char *function) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    return refuse(m, function, "not supported: doStep always completes synchronously");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetRealStatus");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetBooleanStatus");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return no_status(c, "fmi2GetStringStatus");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Model *m = c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (m == NULL) return fmi2Error;
    return refuse(m, "fmi2SetRealInputDerivatives", "not supported (canInterpolateInputs is false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    Model *m = c;
    (void)vr; (void)nvr; (void)order; (void)value;
    if (m == NULL) return fmi2Error;
    return refuse(m, "fmi2GetRealOutputDerivatives", "not supported (maxOutputDerivativeOrder is 0)");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Model *m = c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (m == NULL) return fmi2Error;
    return refuse(m, "fmi2GetDirectionalDerivative", "not supported (providesDirectionalDerivative is false)");
}

/* ---- FMI: FMU state ---------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Model *m = c;
    State *copy;
    if (m == NULL) return fmi2Error;
    if (FMUstate == NULL) return refuse(m, "fmi2GetFMUstate", "NULL FMUstate pointer");
    copy = *FMUstate != NULL ? *FMUstate : malloc(sizeof *copy);   /* a given state is overwritten */
    if (copy == NULL) return refuse(m, "fmi2GetFMUstate", "out of memory");
    *copy = m->s;
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    if (FMUstate == NULL) return refuse(m, "fmi2SetFMUstate", "NULL FMUstate");
    m->s = *(State *)FMUstate;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    if (FMUstate != NULL) {
        free(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    if (FMUstate == NULL || size == NULL) return refuse(m, "fmi2SerializedFMUstateSize", "NULL FMUstate or size");
    *size = MAGIC_SIZE + sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    Model *m = c;
    if (m == NULL) return fmi2Error;
    if (FMUstate == NULL || serializedState == NULL) return refuse(m, "fmi2SerializeFMUstate", "NULL FMUstate or buffer");
    if (size != MAGIC_SIZE + sizeof(State))
        return refuse(m, "fmi2SerializeFMUstate", "size = %zu bytes, expected %zu", size, MAGIC_SIZE + sizeof(State));
    memcpy(serializedState, STATE_MAGIC, MAGIC_SIZE);
    memcpy(serializedState + MAGIC_SIZE, FMUstate, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Model *m = c;
    State *copy;
    if (m == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) return refuse(m, "fmi2DeSerializeFMUstate", "NULL buffer or FMUstate");
    if (size != MAGIC_SIZE + sizeof(State) || memcmp(serializedState, STATE_MAGIC, MAGIC_SIZE) != 0)
        return refuse(m, "fmi2DeSerializeFMUstate", "these %zu bytes are not a state serialized by this FMU", size);
    copy = malloc(sizeof *copy);
    if (copy == NULL) return refuse(m, "fmi2DeSerializeFMUstate", "out of memory");
    memcpy(copy, serializedState + MAGIC_SIZE, sizeof(State));
    *FMUstate = copy;
    return fmi2OK;
}
