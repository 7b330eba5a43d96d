int @P@_references_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                      int mem);
int @P@_load_from_cables_fn(const acm_real **arg, acm_real **res, long long int *iw,
                            acm_real *w, int mem);
int @P@_end_effector_fn(const acm_real **arg, acm_real **res, long long int *iw, acm_real *w,
                        int mem);

void @P@_reference_init(@P@_reference_state *state)
{
    int i;
    for (i = 0; i < @PU@_N_FILTER; ++i) {
        state->filter[i] = 0;
    }
}

int @P@_references(@P@_reference_state *state, const @P@_params params[@PU@_N_AGENTS],
                   const acm_real load_aware[@PU@_N_LOAD_AWARE],
                   const acm_real world[@PU@_N_WORLD], const acm_real load_ref[@PU@_N_LOAD_REF],
                   const @P@_load_measurement *measured,
                   const @P@_measurement agents[@PU@_N_AGENTS], acm_real dt,
                   @P@_reference references[@PU@_N_AGENTS])
{
    acm_real p[3 * @PU@_N_AGENTS], v[3 * @PU@_N_AGENTS], a[3 * @PU@_N_AGENTS];
    acm_real arm_v[3 * @PU@_N_AGENTS], arm_a[3 * @PU@_N_AGENTS];
    acm_real rate[@PU@_N_FILTER];
    /* the agents' measurements and parameters side by side, a column each */
    acm_real q[@PU@_N_Q * @PU@_N_AGENTS], q_dot[@PU@_N_Q * @PU@_N_AGENTS];
    acm_real arm[@PU@_N_ARM_NOMINAL * @PU@_N_AGENTS], ctrl[@PU@_N_CTRL * @PU@_N_AGENTS];
    @DECLARE references_fn@
    int i, k;
    if (!(dt > 0)) {
        return @PU@_BAD_DT;
    }
    for (i = 0; i < @PU@_N_AGENTS; ++i) {
        for (k = 0; k < @PU@_N_Q; ++k) {
            q[@PU@_N_Q * i + k] = agents[i].q[k];
            q_dot[@PU@_N_Q * i + k] = agents[i].q_dot[k];
        }
        for (k = 0; k < @PU@_N_ARM_NOMINAL; ++k) {
            arm[@PU@_N_ARM_NOMINAL * i + k] = params[i].arm_nominal[k];
        }
        for (k = 0; k < @PU@_N_CTRL; ++k) {
            ctrl[@PU@_N_CTRL * i + k] = params[i].ctrl[k];
        }
    }
    @CALL references_fn load_ref=load_ref attach_position=measured->position attach_velocity=measured->velocity filter=state->filter load_aware=load_aware world=world q=q q_dot=q_dot arm_nominal=arm ctrl=ctrl p=p v=v a=a arm_v=arm_v arm_a=arm_a filter_rate=rate@
    split_references(p, v, a, references);
    for (i = 0; i < @PU@_N_AGENTS; ++i) {
        for (k = 0; k < 3; ++k) {
            references[i].arm_v[k] = arm_v[3 * i + k];
            references[i].arm_a[k] = arm_a[3 * i + k];
        }
    }
    if (!all_finite(p, 3 * @PU@_N_AGENTS) || !all_finite(v, 3 * @PU@_N_AGENTS) ||
        !all_finite(a, 3 * @PU@_N_AGENTS) || !all_finite(arm_v, 3 * @PU@_N_AGENTS) ||
        !all_finite(arm_a, 3 * @PU@_N_AGENTS) || !all_finite(rate, @PU@_N_FILTER)) {
        return @PU@_NOT_FINITE;
    }
    for (i = 0; i < @PU@_N_FILTER; ++i) {
        state->filter[i] += dt * rate[i];
    }
    return @PU@_OK;
}

void @P@_load_from_cables(const acm_real load_aware[@PU@_N_LOAD_AWARE],
                          const acm_real world[@PU@_N_WORLD],
                          const acm_real ee_position[3 * @PU@_N_AGENTS],
                          const acm_real ee_velocity[3 * @PU@_N_AGENTS],
                          const acm_real direction[3 * @PU@_N_AGENTS],
                          const acm_real direction_rate[3 * @PU@_N_AGENTS],
                          @P@_load_measurement *measured)
{
    @DECLARE load_from_cables_fn@
    @CALL load_from_cables_fn ee_position=ee_position ee_velocity=ee_velocity direction=direction direction_rate=direction_rate load_aware=load_aware world=world position=measured->position velocity=measured->velocity@
}

void @P@_end_effector(const @P@_params *params, const @P@_measurement *measured,
                      acm_real position[3], acm_real velocity[3])
{
    @DECLARE end_effector_fn@
    @CALL end_effector_fn q=measured->q q_dot=measured->q_dot arm_nominal=params->arm_nominal position=position velocity=velocity@
}
