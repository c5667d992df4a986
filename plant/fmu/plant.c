/* The plant FMU's model: the finite-difference beam of plant/fd.py,
 *
 *   M q'' + K q = b0 f,   q = (slope, w_0, ..., w_{N-1}),   K = D^T W D,  b0 = -D^T W g,
 *
 * with the curvatures kappa = D q + g f (D upper triangular with two
 * superdiagonals), the diagonal M = diag(J, m + rho_0 h/2, rho_i h) (plus the attached
 * point masses attachment_m[k] on their nodes attachment_node[k], if the beam has any) and the
 * strain weights W = h EI_i (1/2 at both ends). With J = 0 the slope is
 * condensed, slope = (w_1 - w_0)/h, which makes kappa_0 = 0. An attachment with a rotary inertia
 * attachment_J[k] adds its slope theta_k to q (mass attachment_J[k]) and splits its node's curvature
 * into the one-sided ones of the two half cells (plant/fd.py's _split_rows): D is then no longer a band,
 * its rows are kept as (column, value) lists, and the modes take the dense Jacobi SVD.
 *
 * Model Exchange: the states are q and q' as they are; the derivatives are
 * M^-1 (-D^T W kappa), O(N) through the band.
 *
 * The modal plant (export option model_exchange="modal", config.h then has N_eta):
 * the lowest N_eta modes with modal damping zeta (parameter damping). In the cart
 * frame, a_k = eta_k / c (c = sqrt(M_total) MODAL_LENGTH) obeys
 *
 *   a_k'' + 2 zeta omega_k a_k' + omega_k^2 a_k = (gamma_k / c) f''.
 *
 * The states are e_k = a_k - (gamma_k / c) (f - f_ref) and e_k' = a_k' - (gamma_k / c)
 * (f' - v_ref), so that Model Exchange needs f alone (f_dot with damping):
 * e'' = -omega^2 a - 2 zeta omega a', e' = e_dot - (gamma_k / c) v_ref. The frame (f_ref, v_ref)
 * is the cart's position and velocity at the last input event (model_input_event), so the states
 * stay of the size of the vibration and of the cart's motion since then: CVode's relative
 * tolerance on an absolute state (the cart travel) would exceed the vibration itself.
 * O(N_eta) per derivative call; the modes left out enter quasi-statically (eta_k =
 * gamma_k f''/omega_k^2, the mode-acceleration method), so the outputs, rows on a
 * plus a constant times f'', keep the static response of all modes. Co-Simulation
 * propagates a exactly (the damped oscillator in the complex coordinate
 * Y = a' - lambda_- a, Y' = lambda_+ Y + load f''), so both interfaces are the same
 * truncated plant; with N_eta = all modes and zeta = 0 it is the full one.
 *
 * The cart inputs of a Co-Simulation step: cart.h.
 *
 * Co-Simulation: the exact modal propagation of plant/simulate.py. In the cart
 * frame, u = q - r f, every M-orthonormal mode (omega_k, phi_k) is an
 * oscillator eta_k'' + omega_k^2 eta_k = gamma_k f'', gamma = -Phi^T M r, and
 * z_k = omega_k eta_k + i eta_k' advances over a sub-step dt exactly as
 *
 *   z_k <- exp(-i omega_k dt) z_k + i gamma_k sum_p a_p dt^(p+1) phi_(p+1)(-i omega_k dt)
 *
 * for f'' = sum_p a_p s^p / p! on the sub-step (phi_p the phi-functions). f''
 * within a step is the Taylor polynomial of the cart at the step start (cart.h),
 * so there is no stability limit and no error beyond that of the input. The modes
 * come from the SVD of the band W^1/2 D M^-1/2 in O(N^2) (see band_svd.h; the
 * one-sided Jacobi SVD of jacobi_svd.h is the fallback) and are recomputed only
 * when the beam parameters change. Outputs are rows on the modal state, so a
 * step is O(N); the states are rebuilt from the modes (O(N^2)) only when read.
 *
 * The contract is in fmu_model.h; the members of ModelData come from
 * plant_table() in plant/fmu/export.py. */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmu_model.h"
#include "band_svd.h"
#include "jacobi_svd.h"
#include "cart.h"

/* Sub-steps one Co-Simulation doStep may take (documented with the parameter dt). */
#define MAX_SUBSTEPS 1000000

#define N_INTERVALS N_deflection_start  /* nodes x_i = i h, i = 0..N; w_N = f is the clamp */
#ifdef N_attachment_m
#define N_ATTACH N_attachment_m     /* the [[beam.mass]] slots */
#else
#define N_ATTACH 0
#endif
/* q = (slope, w_0..w_{N-1}, theta_1..theta_A): theta_k the slope at attachment k (a coordinate only where it
 * carries a rotary inertia, see slot_active) */
#define N_COORDS (N_INTERVALS + 1 + N_ATTACH)
#define THETA(k) (N_INTERVALS + 1 + (k))  /* the coordinate (and the one-sided curvature row) of slot k */
#define ROW_TERMS 4                 /* entries of a curvature row: three nodes and a slope */
#define MAX_SWEEPS 60               /* the Jacobi SVD takes about 11 for N = 150 */
#define SERIES_LIMIT 1.0            /* phi-functions from their series below this omega dt */
#define SERIES_TERMS 20             /* 1/20! < 1e-18 */
/* rows of the mode shapes, padded to an even length (see physical_state) */
#define SHAPE_WIDTH ((int)(sizeof ((ModelData *)0)->shape[0] / sizeof(double)))

#if FMU_MAX_INPUT_DERIVATIVE_ORDER != 3
#error "plant.c expects input derivatives up to order 3 (f'' a cubic within a step)"
#endif

/* Below this share of the tip's translational inertia (m + rho_0 h/2) h^2, J is taken as 0: the slope's
 * own frequency would be out of reach of the mode solver (J = 1e-300 defeats it), and the difference to
 * the condensed beam is of that relative order. */
#define J_NEGLIGIBLE 1e-12

/* The tip's rotary inertia: J and the attachments' on node 0 (the tip). */
static double tip_J(const ModelData *m) {
    double J = m->J;
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++)
        if (m->attachment_node[k] == 0) J += m->attachment_J[k];
#endif
    return J;
}

/* With J = 0 the slope is not a degree of freedom (see above). */
static bool rotary(const ModelData *m) {
    const double h = m->L / N_INTERVALS;
    return tip_J(m) > J_NEGLIGIBLE * (m->m + m->rho[0] * h / 2.0) * h * h;
}

