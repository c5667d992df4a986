/* The planner FMU's model: the motion plan of fmu_planner.planner, evaluated
 * in C at the FMU's time t,
 *
 *   p = p0(t') psi(tau) + pT(T - t') psi(1 - tau),   t' = T tau,  tau = clamp(t - t_start, 0, T) / T,
 *   f^(k) = T^-k sum_l c_l T^-2l d^(2l+k)p/dtau^(2l+k),   likewise the tip and its slope.
 *
 * The contract is in fmu_model.h; the members of ModelData come from
 * planner_table() in fmu_planner/fmu/export.py, the plan's numbers (N, the
 * c_l, non-rest start or end pieces, the box of T and s) from the generated
 * plan_data.h.
 *
 * Two evaluations of the same signals (f, f', ..., f^(2 + max order), the tip
 * and the tip slope with their derivatives), as functions of tau only:
 * - direct: the series above at one point (Gevrey-step derivatives by
 *   Taylor-mode recurrences, a quadrature for psi itself), ~25k instructions;
 * - table: a piecewise Chebyshev interpolant of every signal on (0, 1), built
 *   from the direct evaluation when the plan changes (T, s, p_start, p_end)
 *   and accepted piece by piece only where it agrees with the direct
 *   evaluation at extra points (the piece ends among them) to 1e-14 of the
 *   signal's largest value (or a few ulps of the series' term sizes where the
 *   series cancels); one step is a search and one Clenshaw sum per signal.
 *   At tau <= 0 and tau >= 1 (outputs held) the direct values are stored.
 * If a table cannot be built within its capacity the direct evaluation is used.
 * Compiled with -DPLANNER_DIRECT, the FMU always uses the direct evaluation
 * (the benchmarks' and tests' reference). Outputs are functions of time only,
 * so a step does nothing: the shared layer moves the time and the outputs are
 * evaluated when read. */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_model.h"
#include "gevrey.h"
#include "motion.h"

typedef struct {
    double mantissa;  /* c = mantissa * 2^exponent: c_l T^-2l cannot under- or overflow early */
    int exponent;
} PlanCoefficient;

typedef struct {
    double a_re, a_im;            /* term Re(a t^n e^(lambda t)) of an exponential polynomial */
    int n;
    double lambda_re, lambda_im;
} PlanTerm;

#include "plan_data.h"

#define N_TERMS (PLAN_N + 1)
/* d^n p/dtau^n for n up to that of the highest output derivative, f_ddot's: f^(2 + max order) */
#define N_ORDERS (2 * PLAN_N + 3 + FMU_MAX_OUTPUT_DERIVATIVE_ORDER)
#define N_F_DERS (3 + FMU_MAX_OUTPUT_DERIVATIVE_ORDER)
#define N_TIP_DERS (1 + FMU_MAX_OUTPUT_DERIVATIVE_ORDER)
/* the signals, in this order: f^(0..N_F_DERS-1), tip^(0..), tip slope^(0..) */
#define N_SIGNALS (N_F_DERS + 2 * N_TIP_DERS)
typedef char motion_signals_match[N_SIGNALS == MOTION_SIGNALS ? 1 : -1];
#define N_CHECK_POINTS 121    /* uniform part of the convergence check's points */
#define CONVERGENCE_TOL 1e-3  /* estimated remainder / max|f| that counts as not converged */
#define CAPACITY ((int)(sizeof ((ModelData *)0)->step_ends / sizeof(double)))

/* the table: pieces of PLAN_TABLE_ORDER Chebyshev coefficients per signal */
#define TAB_ORDER PLAN_TABLE_ORDER
#define TAB_CAPACITY ((int)(sizeof ((ModelData *)0)->tab_edges / sizeof(double)) - 1)
#define TAB_INITIAL 8         /* uniform pieces the subdivision starts from */
/* of each signal's largest sampled |value|: the first that the subdivision reaches within the capacity.
 * Where the series cancels or s is small, the direct evaluation itself jumps by ~1e-14 of a signal's
 * largest value where its internal scaling switches (the Gevrey recurrences' step 2^-m, the quadrature
 * panels), and no interpolant can follow that closer than the jumps. Near the edges of the box of T and
 * s (the shortest T with s near 2, or near s_min) the jumps exceed 1e-13 and the FMU evaluates the
 * series at every step (tests/test_planner_fmu.py lists where). */
