/* The reference generator (6): each agent's end-effector reference from the load's desired
 * pose [x, y, z, alpha, beta] and its first three derivatives (load_ref, @PU@_N_LOAD_REF
 * entries: the pose, then its rate, acceleration and jerk). */
int @P@_references(const acm_real load_ref[@PU@_N_LOAD_REF], const acm_real load[@PU@_N_LOAD],
                   @P@_reference references[@PU@_N_AGENTS]);