#if N_ATTACH > 0
/* The rotary inertia on the node of slot k (all the slots there), if k is the first slot on an interior node. */
static double slot_J(const ModelData *m, int k) {
    const int node = m->attachment_node[k];
    double J = 0.0;
    if (node <= 0) return 0.0;  /* the tip's: tip_J */
    for (int j = 0; j < N_ATTACH; j++) {
        if (m->attachment_node[j] != node) continue;
        if (j < k) return 0.0;  /* an earlier slot carries the node's inertia */
        J += m->attachment_J[j];
    }
    return J;
}

/* Slot k's slope theta_k is a coordinate (mass slot_J) when its inertia matters, as for the tip: plant/fd.py's
 * _split_rows, the node's curvature split into the one-sided ones of its two half cells. */
static bool slot_active(const ModelData *m, int k) {
    const double h = m->L / N_INTERVALS;
    const int node = m->attachment_node[k];
    double mass = node > 0 ? m->rho[node] * h : 0.0;
    for (int j = 0; j < N_ATTACH; j++)
        if (m->attachment_node[j] == node) mass += m->attachment_m[j];
    return slot_J(m, k) > J_NEGLIGIBLE * mass * h * h;
}
#endif

/* Coordinate j is a degree of freedom (the others: the condensed tip slope, slots without inertia). */
static bool active(const ModelData *m, int j) {
    if (j == 0) return rotary(m);
#if N_ATTACH > 0
    if (j > N_INTERVALS) return slot_active(m, j - N_INTERVALS - 1);
#endif
    return true;
}

/* The curvature row r on a coordinate vector (entries past the coordinates are the clamp's, u_N = 0). */
static double row_dot(const ModelData *m, int r, const double *vec) {
    double sum = 0.0;
    for (int c = 0; c < ROW_TERMS; c++) sum += m->dval[r][c] * vec[m->dcol[r * ROW_TERMS + c]];
    return sum;
}

/* ---- the finite-difference operators --------------------------------------- */

#ifndef N_eta  /* the physical states' operators */
/* kappa = D q + g f = D u from the cart-frame coordinates u = q - r f: u is
 * small where q is near f, so second differences of u keep their digits
 * (the clamp shear is a third difference). The clamp's u_N = 0 has no entry
 * in the rows (assemble drops it). */
static void curvatures(const ModelData *m, double kappa[N_COORDS]) {
    for (int i = 0; i < N_COORDS; i++) kappa[i] = row_dot(m, i, m->u);
    if (!rotary(m)) kappa[0] = 0.0;  /* exactly, not up to rounding */
}

/* q'' = M^-1 (-D^T W kappa); with J = 0 the condensed slope's (w_1'' - w_0'')/h, a slot without
 * inertia has no slope coordinate (0). */
static void accelerations(const ModelData *m, const double kappa[N_COORDS], double a[N_COORDS]) {
    double force[N_COORDS] = {0.0};
    for (int r = 0; r < N_COORDS; r++) {
        const double moment = m->weight[r] * kappa[r];
        for (int c = 0; c < ROW_TERMS; c++) force[m->dcol[r * ROW_TERMS + c]] -= m->dval[r][c] * moment;
    }
    for (int j = 0; j < N_COORDS; j++) a[j] = active(m, j) ? force[j] / m->mass[j] : 0.0;
    if (!rotary(m)) a[0] = (a[2] - a[1]) / m->h;
}
#endif

/* ---- the modes --------------------------------------------------------------- */

static bool same_beam(const ModelData *m) {
    if (!m->modes_valid || m->L != m->beam_L || m->m != m->beam_m || m->J != m->beam_J) return false;
    for (int i = 0; i < N_rho; i++)
        if (m->rho[i] != m->beam_rho[i] || m->EI[i] != m->beam_EI[i]) return false;
#ifdef N_attachment_m
    for (int k = 0; k < N_attachment_m; k++)
        if (m->attachment_m[k] != m->beam_attachment_m[k] || m->attachment_node[k] != m->beam_attachment_node[k]
            || m->attachment_J[k] != m->beam_attachment_J[k])
            return false;
#endif
    return true;
}

/* The column of node x_i's displacement, or CLAMP for the clamp's w_N = f (u_N = 0 in the cart frame). */
#define CLAMP (-1)
static int node_column(int i) { return i < N_INTERVALS ? i + 1 : CLAMP; }

/* Curvature row r: entries (column, value); those on the clamp have no column and are dropped. */
static void set_row(ModelData *m, int r, const int cols[ROW_TERMS], const double vals[ROW_TERMS]) {
    for (int c = 0; c < ROW_TERMS; c++) {
        const bool kept = vals[c] != 0.0 && cols[c] != CLAMP;
        m->dcol[r * ROW_TERMS + c] = kept ? cols[c] : r;
        m->dval[r][c] = kept ? vals[c] : 0.0;
    }
}

