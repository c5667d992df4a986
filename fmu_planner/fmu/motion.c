/* The motion block of the planner FMU (see motion.h and fmu_planner/moves.py, the Python reference).
 *
 * A move from a to a + d with the design of rung k (a plan from 0 to D_k >= |d|, within every baked-in
 * limit) is q(t) = a q_rest + d U_k(t - t0): every signal is linear in the flat output, so the peaks of
 * every limited quantity are |d| / D_k of the design's. U_k is a piecewise Chebyshev table made at
 * export from the design's direct series and checked against it (superposition.StepTable), so starting
 * a move is a search of the ladder and a step one Clenshaw sum per signal.
 *
 * Rules at each processing instant (Co-Simulation: the start of every step and every evaluation after it;
 * Model Exchange: every event, the block's own time events at the start and end of each move included):
 * 1. a move whose time is up ends; 2. at rest, the remembered target starts now; 3. a target that
 * differs from the last one read is checked (inside the stroke, its excursion too): refused and counted,
 * or started now at rest, or remembered during a move (the latest wins). Every design starts and ends
 * with all derivatives zero, so f, f', f'' and the tip are continuous at every boundary. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "motion.h"

typedef struct {
    double distance, T;    /* the design's distance D_k and duration */
    double e_lo, e_hi;     /* min and max of f / D_k over the move: the excursion beyond the ends */
    int n;                 /* pieces of the table */
    const double *starts, *widths, *coef;  /* coef[piece][degree][signal] */
} MotionRung;

#include "motion_data.h"

/* A target this close to the position (relative to the stroke width) is where the axis is: no move (a master's
 * interpolation returns 0.1 as 0.09999999999999999, which would otherwise start a full-length move). As
 * fmu_planner.moves.RESOLUTION. */
#define MOTION_RESOLUTION 1e-12

/* Time t has come at `now`: within 1e-9 of t (relative, at least 1e-9 s), as importers merge a time event
 * with a communication point that close (FMPy: math.isclose); fmu_planner.moves.reached is the same test.
 * Two statements: no fused multiply-add, so that it is bit for bit the Python one. */
static bool reached(double now, double t) {
    const double slack = 1e-9 * fmax(1.0, fabs(t));
    return now >= t - slack;
}

#if MOTION_RUNGS > 0
/* The first rung whose distance covers |d| (the ladder's T grows with the distance). */
static int rung_of(double d) {
    const double a = fabs(d);
    for (int k = 0; k < MOTION_RUNGS; k++)
        if (a <= MOTION_LADDER[k].distance * (1.0 + 1e-12)) return k;
    return MOTION_RUNGS - 1;
}

/* U of a rung at local time x in [0, T): the piece's Chebyshev sum for every signal (Clenshaw). */
static void rung_signals(const MotionRung *r, double x, double out[MOTION_SIGNALS]) {
    int lo = 0, hi = r->n - 1;
    double b1[MOTION_SIGNALS] = {0.0}, b2[MOTION_SIGNALS] = {0.0}, u, u2;
    const double *c;
    while (lo < hi) {  /* the last piece starting at or before x */
        const int mid = (lo + hi + 1) / 2;
        if (r->starts[mid] <= x) lo = mid;
        else hi = mid - 1;
    }
    u = 2.0 * (x - r->starts[lo]) / r->widths[lo] - 1.0;
    u2 = 2.0 * u;
    c = r->coef + (size_t)lo * MOTION_DEGREE * MOTION_SIGNALS;
    for (int k = MOTION_DEGREE - 1; k > 0; k--)
        for (int q = 0; q < MOTION_SIGNALS; q++) {
            const double t = c[k * MOTION_SIGNALS + q] + u2 * b1[q] - b2[q];
            b2[q] = b1[q];
            b1[q] = t;
        }
    for (int q = 0; q < MOTION_SIGNALS; q++) out[q] = c[q] + u * b1[q] - b2[q];
}
#endif

/* The scripted move (the parameters): void when it goes nowhere; the block takes over after it. */
static bool scripted_void(const ModelData *m) {
#if MOTION_RUNGS > 0
    return m->p_end == m->p_start;
#else
    (void)m;
    return false;
#endif
}

#if MOTION_RUNGS > 0
static double scripted_end(const ModelData *m) {
    return m->t_start + (scripted_void(m) ? 0.0 : m->T);
}
#endif

/* The scripted move's parameters the outputs are now made with (model_check refused any change that would
 * make them jump). */
static void adopt_parameters(ModelData *m) {
    m->run_T = m->T;
    m->run_s = m->s;
    m->run_t_start = m->t_start;
#if MOTION_END_REST
    m->run_p_end = m->p_end;
#endif
}

void motion_initialize(ModelData *m) {
    m->run_on = 1;
    adopt_parameters(m);
    m->mv_engaged = m->mv_moving = m->mv_has_pending = m->mv_count = m->mv_scheduled = 0;
#if MOTION_RUNGS > 0
    m->mv_last = m->target;
    motion_constants(m);  /* the read-only values of what the block was checked against */
    m->move = 0;
    m->moving = false;
    m->refused = 0;
#endif
}

