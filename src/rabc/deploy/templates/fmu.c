/* fmu.c: the FMI 2.0 co-simulation interface of the ${law} controller (${title}),
 * written by rabc around the same ${P}_step() as its C export.
 *
 * The controller samples at t_k = t_start + k Ts. Its own time, the t of ${P}_step (the time
 * since the controller started: the reference and delta(t) are evaluated there), is t_k - t0,
 * with the parameter t0 (default 0: the simulation time). fmi2Reset restarts it: the state
 * ${P}_xi0, the parameters their start values. At a sample instant its outputs follow from
 * the inputs set at that time (direct feedthrough: v, u_d and the estimates at (t_k, x_k,
 * xi_k)); fmi2DoStep over [t, t + h) then advances the controller state over every sample
 * in that interval, with the inputs held. Between samples the outputs hold their values.
 * Arithmetic of the controller: ${real}.
 *
 * Every value set is checked: a NaN or an Inf (or Ts <= 0) is refused with fmi2Error and not
 * stored. fmi2DoStep takes a finite h >= 0 and at most MAX_SAMPLES samples per call (fmi2Error
 * otherwise); it is all or nothing: when a sample's command, next state or outputs would not
 * be finite (an input far out of range), the step returns fmi2Discard and leaves the
 * controller state and the time as they were, so that the step can be taken again once the
 * inputs are finite. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "fmi2Functions.h"
#include "${P}.h"
#include "${outputs}.h"

#define VR_TS 0
#define VR_X 1
#define VR_R (VR_X + ${fmu_nx})
#define NR_IN ${nr_in}
#define VR_V (VR_R + NR_IN)
#define NY ${ny}
#define VR_Y (VR_V + 1)
#define VR_P (VR_Y + NY)
#define VR_T0 (VR_P + ${PU}_NP)
#define NVR (VR_T0 + 1)
#define GUID "${guid}"
#define OSZ_ARG ${osz_arg}
#define OSZ_RES ${osz_res}
#define OSZ_IW ${osz_iw}
#define OSZ_W ${osz_w}
#define MAX_SAMPLES ${max_samples} /* samples per fmi2DoStep */

enum { INSTANTIATED, INITIALISING, STEPPING, TERMINATED };

typedef struct {
  fmi2CallbackFunctions cb;
  char name[128];
  int mode, fresh;
  double t_start, time, Ts, t0; /* t0: the controller's time origin */
  long k;                        /* samples taken */
  ${real} x[${fmu_nx}], r[NR_IN > 0 ? NR_IN : 1];
  ${real} xi[${PU}_NXI], xi_next[${PU}_NXI], p[${PU}_NP];
  ${real} v, y[NY];${fmu_est_fields}
  ${P}_work work;
  ${P}_int oiw[OSZ_IW];
  ${P}_real ow[OSZ_W];
} Instance;

static void say(const Instance *m, fmi2Status status, const char *message) {
  if (m->cb.logger)
    m->cb.logger(m->cb.componentEnvironment, m->name, status,
                 status == fmi2OK ? "info" : "error", "%s", message);
}

static void start(Instance *m) {
  m->mode = INSTANTIATED;
  m->fresh = 0;
  m->t_start = m->time = 0.0;
  m->Ts = ${Ts_double};
  m->t0 = 0.0;
  m->k = 0;
  memset(m->x, 0, sizeof m->x);
  memset(m->r, 0, sizeof m->r);
  memcpy(m->xi, ${P}_xi0, sizeof m->xi);
  memcpy(m->xi_next, ${P}_xi0, sizeof m->xi_next);
  memcpy(m->p, ${P}_p_default, sizeof m->p);
  m->v = 0;
  memset(m->y, 0, sizeof m->y);${fmu_est_start}
}

static double sample_time(const Instance *m) { return m->t_start + (double)m->k * m->Ts; }

/* v, xi_next and the outputs at the pending sample, from the inputs as they are now; on a
 * failure (the ${P}_step code, or ${PU}_NONFINITE for the outputs) nothing is written. */
