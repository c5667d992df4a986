/* The cart's motion over a Co-Simulation step (see cart.h). The members cart_* of
 * ModelData come from plant_table() in plant/fmu/export.py. */
#include <float.h>
#include <math.h>
#include <stdio.h>

#include "cart.h"

#if FMU_MAX_INPUT_DERIVATIVE_ORDER != 3
#error "cart.c expects input derivatives up to order 3"
#endif

#define N_SAMPLES 4          /* the current f and cart_t/cart_f: a cubic */
#define VELOCITY 1           /* cart_live bits: the master sets f_dot ... */
#define ACCELERATION 2       /* ... f_ddot */
#define DISAGREEMENT 0.5     /* refused above this share of the magnitudes (cart.h) */
/* and only once the disagreement is this large (m and m/s): the start of a smooth move is noise */
static const double FLOOR[2] = {1e-6, 1e-4};
static const char *const NAME[2] = {"f_dot", "f_ddot"};

void cart_reset(ModelData *m) {
    m->cart_n = 0;
    m->cart_live = m->cart_given_live = 0;
    m->cart_left[0] = m->f;
    m->cart_left[1] = m->cart_left[2] = 0.0;  /* the start values: anything else was set */
    for (int v = 0; v < 2; v++) m->cart_error[v] = m->cart_scale[v] = 0.0;
}

double cart_at(const double c[CART_TERMS], int from, double tau) {
    double sum = 0.0;
    for (int k = CART_TERMS - 1; k >= from; k--) sum = c[k] + sum * tau / (k - from + 1);
    return sum;
}

/* Newton's divided differences a[j] = f[t_0..t_j] of n points, t[0] the newest. */
static void divided_differences(const double *t, const double *f, int n, double a[N_SAMPLES]) {
    for (int i = 0; i < n; i++) a[i] = f[i];
    for (int j = 1; j < n; j++)
        for (int i = n - 1; i >= j; i--) a[i] = (a[i] - a[i - 1]) / (t[i] - t[i - j]);
    for (int i = n; i < N_SAMPLES; i++) a[i] = 0.0;
}

/* A step start this close to the last one, relative to the spacing before, replaces it as a sample: the
 * differences of samples a rounding apart (a master's event iteration) would be noise. */
#define CROWDED 1e-3

static bool crowded(const ModelData *m) {
    return m->cart_n >= 2 && m->time - m->cart_t[0] < CROWDED * (m->cart_t[0] - m->cart_t[1]);
}

/* The samples, newest first: the current f and the previous step starts. */
static int samples(const ModelData *m, double t[N_SAMPLES], double f[N_SAMPLES]) {
    const int skip = crowded(m) ? 1 : 0, n = m->cart_n - skip < N_SAMPLES - 1 ? m->cart_n - skip : N_SAMPLES - 1;
    t[0] = m->time;
    f[0] = m->f;
    for (int i = 0; i < n; i++) {
        t[i + 1] = m->cart_t[i + skip];
        f[i + 1] = m->cart_f[i + skip];
    }
    return n + 1;
}

/* f', f'', f''' at the newest sample of the cubic through the samples (lower degree while fewer). */
static void sampled_derivatives(const double t[N_SAMPLES], const double f[N_SAMPLES], int n, double d[3]) {
    double a[N_SAMPLES];
    const double s1 = t[0] - t[1], s2 = t[0] - t[2];
    divided_differences(t, f, n, a);
    if (n < 2) {
        d[0] = d[1] = d[2] = 0.0;
        return;
    }
    d[0] = a[1] + (n > 2 ? a[2] * s1 + (n > 3 ? a[3] * s1 * s2 : 0.0) : 0.0);
    d[1] = n > 2 ? 2.0 * a[2] + (n > 3 ? 2.0 * a[3] * (s1 + s2) : 0.0) : 0.0;
    d[2] = 6.0 * a[3];
}

/* The quadratic's f', f'' at the middle of the newest three samples: the check's reference (centred,
 * so accurate to second order in the step). */
static void centred_derivatives(const double t[N_SAMPLES], const double f[N_SAMPLES], double d[2]) {
    double a[N_SAMPLES];
    divided_differences(t, f, 3, a);
    d[0] = a[1] + a[2] * (t[1] - t[0]);
    d[1] = 2.0 * a[2];
}

/* The master's f_dot, f_ddot are live once it set them to anything but what the FMU left. */
static void note_live(ModelData *m) {
    if (m->f_dot != m->cart_left[1]) m->cart_live |= VELOCITY;
    if (m->f_ddot != m->cart_left[2]) m->cart_live |= ACCELERATION;
}

