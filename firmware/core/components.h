/*
 * components.h - the symptom library in float32: rendering components and the render model.
 *
 * A port of backend/model/components/ and backend/model/render.py. A render model is an
 * ordered list of up to CR_MAX_COMPONENTS components whose torques sum; each is stepped in
 * order with the same shaft motion (phi [rad], phi_dot [rad/s], phi_ddot [rad/s^2] at the end
 * of the period dt [s]). Sign convention as in model.h: a positive T opposes flexion.
 *
 *   crepitus        the stick-slip model in a window of knee angle and a direction
 *   roughness       the stick-slip model with T_smax (and optionally T_k) modulated over angle
 *   slip_transient  a decaying sinusoid at each slip onset of a crepitus/roughness trigger
 *   spasticity      lambda-model catch, passive tone, clasp-knife release
 *   rigidity        lead-pipe (elasto-plastic), optionally cogwheel (tremor or detents)
 *   contracture     a limit angle with a soft, firm or hard end-feel
 *
 * A component is described by its kind and a flat vector of float32 values (the layout of each
 * kind is in components.c and in backend/hardware/firmware_components.py, which encodes a
 * RenderModel into it). cr_render_model_load() checks every value (ranges, what the device can
 * present, the sampled-spring passivity bound at the render period) and builds the typed model;
 * a refusal names the component, the value's index and the bound applied. The same loader
 * serves the wire upload (RENDER_MODEL, docs/protocol.md) and the host port.
 *
 * Pure: no clock, no I/O, no allocation; everything lives in the caller's structs.
 */
#ifndef CR_COMPONENTS_H
#define CR_COMPONENTS_H

#include <stdint.h>

#include "model.h"

#define CR_MAX_COMPONENTS 8u
/* Longest value vector of one component (a slip transient with a roughness trigger: 53). */
#define CR_COMPONENT_VALUES 64u
/* Terms of the roughness profile (backend/model/components/roughness.py: _TERMS). */
#define CR_ROUGHNESS_TERMS 12u

enum {
    CR_KIND_NONE = 0,
    CR_KIND_CREPITUS = 1,
    CR_KIND_ROUGHNESS = 2,
    CR_KIND_SLIP_TRANSIENT = 3,
    CR_KIND_SPASTICITY = 4,
    CR_KIND_RIGIDITY = 5,
    CR_KIND_CONTRACTURE = 6,
    CR_KIND_COUNT = 7
};

/* Number of values of each kind (index: CR_KIND_*); a slip transient adds its trigger's. */
#define CR_CREPITUS_VALUES 15u
#define CR_ROUGHNESS_VALUES (11u + 3u * CR_ROUGHNESS_TERMS)
#define CR_SLIP_TRANSIENT_HEAD 6u
#define CR_SPASTICITY_VALUES 13u
#define CR_RIGIDITY_VALUES 6u
#define CR_CONTRACTURE_VALUES 6u

typedef struct {
    cr_model_params model[2]; /* flexion-gated (or only) object, extension object */
    int8_t sign[2];           /* 0 both, +1 flexion, -1 extension */
    uint8_t channels;         /* 1 or 2 */
    uint8_t plain;            /* no window, both directions, one object: the paper model */
    uint8_t has_window;
    float lo, hi, taper;      /* window [rad] and its taper [rad] */
    float direction_velocity; /* [rad/s] */
} cr_crepitus;

typedef struct {
    cr_model_params model;    /* before modulation */
    float depth;              /* [1] */
    uint8_t modulate_kinetic;
    float origin;             /* profile table start [rad] */
    float spacing;            /* table spacing [rad] */
    float inverse_spacing;    /* [1/rad] */
    int32_t last;             /* last table index */
    float inverse_peak;       /* 1 / max |sum| over the table */
    float frequency[CR_ROUGHNESS_TERMS]; /* [cycles/rad] */
    float amplitude[CR_ROUGHNESS_TERMS];
    float phase[CR_ROUGHNESS_TERMS];     /* [cycles], phase/(2 pi) */
} cr_roughness;

typedef struct {
    uint8_t trigger_kind;     /* CR_KIND_CREPITUS or CR_KIND_ROUGHNESS */
    int8_t follows;           /* index of an earlier, equal trigger component, or -1 */
    float amplitude;          /* A [N m s/rad] */
    float decay;              /* tau [s] */
    float frequency;          /* f [Hz] */
    float max_torque;         /* T_max [N m] */
    union {
        cr_crepitus crepitus;
        cr_roughness roughness;
    } trigger;
} cr_slip_transient;

typedef struct {
    float sign;               /* +1 flexion stretch, -1 extension stretch */
    float rest_angle, passive_stiffness, passive_damping, threshold, velocity_sensitivity;
    float reflex_stiffness, reflex_saturation;
    uint8_t clasp_knife;
    float release_angle, release_width, release_fraction, max_torque;
} cr_spasticity;

