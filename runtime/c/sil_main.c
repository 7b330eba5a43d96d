/* Software in the loop: the packaged controller (generated/package/paper) flying the
 * project's plant (paper_plant_period of libacm.so) at the zero-order-hold loop's rate.
 *
 *     sil INPUT OUTPUT [yaw-jumps]
 *
 * INPUT (written by runtime/sil.py, little-endian): a header, the start state, each agent's
 * controller parameters and initial estimates, the load vector, then one block per input of
 * paper_plant_period in its order (see read_plant_inputs). OUTPUT: the state after every
 * controller period (periods x n_x doubles). Prints one line of JSON: the controller's time.
 * With yaw-jumps each yaw reading is off by -2 pi, 0, +2 pi in turn (a reading that wraps).
 * Built with -DACM_FLOAT the package runs in single precision; the plant stays double.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "acm_paper.h"

#define MAGIC 0x314d4341 /* "ACM1" */
#define MAX_INPUTS 32
#define AGENTS ACM_PAPER_N_AGENTS
#define N_AGENT_X (2 * ACM_PAPER_N_Q + ACM_PAPER_N_STATE)

typedef long long int casadi_int;
int paper_plant_period(const double **arg, double **res, casadi_int *iw, double *w, int mem);
casadi_int paper_plant_period_n_in(void);
const char *paper_plant_period_name_in(casadi_int i);
const casadi_int *paper_plant_period_sparsity_in(casadi_int i);
int paper_plant_period_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw,
                            casadi_int *sz_w);

/* how the file gives an input of the plant: */
enum { FIXED = 0, SET_HERE = 1, HALF_STEPS = 2, PER_PERIOD = 3 };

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

