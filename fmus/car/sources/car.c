/* Passenger car: a hand-written FMI 2.0 FMU (model identifier Car), the second car the bench ships.
 *
 * The dynamic bicycle model of BARC (fmus/barc) with a passenger car's parameters (README.md) and the two
 * terms a full-size car adds: per-axle Pacejka-like lateral forces whose peak is the tyre-road friction times
 * the axle's static load, and aerodynamic drag. With s = [u_long, v_lat, r_yaw, x_pos, y_pos, yaw_angle] and the
 * inputs delta = steer_angle, a = accel_demand:
 *   alpha_f = delta - atan((v_lat + l_front r_yaw) / u_long),  alpha_r = -atan((v_lat - l_rear r_yaw) / u_long)
 *   F_f = tyre_mu m g l_rear / L sin(tyre_c atan(tyre_b_front alpha_f)),  F_r likewise with l_front, tyre_b_rear
 *   du/dt = a - F_f sin(delta) / m - c_rr g - air_density cda u|u| / (2 m) + r v_lat
 *   dv/dt = (F_f cos(delta) + F_r) / m - r u,  dr/dt = (l_front F_f cos(delta) - l_rear F_r) / yaw_inertia
 * integrated over each communication step by fixed-step RK4 with n = max(1, ceil(h / max_internal_step - 1e-9))
 * equal sub-steps. Low speed and standstill as BARC's (below u_long_low the slip angles are those at
 * u_long_low with the kinematic steering kept; the car never reverses). Errors as BARC's: a non-finite input or
 * state or a bad parameter makes the step fail with the reason logged and the state where it was.
 */
#include <math.h>
#include <string.h>

#include "model.h"

#define MODEL_GUID "{b2e0f2b0-a95c-4d35-ae1f-5d52829454ed}" /* = modelDescription.xml */

/* Value references = indices into Instance.r (the order of modelDescription.xml). */
enum {
    VR_DELTA, VR_A,                                                     /* inputs */
    VR_U, VR_V, VR_R, VR_X, VR_Y, VR_PSI,                               /* outputs = the state */
    VR_M, VR_IZ, VR_LF, VR_LR, VR_BF, VR_BR, VR_C, VR_MU, VR_CRR, VR_CDA, VR_RHO, VR_G, /* tunable parameters */
    VR_MAX_INTERNAL_STEP, VR_U_LOW,
    VR_U0, VR_V0, VR_R0, VR_X0, VR_Y0, VR_PSI0,                         /* fixed: initial state */
    N_VARS
};
#define N_STATES 6
#define REST_RATE 100.0 /* 1/s: at rest du/dt >= 0; a state below u = 0 returns to rest at this rate */
#define MAX_SUBSTEPS 10000000.0

static const char *const NAMES[N_VARS] = {
    "steer_angle", "accel_demand", "u_long", "v_lat", "r_yaw", "x_pos", "y_pos", "yaw_angle", "mass",
    "yaw_inertia", "l_front", "l_rear", "tyre_b_front", "tyre_b_rear", "tyre_c", "tyre_mu", "c_rr", "cda",
    "air_density", "gravity", "max_internal_step", "u_long_low", "u_long_0", "v_lat_0", "r_yaw_0", "x_pos_0",
    "y_pos_0", "yaw_angle_0"};

static const fmi2Real START[N_VARS] = {
    0.0, 0.0, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1500.0, 2500.0, 1.2, 1.5, 10.0, 12.0, 1.9, 1.0, 0.012, 0.7, 1.2,
    9.81, 1e-3, 0.5, 15.0, 0.0, 0.0, 0.0, 0.0, 0.0};

/* ---------------------------------------------------------------- model */

static void derivatives(const fmi2Real *r, fmi2Real cd, fmi2Real sd, fmi2Real td, const fmi2Real s[N_STATES],
                        fmi2Real ds[N_STATES]) {
    const fmi2Real u = s[0], v = s[1], om = s[2], psi = s[5], low = r[VR_U_LOW];
    const fmi2Real wheelbase = r[VR_LF] + r[VR_LR], load = r[VR_MU] * r[VR_M] * r[VR_G] / wheelbase;
    const fmi2Real cp = cos(psi), sp = sin(psi);
    fmi2Real alpha_f, alpha_r, fyf, fyr;
    if (!(u < low)) {
        alpha_f = r[VR_DELTA] - atan((v + r[VR_LF] * om) / u);
        alpha_r = -atan((v - r[VR_LR] * om) / u);
    } else {
        alpha_f = atan(fmax(u, 0.0) * td / low) - atan((v + r[VR_LF] * om) / low);
        alpha_r = -atan((v - r[VR_LR] * om) / low);
    }
    fyf = load * r[VR_LR] * sin(r[VR_C] * atan(r[VR_BF] * alpha_f));
    fyr = load * r[VR_LF] * sin(r[VR_C] * atan(r[VR_BR] * alpha_r));
    ds[0] = r[VR_A] - fyf * sd / r[VR_M] - r[VR_CRR] * r[VR_G] - 0.5 * r[VR_RHO] * r[VR_CDA] * u * fabs(u) / r[VR_M]
            + om * v;
    if (u <= 0.0) ds[0] = fmax(ds[0], 0.0) - u * REST_RATE;
    ds[1] = (fyf * cd + fyr) / r[VR_M] - om * u;
    ds[2] = (fyf * r[VR_LF] * cd - fyr * r[VR_LR]) / r[VR_IZ];
    ds[3] = u * cp - v * sp;
    ds[4] = u * sp + v * cp;
    ds[5] = om;
}

