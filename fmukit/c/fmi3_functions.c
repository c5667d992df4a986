/* FMI 3.0 entry points (Model Exchange and Co-Simulation) on top of fmu_core.
 *
 * Every function that takes an instance returns through done(), which applies the FMI 3.0 rule
 * (standard 2.3.1, super state FMU State Settable): "If any function called in super state
 * FMUStateSettable returns fmi3Error, the FMU enters state Terminated." See fmu_fmi3_status.
 * fmi3Error is for what 2.2.4 says must return it ("illegal arguments or a function call not allowed in
 * the current state") and for failures of the model. A refusal that changes nothing and that the
 * importer may recover from returns fmi3Discard ("the FMU is in the same state as before the call [...]
 * the computation may continue") and keeps the instance: a value outside what the model accepts (its
 * declared [min, max], a finite number, model_check; 2.2.4 names "handling of min/max violation" as the
 * example), and a call of an optional function this FMU does not provide (directional and adjoint
 * derivatives, configuration mode, discrete-state evaluation), which a host may probe. */
#include <math.h>

#include "fmi3Functions.h"
#include "fmu_core.h"

#define INST ((FmuInstance *)instance)

static fmi3Status done(fmi3Instance instance, const char *f, FmuStatus s) {
    return (fmi3Status)fmu_fmi3_status(INST, f, s);
}

static void log_fmi3(const FmuInstance *inst, FmuStatus status, const char *category, const char *message) {
    fmi3LogMessageCallback logMessage = (fmi3LogMessageCallback)inst->logger;
    if (logMessage) logMessage(inst->environment, (fmi3Status)status, category, message);
}