#define TAB_TOLERANCES {1e-14, 1e-13}
#define TAB_NOISE 32.0        /* ... or this many ulps of its largest sum of |terms| */
#define TAB_MIN_WIDTH 1e-10   /* a narrower piece means the table is given up (direct evaluation) */
#define TAB_STACK 96          /* pending pieces: TAB_INITIAL + depth of the subdivision */
#define PI 3.14159265358979323846
#ifdef PLANNER_DIRECT
#define DIRECT_ONLY 1  /* the reference build: no table, every output from the series */
#else
#define DIRECT_ONLY 0
#endif

/* the table's arrays must hold the pieces the export declared */
typedef char tab_coef_matches_edges[sizeof ((ModelData *)0)->tab_coef ==
                                    sizeof(double) * TAB_CAPACITY * TAB_ORDER * N_SIGNALS ? 1 : -1];

/* What the signals depend on, pointing at tables built for T and s. */
typedef struct {
    double T, p_start, p_end;
    const double *c_input, *c_tip, *c_slope;  /* c_l T^-2l */
    GevreyStep g;
} Plan;

/* ---- the tables that depend on tunable parameters ------------------------ */

static void scale_coefficients(const PlanCoefficient c[N_TERMS], double T, double out[N_TERMS]) {
    int e_T;
    const double T_m = frexp(T, &e_T);
    for (int l = 0; l < N_TERMS; l++)
        out[l] = ldexp(c[l].mantissa * pow(T_m, -2.0 * l), c[l].exponent - 2 * l * e_T);
}

static double p_start_of(const ModelData *m) {
#if PLAN_START_REST
    return m->p_start;
#else
    (void)m;
    return 0.0;
#endif
}

static double p_end_of(const ModelData *m) {
#if PLAN_END_REST
    return m->p_end;
#else
    (void)m;
    return 0.0;
#endif
}

/* ---- the flat output ------------------------------------------------------ */

#if !PLAN_START_REST || !PLAN_END_REST
/* q^(k)(t), k < N_ORDERS, of Re sum a t^n e^(lambda t) (as ExponentialPolynomial.derivatives). */
static void source_derivatives(const PlanTerm *terms, int n_terms, double t, double q[N_ORDERS]) {
    for (int k = 0; k < N_ORDERS; k++) q[k] = 0.0;
    for (int j = 0; j < n_terms; j++) {
        const PlanTerm *p = &terms[j];
        const double scale = exp(p->lambda_re * t);
        const double e_re = scale * cos(p->lambda_im * t), e_im = scale * sin(p->lambda_im * t);
        const double a_re = p->a_re * e_re - p->a_im * e_im, a_im = p->a_re * e_im + p->a_im * e_re;
        double lam_re[N_ORDERS], lam_im[N_ORDERS], powers[N_ORDERS];  /* lambda^k, t^(n-i) */
        lam_re[0] = 1.0;
        lam_im[0] = 0.0;
        for (int k = 1; k < N_ORDERS; k++) {
            lam_re[k] = lam_re[k - 1] * p->lambda_re - lam_im[k - 1] * p->lambda_im;
            lam_im[k] = lam_re[k - 1] * p->lambda_im + lam_im[k - 1] * p->lambda_re;
        }
        for (int i = 0; i <= p->n && i < N_ORDERS; i++) powers[i] = pow(t, p->n - i);
        for (int k = 0; k < N_ORDERS; k++) {
            /* d^k [t^n e^(lambda t)] = e^(lambda t) sum_i C(k,i) n!/(n-i)! t^(n-i) lambda^(k-i) */
            double acc_re = 0.0, acc_im = 0.0, binom = 1.0, perm = 1.0;
            for (int i = 0; i <= k && i <= p->n; i++) {
                double x;
                if (i > 0) {
                    binom = binom * (k - i + 1) / i;
                    perm *= p->n - i + 1;
                }
                x = binom * perm * powers[i];
                acc_re += x * lam_re[k - i];
                acc_im += x * lam_im[k - i];
            }
            q[k] += a_re * acc_re - a_im * acc_im;
        }
    }
}

