/* The version-independent part of the FMI layer: the instance and its state
 * machine, value access with range checks, FMU state snapshots and logging.
 * fmi2_functions.c and fmi3_functions.c are thin adapters on top of it.
 *
 * Every function takes the name of the calling FMI function (f) for its log
 * messages. A call that is rejected leaves the instance unchanged and logs why;
 * only a failing model function moves it to MODE_ERROR. Two kinds of refusal:
 * - a value refused by the model's rules (not finite, outside the declared
 *   [min, max], refused by model_check), or a call of a function the FMU does
 *   not provide: inst->recoverable, FMU_ERROR in
 *   FMI 2, FMU_DISCARD in FMI 3 (FMI 3.0, 2.2.4: "the FMU is in the same state
 *   as before the call [...] the computation may continue"; its example is a
 *   min/max violation), so an FMI 3 importer may correct the value and go on;
 * - a call the state machine or the argument rules forbid (wrong mode, unknown
 *   value reference, wrong type, NULL pointer, damaged FMU state): FMU_ERROR.
 * The FMI 3 adapter passes every status through fmu_fmi3_status, which moves
 * the instance to MODE_TERMINATED after FMU_ERROR, as FMI 3.0 demands.
 */
#ifndef FMU_CORE_H
#define FMU_CORE_H

#include <stdbool.h>
#include <stddef.h>

typedef enum { FMU_REAL, FMU_INTEGER, FMU_BOOLEAN } FmuType;

typedef enum {
    FMU_PARAMETER, FMU_CALCULATED_PARAMETER, FMU_INPUT, FMU_OUTPUT, FMU_LOCAL, FMU_INDEPENDENT
} FmuCausality;

typedef enum { FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS } FmuVariability;

/* One row of the generated FMU_VARIABLE_TABLE (config.h); row i has value reference i. */
typedef struct {
    const char *name;
    FmuType type;
    FmuCausality causality;
    FmuVariability variability;
    bool has_start;             /* initial="exact": may be set before initialization */
    double start, min, max;     /* min/max are +-HUGE_VAL when unbounded */
    size_t offset;              /* of the value in ModelData */
    bool has_derivatives;       /* continuous input with fmi2SetRealInputDerivatives slots */
    size_t derivatives_offset;  /* of those slots in ModelData */
    /* declared dependencies: first index into FMU_DEPENDENCY_VRS and count; FMU_ALL_KNOWNS: every known
     * (no declaration), FMU_NOT_UNKNOWN: not an output or derivative (runtime) / initial unknown */
    int first_dependency, n_dependencies, first_initial_dependency, n_initial_dependencies;
} FmuVariable;

#define FMU_ALL_KNOWNS (-1)
#define FMU_NOT_UNKNOWN (-2)

#include "fmu_model.h"

/* Same numbers as fmi2Status and fmi3Status. */
typedef enum { FMU_OK, FMU_WARNING, FMU_DISCARD, FMU_ERROR, FMU_FATAL } FmuStatus;

typedef enum { FMU_MODEL_EXCHANGE, FMU_CO_SIMULATION } FmuInterface;

/* Bit flags, so that a set of allowed modes is one mask. */
typedef enum {
    MODE_INSTANTIATED    = 1 << 0,
    MODE_INITIALIZATION  = 1 << 1,
    MODE_EVENT           = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3,
    MODE_STEP            = 1 << 4,
    MODE_TERMINATED      = 1 << 5,
    MODE_ERROR           = 1 << 6
} FmuMode;

#define MODES_ANY 0x7F
/* where values can be read (not before initialization) and written (FMI 2 and 3 tables) */
#define MODES_GET (MODES_ANY & ~MODE_INSTANTIATED)
#define MODES_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

typedef struct FmuInstance FmuInstance;

/* Passes a formatted message to the host; supplied by the FMI 2 or FMI 3 adapter. */
typedef void (*FmuLogFunction)(const FmuInstance *inst, FmuStatus status,
                               const char *category, const char *message);

