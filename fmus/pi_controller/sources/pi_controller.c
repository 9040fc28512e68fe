/* PI_Controller: the bench's `pi` controller (testbench/controller/pi.py) as an FMI 2.0 co-simulation FMU, the
 * example of a controller brought as an FMU (`controller: {type: fmu, fmu: PI_Controller}`).
 *
 * The same law: PI speed control on `a` and PI yaw-rate control on `delta`, with feed-forward (`a` cancels the
 * rolling resistance friction_ff = mu*g; `delta` is the kinematic steering wheelbase * omega_ref / vx, vx
 * floored at vx_floor), clipped to the input bounds and to the rate bounds around the previous output, with
 * conditional integration (an integrator stops while its output saturates). The integral of a loop step
 * includes the current error: raw = ff + kp*e + ki*(I + e*sample_time).
 *
 * Timing: the outputs depend directly on the inputs (they are computed when read), so the master sets the
 * inputs at t_k, reads u_k and then calls fmi2DoStep(t_k, h), which commits the step: the integrators advance
 * by e*h and u_k becomes the previous output. The state (integrators, previous output) is in locals, saved
 * with the FMU state. This file is the model only; the FMI functions are the front end in fmus/common.
 */
#include <math.h>

#include "model.h"

#define MODEL_GUID "{5c2ea59b-eefa-4c36-908a-832f51a8f264}" /* = modelDescription.xml */

enum {
    VR_VX_HAT, VR_OMEGA_HAT, VR_VX_REF, VR_OMEGA_REF,                            /* inputs */
    VR_DELTA, VR_A,                                                              /* outputs */
    VR_INTEGRAL_YAW, VR_INTEGRAL_SPEED, VR_DELTA_PREV, VR_A_PREV,                /* locals: the state */
    VR_KP_SPEED, VR_KI_SPEED, VR_KP_YAW, VR_KI_YAW, VR_FRICTION_FF, VR_WHEELBASE, /* tunable parameters */
    VR_SAMPLE_TIME, VR_VX_FLOOR, VR_DELTA_MAX, VR_A_MIN, VR_A_MAX, VR_DDELTA_MAX, VR_DA_MAX,
    N_VARS
};

static const char *const NAMES[N_VARS] = {
    "vx_hat", "omega_hat", "vx_ref", "omega_ref", "delta", "a", "integral_yaw", "integral_speed", "delta_prev",
    "a_prev", "kp_speed", "ki_speed", "kp_yaw", "ki_yaw", "friction_ff", "wheelbase", "sample_time", "vx_floor",
    "delta_max", "a_min", "a_max", "ddelta_max", "da_max"};

/* Start values: the gains and bounds of testbench/controller/pi.py and testbench/envelope.py. */
static const fmi2Real START[N_VARS] = {
    1.0, 0.0, 1.0, 0.0,               /* inputs */
    0.0, 0.0,                         /* outputs (computed when read) */
    0.0, 0.0, 0.0, 0.0,               /* integrators, previous output */
    2.0, 1.0, 0.05, 0.5, 0.981, 0.25, /* kp_speed, ki_speed, kp_yaw, ki_yaw, friction_ff, wheelbase */
    1.0 / 30.0, 0.1,                  /* sample_time, vx_floor */
    0.249, -1.0, 4.0, 0.05, 0.5};     /* delta_max, a_min, a_max, ddelta_max, da_max */

static fmi2Real clip(fmi2Real x, fmi2Real lo, fmi2Real hi) { return x < lo ? lo : x > hi ? hi : x; }

/* One loop of the law: the error e, the unclipped command and the command u within the bounds. */
typedef struct {
    fmi2Real e, raw, u;
} Loop;

static void law(const fmi2Real *r, Loop *yaw, Loop *speed) {
    const fmi2Real vx = fmax(r[VR_VX_HAT], r[VR_VX_FLOOR]), h = r[VR_SAMPLE_TIME];
    yaw->e = r[VR_OMEGA_REF] - r[VR_OMEGA_HAT];
    speed->e = r[VR_VX_REF] - r[VR_VX_HAT];
    yaw->raw = r[VR_WHEELBASE] * r[VR_OMEGA_REF] / vx + r[VR_KP_YAW] * yaw->e +
               r[VR_KI_YAW] * (r[VR_INTEGRAL_YAW] + yaw->e * h);
    speed->raw = r[VR_FRICTION_FF] + r[VR_KP_SPEED] * speed->e + r[VR_KI_SPEED] * (r[VR_INTEGRAL_SPEED] + speed->e * h);
    yaw->u = clip(yaw->raw, fmax(-r[VR_DELTA_MAX], r[VR_DELTA_PREV] - r[VR_DDELTA_MAX]),
                  fmin(r[VR_DELTA_MAX], r[VR_DELTA_PREV] + r[VR_DDELTA_MAX]));
    speed->u = clip(speed->raw, fmax(r[VR_A_MIN], r[VR_A_PREV] - r[VR_DA_MAX]),
                    fmin(r[VR_A_MAX], r[VR_A_PREV] + r[VR_DA_MAX]));
}

static int initial_ok(Instance *in) {
    int i;
    for (i = VR_KP_SPEED; i < N_VARS; i++)
        if (!isfinite(in->r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], in->r[i]);
            return 0;
        }
    if (!(in->r[VR_SAMPLE_TIME] > 0.0 && in->r[VR_VX_FLOOR] > 0.0 && in->r[VR_A_MIN] <= in->r[VR_A_MAX] &&
          in->r[VR_DELTA_MAX] >= 0.0 && in->r[VR_DDELTA_MAX] >= 0.0 && in->r[VR_DA_MAX] >= 0.0)) {
        fail(in, "need sample_time > 0, vx_floor > 0, a_min <= a_max and delta_max, ddelta_max, da_max >= 0");
        return 0;
    }
    return 1;
}

/* Commit the loop step at the inputs of t: the integrators advance (unless saturated), u becomes the previous. */
static fmi2Status do_step(Instance *in, fmi2Real t, fmi2Real h) {
    Loop yaw, speed;
    fmi2Real *r = in->r;
    law(r, &yaw, &speed);
    if (!isfinite(yaw.u) || !isfinite(speed.u))
        return fail(in, "non-finite command at t=%.4f (inputs vx_hat=%g, omega_hat=%g, vx_ref=%g, omega_ref=%g)", t,
                    r[VR_VX_HAT], r[VR_OMEGA_HAT], r[VR_VX_REF], r[VR_OMEGA_REF]);
    if (yaw.u == yaw.raw) r[VR_INTEGRAL_YAW] += yaw.e * h;
    if (speed.u == speed.raw) r[VR_INTEGRAL_SPEED] += speed.e * h;
    r[VR_DELTA_PREV] = yaw.u;
    r[VR_A_PREV] = speed.u;
    return fmi2OK;
}

/* The outputs follow the inputs as they are set (direct feedthrough). */
static void computed(const Instance *in, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Loop yaw, speed;
    size_t i;
    law(in->r, &yaw, &speed);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == VR_DELTA) value[i] = yaw.u;
        if (vr[i] == VR_A) value[i] = speed.u;
    }
}

const Model MODEL = {
    .identifier = "PI_Controller", .guid = MODEL_GUID, .state_magic = 0x50494354u /* "PICT" */,
    .n_vars = N_VARS, .names = NAMES, .start = START,
    .first_output = VR_DELTA, .n_outputs = VR_KP_SPEED - VR_DELTA, .first_start = 0, .n_states = 0,
    .initial_ok = initial_ok, .do_step = do_step, .computed = computed};
