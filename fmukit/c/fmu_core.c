/* See fmu_core.h. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu_core.h"

static const FmuVariable VARIABLES[FMU_N_VARIABLES] = FMU_VARIABLE_TABLE;
static const char *const LOG_CATEGORY_NAMES[FMU_N_LOG_CATEGORIES] = FMU_LOG_CATEGORY_NAMES;

#if FMU_N_STATES > 0
static const unsigned int STATE_VRS[FMU_N_STATES] = FMU_STATE_VRS;
static const unsigned int DERIVATIVE_VRS[FMU_N_STATES] = FMU_DERIVATIVE_VRS;
#endif

#define MODES_READY (MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

/* Communication points are compared with this tolerance, relative to |t|. */
#define TIME_TOLERANCE(t) (1e-9 * (1.0 + fabs(t)))

static const char *mode_name(FmuMode mode) {
    switch (mode) {
    case MODE_INSTANTIATED:    return "instantiated mode";
    case MODE_INITIALIZATION:  return "initialization mode";
    case MODE_EVENT:           return "event mode";
    case MODE_CONTINUOUS_TIME: return "continuous-time mode";
    case MODE_STEP:            return "step mode";
    case MODE_TERMINATED:      return "terminated mode";
    default:                   return "error mode";
    }
}

static const char *kind_name(const FmuVariable *v) {
    switch (v->causality) {
    case FMU_PARAMETER:
        return v->variability == FMU_TUNABLE ? "tunable parameter" : "fixed parameter";
    case FMU_CALCULATED_PARAMETER: return "calculated parameter";
    case FMU_INPUT:                return "input";
    case FMU_OUTPUT:               return "output";
    case FMU_LOCAL:                return "local variable";
    default:                       return "independent variable";
    }
}

static const char *type_name(FmuType type) {
    switch (type) {
    case FMU_REAL:    return "Real";
    case FMU_INTEGER: return "Integer";
    default:          return "Boolean";
    }
}

static void *slot(ModelData *m, size_t offset) { return (char *)m + offset; }

#if FMU_N_STATES > 0
static double *real_slot(ModelData *m, unsigned int vr) { return slot(m, VARIABLES[vr].offset); }
#endif

/* ---- logging and mode checks ------------------------------------------- */

static void log_v(const FmuInstance *inst, FmuLogCategory category, FmuStatus status, const char *fmt,
                  va_list args) {
    char message[FMU_MSG_SIZE];
    if (!inst || !inst->log_enabled[category]) return;
    vsnprintf(message, sizeof message, fmt, args);
    inst->log(inst, status, LOG_CATEGORY_NAMES[category], message);
}

void fmu_log(const FmuInstance *inst, FmuLogCategory category, FmuStatus status,
             const char *fmt, ...) {
    va_list args;
    va_start(args, fmt);
    log_v(inst, category, status, fmt, args);
    va_end(args);
}

FmuStatus fmu_refuse(FmuInstance *inst, const char *fmt, ...) {
    va_list args;
    if (!inst) return FMU_ERROR;
    va_start(args, fmt);
    log_v(inst, inst->recoverable == FMU_DISCARD ? LOG_STATUS_DISCARD : LOG_STATUS_ERROR, inst->recoverable, fmt,
          args);
    va_end(args);
    return inst->recoverable;
}

/* Shortest of %.15g, %.16g, %.17g that reads back exactly (%.17g always does): %g would print
 * 0.24399999999999997 as 0.244, the very bound it is refused for. */
const char *fmu_number(char buf[FMU_NUMBER_SIZE], double x) {
    for (int digits = 15; digits <= 17; digits++) {
        snprintf(buf, FMU_NUMBER_SIZE, "%.*g", digits, x);
        if (!isfinite(x) || strtod(buf, NULL) == x) break;
    }
    return buf;
}

bool fmu_allowed(FmuInstance *inst, const char *f, unsigned modes) {
    if (!inst) return false;
    if (inst->mode & modes) return true;
    fmu_error(inst, "%s must not be called in %s", f, mode_name(inst->mode));
    return false;
}

/* Mode check for functions that exist only for Model Exchange. */
bool fmu_allowed_me(FmuInstance *inst, const char *f, unsigned modes) {
    if (inst && inst->interface != FMU_MODEL_EXCHANGE) {
        fmu_error(inst, "%s is a Model Exchange function, but this is a Co-Simulation instance", f);
        return false;
    }
    return fmu_allowed(inst, f, modes);
}

FmuStatus fmu_fmi3_status(FmuInstance *inst, const char *f, FmuStatus status) {
    if (status != FMU_ERROR || !inst || inst->mode == MODE_TERMINATED) return status;
    inst->mode = MODE_TERMINATED;
    inst->setting = false;
    fmu_error(inst, "%s returned fmi3Error: the instance is now in Terminated (FMI 3.0, 2.3.1), where only getters, "
              "the FMU state functions, fmi3Reset and fmi3FreeInstance are allowed", f);
    return status;
}

FmuStatus fmu_unsupported(FmuInstance *inst, const char *f) {
    return fmu_refuse(inst, "%s is not supported by this FMU", f);
}

/* A model function failed: the instance cannot continue until it is reset. */
static FmuStatus fail(FmuInstance *inst, const char *f, const char *what, const char *msg) {
    char t[FMU_NUMBER_SIZE];
    inst->mode = MODE_ERROR;
    fmu_error(inst, "%s: %s at t = %s: %s", f, what, fmu_number(t, inst->data.time), msg);
    return FMU_ERROR;
}

/* ---- life cycle ---------------------------------------------------------- */

static void set_start_values(ModelData *m) {
    memset(m, 0, sizeof *m);
    for (unsigned int vr = 0; vr < FMU_N_VARIABLES; vr++) {
        const FmuVariable *v = &VARIABLES[vr];
        if (!v->has_start) continue;
        switch (v->type) {
        case FMU_REAL:    *(double *)slot(m, v->offset) = v->start; break;
        case FMU_INTEGER: *(int *)slot(m, v->offset) = (int)v->start; break;
        case FMU_BOOLEAN: *(bool *)slot(m, v->offset) = v->start != 0.0; break;
        }
    }
}

/* The variables a step must look at, from the table once. */
static void index_variables(FmuInstance *inst) {
    inst->n_outputs = inst->n_derivative_inputs = 0;
    for (unsigned int vr = 0; vr < FMU_N_VARIABLES; vr++) {
        const FmuVariable *v = &VARIABLES[vr];
        if (v->causality == FMU_OUTPUT && v->type == FMU_REAL) inst->outputs[inst->n_outputs++] = vr;
        if (v->has_derivatives) inst->derivative_inputs[inst->n_derivative_inputs++] = vr;
    }
}

