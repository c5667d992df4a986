/* The contract between a model and the shared FMI 2/3 layer.
 *
 * A model is a small C file that includes this header and implements the
 * functions below. The generated config.h (included here) supplies everything
 * that comes from the Python variable table: the ValueReference enum, the
 * ModelData struct with one member per variable (families such as w[1]..w[n]
 * become arrays, with N_w = n), and the variable metadata.
 *
 * Everything an instance needs lives in ModelData, so the shared layer can
 * copy it for fmi2GetFMUstate/fmi3GetFMUState: keep internal work arrays in
 * ModelData (ModelTable.internal), never behind pointers or in globals.
 *
 * Functions that can fail return false and write a message of at most
 * FMU_MSG_SIZE bytes into msg; the shared layer logs it and returns an error.
 *
 *  1. model_check(m, msg)      Validate the parameters beyond their [min, max]
 *                              (the shared layer already rejects NaN and values
 *                              outside [min, max]). Called after every set call
 *                              that writes a parameter, in any mode (a failure
 *                              refuses and undoes the set, so a value is refused
 *                              at once, not later), on leaving initialization
 *                              mode and on loading a serialized state of a
 *                              running instance. Declare [min, max] so that
 *                              every combination inside passes: then this is a
 *                              safety net that never refuses.
 *  2. model_initialize(m, msg) Compute calculated parameters and internal data
 *                              from the parameters; may overwrite start values
 *                              of states. Called when leaving initialization
 *                              mode (and when values are read during it), so it
 *                              must give the same result when called twice.
 *                              It is not called again when a tunable parameter
 *                              changes: use tunable parameters directly.
 *  3. model_do_step(m, h, msg) Co-Simulation: advance from m->time by h. Returning
 *                              true with a message in msg makes the step a warning
 *                              (the message logged): something the importer should
 *                              know, such as a refused command; false is an error. How is
 *                              the model's business (fmu_rk4 is available for
 *                              ODE models). The shared layer sets m->time to the
 *                              end of the step afterwards and zeroes the input
 *                              derivatives (<input>_ders).
 *  4. model_derivatives(m)     Only if FMU_N_STATES > 0: fill the der_ members
 *                              from time, states, inputs and parameters.
 *  5. model_update_outputs(m)  Compute outputs and locals; called after
 *                              model_derivatives, so the der_ members are valid,
 *                              except in Co-Simulation step mode: there the
 *                              outputs are computed after each step and when
 *                              inputs change without model_derivatives, which
 *                              runs (followed by model_update_outputs again) only
 *                              when a local variable (state, derivative or other
 *                              local) is read. So in Co-Simulation outputs must
 *                              not depend on der_ members or on work that only
 *                              model_derivatives does; a step need not keep the
 *                              states current if model_derivatives restores them.
 *                              Outputs are checked to be finite after every
 *                              evaluation (the states when they are evaluated).
 *  7. model_input_event(m)     Only if FMU_INPUT_EVENTS (ModelTable.input_events):
 *                              Model Exchange, at an event after an input moved.
 *                              The model may re-express its continuous states (the
 *                              same physical state in a new frame); the change is
 *                              reported, and the importer restarts its integrator.
 *  8. model_event(m, msg)      Only if FMU_TIME_EVENTS (ModelTable.time_events): Model
 *                              Exchange, at every event (after model_input_event): the
 *                              model's discrete changes at m->time; returns the time of
 *                              its next time event, INFINITY for none. A message in msg
 *                              makes the event update a warning (the message logged).
 *  6. model_output_derivative(m, vr, order, value)
 *                              Only if FMU_MAX_OUTPUT_DERIVATIVE_ORDER > 0: the
 *                              order-th time derivative of output vr (order >= 1);
 *                              return false if it is not available.
 *
 * Caches: internal members declared with ModelTable.internal(cache=True) survive
 * fmi2Reset/fmi3Reset (every other member is zeroed and the variables take their
 * start values), so that a reset followed by the same set-up need not compute them
 * again. The model must key each cache on what it was computed from (the keys are
 * caches too) and check the keys before use, as it must anyway when a parameter
 * changes between two model_initialize calls. A deserialized state's caches are
 * zeroed (they came from outside): zero must mean "none yet".
 *
 * Input derivatives: if FMU_MAX_INPUT_DERIVATIVE_ORDER > 0, each continuous
 * Real input u has a member u_ders[FMU_MAX_INPUT_DERIVATIVE_ORDER] with
 * u_ders[k - 1] = d^k u / dt^k at the start of the current step.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include "config.h"

#define FMU_MSG_SIZE 512

bool model_check(const ModelData *m, char *msg);
bool model_initialize(ModelData *m, char *msg);
bool model_do_step(ModelData *m, double h, char *msg);
void model_update_outputs(ModelData *m);

/* Helper for messages: x with the fewest significant digits (at most 17) that read back as x, into buf,
 * which it returns; so a refused value is shown as it was given ("name = value: rule"). */
#define FMU_NUMBER_SIZE 32
const char *fmu_number(char buf[FMU_NUMBER_SIZE], double x);

#if FMU_N_STATES > 0
void model_derivatives(ModelData *m);

/* Helper for model_do_step: n >= 1 classical Runge-Kutta steps over [m->time,
 * m->time + h], calling model_derivatives at the stage times. */
void fmu_rk4(ModelData *m, double h, int n);
#endif

#if FMU_INPUT_EVENTS
void model_input_event(ModelData *m);
#endif

#if FMU_TIME_EVENTS
double model_event(ModelData *m, char *msg);
#endif

/* Helper: the instance is Model Exchange (its discrete changes belong at events), else Co-Simulation. */
bool fmu_model_exchange(const ModelData *m);

#if FMU_MAX_OUTPUT_DERIVATIVE_ORDER > 0
bool model_output_derivative(const ModelData *m, unsigned int vr, int order, double *value);
#endif

#endif /* FMU_MODEL_H */