/* out += d^n/dtau^n [q(t_arg(tau)) step(tau)] with t_arg = T tau (sign 1) or T (1 - tau) (sign -1). */
static void add_leibniz(const PlanTerm *terms, int n_terms, double t_arg, double T, double sign,
                        const double step[N_ORDERS], double out[N_ORDERS]) {
    double q[N_ORDERS], binom[N_ORDERS], chain = 1.0;
    source_derivatives(terms, n_terms, t_arg, q);
    for (int k = 0; k < N_ORDERS; k++, chain *= sign * T) q[k] *= chain;  /* into tau: (sign T)^k */
    for (int n = 0; n < N_ORDERS; n++) {
        double sum = 0.0;
        binom[n] = 1.0;  /* row n of Pascal's triangle, updated in place */
        for (int i = n - 1; i > 0; i--) binom[i] += binom[i - 1];
        for (int i = 0; i <= n; i++) sum += binom[i] * q[i] * step[n - i];
        out[n] += sum;
    }
}
#endif

/* d^n p/dtau^n at tau, n < N_ORDERS. */
static void flat_output(const Plan *v, double tau, double P[N_ORDERS]) {
    double psi[N_ORDERS], psi_rev[N_ORDERS], work[N_ORDERS];
    gevrey_derivatives(&v->g, tau, N_ORDERS - 1, psi, work);
    /* psi(1 - tau) = 1 - psi(tau): its derivatives are -psi^(k) */
    psi_rev[0] = 1.0 - psi[0];
    for (int k = 1; k < N_ORDERS; k++) psi_rev[k] = -psi[k];
#if PLAN_START_REST
    for (int k = 0; k < N_ORDERS; k++) P[k] = v->p_start * psi[k];
#else
    for (int k = 0; k < N_ORDERS; k++) P[k] = 0.0;
    add_leibniz(PLAN_START_TERMS, PLAN_START_N_TERMS, tau * v->T, v->T, 1.0, psi, P);
#endif
#if PLAN_END_REST
    for (int k = 0; k < N_ORDERS; k++) P[k] += v->p_end * psi_rev[k];
#else
    add_leibniz(PLAN_END_TERMS, PLAN_END_N_TERMS, (1.0 - tau) * v->T, v->T, -1.0, psi_rev, P);
#endif
}

/* T^-k sum_l c_l d^(2l+k)p/dtau^(2l+k) (T_k = T^k): the k-th time derivative of a series;
 * *size (if not NULL) receives T^-k sum_l |c_l d^(2l+k)p/dtau^(2l+k)|, the scale of its rounding. */
static double series(const double c[N_TERMS], const double P[N_ORDERS], int k, double T_k, double *size) {
    double sum = 0.0, abs_sum = 0.0;
    for (int l = 0; l < N_TERMS; l++) {
        const double term = c[l] * P[2 * l + k];
        sum += term;
        abs_sum += fabs(term);
    }
    if (size) *size = abs_sum / T_k;
    return sum / T_k;
}

/* The signals at tau by the direct evaluation (sizes: see series; may be NULL); P: the flat output. */
static void direct(const Plan *v, double tau, double out[N_SIGNALS], double sizes[N_SIGNALS],
                   double P[N_ORDERS]) {
    double T_k[N_F_DERS];
    flat_output(v, tau, P);
    for (int k = 0; k < N_F_DERS; k++) {
        T_k[k] = pow(v->T, k);
        out[k] = series(v->c_input, P, k, T_k[k], sizes ? &sizes[k] : NULL);
    }
    for (int k = 0; k < N_TIP_DERS; k++) {
        out[N_F_DERS + k] = series(v->c_tip, P, k, T_k[k], sizes ? &sizes[N_F_DERS + k] : NULL);
        out[N_F_DERS + N_TIP_DERS + k] = series(v->c_slope, P, k, T_k[k],
                                                sizes ? &sizes[N_F_DERS + N_TIP_DERS + k] : NULL);
    }
}