#if MOTION_RUNGS > 0
/* Why a target cannot be moved to (an index into REFUSALS, kept in ModelData as a number: FMU states are data) */
enum { ACCEPTED, NOT_FINITE, OUTSIDE, LEAVES };
static const char *const REFUSALS[] = {"", "is not finite", "is outside the stroke", "would move the axis out of the stroke"};

/* Why a target cannot be moved to from `from`, or ACCEPTED. */
static int refusal(double target, double from) {
    const MotionRung *r;
    double d, a, b;
    if (!isfinite(target)) return NOT_FINITE;
    if (!(target >= MOTION_STROKE_MIN && target <= MOTION_STROKE_MAX)) return OUTSIDE;
    d = target - from;
    r = &MOTION_LADDER[rung_of(d)];
    a = from + d * r->e_lo;
    b = from + d * r->e_hi;
    if (fmin(a, b) < MOTION_STROKE_MIN || fmax(a, b) > MOTION_STROKE_MAX) return LEAVES;
    return ACCEPTED;
}

static void start_move(ModelData *m, double target) {
    const double d = target - m->mv_pos;
    if (fabs(d) <= MOTION_RESOLUTION * (MOTION_STROKE_MAX - MOTION_STROKE_MIN)) return;  /* already there */
    m->mv_moving = 1;
    m->mv_t0 = m->time;
    m->mv_from = m->mv_pos;
    m->mv_dist = d;
    m->mv_rung = rung_of(d);
    m->mv_count++;
}

/* A new target (the input's or a schedule entry's): refused, started now at rest, or remembered. */
static void command(ModelData *m, double target) {
    const double from = !m->mv_engaged ? m->p_end : m->mv_moving ? m->mv_from + m->mv_dist : m->mv_pos;
    const int why = refusal(target, from);
    if (why != ACCEPTED) {
        m->refused++;
        m->mv_refused_why = why;  /* reported by the next step (motion_refusal_message) */
        m->mv_refused_target = target;
        m->mv_refused_at = from;
    } else if (m->mv_engaged && !m->mv_moving && !m->mv_scheduled) {
        start_move(m, target);
    } else {
        m->mv_pending = target;
        m->mv_has_pending = 1;
    }
}

static void read_target(ModelData *m) {
    if (m->target == m->mv_last) return;
    m->mv_last = m->target;
    motion_constants(m);  /* the read-only values of what the block was checked against */
    command(m, m->target);
}

/* The schedule's entries that are due, in order ([[moves]], motion_data.h): at their time, or (no time) when
 * the axis is at rest after the entries before them. */
static void read_schedule(ModelData *m) {
#if MOTION_SCHEDULE_N > 0
    if (m->mv_next_entry < 0 || m->mv_next_entry > MOTION_SCHEDULE_N) m->mv_next_entry = MOTION_SCHEDULE_N;
    while (m->mv_next_entry < MOTION_SCHEDULE_N) {
        const int k = m->mv_next_entry;
        const bool due = MOTION_SCHEDULE_TIMED[k] ? reached(m->time, MOTION_SCHEDULE_AT[k])
                                                  : m->mv_engaged && !m->mv_moving && !m->mv_has_pending &&
                                                        !m->mv_scheduled;
        if (!due) break;
        m->mv_next_entry++;
        command(m, MOTION_SCHEDULE_TO[k]);
    }
#else
    (void)m;
#endif
}

/* The time of the schedule's next entry, INFINITY if it has none (or waits for rest). */
static double schedule_next(const ModelData *m) {
#if MOTION_SCHEDULE_N > 0
    const int k = m->mv_next_entry;
    return k >= 0 && k < MOTION_SCHEDULE_N && MOTION_SCHEDULE_TIMED[k] ? MOTION_SCHEDULE_AT[k] : INFINITY;
#else
    (void)m;
    return INFINITY;
#endif
}
#endif

#if MOTION_RUNGS > 0
/* The scripted move as a baked-in design (MOTION_SCRIPTED >= 0: a shaped or robust plan): the block drives the
 * outputs from the start, at rest at p_start, and makes the scripted move with that rung at t_start. */
static void scripted_by_rung(ModelData *m) {
    if (MOTION_SCRIPTED < 0) return;
    if (!m->mv_engaged) {
        m->mv_engaged = 1;
        m->mv_pos = m->p_start;
        m->mv_scheduled = m->p_end != m->p_start;
    }
    if (m->mv_scheduled && !m->mv_moving && reached(m->time, m->t_start)) {
        m->mv_scheduled = 0;
        start_move(m, m->p_end);
        /* the exported plan itself, unless p_end was retuned beyond its distance (then the ladder's rung) */
        if (fabs(m->mv_dist) <= MOTION_LADDER[MOTION_SCRIPTED].distance) m->mv_rung = MOTION_SCRIPTED;
        m->mv_t0 = m->t_start;
        m->mv_count--;  /* counted as the scripted move */
    }
}
#endif

