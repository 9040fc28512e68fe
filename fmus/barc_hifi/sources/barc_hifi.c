/* BARC_HiFi: a higher-fidelity BARC 1/10 race car, hand-written FMI 2.0 co-simulation FMU.
 *
 * The BARC dynamic bicycle model (docs/model.md) plus
 *   - a first-order steering servo with a rate limit (tau_steer, steer_rate_max),
 *   - a first-order motor lag on the acceleration command (tau_motor),
 *   - longitudinal load transfer (h_cg): the normal loads follow the longitudinal acceleration and the tyre
 *     peak force scales with the normal load (tyre_d at the static load),
 *   - a combined-slip limit (friction ellipse): traction is limited to the peak force and the lateral force
 *     is scaled by sqrt(1 - (Fx/D)^2).
 * The equations are in ../README.md. The commands are held over a communication step, so the actuator
 * positions have a closed form over the step (a ramp at the rate limit, then an exponential), evaluated
 * exactly at the stage times of the RK4 integrator of the vehicle states. RK4 takes n = max(1, ceil(h /
 * max_internal_step - 1e-9)) equal sub-steps, except where an actuator moves faster than a sub-step resolves:
 * a sub-step then ends on the ramp's end and the exponential is followed with sub-steps that start at its
 * time constant and double. A lag of 0 means none, and a tiny lag is neither stiff nor under-resolved, so
 * with tau -> 0 the plant converges to BARC's instantaneous actuators.
 *
 * Low speed and standstill as BARC (../../barc/sources/barc.c): below v_long_low the slip angles are evaluated
 * at v_long_low with the steering angle atan(v_long tan(delta) / v_long_low) (the kinematic bicycle's state is
 * the no-slip state, rest at v_long = 0); at rest dv_long/dt >= 0 (rolling resistance and braking hold the car,
 * never reverse it) and a sub-step that ends below v_long = 0 ends at rest.
 *
 * Safe region: every sub-step must keep the state finite and both normal loads > 0 (no wheel lift). Otherwise
 * fmi2DoStep logs the reason, returns fmi2Error and leaves the state where it was; the instance is then in the
 * error state (getters, fmi2Reset, fmi2SetFMUstate, fmi2Terminate still work). This file is the model only; the
 * FMI functions are the FMI 2.0 front end in fmus/common (fmi2_slave.c over slave.c), driven by MODEL below.
 */
#include <math.h>
#include <string.h>

#include "model.h"

#define MODEL_GUID "{47eef3eb-2668-411d-b333-e3d885a62a3f}" /* = modelDescription.xml */

/* Value references = indices into Instance.r (the order of modelDescription.xml). */
enum {
    VR_STEERING_CMD, VR_ACCEL_CMD,                                              /* inputs */
    VR_V_LONG, VR_V_LAT, VR_YAW_RATE, VR_POS_X, VR_POS_Y, VR_HEADING,           /* outputs = the state */
    VR_STEERING_ACTUAL, VR_ACCEL_ACTUAL,
    VR_LOAD_FRONT, VR_LOAD_REAR,                                                /* outputs computed on read */
    VR_MASS, VR_YAW_INERTIA, VR_L_FRONT, VR_L_REAR, VR_TYRE_B, VR_TYRE_C, VR_TYRE_D, /* tunable parameters */
    VR_ROLLING_RESISTANCE, VR_GRAVITY, VR_H_CG, VR_TAU_STEER, VR_STEER_RATE_MAX, VR_TAU_MOTOR,
    VR_DRIVE_SPLIT, VR_COMBINED_SLIP, VR_MAX_INTERNAL_STEP, VR_V_LONG_LOW,
    VR_V_LONG_0, VR_V_LAT_0, VR_YAW_RATE_0, VR_POS_X_0, VR_POS_Y_0, VR_HEADING_0, /* fixed: initial state */
    VR_STEERING_ACTUAL_0, VR_ACCEL_ACTUAL_0,
    N_VARS
};
#define N_STATES 8  /* v_long .. accel_actual */
#define N_VEHICLE 6 /* v_long .. heading: integrated by RK4; the actuators have a closed form */
#define REST_RATE 100.0 /* 1/s: at rest dvx/dt >= 0; a state below vx = 0 (a model-exchange host stepping through a
                          * stop) returns to rest at this rate instead of staying there */