static Plan plan_of(const ModelData *m) {
    Plan v;
    v.T = m->T;
    v.p_start = p_start_of(m);
    v.p_end = p_end_of(m);
    v.c_input = m->c_input;
    v.c_tip = m->c_tip;
    v.c_slope = m->c_slope;
    v.g = gevrey_step(m->s, m->step_ends, m->step_sums, m->step_n);
    return v;
}

/* ---- the table ------------------------------------------------------------- */

/* Chebyshev coefficients (TAB_ORDER per signal, interleaved by signal) of the values at the
 * points x_j = cos(pi (j + 1/2) / TAB_ORDER); cosines[i][j] = cos(pi i (j + 1/2) / TAB_ORDER). */
static void chebyshev_fit(const double values[TAB_ORDER][N_SIGNALS], const double cosines[TAB_ORDER][TAB_ORDER],
                          double coef[TAB_ORDER * N_SIGNALS]) {
    for (int i = 0; i < TAB_ORDER; i++) {
        const double scale = (i == 0 ? 1.0 : 2.0) / TAB_ORDER;
        for (int q = 0; q < N_SIGNALS; q++) {
            double sum = 0.0;
            for (int j = 0; j < TAB_ORDER; j++) sum += values[j][q] * cosines[i][j];
            coef[i * N_SIGNALS + q] = scale * sum;
        }
    }
}

/* out[q] = sum_i coef[i][q] T_i(x), by Clenshaw's recurrence, all signals at once. */
static void clenshaw(const double *coef, double x, double out[N_SIGNALS]) {
    double b1[N_SIGNALS], b2[N_SIGNALS];
    const double x2 = 2.0 * x;
    for (int q = 0; q < N_SIGNALS; q++) {
        b1[q] = coef[(TAB_ORDER - 1) * N_SIGNALS + q];
        b2[q] = 0.0;
    }
    for (int i = TAB_ORDER - 2; i >= 1; i--) {
        const double *c = coef + i * N_SIGNALS;
        for (int q = 0; q < N_SIGNALS; q++) {
            const double t = x2 * b1[q] - b2[q] + c[q];
            b2[q] = b1[q];
            b1[q] = t;
        }
    }
    for (int q = 0; q < N_SIGNALS; q++) out[q] = x * b1[q] - b2[q] + coef[q];
}

typedef struct {
    double a, b;
    int initial;  /* index of the initial piece whose samples are kept, or -1 */
} Pending;

/* Build the table of m's plan (the Gevrey tables and scaled coefficients are current). Returns the
 * number of pieces, or -1 if the tolerance rel_tol needs more than TAB_CAPACITY pieces or narrower than
 * TAB_MIN_WIDTH (then the direct evaluation is used). */
