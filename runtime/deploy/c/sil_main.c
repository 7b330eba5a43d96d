/* Software in the loop: a packaged controller (generated/package/paper, or with
 * -DSIL_LOAD_AWARE generated/package/load_aware) flying the project's plant (the
 * <kind>_plant_period of libacm.so: paper_plant_period, or swing_load_aware_plant_period)
 * at the zero-order-hold loop's rate.
 *
 *     sil INPUT OUTPUT [yaw-jumps]
 *
 * INPUT (written by runtime/deploy/sil.py, little-endian): a header, the start state, each agent's
 * controller parameters and initial estimates, the reference generator's vector (load or
 * load_aware), then one block per input of the plant period in its order, and for the
 * load-aware package one per input of swing_load_aware_measurement (see read_inputs).
 * OUTPUT: the state after every controller period (periods x n_x doubles). Prints one line
 * of JSON: the controller's time. With yaw-jumps each yaw reading is off by -2 pi, 0,
 * +2 pi in turn (a reading that wraps). Built with -DACM_FLOAT the package runs in single
 * precision; the plant stays double.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifdef SIL_LOAD_AWARE
#include "acm_load_aware.h"
#define ACM(name) acm_load_aware_##name
#define ACM_N(name) ACM_LOAD_AWARE_N_##name
#define ACM_OK ACM_LOAD_AWARE_OK
#define ACM_Q_PSI ACM_LOAD_AWARE_Q_PSI
#define ACM_N_GENERATOR ACM_LOAD_AWARE_N_LOAD_AWARE
#define PLANT_PERIOD swing_load_aware_plant_period
#else
#include "acm_paper.h"
#define ACM(name) acm_paper_##name
#define ACM_N(name) ACM_PAPER_N_##name
#define ACM_OK ACM_PAPER_OK
#define ACM_Q_PSI ACM_PAPER_Q_PSI
#define ACM_N_GENERATOR ACM_PAPER_N_LOAD
#define PLANT_PERIOD paper_plant_period
#endif
#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)

#define MAGIC 0x324d4341 /* "ACM2" */
#define MAX_INPUTS 32
#define AGENTS ACM_N(AGENTS)
#define N_AGENT_X (2 * ACM_N(Q) + ACM_N(STATE))

typedef long long int casadi_int;
/* the library's CasADi functions this program calls */
#define DECLARE(fn)                                                                          \
    int fn(const double **arg, double **res, casadi_int *iw, double *w, int mem);             \
    casadi_int CAT(fn, _n_in)(void);                                                         \
    const char *CAT(fn, _name_in)(casadi_int i);                                             \
    const casadi_int *CAT(fn, _sparsity_in)(casadi_int i);                                   \
    int CAT(fn, _work)(casadi_int * sz_arg, casadi_int * sz_res, casadi_int * sz_iw,          \
                       casadi_int * sz_w);
DECLARE(PLANT_PERIOD)
#ifdef SIL_LOAD_AWARE
DECLARE(swing_load_aware_measurement)
#endif

/* how the file gives an input of a library function: */
enum { FIXED = 0, SET_HERE = 1, HALF_STEPS = 2, PER_PERIOD = 3 };

/* a library function's inputs as the file gives them, and its work buffers */
typedef struct {
    int n_in, kind[MAX_INPUTS], rows[MAX_INPUTS], size[MAX_INPUTS];
    double *data[MAX_INPUTS];
    const double **arg;
    double **res, *w;
    casadi_int *iw;
} inputs;

static FILE *input;

static void die(const char *what)
{
    fprintf(stderr, "sil: %s\n", what);
    exit(2);
}

static void read_doubles(double *dst, size_t n)
{
    if (fread(dst, sizeof(double), n, input) != n) {
        die("input file ends early");
    }
}

static int32_t read_int(void)
{
    int32_t v;
    if (fread(&v, sizeof v, 1, input) != 1) {
        die("input file ends early");
    }
    return v;
}

static void *allocate(size_t bytes)
{
    void *a = malloc(bytes + 1); /* + 1: never malloc(0) */
    if (a == NULL) {
        die("out of memory");
    }
    return a;
}

static double *read_array(size_t n)
{
    double *a = allocate(n * sizeof(double));
    read_doubles(a, n);
    return a;
}

static void to_real(acm_real *dst, const double *src, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = (acm_real)src[i];
    }
}

