/* BARC 1/10 race car: a hand-written FMI 2.0 co-simulation FMU (model identifier BARC).
 *
 * Dynamic bicycle model with Pacejka-like lateral tyre forces and a rolling-resistance deceleration
 * (docs/model.md), integrated over each communication step by fixed-step RK4 with n equal sub-steps,
 * n = max(1, ceil(h / max_internal_step - 1e-9)): the same equations, operation order and integrator as
 * testbench/plant/barc.py, so both agree to round-off.
 *
 * Low speed and standstill (docs/model.md): below vx_low the slip angles are evaluated at vx_low with the
 * steering angle atan(vx tan(delta) / vx_low), so the tyres hold the car on the kinematic bicycle's state
 * (rest at vx = 0) instead of dividing by vx; the car never reverses: at rest (vx <= 0) dvx/dt >= 0 (rolling
 * resistance and a braking a < 0 hold it), and a sub-step that ends below vx = 0 ends at rest. At vx >= vx_low
 * the equations are the dynamic model's exactly.
 *
 * Errors: a non-finite input or state, or a bad parameter, makes fmi2DoStep log the reason, return fmi2Error
 * and leave the state where it was; the instance is then in the error state (getters, fmi2Reset,
 * fmi2SetFMUstate, fmi2Terminate still work).
 * This file is the model only, for co-simulation (do_step) and model exchange (state_derivatives: the same
 * equations and checks, integrated by the host); the FMI functions are the front ends in fmus/common
 * (fmi2_slave.c, fmi3_slave.c over slave.c), driven by MODEL below.
 */
#include <math.h>
#include <string.h>

#include "model.h"

#define MODEL_GUID "{0a30563a-bbba-4007-9ae6-6d8f85ec59cc}" /* = modelDescription.xml */

/* Value references = indices into Instance.r (the order of modelDescription.xml). */
enum {
    VR_DELTA, VR_A,                                                     /* inputs */
    VR_VX, VR_VY, VR_OMEGA, VR_X, VR_Y, VR_PSI,                         /* outputs = the state */
    VR_M, VR_I, VR_LF, VR_LR, VR_B, VR_C, VR_D, VR_MU, VR_G,            /* tunable parameters */
    VR_MAX_INTERNAL_STEP, VR_VX_LOW,
    VR_VX0, VR_VY0, VR_OMEGA0, VR_X0, VR_Y0, VR_PSI0,                   /* fixed: initial state */
    N_VARS
};
#define N_STATES 6
#define REST_RATE 100.0 /* 1/s: at rest dvx/dt >= 0; a state below vx = 0 (a model-exchange host stepping through a
                          * stop) returns to rest at this rate instead of staying there */
#define MAX_SUBSTEPS 10000000.0 /* refuse steps that would take minutes (h / max_internal_step too large) */

static const char *const NAMES[N_VARS] = {
    "delta", "a", "vx", "vy", "omega", "X", "Y", "psi", "m", "I", "lf", "lr", "b", "c", "d", "mu", "g",
    "max_internal_step", "vx_low", "vx0", "vy0", "omega0", "X0", "Y0", "psi0"};

/* Start values; the outputs start at the initial state. */
static const fmi2Real START[N_VARS] = {
    0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.98, 0.03, 0.125, 0.125, 6.0, 1.6, 7.76, 0.1, 9.81,
    1e-3, 0.05, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0};

/* ---------------------------------------------------------------- model */

/* Time derivative of s = [vx, vy, omega, X, Y, psi] with the inputs held (cd, sd, td = cos, sin, tan of
 * delta). Below vx_low the slip angles are those at vx_low with the kinematic steering kept (see above). */
static void derivatives(const fmi2Real *r, fmi2Real cd, fmi2Real sd, fmi2Real td, const fmi2Real s[N_STATES],
                        fmi2Real ds[N_STATES]) {
    const fmi2Real vx = s[0], vy = s[1], om = s[2], psi = s[5], low = r[VR_VX_LOW];
    const fmi2Real cp = cos(psi), sp = sin(psi);
    fmi2Real alpha_f, alpha_r, fyf, fyr;
    if (!(vx < low)) { /* the dynamic model */
        alpha_f = r[VR_DELTA] - atan((vy + r[VR_LF] * om) / vx);
        alpha_r = -atan((vy - r[VR_LR] * om) / vx);
    } else { /* low speed: the slip angles at vx_low, the kinematic steering kept */
        alpha_f = atan(fmax(vx, 0.0) * td / low) - atan((vy + r[VR_LF] * om) / low);
        alpha_r = -atan((vy - r[VR_LR] * om) / low);
    }
    fyf = r[VR_D] * sin(r[VR_C] * atan(r[VR_B] * alpha_f));
    fyr = r[VR_D] * sin(r[VR_C] * atan(r[VR_B] * alpha_r));
    ds[0] = r[VR_A] - fyf * sd / r[VR_M] - r[VR_MU] * r[VR_G] + om * vy;
    if (vx <= 0.0) ds[0] = fmax(ds[0], 0.0) - vx * REST_RATE; /* held at rest (see REST_RATE) */
    ds[1] = (fyf * cd + fyr) / r[VR_M] - om * vx;
    ds[2] = (fyf * r[VR_LF] * cd - fyr * r[VR_LR]) / r[VR_I];
    ds[3] = vx * cp - vy * sp;
    ds[4] = vx * sp + vy * cp;
    ds[5] = om;
}