static int build_table(ModelData *m, double rel_tol) {
    static const double check_x[] = {-1.0, -0.38, 0.7, 1.0};  /* the ends, two points between nodes */
    const int n_check = (int)(sizeof check_x / sizeof check_x[0]);
    const Plan v = plan_of(m);
    double cosines[TAB_ORDER][TAB_ORDER], nodes[TAB_ORDER], largest[N_SIGNALS] = {0.0},
           sizes_max[N_SIGNALS] = {0.0};
    double initial[TAB_INITIAL][TAB_ORDER][N_SIGNALS];
    double P[N_ORDERS], sizes[N_SIGNALS];
    Pending stack[TAB_STACK];
    int n_stack = 0, n = 0;
    for (int i = 0; i < TAB_ORDER; i++) {
        nodes[i] = cos(PI * (i + 0.5) / TAB_ORDER);
        for (int j = 0; j < TAB_ORDER; j++) cosines[i][j] = cos(PI * i * (j + 0.5) / TAB_ORDER);
    }
    direct(&v, 0.0, m->tab_hold0, NULL, P);
    direct(&v, 1.0, m->tab_hold1, NULL, P);
    /* the initial pieces' samples first: they set the scale of each signal before any piece is judged */
    for (int p = 0; p < TAB_INITIAL; p++) {
        const double a = (double)p / TAB_INITIAL, b = (double)(p + 1) / TAB_INITIAL;
        for (int j = 0; j < TAB_ORDER; j++) {
            direct(&v, 0.5 * (a + b) + 0.5 * (b - a) * nodes[j], initial[p][j], sizes, P);
            for (int q = 0; q < N_SIGNALS; q++) {
                largest[q] = fmax(largest[q], fabs(initial[p][j][q]));
                sizes_max[q] = fmax(sizes_max[q], sizes[q]);
            }
        }
    }
    for (int p = TAB_INITIAL - 1; p >= 0; p--) {  /* popped left to right: pieces come out in order */
        stack[n_stack].a = (double)p / TAB_INITIAL;
        stack[n_stack].b = (double)(p + 1) / TAB_INITIAL;
        stack[n_stack++].initial = p;
    }
    while (n_stack > 0) {
        const Pending piece = stack[--n_stack];
        const double mid = 0.5 * (piece.a + piece.b), half = 0.5 * (piece.b - piece.a);
        double fresh[TAB_ORDER][N_SIGNALS], coef[TAB_ORDER * N_SIGNALS], tol[N_SIGNALS];
        const double (*values)[N_SIGNALS] = fresh;
        bool ok = true;
        if (piece.initial >= 0) {
            values = (const double (*)[N_SIGNALS])initial[piece.initial];
        } else {
            for (int j = 0; j < TAB_ORDER; j++) {
                direct(&v, mid + half * nodes[j], fresh[j], sizes, P);
                for (int q = 0; q < N_SIGNALS; q++) {
                    largest[q] = fmax(largest[q], fabs(fresh[j][q]));
                    sizes_max[q] = fmax(sizes_max[q], sizes[q]);
                }
            }
        }
        chebyshev_fit(values, (const double (*)[TAB_ORDER])cosines, coef);
        for (int q = 0; q < N_SIGNALS; q++) {
            tol[q] = fmax(rel_tol * largest[q], TAB_NOISE * DBL_EPSILON * sizes_max[q]);
            /* the last two coefficients: the interpolant has resolved the signal */
            ok = ok && fabs(coef[(TAB_ORDER - 1) * N_SIGNALS + q]) + fabs(coef[(TAB_ORDER - 2) * N_SIGNALS + q])
                       <= tol[q];
        }
        for (int c = 0; ok && c < n_check; c++) {  /* and it agrees with the direct evaluation */
            double want[N_SIGNALS], got[N_SIGNALS];
            const double tau = c == 0 ? piece.a : c == n_check - 1 ? piece.b : mid + half * check_x[c];
            direct(&v, tau, want, NULL, P);
            clenshaw(coef, check_x[c], got);
            for (int q = 0; q < N_SIGNALS; q++) ok = ok && fabs(got[q] - want[q]) <= tol[q];
        }
        if (ok) {
            if (n >= TAB_CAPACITY) return -1;
            m->tab_edges[n] = piece.a;
            memcpy(&m->tab_coef[n * TAB_ORDER * N_SIGNALS], coef, sizeof coef);
            n++;
            continue;
        }
        if (half < 0.5 * TAB_MIN_WIDTH || n_stack + 2 > TAB_STACK) return -1;
        stack[n_stack].a = mid;  /* right half below the left: the left is popped first */
        stack[n_stack].b = piece.b;
        stack[n_stack++].initial = -1;
        stack[n_stack].a = piece.a;
        stack[n_stack].b = mid;
        stack[n_stack++].initial = -1;
    }
    m->tab_edges[n] = 1.0;
    return n;
}

/* The signals at tau from the table: the stored direct values at the ends, else the piece's Clenshaw sum. */
static void table_signals(const ModelData *m, double tau, double out[N_SIGNALS]) {
    int lo = 0, hi = m->tab_n - 1;
    double a, b;
    if (!(tau > 0.0)) {
        memcpy(out, m->tab_hold0, sizeof m->tab_hold0);
        return;
    }
    if (!(tau < 1.0)) {
        memcpy(out, m->tab_hold1, sizeof m->tab_hold1);
        return;
    }
    while (lo < hi) {  /* the last piece whose left edge is <= tau */
        const int mid = (lo + hi + 1) / 2;
        if (m->tab_edges[mid] <= tau) lo = mid;
        else hi = mid - 1;
    }
    a = m->tab_edges[lo];
    b = m->tab_edges[lo + 1];
    clenshaw(&m->tab_coef[lo * TAB_ORDER * N_SIGNALS], (2.0 * tau - a - b) / (b - a), out);
}