void motion_process(ModelData *m) {
    adopt_parameters(m);
#if MOTION_RUNGS > 0
    scripted_by_rung(m);
    if (!m->mv_engaged && reached(m->time, scripted_end(m))) {
        m->mv_engaged = 1;
        m->mv_pos = m->p_end;
    }
    if (m->mv_engaged) {
        if (m->mv_moving && reached(m->time, m->mv_t0 + MOTION_LADDER[m->mv_rung].T)) {
            m->mv_pos = m->mv_from + m->mv_dist;
            m->mv_moving = 0;
        }
        if (!m->mv_moving && m->mv_has_pending && !m->mv_scheduled) {
            m->mv_has_pending = 0;
            start_move(m, m->mv_pending);
        }
    }
    read_target(m);
    read_schedule(m);
    m->move = m->mv_count + (scripted_void(m) || !reached(m->time, m->t_start) ? 0 : 1);
    m->moving = motion_moving(m);
#endif
}

void motion_adopt(ModelData *m) { adopt_parameters(m); }

double motion_next_event(const ModelData *m) {
#if MOTION_RUNGS > 0
    const double entry = schedule_next(m);
    if (m->mv_engaged) {
        const double end = m->mv_moving ? m->mv_t0 + MOTION_LADDER[m->mv_rung].T : INFINITY;
        /* a scheduled move: t_start not reached */
        return fmin(entry, m->mv_scheduled ? fmin(m->t_start, end) : end);
    }
    return fmin(entry, !reached(m->time, m->t_start)       ? m->t_start
                       : !reached(m->time, scripted_end(m)) ? scripted_end(m)
                                                            : INFINITY);
#else
    (void)m;
    return INFINITY;
#endif
}

bool motion_signals(const ModelData *m, double out[MOTION_SIGNALS]) {
#if MOTION_RUNGS > 0
    if (!m->mv_engaged) return false;
    if (!m->mv_moving) {
        for (int q = 0; q < MOTION_SIGNALS; q++) out[q] = m->mv_pos * MOTION_REST[q];
    } else {
        const MotionRung *r = &MOTION_LADDER[m->mv_rung];
        double u[MOTION_SIGNALS];
        rung_signals(r, fmin(fmax(m->time - m->mv_t0, 0.0), r->T), u);
        for (int q = 0; q < MOTION_SIGNALS; q++) out[q] = m->mv_from * MOTION_REST[q] + m->mv_dist * u[q];
    }
    return true;
#else
    (void)m;
    (void)out;
    return false;
#endif
}

bool motion_moving(const ModelData *m) {
    if (m->mv_engaged) return m->mv_moving != 0;
    return !scripted_void(m) && reached(m->time, m->t_start) && !reached(m->time, m->t_start + m->T);
}

bool motion_check(const ModelData *m, char *msg) {
    char a[FMU_NUMBER_SIZE], b[FMU_NUMBER_SIZE];
    bool changed = m->T != m->run_T || m->s != m->run_s || m->t_start != m->run_t_start;
#if MOTION_END_REST
    changed = changed || m->p_end != m->run_p_end;
#endif
    if (!m->run_on || !changed) return true;
    if (m->time >= m->run_t_start) {
        snprintf(msg, FMU_MSG_SIZE, "t = %s: the scripted move (T, s, t_start, p_end) started at t_start = %s and "
                 "cannot change any more (its outputs would jump); command further moves with the input target",
                 fmu_number(a, m->time), fmu_number(b, m->run_t_start));
        return false;
    }
    if (m->t_start < m->time) {
        snprintf(msg, FMU_MSG_SIZE, "t_start = %s: before the current time t = %s (the move would start in the "
                 "past and the outputs jump)", fmu_number(a, m->t_start), fmu_number(b, m->time));
        return false;
    }
    return true;
}

bool motion_refusal_message(ModelData *m, char *msg) {
#if MOTION_RUNGS > 0
    char target[FMU_NUMBER_SIZE], lo[FMU_NUMBER_SIZE], hi[FMU_NUMBER_SIZE], at[FMU_NUMBER_SIZE];
    const int why = m->mv_refused_why;
    if (why <= ACCEPTED || why > LEAVES) return false;
    m->mv_refused_why = ACCEPTED;
    snprintf(msg, FMU_MSG_SIZE, "target = %s %s [%s, %s] m: refused, the axis stays at %s m",
             fmu_number(target, m->mv_refused_target), REFUSALS[why], fmu_number(lo, MOTION_STROKE_MIN),
             fmu_number(hi, MOTION_STROKE_MAX), fmu_number(at, m->mv_refused_at));
    return true;
#else
    (void)m;
    (void)msg;
    return false;
#endif
}
