/* ---- the load-aware reference generator (beyond the paper) --------------------------------
 * Each agent's end-effector reference from the payload's desired pose [x, y, z, alpha, beta]
 * and its first five derivatives (load_ref, @PU@_N_LOAD_REF entries), through the cable
 * forces that move the payload along it, corrected by the payload's measured motion (the
 * swing feedback). Parameters: the load_aware vector (the nominal payload, the feedback's
 * gains, the measurement model; @PU@_LOAD_AWARE_* indices) and world. */

/* The payload as measured: each cable's attachment point, position and velocity [m, m/s]
 * in the world frame; cable i at [3 i .. 3 i + 2]. */
typedef struct {
    acm_real position[3 * @PU@_N_AGENTS];
    acm_real velocity[3 * @PU@_N_AGENTS];
} @P@_load_measurement;

/* The generator's state: the swing feedback's correction filter (@PU@_N_FILTER). */
typedef struct {
    acm_real filter[@PU@_N_FILTER];
} @P@_reference_state;

/* The filter at rest (no correction). */
void @P@_reference_init(@P@_reference_state *state);

/* The references now, from the measured payload and each agent's measurement (the vehicles
 * the tilt-aware references are for, and the end-effectors the swing feedback reads, with
 * each agent's parameters: its nominal arm, rest posture and gains); then the filter advanced
 * by dt (forward Euler). Call at the controllers' rate, before each agent's step, with the
 * measurements that step reads. Each reference's arm_v, arm_a is its part for the joints
 * and the vehicle's height. Returns @PU@_OK, @PU@_BAD_DT or @PU@_NOT_FINITE (the state then
 * unchanged). */
int @P@_references(@P@_reference_state *state, const @P@_params params[@PU@_N_AGENTS],
                   const acm_real load_aware[@PU@_N_LOAD_AWARE],
                   const acm_real world[@PU@_N_WORLD], const acm_real load_ref[@PU@_N_LOAD_REF],
                   const @P@_load_measurement *measured,
                   const @P@_measurement agents[@PU@_N_AGENTS], acm_real dt,
                   @P@_reference references[@PU@_N_AGENTS]);

/* The load measurement from the cables, for a robot without motion capture: each vehicle's
 * end-effector (@P@_end_effector) and its cable's measured unit vector (end-effector to
 * attachment point) and its rate [1/s]; the attachment point is then the cable's length
 * under its static share of the weight along it. Cable i at [3 i .. 3 i + 2]. */
void @P@_load_from_cables(const acm_real load_aware[@PU@_N_LOAD_AWARE],
                          const acm_real world[@PU@_N_WORLD],
                          const acm_real ee_position[3 * @PU@_N_AGENTS],
                          const acm_real ee_velocity[3 * @PU@_N_AGENTS],
                          const acm_real direction[3 * @PU@_N_AGENTS],
                          const acm_real direction_rate[3 * @PU@_N_AGENTS],
                          @P@_load_measurement *measured);

/* An agent's end-effector position and velocity (world frame) from its measurement, through
 * the controller's nominal arm (params->arm_nominal). */
void @P@_end_effector(const @P@_params *params, const @P@_measurement *measured,
                      acm_real position[3], acm_real velocity[3]);