/* The operators of plant/fd.py for the current parameters. */
static void assemble(ModelData *m) {
    const double h = m->L / N_INTERVALS, h2 = h * h;
    m->h = h;
    m->mass[0] = rotary(m) ? tip_J(m) : 0.0;
    m->mass[1] = m->m + m->rho[0] * h / 2.0;
    for (int j = 2; j <= N_INTERVALS; j++) m->mass[j] = m->rho[j - 1] * h;
#if N_ATTACH > 0  /* the attached point masses, on their nodes (coordinate node + 1), and the slopes' inertias */
    for (int k = 0; k < N_ATTACH; k++) m->mass[m->attachment_node[k] + 1] += m->attachment_m[k];
    for (int k = 0; k < N_ATTACH; k++) m->mass[THETA(k)] = slot_active(m, k) ? slot_J(m, k) : 0.0;
#endif
    for (int i = 0; i <= N_INTERVALS; i++) {  /* w_{i-1} - 2 w_i + w_{i+1} at coordinates i, i + 1, i + 2 */
        const int cols[ROW_TERMS] = {i, node_column(i), node_column(i + 1), i};
        const double vals[ROW_TERMS] = {1.0 / h2, -2.0 / h2, 1.0 / h2, 0.0};
        m->weight[i] = h * m->EI[i] * (i == 0 || i == N_INTERVALS ? 0.5 : 1.0);
        set_row(m, i, cols, vals);
    }
    {
        const int tip[ROW_TERMS] = {0, 1, 2, 0}, clamp[ROW_TERMS] = {N_INTERVALS, 0, 0, 0};
        const double tip_v[ROW_TERMS] = {-2.0 / h, -2.0 / h2, 2.0 / h2, 0.0};  /* M_0 = 2 EI_0 (w_1 - w_0 - h slope) / h^2 */
        const double clamp_v[ROW_TERMS] = {2.0 / h2, 0.0, 0.0, 0.0};        /* M_N = 2 EI_N (w_{N-1} - f) / h^2 */
        set_row(m, 0, tip, tip_v);
        set_row(m, N_INTERVALS, clamp, clamp_v);
    }
#if N_ATTACH > 0
    /* plant/fd.py's _split_rows: kappa_- = 2 (w_{i-1} - w_i + h theta) / h^2 on the tip-side half cell,
     * kappa_+ = 2 (w_{i+1} - w_i - h theta) / h^2 on the clamp-side one, each weighted h/2 EI_i (the plant FMU's
     * EI_i is one value per node: plant/fmu/export.py refuses an inertia on a segment boundary) */
    for (int k = 0; k < N_ATTACH; k++) {
        const int i = m->attachment_node[k], t = THETA(k);
        const int none[ROW_TERMS] = {t, t, t, t};
        const double zero[ROW_TERMS] = {0.0, 0.0, 0.0, 0.0};
        set_row(m, t, none, zero);
        m->weight[t] = 0.0;
        if (!slot_active(m, k)) continue;
        {
            const int minus[ROW_TERMS] = {i, i + 1, t, t}, plus[ROW_TERMS] = {i + 1, node_column(i + 1), t, t};
            const double minus_v[ROW_TERMS] = {2.0 / h2, -2.0 / h2, 2.0 / h, 0.0};
            const double plus_v[ROW_TERMS] = {-2.0 / h2, 2.0 / h2, -2.0 / h, 0.0};
            set_row(m, i, minus, minus_v);
            set_row(m, t, plus, plus_v);
            m->weight[i] = m->weight[t] = 0.5 * h * m->EI[i];
        }
    }
#endif
}

/* What the outputs need (ROW_*): three coordinates and the curvatures kappa_{N-1}, kappa_N next to the
 * clamp, as rows on Re z: u_j = sum_k phi_k[j] Re z_k / omega_k. */
enum { ROW_SLOPE, ROW_W0, ROW_W1, ROW_KAPPA_BEFORE, ROW_KAPPA_AT, N_ROWS };

/* Row `row` of a coordinate vector (a mode shape). */
static double row_value(const ModelData *m, int row, const double *vec) {
    switch (row) {
    case ROW_SLOPE: return vec[0];
    case ROW_W0: return vec[1];
    case ROW_W1: return vec[2];
    case ROW_KAPPA_BEFORE: return row_dot(m, N_INTERVALS - 1, vec);
    default: return row_dot(m, N_INTERVALS, vec);
    }
}

static void output_rows(ModelData *m) {
    for (int r = 0; r < N_ROWS; r++)
        for (int k = 0; k < N_COORDS; k++)
            m->rows[r][k] = k < m->n_modes ? row_value(m, r, m->shape[k]) / m->freq[k] : 0.0;
    m->node_row_for = -1;
}

/* The Jacobi SVD of the dense n x n matrix a (column-major, consumed): the modes of a beam with slope
 * coordinates at attachments, and the fallback if band_svd fails its check. v as band_svd's (row k: the
 * vector of sigma[k], ascending). */
static bool jacobi_modes(int n, double *a, double *sigma, double *v, char *msg) {
    double *vt = calloc((size_t)n * n, sizeof *vt);
    int order[N_COORDS], sweeps;
    if (!vt) {
        snprintf(msg, FMU_MSG_SIZE, "out of memory for the %d x %d mode computation", n, n);
        return false;
    }
    sweeps = jacobi_svd(n, n, a, vt, sigma, MAX_SWEEPS);
    if (sweeps < 0) {
        free(vt);
        snprintf(msg, FMU_MSG_SIZE, "the Jacobi SVD of the %d x %d stiffness factor did not converge in %d "
                 "sweeps", n, n, MAX_SWEEPS);
        return false;
    }
    for (int k = 0; k < n; k++) {  /* insertion sort, ascending */
        int j = k;
        for (; j > 0 && sigma[order[j - 1]] > sigma[k]; j--) order[j] = order[j - 1];
        order[j] = k;
    }
    {
        double sorted[N_COORDS];
        for (int k = 0; k < n; k++) sorted[k] = sigma[order[k]];
        for (int k = 0; k < n; k++) sigma[k] = sorted[k];
    }
    for (int k = 0; k < n; k++)
        for (int j = 0; j < n; j++) v[(size_t)k * n + j] = vt[(size_t)order[k] * n + j];
    free(vt);
    return true;
}

/* B = W^1/2 D M^-1/2 on the active coordinates (col[p], p = 0..n-1; pos: their positions or -1) as a dense
 * column-major matrix: rows and columns alike, row j of D belongs to coordinate j. */
static double *dense_factor(const ModelData *m, int n, const int col[N_COORDS], const int pos[N_COORDS]) {
    double *a = calloc((size_t)n * n, sizeof *a);
    if (!a) return NULL;
    for (int p = 0; p < n; p++) {
        const int r = col[p];
        for (int c = 0; c < ROW_TERMS; c++) {
            const int q = pos[m->dcol[r * ROW_TERMS + c]];
            if (q >= 0 && m->dval[r][c] != 0.0)
                a[(size_t)q * n + p] += sqrt(m->weight[r]) * m->dval[r][c] / sqrt(m->mass[col[q]]);
        }
    }
    return a;
}

/* The modes of the band B (no slope coordinate at an attachment): band_svd, O(N^2), the Jacobi SVD as the
 * fallback. */