static bool converged(const Plan *v, double s, char *msg);

/* Rebuild what depends on s (Gevrey tables), T (scaled c_l) and the table of the whole plan if they
 * changed: model_initialize is not called again when a tunable parameter is set. */
static bool refresh(ModelData *m) {
    /* counts from an FMU state that this code did not write are rebuilt, never trusted as indices */
    if (m->step_n < 2 || m->step_n > CAPACITY) m->step_s = 0.0;
    if (m->tab_n < -1 || m->tab_n > TAB_CAPACITY) m->tab_n = 0;
    if (m->step_s != m->s) {
        m->step_s = 0.0;  /* invalid until built */
        m->tab_n = 0;
        m->step_n = gevrey_build(m->s, m->step_ends, m->step_sums, CAPACITY);
        if (m->step_n < 0) return false;
        m->step_s = m->s;
    }
    if (m->coef_T != m->T) {
        scale_coefficients(PLAN_INPUT, m->T, m->c_input);
        scale_coefficients(PLAN_TIP, m->T, m->c_tip);
        scale_coefficients(PLAN_TIP_SLOPE, m->T, m->c_slope);
        m->coef_T = m->T;
        m->tab_n = 0;
    }
    if (m->tab_n == 0 || m->tab_T != m->T || m->tab_s != m->s || m->tab_p_start != p_start_of(m) ||
        m->tab_p_end != p_end_of(m)) {
        static const double tolerances[] = TAB_TOLERANCES;
        m->tab_n = -1;
        m->tab_tol = 0.0;
        for (size_t i = 0; i < sizeof tolerances / sizeof tolerances[0] && m->tab_n < 0 && !DIRECT_ONLY; i++) {
            m->tab_n = build_table(m, tolerances[i]);
            m->tab_tol = tolerances[i];
        }
        m->tab_T = m->T;
        m->tab_s = m->s;
        m->tab_p_start = p_start_of(m);
        m->tab_p_end = p_end_of(m);
        {  /* model_check's verdict for these keys (about a fifth of this build's time), so that the check
            * of the same values after a reset, or after setting a parameter to its value, is free */
            char msg[FMU_MSG_SIZE];
            const Plan v = plan_of(m);
            m->tab_converged = converged(&v, m->s, msg);
        }
    }
    return true;
}

/* tau of time t; the Python planner clamps the same way, so outputs hold their end values. */
static double scaled_time(const ModelData *m, double t) {
    return fmin(fmax(t - m->t_start, 0.0), m->T) / m->T;
}

/* ---- the convergence check --------------------------------------------------- */

static bool all_finite(const double *x, int n) {
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i])) return false;
    return true;
}

/* Check point i: a coarse uniform grid, then the panel ends, level sets of the
 * Gevrey exponent, mirrored to (1/2, 1] too, so that the transition is
 * sampled however narrow it is (s near 1), not only where the grid falls. */
static double check_point(const GevreyStep *g, int i) {
    if (i < N_CHECK_POINTS) return (double)i / (N_CHECK_POINTS - 1);
    i -= N_CHECK_POINTS;
    return i < g->n_ends ? g->ends[i] : 1.0 - g->ends[i - g->n_ends];
}

/* Term sizes max|c_l p^(2l)| at the check points; the remainder after N is
 * estimated as a geometric tail from the ratio of the last two. */
