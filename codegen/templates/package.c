@HEADER@
/* The API of @P@.h around the generated functions of @P@_functions.c. */
#include <math.h>

#include "@P@.h"

/* the generated functions (CasADi's calling convention: arguments, results, no work) */
int @P@_agent_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                int mem);
int @P@_initial_state_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                         int mem);
int @P@_coordinates_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                       int mem);

static int all_finite(const acm_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

/* Each agent's reference from the generated function's (3, agents) columns. */
static void split_references(const acm_real *p, const acm_real *v, const acm_real *a,
                             @P@_reference references[@PU@_N_AGENTS])
{
    int i, k;
    for (i = 0; i < @PU@_N_AGENTS; ++i) {
        for (k = 0; k < 3; ++k) {
            references[i].p[k] = p[3 * i + k];
            references[i].v[k] = v[3 * i + k];
            references[i].a[k] = a[3 * i + k];
        }
    }
}

/* The yaw reading nearest the last one: measured + 2 pi k. Exactly the reading when k = 0,
 * so that a run without crossings is the same bits as one without unwrapping. */
static acm_real unwrap(acm_real previous, acm_real measured)
{
    const acm_real two_pi = (acm_real)6.28318530717958647692528676655900577;
    const acm_real turns = (acm_real)floor((previous - measured) / two_pi + (acm_real)0.5);
    return turns != 0 ? measured + turns * two_pi : measured;
}

int @P@_init(@P@_state *state, const @P@_measurement *measured,
             const acm_real estimates[@PU@_N_ESTIMATES])
{
    const acm_real *arg[2];
    acm_real *res[1];
    arg[0] = measured->q;
    arg[1] = estimates;
    res[0] = state->x;
    @P@_initial_state_fn(arg, res, 0, 0, 0);
    state->yaw = measured->q[@PU@_Q_PSI];
    return all_finite(state->x, @PU@_N_STATE) && isfinite(state->yaw) ? @PU@_OK
                                                                        : @PU@_NOT_FINITE;
}

int @P@_step(@P@_state *state, const @P@_params *params, const @P@_measurement *measured,
             const @P@_reference *reference, acm_real dt, @P@_command *command)
{
    acm_real q[@PU@_N_Q], rate[@PU@_N_STATE];
    const acm_real *arg[@AGENT_N_IN@];
    acm_real *res[4];
    int i;
    if (!(dt > 0)) {
        return @PU@_BAD_DT;
    }
    for (i = 0; i < @PU@_N_Q; ++i) {
        q[i] = measured->q[i];
    }
    q[@PU@_Q_PSI] = unwrap(state->yaw, measured->q[@PU@_Q_PSI]);
    arg[0] = q;
    arg[1] = measured->q_dot;
    arg[2] = state->x;
@AGENT_ARGS@
    res[0] = &command->thrust;
    res[1] = command->torque;
    res[2] = command->joint_torque;
    res[3] = rate;
    @P@_agent_fn(arg, res, 0, 0, 0);
    if (!all_finite(rate, @PU@_N_STATE) || !isfinite(command->thrust) ||
        !all_finite(command->torque, 3) || !all_finite(command->joint_torque, 3)) {
        return @PU@_NOT_FINITE;
    }
    state->yaw = q[@PU@_Q_PSI];
    /* forward Euler over the period, as the zero-order-hold loop (paper_zoh_period) */
    for (i = 0; i < @PU@_N_STATE; ++i) {
        state->x[i] += dt * rate[i];
    }
    return @PU@_OK;
}

@REFERENCES_C@

void @P@_measurement_from_quaternion(const acm_real position[3], const acm_real velocity[3],
                                     const acm_real quat[4], const acm_real omega_body[3],
                                     const acm_real joints[3], const acm_real joint_rates[3],
                                     @P@_measurement *measured)
{
    const acm_real *arg[6];
    acm_real *res[2];
    arg[0] = position;
    arg[1] = velocity;
    arg[2] = quat;
    arg[3] = omega_body;
    arg[4] = joints;
    arg[5] = joint_rates;
    res[0] = measured->q;
    res[1] = measured->q_dot;
    @P@_coordinates_fn(arg, res, 0, 0, 0);
}