static bool band_modes(const ModelData *m, int n, int off, double *sigma, double *v, char *msg) {
    double *b = calloc((size_t)3 * n, sizeof *b), *a;
    int col[N_COORDS], pos[N_COORDS];
    bool ok;
    if (!b) {
        snprintf(msg, FMU_MSG_SIZE, "out of memory for the %d x %d mode computation", n, n);
        return false;
    }
    for (int i = off; i <= N_INTERVALS; i++)  /* row i has its entries at coordinates i, i + 1, i + 2 */
        for (int c = 0; c < ROW_TERMS; c++) {
            const int j = m->dcol[i * ROW_TERMS + c];
            if (m->dval[i][c] != 0.0 && j >= off && j - i >= 0 && j - i < 3)
                b[3 * (i - off) + j - i] += sqrt(m->weight[i]) * m->dval[i][c] / sqrt(m->mass[j]);
        }
    ok = band_svd(n, b, sigma, v) == 0;
    free(b);
    if (ok) return true;
    for (int j = 0; j < N_COORDS; j++) pos[j] = j >= off && j - off < n ? j - off : -1;
    for (int p = 0; p < n; p++) col[p] = p + off;
    a = dense_factor(m, n, col, pos);
    if (!a) {
        snprintf(msg, FMU_MSG_SIZE, "out of memory for the %d x %d mode computation", n, n);
        return false;
    }
    ok = jacobi_modes(n, a, sigma, v, msg);
    free(a);
    return ok;
}

/* (omega_k, phi_k) ascending from the SVD of B = W^1/2 D M^-1/2 on the active coordinates (from 1 if
 * the tip slope is condensed; an attachment's slope where it has inertia): B = U Sigma V^T gives
 * omega = sigma and phi = M^-1/2 V. Without attachment slopes B is upper triangular with two
 * superdiagonals (band_modes, O(N^2)); with them it is not, and the dense Jacobi SVD takes it, O(N^3). */
static bool compute_modes(ModelData *m, char *msg) {
    int col[N_COORDS], pos[N_COORDS], n = 0;
    double *v, sigma[N_COORDS];
    bool ok, banded = true;
    assemble(m);
    for (int j = 0; j < N_COORDS; j++) {
        pos[j] = active(m, j) ? n : -1;
        if (pos[j] >= 0) col[n++] = j;
        if (j > N_INTERVALS && pos[j] >= 0) banded = false;
    }
    v = calloc((size_t)n * n, sizeof *v);
    if (!v) {
        snprintf(msg, FMU_MSG_SIZE, "out of memory for the %d x %d mode computation", n, n);
        return false;
    }
    if (banded) {
        ok = band_modes(m, n, col[0], sigma, v, msg);
    } else {
        double *a = dense_factor(m, n, col, pos);
        ok = a && jacobi_modes(n, a, sigma, v, msg);
        if (!a) snprintf(msg, FMU_MSG_SIZE, "out of memory for the %d x %d mode computation", n, n);
        free(a);
    }
    if (!ok) {
        free(v);
        return false;
    }
    for (int k = 0; k < N_COORDS; k++) {
        double *phi = m->shape[k];
        m->freq[k] = k < n ? sigma[k] : 0.0;
        m->gamma[k] = 0.0;
        for (int j = 0; j < N_COORDS; j++)
            phi[j] = k < n && pos[j] >= 0 ? v[(size_t)k * n + pos[j]] / sqrt(m->mass[j]) : 0.0;
        if (!rotary(m)) phi[0] = (phi[2] - phi[1]) / m->h;  /* the condensed slope moves along */
        for (int j = 1; j <= N_INTERVALS; j++) m->gamma[k] -= phi[j] * m->mass[j];  /* r = 1 on the w_i */
    }
    free(v);
    m->n_modes = n;
    for (int k = 0; k < N_omega; k++) m->omega[k] = m->freq[k];
    m->beam_L = m->L;
    m->beam_m = m->m;
    m->beam_J = m->J;
    for (int i = 0; i < N_rho; i++) {
        m->beam_rho[i] = m->rho[i];
        m->beam_EI[i] = m->EI[i];
    }
#ifdef N_attachment_m
    for (int k = 0; k < N_attachment_m; k++) {
        m->beam_attachment_m[k] = m->attachment_m[k];
        m->beam_attachment_node[k] = m->attachment_node[k];
        m->beam_attachment_J[k] = m->attachment_J[k];
    }
#endif
    output_rows(m);
    m->table_dt = 0.0;  /* the step tables belong to the old frequencies */
    m->modes_valid = 1;
    return true;
}

/* z = omega Phi^T M u + i Phi^T M u' of the cart-frame state (u, u'). */
static void project(ModelData *m, const double u[N_COORDS], const double u_dot[N_COORDS]) {
    for (int k = 0; k < m->n_modes; k++) {
        double x = 0.0, y = 0.0;
        for (int j = 0; j < N_COORDS; j++) {
            x += m->shape[k][j] * m->mass[j] * u[j];
            y += m->shape[k][j] * m->mass[j] * u_dot[j];
        }
        m->z_re[k] = m->freq[k] * x;
        m->z_im[k] = y;
    }
}

#ifndef N_eta  /* the physical states */
/* u = Phi Re(z)/omega, u' = Phi Im(z), and the states q = u + r f, q' = u' + r f'
 * at the current inputs. This is the O(N^2) part of a step: two modes per pass,
 * local sums and rows of even length let gcc -O2 vectorize it, so that it runs
 * at the speed of reading the mode shapes. */
static void physical_state(ModelData *m) {
    double u[SHAPE_WIDTH] = {0.0}, u_dot[SHAPE_WIDTH] = {0.0};
    int k = 0;
    for (; k + 1 < m->n_modes; k += 2) {
        const double *p0 = m->shape[k], *p1 = m->shape[k + 1];
        const double x0 = m->z_re[k] / m->freq[k], x1 = m->z_re[k + 1] / m->freq[k + 1];
        const double y0 = m->z_im[k], y1 = m->z_im[k + 1];
        for (int j = 0; j < SHAPE_WIDTH; j++) {
            u[j] += p0[j] * x0 + p1[j] * x1;
            u_dot[j] += p0[j] * y0 + p1[j] * y1;
        }
    }
    for (; k < m->n_modes; k++) {
        const double *phi = m->shape[k], x = m->z_re[k] / m->freq[k], y = m->z_im[k];
        for (int j = 0; j < SHAPE_WIDTH; j++) {
            u[j] += phi[j] * x;
            u_dot[j] += phi[j] * y;
        }
    }
    for (int j = 0; j < N_COORDS; j++) {
        m->u[j] = u[j];
        m->u_dot[j] = u_dot[j];
    }
    m->slope = u[0];
    m->slope_dot = u_dot[0];
    for (int i = 0; i < N_INTERVALS; i++) {
        m->w[i] = u[i + 1] + m->f;
        m->w_dot[i] = u_dot[i + 1] + m->f_dot;
    }
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++) {  /* 0 for a slot without inertia (phi = 0 there) */
        m->attachment_slope[k] = u[THETA(k)];
        m->attachment_slope_dot[k] = u_dot[THETA(k)];
    }