static bool converged(const Plan *v, double s, char *msg) {
    double sizes[N_TERMS] = {0.0}, f_max = 0.0, remainder = 0.0;
    for (int i = 0; i < N_CHECK_POINTS + 2 * v->g.n_ends; i++) {
        double out[N_SIGNALS], P[N_ORDERS];
        direct(v, check_point(&v->g, i), out, NULL, P);
        if (!all_finite(out, N_SIGNALS)) {
            char Ts[FMU_NUMBER_SIZE], ss[FMU_NUMBER_SIZE];
            snprintf(msg, FMU_MSG_SIZE, "T = %s, s = %s: the series overflows, choose a longer T or a larger s",
                     fmu_number(Ts, v->T), fmu_number(ss, s));
            return false;
        }
        for (int l = 0; l < N_TERMS; l++) sizes[l] = fmax(sizes[l], fabs(v->c_input[l] * P[2 * l]));
        f_max = fmax(f_max, fabs(out[0]));
    }
#if PLAN_N > 0
    {
        const double ratio = sizes[PLAN_N - 1] > 0.0 ? sizes[PLAN_N] / sizes[PLAN_N - 1] : 0.0;
        remainder = ratio < 1.0 ? sizes[PLAN_N] * ratio / (1.0 - ratio) : HUGE_VAL;
    }
#endif
    if (remainder > CONVERGENCE_TOL * f_max) {
        char Ts[FMU_NUMBER_SIZE], ss[FMU_NUMBER_SIZE];
        snprintf(msg, FMU_MSG_SIZE, "T = %s, s = %s: the series of N = %d terms has not converged (estimated "
                 "remainder %.2g of max|f| = %.3g), choose a longer T or a larger s", fmu_number(Ts, v->T),
                 fmu_number(ss, s), PLAN_N, f_max > 0.0 ? remainder / f_max : remainder, f_max);
        return false;
    }
    return true;
}

/* ---- the model functions ---------------------------------------------------- */

bool model_check(const ModelData *m, char *msg) {
    double ends[CAPACITY], sums[CAPACITY], c_input[N_TERMS], c_tip[N_TERMS], c_slope[N_TERMS];
    const double *use_ends = ends, *use_sums = sums;
    Plan v;
    int n_ends;
    /* the box of (T, s) checked at export to converge everywhere (see export.py): also the declared
     * [min, max], so the shared layer refuses a value outside first; this covers FMU states too */
    if (!(m->T >= PLAN_T_MIN && m->T <= PLAN_T_MAX)) {
        char x[FMU_NUMBER_SIZE], lo[FMU_NUMBER_SIZE], slo[FMU_NUMBER_SIZE], shi[FMU_NUMBER_SIZE];
        snprintf(msg, FMU_MSG_SIZE, "the duration T = %s is outside [%s, %.17g] s, where the series of N = %d "
                 "terms converges for every s in [%s, %s]", fmu_number(x, m->T), fmu_number(lo, PLAN_T_MIN),
                 PLAN_T_MAX, PLAN_N, fmu_number(slo, PLAN_S_MIN), fmu_number(shi, PLAN_S_MAX));
        return false;
    }
    if (!(m->s >= PLAN_S_MIN && m->s <= PLAN_S_MAX)) {
        char x[FMU_NUMBER_SIZE], lo[FMU_NUMBER_SIZE], hi[FMU_NUMBER_SIZE], tlo[FMU_NUMBER_SIZE];
        snprintf(msg, FMU_MSG_SIZE, "the Gevrey order s = %s is outside [%s, %s], where the series of "
                 "N = %d terms converges for every T in [%s, %.17g] s", fmu_number(x, m->s),
                 fmu_number(lo, PLAN_S_MIN), fmu_number(hi, PLAN_S_MAX), PLAN_N, fmu_number(tlo, PLAN_T_MIN),
                 PLAN_T_MAX);
        return false;
    }
    if (!motion_check(m, msg)) return false;
    /* checked before for these values (the verdict is kept with the table, computed, never restored) */
    if (m->tab_converged && m->tab_n != 0 && m->tab_T == m->T && m->tab_s == m->s &&
        m->tab_p_start == p_start_of(m) && m->tab_p_end == p_end_of(m))
        return true;
    /* the tables for the new s and T in local arrays, without touching m (a safety net: the box was
     * checked at export on a grid, its corners included); Gevrey tables already built for this s are
     * used as they are */
    if (m->step_s == m->s && m->step_n >= 2 && m->step_n <= CAPACITY) {
        n_ends = m->step_n;
        use_ends = m->step_ends;
        use_sums = m->step_sums;
    } else {
        n_ends = gevrey_build(m->s, ends, sums, CAPACITY);
    }
    if (n_ends < 0) {
        snprintf(msg, FMU_MSG_SIZE, "s = %.17g: needs more than %d quadrature panels", m->s, CAPACITY);
        return false;
    }
    scale_coefficients(PLAN_INPUT, m->T, c_input);
    scale_coefficients(PLAN_TIP, m->T, c_tip);
    scale_coefficients(PLAN_TIP_SLOPE, m->T, c_slope);
    v.T = m->T;
    v.p_start = p_start_of(m);
    v.p_end = p_end_of(m);
    v.c_input = c_input;
    v.c_tip = c_tip;
    v.c_slope = c_slope;
    v.g = gevrey_step(m->s, use_ends, use_sums, n_ends);
    return converged(&v, m->s, msg);
}

