/* FMI 2.0 entry points (Model Exchange and Co-Simulation) on top of fmu_core.
 *
 * After fmi2Error the instance is not moved to an error state, unlike FMI 3 (fmi3_functions.c):
 * FMI 2.0.5, 2.1.3 says of fmi2Error "The simulation cannot be continued with this FMU instance.
 * If one of the functions returns fmi2Error, it can be tried to restart the simulation from a
 * formerly stored FMU state by calling fmi2SetFMUstate [...] It is also possible to reset the
 * instance of the FMU by calling fmi2Reset." That binds the importer; for calls outside the state
 * chart 3.2.3 says "Calling sequences not accepted by the state chart are not supported by the
 * FMI. The behavior of an FMU is undefined for such a calling sequence." So FMI 2 asks nothing of
 * the FMU after an error beyond accepting fmi2Reset, fmi2SetFMUstate and fmi2FreeInstance (and the
 * getters, for debugging), which it does; a refused argument leaves the instance as it was, and a
 * failing model function moves it to MODE_ERROR (fmu_core.h). A refused value is fmi2Error too (FMI 2.0
 * keeps fmi2Discard for a model evaluation a smaller step may avoid and for missing status information).
 * Value reference 0 (time) is not declared here, so it is unknown like any other undeclared one. */
#include <math.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

#define INST ((FmuInstance *)c)

static fmi2Status status2(FmuStatus s) { return (fmi2Status)s; }

/* The FMI 2 logger is printf-like: pass the formatted text as an argument so a
 * '%' in it (instance or variable names) cannot be read as a conversion. */