#endif
}

/* u, u' of the states (Model Exchange, and Co-Simulation before the first step). */
static void cart_frame_state(ModelData *m) {
    m->u[0] = m->slope;
    m->u_dot[0] = m->slope_dot;
    for (int i = 0; i < N_INTERVALS; i++) {
        m->u[i + 1] = m->w[i] - m->f;
        m->u_dot[i + 1] = m->w_dot[i] - m->f_dot;
    }
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++) {  /* a slope has no rigid part (r = 0); none without inertia */
        const bool on = slot_active(m, k);
        m->u[THETA(k)] = on ? m->attachment_slope[k] : 0.0;
        m->u_dot[THETA(k)] = on ? m->attachment_slope_dot[k] : 0.0;
    }
#endif
}
#endif

/* ---- the step ------------------------------------------------------------------ */

/* The sub-steps of dt one doStep of `step` takes, or -1 (with msg) beyond MAX_SUBSTEPS: that bounds the work
 * of one call (about a second at most). */
static double substeps(const ModelData *m, double step, char *msg) {
    const double n = ceil(step / m->dt - 1e-9);  /* step = 10 dt must not give 11 */
    if (n > MAX_SUBSTEPS) {
        snprintf(msg, FMU_MSG_SIZE, "a step of %g s needs %g sub-steps of dt = %g s, more than the %d one doStep "
                 "may take: use shorter steps or a larger dt", step, n, m->dt, MAX_SUBSTEPS);
        return -1.0;
    }
    return n;
}

#ifndef N_eta
/* phi_p(-i theta), p = 0..4: phi_0 = e^(-i theta), phi_(p+1) = (phi_p - 1/p!) / (-i theta),
 * a recursion that cancels for small theta, where the series sum_j (-i theta)^j/(j+p)! is used. */
static void phi_functions(double theta, double re[5], double im[5]) {
    re[0] = cos(theta);
    im[0] = -sin(theta);
    if (theta < SERIES_LIMIT) {
        for (int p = 1; p < 5; p++) {
            double term = 1.0;  /* theta^j / (j + p)! */
            re[p] = im[p] = 0.0;
            for (int k = 1; k <= p; k++) term /= k;
            for (int j = 0; j < SERIES_TERMS; j++) {
                switch (j % 4) {  /* (-i)^j */
                case 0: re[p] += term; break;
                case 1: im[p] -= term; break;
                case 2: re[p] -= term; break;
                default: im[p] += term; break;
                }
                term *= theta / (j + p + 1);
            }
        }
    } else {
        double factorial = 1.0;  /* p! */
        for (int p = 0; p < 4; p++) {
            re[p + 1] = -im[p] / theta;
            im[p + 1] = (re[p] - 1.0 / factorial) / theta;
            factorial *= p + 1;
        }
    }
}

/* exp(-i omega dt) and the responses i gamma dt^(p+1) phi_(p+1) to s^p/p!, for one sub-step. */
static void step_tables(ModelData *m, double dt) {
    for (int k = 0; k < m->n_modes; k++) {
        double re[5], im[5], scale = m->gamma[k];
        phi_functions(m->freq[k] * dt, re, im);
        m->rotation[k][0] = re[0];
        m->rotation[k][1] = im[0];
        for (int p = 0; p < 4; p++) {
            scale *= dt;
            m->response_re[k][p] = -scale * im[p + 1];
            m->response_im[k][p] = scale * re[p + 1];
        }
    }
    m->table_dt = dt;
}
#endif

/* ---- the model functions ---------------------------------------------------------- */

static bool positive(const char *name, int index, double value, char *msg) {
    if (value > 0.0) return true;
    if (index > 0)
        snprintf(msg, FMU_MSG_SIZE, "%s[%d] = %g must be > 0", name, index, value);
    else
        snprintf(msg, FMU_MSG_SIZE, "%s = %g must be > 0", name, value);
    return false;
}

/* The mesh's own numbers (h, the node masses rho h, the stiffness EI / h^3) must be normal
 * doubles: a tiny positive rho or L passes "> 0" but makes the modes NaN or Inf. */
static bool normal_mesh(const ModelData *m, char *msg) {
    const double h = m->L / N_INTERVALS;
    if (!isnormal(h)) {
        snprintf(msg, FMU_MSG_SIZE, "L = %g gives a mesh spacing h = L/%d = %g that is not a normal number", m->L,
                 N_INTERVALS, h);
        return false;
    }
    for (int i = 0; i < N_rho; i++) {
        if (!isnormal(m->rho[i] * h) || !isnormal(m->EI[i] / (h * h * h))) {
            snprintf(msg, FMU_MSG_SIZE, "rho[%d] = %g, EI[%d] = %g: with h = %g the node mass rho h and the "
                     "stiffness EI/h^3 must be normal numbers", i + 1, m->rho[i], i + 1, m->EI[i], h);
            return false;
        }
    }
    return true;
}

bool model_check(const ModelData *m, char *msg) {
    if (!positive("L", 0, m->L, msg) || !positive("dt", 0, m->dt, msg)) return false;
    for (int i = 0; i < N_rho; i++)
        if (!positive("rho", i + 1, m->rho[i], msg) || !positive("EI", i + 1, m->EI[i], msg)) return false;
    return normal_mesh(m, msg);  /* m, J >= 0 and node in 0..N are the variables' [min, max] */
}

/* The outputs from the tip and node displacements, the tip's cart-frame coordinates
 * (u_0, u_1, u_2), the curvatures next to the clamp and the energy. */
static void outputs_from(ModelData *m, double tip, double w_node, const double tip_u[3], double kappa_before,
                         double kappa_at, double energy) {
    const int N = N_INTERVALS;
    m->tip = tip;
    m->tip_slope = rotary(m) ? tip_u[0] : (tip_u[2] - tip_u[1]) / m->h;
    m->w_node = w_node;
    m->clamp_moment = m->EI[N] * kappa_at;
    m->clamp_shear = (m->EI[N] * kappa_at - m->EI[N - 1] * kappa_before) / m->h
                     - m->rho[N] * m->h / 2.0 * m->f_ddot;
    m->energy = energy;
}