static int evaluate(Instance *m) {
  ${real} t = (${real})(sample_time(m) - m->t0), Ts = (${real})m->Ts, y[NY];
  const ${P}_real *arg[OSZ_ARG];
  ${P}_real *res[OSZ_RES];
  int i, code;
${fmu_est_eval}  code = ${P}_step(t, ${fmu_x}, m->xi, ${fmu_r_arg}m->p, Ts, &m->v, m->xi_next, &m->work);
  if (code != ${PU}_OK) return code;
  for (i = 0; i < OSZ_ARG; ++i) arg[i] = 0;
  for (i = 0; i < OSZ_RES; ++i) res[i] = 0;
${set_outputs_args}
  res[0] = y;
  if (${outputs}(arg, res, m->oiw, m->ow, 0) != 0) return ${PU}_NONFINITE;
  for (i = 0; i < NY; ++i)
    if (!isfinite(y[i])) return ${PU}_NONFINITE;
  memcpy(m->y, y, sizeof y);
  m->fresh = 1;
  return ${PU}_OK;
}

static const char *failure(int code) {
  return code == ${PU}_BAD_INPUT ? "${P}_step: an input is NaN or Inf"
       : code == ${PU}_BAD_PARAMETER ? "${P}_step: a parameter is NaN or Inf, or Ts <= 0"
       : "${P}_step: the command, the next state or an output would not be finite (an input "
         "far out of range?); the controller state is kept";
}

static int due(const Instance *m) { return m->time >= sample_time(m) - 1e-9 * m->Ts; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
  Instance *m;
  (void)fmuResourceLocation; (void)visible; (void)loggingOn;
  if (!functions || !functions->allocateMemory || fmuType != fmi2CoSimulation) return NULL;
  if (!fmuGUID || strcmp(fmuGUID, GUID) != 0) {
    if (functions->logger)
      functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "error",
                        "the GUID does not match this FMU's (%s)", GUID);
    return NULL;
  }
  m = (Instance *)functions->allocateMemory(1, sizeof(Instance));
  if (!m) return NULL;
  m->cb = *functions;
  snprintf(m->name, sizeof m->name, "%s", instanceName ? instanceName : "${P}");
  start(m);
  return m;
}

void fmi2FreeInstance(fmi2Component c) {
  Instance *m = (Instance *)c;
  if (m && m->cb.freeMemory) m->cb.freeMemory(m);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
  (void)c; (void)loggingOn; (void)nCategories; (void)categories;
  return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  Instance *m = (Instance *)c;
  (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
  if (!isfinite(startTime)) {
    say(m, fmi2Error, "fmi2SetupExperiment: the start time must be finite");
    return fmi2Error;
  }
  m->t_start = m->time = startTime;
  m->k = 0;
  m->fresh = 0;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  ((Instance *)c)->mode = INITIALISING;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  ((Instance *)c)->mode = STEPPING;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  ((Instance *)c)->mode = TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  start((Instance *)c);
  return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
  Instance *m = (Instance *)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {
    fmi2ValueReference j = vr[i];
    if (j >= VR_V && j < VR_P && !m->fresh && due(m)) {
      int code = evaluate(m);
      if (code != ${PU}_OK) {
        say(m, fmi2Error, failure(code));
        return fmi2Error;
      }
    }
    if (j == VR_TS) value[i] = m->Ts;
    else if (j < VR_R) value[i] = (fmi2Real)m->x[j - VR_X];
    else if (j < VR_V) value[i] = (fmi2Real)m->r[j - VR_R];
    else if (j == VR_V) value[i] = (fmi2Real)m->v;
    else if (j < VR_P) value[i] = (fmi2Real)m->y[j - VR_Y];
    else if (j < VR_T0) value[i] = (fmi2Real)m->p[j - VR_P];
    else if (j == VR_T0) value[i] = m->t0;
    else {
      say(m, fmi2Error, "fmi2GetReal: no variable with this value reference");
      return fmi2Error;
    }
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
  Instance *m = (Instance *)c;
  size_t i;
  for (i = 0; i < nvr; ++i) {
    fmi2ValueReference j = vr[i];
    if (!isfinite(value[i])) {
      say(m, fmi2Error, "fmi2SetReal: NaN or Inf refused (the value was not set)");
      return fmi2Error;
    }
    if (j == VR_TS) {
      if (m->mode == STEPPING || !(value[i] > 0.0)) {
        say(m, fmi2Error, "Ts is a positive number set before the run starts");
        return fmi2Error;
      }
      m->Ts = value[i];
    } else if (j == VR_T0) {
      if (m->mode == STEPPING) {
        say(m, fmi2Error, "t0 is set before the run starts (fmi2Reset restarts the controller)");
        return fmi2Error;
      }
      m->t0 = value[i];
    } else if (j < VR_R) m->x[j - VR_X] = (${real})value[i];
    else if (j < VR_V) m->r[j - VR_R] = (${real})value[i];
    else if (j >= VR_P && j < VR_T0) m->p[j - VR_P] = (${real})value[i];
    else {
      say(m, fmi2Error, "fmi2SetReal: the value reference is not an input or a parameter");
      return fmi2Error;
    }
  }
  m->fresh = 0;
  return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  Instance *m = (Instance *)c;
  double end = currentCommunicationPoint + communicationStepSize;
  ${real} xi[${PU}_NXI], v = m->v, y[NY];${fmu_est_decl}
  long k = m->k, n = 0;
  int code;
  (void)noSetFMUStatePriorToCurrentPoint;
  if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize)
      || communicationStepSize < 0) {
    say(m, fmi2Error, "fmi2DoStep: the communication point and the step size h must be "
                      "finite, and h >= 0");
    return fmi2Error;
  }
  if (fabs(currentCommunicationPoint - m->time) > 1e-9 * (1.0 + fabs(m->time))) {
    say(m, fmi2Error, "fmi2DoStep: the communication point is not the FMU's time");
    return fmi2Error;
  }
  if ((end - sample_time(m)) / m->Ts > (double)MAX_SAMPLES
      || m->Ts <= 1e-12 * fabs(end)) {
    say(m, fmi2Error, "fmi2DoStep: h spans more than MAX_SAMPLES (${max_samples}) samples of "
                      "Ts (take shorter steps), or Ts is below 1e-12 of the time");
    return fmi2Error;
  }
  memcpy(xi, m->xi, sizeof xi);
  memcpy(y, m->y, sizeof y);${fmu_est_backup}
  while (sample_time(m) < end - 1e-9 * m->Ts && n++ <= MAX_SAMPLES) { /* [t, t + h) */
    if (!m->fresh && (code = evaluate(m)) != ${PU}_OK) {
      memcpy(m->xi, xi, sizeof xi); /* all or nothing: as before the call */
      memcpy(m->y, y, sizeof y);${fmu_est_restore}
      m->k = k;
      m->v = v;
      m->fresh = 0;
      say(m, fmi2Discard, failure(code));
      return fmi2Discard;
    }
    memcpy(m->xi, m->xi_next, sizeof m->xi);${fmu_est_commit}
    m->k += 1;
    m->fresh = 0;
  }
  m->time = end;
  return fmi2OK;
}