#define MAX_SUBSTEPS 10000000.0 /* refuse steps that would take minutes (h / max_internal_step too large) */
#define MIN_SUBSTEP_FRACTION 1e-9 /* shortest sub-step (fast actuator transients), relative to the nominal */

static const char *const NAMES[N_VARS] = {
    "steering_cmd", "accel_cmd", "v_long", "v_lat", "yaw_rate", "pos_x", "pos_y", "heading", "steering_actual",
    "accel_actual", "load_front", "load_rear", "mass", "yaw_inertia", "l_front", "l_rear", "tyre_b", "tyre_c",
    "tyre_d", "rolling_resistance", "gravity", "h_cg", "tau_steer", "steer_rate_max", "tau_motor", "drive_split",
    "combined_slip", "max_internal_step", "v_long_low", "v_long_0", "v_lat_0", "yaw_rate_0", "pos_x_0",
    "pos_y_0", "heading_0", "steering_actual_0", "accel_actual_0"};

/* Start values; the state outputs start at the initial state (the loads are computed when read). */
static const fmi2Real START[N_VARS] = {
    0.0, 0.0,                                    /* inputs */
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,      /* state */
    0.0, 0.0,                                    /* loads (unused) */
    1.98, 0.03, 0.125, 0.125, 6.0, 1.6, 7.76,    /* vehicle and tyre */
    0.1, 9.81, 0.05, 0.05, 3.0, 0.1, 0.5, 1.0,   /* rolling resistance .. combined_slip */
    1e-3, 0.05,                                  /* integrator, safe region */
    1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};     /* initial state */

/* ---------------------------------------------------------------- model */

/* An actuator over one communication step: x' = clip((u - x)/tau, -rate, rate) from x(0) = x0 with the
 * command u held. Closed form: a ramp at the rate limit until |u - x| = rate*tau (time t_ramp), then
 * x = u -/+ rate*tau exp(-(t - t_ramp)/tau). tau = 0: no lag (only the ramp); rate = HUGE_VAL: no rate limit. */
typedef struct {
    fmi2Real x0, u, tau, rate, t_ramp;
} Actuator;

static Actuator actuator(fmi2Real x0, fmi2Real u, fmi2Real tau, fmi2Real rate) {
    const fmi2Real e = fabs(u - x0), band = rate * tau; /* band is NaN for rate = inf, tau = 0: no ramp */
    Actuator a;
    a.x0 = x0, a.u = u, a.tau = tau, a.rate = rate;
    a.t_ramp = e > band ? (e - band) / rate : 0.0;
    return a;
}

/* Position at time t >= 0 into the step. */
static fmi2Real actuator_at(const Actuator *a, fmi2Real t) {
    const fmi2Real e0 = a->u - a->x0;
    fmi2Real e = fabs(e0);
    if (a->t_ramp > 0.0) {
        if (t <= a->t_ramp) return a->x0 + copysign(a->rate * t, e0);
        e = a->rate * a->tau;
    }
    if (a->tau <= 0.0) return a->u;
    return a->u - copysign(e * exp(-(t - a->t_ramp) / a->tau), e0);
}

/* The longest sub-step from t (at most dt) that resolves the actuator's motion for RK4: it lands on the end
 * of the ramp (a kink), then starts at tau and doubles (a transient faster than a sub-step is followed). */
static fmi2Real actuator_substep(const Actuator *a, fmi2Real t, fmi2Real dt) {
    if (a->u == a->x0) return dt;
    if (t < a->t_ramp) return fmin(dt, a->t_ramp - t);
    if (a->tau > 0.0) return fmin(dt, fmax(a->tau, t - a->t_ramp));
    return dt;
}

/* Normal loads [N] under the longitudinal specific force ax = accel - rolling_resistance*gravity; at rest
 * (v_long <= 0) the car does not decelerate: ax = max(accel - rolling_resistance*gravity, 0). */