/* The start state (parameters) in the cart-frame coordinates u = (slope, w_0 - f, ..., w_{N-1} - f). */
static void start_coordinates(const ModelData *m, double u[N_COORDS], double u_dot[N_COORDS]) {
    for (int i = 0; i < N_INTERVALS; i++) {
        u[i + 1] = m->deflection_start[i];
        u_dot[i + 1] = m->deflection_dot_start[i];
    }
    u[0] = rotary(m) ? m->slope_start : (u[2] - u[1]) / m->h;
    u_dot[0] = rotary(m) ? m->slope_dot_start : (u_dot[2] - u_dot[1]) / m->h;
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++) {
        const bool on = slot_active(m, k);
        u[THETA(k)] = on ? m->attachment_slope_start[k] : 0.0;
        u_dot[THETA(k)] = on ? m->attachment_slope_dot_start[k] : 0.0;
    }
#endif
}

#ifndef N_eta  /* the physical states */
/* The coordinates are absolute and need no frame: an input event changes nothing. */
void model_input_event(ModelData *m) { (void)m; }

bool model_initialize(ModelData *m, char *msg) {
    double u[N_COORDS], u_dot[N_COORDS];
    if (!same_beam(m) && !compute_modes(m, msg)) return false;
    start_coordinates(m, u, u_dot);
    m->slope = u[0];
    m->slope_dot = u_dot[0];
    for (int i = 0; i < N_INTERVALS; i++) {
        m->w[i] = m->f + u[i + 1];
        m->w_dot[i] = m->f_dot + u_dot[i + 1];
    }
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++) {
        m->attachment_slope[k] = u[THETA(k)];
        m->attachment_slope_dot[k] = u_dot[THETA(k)];
    }
#endif
    project(m, u, u_dot);
    m->modal = 0;  /* the states are the start state; z takes over with the first step */
    cart_reset(m);
    return true;
}

bool model_do_step(ModelData *m, double step, char *msg) {
    const double n = substeps(m, step, msg);
    double c[CART_TERMS];
    if (n < 0 || !cart_step_start(m, c, msg)) return false;
    if (n > 0) {
        const double dt = step / n;
        if (dt != m->table_dt) step_tables(m, dt);
        for (int s = 0; s < (int)n; s++) {
            double a[4];  /* f^(2+p) at the sub-step start */
            for (int p = 0; p < 4; p++) a[p] = cart_at(c, p + 2, s * dt);
            if (a[1] == 0.0 && a[2] == 0.0 && a[3] == 0.0) {  /* f'' held (no input derivatives) */
                for (int k = 0; k < m->n_modes; k++) {
                    const double *rot = m->rotation[k];
                    const double re = m->z_re[k], im = m->z_im[k];
                    m->z_re[k] = rot[0] * re - rot[1] * im + a[0] * m->response_re[k][0];
                    m->z_im[k] = rot[0] * im + rot[1] * re + a[0] * m->response_im[k][0];
                }
                continue;
            }
            for (int k = 0; k < m->n_modes; k++) {
                const double *rot = m->rotation[k], *fr = m->response_re[k], *fi = m->response_im[k];
                const double re = m->z_re[k], im = m->z_im[k];
                m->z_re[k] = rot[0] * re - rot[1] * im + a[0] * fr[0] + a[1] * fr[1] + a[2] * fr[2] + a[3] * fr[3];
                m->z_im[k] = rot[0] * im + rot[1] * re + a[0] * fi[0] + a[1] * fi[1] + a[2] * fi[2] + a[3] * fi[3];
            }
        }
    }
    cart_step_end(m, c, step);
    m->modal = 1;
    return true;
}

void model_derivatives(ModelData *m) {
    double kappa[N_COORDS], a[N_COORDS];
    if (m->modal)
        physical_state(m);
    else
        cart_frame_state(m);
    curvatures(m, kappa);
    accelerations(m, kappa, a);
    m->der_slope = m->slope_dot;
    m->der_slope_dot = a[0];
    for (int i = 0; i < N_INTERVALS; i++) {
        m->der_w[i] = m->w_dot[i];
        m->der_w_dot[i] = a[i + 1];
    }
#if N_ATTACH > 0
    for (int k = 0; k < N_ATTACH; k++) {  /* a slot without inertia has no slope coordinate: held */
        m->der_attachment_slope[k] = slot_active(m, k) ? m->attachment_slope_dot[k] : 0.0;
        m->der_attachment_slope_dot[k] = a[THETA(k)];
    }
#endif
}

/* Co-Simulation after a step: the outputs are linear in Re z (the energy is |z|^2 / 2),
 * O(N) without the physical state. */
static void modal_outputs(ModelData *m) {
    const int n = m->n_modes, N = N_INTERVALS;
    const double *slope = m->rows[ROW_SLOPE], *w0 = m->rows[ROW_W0], *w1 = m->rows[ROW_W1];
    const double *before = m->rows[ROW_KAPPA_BEFORE], *at = m->rows[ROW_KAPPA_AT], *node = m->node_row;
    const double *z_re = m->z_re, *z_im = m->z_im;
    double tip_u[3] = {0.0, 0.0, 0.0}, kappa_before = 0.0, kappa_at = 0.0, u_node = 0.0, energy = 0.0;
    if (m->node < N && m->node_row_for != m->node) {
        for (int k = 0; k < N_COORDS; k++) m->node_row[k] = k < n ? m->shape[k][m->node + 1] / m->freq[k] : 0.0;
        m->node_row_for = m->node;
    }
    for (int k = 0; k < n; k++) {  /* one pass over the modes for all the rows */
        const double x = z_re[k];
        tip_u[0] += slope[k] * x;
        tip_u[1] += w0[k] * x;
        tip_u[2] += w1[k] * x;
        kappa_before += before[k] * x;
        kappa_at += at[k] * x;
        u_node += node[k] * x;
        energy += x * x + z_im[k] * z_im[k];
    }
    outputs_from(m, tip_u[1] + m->f, m->node < N ? u_node + m->f : m->f, tip_u, kappa_before, kappa_at,
                 0.5 * energy);
}

void model_update_outputs(ModelData *m) {
    const int N = N_INTERVALS;
    double kappa[N_COORDS], twice_energy = 0.0;
    if (m->modal) {
        modal_outputs(m);
        return;
    }
    cart_frame_state(m);  /* model_derivatives has not necessarily run (fmu_model.h) */
    curvatures(m, kappa);
    for (int i = 0; i < N_COORDS; i++)  /* kinetic energy in the cart frame plus strain energy */
        twice_energy += m->mass[i] * m->u_dot[i] * m->u_dot[i] + m->weight[i] * kappa[i] * kappa[i];
    outputs_from(m, m->w[0], m->node < N ? m->w[m->node] : m->f, m->u, kappa[N - 1], kappa[N], 0.5 * twice_energy);
}
#else /* N_eta: the modal plant */
/* ---- the modal plant (N_eta modes kept) ------------------------------------------ */