/* The model's caches (ModelTable.internal(cache=True)): offset and size of each member. */
#if FMU_N_CACHES > 0
static const struct { size_t offset, size; } CACHES[] = FMU_CACHES;
#define N_CACHES (sizeof CACHES / sizeof CACHES[0])
#else
#define N_CACHES 0
#endif

/* Zero every cache (the model's "none yet"): a deserialized state's caches came from outside. */
static void clear_caches(ModelData *m) {
#if FMU_N_CACHES > 0
    for (size_t i = 0; i < N_CACHES; i++) memset(slot(m, CACHES[i].offset), 0, CACHES[i].size);
#else
    (void)m;
#endif
}

/* Back to the instantiated instance. keep_caches: the model's caches stay (a reset followed by the
 * same set-up need not compute them again; the model checks their keys before use). */
static void reset_instance(FmuInstance *inst, bool keep_caches) {
    ModelData *old = keep_caches && N_CACHES > 0 ? malloc(sizeof *old) : NULL;
    if (old) memcpy(old, &inst->data, sizeof *old);
    set_start_values(&inst->data);
#if FMU_N_CACHES > 0
    if (old) {  /* out of memory: a full reset, the caches are computed again */
        for (size_t i = 0; i < N_CACHES; i++)
            memcpy(slot(&inst->data, CACHES[i].offset), slot(old, CACHES[i].offset), CACHES[i].size);
    }
#endif
    free(old);
    inst->n_undo = 0;
    inst->mode = MODE_INSTANTIATED;
    inst->dirty = inst->states_dirty = true;
    inst->setting = false;
    inst->has_stop_time = false;
    inst->stop_time = 0.0;
}