/* Parameters the equations can run with; returns 0 after logging the first bad one. */
static int parameters_ok(Instance *in) {
    int i;
    for (i = VR_M; i <= VR_PSI0; i++)
        if (!isfinite(in->r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], in->r[i]);
            return 0;
        }
    if (!(in->r[VR_M] > 0.0 && in->r[VR_I] > 0.0 && in->r[VR_MAX_INTERNAL_STEP] > 0.0 && in->r[VR_VX_LOW] > 0.0)) {
        fail(in, "m=%g, I=%g, max_internal_step=%g and vx_low=%g must be > 0", in->r[VR_M], in->r[VR_I],
             in->r[VR_MAX_INTERNAL_STEP], in->r[VR_VX_LOW]);
        return 0;
    }
    return 1;
}

/* The state s at time t is finite; otherwise logs why and returns 0. */
static int state_finite(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s[i])) {
            fail(in, "non-finite state %s=%g at t=%.4f", NAMES[VR_VX + i], s[i], t);
            return 0;
        }
    return 1;
}

/* The state s at time t is finite and vx >= 0; otherwise logs why and returns 0. */
static int state_ok(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    if (!state_finite(in, s, t)) return 0;
    if (s[0] < 0.0) {
        fail(in, "vx=%.4g m/s at t=%.4f: the car drives forward only (vx >= 0)", s[0], t);
        return 0;
    }
    return 1;
}

static int initial_ok(Instance *in) { return parameters_ok(in) && state_ok(in, &in->r[VR_VX], in->time); }

static fmi2Status do_step(Instance *in, fmi2Real t, fmi2Real h) {
    fmi2Real s[N_STATES], k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], tmp[N_STATES];
    fmi2Real cd, sd, td, dt, n_real;
    long n, k;
    int i;
    if (!isfinite(in->r[VR_DELTA]) || !isfinite(in->r[VR_A]))
        return fail(in, "non-finite input delta=%g, a=%g at t=%.4f; state not advanced", in->r[VR_DELTA],
                    in->r[VR_A], t);
    if (!parameters_ok(in)) return fmi2Error;
    n_real = ceil(h / in->r[VR_MAX_INTERNAL_STEP] - 1e-9);
    if (n_real > MAX_SUBSTEPS)
        return fail(in, "fmi2DoStep: h=%g needs %g sub-steps of max_internal_step=%g (limit %g)", h, n_real,
                    in->r[VR_MAX_INTERNAL_STEP], MAX_SUBSTEPS);
    n = n_real < 1.0 ? 1 : (long)n_real;
    dt = h / (fmi2Real)n;
    cd = cos(in->r[VR_DELTA]);
    sd = sin(in->r[VR_DELTA]);
    td = tan(in->r[VR_DELTA]);
    memcpy(s, &in->r[VR_VX], sizeof s);
    for (k = 0; k < n; k++) {
        derivatives(in->r, cd, sd, td, s, k1);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(in->r, cd, sd, td, tmp, k2);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(in->r, cd, sd, td, tmp, k3);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(in->r, cd, sd, td, tmp, k4);
        for (i = 0; i < N_STATES; i++) s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (s[0] < 0.0) s[0] = 0.0; /* the car stopped inside this sub-step */
        if (!state_ok(in, s, t + (fmi2Real)(k + 1) * dt)) {
            fail(in, "fmi2DoStep failed in sub-step %ld of %ld (t=%g, h=%g, delta=%g, a=%g); state not advanced",
                 k + 1, n, t, h, in->r[VR_DELTA], in->r[VR_A]);
            in->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    memcpy(&in->r[VR_VX], s, sizeof s);
    return fmi2OK;
}

/* Model exchange: the derivatives at the state in in->r, with the checks of a step. The host integrates: a
 * step through a stop may end a little below vx = 0, where the car is at rest (dvx/dt >= 0, the slip angles
 * at vx = 0), so only a non-finite state is an error here. */
static int state_derivatives(Instance *in, fmi2Real ds[]) {
    if (!isfinite(in->r[VR_DELTA]) || !isfinite(in->r[VR_A])) {
        fail(in, "non-finite input delta=%g, a=%g at t=%.4f", in->r[VR_DELTA], in->r[VR_A], in->time);
        return 0;
    }
    if (!parameters_ok(in) || !state_finite(in, &in->r[VR_VX], in->time)) return 0;
    derivatives(in->r, cos(in->r[VR_DELTA]), sin(in->r[VR_DELTA]), tan(in->r[VR_DELTA]), &in->r[VR_VX], ds);
    return 1;
}

const Model MODEL = {
    .identifier = "BARC", .guid = MODEL_GUID, .state_magic = 0x42415243u /* "BARC" */,
    .n_vars = N_VARS, .names = NAMES, .start = START,
    .first_output = VR_VX, .n_outputs = N_STATES, .first_start = VR_VX0, .n_states = N_STATES,
    .initial_ok = initial_ok, .do_step = do_step, .derivatives = state_derivatives};
