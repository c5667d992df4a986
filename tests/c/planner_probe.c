/* planner_probe.c: the planner FMU's model code without the FMI layer, for tests and benchmarks (not
 * shipped in the FMU). It includes planner.c itself, so it sees the table and the direct evaluation side
 * by side without any hook in the product code. Compile it against an FMU's sources (config.h,
 * plan_data.h):
 *
 *   cc -O2 -I SOURCES planner_probe.c SOURCES/gevrey.c SOURCES/motion.c -lm -o probe
 *   probe T s [NAME=VALUE ...] < TAU.bin > OUT.bin
 *
 * Parameters start at their start values (NAME=VALUE sets p_start, p_end, t_start). Runs model_check
 * (exit 3 with its message on stderr if it refuses), then model_initialize (the table's build, timed),
 * and prints on stdout a line "pieces P tolerance R build_seconds B model_data_bytes M table_bytes X
 * signals S", then a line of the pieces' left edges and 1. For each double tau read from TAU.bin,
 * writes N_SIGNALS doubles of the table (the FMU's outputs), N_SIGNALS of the direct evaluation and
 * N_SIGNALS of its sums of |terms| (the scale of its rounding) to the file named by PROBE_OUT
 * (default probe.bin). */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmu_model.h"
#include "fmu_core.h"  /* FmuVariable, for the start values of FMU_VARIABLE_TABLE */

#include "planner.c"  /* the model code itself: its static table and direct evaluation are in scope */

/* At tau, what the FMU outputs (table or direct, as model_update_outputs chooses) and the direct
 * evaluation with its sums of |terms|, at tau clamped to [0, 1]; returns the number of signals. */
static int planner_probe_signals(const ModelData *m, double tau, double table[], double reference[], double sizes[]) {
    double P[N_ORDERS];
    const Plan v = plan_of(m);
    const double clamped = fmin(fmax(tau, 0.0), 1.0);
    if (m->tab_n > 0) table_signals(m, tau, table);
    else direct(&v, clamped, table, NULL, P);
    direct(&v, clamped, reference, sizes, P);
    return N_SIGNALS;
}

static int planner_probe_table_order(void) { return TAB_ORDER; }

#define MAX_SIGNALS 64

/* The shared layer's message helper (fmu_core.c, not linked here): all digits are as good. */
const char *fmu_number(char buf[FMU_NUMBER_SIZE], double x) {
    snprintf(buf, FMU_NUMBER_SIZE, "%.17g", x);
    return buf;
}

/* ... and this one: the probe evaluates as Co-Simulation does. */
bool fmu_model_exchange(const ModelData *m) {
    (void)m;
    return false;
}

static double cpu_now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static const FmuVariable VARIABLES_[] = FMU_VARIABLE_TABLE;

static bool set(ModelData *m, const char *name, double value) {
    for (size_t i = 0; i < sizeof VARIABLES_ / sizeof VARIABLES_[0]; i++)
        if (strcmp(VARIABLES_[i].name, name) == 0 && VARIABLES_[i].type == FMU_REAL) {
            *(double *)(void *)((char *)m + VARIABLES_[i].offset) = value;
            return true;
        }
    return false;
}

int main(int argc, char **argv) {
    static ModelData m;  /* static: it holds the table */
    char msg[FMU_MSG_SIZE] = "";
    const char *out_name = getenv("PROBE_OUT") ? getenv("PROBE_OUT") : "probe.bin";
    double tau, t0, build;
    int n_signals;
    FILE *out;
    if (argc < 3) return 4;
    for (size_t i = 0; i < sizeof VARIABLES_ / sizeof VARIABLES_[0]; i++)
        if (VARIABLES_[i].has_start && VARIABLES_[i].type == FMU_REAL)
            *(double *)(void *)((char *)&m + VARIABLES_[i].offset) = VARIABLES_[i].start;
    m.T = atof(argv[1]);
    m.s = atof(argv[2]);
    for (int i = 3; i < argc; i++) {
        char name[64];
        const char *eq = strchr(argv[i], '=');
        if (!eq || eq - argv[i] >= (long)sizeof name) return 4;
        memcpy(name, argv[i], (size_t)(eq - argv[i]));
        name[eq - argv[i]] = '\0';
        if (!set(&m, name, atof(eq + 1))) return 4;
    }
    if (!model_check(&m, msg)) {
        fprintf(stderr, "%s\n", msg);
        return 3;
    }
    t0 = cpu_now();
    if (!model_initialize(&m, msg)) {
        fprintf(stderr, "%s\n", msg);
        return 3;
    }
    build = cpu_now() - t0;
    {
        double a[MAX_SIGNALS], b[MAX_SIGNALS], c[MAX_SIGNALS];
        n_signals = planner_probe_signals(&m, 0.5, a, b, c);
    }
    printf("pieces %d tolerance %g build_seconds %.9g model_data_bytes %lu table_bytes %lu signals %d\n", m.tab_n,
           m.tab_tol, build, (unsigned long)sizeof m, (unsigned long)(m.tab_n > 0 ? m.tab_n *
           planner_probe_table_order() * n_signals * sizeof(double) : 0), n_signals);
    for (int i = 0; i <= m.tab_n; i++) printf("%.17g ", m.tab_edges[i]);
    printf("\n");
    if (!(out = fopen(out_name, "wb"))) return 5;
    while (fread(&tau, sizeof tau, 1, stdin) == 1) {
        double table[MAX_SIGNALS], reference[MAX_SIGNALS], sizes[MAX_SIGNALS];
        const size_t n = (size_t)planner_probe_signals(&m, tau, table, reference, sizes);
        if (fwrite(table, sizeof(double), n, out) != n || fwrite(reference, sizeof(double), n, out) != n ||
            fwrite(sizes, sizeof(double), n, out) != n) return 5;
    }
    fclose(out);
    return 0;
}