/* All variables are scalars, so every value reference has exactly one value. */
static bool scalar_values(FmuInstance *inst, const char *f, size_t nValueReferences, size_t nValues) {
    if (nValues == nValueReferences) return true;
    fmu_error(inst, "%s: nValues = %lu, expected %lu (all variables are scalars)", f, (unsigned long)nValues,
                  (unsigned long)nValueReferences);
    return false;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return done(instance, "fmi3SetDebugLogging", fmu_set_debug_logging(INST, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    FmuInstance *inst;
    (void)resourcePath;
    (void)visible;
    inst = fmu_instantiate("fmi3InstantiateModelExchange", instanceName, instantiationToken,
                           FMU_MODEL_EXCHANGE, loggingOn, log_fmi3, (void (*)(void))logMessage,
                           instanceEnvironment);
    if (inst) inst->recoverable = FMU_DISCARD;
    return inst;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    FmuInstance *inst;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;  /* doStep never returns early */
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    inst = fmu_instantiate("fmi3InstantiateCoSimulation", instanceName, instantiationToken,
                           FMU_CO_SIMULATION, loggingOn, log_fmi3, (void (*)(void))logMessage,
                           instanceEnvironment);
    if (inst && eventModeUsed) {  /* the description says hasEventMode="false" */
        fmu_error(inst, "fmi3InstantiateCoSimulation: eventModeUsed is not supported");
        fmu_free(inst);
        return NULL;
    }
    if (inst) inst->recoverable = FMU_DISCARD;
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU does not provide Scheduled Execution");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { fmu_free(INST); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    FmuStatus s = fmu_setup_experiment(INST, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime);
    (void)toleranceDefined;
    (void)tolerance;
    return done(instance, "fmi3EnterInitializationMode",
                s == FMU_OK ? fmu_enter_initialization_mode(INST, "fmi3EnterInitializationMode") : s);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return done(instance, "fmi3ExitInitializationMode", fmu_exit_initialization_mode(INST, "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return done(instance, "fmi3EnterEventMode", fmu_enter_event_mode(INST, "fmi3EnterEventMode"));
}

fmi3Status fmi3Terminate(fmi3Instance instance) { return done(instance, "fmi3Terminate", fmu_terminate(INST, "fmi3Terminate")); }

fmi3Status fmi3Reset(fmi3Instance instance) { return done(instance, "fmi3Reset", fmu_reset(INST, "fmi3Reset")); }

/* ---- values ---- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    if (!fmu_begin_get(INST, "fmi3GetFloat64") || !scalar_values(INST, "fmi3GetFloat64", nValueReferences, nValues))
        return done(instance, "fmi3GetFloat64", FMU_ERROR);
    for (size_t i = 0; i < nValueReferences; i++)
        if (!fmu_get_real(INST, "fmi3GetFloat64", valueReferences[i], &values[i]))
            return done(instance, "fmi3GetFloat64", FMU_ERROR);
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues) {
    if (!fmu_begin_get(INST, "fmi3GetInt32") || !scalar_values(INST, "fmi3GetInt32", nValueReferences, nValues))
        return done(instance, "fmi3GetInt32", FMU_ERROR);
    for (size_t i = 0; i < nValueReferences; i++) {
        int v;
        if (!fmu_get_integer(INST, "fmi3GetInt32", valueReferences[i], &v)) return done(instance, "fmi3GetInt32", FMU_ERROR);
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    if (!fmu_begin_get(INST, "fmi3GetBoolean") || !scalar_values(INST, "fmi3GetBoolean", nValueReferences, nValues))
        return done(instance, "fmi3GetBoolean", FMU_ERROR);
    for (size_t i = 0; i < nValueReferences; i++)
        if (!fmu_get_boolean(INST, "fmi3GetBoolean", valueReferences[i], &values[i]))
            return done(instance, "fmi3GetBoolean", FMU_ERROR);
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    bool ok = fmu_begin_set(INST, "fmi3SetFloat64") &&
              scalar_values(INST, "fmi3SetFloat64", nValueReferences, nValues);
    for (size_t i = 0; ok && i < nValueReferences; i++)
        ok = fmu_set_real(INST, "fmi3SetFloat64", valueReferences[i], values[i]);
    return done(instance, "fmi3SetFloat64", fmu_end_set(INST, "fmi3SetFloat64", ok));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues) {
    bool ok = fmu_begin_set(INST, "fmi3SetInt32") &&
              scalar_values(INST, "fmi3SetInt32", nValueReferences, nValues);
    for (size_t i = 0; ok && i < nValueReferences; i++)
        ok = fmu_set_integer(INST, "fmi3SetInt32", valueReferences[i], (int)values[i]);
    return done(instance, "fmi3SetInt32", fmu_end_set(INST, "fmi3SetInt32", ok));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    bool ok = fmu_begin_set(INST, "fmi3SetBoolean") &&
              scalar_values(INST, "fmi3SetBoolean", nValueReferences, nValues);
    for (size_t i = 0; ok && i < nValueReferences; i++)
        ok = fmu_set_boolean(INST, "fmi3SetBoolean", valueReferences[i], values[i]);
    return done(instance, "fmi3SetBoolean", fmu_end_set(INST, "fmi3SetBoolean", ok));
}

/* The FMU has only Float64, Int32 and Boolean variables: for every other type
 * any value reference is wrong, and an empty call is fine where a get (modes MODES_GET) or a
 * set (MODES_SET) of that kind is allowed. */
static fmi3Status no_variables(fmi3Instance instance, const char *f, unsigned modes, size_t nValueReferences) {
    if (!fmu_allowed(INST, f, modes)) return done(instance, f, FMU_ERROR);
    if (nValueReferences == 0) return fmi3OK;
    fmu_error(INST, "%s: this FMU has no variables of this type", f);
    return done(instance, f, FMU_ERROR);
}

#define NO_VARIABLES_OF_TYPE(T)                                                                         \
    fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                          size_t nValueReferences, fmi3##T values[], size_t nValues) {                \
        (void)valueReferences;                                                                        \
        (void)values;                                                                                 \
        (void)nValues;                                                                                \
        return no_variables(instance, "fmi3Get" #T, MODES_GET, nValueReferences);                     \
    }                                                                                                 \
    fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference valueReferences[],          \
                          size_t nValueReferences, const fmi3##T values[], size_t nValues) {          \
        (void)valueReferences;                                                                        \
        (void)values;                                                                                 \
        (void)nValues;                                                                                \
        return no_variables(instance, "fmi3Set" #T, MODES_SET, nValueReferences);                     \
    }

NO_VARIABLES_OF_TYPE(Float32)
NO_VARIABLES_OF_TYPE(Int8)
NO_VARIABLES_OF_TYPE(UInt8)
NO_VARIABLES_OF_TYPE(Int16)
NO_VARIABLES_OF_TYPE(UInt16)
NO_VARIABLES_OF_TYPE(UInt32)
NO_VARIABLES_OF_TYPE(Int64)
NO_VARIABLES_OF_TYPE(UInt64)
NO_VARIABLES_OF_TYPE(String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3GetBinary", MODES_GET, nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return no_variables(instance, "fmi3SetBinary", MODES_SET, nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return no_variables(instance, "fmi3GetClock", MODES_GET, nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences;
    (void)values;
    return no_variables(instance, "fmi3SetClock", MODES_SET, nValueReferences);
}

/* ---- dependencies, FMU state, derivatives ---- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    const char *f = "fmi3GetNumberOfVariableDependencies";
    return done(instance, f, fmu_number_of_dependencies(INST, f, valueReference, nDependencies));
}

/* All variables are scalars (element index 0) and the description gives no dependenciesKind, which
 * means "dependent" (FMI 3.0, 2.4.8). */
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    const char *f = "fmi3GetVariableDependencies";
    FmuStatus s;
    if (nDependencies > 0 && (!elementIndicesOfDependent || !elementIndicesOfIndependents || !dependencyKinds)) {
        fmu_error(INST, "%s: a result array is NULL", f);
        return done(instance, f, FMU_ERROR);
    }
    s = fmu_dependencies(INST, f, dependent, independents, nDependencies);
    for (size_t i = 0; s == FMU_OK && i < nDependencies; i++) {
        elementIndicesOfDependent[i] = 0;
        elementIndicesOfIndependents[i] = 0;
        dependencyKinds[i] = fmi3Dependent;
    }
    return done(instance, f, s);
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return done(instance, "fmi3GetFMUState", fmu_get_state(INST, "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    return done(instance, "fmi3SetFMUState", fmu_set_state(INST, "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    return done(instance, "fmi3FreeFMUState", fmu_free_state(INST, "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    return done(instance, "fmi3SerializedFMUStateSize", fmu_serialized_state_size(INST, "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return done(instance, "fmi3SerializeFMUState", fmu_serialize_state(INST, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return done(instance, "fmi3DeserializeFMUState", fmu_deserialize_state(INST, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return done(instance, "fmi3GetDirectionalDerivative", fmu_unsupported(INST, "fmi3GetDirectionalDerivative"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity) {
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return done(instance, "fmi3GetAdjointDerivative", fmu_unsupported(INST, "fmi3GetAdjointDerivative"));
}

/* ---- configuration mode and clocks: not provided ---- */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    return done(instance, "fmi3EnterConfigurationMode (no structural parameters)", fmu_unsupported(INST, "fmi3EnterConfigurationMode (no structural parameters)"));
}

/* Only allowed in Configuration Mode, which this FMU never enters: a call its state forbids. */
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    const char *f = "fmi3ExitConfigurationMode";
    return done(instance, f, fmu_allowed(INST, f, 0) ? FMU_OK : FMU_ERROR);
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)intervals;
    (void)qualifiers;
    return no_variables(instance, "fmi3GetIntervalDecimal", MODES_GET, nValueReferences);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return no_variables(instance, "fmi3GetIntervalFraction", MODES_GET, nValueReferences);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)shifts;
    return no_variables(instance, "fmi3GetShiftDecimal", MODES_GET, nValueReferences);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return no_variables(instance, "fmi3GetShiftFraction", MODES_GET, nValueReferences);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences;
    (void)intervals;
    return no_variables(instance, "fmi3SetIntervalDecimal", MODES_SET, nValueReferences);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return no_variables(instance, "fmi3SetIntervalFraction", MODES_SET, nValueReferences);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences;
    (void)shifts;
    return no_variables(instance, "fmi3SetShiftDecimal", MODES_SET, nValueReferences);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    return no_variables(instance, "fmi3SetShiftFraction", MODES_SET, nValueReferences);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    return done(instance, "fmi3EvaluateDiscreteStates", fmu_unsupported(INST, "fmi3EvaluateDiscreteStates"));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    bool changed = false;
    double next = INFINITY;
    FmuStatus s = fmu_update_discrete_states(INST, "fmi3UpdateDiscreteStates", &changed, &next);
    if (s != FMU_OK && s != FMU_WARNING) return done(instance, "fmi3UpdateDiscreteStates", s);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = changed;
    if (nextEventTimeDefined) *nextEventTimeDefined = isfinite(next);
    if (nextEventTime) *nextEventTime = isfinite(next) ? next : 0.0;
    return done(instance, "fmi3UpdateDiscreteStates", s);
}

/* ---- Model Exchange ---- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    return done(instance, "fmi3EnterContinuousTimeMode", fmu_enter_continuous_time_mode(INST, "fmi3EnterContinuousTimeMode"));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    bool event = false;
    FmuStatus s = fmu_completed_integrator_step(INST, "fmi3CompletedIntegratorStep", &event);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (s == FMU_OK && enterEventMode) *enterEventMode = event;
    if (s == FMU_OK && terminateSimulation) *terminateSimulation = false;
    return done(instance, "fmi3CompletedIntegratorStep", s);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    return done(instance, "fmi3SetTime", fmu_set_time(INST, "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return done(instance, "fmi3SetContinuousStates", fmu_set_continuous_states(INST, "fmi3SetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    return done(instance, "fmi3GetContinuousStateDerivatives", fmu_get_derivatives(INST, "fmi3GetContinuousStateDerivatives", derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    return done(instance, "fmi3GetEventIndicators", fmu_get_event_indicators(INST, "fmi3GetEventIndicators", nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    return done(instance, "fmi3GetContinuousStates", fmu_get_continuous_states(INST, "fmi3GetContinuousStates", continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    return done(instance, "fmi3GetNominalsOfContinuousStates", fmu_get_nominals(INST, "fmi3GetNominalsOfContinuousStates", nominals, nContinuousStates));
}

/* FMI 3.0, 2.3.2 and 2.3.5: Model Exchange only, in Instantiated and in Event Mode (and in the
 * configuration modes, which this FMU does not have). */
static bool count_allowed(fmi3Instance instance, const char *f, const size_t *n) {
    if (!fmu_allowed_me(INST, f, MODE_INSTANTIATED | MODE_EVENT)) return false;
    if (n) return true;
    fmu_error(INST, "%s: the result pointer is NULL", f);
    return false;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    if (!count_allowed(instance, "fmi3GetNumberOfEventIndicators", nEventIndicators))
        return done(instance, "fmi3GetNumberOfEventIndicators", FMU_ERROR);
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    if (!count_allowed(instance, "fmi3GetNumberOfContinuousStates", nContinuousStates))
        return done(instance, "fmi3GetNumberOfContinuousStates", FMU_ERROR);
    *nContinuousStates = FMU_N_STATES;
    return fmi3OK;
}

/* ---- Co-Simulation ---- */

/* Only allowed in Event Mode of Co-Simulation, which this FMU never enters (hasEventMode="false"). */
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    const char *f = "fmi3EnterStepMode";
    return done(instance, f, fmu_allowed(INST, f, 0) ? FMU_OK : FMU_ERROR);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    const char *f = "fmi3GetOutputDerivatives";
    if (!fmu_allowed(INST, f, MODE_STEP | MODE_TERMINATED) || !scalar_values(INST, f, nValueReferences, nValues))
        return done(instance, f, FMU_ERROR);
    for (size_t i = 0; i < nValueReferences; i++) {
        FmuStatus s = fmu_get_output_derivative(INST, f, valueReferences[i], (int)orders[i], &values[i]);
        if (s != FMU_OK) return done(instance, f, s);
    }
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    FmuStatus s = fmu_do_step(INST, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime && INST) *lastSuccessfulTime = INST->data.time;
    return done(instance, "fmi3DoStep", s);
}

/* ---- Scheduled Execution: not provided ---- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return done(instance, "fmi3ActivateModelPartition", fmu_unsupported(INST, "fmi3ActivateModelPartition"));
}