static int parameters_ok(Instance *in) {
    int i;
    for (i = VR_M; i <= VR_PSI0; i++)
        if (!isfinite(in->r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], in->r[i]);
            return 0;
        }
    for (i = VR_M; i <= VR_U_LOW; i++)
        if (!(in->r[i] > 0.0) && i != VR_CRR && i != VR_CDA) {
            fail(in, "parameter %s=%g must be > 0", NAMES[i], in->r[i]);
            return 0;
        }
    if (in->r[VR_CRR] < 0.0 || in->r[VR_CDA] < 0.0) {
        fail(in, "c_rr=%g and cda=%g must be >= 0", in->r[VR_CRR], in->r[VR_CDA]);
        return 0;
    }
    return 1;
}

static int state_finite(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s[i])) {
            fail(in, "non-finite state %s=%g at t=%.4f", NAMES[VR_U + i], s[i], t);
            return 0;
        }
    return 1;
}

static int state_ok(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    if (!state_finite(in, s, t)) return 0;
    if (s[0] < 0.0) {
        fail(in, "u_long=%.4g m/s at t=%.4f: the car drives forward only (u_long >= 0)", s[0], t);
        return 0;
    }
    return 1;
}

static int initial_ok(Instance *in) { return parameters_ok(in) && state_ok(in, &in->r[VR_U], in->time); }

static fmi2Status do_step(Instance *in, fmi2Real t, fmi2Real h) {
    fmi2Real s[N_STATES], k1[N_STATES], k2[N_STATES], k3[N_STATES], k4[N_STATES], tmp[N_STATES];
    fmi2Real cd, sd, td, dt, n_real;
    long n, k;
    int i;
    if (!isfinite(in->r[VR_DELTA]) || !isfinite(in->r[VR_A]))
        return fail(in, "non-finite input steer_angle=%g, accel_demand=%g at t=%.4f; state not advanced",
                    in->r[VR_DELTA], in->r[VR_A], t);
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
    memcpy(s, &in->r[VR_U], sizeof s);
    for (k = 0; k < n; k++) {
        derivatives(in->r, cd, sd, td, s, k1);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(in->r, cd, sd, td, tmp, k2);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(in->r, cd, sd, td, tmp, k3);
        for (i = 0; i < N_STATES; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(in->r, cd, sd, td, tmp, k4);
        for (i = 0; i < N_STATES; i++) s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (s[0] < 0.0) s[0] = 0.0;
        if (!state_ok(in, s, t + (fmi2Real)(k + 1) * dt)) {
            fail(in, "fmi2DoStep failed in sub-step %ld of %ld (t=%g, h=%g); state not advanced", k + 1, n, t, h);
            in->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    memcpy(&in->r[VR_U], s, sizeof s);
    return fmi2OK;
}

static int state_derivatives(Instance *in, fmi2Real ds[]) {
    if (!isfinite(in->r[VR_DELTA]) || !isfinite(in->r[VR_A])) {
        fail(in, "non-finite input steer_angle=%g, accel_demand=%g at t=%.4f", in->r[VR_DELTA], in->r[VR_A],
             in->time);
        return 0;
    }
    if (!parameters_ok(in) || !state_finite(in, &in->r[VR_U], in->time)) return 0;
    derivatives(in->r, cos(in->r[VR_DELTA]), sin(in->r[VR_DELTA]), tan(in->r[VR_DELTA]), &in->r[VR_U], ds);
    return 1;
}

const Model MODEL = {
    .identifier = "Car", .guid = MODEL_GUID, .state_magic = 0x43415231u /* "CAR1" */,
    .n_vars = N_VARS, .names = NAMES, .start = START,
    .first_output = VR_U, .n_outputs = N_STATES, .first_start = VR_U0, .n_states = N_STATES,
    .initial_ok = initial_ok, .do_step = do_step, .derivatives = state_derivatives};