/* Accumulate |sampled - given| at the middle sample for what the master gave there; false (with msg)
 * once it is clearly more than rounding and discretization (cart.h). */
static bool consistent(ModelData *m, const double t[N_SAMPLES], const double f[N_SAMPLES], int n, char *msg) {
    double d[2];
    if (n < N_SAMPLES) return true;  /* not with the first sample: FMPy's SSP master starts connections at 0 */
    centred_derivatives(t, f, d);
    /* what the rounding of f alone makes of the differences (tiny steps): not a disagreement */
    const double size = fmax(fmax(fabs(f[0]), fabs(f[1])), fabs(f[2])) * 16.0 * DBL_EPSILON;
    const double noise[2] = {size / (t[0] - t[2]), size / ((t[0] - t[1]) * (t[1] - t[2]))};
    for (int v = 0; v < 2; v++) {
        const double given = m->cart_given[v], width = t[0] - t[2];
        if (!(m->cart_given_live & (1 << v))) continue;
        m->cart_error[v] += width * fmax(fabs(d[v] - given) - noise[v], 0.0);
        m->cart_scale[v] += width * fmax(fabs(d[v]), fabs(given));
        if (m->cart_error[v] > DISAGREEMENT * m->cart_scale[v] && m->cart_error[v] > FLOOR[v]) {
            snprintf(msg, FMU_MSG_SIZE, "%s = %g at t = %g: disagrees with the samples of f (%g there; %.0f %% "
                     "since the start): set f alone, or f, f_dot and f_ddot of one trajectory", NAME[v], given,
                     t[1], d[v], 100.0 * m->cart_error[v] / m->cart_scale[v]);
            return false;
        }
    }
    return true;
}

/* Keep the newest N_SAMPLES step starts (one more than a cubic needs, for a crowded one), and what the
 * master gave at this one. */
static void remember(ModelData *m) {
    const bool replace = crowded(m);
    for (int i = N_SAMPLES - 1; i > 0 && !replace; i--) {
        m->cart_t[i] = m->cart_t[i - 1];
        m->cart_f[i] = m->cart_f[i - 1];
    }
    m->cart_t[0] = m->time;
    m->cart_f[0] = m->f;
    if (m->cart_n < N_SAMPLES && !replace) m->cart_n++;
    m->cart_given[0] = m->f_dot;
    m->cart_given[1] = m->f_ddot;
    m->cart_given_live = m->cart_live;
}

/* The first non-zero of the candidates for one order (an input derivative the master set), else 0. */
static double first_set(double a, double b, double c) { return a != 0.0 ? a : b != 0.0 ? b : c; }

bool cart_step_start(ModelData *m, double c[CART_TERMS], char *msg) {
    double t[N_SAMPLES], f[N_SAMPLES], d[3];
    const int n = samples(m, t, f);
    note_live(m);
    if (!consistent(m, t, f, n, msg)) return false;
    sampled_derivatives(t, f, n, d);
    /* samples only once they say more than the value at hand (which may be a master's that happened to
     * equal the FMU's extrapolation): the cubic for f', at least the quadratic for f'' */
    if (n < N_SAMPLES) d[0] = m->f_dot;
    if (n < 3) d[1] = m->f_ddot;
    c[0] = m->f;
    c[1] = m->cart_live & VELOCITY ? m->f_dot : m->f_ders[0] != 0.0 ? m->f_ders[0] : d[0];
    const bool sampled = !(m->cart_live & ACCELERATION) && m->f_dot_ders[0] == 0.0 && m->f_ders[1] == 0.0;
    c[2] = m->cart_live & ACCELERATION ? m->f_ddot : first_set(m->f_dot_ders[0], m->f_ders[1], d[1]);
    for (int k = 3; k < CART_TERMS; k++) {  /* an order carried by several inputs: f_ddot's, f_dot's, f's */
        const double from_ddot = m->f_ddot_ders[k - 3];
        const double from_dot = k - 2 < FMU_MAX_INPUT_DERIVATIVE_ORDER ? m->f_dot_ders[k - 2] : 0.0;
        const double from_f = k - 1 < FMU_MAX_INPUT_DERIVATIVE_ORDER ? m->f_ders[k - 1] : 0.0;
        c[k] = first_set(from_ddot, from_dot, from_f);
    }
    if (sampled && c[3] == 0.0) c[3] = d[2];  /* the acceleration from the samples: their slope too */
    remember(m);
    return true;
}

void cart_step_end(ModelData *m, const double c[CART_TERMS], double step) {
    m->f = m->cart_left[0] = cart_at(c, 0, step);
    m->f_dot = m->cart_left[1] = cart_at(c, 1, step);
    m->f_ddot = m->cart_left[2] = cart_at(c, 2, step);
}