struct FmuInstance {
    ModelData data;
    FmuMode mode;
    FmuInterface interface;
    bool dirty;               /* outputs must be recomputed before reading */
    bool states_dirty;        /* derivatives (and with them states and locals) too, see evaluate */
    bool setting;             /* between fmu_begin_set and fmu_end_set */
    bool parameter_set;       /* the current set call wrote a parameter: model_check decides */
    bool log_enabled[FMU_N_LOG_CATEGORIES];
    char *name;
    FmuLogFunction log;
    void (*logger)(void);     /* the host's callback, cast back by the adapter */
    void *environment;        /* the host's component/instance environment */
    bool has_stop_time;
    double stop_time;
    /* set by the adapter after instantiation: the status of a recoverable refusal (see above), and whether the
     * independent variable is undeclared (FMI 2: its value reference is then unknown to the host too) */
    FmuStatus recoverable;
    bool time_undeclared;
    bool value_refused;       /* the current set call was refused for a value (recoverable applies) */
    bool inputs_moved;        /* ME: an input changed since the last event (FMU_INPUT_EVENTS) */
    /* undo log of the current set call: the old values of the slots it wrote, each slot once */
    int n_undo;
    struct { unsigned int vr; double real; int integer; bool boolean; } undo[FMU_N_VARIABLES];
    unsigned char logged[FMU_N_VARIABLES];  /* vr is in the undo log */
    /* from the variable table once at instantiation, so that a step scans no descriptors */
    int n_outputs, n_derivative_inputs;
    unsigned int outputs[FMU_N_VARIABLES];             /* vrs of the Real outputs */
    unsigned int derivative_inputs[FMU_N_VARIABLES];   /* vrs of inputs with derivative slots */
};

#if defined(__GNUC__)
#define FMU_PRINTF(fmt, args) __attribute__((format(printf, fmt, args)))
#else
#define FMU_PRINTF(fmt, args)
#endif

void fmu_log(const FmuInstance *inst, FmuLogCategory category, FmuStatus status,
             const char *fmt, ...) FMU_PRINTF(4, 5);
#define fmu_error(inst, ...) fmu_log((inst), LOG_STATUS_ERROR, FMU_ERROR, __VA_ARGS__)
/* Logs a recoverable refusal (see above) with the status inst->recoverable and returns that status. */
FmuStatus fmu_refuse(FmuInstance *inst, const char *fmt, ...) FMU_PRINTF(2, 3);

/* True if inst is in one of the modes; logs an error otherwise. */
bool fmu_allowed(FmuInstance *inst, const char *f, unsigned modes);
/* The same for a Model Exchange function (a Co-Simulation instance refuses it). */
bool fmu_allowed_me(FmuInstance *inst, const char *f, unsigned modes);
/* FMI 3.0, 2.3.1 (super state FMU State Settable): "If any function called in super state
 * FMUStateSettable returns fmi3Error, the FMU enters state Terminated." Returns status; after
 * FMU_ERROR the instance is in MODE_TERMINATED (logged once, on entering it), where only what
 * FMI 3 allows in Terminated is accepted: the getters, the FMU state functions (fmi3SetFMUState
 * restores the mode of the state), fmi3SetDebugLogging, fmi3Reset and fmi3FreeInstance. */
FmuStatus fmu_fmi3_status(FmuInstance *inst, const char *f, FmuStatus status);
/* A function this FMU does not provide (an optional one a host may probe): a recoverable refusal. */
FmuStatus fmu_unsupported(FmuInstance *inst, const char *f);

FmuInstance *fmu_instantiate(const char *f, const char *name, const char *token,
                             FmuInterface interface, bool logging_on, FmuLogFunction log,
                             void (*logger)(void), void *environment);
void fmu_free(FmuInstance *inst);
FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *f, bool on, size_t n,
                                const char *const categories[]);

FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *f, double start_time,
                               bool has_stop_time, double stop_time);