static double *read_array(size_t n)
{
    double *a = malloc(n * sizeof(double) + 1); /* + 1: never malloc(0) */
    if (a == NULL) {
        die("out of memory");
    }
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

int main(int argc, char **argv)
{
    acm_paper_params params[AGENTS];
    acm_real estimates[AGENTS][ACM_PAPER_N_ESTIMATES], load[ACM_PAPER_N_LOAD];
    acm_paper_state state[AGENTS];
    double *data[MAX_INPUTS], dt, dt_control, t, *x, *x_next, thrust[AGENTS];
    double torque[3 * AGENTS], joint_torque[3 * AGENTS], controller_s = 0, references_s = 0;
    const double **arg;
    double **res, *w;
    casadi_int *iw, sz_arg, sz_res, sz_iw, sz_w;
    int kind[MAX_INPUTS], rows[MAX_INPUTS];
    int32_t n_periods, n_sub, n_x, n_agents;
    int i, j, k, n_in, i_ref = -1, i_noise = -1;
    FILE *output;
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
    if (n_agents != AGENTS || n_x < AGENTS * N_AGENT_X) {
        die("the input's agents or state do not match the package");
    }
    read_doubles(&dt, 1);
    x = read_array((size_t)n_x);
    x_next = malloc((size_t)n_x * sizeof(double));
    if (x_next == NULL) {
        die("out of memory");
    }
    for (i = 0; i < AGENTS; ++i) {
        double buf[ACM_PAPER_N_CTRL];
        read_doubles(buf, ACM_PAPER_N_ARM_NOMINAL);
        to_real(params[i].arm_nominal, buf, ACM_PAPER_N_ARM_NOMINAL);
        read_doubles(buf, ACM_PAPER_N_CTRL);
        to_real(params[i].ctrl, buf, ACM_PAPER_N_CTRL);
        read_doubles(buf, ACM_PAPER_N_OBSTACLE);
        to_real(params[i].obstacle, buf, ACM_PAPER_N_OBSTACLE);
        read_doubles(buf, ACM_PAPER_N_WORLD);
        to_real(params[i].world, buf, ACM_PAPER_N_WORLD);
        read_doubles(buf, ACM_PAPER_N_ESTIMATES);
        to_real(estimates[i], buf, ACM_PAPER_N_ESTIMATES);
    }
    {
        double buf[ACM_PAPER_N_LOAD];
        read_doubles(buf, ACM_PAPER_N_LOAD);
        to_real(load, buf, ACM_PAPER_N_LOAD);
    }
    /* the plant's inputs, in its order */
    n_in = (int)paper_plant_period_n_in();
    if (n_in > MAX_INPUTS || read_int() != n_in) {
        die("the input's plant inputs do not match paper_plant_period");
    }
    for (k = 0; k < n_in; ++k) {
        const casadi_int *sp = paper_plant_period_sparsity_in(k);
        const char *name = paper_plant_period_name_in(k);
        size_t n = (size_t)(sp[0] * sp[1]);
        rows[k] = (int)sp[0];
        kind[k] = read_int();
        data[k] = NULL;
        if (kind[k] == FIXED) {
            data[k] = read_array(n);
        } else if (kind[k] == HALF_STEPS) {
            data[k] = read_array((size_t)rows[k] * (size_t)(2 * n_sub * n_periods + 1));
        } else if (kind[k] == PER_PERIOD) {
            data[k] = read_array(n * (size_t)n_periods);
        } else if (kind[k] != SET_HERE) {
            die("unknown input kind");
        }
        if (strcmp(name, "load_ref_stages") == 0) {
            i_ref = k;
        } else if (strcmp(name, "noise") == 0) {
            i_noise = k;
        }
    }
    if (i_ref < 0 || i_noise < 0 || kind[i_ref] != HALF_STEPS || kind[i_noise] != PER_PERIOD) {
        die("the plant has no staged load_ref_stages or per-period noise");
    }
    fclose(input);
    /* an MX function: its calls need the work it asks for */
    paper_plant_period_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    arg = malloc((size_t)(sz_arg + 1) * sizeof *arg);
    res = malloc((size_t)(sz_res + 1) * sizeof *res);
    iw = malloc((size_t)(sz_iw + 1) * sizeof *iw);
    w = malloc((size_t)(sz_w + 1) * sizeof *w);
    if (arg == NULL || res == NULL || iw == NULL || w == NULL) {
        die("out of memory");
    }

    /* the controllers start from the exact state, as the runtime's initial state does */
    for (i = 0; i < AGENTS; ++i) {
        acm_paper_measurement m;
        to_real(m.q, x + N_AGENT_X * i, ACM_PAPER_N_Q);
        to_real(m.q_dot, x + N_AGENT_X * i + ACM_PAPER_N_Q, ACM_PAPER_N_Q);
        if (acm_paper_init(&state[i], &m, estimates[i]) != ACM_PAPER_OK) {
            die("acm_paper_init: not finite");
        }
        for (k = 0; k < ACM_PAPER_N_STATE; ++k) {
            x[N_AGENT_X * i + 2 * ACM_PAPER_N_Q + k] = (double)state[i].x[k];
        }
    }
    output = fopen(argv[2], "wb");
    if (output == NULL) {
        die("cannot open the output file");
    }
    dt_control = (double)n_sub * dt; /* as paper_zoh_period: n * h */
    for (j = 0; j < n_periods; ++j) {
        const double *ref = data[i_ref] + (size_t)rows[i_ref] * (size_t)(2 * n_sub * j);
        const double *noise = data[i_noise] + (size_t)rows[i_noise] * (size_t)j;
        acm_real load_ref[ACM_PAPER_N_LOAD_REF];
        acm_paper_reference refs[AGENTS];
        double t0 = seconds(), t1;
        to_real(load_ref, ref, ACM_PAPER_N_LOAD_REF);
        if (acm_paper_references(load_ref, load, refs) != ACM_PAPER_OK) {
            die("acm_paper_references: not finite");
        }
        t1 = seconds();
        references_s += t1 - t0;
        for (i = 0; i < AGENTS; ++i) {
            const double *xa = x + N_AGENT_X * i;
            acm_paper_measurement m;
            acm_paper_command u;
            int status;
            for (k = 0; k < ACM_PAPER_N_Q; ++k) {
                m.q[k] = (acm_real)(xa[k] + noise[ACM_PAPER_N_Q * i + k]);
                m.q_dot[k] = (acm_real)xa[ACM_PAPER_N_Q + k];
            }
            if (yaw_jumps) {
                m.q[ACM_PAPER_Q_PSI] += (acm_real)(6.283185307179586 * (double)(j % 3 - 1));
            }
            status = acm_paper_step(&state[i], &params[i], &m, &refs[i], (acm_real)dt_control, &u);
            if (status != ACM_PAPER_OK) {
                fprintf(stderr, "sil: acm_paper_step returned %d at period %d\n", status, j);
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
        for (k = 0; k < n_in; ++k) {
            const char *name = paper_plant_period_name_in(k);
            if (kind[k] == FIXED) {
                arg[k] = data[k];
            } else if (kind[k] == HALF_STEPS) {
                arg[k] = data[k] + (size_t)rows[k] * (size_t)(2 * n_sub * j);
            } else if (kind[k] == PER_PERIOD) {
                arg[k] = data[k] + (size_t)rows[k] * (size_t)j;
            } else if (strcmp(name, "x") == 0) {
                arg[k] = x;
            } else if (strcmp(name, "t") == 0) {
                arg[k] = &t;
            } else if (strcmp(name, "dt") == 0) {
                arg[k] = &dt;
            } else if (strcmp(name, "thrust") == 0) {
                arg[k] = thrust;
            } else if (strcmp(name, "torque") == 0) {
                arg[k] = torque;
            } else if (strcmp(name, "joint_torque") == 0) {
                arg[k] = joint_torque;
            } else {
                die("an input the program does not set");
            }
        }
        res[0] = x_next;
        paper_plant_period(arg, res, iw, w, 0);
        /* the plant leaves the controller states still; the package advanced its own */
        for (i = 0; i < AGENTS; ++i) {
            for (k = 0; k < ACM_PAPER_N_STATE; ++k) {
                x_next[N_AGENT_X * i + 2 * ACM_PAPER_N_Q + k] = (double)state[i].x[k];
            }
        }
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
