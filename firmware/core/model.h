/*
 * model.h - the stick-slip crepitus model (paper section 3.2, eqs. 1-8) in float32.
 *
 * A port of backend/model/stick_slip.py: the same phases, the same in-step event detection
 * (stick -> slip by linear interpolation of eq. 3, slip -> stick by a bracketed Illinois search
 * for the zero of the relative velocity), the slip integrated in closed form. Pure: no clock,
 * no I/O, no allocation; the period dt [s] is passed in.
 */
#ifndef CR_MODEL_H
#define CR_MODEL_H

#include <stdint.h>

#define CR_PHASE_SLIP 0u
#define CR_PHASE_STICK 1u
/* Most phase transitions handled inside one step (bound on work per step). */
#define CR_MAX_TRANSITIONS 64u

typedef struct {
    float inertia;   /* J [kg m^2], > 0 */
    float stiffness; /* k_r [N m/rad], > 0 */
    float kinetic;   /* T_k [N m], 0 <= T_k < T_smax */
    float max_static;/* T_smax [N m] */
} cr_model_params;

typedef struct {
    float theta;     /* object angle [rad] */
    float theta_dot; /* object velocity [rad/s] */
    float phi;       /* shaft angle at this instant [rad] */
    float phi_dot;   /* shaft velocity at this instant [rad/s] */
    uint8_t phase;   /* CR_PHASE_STICK or CR_PHASE_SLIP */
    int8_t direction;/* s = sign(phi_dot - theta_dot) while slipping, 0 sticking */
    /* While sticking, theta = theta_ref + (phi - phi_ref): the stick's reference sample, set
     * at the end of the step in which it began. Not accumulated step by step, so float32
     * rounding does not add up over a long stick (the cycle would drift off float64). */
    float theta_ref; /* theta at phi_ref [rad] */
    float phi_ref;   /* shaft angle of the reference sample [rad] */
    /* While slipping, the oscillator x = theta - s*T_k/k_r is evaluated from the slip's start
     * (x, theta_dot there) at the time elapsed since, kept as a compensated sum (hi + lo):
     * rotating the state step by step would add float32 rounding over a long slip. */
    float slip_x0;      /* x at the slip's start [rad] */
    float slip_v0;      /* theta_dot at the slip's start [rad/s] */
    float slip_time;    /* time since the slip's start, at the end of the last step [s] */
    float slip_time_lo; /* its Kahan compensation [s] */
} cr_model_state;

/* Up to this many events of one step are recorded with their offsets. */
#define CR_MAX_EVENTS 8u

typedef struct {
    uint32_t count;                  /* transitions in the step (may exceed CR_MAX_EVENTS) */
    float offset[CR_MAX_EVENTS];     /* [s] after the step's start */
    uint8_t phase[CR_MAX_EVENTS];    /* the phase entered */
} cr_model_events;

void cr_model_init(cr_model_state *state, float phi, float phi_dot);
float cr_model_torque(const cr_model_params *params, const cr_model_state *state);
/* Advance one period; returns the presented torque T [N m]. events may be NULL. */
float cr_model_step(const cr_model_params *params, cr_model_state *state, float phi,
                    float phi_dot, float phi_ddot, float dt, cr_model_events *events);

#endif
