/* The planner FMU's motion block (motion.c): moves on command from the input `target`, each from a
 * ladder of designs baked in at export (motion_data.h), and the rule that keeps retuned parameters
 * from making the outputs jump. */
#ifndef MOTION_H
#define MOTION_H

#include "fmu_model.h"

/* the signals of a move, as planner.c orders them: f^(0..5), tip^(0..3), tip slope^(0..3) */
#define MOTION_SIGNALS 14

/* At leaving initialization: the parameters the outputs are made with, the block at rest. */
void motion_initialize(ModelData *m);
/* A processing instant at m->time (a Co-Simulation communication point, a Model Exchange event): a finished
 * move ends, a remembered target starts, the target is read. */
void motion_process(ModelData *m);
/* Between Model Exchange events: only the parameters the outputs are made with (the block changes at events). */
void motion_adopt(ModelData *m);
/* The time of the block's next change (a move or the scripted move starts or ends), INFINITY for none: Model
 * Exchange reports it as a time event. */
double motion_next_event(const ModelData *m);
/* A target refused since the last call, as one line in msg (FMU_MSG_SIZE); false if there is none. */
bool motion_refusal_message(ModelData *m, char *msg);
/* The signals of the motion block at m->time; false while the scripted move (the parameters) drives them. */
bool motion_signals(const ModelData *m, double out[MOTION_SIGNALS]);
/* A move of the block or the scripted move is in progress at m->time (output derivatives are zero at rest). */
bool motion_moving(const ModelData *m);
/* The no-jump rule for the parameters of the scripted move (called by model_check). */
bool motion_check(const ModelData *m, char *msg);

#endif /* MOTION_H */