static void normal_loads(const fmi2Real *r, fmi2Real v_long, fmi2Real accel, fmi2Real *fz_front,
                         fmi2Real *fz_rear) {
    const fmi2Real wheelbase = r[VR_L_FRONT] + r[VR_L_REAR];
    const fmi2Real ax_moving = accel - r[VR_ROLLING_RESISTANCE] * r[VR_GRAVITY];
    const fmi2Real ax = v_long <= 0.0 && ax_moving < 0.0 ? 0.0 : ax_moving;
    *fz_front = r[VR_MASS] * (r[VR_GRAVITY] * r[VR_L_REAR] - ax * r[VR_H_CG]) / wheelbase;
    *fz_rear = r[VR_MASS] * (r[VR_GRAVITY] * r[VR_L_FRONT] + ax * r[VR_H_CG]) / wheelbase;
}

/* Drive force fx of one axle limited to its peak force |peak|, and the lateral peak left (friction ellipse). */
static fmi2Real lateral_peak(const fmi2Real *r, fmi2Real peak, fmi2Real *fx) {
    if (r[VR_COMBINED_SLIP] == 0.0) return peak;
    peak = fabs(peak);
    if (*fx > peak) *fx = peak;
    if (*fx < -peak) *fx = -peak;
    return sqrt(peak * peak - *fx * *fx);
}

/* Time derivative of the vehicle state s = [v_long, v_lat, yaw_rate, pos_x, pos_y, heading] at the actual
 * steering angle delta and acceleration accel (below v_long_low: the low-speed slip angles, see above). */
static void derivatives(const fmi2Real *r, fmi2Real delta, fmi2Real accel, const fmi2Real s[N_VEHICLE],
                        fmi2Real ds[N_VEHICLE]) {
    const fmi2Real vx = s[0], vy = s[1], om = s[2], psi = s[5], low = r[VR_V_LONG_LOW];
    const fmi2Real m = r[VR_MASS], lf = r[VR_L_FRONT], lr = r[VR_L_REAR], wheelbase = lf + lr;
    const fmi2Real cd = cos(delta), sd = sin(delta), cp = cos(psi), sp = sin(psi);
    fmi2Real fzf, fzr, fxf = r[VR_DRIVE_SPLIT] * m * accel, fxr = (1.0 - r[VR_DRIVE_SPLIT]) * m * accel;
    fmi2Real dyf, dyr, alpha_f, alpha_r, fyf, fyr;
    normal_loads(r, vx, accel, &fzf, &fzr);
    /* peak force per axle, tyre_d at the static load m g l_{r,f} / L */
    dyf = lateral_peak(r, r[VR_TYRE_D] * fzf * wheelbase / (m * r[VR_GRAVITY] * lr), &fxf);
    dyr = lateral_peak(r, r[VR_TYRE_D] * fzr * wheelbase / (m * r[VR_GRAVITY] * lf), &fxr);
    alpha_f = vx < low ? atan(fmax(vx, 0.0) * tan(delta) / low) - atan((vy + lf * om) / low)
                       : delta - atan((vy + lf * om) / vx);
    alpha_r = -atan((vy - lr * om) / (vx < low ? low : vx));
    fyf = dyf * sin(r[VR_TYRE_C] * atan(r[VR_TYRE_B] * alpha_f));
    fyr = dyr * sin(r[VR_TYRE_C] * atan(r[VR_TYRE_B] * alpha_r));
    ds[0] = (fxf + fxr - fyf * sd) / m - r[VR_ROLLING_RESISTANCE] * r[VR_GRAVITY] + om * vy;
    if (vx <= 0.0) ds[0] = fmax(ds[0], 0.0) - vx * REST_RATE; /* held at rest (see REST_RATE) */
    ds[1] = (fyf * cd + fyr) / m - om * vx;
    ds[2] = (fyf * lf * cd - fyr * lr) / r[VR_YAW_INERTIA];
    ds[3] = vx * cp - vy * sp;
    ds[4] = vx * sp + vy * cp;
    ds[5] = om;
}

