@HEADER@
/*
 * @P@: @TITLE@
 * One aerial manipulator's controller (null-space-based references, adaptive
 * backstepping for the quadrotor, adaptive arm control), as a fixed-rate discrete-time
 * controller. docs/deploying.md describes the API, the conventions and the rates.
 *
 * No heap, no globals, reentrant (all state in the caller's structs); C99 and libm only.
 * Build with -DACM_FLOAT for single precision (acm_real = float).
 */
#ifndef @PU@_H
#define @PU@_H

#ifdef __cplusplus
extern "C" {
#endif

#ifdef ACM_FLOAT
typedef float acm_real;
#else
typedef double acm_real;
#endif

/* ---- sizes, parameter and state indices ------------------------------------------- */
@DEFINES@


/* return codes */
#define @PU@_OK 0
#define @PU@_BAD_DT 1    /* dt <= 0 or not a number: nothing was changed */
#define @PU@_NOT_FINITE 2 /* a command or a state rate is not finite: the state was not advanced */

/* ---- data --------------------------------------------------------------------------- */

/* Parameters: each array is the vector of that name, indexed by the #defines above. */
typedef struct {
    acm_real arm_nominal[@PU@_N_ARM_NOMINAL]; /* the controller's model of its arm */
    acm_real ctrl[@PU@_N_CTRL];               /* gains, limits and estimate bounds */
    acm_real obstacle[@PU@_N_OBSTACLE];       /* the obstacle the NSB avoids */
    acm_real world[@PU@_N_WORLD];             /* gravity */
} @P@_params;

/* What the agent measures, in the controller's coordinates:
 * q = [x, y, z (world, m), phi, theta, psi (ZYX Euler angles, rad), eta1..3 (joints, rad)],
 * q_dot its time derivative (Euler-angle rates, not body rates: see
 * @P@_measurement_from_quaternion). */
typedef struct {
    acm_real q[@PU@_N_Q];
    acm_real q_dot[@PU@_N_Q];
} @P@_measurement;

/* The agent's desired end-effector position, velocity, acceleration (world frame). */
typedef struct {
    acm_real p[3];
    acm_real v[3];
    acm_real a[3];
@REFERENCE_MORE@} @P@_reference;

/* Commands: total thrust along body z [N], body torques [N m], joint torques [N m]. */
typedef struct {
    acm_real thrust;
    acm_real torque[3];
    acm_real joint_torque[3];
} @P@_command;

/* The controller's state: x in the order of the @PU@_STATE_* indices, and the last
 * measured yaw, unwrapped (a reading that jumps by 2 pi is brought back next to it). */
typedef struct {
    acm_real x[@PU@_N_STATE];
    acm_real yaw;
} @P@_state;

/* ---- API ------------------------------------------------------------------------------ */

/* The state at rest: NSB references at the measured coordinates, the command filter at the
 * measured roll and pitch, the estimates as given (@PU@_N_ESTIMATES, in the order of
 * @PU@_STATE_M_HAT onwards). Returns @PU@_OK, or @PU@_NOT_FINITE. */
int @P@_init(@P@_state *state, const @P@_measurement *measured,
             const acm_real estimates[@PU@_N_ESTIMATES]);

/* One control period of dt seconds: the commands to hold until the next call, from the
 * measurement now and the reference now; then the state is advanced by dt (forward Euler).
 * Call at a fixed rate: the project's zero-order-hold loop runs dt = 5 ms; 2 ms and faster
 * were measured more robust (docs/deploying.md, "Rates"). */
int @P@_step(@P@_state *state, const @P@_params *params, const @P@_measurement *measured,
             const @P@_reference *reference, acm_real dt, @P@_command *command);

@REFERENCES_H@

/* A robot's state estimate -> the controller's coordinates: position and velocity of the
 * quadrotor's centre of mass (world frame, z up), its attitude as a unit quaternion
 * [w, x, y, z] (world from body; normalised here), its body angular velocity [rad/s], the
 * joint angles and rates. */
void @P@_measurement_from_quaternion(const acm_real position[3], const acm_real velocity[3],
                                     const acm_real quat[4], const acm_real omega_body[3],
                                     const acm_real joints[3], const acm_real joint_rates[3],
                                     @P@_measurement *measured);

#ifdef __cplusplus
}
#endif

#endif /* @PU@_H */