/* What this FMU does not have: integer, boolean and string variables, saved states,
 * derivatives, asynchronous steps. */
static fmi2Status none(fmi2Component c, size_t nvr, const char *what) {
  if (nvr == 0) return fmi2OK;
  say((Instance *)c, fmi2Error, what);
  return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no integer variables");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no boolean variables");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no string variables");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no integer variables");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no boolean variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
  (void)vr; (void)value;
  return none(c, nvr, "this FMU has no string variables");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  (void)FMUstate;
  return none(c, 1, "this FMU cannot save its state (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
  (void)FMUstate;
  return none(c, 1, "this FMU cannot save its state (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  (void)FMUstate;
  return none(c, 1, "this FMU cannot save its state (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
  (void)FMUstate; (void)size;
  return none(c, 1, "this FMU cannot serialise its state");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
  (void)FMUstate; (void)serializedState; (void)size;
  return none(c, 1, "this FMU cannot serialise its state");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
  (void)serializedState; (void)size; (void)FMUstate;
  return none(c, 1, "this FMU cannot serialise its state");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
  (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
  return none(c, 1, "this FMU provides no directional derivatives");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
  (void)vr; (void)order; (void)value;
  return none(c, nvr, "this FMU takes no input derivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
  (void)vr; (void)order; (void)value;
  return none(c, nvr, "this FMU provides no output derivatives");
}

fmi2Status fmi2CancelStep(fmi2Component c) {
  return none(c, 1, "fmi2DoStep always completes; there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
  (void)s; (void)value;
  return none(c, 1, "fmi2DoStep always completes; there is no pending status");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
  if (s == fmi2LastSuccessfulTime) {
    *value = ((Instance *)c)->time;
    return fmi2OK;
  }
  return none(c, 1, "no such real status");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
  (void)s; (void)value;
  return none(c, 1, "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
  if (s == fmi2Terminated) {
    *value = fmi2False;
    return fmi2OK;
  }
  return none(c, 1, "no such boolean status");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
  (void)s; (void)value;
  return none(c, 1, "no string status");
}