/* Parameters the equations can run with; returns 0 after logging the first bad one. */
static int parameters_ok(Instance *in) {
    const fmi2Real *r = in->r;
    int i;
    for (i = VR_MASS; i < N_VARS; i++)
        if (!isfinite(r[i])) {
            fail(in, "parameter %s=%g is not finite", NAMES[i], r[i]);
            return 0;
        }
    for (i = VR_MASS; i <= VR_V_LONG_LOW; i++) {
        const int positive = i == VR_MASS || i == VR_YAW_INERTIA || i == VR_L_FRONT || i == VR_L_REAR ||
                             i == VR_GRAVITY || i == VR_STEER_RATE_MAX || i == VR_MAX_INTERNAL_STEP ||
                             i == VR_V_LONG_LOW;
        const int non_negative = i == VR_H_CG || i == VR_TAU_STEER || i == VR_TAU_MOTOR;
        if ((positive && !(r[i] > 0.0)) || (non_negative && !(r[i] >= 0.0))) {
            fail(in, "parameter %s=%g must be %s", NAMES[i], r[i], positive ? "> 0" : ">= 0");
            return 0;
        }
    }
    if (!(r[VR_DRIVE_SPLIT] >= 0.0 && r[VR_DRIVE_SPLIT] <= 1.0)) {
        fail(in, "parameter drive_split=%g must be in [0, 1] (front share of the drive force)", r[VR_DRIVE_SPLIT]);
        return 0;
    }
    if (r[VR_COMBINED_SLIP] != 0.0 && r[VR_COMBINED_SLIP] != 1.0) {
        fail(in, "parameter combined_slip=%g must be 0 (off) or 1 (friction ellipse)", r[VR_COMBINED_SLIP]);
        return 0;
    }
    return 1;
}

/* The state s at time t is finite, v_long >= 0 and both normal loads > 0; else logs why, returns 0. */
static int state_ok(Instance *in, const fmi2Real s[N_STATES], fmi2Real t) {
    fmi2Real fzf, fzr;
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s[i])) {
            fail(in, "non-finite state %s=%g at t=%.4f", NAMES[VR_V_LONG + i], s[i], t);
            return 0;
        }
    if (s[0] < 0.0) {
        fail(in, "v_long=%.4g m/s at t=%.4f: the car drives forward only (v_long >= 0)", s[0], t);
        return 0;
    }
    normal_loads(in->r, s[0], s[VR_ACCEL_ACTUAL - VR_V_LONG], &fzf, &fzr);
    if (!(fzf > 0.0 && fzr > 0.0)) {
        fail(in, "wheel lift at t=%.4f: normal loads front %.4g N, rear %.4g N at accel_actual=%g m/s2 "
                 "(h_cg=%g m)", t, fzf, fzr, s[VR_ACCEL_ACTUAL - VR_V_LONG], in->r[VR_H_CG]);
        return 0;
    }
    return 1;
}

static int initial_ok(Instance *in) { return parameters_ok(in) && state_ok(in, &in->r[VR_V_LONG], in->time); }

/* The normal loads, outputs computed on read. */
static void computed(const Instance *in, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    fmi2Real fz[2];
    size_t i;
    normal_loads(in->r, in->r[VR_V_LONG], in->r[VR_ACCEL_ACTUAL], &fz[0], &fz[1]);
    for (i = 0; i < nvr; i++)
        if (vr[i] == VR_LOAD_FRONT || vr[i] == VR_LOAD_REAR) value[i] = fz[vr[i] - VR_LOAD_FRONT];
}

