/* FMI 3.0 glue for the InsectHover model (Model Exchange and Co-Simulation) and, with
 * fmu_src/controller/model.h, for Controller.fmu (Co-Simulation only).
 *
 * The same model and the same generic glue (fmi_instance.h, fmi_states.h) as FMI 2.0; the
 * variables are scalars (Float64, Int32, Boolean) with the FMI 2 names and value references
 * and there are no clocks, no event mode in Co-Simulation and no Scheduled Execution. */
#include <stdlib.h>
#include <string.h>
#include "fmi3/fmi3Functions.h"
#include "fmi_instance.h"
#include "guid.h"

/* the independent variable's value reference (modelDescription.xml); a model may place it */
#ifndef MODEL_TIME_VR
#define MODEL_TIME_VR 3000u
#endif
#define TIME_VR MODEL_TIME_VR

/* a model without continuous states (model.h) says so: Co-Simulation only */
#ifndef MODEL_HAS_MODEL_EXCHANGE
#define MODEL_HAS_MODEL_EXCHANGE 1
#endif

#define BEGIN(F) \
    Instance *inst = (Instance *)instance; \
    const FmiFunction fn = FN_##F; \
    if (!instance_allowed(inst, fn)) return fmi3Error
#define RETURN(call) return (fmi3Status)(call)

static void emit(const Instance *inst, Status status, const char *category, const char *text)
{
    fmi3LogMessageCallback log = (fmi3LogMessageCallback)inst->logger;
    if (log) log((fmi3InstanceEnvironment)inst->environment, (fmi3Status)status, category, text);
}

/* The number of values must equal the number of value references (scalars only). */
#define CHECK_VALUES(n) \
    if ((n) != nValueReferences) \
        RETURN(instance_error(inst, fn, "nValues = %zu, expected %zu (all variables are scalars)", (size_t)(n), nValueReferences))

/* ------------------------------------------------------------------ common functions */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[])
{
    BEGIN(fmi3SetDebugLogging);
    RETURN(instance_set_debug_logging(inst, fn, loggingOn, nCategories, categories));
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken, Interface interface,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{
    if (!instanceName || !instanceName[0]) {
        if (log) log(env, fmi3Error, "logStatusError", "fmi3Instantiate: missing instance name");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, INSECT_GUID) != 0) {
        if (log) log(env, fmi3Error, "logStatusError",
                     "fmi3Instantiate: the instantiationToken does not match this binary's (modelDescription.xml and "
                     "binary from different builds)");
        return NULL;
    }
    return instance_new(instanceName, interface, 3, emit, (void (*)(void))log, env, loggingOn);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath; (void)visible;
    if (!MODEL_HAS_MODEL_EXCHANGE) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "fmi3InstantiateModelExchange: this FMU is Co-Simulation only");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, INTERFACE_ME, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    if (eventModeUsed) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "fmi3InstantiateCoSimulation: eventModeUsed = true, but the FMU has no event mode (hasEventMode=\"false\")");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, INTERFACE_CS, loggingOn, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "fmi3InstantiateScheduledExecution: the FMU provides Model Exchange and Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { instance_free((Instance *)instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    BEGIN(fmi3EnterInitializationMode);
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (instance_setup(inst, fn, startTime) != STATUS_OK) return fmi3Error;
    RETURN(instance_enter_initialization(inst, fn));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    BEGIN(fmi3ExitInitializationMode);
    RETURN(instance_exit_initialization(inst, fn));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    BEGIN(fmi3EnterEventMode);
    inst->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    BEGIN(fmi3Terminate);
    RETURN(instance_terminate(inst, fn));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    BEGIN(fmi3Reset);
    RETURN(instance_reset(inst, fn));
}

