/*
 * model.c - the stick-slip model step, float32 port of backend/model/stick_slip.py.
 *
 * The relative-velocity gap of a slip is evaluated as g(t) = g0 + s*(a*t + x0*w*sin(w*t)
 * + 2*v_obj0*sin^2(w*t/2)), which is the Python expression rearranged so that float32 does not
 * lose the small terms against the velocities (1 - cos(w*t) = 2 sin^2(w*t/2)).
 */
#include "model.h"

#include <math.h>

#define CR_ROOT_ITERATIONS 40
#define CR_PI_F 3.14159265358979f

void cr_model_init(cr_model_state *state, float phi, float phi_dot)
{
    state->theta = 0.0f;
    state->theta_dot = phi_dot;
    state->phi = phi;
    state->phi_dot = phi_dot;
    state->phase = CR_PHASE_STICK;
    state->direction = 0;
    state->theta_ref = 0.0f;
    state->phi_ref = phi;
    state->slip_x0 = 0.0f;
    state->slip_v0 = 0.0f;
    state->slip_time = 0.0f;
    state->slip_time_lo = 0.0f;
}

/* The end of a step the slip goes on through, ``span`` [s] after ``start`` (the step's start
 * or the slip's). A slip that began in an earlier step is evaluated from its own start. */
static float end_slipping(const cr_model_params *params, cr_model_state *state, float omega,
                          float offset, float x0, float theta_dot, float span, int direction,
                          int new_slip, float phi, float phi_dot)
{
    float elapsed;
    if (new_slip) {
        state->slip_x0 = x0;
        state->slip_v0 = theta_dot;
        state->slip_time = span;
        state->slip_time_lo = 0.0f;
        elapsed = span;
    } else { /* Kahan: slip_time + span, the rounding kept in slip_time_lo */
        float y = span - state->slip_time_lo;
        float sum = state->slip_time + y;
        state->slip_time_lo = (sum - state->slip_time) - y;
        state->slip_time = sum;
        elapsed = sum - state->slip_time_lo;
    }
    float c = cosf(omega * elapsed);
    float s = sinf(omega * elapsed);
    float ref_x = state->slip_x0;
    float ref_v = state->slip_v0;
    state->theta = offset + ref_x * c + (ref_v / omega) * s;
    state->theta_dot = -ref_x * omega * s + ref_v * c;
    state->phase = CR_PHASE_SLIP;
    state->direction = (int8_t)direction;
    state->phi = phi;
    state->phi_dot = phi_dot;
    return cr_model_torque(params, state);
}

/* The end of a step spent stuck; a stick that began inside it takes this sample as reference. */
static float end_stuck(const cr_model_params *params, cr_model_state *state, float theta,
                       float phi, float phi_dot, int new_stick)
{
    state->theta = theta;
    state->theta_dot = phi_dot;
    state->phase = CR_PHASE_STICK;
    state->direction = 0;
    state->phi = phi;
    state->phi_dot = phi_dot;
    if (new_stick) {
        state->theta_ref = theta;
        state->phi_ref = phi;
    }
    return cr_model_torque(params, state);
}

float cr_model_torque(const cr_model_params *params, const cr_model_state *state)
{
    if (state->phase == CR_PHASE_SLIP) {
        return (float)state->direction * params->kinetic;
    }
    float torque = params->stiffness * state->theta;
    float limit = params->max_static;
    return torque > limit ? limit : (torque < -limit ? -limit : torque);
}

static void record(cr_model_events *events, float offset, uint8_t phase)
{
    if (events == 0) {
        return;
    }
    if (events->count < CR_MAX_EVENTS) {
        events->offset[events->count] = offset;
        events->phase[events->count] = phase;
    }
    events->count++;
}

typedef struct {
    float omega, x0, v_obj0, accel, sign, g0;
    int onset;
} slip_gap;

/* s*(phi_dot(t) - theta_dot(t)) - g0 */
static float gap_delta(const slip_gap *g, float t)
{
    float wt = g->omega * t;
    float half = sinf(0.5f * wt);
    return g->sign * (g->accel * t + g->x0 * g->omega * sinf(wt) + 2.0f * g->v_obj0 * half * half);
}

static float gap(const slip_gap *g, float t, float slope0)
{
    if (!g->onset) {
        return g->g0 + gap_delta(g, t);
    }
    if (t <= 0.0f) {
        return slope0 > 0.0f ? slope0 : 1e-30f;
    }
    return gap_delta(g, t) / t;
}