/* The states are in metres (eta_k / sqrt(M_total)): declared units, and CVode's absolute tolerance
 * rtol * 1 m; micrometres would resolve a residual better but need a unit factor (or nominal) in fmukit. */
#define MODAL_LENGTH 1.0
#define N_KEPT N_eta

#if N_eta > N_deflection_start
#error "the modal plant keeps at most N modes (N with a condensed slope)"
#endif

typedef struct { double re, im; } Complex;

static Complex c_mul(Complex a, Complex b) { return (Complex){a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re}; }

static Complex c_div(Complex a, Complex b) {
    const double d = b.re * b.re + b.im * b.im;
    return (Complex){(a.re * b.re + a.im * b.im) / d, (a.im * b.re - a.re * b.im) / d};
}

/* phi_p(mu), p = 0..4, for a complex mu: phi_0 = e^mu, phi_(p+1) = (phi_p - 1/p!)/mu, a recursion that
 * cancels for small |mu|, where the series sum_j mu^j/(j+p)! is used. */
static void phi_complex(Complex mu, Complex phi[5]) {
    const double e = exp(mu.re);
    phi[0] = (Complex){e * cos(mu.im), e * sin(mu.im)};
    if (hypot(mu.re, mu.im) < SERIES_LIMIT) {
        for (int p = 1; p < 5; p++) {
            Complex term = {1.0, 0.0}, sum = {0.0, 0.0};  /* mu^j / (j + p)! */
            for (int k = 1; k <= p; k++) term.re /= k;
            for (int j = 0; j < SERIES_TERMS; j++) {
                sum.re += term.re;
                sum.im += term.im;
                term = c_mul(term, mu);
                term.re /= j + p + 1;
                term.im /= j + p + 1;
            }
            phi[p] = sum;
        }
    } else {
        double factorial = 1.0;  /* p! */
        for (int p = 0; p < 4; p++) {
            phi[p + 1] = c_div((Complex){phi[p].re - 1.0 / factorial, phi[p].im}, mu);
            factorial *= p + 1;
        }
    }
}

/* The exact sub-step of every kept mode in (x, y) = (omega a, a'): the transition matrix and the
 * responses to f'' = s^p/p!. With lambda_+- = omega (-zeta +- i sigma), sigma = sqrt(1 - zeta^2), the
 * complex coordinate Y = y + (zeta + i sigma) x obeys Y' = lambda_+ Y + load f'', so that
 * Y <- e^mu Y + load sum_p a_p dt^(p+1) phi_(p+1)(mu), mu = lambda_+ dt, and x = Im Y / sigma,
 * y = Re Y - zeta x. Undamped, this is the rotation of the full plant's z. */
static void modal_tables(ModelData *m, double dt) {
    const double zeta = m->damping, sigma = sqrt(1.0 - zeta * zeta);
    for (int k = 0; k < N_KEPT; k++) {
        const double theta = m->freq[k] * dt;
        Complex phi[5], from_x;
        double scale = m->load[k];
        phi_complex((Complex){-zeta * theta, sigma * theta}, phi);
        from_x = c_mul(phi[0], (Complex){zeta, sigma});
        m->transition[k][0] = from_x.im / sigma;  /* x' = t0 x + t1 y, y' = t2 x + t3 y */
        m->transition[k][1] = phi[0].im / sigma;
        m->transition[k][2] = from_x.re - zeta * m->transition[k][0];
        m->transition[k][3] = phi[0].re - zeta * m->transition[k][1];
        for (int p = 0; p < 4; p++) {
            scale *= dt;
            m->response_re[k][p] = scale * phi[p + 1].im / sigma;
            m->response_im[k][p] = scale * phi[p + 1].re - zeta * m->response_re[k][p];
        }
    }
    m->table_dt = dt;
    m->table_damping = zeta;
}

/* After the modes: the scale c = sqrt(M_total) MODAL_LENGTH of the states, the load gamma_k / c of f'',
 * the output rows on a, and the quasi-static part of the modes left out (rows and energy per f''). */
static void modal_setup(ModelData *m) {
    double total = 0.0;
    for (int j = 1; j <= N_INTERVALS; j++) total += m->mass[j];
    m->state_scale = sqrt(total) * MODAL_LENGTH;
    for (int k = 0; k < N_KEPT; k++) m->load[k] = m->gamma[k] / m->state_scale;
    for (int r = 0; r < N_ROWS; r++) {
        m->static_row[r] = 0.0;
        for (int k = 0; k < N_KEPT; k++) m->modal_rows[r][k] = row_value(m, r, m->shape[k]) * m->state_scale;
        for (int k = N_KEPT; k < m->n_modes; k++)
            m->static_row[r] += row_value(m, r, m->shape[k]) * m->gamma[k] / (m->freq[k] * m->freq[k]);
    }
    m->static_energy = 0.0;
    for (int k = N_KEPT; k < m->n_modes; k++) {
        const double g = m->gamma[k] / m->freq[k];
        m->static_energy += 0.5 * g * g;
    }
    m->node_row_for = -1;
    m->table_dt = 0.0;
}

/* The row and the quasi-static term of the output node (w_node), when the node changes. */
static void node_rows(ModelData *m) {
    const int j = m->node + 1;
    if (m->node_row_for == m->node) return;
    m->node_static = 0.0;
    for (int k = 0; k < N_KEPT; k++) m->node_row[k] = m->node < N_INTERVALS ? m->shape[k][j] * m->state_scale : 0.0;
    for (int k = N_KEPT; k < m->n_modes && m->node < N_INTERVALS; k++)
        m->node_static += m->shape[k][j] * m->gamma[k] / (m->freq[k] * m->freq[k]);
    m->node_row_for = m->node;
}

/* The cart-frame modal state a = eta + load (f - f_ref), a' = eta_dot + load (f_dot - v_ref): the
 * states are in the frame of the last input event (so that Model Exchange is driven by f alone),
 * Co-Simulation after a step keeps (omega a, a') in z. */
static void cart_frame_modes(const ModelData *m, double a[N_KEPT], double a_dot[N_KEPT]) {
    for (int k = 0; k < N_KEPT; k++) {
        a[k] = m->modal ? m->z_re[k] / m->freq[k] : m->eta[k] + m->load[k] * (m->f - m->f_ref);
        a_dot[k] = m->modal ? m->z_im[k] : m->eta_dot[k] + m->load[k] * (m->f_dot - m->v_ref);
    }
}