static fmi2Status do_step(Instance *in, fmi2Real t, fmi2Real h) {
    fmi2Real s[N_STATES], k1[N_VEHICLE], k2[N_VEHICLE], k3[N_VEHICLE], k4[N_VEHICLE], tmp[N_VEHICLE];
    fmi2Real nominal, shortest, tau, dt, n_real, d_mid, a_mid, d_end, a_end;
    Actuator steer, motor;
    long k;
    int i;
    if (!isfinite(in->r[VR_STEERING_CMD]) || !isfinite(in->r[VR_ACCEL_CMD]))
        return fail(in, "non-finite input steering_cmd=%g, accel_cmd=%g at t=%.4f; state not advanced",
                    in->r[VR_STEERING_CMD], in->r[VR_ACCEL_CMD], t);
    if (!parameters_ok(in)) return fmi2Error;
    if (!state_ok(in, &in->r[VR_V_LONG], t)) return fmi2Error; /* a tunable parameter may have changed */
    n_real = ceil(h / in->r[VR_MAX_INTERNAL_STEP] - 1e-9);
    if (n_real > MAX_SUBSTEPS)
        return fail(in, "fmi2DoStep: h=%g needs %g sub-steps of max_internal_step=%g (limit %g)", h, n_real,
                    in->r[VR_MAX_INTERNAL_STEP], MAX_SUBSTEPS);
    nominal = h / (n_real < 1.0 ? 1.0 : n_real);
    shortest = MIN_SUBSTEP_FRACTION * nominal;
    memcpy(s, &in->r[VR_V_LONG], sizeof s);
    steer = actuator(s[VR_STEERING_ACTUAL - VR_V_LONG], in->r[VR_STEERING_CMD], in->r[VR_TAU_STEER],
                     in->r[VR_STEER_RATE_MAX]);
    motor = actuator(s[VR_ACCEL_ACTUAL - VR_V_LONG], in->r[VR_ACCEL_CMD], in->r[VR_TAU_MOTOR], HUGE_VAL);
    d_end = actuator_at(&steer, 0.0), a_end = actuator_at(&motor, 0.0);
    for (tau = 0.0, k = 1; tau < h; k++) {
        const fmi2Real d_start = d_end, a_start = a_end;
        dt = fmax(actuator_substep(&motor, tau, actuator_substep(&steer, tau, nominal)), shortest);
        if (h - (tau + dt) < shortest) dt = h - tau; /* the last sub-step ends exactly at h */
        d_mid = actuator_at(&steer, tau + 0.5 * dt), a_mid = actuator_at(&motor, tau + 0.5 * dt);
        d_end = actuator_at(&steer, tau + dt), a_end = actuator_at(&motor, tau + dt);
        derivatives(in->r, d_start, a_start, s, k1);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + 0.5 * dt * k1[i];
        derivatives(in->r, d_mid, a_mid, tmp, k2);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + 0.5 * dt * k2[i];
        derivatives(in->r, d_mid, a_mid, tmp, k3);
        for (i = 0; i < N_VEHICLE; i++) tmp[i] = s[i] + dt * k3[i];
        derivatives(in->r, d_end, a_end, tmp, k4);
        for (i = 0; i < N_VEHICLE; i++) s[i] = s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        if (s[0] < 0.0) s[0] = 0.0; /* the car stopped inside this sub-step */
        s[VR_STEERING_ACTUAL - VR_V_LONG] = d_end;
        s[VR_ACCEL_ACTUAL - VR_V_LONG] = a_end;
        tau = dt == h - tau ? h : tau + dt;
        if (!state_ok(in, s, t + tau)) {
            fail(in, "fmi2DoStep failed in sub-step %ld (t=%g, h=%g, steering_cmd=%g, accel_cmd=%g); "
                     "state not advanced", k, t, h, steer.u, motor.u);
            in->mode = MODE_ERROR;
            return fmi2Error;
        }
    }
    memcpy(&in->r[VR_V_LONG], s, sizeof s);
    return fmi2OK;
}

const Model MODEL = {
    .identifier = "BARC_HiFi", .guid = MODEL_GUID, .state_magic = 0x48694669u /* "HiFi" */,
    .n_vars = N_VARS, .names = NAMES, .start = START,
    .first_output = VR_V_LONG, .n_outputs = VR_LOAD_REAR + 1 - VR_V_LONG, .first_start = VR_V_LONG_0,
    .n_states = N_STATES, .initial_ok = initial_ok, .do_step = do_step, .computed = computed};
