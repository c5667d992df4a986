/* n damped oscillators m x_i'' + c x_i' + k_i x_i = u: the toolkit's demo model
 * and the template for new ones. The contract is in fmu_model.h; the members
 * of ModelData come from oscillator_table() in oscillator.py. */
#include <limits.h>
#include <math.h>
#include <stdio.h>

#include "fmu_model.h"

/* RK4 is stable up to |lambda| dt = 2.78 on the imaginary axis; keep a margin. */
#define RK4_LIMIT 2.5

/* The force, interpolated to first order within a Co-Simulation step. */
static double force(const ModelData *m) {
    return m->forced ? m->u + m->u_ders[0] * (m->time - m->t_step) : 0.0;
}

/* An upper bound of the eigenvalue magnitudes, c/m + sqrt(max k / m). */
static double largest_rate(const ModelData *m) {
    double k_max = 0.0;
    for (int i = 0; i < N_k; i++)
        if (m->k[i] > k_max) k_max = m->k[i];
    return m->c / m->m + sqrt(k_max / m->m);
}

bool model_check(const ModelData *m, char *msg) {
    char x[FMU_NUMBER_SIZE];
    if (!(m->m > 0.0)) {  /* min = 0 in the table is inclusive */
        snprintf(msg, FMU_MSG_SIZE, "m = %s: the mass m must be > 0", fmu_number(x, m->m));
        return false;
    }
    if (!(m->dt_max > 0.0)) {
        snprintf(msg, FMU_MSG_SIZE, "dt_max = %s: must be > 0", fmu_number(x, m->dt_max));
        return false;
    }
    if (largest_rate(m) * m->dt_max > RK4_LIMIT) {
        snprintf(msg, FMU_MSG_SIZE, "RK4 would be unstable: (c/m + sqrt(max k/m)) * dt_max = %g > %g",
                 largest_rate(m) * m->dt_max, RK4_LIMIT);
        return false;
    }
    return true;
}

bool model_initialize(ModelData *m, char *msg) {
    (void)msg;
    for (int i = 0; i < N_k; i++) m->omega[i] = sqrt(m->k[i] / m->m);
    m->t_step = m->time;
    return true;
}

void model_derivatives(ModelData *m) {
    const double f = force(m);
    for (int i = 0; i < N_k; i++) {
        m->der_x[i] = m->v[i];
        m->der_v[i] = (f - m->c * m->v[i] - m->k[i] * m->x[i]) / m->m;
    }
}

void model_update_outputs(ModelData *m) {
    m->energy = 0.0;
    for (int i = 0; i < N_k; i++)
        m->energy += 0.5 * m->m * m->v[i] * m->v[i] + 0.5 * m->k[i] * m->x[i] * m->x[i];
}

bool model_do_step(ModelData *m, double h, char *msg) {
    const double n = ceil(h / m->dt_max - 1e-9);  /* h = 10 dt_max must not give 11 */
    if (n > INT_MAX - m->substeps) {
        snprintf(msg, FMU_MSG_SIZE, "a step of %g s needs %g RK4 sub-steps of dt_max = %g", h, n, m->dt_max);
        return false;
    }
    m->t_step = m->time;
    if (n > 0) fmu_rk4(m, h, (int)n);
    m->substeps += (int)n;
    return true;
}

bool model_output_derivative(const ModelData *m, unsigned int vr, int order, double *value) {
    if (vr >= vr_x && vr < vr_x + N_x) {
        const int i = (int)(vr - vr_x);
        *value = order == 1 ? m->v[i] : m->der_v[i];
        return true;
    }
    if (vr >= vr_v && vr < vr_v + N_v) {
        const int i = (int)(vr - vr_v);
        const double df = m->forced ? m->u_ders[0] : 0.0;
        *value = order == 1 ? m->der_v[i] : (df - m->c * m->der_v[i] - m->k[i] * m->v[i]) / m->m;
        return true;
    }
    if (vr == vr_energy && order == 1) {  /* power of the force minus damping losses */
        const double f = force(m);
        *value = 0.0;
        for (int i = 0; i < N_k; i++) *value += m->v[i] * (f - m->c * m->v[i]);
        return true;
    }
    return false;
}