FmuStatus fmu_enter_initialization_mode(FmuInstance *inst, const char *f);
FmuStatus fmu_exit_initialization_mode(FmuInstance *inst, const char *f);
FmuStatus fmu_terminate(FmuInstance *inst, const char *f);
FmuStatus fmu_reset(FmuInstance *inst, const char *f);

/* Reading: fmu_begin_get once per call (recomputes outputs if needed), then one
 * fmu_get_* per value reference. */
bool fmu_begin_get(FmuInstance *inst, const char *f);
bool fmu_get_real(FmuInstance *inst, const char *f, unsigned int vr, double *value);
bool fmu_get_integer(FmuInstance *inst, const char *f, unsigned int vr, int *value);
bool fmu_get_boolean(FmuInstance *inst, const char *f, unsigned int vr, bool *value);

/* Writing: fmu_begin_set, one fmu_set_* per value reference while they succeed,
 * then fmu_end_set(ok), which undoes the whole call unless all succeeded. */
bool fmu_begin_set(FmuInstance *inst, const char *f);
bool fmu_set_real(FmuInstance *inst, const char *f, unsigned int vr, double value);
bool fmu_set_integer(FmuInstance *inst, const char *f, unsigned int vr, int value);
bool fmu_set_boolean(FmuInstance *inst, const char *f, unsigned int vr, bool value);
FmuStatus fmu_end_set(FmuInstance *inst, const char *f, bool ok);

/* Co-Simulation */
FmuStatus fmu_do_step(FmuInstance *inst, const char *f, double t, double h);
FmuStatus fmu_set_input_derivative(FmuInstance *inst, const char *f, unsigned int vr,
                                   int order, double value);
FmuStatus fmu_get_output_derivative(FmuInstance *inst, const char *f, unsigned int vr,
                                    int order, double *value);

/* Model Exchange */
FmuStatus fmu_enter_event_mode(FmuInstance *inst, const char *f);
FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *f, bool *states_changed, double *next_time);
FmuStatus fmu_enter_continuous_time_mode(FmuInstance *inst, const char *f);
FmuStatus fmu_completed_integrator_step(FmuInstance *inst, const char *f, bool *enter_event_mode);
FmuStatus fmu_set_time(FmuInstance *inst, const char *f, double time);
FmuStatus fmu_set_continuous_states(FmuInstance *inst, const char *f, const double x[], size_t n);
FmuStatus fmu_get_continuous_states(FmuInstance *inst, const char *f, double x[], size_t n);
FmuStatus fmu_get_derivatives(FmuInstance *inst, const char *f, double dx[], size_t n);
FmuStatus fmu_get_nominals(FmuInstance *inst, const char *f, double nominals[], size_t n);
FmuStatus fmu_get_event_indicators(FmuInstance *inst, const char *f, size_t n);

/* Dependencies as the model description declares them (ModelStructure), for fmi3GetVariableDependencies:
 * the initial ones before initialization mode is left, the runtime ones after; none for a variable that
 * is not an unknown then. fmu_dependencies writes the n value references of the independents. */
FmuStatus fmu_number_of_dependencies(FmuInstance *inst, const char *f, unsigned int vr, size_t *n);
FmuStatus fmu_dependencies(FmuInstance *inst, const char *f, unsigned int vr, unsigned int independents[],
                           size_t n);

/* FMU state: a snapshot of ModelData and the mode; serialized as raw bytes,
 * so only valid for the same build on the same platform. */
FmuStatus fmu_get_state(FmuInstance *inst, const char *f, void **state);
FmuStatus fmu_set_state(FmuInstance *inst, const char *f, const void *state);
FmuStatus fmu_free_state(FmuInstance *inst, const char *f, void **state);
FmuStatus fmu_serialized_state_size(FmuInstance *inst, const char *f, const void *state, size_t *size);
FmuStatus fmu_serialize_state(FmuInstance *inst, const char *f, const void *state,
                              unsigned char buffer[], size_t size);
FmuStatus fmu_deserialize_state(FmuInstance *inst, const char *f, const unsigned char buffer[],
                                size_t size, void **state);

#endif /* FMU_CORE_H */