static float illinois(const slip_gap *g, float slope0, float lo, float hi, float f_lo, float f_hi)
{
    if (f_hi == 0.0f) {
        return hi;
    }
    int side = 0;
    for (int i = 0; i < CR_ROOT_ITERATIONS; i++) {
        float mid = (lo * f_hi - hi * f_lo) / (f_hi - f_lo);
        if (!(lo < mid && mid < hi)) {
            mid = 0.5f * (lo + hi);
            if (!(lo < mid && mid < hi)) {
                break; /* adjacent floats: done */
            }
        }
        float f_mid = gap(g, mid, slope0);
        if (f_mid > 0.0f) {
            lo = mid;
            f_lo = f_mid;
            if (side == 1) {
                f_hi *= 0.5f;
            }
            side = 1;
        } else {
            hi = mid;
            f_hi = f_mid;
            if (side == -1) {
                f_lo *= 0.5f;
            }
            side = -1;
            if (f_mid == 0.0f) {
                break;
            }
        }
        if (hi - lo <= 1e-12f + 4e-7f * hi) {
            break;
        }
    }
    return hi;
}

/* First time in (0, span] at which the slip gap reaches zero, or a negative value for none. */
static float slip_end(slip_gap *g, float span)
{
    float w2 = g->omega * g->omega;
    float slope0 = g->sign * (g->accel + g->x0 * w2);
    if (!g->onset) {
        float scale = fabsf(g->g0) + fabsf(g->v_obj0) + 1.0f;
        g->onset = fabsf(g->g0) <= 1e-6f * scale && slope0 > 0.0f;
        if (!g->onset && g->g0 <= 0.0f) {
            return 0.0f;
        }
    }
    float chunk = (CR_PI_F / 4.0f) / g->omega;
    if (span <= chunk) { /* common case: the slip goes on through this step */
        float delta = gap_delta(g, span);
        float value = g->onset ? delta : g->g0 + delta;
        if (value > 0.0f) {
            return -1.0f;
        }
    }
    float lo = 0.0f;
    float g_lo = gap(g, lo, slope0);
    /* The scan is bounded: span/chunk chunks, span <= dt. */
    while (lo < span) {
        float hi = lo + chunk < span ? lo + chunk : span;
        if (!(hi > lo)) {
            break;
        }
        float g_hi = gap(g, hi, slope0);
        if (g_hi <= 0.0f) {
            return illinois(g, slope0, lo, hi, g_lo, g_hi);
        }
        lo = hi;
        g_lo = g_hi;
    }
    return -1.0f;
}

/* One step's shaft motion and the values every segment of it uses. */
typedef struct {
    float phi, phi_dot, phi_ddot, dt;
    float v0;        /* shaft velocity at the step's start [rad/s] */
    float dphi_rate; /* shaft angle linear inside the step [rad/s] */
    float inertial;  /* J * phi_ddot [N m] */
} step_input;

/* The model inside a step, tau [s] after its start. */
typedef struct {
    float theta, theta_dot, tau;
    int direction;
    uint8_t phase;
    int onset; /* the slip segment began at zero relative velocity */
} segment;

/* A stick from seg->tau: 1 if it lasts to the step's end (*torque set), else 0 with seg at
 * the break (eq. 3 reached, found linear in tau), slipping. new_stick: began in this step. */
static int stick_segment(const cr_model_params *params, cr_model_state *state,
                         const step_input *in, segment *seg, int new_stick,
                         cr_model_events *events, float *torque)
{
    const float k_r = params->stiffness;
    const float t_smax = params->max_static;
    /* Stuck since the step began: from the reference, as the fast path. */
    float theta_end = new_stick ? seg->theta + in->dphi_rate * (in->dt - seg->tau)
                                : state->theta_ref + (in->phi - state->phi_ref);
    float friction_end = k_r * theta_end + in->inertial;
    if (-t_smax < friction_end && friction_end < t_smax) {
        *torque = end_stuck(params, state, theta_end, in->phi, in->phi_dot, new_stick);
        return 1;
    }
    int direction = friction_end > 0.0f ? 1 : -1;
    float friction_start = k_r * seg->theta + in->inertial;
    float threshold = (float)direction * t_smax;
    if ((float)direction * friction_start < t_smax) {
        float fraction = (threshold - friction_start) / (friction_end - friction_start);
        seg->tau = seg->tau + fraction * (in->dt - seg->tau);
    }
    seg->theta = (threshold - in->inertial) / k_r;  /* eq. 6 */
    seg->theta_dot = in->v0 + in->phi_ddot * seg->tau; /* eq. 5 */
    seg->direction = direction;
    seg->phase = CR_PHASE_SLIP;
    seg->onset = 1;
    record(events, seg->tau, CR_PHASE_SLIP);
    return 0;
}