FmuInstance *fmu_instantiate(const char *f, const char *name, const char *token,
                             FmuInterface interface, bool logging_on, FmuLogFunction log,
                             void (*logger)(void), void *environment) {
    FmuInstance *inst;
    if (!name) name = "";
    inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->name = malloc(strlen(name) + 1);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    strcpy(inst->name, name);
    inst->interface = interface;
    inst->log = log;
    inst->logger = logger;
    inst->environment = environment;
    inst->log_enabled[LOG_EVENTS] = logging_on;
    inst->log_enabled[LOG_STATUS_WARNING] = true;
    inst->log_enabled[LOG_STATUS_DISCARD] = true;
    inst->log_enabled[LOG_STATUS_ERROR] = true;
    inst->recoverable = FMU_ERROR;

    if (!token || strcmp(token, FMU_INSTANTIATION_TOKEN) != 0) {
        fmu_error(inst, "%s: the instantiation token \"%s\" does not match \"%s\" of this binary",
                  f, token ? token : "(null)", FMU_INSTANTIATION_TOKEN);
        fmu_free(inst);
        return NULL;
    }
    if (interface == FMU_MODEL_EXCHANGE && !FMU_HAS_MODEL_EXCHANGE) {
        fmu_error(inst, "%s: this FMU does not provide Model Exchange", f);
        fmu_free(inst);
        return NULL;
    }
    index_variables(inst);
    reset_instance(inst, false);
    fmu_log(inst, LOG_EVENTS, FMU_OK, "%s: instantiated %s for %s", f, FMU_MODEL_IDENTIFIER,
            interface == FMU_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");
    return inst;
}

void fmu_free(FmuInstance *inst) {
    if (!inst) return;
    free(inst->name);
    free(inst);
}

FmuStatus fmu_set_debug_logging(FmuInstance *inst, const char *f, bool on, size_t n,
                                const char *const categories[]) {
    if (!fmu_allowed(inst, f, MODES_ANY)) return FMU_ERROR;
    if (n == 0) {
        for (int c = 0; c < FMU_N_LOG_CATEGORIES; c++) inst->log_enabled[c] = on;
        return FMU_OK;
    }
    for (size_t i = 0; i < n; i++) {
        int c = 0;
        if (!categories || !categories[i]) {
            fmu_error(inst, "%s: log category %lu is NULL", f, (unsigned long)i);
            return FMU_ERROR;
        }
        while (c < FMU_N_LOG_CATEGORIES && strcmp(categories[i], LOG_CATEGORY_NAMES[c]) != 0) c++;
        if (c == FMU_N_LOG_CATEGORIES) {
            fmu_error(inst, "%s: unknown log category \"%s\"", f, categories[i]);
            return FMU_ERROR;
        }
        inst->log_enabled[c] = on;
    }
    return FMU_OK;
}

FmuStatus fmu_setup_experiment(FmuInstance *inst, const char *f, double start_time,
                               bool has_stop_time, double stop_time) {
    if (!fmu_allowed(inst, f, MODE_INSTANTIATED)) return FMU_ERROR;
    if (!isfinite(start_time) || (has_stop_time && !(stop_time >= start_time))) {
        char t0[FMU_NUMBER_SIZE], t1[FMU_NUMBER_SIZE];
        fmu_error(inst, "%s: start time = %s, stop time = %s: need a finite start time and a stop time >= it", f,
                  fmu_number(t0, start_time), fmu_number(t1, stop_time));
        return FMU_ERROR;
    }
    inst->data.time = start_time;
    inst->has_stop_time = has_stop_time;
    inst->stop_time = stop_time;
    return FMU_OK;
}

FmuStatus fmu_enter_initialization_mode(FmuInstance *inst, const char *f) {
    if (!fmu_allowed(inst, f, MODE_INSTANTIATED)) return FMU_ERROR;
    inst->mode = MODE_INITIALIZATION;
    inst->dirty = inst->states_dirty = true;
    return FMU_OK;
}

/* FMU_OK, a recoverable refusal (parameters model_check refuses: every set checks them, so only start
 * values could), or FMU_ERROR (the model's initialization failed). */
static FmuStatus check_and_initialize(FmuInstance *inst, const char *f) {
    char msg[FMU_MSG_SIZE] = "";
    if (!model_check(&inst->data, msg)) return fmu_refuse(inst, "%s: invalid parameters: %s", f, msg);
    if (!model_initialize(&inst->data, msg)) {
        fmu_error(inst, "%s: initialization failed: %s", f, msg);
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus fmu_exit_initialization_mode(FmuInstance *inst, const char *f) {
    FmuStatus s;
    if (!fmu_allowed(inst, f, MODE_INITIALIZATION)) return FMU_ERROR;
    if ((s = check_and_initialize(inst, f)) != FMU_OK) return s;  /* stay: parameters may be corrected */
    inst->mode = inst->interface == FMU_MODEL_EXCHANGE ? MODE_EVENT : MODE_STEP;
    inst->dirty = inst->states_dirty = true;
    fmu_log(inst, LOG_EVENTS, FMU_OK, "%s: entering %s at t = %g", f, mode_name(inst->mode),
            inst->data.time);
    return FMU_OK;
}

static bool all_finite(FmuInstance *inst, const unsigned int *vrs, int n, const char **name) {
    for (int i = 0; i < n; i++) {
        if (!isfinite(*(const double *)slot(&inst->data, VARIABLES[vrs[i]].offset))) {
            *name = VARIABLES[vrs[i]].name;
            return false;
        }
    }
    return true;
}

/* Co-Simulation in step mode: the outputs alone, without model_derivatives
 * (see fmu_model.h), checked to be finite. */
static bool evaluate_outputs(FmuInstance *inst, const char *f) {
    const char *name = "";
    if (!inst->dirty) return true;
    model_update_outputs(&inst->data);
    inst->dirty = false;
    if (!all_finite(inst, inst->outputs, inst->n_outputs, &name)) {
        fail(inst, f, "an output became non-finite", name);
        return false;
    }
    return true;
}

/* Recompute derivatives and outputs if inputs, states or time changed. Outside
 * the running modes the stored values are returned as they are (start values
 * before initialization, last values after termination or an error). */
static bool evaluate(FmuInstance *inst, const char *f) {
    const char *name = "";
    if (!inst->dirty && !inst->states_dirty) return true;
    if (inst->mode == MODE_INITIALIZATION) {
        if (check_and_initialize(inst, f) != FMU_OK) return false;
    } else if (!(inst->mode & MODES_READY)) {
        return true;
    }
#if FMU_N_STATES > 0
    model_derivatives(&inst->data);
#endif
    model_update_outputs(&inst->data);
    inst->dirty = inst->states_dirty = false;
#if FMU_N_STATES > 0
    if (!all_finite(inst, STATE_VRS, FMU_N_STATES, &name)) {
        fail(inst, f, "a state became non-finite", name);
        return false;
    }
#endif
    if (!all_finite(inst, inst->outputs, inst->n_outputs, &name)) {
        fail(inst, f, "an output became non-finite", name);
        return false;
    }
    return true;
}

/* Only the outputs in Co-Simulation step mode; everything otherwise. */
static bool evaluate_for_reading(FmuInstance *inst, const char *f) {
    if (inst->interface == FMU_CO_SIMULATION && inst->mode == MODE_STEP) return evaluate_outputs(inst, f);
    return evaluate(inst, f);
}

FmuStatus fmu_terminate(FmuInstance *inst, const char *f) {
    if (!fmu_allowed(inst, f, MODES_READY)) return FMU_ERROR;
    evaluate(inst, f);  /* so that the final values can still be read */
    inst->mode = MODE_TERMINATED;
    return FMU_OK;
}

FmuStatus fmu_reset(FmuInstance *inst, const char *f) {
    if (!fmu_allowed(inst, f, MODES_ANY)) return FMU_ERROR;
    reset_instance(inst, true);
    return FMU_OK;
}

/* ---- getting and setting values ------------------------------------------ */

/* A value reference the model description declares (FMI 2 leaves time undeclared). */
static bool declared(const FmuInstance *inst, unsigned int vr) {
    return vr < FMU_N_VARIABLES && !(inst->time_undeclared && VARIABLES[vr].causality == FMU_INDEPENDENT);
}

static const FmuVariable *lookup(FmuInstance *inst, const char *f, unsigned int vr, FmuType type) {
    if (!declared(inst, vr)) {
        fmu_error(inst, "%s: unknown value reference %u", f, vr);
        return NULL;
    }
    if (VARIABLES[vr].type != type) {
        fmu_error(inst, "%s: \"%s\" (value reference %u) is a %s variable, not %s", f,
                  VARIABLES[vr].name, vr, type_name(VARIABLES[vr].type), type_name(type));
        return NULL;
    }
    return &VARIABLES[vr];
}

bool fmu_begin_get(FmuInstance *inst, const char *f) {
    /* FMI 2 and 3: no values can be read before initialization mode */
    return fmu_allowed(inst, f, MODES_GET) && evaluate_for_reading(inst, f);
}

/* A local (state, derivative or other local) read after an outputs-only evaluation. */
static bool ensure_locals(FmuInstance *inst, const char *f, const FmuVariable *v) {
    return v->causality != FMU_LOCAL || !inst->states_dirty || evaluate(inst, f);
}

/* The last guard of every read: no call returns OK with a NaN or an infinity. */
static bool finite_value(FmuInstance *inst, const char *f, const char *name, double value) {
    if (isfinite(value)) return true;
    fmu_error(inst, "%s: %s = %g: not finite, the model has diverged or its parameters are invalid", f, name, value);
    return false;
}

bool fmu_get_real(FmuInstance *inst, const char *f, unsigned int vr, double *value) {
    const FmuVariable *v = lookup(inst, f, vr, FMU_REAL);
    if (!v || !ensure_locals(inst, f, v)) return false;
    *value = *(const double *)slot(&inst->data, v->offset);
    return finite_value(inst, f, v->name, *value);
}

bool fmu_get_integer(FmuInstance *inst, const char *f, unsigned int vr, int *value) {
    const FmuVariable *v = lookup(inst, f, vr, FMU_INTEGER);
    if (!v || !ensure_locals(inst, f, v)) return false;
    *value = *(const int *)slot(&inst->data, v->offset);
    return true;
}

bool fmu_get_boolean(FmuInstance *inst, const char *f, unsigned int vr, bool *value) {
    const FmuVariable *v = lookup(inst, f, vr, FMU_BOOLEAN);
    if (!v || !ensure_locals(inst, f, v)) return false;
    *value = *(const bool *)slot(&inst->data, v->offset);
    return true;
}

/* Which variables may be set in which mode (FMI 2.0.4 tables 4.2.4/4.3.4). */
/* A continuous state of the model (Model Exchange may set them with fmi2SetReal too). */
static bool is_state(const FmuVariable *v) {
#if FMU_N_STATES > 0
    const unsigned int vr = (unsigned int)(v - VARIABLES);
    for (int i = 0; i < FMU_N_STATES; i++)
        if (STATE_VRS[i] == vr) return true;
#else
    (void)v;
#endif
    return false;
}

static bool settable(const FmuInstance *inst, const FmuVariable *v) {
    switch (inst->mode) {
    case MODE_INSTANTIATED:
    case MODE_INITIALIZATION:
        return v->has_start;
    case MODE_EVENT:
    case MODE_STEP:
        return v->causality == FMU_INPUT ||
               (v->causality == FMU_PARAMETER && v->variability == FMU_TUNABLE);
    case MODE_CONTINUOUS_TIME:  /* FMI 2.0.1, 3.2.3 footnote 5: continuous states too */
        return (v->causality == FMU_INPUT && v->variability == FMU_CONTINUOUS) || is_state(v);
    default:
        return false;
    }
}

bool fmu_begin_set(FmuInstance *inst, const char *f) {
    if (!fmu_allowed(inst, f, MODES_SET)) return false;
    inst->n_undo = 0;
    inst->setting = true;
    inst->parameter_set = false;
    inst->value_refused = false;
    return true;
}

static const FmuVariable *settable_variable(FmuInstance *inst, const char *f, unsigned int vr,
                                            FmuType type) {
    const FmuVariable *v = lookup(inst, f, vr, type);
    if (!v) return NULL;
    if (!settable(inst, v)) {
        fmu_error(inst, "%s: %s \"%s\" cannot be set in %s", f, kind_name(v), v->name,
                  mode_name(inst->mode));
        return NULL;
    }
    if (v->causality == FMU_PARAMETER) inst->parameter_set = true;
    if (!inst->logged[vr]) {  /* the slot's value before this call, once per call */
        const void *p = slot(&inst->data, v->offset);
        inst->logged[vr] = 1;
        inst->undo[inst->n_undo].vr = vr;
        switch (type) {
        case FMU_REAL:    inst->undo[inst->n_undo].real = *(const double *)p; break;
        case FMU_INTEGER: inst->undo[inst->n_undo].integer = *(const int *)p; break;
        case FMU_BOOLEAN: inst->undo[inst->n_undo].boolean = *(const bool *)p; break;
        }
        inst->n_undo++;
    }
    return v;
}

/* Close the undo log; restore the logged slots (newest first) if undo. */
static void close_undo_log(FmuInstance *inst, bool undo) {
    for (int i = inst->n_undo - 1; i >= 0; i--) {
        const unsigned int vr = inst->undo[i].vr;
        void *p = slot(&inst->data, VARIABLES[vr].offset);
        if (undo) {
            switch (VARIABLES[vr].type) {
            case FMU_REAL:    *(double *)p = inst->undo[i].real; break;
            case FMU_INTEGER: *(int *)p = inst->undo[i].integer; break;
            case FMU_BOOLEAN: *(bool *)p = inst->undo[i].boolean; break;
            }
        }
        inst->logged[vr] = 0;
    }
    inst->n_undo = 0;
}

/* A value outside the declared [min, max] (or not finite): refused, recoverably. */
static bool in_range(FmuInstance *inst, const char *f, const FmuVariable *v, double value) {
    char x[FMU_NUMBER_SIZE], lo[FMU_NUMBER_SIZE], hi[FMU_NUMBER_SIZE];
    if (isfinite(value) && value >= v->min && value <= v->max) return true;
    inst->value_refused = true;
    if (!isfinite(value))
        fmu_refuse(inst, "%s: %s \"%s\" = %g: must be a finite number", f, kind_name(v), v->name, value);
    else
        fmu_refuse(inst, "%s: %s \"%s\" = %s is outside [%s, %s]", f, kind_name(v), v->name, fmu_number(x, value),
                   fmu_number(lo, v->min), fmu_number(hi, v->max));
    return false;
}

bool fmu_set_real(FmuInstance *inst, const char *f, unsigned int vr, double value) {
    const FmuVariable *v = settable_variable(inst, f, vr, FMU_REAL);
    double *p;
    if (!v || !in_range(inst, f, v, value)) return false;
    p = (double *)slot(&inst->data, v->offset);
    if (v->causality == FMU_INPUT && *p != value && (inst->mode & (MODE_EVENT | MODE_CONTINUOUS_TIME)))
        inst->inputs_moved = true;
    *p = value;
    return true;
}

bool fmu_set_integer(FmuInstance *inst, const char *f, unsigned int vr, int value) {
    const FmuVariable *v = settable_variable(inst, f, vr, FMU_INTEGER);
    if (!v || !in_range(inst, f, v, (double)value)) return false;
    *(int *)slot(&inst->data, v->offset) = value;
    return true;
}

bool fmu_set_boolean(FmuInstance *inst, const char *f, unsigned int vr, bool value) {
    const FmuVariable *v = settable_variable(inst, f, vr, FMU_BOOLEAN);
    if (!v) return false;
    *(bool *)slot(&inst->data, v->offset) = value;
    return true;
}

FmuStatus fmu_end_set(FmuInstance *inst, const char *f, bool ok) {
    if (!inst || !inst->setting) return FMU_ERROR;  /* fmu_begin_set failed and logged why */
    inst->setting = false;
    if (ok && inst->parameter_set) {  /* in every mode: a value the model refuses is refused now, not later */
        char msg[FMU_MSG_SIZE] = "";
        if (!model_check(&inst->data, msg)) {
            fmu_refuse(inst, "%s: rejected, the parameters would be invalid: %s", f, msg);
            ok = false;
            inst->value_refused = true;
        }
    }
    close_undo_log(inst, !ok);
    if (!ok) return inst->value_refused ? inst->recoverable : FMU_ERROR;
    inst->dirty = inst->states_dirty = true;
    return FMU_OK;
}

/* ---- Co-Simulation --------------------------------------------------------- */

static void clear_input_derivatives(FmuInstance *inst) {
    for (int i = 0; i < inst->n_derivative_inputs; i++)
        memset(slot(&inst->data, VARIABLES[inst->derivative_inputs[i]].derivatives_offset), 0,
               FMU_MAX_INPUT_DERIVATIVE_ORDER * sizeof(double));
}

FmuStatus fmu_do_step(FmuInstance *inst, const char *f, double t, double h) {
    char msg[FMU_MSG_SIZE] = "";
    ModelData *m;
    if (!fmu_allowed(inst, f, MODE_STEP)) return FMU_ERROR;
    m = &inst->data;
    /* FMI 2 and 3 require h > 0; t + h must also stay finite and move the time on */
    if (!isfinite(t) || !(h > 0.0) || !isfinite(t + h) || !(t + h > t)) {
        char ts[FMU_NUMBER_SIZE], hs[FMU_NUMBER_SIZE];
        fmu_error(inst, "%s: communication point %s, step size %s: need a finite t, h > 0 and a finite t + h > t",
                  f, fmu_number(ts, t), fmu_number(hs, h));
        return FMU_ERROR;
    }
    if (fabs(t - m->time) > TIME_TOLERANCE(t)) {
        fmu_error(inst, "%s: the communication point %.17g differs from the FMU time %.17g", f, t, m->time);
        return FMU_ERROR;
    }
    if (inst->has_stop_time && t + h > inst->stop_time + TIME_TOLERANCE(inst->stop_time)) {
        char end[FMU_NUMBER_SIZE], stop[FMU_NUMBER_SIZE];
        fmu_error(inst, "%s: the step to %s would pass the stop time %s", f, fmu_number(end, t + h),
                  fmu_number(stop, inst->stop_time));
        return FMU_ERROR;
    }
    m->time = t;
    if (!model_do_step(m, h, msg)) return fail(inst, f, "the step failed", msg);
    m->time = t + h;
    clear_input_derivatives(inst);
    inst->dirty = inst->states_dirty = true;
    /* a diverging model shows up as non-finite outputs (states when they are read): stop there */
    if (!evaluate_outputs(inst, f)) return FMU_ERROR;
    if (!msg[0]) return FMU_OK;
    fmu_log(inst, LOG_STATUS_WARNING, FMU_WARNING, "%s: %s", f, msg);  /* the step went on: a warning */
    return FMU_WARNING;
}

FmuStatus fmu_set_input_derivative(FmuInstance *inst, const char *f, unsigned int vr,
                                   int order, double value) {
    const FmuVariable *v;
    if (!fmu_allowed(inst, f, MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP)) return FMU_ERROR;
    if (inst->interface != FMU_CO_SIMULATION) {  /* nothing would ever clear them */
        fmu_error(inst, "%s is a Co-Simulation function, but this is a Model Exchange instance", f);
        return FMU_ERROR;
    }
    if (!(v = lookup(inst, f, vr, FMU_REAL))) return FMU_ERROR;
    if (!v->has_derivatives) {
        fmu_error(inst, "%s: \"%s\" is not a continuous input", f, v->name);
        return FMU_ERROR;
    }
    if (order < 1 || order > FMU_MAX_INPUT_DERIVATIVE_ORDER) {
        fmu_error(inst, "%s: derivative order %d of \"%s\" is not in [1, %d]", f, order, v->name,
                  FMU_MAX_INPUT_DERIVATIVE_ORDER);
        return FMU_ERROR;
    }
    if (!isfinite(value))
        return fmu_refuse(inst, "%s: derivative %d of \"%s\" = %g: must be a finite number", f, order, v->name,
                          value);
    ((double *)slot(&inst->data, v->derivatives_offset))[order - 1] = value;
    return FMU_OK;
}

FmuStatus fmu_get_output_derivative(FmuInstance *inst, const char *f, unsigned int vr,
                                    int order, double *value) {
    const FmuVariable *v;
    if (!fmu_allowed(inst, f, MODE_STEP | MODE_TERMINATED | MODE_ERROR) || !evaluate(inst, f))
        return FMU_ERROR;
    if (!(v = lookup(inst, f, vr, FMU_REAL))) return FMU_ERROR;
#if FMU_MAX_OUTPUT_DERIVATIVE_ORDER > 0
    if (v->causality == FMU_OUTPUT && order >= 1 && order <= FMU_MAX_OUTPUT_DERIVATIVE_ORDER &&
        model_output_derivative(&inst->data, vr, order, value))
        return FMU_OK;
#else
    (void)value;
#endif
    fmu_error(inst, "%s: the derivative of order %d of \"%s\" is not available", f, order, v->name);
    return FMU_ERROR;
}

/* ---- Model Exchange -------------------------------------------------------- */

FmuStatus fmu_enter_event_mode(FmuInstance *inst, const char *f) {
    if (!fmu_allowed_me(inst, f, MODE_EVENT | MODE_CONTINUOUS_TIME)) return FMU_ERROR;
    inst->mode = MODE_EVENT;
    return FMU_OK;
}

/* There are no discrete states. With FMU_INPUT_EVENTS an input that moved since the last event is
 * reported as changed continuous states: the importer then restarts its integrator, whose history
 * belongs to the old input (see fmu_completed_integrator_step). With FMU_TIME_EVENTS the model's own
 * update runs at every event and sets the next time event (INFINITY: none); its message is a warning. */
FmuStatus fmu_update_discrete_states(FmuInstance *inst, const char *f, bool *states_changed, double *next_time) {
    char msg[FMU_MSG_SIZE] = "";
    if (!fmu_allowed_me(inst, f, MODE_EVENT)) return FMU_ERROR;
    *states_changed = FMU_INPUT_EVENTS && inst->inputs_moved;
    *next_time = INFINITY;
#if FMU_INPUT_EVENTS
    if (inst->inputs_moved) {
        model_input_event(&inst->data);
        inst->dirty = inst->states_dirty = true;
    }
#endif
    inst->inputs_moved = false;
#if FMU_TIME_EVENTS
    *next_time = model_event(&inst->data, msg);
    inst->dirty = inst->states_dirty = true;
#endif
    if (!msg[0]) return FMU_OK;
    fmu_log(inst, LOG_STATUS_WARNING, FMU_WARNING, "%s: %s", f, msg);
    return FMU_WARNING;
}

bool fmu_model_exchange(const ModelData *m) {
    /* data is the first member of FmuInstance (checked below) */
    return ((const FmuInstance *)(const void *)m)->interface == FMU_MODEL_EXCHANGE;
}
typedef char fmu_data_first[offsetof(FmuInstance, data) == 0 ? 1 : -1];

FmuStatus fmu_enter_continuous_time_mode(FmuInstance *inst, const char *f) {
    if (!fmu_allowed_me(inst, f, MODE_EVENT)) return FMU_ERROR;
    inst->mode = MODE_CONTINUOUS_TIME;
    return FMU_OK;
}

/* FMU_INPUT_EVENTS: an input set between integrator steps asks for an event. Importers such as FMPy
 * and fmusim set sampled inputs between steps without restarting CVode, whose next step then extends
 * a history computed with the old input: it fails, or steps far past the change. */
FmuStatus fmu_completed_integrator_step(FmuInstance *inst, const char *f, bool *enter_event_mode) {
    if (!fmu_allowed_me(inst, f, MODE_CONTINUOUS_TIME)) return FMU_ERROR;
    *enter_event_mode = FMU_INPUT_EVENTS && inst->inputs_moved;
    return FMU_OK;
}

FmuStatus fmu_set_time(FmuInstance *inst, const char *f, double time) {
    /* FMI 2.0, 3.2.3 footnote 8: in Event Mode only for an FMU without continuous states */
    if (!fmu_allowed_me(inst, f, FMU_N_STATES > 0 ? MODE_CONTINUOUS_TIME : MODE_EVENT | MODE_CONTINUOUS_TIME))
        return FMU_ERROR;
    if (!isfinite(time)) {
        fmu_error(inst, "%s: time = %g: must be a finite number", f, time);
        return FMU_ERROR;
    }
    inst->data.time = time;
    inst->dirty = inst->states_dirty = true;
    return FMU_OK;
}

static bool check_n_states(FmuInstance *inst, const char *f, size_t n) {
    if (n == FMU_N_STATES) return true;
    fmu_error(inst, "%s: expected %d continuous states, got %lu", f, FMU_N_STATES, (unsigned long)n);
    return false;
}

FmuStatus fmu_set_continuous_states(FmuInstance *inst, const char *f, const double x[], size_t n) {
    if (!fmu_allowed_me(inst, f, MODE_CONTINUOUS_TIME) || !check_n_states(inst, f, n)) return FMU_ERROR;
#if FMU_N_STATES > 0
    for (int i = 0; i < FMU_N_STATES; i++) {
        if (!isfinite(x[i])) {
            fmu_error(inst, "%s: state \"%s\" = %g: must be a finite number", f, VARIABLES[STATE_VRS[i]].name, x[i]);
            return FMU_ERROR;
        }
    }
    for (int i = 0; i < FMU_N_STATES; i++) *real_slot(&inst->data, STATE_VRS[i]) = x[i];
#else
    (void)x;
#endif
    inst->dirty = inst->states_dirty = true;
    return FMU_OK;
}

#define MODES_ME_READ (MODE_INITIALIZATION | MODES_READY | MODE_TERMINATED | MODE_ERROR)

FmuStatus fmu_get_continuous_states(FmuInstance *inst, const char *f, double x[], size_t n) {
    if (!fmu_allowed_me(inst, f, MODES_ME_READ) || !check_n_states(inst, f, n) || !evaluate(inst, f))
        return FMU_ERROR;
#if FMU_N_STATES > 0
    for (int i = 0; i < FMU_N_STATES; i++) {  /* after termination or an error they are not evaluated */
        x[i] = *real_slot(&inst->data, STATE_VRS[i]);
        if (!finite_value(inst, f, VARIABLES[STATE_VRS[i]].name, x[i])) return FMU_ERROR;
    }
#else
    (void)x;
#endif
    return FMU_OK;
}

FmuStatus fmu_get_derivatives(FmuInstance *inst, const char *f, double dx[], size_t n) {
    /* unlike the states, the derivatives are not defined in initialization mode (FMI 2, 3.2.3) */
    if (!fmu_allowed_me(inst, f, MODES_READY | MODE_TERMINATED | MODE_ERROR) || !check_n_states(inst, f, n) ||
        !evaluate(inst, f))
        return FMU_ERROR;
#if FMU_N_STATES > 0
    for (int i = 0; i < FMU_N_STATES; i++) {
        dx[i] = *real_slot(&inst->data, DERIVATIVE_VRS[i]);
        if (!finite_value(inst, f, VARIABLES[DERIVATIVE_VRS[i]].name, dx[i])) return FMU_ERROR;
    }
#else
    (void)dx;
#endif
    return FMU_OK;
}

FmuStatus fmu_get_nominals(FmuInstance *inst, const char *f, double nominals[], size_t n) {
    if (!fmu_allowed_me(inst, f, MODES_ANY) || !check_n_states(inst, f, n)) return FMU_ERROR;
#if FMU_N_STATES > 0
    static const double declared[FMU_N_STATES] = FMU_STATE_NOMINALS;  /* 1 where none is declared */
    for (size_t i = 0; i < n; i++) nominals[i] = declared[i];
#else
    (void)nominals;
#endif
    return FMU_OK;
}

FmuStatus fmu_get_event_indicators(FmuInstance *inst, const char *f, size_t n) {
    if (!fmu_allowed_me(inst, f, MODES_ME_READ)) return FMU_ERROR;
    if (n != 0) {
        fmu_error(inst, "%s: this FMU has no event indicators, got n = %lu", f, (unsigned long)n);
        return FMU_ERROR;
    }
    return FMU_OK;
}

#if FMU_N_STATES > 0
void fmu_rk4(ModelData *m, double h, int n) {
    static const double c[4] = {0.0, 0.5, 0.5, 1.0}, w[4] = {1.0, 2.0, 2.0, 1.0};
    double x0[FMU_N_STATES], k[FMU_N_STATES], sum[FMU_N_STATES];
    const double t0 = m->time, dt = h / n;
    for (int step = 0; step < n; step++) {
        const double ts = t0 + step * dt;
        for (int i = 0; i < FMU_N_STATES; i++) {
            x0[i] = *real_slot(m, STATE_VRS[i]);
            sum[i] = 0.0;
        }
        for (int stage = 0; stage < 4; stage++) {
            m->time = ts + c[stage] * dt;
            for (int i = 0; stage > 0 && i < FMU_N_STATES; i++)
                *real_slot(m, STATE_VRS[i]) = x0[i] + c[stage] * dt * k[i];
            model_derivatives(m);
            for (int i = 0; i < FMU_N_STATES; i++) {
                k[i] = *real_slot(m, DERIVATIVE_VRS[i]);
                sum[i] += w[stage] * k[i];
            }
        }
        for (int i = 0; i < FMU_N_STATES; i++) *real_slot(m, STATE_VRS[i]) = x0[i] + dt / 6.0 * sum[i];
    }
    m->time = t0 + h;
}
#endif

/* ---- dependencies ------------------------------------------------------------ */

static const unsigned int DEPENDENCY_VRS[] = FMU_DEPENDENCY_VRS;

/* Initial dependencies before initialization mode is left (FMI 3.0, 2.2.9), runtime ones after. */
static bool initial_phase(const FmuInstance *inst) {
    return (inst->mode & (MODE_INSTANTIATED | MODE_INITIALIZATION)) != 0;
}

/* A known an undeclared dependency stands for (ModelTable.depends: inputs, time and continuous states;
 * initially also parameters, and only the states with a start value). */
static bool known(const FmuVariable *k, bool initial) {
    if (k->causality == FMU_INPUT || k->causality == FMU_INDEPENDENT) return true;
    if (initial && k->causality == FMU_PARAMETER) return true;
    return is_state(k) && (!initial || k->has_start);
}

/* The dependencies of v in this phase: count (FMU_NOT_UNKNOWN: none), and the first in DEPENDENCY_VRS. */
static int dependency_list(const FmuInstance *inst, const FmuVariable *v, int *first) {
    const bool initial = initial_phase(inst);
    const int n = initial ? v->n_initial_dependencies : v->n_dependencies;
    *first = initial ? v->first_initial_dependency : v->first_dependency;
    return n;
}

/* The knowns other than v, into out (at most n of them; out may be NULL): returns how many there are. */
static int all_knowns(const FmuVariable *v, bool initial, unsigned int *out, size_t n) {
    size_t count = 0;
    for (unsigned int vr = 0; vr < FMU_N_VARIABLES; vr++) {
        if (&VARIABLES[vr] == v || !known(&VARIABLES[vr], initial)) continue;
        if (out && count < n) out[count] = vr;
        count++;
    }
    return (int)count;
}

static size_t dependency_count(const FmuInstance *inst, const FmuVariable *v) {
    int first;
    const int n = dependency_list(inst, v, &first);
    if (n == FMU_NOT_UNKNOWN) return 0;
    if (n == FMU_ALL_KNOWNS) return (size_t)all_knowns(v, initial_phase(inst), NULL, 0);
    return (size_t)n;
}

static const FmuVariable *dependent(FmuInstance *inst, const char *f, unsigned int vr) {
    if (!fmu_allowed(inst, f, MODES_ANY)) return NULL;
    if (declared(inst, vr)) return &VARIABLES[vr];
    fmu_error(inst, "%s: unknown value reference %u", f, vr);
    return NULL;
}

FmuStatus fmu_number_of_dependencies(FmuInstance *inst, const char *f, unsigned int vr, size_t *n) {
    const FmuVariable *v = dependent(inst, f, vr);
    if (!v) return FMU_ERROR;
    if (!n) {
        fmu_error(inst, "%s: the result pointer is NULL", f);
        return FMU_ERROR;
    }
    *n = dependency_count(inst, v);
    return FMU_OK;
}

FmuStatus fmu_dependencies(FmuInstance *inst, const char *f, unsigned int vr, unsigned int independents[],
                           size_t n) {
    const FmuVariable *v = dependent(inst, f, vr);
    int first;
    int count;
    if (!v) return FMU_ERROR;
    if (n != dependency_count(inst, v)) {
        fmu_error(inst, "%s: nDependencies = %lu, but \"%s\" has %lu", f, (unsigned long)n, v->name,
                  (unsigned long)dependency_count(inst, v));
        return FMU_ERROR;
    }
    if (n > 0 && !independents) {
        fmu_error(inst, "%s: a result array is NULL", f);
        return FMU_ERROR;
    }
    count = dependency_list(inst, v, &first);
    if (count == FMU_ALL_KNOWNS) all_knowns(v, initial_phase(inst), independents, n);
    for (int i = 0; count > 0 && i < count; i++) independents[i] = DEPENDENCY_VRS[first + i];
    return FMU_OK;
}

/* ---- FMU state ------------------------------------------------------------- */

typedef struct {
    char token[sizeof FMU_INSTANTIATION_TOKEN];  /* identifies the build the snapshot belongs to */
    ModelData data;
    FmuMode mode;
    bool dirty, states_dirty;
    bool has_stop_time;
    double stop_time;
} Snapshot;

#define MODES_STATE (MODE_INSTANTIATED | MODE_INITIALIZATION | MODES_READY | MODE_TERMINATED)

static bool valid_snapshot(FmuInstance *inst, const char *f, const Snapshot *s) {
    if (s && memcmp(s->token, FMU_INSTANTIATION_TOKEN, sizeof s->token) == 0) return true;
    fmu_error(inst, "%s: not an FMU state of %s", f, FMU_MODEL_IDENTIFIER);
    return false;
}

FmuStatus fmu_get_state(FmuInstance *inst, const char *f, void **state) {
    Snapshot *s;
    if (!fmu_allowed(inst, f, MODES_STATE)) return FMU_ERROR;
    if (!state) {
        fmu_error(inst, "%s: the FMU state pointer is NULL", f);
        return FMU_ERROR;
    }
    s = *state ? *state : calloc(1, sizeof *s);  /* calloc: padding bytes serialize as zeros */
    if (!s) {
        fmu_error(inst, "%s: out of memory", f);
        return FMU_ERROR;
    }
    memcpy(s->token, FMU_INSTANTIATION_TOKEN, sizeof s->token);
    memcpy(&s->data, &inst->data, sizeof s->data);
    s->mode = inst->mode;
    s->dirty = inst->dirty;
    s->states_dirty = inst->states_dirty;
    s->has_stop_time = inst->has_stop_time;
    s->stop_time = inst->stop_time;
    *state = s;
    return FMU_OK;
}

FmuStatus fmu_set_state(FmuInstance *inst, const char *f, const void *state) {
    const Snapshot *s = state;
    if (!fmu_allowed(inst, f, MODES_STATE) || !valid_snapshot(inst, f, s)) return FMU_ERROR;
    memcpy(&inst->data, &s->data, sizeof inst->data);
    inst->mode = s->mode;
    inst->dirty = s->dirty;
    inst->states_dirty = s->states_dirty;
    inst->has_stop_time = s->has_stop_time;
    inst->stop_time = s->stop_time;
    return FMU_OK;
}

FmuStatus fmu_free_state(FmuInstance *inst, const char *f, void **state) {
    if (!fmu_allowed(inst, f, MODES_ANY)) return FMU_ERROR;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return FMU_OK;
}

/* A serialized state is the Snapshot's bytes, then a format number and an FNV-1a checksum of
 * everything before it. Deserializing checks the size, the token, the format and the checksum,
 * then every restored field by the rules of a set call, so a damaged blob is refused instead of
 * crashing the next call. */
#define STATE_FORMAT 1u
#define SERIALIZED_SIZE (sizeof(Snapshot) + sizeof(unsigned int) + sizeof(unsigned long long))

static unsigned long long fnv1a(const unsigned char *bytes, size_t n) {
    unsigned long long h = 14695981039346656037ull;
    for (size_t i = 0; i < n; i++) h = (h ^ bytes[i]) * 1099511628211ull;
    return h;
}

/* A variable whose value only a set call (or the start value) writes: a snapshot holds it as a set call
 * accepted it. Everything else the model computes; a snapshot may hold it non-finite (a state of a
 * diverged Co-Simulation step is checked when it is read), and every read refuses that. */
static bool set_only(const FmuVariable *v) {
    return v->causality == FMU_PARAMETER || v->causality == FMU_INPUT || v->causality == FMU_INDEPENDENT;
}

/* The variables of a deserialized snapshot: Booleans are read as bytes (a damaged byte must not be loaded
 * as a _Bool), set-only values must be what a set call accepts. */
static bool valid_values(FmuInstance *inst, const char *f, Snapshot *s) {
    for (unsigned int vr = 0; vr < FMU_N_VARIABLES; vr++) {
        const FmuVariable *v = &VARIABLES[vr];
        const unsigned char *p = slot(&s->data, v->offset);
        double value;
        char x[FMU_NUMBER_SIZE];
        if (v->type == FMU_BOOLEAN) {
            if (*p <= 1) continue;
            fmu_error(inst, "%s: the FMU state holds a damaged Boolean \"%s\"", f, v->name);
            return false;
        }
        if (!set_only(v)) continue;
        value = v->type == FMU_REAL ? *(const double *)(const void *)p : (double)*(const int *)(const void *)p;
        if (isfinite(value) && value >= v->min && value <= v->max) continue;
        fmu_error(inst, "%s: the FMU state holds \"%s\" = %s, outside what a set call accepts", f, v->name,
                  fmu_number(x, value));
        return false;
    }
    return true;
}

/* The fields of a deserialized snapshot, checked as a set call would check them. model_check only for a
 * running instance: before initialization mode is left a state may hold parameters that leaving it will
 * refuse (and an FMI 3 instance terminated by that refusal too); its own state must load all the same. */
static bool valid_fields(FmuInstance *inst, const char *f, Snapshot *s) {
    const unsigned char *flags[] = {(const unsigned char *)&s->dirty, (const unsigned char *)&s->states_dirty,
                                    (const unsigned char *)&s->has_stop_time};
    char msg[FMU_MSG_SIZE] = "";
    const int mode = (int)s->mode;
    if (mode <= 0 || (mode & (mode - 1)) != 0 || !(mode & MODES_STATE)) {
        fmu_error(inst, "%s: the FMU state holds no valid mode (%d)", f, mode);
        return false;
    }
    for (size_t i = 0; i < sizeof flags / sizeof flags[0]; i++) {
        if (*flags[i] > 1) {
            fmu_error(inst, "%s: the FMU state holds a damaged flag", f);
            return false;
        }
    }
    if (*flags[2] && !isfinite(s->stop_time)) {
        fmu_error(inst, "%s: the FMU state holds a non-finite stop time", f);
        return false;
    }
    if (!valid_values(inst, f, s)) return false;
    if ((mode & MODES_READY) && !model_check(&s->data, msg)) {
        fmu_error(inst, "%s: the FMU state holds invalid parameters: %s", f, msg);
        return false;
    }
    return true;
}

FmuStatus fmu_serialized_state_size(FmuInstance *inst, const char *f, const void *state, size_t *size) {
    if (!fmu_allowed(inst, f, MODES_ANY) || !valid_snapshot(inst, f, state)) return FMU_ERROR;
    if (!size) {
        fmu_error(inst, "%s: the size pointer is NULL", f);
        return FMU_ERROR;
    }
    *size = SERIALIZED_SIZE;
    return FMU_OK;
}

FmuStatus fmu_serialize_state(FmuInstance *inst, const char *f, const void *state,
                              unsigned char buffer[], size_t size) {
    const unsigned int format = STATE_FORMAT;
    unsigned long long checksum;
    if (!fmu_allowed(inst, f, MODES_ANY) || !valid_snapshot(inst, f, state)) return FMU_ERROR;
    if (!buffer || size != SERIALIZED_SIZE) {
        fmu_error(inst, "%s: the buffer has %lu bytes, the FMU state needs %lu", f, (unsigned long)size,
                  (unsigned long)SERIALIZED_SIZE);
        return FMU_ERROR;
    }
    memcpy(buffer, state, sizeof(Snapshot));
    memcpy(buffer + sizeof(Snapshot), &format, sizeof format);
    checksum = fnv1a(buffer, sizeof(Snapshot) + sizeof format);
    memcpy(buffer + sizeof(Snapshot) + sizeof format, &checksum, sizeof checksum);
    return FMU_OK;
}

FmuStatus fmu_deserialize_state(FmuInstance *inst, const char *f, const unsigned char buffer[],
                                size_t size, void **state) {
    Snapshot *s;
    unsigned int format;
    unsigned long long checksum;
    if (!fmu_allowed(inst, f, MODES_ANY)) return FMU_ERROR;
    if (!state) {
        fmu_error(inst, "%s: the FMU state pointer is NULL", f);
        return FMU_ERROR;
    }
    if (!buffer || size != SERIALIZED_SIZE || memcmp(buffer, FMU_INSTANTIATION_TOKEN, sizeof s->token) != 0) {
        fmu_error(inst, "%s: the %lu bytes are not a serialized FMU state of %s", f, (unsigned long)size,
                  FMU_MODEL_IDENTIFIER);
        return FMU_ERROR;
    }
    memcpy(&format, buffer + sizeof(Snapshot), sizeof format);
    memcpy(&checksum, buffer + sizeof(Snapshot) + sizeof format, sizeof checksum);
    if (format != STATE_FORMAT || checksum != fnv1a(buffer, sizeof(Snapshot) + sizeof format)) {
        fmu_error(inst, "%s: the serialized FMU state is damaged (format or checksum does not match)", f);
        return FMU_ERROR;
    }
    s = malloc(sizeof *s);  /* checked in its own memory first: *state stays as it was if refused */
    if (!s) {
        fmu_error(inst, "%s: out of memory", f);
        return FMU_ERROR;
    }
    memcpy(s, buffer, sizeof *s);
    clear_caches(&s->data);  /* never trusted from outside: the model computes them again */
    if (!valid_fields(inst, f, s)) {
        free(s);
        return FMU_ERROR;
    }
    if (*state) {
        memcpy(*state, s, sizeof *s);
        free(s);
    } else {
        *state = s;
    }
    return FMU_OK;
}