static double seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* One block per input of a function, in its order: its kind, then its values (FIXED: once;
 * HALF_STEPS: a column per half step of the run; PER_PERIOD: a column per period). */
static void read_inputs(inputs *f, casadi_int (*n_in)(void), const casadi_int *(*sparsity)(casadi_int),
                        int (*work)(casadi_int *, casadi_int *, casadi_int *, casadi_int *),
                        int n_half_steps, int n_periods)
{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    int k;
    f->n_in = (int)n_in();
    if (f->n_in > MAX_INPUTS || read_int() != f->n_in) {
        die("the input's function inputs do not match the library");
    }
    for (k = 0; k < f->n_in; ++k) {
        const casadi_int *sp = sparsity(k);
        size_t n = (size_t)(sp[0] * sp[1]);
        f->rows[k] = (int)sp[0];
        f->size[k] = (int)n;
        f->kind[k] = read_int();
        f->data[k] = NULL;
        if (f->kind[k] == FIXED) {
            f->data[k] = read_array(n);
        } else if (f->kind[k] == HALF_STEPS) {
            f->data[k] = read_array((size_t)f->rows[k] * (size_t)n_half_steps);
        } else if (f->kind[k] == PER_PERIOD) {
            f->data[k] = read_array(n * (size_t)n_periods);
        } else if (f->kind[k] != SET_HERE) {
            die("unknown input kind");
        }
    }
    /* an MX function: its calls need the work it asks for */
    work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    f->arg = allocate((size_t)sz_arg * sizeof *f->arg);
    f->res = allocate((size_t)sz_res * sizeof *f->res);
    f->iw = allocate((size_t)sz_iw * sizeof *f->iw);
    f->w = allocate((size_t)sz_w * sizeof *f->w);
}

/* The arguments for period j: what the file gave, and the SET_HERE ones by name. */
static void bind(inputs *f, const char *(*name_in)(casadi_int), int n_sub, int j,
                 const char *const *names, const double *const *values, int n_values)
{
    int k, v;
    for (k = 0; k < f->n_in; ++k) {
        if (f->kind[k] == FIXED) {
            f->arg[k] = f->data[k];
        } else if (f->kind[k] == HALF_STEPS) {
            f->arg[k] = f->data[k] + (size_t)f->rows[k] * (size_t)(2 * n_sub * j);
        } else if (f->kind[k] == PER_PERIOD) {
            f->arg[k] = f->data[k] + (size_t)f->size[k] * (size_t)j;
        } else {
            for (v = 0; v < n_values && strcmp(name_in(k), names[v]) != 0; ++v) {
            }
            if (v == n_values) {
                die("an input the program does not set");
            }
            f->arg[k] = values[v];
        }
    }
}

static int find_input(const inputs *f, const char *(*name_in)(casadi_int), const char *name)
{
    int k;
    for (k = 0; k < f->n_in; ++k) {
        if (strcmp(name_in(k), name) == 0) {
            return k;
        }
    }
    return -1;
}