/* A new frame at an input event: the cart's position now and its mean velocity since the last
 * frame (any constant v_ref is exact; this one keeps eta_dot small whether or not f_dot is set).
 * The states move with it so that a, a' stay as they are. */
void model_input_event(ModelData *m) {
    const double v = m->time > m->t_ref ? (m->f - m->f_ref) / (m->time - m->t_ref) : m->v_ref;
    double a[N_KEPT], a_dot[N_KEPT];
    if (m->modal || !isfinite(v)) return;  /* Co-Simulation has no events */
    cart_frame_modes(m, a, a_dot);
    m->f_ref = m->f;
    m->v_ref = v;
    m->t_ref = m->time;
    for (int k = 0; k < N_KEPT; k++) {
        m->eta[k] = a[k];
        m->eta_dot[k] = a_dot[k] - m->load[k] * (m->f_dot - v);
    }
}

bool model_initialize(ModelData *m, char *msg) {
    double u[N_COORDS], u_dot[N_COORDS];
    if (!same_beam(m)) {
        if (!compute_modes(m, msg)) return false;
        modal_setup(m);
    }
    start_coordinates(m, u, u_dot);
    project(m, u, u_dot);  /* the start state on the kept modes, cart frame */
    m->f_ref = m->f;  /* the frame of the start: the states are the cart-frame modes */
    m->v_ref = m->f_dot;
    m->t_ref = m->time;
    for (int k = 0; k < N_KEPT; k++) {
        m->eta[k] = m->z_re[k] / (m->freq[k] * m->state_scale);
        m->eta_dot[k] = m->z_im[k] / m->state_scale;
    }
    m->modal = 0;
    cart_reset(m);
    return true;
}

bool model_do_step(ModelData *m, double step, char *msg) {
    const double n = substeps(m, step, msg);
    double c[CART_TERMS], x[N_KEPT], y[N_KEPT];
    if (n < 0) return false;
    cart_frame_modes(m, x, y);  /* before cart_step_start: at the f and f_dot the states belong to */
    if (!cart_step_start(m, c, msg)) return false;
    for (int k = 0; k < N_KEPT; k++) x[k] *= m->freq[k];
    if (n > 0) {
        const double dt = step / n;
        if (dt != m->table_dt || m->damping != m->table_damping) modal_tables(m, dt);
        for (int s = 0; s < (int)n; s++) {
            double a[4];  /* f^(2+p) at the sub-step start */
            for (int p = 0; p < 4; p++) a[p] = cart_at(c, p + 2, s * dt);
            for (int k = 0; k < N_KEPT; k++) {
                const double *t = m->transition[k], *fr = m->response_re[k], *fi = m->response_im[k];
                const double xk = x[k], yk = y[k];
                x[k] = t[0] * xk + t[1] * yk + a[0] * fr[0] + a[1] * fr[1] + a[2] * fr[2] + a[3] * fr[3];
                y[k] = t[2] * xk + t[3] * yk + a[0] * fi[0] + a[1] * fi[1] + a[2] * fi[2] + a[3] * fi[3];
            }
        }
    }
    for (int k = 0; k < N_KEPT; k++) {
        m->z_re[k] = x[k];
        m->z_im[k] = y[k];
    }
    cart_step_end(m, c, step);
    m->modal = 1;
    return true;
}

/* The cart-frame oscillator a'' + 2 zeta omega a' + omega^2 a = load f'' of a = eta + load (f - f_ref):
 * eta' = eta_dot - load v_ref, eta_dot' = -omega^2 a - 2 zeta omega a'. O(N_eta). */
void model_derivatives(ModelData *m) {
    const double two_zeta = 2.0 * m->damping;
    if (m->modal) {  /* Co-Simulation: the states at the current inputs */
        for (int k = 0; k < N_KEPT; k++) {
            m->eta[k] = m->z_re[k] / m->freq[k] - m->load[k] * (m->f - m->f_ref);
            m->eta_dot[k] = m->z_im[k] - m->load[k] * (m->f_dot - m->v_ref);
        }
    }
    for (int k = 0; k < N_KEPT; k++) {
        const double w = m->freq[k], a = m->eta[k] + m->load[k] * (m->f - m->f_ref);
        const double a_dot = m->eta_dot[k] + m->load[k] * (m->f_dot - m->v_ref);
        m->der_eta[k] = m->eta_dot[k] - m->load[k] * m->v_ref;
        m->der_eta_dot[k] = -w * w * a - two_zeta * w * a_dot;
    }
}

/* The outputs as rows on the cart-frame a plus the quasi-static part of the modes left out, O(N_eta). */
void model_update_outputs(ModelData *m) {
    const int N = N_INTERVALS;
    const double *slope = m->modal_rows[ROW_SLOPE], *w0 = m->modal_rows[ROW_W0], *w1 = m->modal_rows[ROW_W1];
    const double *before = m->modal_rows[ROW_KAPPA_BEFORE], *at = m->modal_rows[ROW_KAPPA_AT], *node = m->node_row;
    const double a2 = m->f_ddot, *st = m->static_row;
    double tip_u[3], kappa_before = st[ROW_KAPPA_BEFORE] * a2, kappa_at = st[ROW_KAPPA_AT] * a2, u_node, twice = 0.0;
    double a[N_KEPT], a_dot[N_KEPT];
    cart_frame_modes(m, a, a_dot);
    tip_u[0] = st[ROW_SLOPE] * a2;
    tip_u[1] = st[ROW_W0] * a2;
    tip_u[2] = st[ROW_W1] * a2;
    node_rows(m);
    u_node = m->node_static * a2;
    for (int k = 0; k < N_KEPT; k++) {
        const double x = a[k], v = a_dot[k], w = m->freq[k];
        tip_u[0] += slope[k] * x;
        tip_u[1] += w0[k] * x;
        tip_u[2] += w1[k] * x;
        kappa_before += before[k] * x;
        kappa_at += at[k] * x;
        u_node += node[k] * x;
        twice += w * w * x * x + v * v;
    }
    outputs_from(m, tip_u[1] + m->f, m->node < N ? u_node + m->f : m->f, tip_u, kappa_before, kappa_at,
                 0.5 * m->state_scale * m->state_scale * twice + m->static_energy * a2 * a2);
}
#endif