/* A slip from seg->tau: 1 if the step ends slipping or stuck at its very end (*torque set),
 * else 0 with seg at the catch (eq. 4), stuck. new_slip: began in this step. */
static int slip_segment(const cr_model_params *params, cr_model_state *state,
                        const step_input *in, segment *seg, int new_slip,
                        cr_model_events *events, float *torque)
{
    /* x = theta - s*T_k/k_r is a free harmonic oscillator (eqs. 7-8). */
    float omega = sqrtf(params->stiffness / params->inertia);
    float offset = (float)seg->direction * params->kinetic / params->stiffness;
    float x0 = seg->theta - offset;
    slip_gap g;
    g.omega = omega;
    g.x0 = x0;
    g.v_obj0 = seg->theta_dot;
    g.accel = in->phi_ddot;
    g.sign = (float)seg->direction;
    g.g0 = g.sign * ((in->v0 + in->phi_ddot * seg->tau) - seg->theta_dot);
    g.onset = seg->onset;
    float end = slip_end(&g, in->dt - seg->tau);
    if (end < 0.0f) { /* slipping on past the step's end */
        *torque = end_slipping(params, state, omega, offset, x0, seg->theta_dot,
                               in->dt - seg->tau, seg->direction, new_slip, in->phi,
                               in->phi_dot);
        return 1;
    }
    float c = cosf(omega * end);
    float s = sinf(omega * end);
    seg->theta = offset + x0 * c + (seg->theta_dot / omega) * s;
    seg->tau += end;
    seg->theta_dot = in->v0 + in->phi_ddot * seg->tau; /* eq. 4: the object caught the shaft */
    seg->phase = CR_PHASE_STICK;
    seg->direction = 0;
    seg->onset = 0;
    record(events, seg->tau, CR_PHASE_STICK);
    if (seg->tau >= in->dt) {
        *torque = end_stuck(params, state, seg->theta, in->phi, in->phi_dot, 1);
        return 1;
    }
    return 0;
}

float cr_model_step(const cr_model_params *params, cr_model_state *state, float phi,
                    float phi_dot, float phi_ddot, float dt, cr_model_events *events)
{
    if (events != 0) {
        events->count = 0;
    }
    if (!(dt > 0.0f) || !isfinite(phi) || !isfinite(phi_dot) || !isfinite(phi_ddot)) {
        /* Nothing sensible to integrate: stay stuck, relaxed (T = 0). */
        cr_model_init(state, isfinite(phi) ? phi : 0.0f, 0.0f);
        return 0.0f;
    }
    const float inertial = params->inertia * phi_ddot;
    if (state->phase == CR_PHASE_STICK) { /* fast path: stuck through the whole step */
        float theta_end = state->theta_ref + (phi - state->phi_ref);
        float friction_end = params->stiffness * theta_end + inertial;
        if (-params->max_static < friction_end && friction_end < params->max_static) {
            return end_stuck(params, state, theta_end, phi, phi_dot, 0);
        }
    }
    const step_input in = {phi, phi_dot, phi_ddot, dt, state->phi_dot,
                           (phi - state->phi) / dt, inertial};
    segment seg = {state->theta, state->theta_dot, 0.0f, state->direction, state->phase, 0};
    float torque = 0.0f;
    for (uint32_t i = 0; i < CR_MAX_TRANSITIONS; i++) {
        int done = seg.phase == CR_PHASE_STICK
                       ? stick_segment(params, state, &in, &seg, i > 0, events, &torque)
                       : slip_segment(params, state, &in, &seg, i > 0, events, &torque);
        if (done) {
            return torque;
        }
    }
    /* Unreachable for physical parameters: stop safely in the slip phase (T = +-T_k). */
    int direction = seg.direction != 0 ? seg.direction : 1;
    state->slip_x0 = seg.theta - (float)direction * params->kinetic / params->stiffness;
    state->slip_v0 = seg.theta_dot;
    state->slip_time = 0.0f;
    state->slip_time_lo = 0.0f;
    state->theta = seg.theta;
    state->theta_dot = seg.theta_dot;
    state->phase = seg.phase;
    state->direction = (int8_t)direction;
    state->phi = phi;
    state->phi_dot = phi_dot;
    return cr_model_torque(params, state);
}
