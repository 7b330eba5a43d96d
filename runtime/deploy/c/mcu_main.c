/* A minimal firmware image for the Cortex-M7 build of a controller package (make mcu): it
 * calls every entry point once, so that the linker keeps them and the libm functions they
 * need, and the image's size and call graph are the package's on a microcontroller.
 * -DACM_LOAD_AWARE selects the load-aware package, else the paper's. Not run: runtime/deploy/mcu.py
 * only measures it.
 */
#ifdef ACM_LOAD_AWARE
#include "acm_load_aware.h"
#define P(name) acm_load_aware_##name
#define PU(name) ACM_LOAD_AWARE_##name
#else
#include "acm_paper.h"
#define P(name) acm_paper_##name
#define PU(name) ACM_PAPER_##name
#endif

static P(params) params;
static P(state) state;

int main(void)
{
    P(measurement) measured = {{0}, {0}};
    P(reference) references[PU(N_AGENTS)];
    P(command) command;
    const acm_real load_ref[PU(N_LOAD_REF)] = {0};
    const acm_real estimates[PU(N_ESTIMATES)] = {0};
    const acm_real quat[4] = {1, 0, 0, 0};
    const acm_real zero[3] = {0, 0, 0};
    P(measurement_from_quaternion)(zero, zero, quat, zero, zero, zero, &measured);
    P(init)(&state, &measured, estimates);
#ifdef ACM_LOAD_AWARE
    {
        const acm_real load_aware[PU(N_LOAD_AWARE)] = {0};
        const acm_real world[PU(N_WORLD)] = {0};
        acm_real ee[3 * PU(N_AGENTS)] = {0}, ee_dot[3 * PU(N_AGENTS)] = {0};
        const acm_real cable[3 * PU(N_AGENTS)] = {0};
        P(load_measurement) load;
        P(reference_state) generator;
        P(params) team[PU(N_AGENTS)];
        P(measurement) agents[PU(N_AGENTS)];
        int i;
        for (i = 0; i < PU(N_AGENTS); ++i) {
            team[i] = params;
            agents[i] = measured;
        }
        P(end_effector)(&params, &measured, ee, ee_dot);
        P(load_from_cables)(load_aware, world, ee, ee_dot, cable, cable, &load);
        P(reference_init)(&generator);
        P(references)(&generator, team, load_aware, world, load_ref, &load, agents,
                      (acm_real)0.005, references);
    }
#else
    {
        const acm_real load[PU(N_LOAD)] = {0};
        P(references)(load_ref, load, references);
    }
#endif
    return P(step)(&state, &params, &measured, &references[0], (acm_real)0.005, &command);
}