/* ------------------------------------------------------------------ getters and setters */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3GetFloat64);
    CHECK_VALUES(nValues);
    /* the independent variable, time, besides the model's Reals */
    if (nValueReferences == 1 && valueReferences && values && valueReferences[0] == TIME_VR) {
        values[0] = inst->d.time;
        return fmi3OK;
    }
    RETURN(instance_get_reals(inst, fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3GetInt32);
    CHECK_VALUES(nValues);
    RETURN(instance_get_integers(inst, fn, valueReferences, nValueReferences, (int *)values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues)
{
    BEGIN(fmi3GetBoolean);
    CHECK_VALUES(nValues);
    if (nValueReferences == 0) return fmi3OK;
    if (!values) RETURN(instance_error(inst, fn, "NULL array with nvr = %zu", nValueReferences));
    int *buffer = (int *)malloc(nValueReferences * sizeof *buffer);
    if (!buffer) RETURN(instance_error(inst, fn, "out of memory"));
    const Status status = instance_get_booleans(inst, fn, valueReferences, nValueReferences, buffer);
    if (status == STATUS_OK)
        for (size_t i = 0; i < nValueReferences; i++) values[i] = buffer[i] != 0;
    free(buffer);
    RETURN(status);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3SetFloat64);
    CHECK_VALUES(nValues);
    RETURN(instance_set_reals(inst, fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues)
{
    BEGIN(fmi3SetInt32);
    CHECK_VALUES(nValues);
    RETURN(instance_set_integers(inst, fn, valueReferences, nValueReferences, (const int *)values));
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues)
{
    BEGIN(fmi3SetBoolean);
    CHECK_VALUES(nValues);
    if (nValueReferences == 0) return fmi3OK;
    if (!values) RETURN(instance_error(inst, fn, "NULL array with nvr = %zu", nValueReferences));
    int *buffer = (int *)malloc(nValueReferences * sizeof *buffer);
    if (!buffer) RETURN(instance_error(inst, fn, "out of memory"));
    for (size_t i = 0; i < nValueReferences; i++) buffer[i] = values[i] ? 1 : 0;
    const Status status = instance_set_booleans(inst, fn, valueReferences, nValueReferences, buffer);
    free(buffer);
    RETURN(status);
}

/* The types the model has no variables of: nvr = 0 is fine, any value reference unknown. */
#define NO_VARIABLES(F, GROUP, T) \
    fmi3Status F(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                 T values[], size_t nValues) \
    { \
        BEGIN(GROUP); \
        (void)values; (void)nValues; \
        RETURN(instance_no_strings(inst, fn, valueReferences, nValueReferences)); \
    }
NO_VARIABLES(fmi3GetFloat32, fmi3GetOther, fmi3Float32)
NO_VARIABLES(fmi3GetInt8, fmi3GetOther, fmi3Int8)
NO_VARIABLES(fmi3GetUInt8, fmi3GetOther, fmi3UInt8)
NO_VARIABLES(fmi3GetInt16, fmi3GetOther, fmi3Int16)
NO_VARIABLES(fmi3GetUInt16, fmi3GetOther, fmi3UInt16)
NO_VARIABLES(fmi3GetUInt32, fmi3GetOther, fmi3UInt32)
NO_VARIABLES(fmi3GetInt64, fmi3GetOther, fmi3Int64)
NO_VARIABLES(fmi3GetUInt64, fmi3GetOther, fmi3UInt64)
NO_VARIABLES(fmi3GetString, fmi3GetOther, fmi3String)
NO_VARIABLES(fmi3SetFloat32, fmi3SetOther, const fmi3Float32)
NO_VARIABLES(fmi3SetInt8, fmi3SetOther, const fmi3Int8)
NO_VARIABLES(fmi3SetUInt8, fmi3SetOther, const fmi3UInt8)
NO_VARIABLES(fmi3SetInt16, fmi3SetOther, const fmi3Int16)
NO_VARIABLES(fmi3SetUInt16, fmi3SetOther, const fmi3UInt16)
NO_VARIABLES(fmi3SetUInt32, fmi3SetOther, const fmi3UInt32)
NO_VARIABLES(fmi3SetInt64, fmi3SetOther, const fmi3Int64)
NO_VARIABLES(fmi3SetUInt64, fmi3SetOther, const fmi3UInt64)
NO_VARIABLES(fmi3SetString, fmi3SetOther, const fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    BEGIN(fmi3GetOther);
    (void)valueSizes; (void)values; (void)nValues;
    RETURN(instance_no_strings(inst, fn, valueReferences, nValueReferences));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    BEGIN(fmi3SetOther);
    (void)valueSizes; (void)values; (void)nValues;
    RETURN(instance_no_strings(inst, fn, valueReferences, nValueReferences));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[])
{
    BEGIN(fmi3GetClock); /* refused by the table: the model has no clocks */
    (void)valueReferences; (void)nValueReferences; (void)values;
    return fmi3OK;
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[])
{
    BEGIN(fmi3SetClock);
    (void)valueReferences; (void)nValueReferences; (void)values;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies)
{
    BEGIN(fmi3GetNumberOfVariableDependencies);
    (void)valueReference; (void)nDependencies;
    RETURN(instance_error(inst, fn, "not provided: the dependencies are in modelDescription.xml (ModelStructure)"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    BEGIN(fmi3GetVariableDependencies);
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    RETURN(instance_error(inst, fn, "not provided: the dependencies are in modelDescription.xml (ModelStructure)"));
}

/* ------------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN(fmi3GetFMUState);
    RETURN(instance_get_fmu_state(inst, fn, FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    BEGIN(fmi3SetFMUState);
    RETURN(instance_set_fmu_state(inst, fn, FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    BEGIN(fmi3FreeFMUState);
    RETURN(instance_free_fmu_state(inst, fn, FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    BEGIN(fmi3SerializedFMUStateSize);
    RETURN(instance_serialized_size(inst, fn, FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    BEGIN(fmi3SerializeFMUState);
    RETURN(instance_serialize(inst, fn, FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState)
{
    BEGIN(fmi3DeserializeFMUState);
    RETURN(instance_deserialize(inst, fn, serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN(fmi3GetDirectionalDerivative);
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    RETURN(instance_error(inst, fn, "not provided (providesDirectionalDerivatives=\"false\")"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    BEGIN(fmi3GetAdjointDerivative);
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    RETURN(instance_error(inst, fn, "not provided (providesAdjointDerivatives=\"false\")"));
}

/* ------------------------------------------------------------------ configuration, clocks, events */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    BEGIN(fmi3EnterConfigurationMode);
    RETURN(instance_error(inst, fn, "the model has no structural parameters"));
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    BEGIN(fmi3ExitConfigurationMode);
    return fmi3OK;
}

#define NO_CLOCKS(F, ...) \
    fmi3Status F(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, __VA_ARGS__) \
    { \
        Instance *inst = (Instance *)instance; /* FN_##F: the name before any prefix */ \
        if (!instance_allowed(inst, FN_##F)) return fmi3Error; /* refused by the table: no clocks */ \
        (void)valueReferences; (void)nValueReferences; \
        return fmi3OK; \
    }
NO_CLOCKS(fmi3GetIntervalDecimal, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetIntervalFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[])
NO_CLOCKS(fmi3GetShiftDecimal, fmi3Float64 shifts[])
NO_CLOCKS(fmi3GetShiftFraction, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetIntervalDecimal, const fmi3Float64 intervals[])
NO_CLOCKS(fmi3SetIntervalFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
NO_CLOCKS(fmi3SetShiftDecimal, const fmi3Float64 shifts[])
NO_CLOCKS(fmi3SetShiftFraction, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    BEGIN(fmi3EvaluateDiscreteStates);
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    BEGIN(fmi3UpdateDiscreteStates);
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged
        || !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        RETURN(instance_error(inst, fn, "NULL argument"));
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Model Exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    BEGIN(fmi3EnterContinuousTimeMode);
    inst->mode = MODE_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    BEGIN(fmi3CompletedIntegratorStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) RETURN(instance_error(inst, fn, "NULL argument"));
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    BEGIN(fmi3SetTime);
    RETURN(instance_set_time(inst, fn, time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    BEGIN(fmi3SetContinuousStates);
    RETURN(instance_set_states(inst, fn, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    BEGIN(fmi3GetContinuousStateDerivatives);
    RETURN(instance_get_derivatives(inst, fn, derivatives, nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    BEGIN(fmi3GetEventIndicators);
    RETURN(instance_check_count(inst, fn, nEventIndicators, 0, eventIndicators, "nEventIndicators"));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    BEGIN(fmi3GetContinuousStates);
    RETURN(instance_get_states(inst, fn, continuousStates, nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates)
{
    BEGIN(fmi3GetNominalsOfContinuousStates);
    RETURN(instance_get_nominals(inst, fn, nominals, nContinuousStates));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    BEGIN(fmi3GetNumberOfEventIndicators);
    if (!nEventIndicators) RETURN(instance_error(inst, fn, "NULL argument"));
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    BEGIN(fmi3GetNumberOfContinuousStates);
    if (!nContinuousStates) RETURN(instance_error(inst, fn, "NULL argument"));
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    BEGIN(fmi3EnterStepMode); /* refused by the table: no event mode in Co-Simulation */
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    BEGIN(fmi3GetOutputDerivatives);
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    RETURN(instance_error(inst, fn, "not supported (maxOutputDerivativeOrder=\"0\")"));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    BEGIN(fmi3DoStep);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        RETURN(instance_error(inst, fn, "NULL argument"));
    const Status status = instance_do_step(inst, fn, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = inst->d.time;
    RETURN(status);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime)
{
    BEGIN(fmi3ActivateModelPartition); /* refused by the table: no Scheduled Execution */
    (void)clockReference; (void)activationTime;
    return fmi3OK;
}