int main(int argc, char **argv)
{
    ACM(params) params[AGENTS];
    acm_real estimates[AGENTS][ACM_N(ESTIMATES)], generator[ACM_N_GENERATOR];
    ACM(state) state[AGENTS];
    double dt, dt_control, t, *x, *x_next, thrust[AGENTS];
    double torque[3 * AGENTS], joint_torque[3 * AGENTS], controller_s = 0, references_s = 0;
    inputs plant;
    int32_t n_periods, n_sub, n_x, n_agents, noise_rows, filter_at, n_filter, lag_at;
    int i, j, k, i_ref, i_noise;
    FILE *output;
#ifdef SIL_LOAD_AWARE
    inputs meter;
    ACM(reference_state) generator_state;
    double reading[6 * AGENTS];
#endif
    int yaw_jumps = argc == 4 && strcmp(argv[3], "yaw-jumps") == 0;
    if (argc != 3 && !yaw_jumps) {
        fprintf(stderr, "usage: sil INPUT OUTPUT [yaw-jumps]\n");
        return 2;
    }
    input = fopen(argv[1], "rb");
    if (input == NULL) {
        die("cannot open the input file");
    }
    if (read_int() != MAGIC) {
        die("not a software-in-the-loop input file");
    }
    n_periods = read_int();
    n_sub = read_int();
    n_x = read_int();
    n_agents = read_int();
    noise_rows = read_int(); /* each agent's column of the noise: q's errors, then the cable's */
    filter_at = read_int();  /* where the reference generator's filter sits in x, and its size */
    n_filter = read_int();
    lag_at = read_int();     /* where the swing feedback's lag sits in x (-1: none) */
#ifndef SIL_LOAD_AWARE
    (void)filter_at; /* the paper's references have neither */
    (void)n_filter;
    (void)lag_at;
#endif
    if (n_agents != AGENTS || n_x < AGENTS * N_AGENT_X || noise_rows < ACM_N(Q)) {
        die("the input's agents or state do not match the package");
    }
#ifdef SIL_LOAD_AWARE
    if (n_filter != ACM_N(FILTER) || filter_at + n_filter > n_x || lag_at < 0 ||
        lag_at + 6 * AGENTS > n_x || noise_rows < ACM_N(Q) + 6) {
        die("the input's filter, lag or noise do not match the package");
    }
#endif
    read_doubles(&dt, 1);
    x = read_array((size_t)n_x);
    x_next = allocate((size_t)n_x * sizeof(double));
    for (i = 0; i < AGENTS; ++i) {
        double buf[ACM_N(CTRL)];
        read_doubles(buf, ACM_N(ARM_NOMINAL));
        to_real(params[i].arm_nominal, buf, ACM_N(ARM_NOMINAL));
        read_doubles(buf, ACM_N(CTRL));
        to_real(params[i].ctrl, buf, ACM_N(CTRL));
        read_doubles(buf, ACM_N(OBSTACLE));
        to_real(params[i].obstacle, buf, ACM_N(OBSTACLE));
        read_doubles(buf, ACM_N(WORLD));
        to_real(params[i].world, buf, ACM_N(WORLD));
        read_doubles(buf, ACM_N(ESTIMATES));
        to_real(estimates[i], buf, ACM_N(ESTIMATES));
    }
    {
        double buf[ACM_N_GENERATOR];
        read_doubles(buf, ACM_N_GENERATOR);
        to_real(generator, buf, ACM_N_GENERATOR);
    }
    read_inputs(&plant, CAT(PLANT_PERIOD, _n_in), CAT(PLANT_PERIOD, _sparsity_in),
                CAT(PLANT_PERIOD, _work), 2 * n_sub * n_periods + 1, n_periods);
    i_ref = find_input(&plant, CAT(PLANT_PERIOD, _name_in), "load_ref_stages");
    i_noise = find_input(&plant, CAT(PLANT_PERIOD, _name_in), "noise");
    if (i_ref < 0 || i_noise < 0 || plant.kind[i_ref] != HALF_STEPS ||
        plant.kind[i_noise] != PER_PERIOD) {
        die("the plant has no staged load_ref_stages or per-period noise");
    }
#ifdef SIL_LOAD_AWARE
    read_inputs(&meter, swing_load_aware_measurement_n_in, swing_load_aware_measurement_sparsity_in,
                swing_load_aware_measurement_work, 0, n_periods);
    ACM(reference_init)(&generator_state);
    for (k = 0; k < n_filter; ++k) {
        x[filter_at + k] = (double)generator_state.filter[k];
    }
#endif
    fclose(input);

    /* the controllers start from the exact state, as the runtime's initial state does */
    for (i = 0; i < AGENTS; ++i) {
        ACM(measurement) m;
        to_real(m.q, x + N_AGENT_X * i, ACM_N(Q));
        to_real(m.q_dot, x + N_AGENT_X * i + ACM_N(Q), ACM_N(Q));
        if (ACM(init)(&state[i], &m, estimates[i]) != ACM_OK) {
            die("init: not finite");
        }
        for (k = 0; k < ACM_N(STATE); ++k) {
            x[N_AGENT_X * i + 2 * ACM_N(Q) + k] = (double)state[i].x[k];
        }
    }
    output = fopen(argv[2], "wb");
    if (output == NULL) {
        die("cannot open the output file");
    }
    dt_control = (double)n_sub * dt; /* as <kind>_zoh_period: n * h */
    for (j = 0; j < n_periods; ++j) {
        const double *ref = plant.data[i_ref] + (size_t)plant.rows[i_ref] * (size_t)(2 * n_sub * j);
        const double *noise = plant.data[i_noise] + (size_t)plant.size[i_noise] * (size_t)j;
        acm_real load_ref[ACM_N(LOAD_REF)];
        ACM(reference) refs[AGENTS];
        ACM(measurement) m[AGENTS];
        double t0, t1;
        for (i = 0; i < AGENTS; ++i) { /* what each agent measures */
            const double *xa = x + N_AGENT_X * i;
            for (k = 0; k < ACM_N(Q); ++k) {
                m[i].q[k] = (acm_real)(xa[k] + noise[noise_rows * i + k]);
                m[i].q_dot[k] = (acm_real)xa[ACM_N(Q) + k];
            }
        }
        t0 = seconds();
        to_real(load_ref, ref, ACM_N(LOAD_REF));
#ifdef SIL_LOAD_AWARE
        { /* the payload as the swing feedback reads it: the sensor (library), then its lag */
            const char *names[] = {"x"};
            const double *values[] = {x};
            ACM(load_measurement) load;
            int delayed = generator[ACM_LOAD_AWARE_LOAD_AWARE_MEASUREMENT_DELAY] > 0;
            bind(&meter, swing_load_aware_measurement_name_in, n_sub, j, names, values, 1);
            meter.res[0] = reading;
            swing_load_aware_measurement(meter.arg, meter.res, meter.iw, meter.w, 0);
            for (i = 0; i < AGENTS; ++i) { /* stacked [p_i; v_i] per cable */
                for (k = 0; k < 3; ++k) {
                    const double *y = delayed ? x + lag_at : reading;
                    load.position[3 * i + k] = (acm_real)y[6 * i + k];
                    load.velocity[3 * i + k] = (acm_real)y[6 * i + 3 + k];
                }
            }
            if (ACM(references)(&generator_state, params, generator, params[0].world, load_ref,
                                &load, m, (acm_real)dt_control, refs) != ACM_OK) {
                die("references: not finite");
            }
        }
#else
        if (ACM(references)(load_ref, generator, refs) != ACM_OK) {
            die("references: not finite");
        }
#endif
        t1 = seconds();
        references_s += t1 - t0;
        for (i = 0; i < AGENTS; ++i) {
            ACM(command) u;
            int status;
            if (yaw_jumps) {
                m[i].q[ACM_Q_PSI] += (acm_real)(6.283185307179586 * (double)(j % 3 - 1));
            }
            status = ACM(step)(&state[i], &params[i], &m[i], &refs[i], (acm_real)dt_control, &u);
            if (status != ACM_OK) {
                fprintf(stderr, "sil: step returned %d at period %d\n", status, j);
                return 1;
            }
            thrust[i] = (double)u.thrust;
            for (k = 0; k < 3; ++k) {
                torque[3 * i + k] = (double)u.torque[k];
                joint_torque[3 * i + k] = (double)u.joint_torque[k];
            }
        }
        controller_s += seconds() - t1;
        t = (double)(j * n_sub) * dt;
        {
            const char *names[] = {"x", "t", "dt", "thrust", "torque", "joint_torque"};
            const double *values[] = {x, &t, &dt, thrust, torque, joint_torque};
            bind(&plant, CAT(PLANT_PERIOD, _name_in), n_sub, j, names, values, 6);
        }
        plant.res[0] = x_next;
        PLANT_PERIOD(plant.arg, plant.res, plant.iw, plant.w, 0);
        /* the plant leaves the controller states still; the package advanced its own */
        for (i = 0; i < AGENTS; ++i) {
            for (k = 0; k < ACM_N(STATE); ++k) {
                x_next[N_AGENT_X * i + 2 * ACM_N(Q) + k] = (double)state[i].x[k];
            }
        }
#ifdef SIL_LOAD_AWARE
        for (k = 0; k < n_filter; ++k) {
            x_next[filter_at + k] = (double)generator_state.filter[k];
        }
#endif
        memcpy(x, x_next, (size_t)n_x * sizeof(double));
        if (fwrite(x, sizeof(double), (size_t)n_x, output) != (size_t)n_x) {
            die("cannot write the output file");
        }
    }
    fclose(output);
    printf("{\"periods\": %d, \"agents\": %d, \"real_bytes\": %d, \"step_s\": %.9e, "
           "\"references_s\": %.9e}\n",
           (int)n_periods, AGENTS, (int)sizeof(acm_real),
           controller_s / ((double)n_periods * AGENTS), references_s / (double)n_periods);
    return 0;
}
