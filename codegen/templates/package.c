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
    @DECLARE initial_state_fn@
    @CALL initial_state_fn q=measured->q estimates=estimates xc=state->x@
    state->yaw = measured->q[@PU@_Q_PSI];
    return all_finite(state->x, @PU@_N_STATE) && isfinite(state->yaw) ? @PU@_OK
                                                                        : @PU@_NOT_FINITE;
}

int @P@_step(@P@_state *state, const @P@_params *params, const @P@_measurement *measured,
             const @P@_reference *reference, acm_real dt, @P@_command *command)
{
    acm_real q[@PU@_N_Q], rate[@PU@_N_STATE];
    @DECLARE agent_fn@
    int i;
    if (!(dt > 0)) {
        return @PU@_BAD_DT;
    }
    for (i = 0; i < @PU@_N_Q; ++i) {
        q[i] = measured->q[i];
    }
    q[@PU@_Q_PSI] = unwrap(state->yaw, measured->q[@PU@_Q_PSI]);
    @CALL agent_fn q=q q_dot=measured->q_dot xc=state->x p_d=reference->p v_d=reference->v a_d=reference->a arm_v_d?=reference->arm_v arm_a_d?=reference->arm_a arm_nominal=params->arm_nominal ctrl=params->ctrl obstacle=params->obstacle world=params->world thrust=&command->thrust torque=command->torque joint_torque=command->joint_torque xc_dot=rate@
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
    @DECLARE coordinates_fn@
    @CALL coordinates_fn position=position velocity=velocity quat=quat omega_body=omega_body joints=joints joint_rates=joint_rates q=measured->q q_dot=measured->q_dot@
}