typedef struct {
    float torque;             /* T_r [N m] */
    float stiffness;          /* presliding K [N m/rad] */
    uint8_t cogwheel;         /* 0 none, 1 tremor, 2 detents */
    float modulation, tremor_frequency, detent_pitch;
} cr_rigidity;

typedef struct {
    float limit_angle;        /* phi_c [rad] */
    float sign;               /* +1 limits flexion, -1 extension */
    float stiffness, toe, damping, max_torque;
    float travel;             /* toe * log1p(T_max / (K0 toe)) [rad] */
} cr_contracture;

typedef struct {
    uint8_t kind;
    union {
        cr_crepitus crepitus;
        cr_roughness roughness;
        cr_slip_transient slip;
        cr_spasticity spasticity;
        cr_rigidity rigidity;
        cr_contracture contracture;
    } p;
} cr_component;

typedef struct {
    uint8_t count;
    int8_t reported;          /* the first crepitus or roughness component, -1 none */
    cr_component component[CR_MAX_COMPONENTS];
} cr_render_model;

typedef struct {
    float phi;                /* [rad] at this instant (gates use the step's mid-angle) */
    cr_model_state channel[2];/* psi-driven objects (plain: channel[0] driven by phi) */
} cr_crepitus_state;

typedef struct {
    cr_model_state model;
    int32_t index;            /* cached profile index, -1 none */
    float factor;             /* 1 + depth p at that index */
    float kinetic;            /* the T_k [N m] of the last step (modulate_kinetic) */
} cr_roughness_state;

typedef struct {
    union {
        cr_crepitus_state crepitus;
        cr_roughness_state roughness;
    } trigger;
    uint8_t slipping;
    uint8_t running;          /* a transient is running (Python: age finite) */
    float age;                /* [s] since the onset */
    float peak;               /* signed s min(A |v|, T_max) [N m] */
} cr_slip_transient_state;

typedef struct {
    float torque;             /* elasto-plastic T [N m] */
    float phi;                /* [rad] */
    float cycles, carry;      /* tremor phase f t in cycles, wrapped to [0, 1), and its error */
} cr_rigidity_state;

typedef union {
    cr_crepitus_state crepitus;
    cr_roughness_state roughness;
    cr_slip_transient_state slip;
    cr_rigidity_state rigidity;
} cr_component_state;

typedef struct {
    cr_component_state component[CR_MAX_COMPONENTS];
    float torque[CR_MAX_COMPONENTS]; /* each component's T_i [N m] at this instant */
} cr_render_state;

/* What the model is checked against (RENDER_PARAMS gives all but the bandwidth). */
typedef struct {
    float period;             /* the render period T [s], > 0 */
    float damping;            /* physical damping b the passivity bound counts on [N m s/rad] */
    float presentable;        /* torque limit minus friction compensation [N m] */
    float joint_min, joint_max; /* [rad] */
    float bandwidth_hz;       /* current-loop bandwidth [Hz] */
} cr_render_limits;

/* A refusal: the result code (messages.h CR_ERR_*), the component and value index, the bound. */
typedef struct {
    uint8_t result;
    uint8_t component;        /* 255: the model as a whole */
    uint8_t field;            /* index into the component's values, 255 none */
    float bound;
} cr_refusal;

/* Number of values a component of this kind needs; first_values[0] is the slip transient's
 * trigger kind (ignored for other kinds). 0 for an unknown kind. */
uint32_t cr_component_value_count(uint8_t kind, float trigger_kind);

/* Check and build a model of count components from their kinds and value vectors (lengths[i]
 * values each), in place. Returns CR_OK (0), or a refusal code with why set and model left
 * empty (count 0: renders nothing). */
uint8_t cr_render_model_load(cr_render_model *model, uint8_t count, const uint8_t *kinds,
                             const float (*values)[CR_COMPONENT_VALUES], const uint8_t *lengths,
                             const cr_render_limits *limits, cr_refusal *why);

/* The one-component model of the paper (crepitus, no window, both directions). */
void cr_render_model_stick_slip(cr_render_model *model, const cr_model_params *params);

/* Every component at rest (T = 0) at phi [rad], phi_dot [rad/s]. */
void cr_render_init(const cr_render_model *model, cr_render_state *state, float phi,
                    float phi_dot);

/* Advance one period; returns T = sum T_i [N m]. events (may be NULL) receives the phase
 * changes of the first stick-slip object (the one cr_render_theta_phase reports). */
float cr_render_step(const cr_render_model *model, cr_render_state *state, float phi,
                     float phi_dot, float phi_ddot, float dt, cr_model_events *events);

/* 1 + depth p(phi) of a roughness component at phi [rad] (0 if it is not one): the profile. */
float cr_render_roughness_factor(const cr_render_model *model, uint8_t component, float phi);

/* theta [rad] and phase of the first stick-slip object; (0, stick) if there is none. */
void cr_render_theta_phase(const cr_render_model *model, const cr_render_state *state,
                           float *theta, uint8_t *phase);

#endif