bool model_initialize(ModelData *m, char *msg) {
    m->N = PLAN_N;
    motion_initialize(m);
    if (!refresh(m)) {
        snprintf(msg, FMU_MSG_SIZE, "s = %.17g: needs more than %d quadrature panels", m->s, CAPACITY);
        return false;
    }
    return true;
}

bool model_do_step(ModelData *m, double h, char *msg) {
    motion_process(m);  /* a communication point: moves on command start here */
    (void)h;
    motion_refusal_message(m, msg);  /* a refused target since the last step: the step is a warning */
    return true;
}

#if FMU_INPUT_EVENTS
void model_input_event(ModelData *m) { (void)m; }  /* the target is read by model_event, which follows */
#endif

#if FMU_TIME_EVENTS
/* Model Exchange: the motion block's processing instants are the events (a target set in Event Mode, or in
 * Continuous-Time Mode and then a step event, and its own time events at the start and end of each move). */
double model_event(ModelData *m, char *msg) {
    motion_process(m);
    motion_refusal_message(m, msg);  /* a refused target: the event update is a warning */
    return motion_next_event(m);
}
#endif

void model_update_outputs(ModelData *m) {
    double out[N_SIGNALS];
    const double tau = scaled_time(m, m->time);
    if (fmu_model_exchange(m)) motion_adopt(m);  /* the block changes at events only (model_event) */
    else motion_process(m);
    if (!refresh(m)) {  /* cannot happen: model_check accepted this s */
        m->f = m->f_dot = m->f_ddot = m->tip = m->tip_slope = NAN;
        return;
    }
    if (motion_signals(m, out)) {
        /* the motion block drives the outputs after the scripted move */
    } else if (m->tab_n > 0) {
        table_signals(m, tau, out);
    } else {
        double P[N_ORDERS];
        const Plan v = plan_of(m);
        direct(&v, tau, out, NULL, P);
    }
    memcpy(m->f_ders, out, sizeof m->f_ders);
    memcpy(m->tip_ders, out + N_F_DERS, sizeof m->tip_ders);
    memcpy(m->slope_ders, out + N_F_DERS + N_TIP_DERS, sizeof m->slope_ders);
    m->f = m->f_ders[0];
    m->f_dot = m->f_ders[1];
    m->f_ddot = m->f_ders[2];
    m->tip = m->tip_ders[0];
    m->tip_slope = m->slope_ders[0];
}

bool model_output_derivative(const ModelData *m, unsigned int vr, int order, double *value) {
    const double local = m->time - m->t_start;
    double d;
    switch (vr) {
    case vr_f: d = m->f_ders[order]; break;
    case vr_f_dot: d = m->f_ders[order + 1]; break;
    case vr_f_ddot: d = m->f_ders[order + 2]; break;
    case vr_tip: d = m->tip_ders[order]; break;
    case vr_tip_slope: d = m->slope_ders[order]; break;
    default: return false;
    }
    /* the derivatives of the outputs as they are: constant where they are held */
    if (m->mv_engaged) *value = m->mv_moving ? d : 0.0;
    else *value = local >= 0.0 && local < m->T ? d : 0.0;
    return true;
}