static void log_fmi2(const FmuInstance *inst, FmuStatus status, const char *category, const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    if (logger) logger(inst->environment, inst->name, (fmi2Status)status, category, "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    return status2(fmu_set_debug_logging(INST, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation;
    (void)visible;
    FmuInstance *inst;
    if (!functions) return NULL;
    inst = fmu_instantiate("fmi2Instantiate", instanceName, fmuGUID,
                           fmuType == fmi2ModelExchange ? FMU_MODEL_EXCHANGE : FMU_CO_SIMULATION,
                           loggingOn, log_fmi2, (void (*)(void))functions->logger,
                           functions->componentEnvironment);
    if (inst) inst->time_undeclared = true;  /* FMI 2 descriptions leave time implicit (describe.py) */
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { fmu_free(INST); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    return status2(fmu_setup_experiment(INST, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return status2(fmu_enter_initialization_mode(INST, "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return status2(fmu_exit_initialization_mode(INST, "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return status2(fmu_terminate(INST, "fmi2Terminate")); }

fmi2Status fmi2Reset(fmi2Component c) { return status2(fmu_reset(INST, "fmi2Reset")); }

/* ---- values ---- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    if (!fmu_begin_get(INST, "fmi2GetReal")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!fmu_get_real(INST, "fmi2GetReal", vr[i], &value[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    if (!fmu_begin_get(INST, "fmi2GetInteger")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!fmu_get_integer(INST, "fmi2GetInteger", vr[i], &value[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    if (!fmu_begin_get(INST, "fmi2GetBoolean")) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        bool b;
        if (!fmu_get_boolean(INST, "fmi2GetBoolean", vr[i], &b)) return fmi2Error;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : status2(fmu_unsupported(INST, "fmi2GetString (no String variables)"));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    bool ok = fmu_begin_set(INST, "fmi2SetReal");
    for (size_t i = 0; ok && i < nvr; i++) ok = fmu_set_real(INST, "fmi2SetReal", vr[i], value[i]);
    return status2(fmu_end_set(INST, "fmi2SetReal", ok));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    bool ok = fmu_begin_set(INST, "fmi2SetInteger");
    for (size_t i = 0; ok && i < nvr; i++) ok = fmu_set_integer(INST, "fmi2SetInteger", vr[i], value[i]);
    return status2(fmu_end_set(INST, "fmi2SetInteger", ok));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    bool ok = fmu_begin_set(INST, "fmi2SetBoolean");
    for (size_t i = 0; ok && i < nvr; i++) ok = fmu_set_boolean(INST, "fmi2SetBoolean", vr[i], value[i] != fmi2False);
    return status2(fmu_end_set(INST, "fmi2SetBoolean", ok));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : status2(fmu_unsupported(INST, "fmi2SetString (no String variables)"));
}

/* ---- FMU state ---- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return status2(fmu_get_state(INST, "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return status2(fmu_set_state(INST, "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return status2(fmu_free_state(INST, "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return status2(fmu_serialized_state_size(INST, "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    return status2(fmu_serialize_state(INST, "fmi2SerializeFMUstate", FMUstate,
                                       (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return status2(fmu_deserialize_state(INST, "fmi2DeSerializeFMUstate",
                                         (const unsigned char *)serializedState, size, FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return status2(fmu_unsupported(INST, "fmi2GetDirectionalDerivative"));
}

/* ---- Model Exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    return status2(fmu_enter_event_mode(INST, "fmi2EnterEventMode"));
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    bool changed = false;
    double next = INFINITY;
    FmuStatus s = fmu_update_discrete_states(INST, "fmi2NewDiscreteStates", &changed, &next);
    if ((s == FMU_OK || s == FMU_WARNING) && eventInfo) {
        eventInfo->newDiscreteStatesNeeded = fmi2False;
        eventInfo->terminateSimulation = fmi2False;
        eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
        eventInfo->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
        eventInfo->nextEventTimeDefined = isfinite(next) ? fmi2True : fmi2False;
        eventInfo->nextEventTime = isfinite(next) ? next : 0.0;
    }
    return status2(s);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    return status2(fmu_enter_continuous_time_mode(INST, "fmi2EnterContinuousTimeMode"));
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    bool event = false;
    FmuStatus s = fmu_completed_integrator_step(INST, "fmi2CompletedIntegratorStep", &event);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (s == FMU_OK && enterEventMode) *enterEventMode = event ? fmi2True : fmi2False;
    if (s == FMU_OK && terminateSimulation) *terminateSimulation = fmi2False;
    return status2(s);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    return status2(fmu_set_time(INST, "fmi2SetTime", time));
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    return status2(fmu_set_continuous_states(INST, "fmi2SetContinuousStates", x, nx));
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    return status2(fmu_get_derivatives(INST, "fmi2GetDerivatives", derivatives, nx));
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return status2(fmu_get_event_indicators(INST, "fmi2GetEventIndicators", ni));
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    return status2(fmu_get_continuous_states(INST, "fmi2GetContinuousStates", x, nx));
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    return status2(fmu_get_nominals(INST, "fmi2GetNominalsOfContinuousStates", x_nominal, nx));
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    for (size_t i = 0; i < nvr; i++) {
        FmuStatus s = fmu_set_input_derivative(INST, "fmi2SetRealInputDerivatives", vr[i], order[i], value[i]);
        if (s != FMU_OK) return status2(s);
    }
    return fmu_allowed(INST, "fmi2SetRealInputDerivatives", MODES_ANY) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    for (size_t i = 0; i < nvr; i++) {
        FmuStatus s = fmu_get_output_derivative(INST, "fmi2GetRealOutputDerivatives", vr[i], order[i], &value[i]);
        if (s != FMU_OK) return status2(s);
    }
    return fmu_allowed(INST, "fmi2GetRealOutputDerivatives", MODES_ANY) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return status2(fmu_do_step(INST, "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return status2(fmu_unsupported(INST, "fmi2CancelStep (fmi2DoStep never returns fmi2Pending)"));
}

/* doStep is synchronous, so only the last successful time and "terminated" have answers. */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    (void)value;
    return fmu_allowed(INST, "fmi2GetStatus", MODES_ANY) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!fmu_allowed(INST, "fmi2GetRealStatus", MODES_ANY)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || !value) return fmi2Discard;
    *value = INST->data.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s;
    (void)value;
    return fmu_allowed(INST, "fmi2GetIntegerStatus", MODES_ANY) ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (!fmu_allowed(INST, "fmi2GetBooleanStatus", MODES_ANY)) return fmi2Error;
    if (s != fmi2Terminated || !value) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s;
    (void)value;
    return fmu_allowed(INST, "fmi2GetStringStatus", MODES_ANY) ? fmi2Discard : fmi2Error;
}
