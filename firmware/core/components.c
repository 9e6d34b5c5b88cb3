/*
 * components.c - the symptom library's components and the render model, float32 ports of
 * the modules of backend/model/components/ and backend/model/render.py (see components.h).
 *
 * Value layouts (index: meaning [unit]); backend/hardware/firmware_components.py writes them.
 *
 *   crepitus (15)       0 J, 1 k_r, 2 T_k, 3 T_smax, 4 has_window (0/1), 5 phi_lo, 6 phi_hi,
 *                       7 taper, 8 direction (0 both, 1 flexion, -1 extension),
 *                       9 direction_velocity, 10 has_extension (0/1), 11..14 J, k_r, T_k,
 *                       T_smax of the extension object
 *   roughness (47)      0 J, 1 k_r, 2 T_k, 3 T_smax, 4 grains_per_radian, 5 depth,
 *                       6 modulate_kinetic (0/1), 7 table origin [rad], 8 table spacing [rad],
 *                       9 table length, 10 1/peak, 11..22 frequencies [cycles/rad],
 *                       23..34 amplitudes, 35..46 phases [rad]
 *   slip_transient (6+) 0 trigger kind (1 crepitus, 2 roughness), 1 follows (index of an
 *                       earlier, equal trigger component, -1 none), 2 amplitude, 3 decay,
 *                       4 frequency, 5 max_torque, 6.. the trigger's own values
 *   spasticity (13)     0 stretch sign (+1 flexion, -1 extension), 1 rest_angle,
 *                       2 passive_stiffness, 3 passive_damping, 4 threshold,
 *                       5 velocity_sensitivity, 6 reflex_stiffness, 7 reflex_saturation,
 *                       8 clasp_knife (0/1), 9 release_angle, 10 release_width,
 *                       11 release_fraction, 12 max_torque
 *   rigidity (6)        0 torque, 1 presliding_stiffness, 2 cogwheel (0 none, 1 tremor,
 *                       2 detents), 3 modulation, 4 tremor_frequency, 5 detent_pitch
 *   contracture (6)     0 limit_angle, 1 side sign (+1 flexion, -1 extension), 2 stiffness K0,
 *                       3 toe, 4 damping, 5 max_torque
 *
 * The roughness profile is uploaded as its coefficients (the 12 frequencies, amplitudes and
 * phases numpy draws from the seed, and the table grid and 1/peak): the firmware evaluates
 * p at the same grid angle Python's table holds, so it is the same function of angle without
 * porting numpy's PCG64 and SeedSequence, and without a table in RAM (docs/firmware.md).
 */
#include "components.h"

#include <math.h>
#include <string.h>

#include "messages.h"

#define TWO_PI_F 6.28318530717959f
/* Python: spasticity.VELOCITY_BOUND, ANGLE_BOUND; slip_transient.DECAY_SPAN. */
#define SPASTICITY_VELOCITY_BOUND 12.0f
#define SPASTICITY_ANGLE_BOUND 2.75f
#define DECAY_SPAN 10.0f
#define MAX_GRAINS 100.0f
#define MAX_TABLE 1000000.0f
/* Every value within +-1e6 and every divisor >= 1e-6: float32 products and quotients of a few
 * of them stay finite (the Python model, in float64, only asks for > 0). */
#define VALUE_MAX 1e6f
#define DIVISOR_MIN 1e-6f

/* -- helpers ------------------------------------------------------------------------------- */

static float smoothstep(float x)
{
    if (x <= 0.0f) {
        return 0.0f;
    }
    if (x >= 1.0f) {
        return 1.0f;
    }
    return x * x * (3.0f - 2.0f * x);
}

static float clampf(float v, float limit)
{
    return v > limit ? limit : (v < -limit ? -limit : v);
}

static float frac(float x) { return x - floorf(x); }

static int is_flag(float v) { return v == 0.0f || v == 1.0f; }
static int is_sign(float v) { return v == 1.0f || v == -1.0f; }

/* The check state: the component under test and the first refusal. */
typedef struct {
    cr_refusal *why;
    uint8_t component;
    uint8_t offset; /* added to field indexes (a slip transient's embedded trigger) */
} checker;

static uint8_t refuse(checker *c, uint8_t result, uint32_t field, float bound)
{
    c->why->result = result;
    c->why->component = c->component;
    c->why->field = (uint8_t)(c->offset + field);
    c->why->bound = bound;
    return result;
}

#define REQUIRE(c, index, ok, bound)                                                               \
    do {                                                                                           \
        if (!(ok)) {                                                                               \
            return refuse((c), CR_ERR_RANGE, (index), (bound));                                    \
        }                                                                                          \
    } while (0)

static uint8_t stick_slip_check(checker *c, const float *v, uint32_t base, cr_model_params *out)
{
    REQUIRE(c, base + 0u, v[0] >= 1e-6f && v[0] <= 1.0f, 1e-6f);
    REQUIRE(c, base + 1u, v[1] > 0.0f && v[1] <= 1e4f, 1e4f);
    REQUIRE(c, base + 3u, v[3] > 0.0f, 0.0f);
    REQUIRE(c, base + 2u, v[2] >= 0.0f && v[2] < v[3], v[3]);
    out->inertia = v[0];
    out->stiffness = v[1];
    out->kinetic = v[2];
    out->max_static = v[3];
    return CR_OK;
}

/* -- crepitus ------------------------------------------------------------------------------ */

static uint8_t crepitus_load(checker *c, const float *v, cr_crepitus *p)
{
    memset(p, 0, sizeof(*p));
    uint8_t r = stick_slip_check(c, v, 0u, &p->model[0]);
    if (r != CR_OK) {
        return r;
    }
    REQUIRE(c, 4u, is_flag(v[4]), 1.0f);
    REQUIRE(c, 7u, v[7] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 8u, v[8] == 0.0f || is_sign(v[8]), 1.0f);
    REQUIRE(c, 9u, v[9] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 10u, is_flag(v[10]), 1.0f);
    p->has_window = v[4] == 1.0f;
    p->taper = v[7];
    p->direction_velocity = v[9];
    if (p->has_window) {
        REQUIRE(c, 6u, v[6] > v[5], v[5]);
        REQUIRE(c, 7u, 2.0f * v[7] <= v[6] - v[5], 0.5f * (v[6] - v[5]));
        p->lo = v[5];
        p->hi = v[6];
    }
    p->sign[0] = (int8_t)v[8];
    p->channels = 1;
    if (v[10] == 1.0f) {
        REQUIRE(c, 8u, v[8] == 0.0f, 0.0f); /* extension parameters need direction "both" */
        r = stick_slip_check(c, v + 11, 11u, &p->model[1]);
        if (r != CR_OK) {
            return r;
        }
        p->sign[0] = 1;
        p->sign[1] = -1;
        p->channels = 2;
    }
    p->plain = !p->has_window && p->channels == 1 && p->sign[0] == 0;
    return CR_OK;
}

static float window_weight(const cr_crepitus *p, float phi)
{
    if (!p->has_window) {
        return 1.0f;
    }
    if (phi <= p->lo || phi >= p->hi) {
        return 0.0f;
    }
    return smoothstep((phi - p->lo) / p->taper) * smoothstep((p->hi - phi) / p->taper);
}

static float direction_weight(int8_t sign, float phi_dot, float velocity)
{
    if (sign == 0) {
        return 1.0f;
    }
    return smoothstep((float)sign * phi_dot / velocity);
}

static void crepitus_init(const cr_crepitus *p, cr_crepitus_state *s, float phi)
{
    (void)p;
    s->phi = phi;
    cr_model_init(&s->channel[0], phi, 0.0f);
    cr_model_init(&s->channel[1], phi, 0.0f);
}

static float crepitus_step(const cr_crepitus *p, cr_crepitus_state *s, float phi, float phi_dot,
                           float phi_ddot, float dt, cr_model_events *events)
{
    if (p->plain) { /* the paper model itself */
        s->phi = phi;
        return cr_model_step(&p->model[0], &s->channel[0], phi, phi_dot, phi_ddot, dt, events);
    }
    float g_mid = window_weight(p, 0.5f * (s->phi + phi));
    float g_end = window_weight(p, phi);
    float dphi = phi - s->phi;
    float total = 0.0f;
    for (uint8_t i = 0; i < p->channels; i++) {
        float d = direction_weight(p->sign[i], phi_dot, p->direction_velocity);
        float w_end = g_end * d;
        /* The object only sees differences of psi (phi - phi_ref, phi - previous phi), so
         * psi is re-based to 0 at every step, its stick reference with it: a float32 psi that
         * accumulated only the gated motion would grow without bound (one direction's
         * travel) and lose the small increments to its rounding. */
        s->channel[i].phi_ref -= s->channel[i].phi;
        s->channel[i].phi = 0.0f;
        float torque = cr_model_step(&p->model[i], &s->channel[i], g_mid * d * dphi,
                                     w_end * phi_dot, w_end * phi_ddot, dt, i == 0 ? events : 0);
        total += w_end * torque;
    }
    s->phi = phi;
    return total;
}

static float crepitus_peak(const cr_crepitus *p)
{
    float peak = p->model[0].max_static;
    if (p->channels == 2 && p->model[1].max_static > peak) {
        peak = p->model[1].max_static;
    }
    return peak;
}

static float crepitus_stiffness(const cr_crepitus *p)
{
    float k = p->model[0].stiffness;
    if (p->channels == 2 && p->model[1].stiffness > k) {
        k = p->model[1].stiffness;
    }
    return k;
}

/* -- roughness ----------------------------------------------------------------------------- */

static uint8_t roughness_load(checker *c, const float *v, cr_roughness *p)
{
    memset(p, 0, sizeof(*p));
    uint8_t r = stick_slip_check(c, v, 0u, &p->model);
    if (r != CR_OK) {
        return r;
    }
    float grains = v[4];
    REQUIRE(c, 4u, grains > 0.0f && grains <= MAX_GRAINS, MAX_GRAINS);
    REQUIRE(c, 5u, v[5] >= 0.0f && v[5] < 1.0f, 1.0f);
    REQUIRE(c, 6u, is_flag(v[6]), 1.0f);
    if (v[6] == 0.0f) {
        float bound = 1.0f - v[2] / v[3];
        REQUIRE(c, 5u, v[5] < bound, bound);
    }
    REQUIRE(c, 8u, v[8] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 9u, v[9] >= 1.0f && v[9] <= MAX_TABLE && v[9] == floorf(v[9]), MAX_TABLE);
    REQUIRE(c, 10u, v[10] > 0.0f, 0.0f);
    for (uint32_t k = 0; k < CR_ROUGHNESS_TERMS; k++) {
        float f = v[11u + k];
        float a = v[11u + CR_ROUGHNESS_TERMS + k];
        float ph = v[11u + 2u * CR_ROUGHNESS_TERMS + k];
        REQUIRE(c, 11u + k, f >= 0.0f && f <= grains, grains);
        REQUIRE(c, 11u + CR_ROUGHNESS_TERMS + k, a >= 0.0f && a <= 1.0f, 1.0f);
        REQUIRE(c, 11u + 2u * CR_ROUGHNESS_TERMS + k, ph >= 0.0f && ph <= TWO_PI_F, TWO_PI_F);
        p->frequency[k] = f;
        p->amplitude[k] = a;
        p->phase[k] = ph / TWO_PI_F;
    }
    p->depth = v[5];
    p->modulate_kinetic = v[6] == 1.0f;
    p->origin = v[7];
    p->spacing = v[8];
    p->inverse_spacing = 1.0f / v[8];
    p->last = (int32_t)v[9] - 1;
    p->inverse_peak = v[10];
    return CR_OK;
}

/* 1 + depth p(phi) at the table angle nearest phi (held at the ends), as the Python table. */
static float roughness_factor(const cr_roughness *p, cr_roughness_state *s, float phi)
{
    float x = floorf((phi - p->origin) * p->inverse_spacing + 0.5f);
    int32_t index = x < 0.0f ? 0 : (x > (float)p->last ? p->last : (int32_t)x);
    if (index == s->index) {
        return s->factor;
    }
    float angle = p->origin + (float)index * p->spacing;
    float sum = 0.0f;
    for (uint32_t k = 0; k < CR_ROUGHNESS_TERMS; k++) {
        sum += p->amplitude[k] * sinf(TWO_PI_F * frac(p->frequency[k] * angle + p->phase[k]));
    }
    /* |p| <= 1 by construction of 1/peak; the clamp keeps the torque bound whatever was sent. */
    float profile = clampf(sum * p->inverse_peak, 1.0f);
    s->index = index;
    s->factor = 1.0f + p->depth * profile;
    return s->factor;
}

static void roughness_init(cr_roughness_state *s, float phi, float phi_dot)
{
    cr_model_init(&s->model, phi, phi_dot);
    s->index = -1;
    s->factor = 1.0f;
    s->kinetic = 0.0f;
}

static float roughness_step(const cr_roughness *p, cr_roughness_state *s, float phi,
                            float phi_dot, float phi_ddot, float dt, cr_model_events *events)
{
    float f = roughness_factor(p, s, phi);
    cr_model_params m = p->model;
    m.max_static *= f;
    if (p->modulate_kinetic) {
        m.kinetic *= f;
        cr_model_state *o = &s->model;
        if (o->phase == CR_PHASE_SLIP && m.kinetic != s->kinetic) {
            /* model.c evaluates a slip from its start, assuming T_k constant through it; here
             * T_k changed, so the oscillator goes on from where it is about the new offset
             * s T_k / k_r, as the Python step does: the slip's reference is this instant. */
            o->slip_x0 = o->theta - (float)o->direction * m.kinetic / m.stiffness;
            o->slip_v0 = o->theta_dot;
            o->slip_time = 0.0f;
            o->slip_time_lo = 0.0f;
        }
        s->kinetic = m.kinetic;
    }
    return cr_model_step(&m, &s->model, phi, phi_dot, phi_ddot, dt, events);
}

/* -- slip transient ------------------------------------------------------------------------ */

static uint8_t slip_load(checker *c, const float *v, const uint8_t *earlier_kinds,
                         const float (*earlier)[CR_COMPONENT_VALUES], const uint8_t *lengths,
                         uint8_t index, const cr_render_limits *limits, cr_slip_transient *p)
{
    memset(p, 0, sizeof(*p));
    REQUIRE(c, 0u, v[0] == (float)CR_KIND_CREPITUS || v[0] == (float)CR_KIND_ROUGHNESS,
            (float)CR_KIND_ROUGHNESS);
    p->trigger_kind = (uint8_t)v[0];
    REQUIRE(c, 2u, v[2] >= 0.0f, 0.0f);
    REQUIRE(c, 3u, v[3] >= DIVISOR_MIN && v[3] <= 1.0f, 1.0f);
    REQUIRE(c, 4u, v[4] > 0.0f, 0.0f);
    float nyquist = 1.0f / (6.0f * limits->period);
    REQUIRE(c, 4u, v[4] <= nyquist, nyquist);
    float band = 0.25f * limits->bandwidth_hz;
    REQUIRE(c, 4u, v[4] <= band, band);
    REQUIRE(c, 5u, v[5] > 0.0f, 0.0f);
    p->amplitude = v[2];
    p->decay = v[3];
    p->frequency = v[4];
    p->max_torque = v[5];
    uint32_t n = cr_component_value_count(p->trigger_kind, 0.0f);
    checker inner = {c->why, c->component, (uint8_t)(c->offset + CR_SLIP_TRANSIENT_HEAD)};
    uint8_t r = p->trigger_kind == CR_KIND_CREPITUS
                    ? crepitus_load(&inner, v + CR_SLIP_TRANSIENT_HEAD, &p->trigger.crepitus)
                    : roughness_load(&inner, v + CR_SLIP_TRANSIENT_HEAD, &p->trigger.roughness);
    if (r != CR_OK) {
        return r;
    }
    /* follows: an earlier component of the trigger's kind with exactly the trigger's values. */
    REQUIRE(c, 1u, v[1] == floorf(v[1]) && v[1] >= -1.0f && v[1] < (float)index, -1.0f);
    p->follows = (int8_t)v[1];
    if (p->follows >= 0) {
        uint8_t k = (uint8_t)p->follows;
        int same = earlier_kinds[k] == p->trigger_kind && lengths[k] == n &&
                   memcmp(earlier[k], v + CR_SLIP_TRANSIENT_HEAD, n * sizeof(float)) == 0;
        REQUIRE(c, 1u, same, -1.0f);
    }
    return CR_OK;
}

static uint8_t trigger_phase(const cr_slip_transient *p, const cr_component_state *own)
{
    if (p->trigger_kind == CR_KIND_CREPITUS) {
        return own->crepitus.channel[0].phase;
    }
    return own->roughness.model.phase;
}

static float slip_step(const cr_slip_transient *p, cr_slip_transient_state *s,
                       const cr_component_state *followed, float phi, float phi_dot,
                       float phi_ddot, float dt)
{
    uint8_t phase;
    if (followed != 0) {
        phase = trigger_phase(p, followed);
    } else {
        if (p->trigger_kind == CR_KIND_CREPITUS) {
            (void)crepitus_step(&p->trigger.crepitus, &s->trigger.crepitus, phi, phi_dot,
                                phi_ddot, dt, 0);
            phase = s->trigger.crepitus.channel[0].phase;
        } else {
            (void)roughness_step(&p->trigger.roughness, &s->trigger.roughness, phi, phi_dot,
                                 phi_ddot, dt, 0);
            phase = s->trigger.roughness.model.phase;
        }
    }
    uint8_t slipping = phase == CR_PHASE_SLIP;
    if (slipping && !s->slipping) {
        float size = p->amplitude * fabsf(phi_dot);
        size = size > p->max_torque ? p->max_torque : size;
        s->slipping = 1;
        s->running = 1;
        s->age = 0.0f;
        s->peak = phi_dot >= 0.0f ? size : -size;
        return 0.0f;
    }
    s->slipping = slipping;
    if (!s->running) {
        return 0.0f;
    }
    float age = s->age + dt;
    if (age >= DECAY_SPAN * p->decay) {
        s->running = 0;
        s->age = 0.0f;
        s->peak = 0.0f;
        return 0.0f;
    }
    s->age = age;
    return s->peak * expf(-age / p->decay) * sinf(TWO_PI_F * frac(p->frequency * age));
}

/* -- spasticity ---------------------------------------------------------------------------- */

static uint8_t spasticity_load(checker *c, const float *v, cr_spasticity *p)
{
    REQUIRE(c, 0u, is_sign(v[0]), 1.0f);
    REQUIRE(c, 2u, v[2] >= 0.0f, 0.0f);
    REQUIRE(c, 3u, v[3] >= 0.0f, 0.0f);
    REQUIRE(c, 5u, v[5] >= 0.0f, 0.0f);
    REQUIRE(c, 6u, v[6] >= 0.0f, 0.0f);
    REQUIRE(c, 7u, v[7] > 0.0f, 0.0f);
    REQUIRE(c, 8u, is_flag(v[8]), 1.0f);
    REQUIRE(c, 10u, v[10] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 11u, v[11] >= 0.0f && v[11] <= 1.0f, 1.0f);
    REQUIRE(c, 12u, v[12] > 0.0f, 0.0f);
    p->sign = v[0];
    p->rest_angle = v[1];
    p->passive_stiffness = v[2];
    p->passive_damping = v[3];
    p->threshold = v[4];
    p->velocity_sensitivity = v[5];
    p->reflex_stiffness = v[6];
    p->reflex_saturation = v[7];
    p->clasp_knife = v[8] == 1.0f;
    p->release_angle = v[9];
    p->release_width = v[10];
    p->release_fraction = v[11];
    p->max_torque = v[12];
    return CR_OK;
}

static float spasticity_torque(const cr_spasticity *p, float phi, float phi_dot)
{
    float s = p->sign;
    float total = p->passive_stiffness * (phi - p->rest_angle) + p->passive_damping * phi_dot;
    if (p->reflex_stiffness > 0.0f) {
        float activation = s * (phi - p->threshold) + p->velocity_sensitivity * s * phi_dot;
        if (activation > 0.0f) {
            if (activation > p->reflex_saturation) {
                activation = p->reflex_saturation;
            }
            float release = 1.0f;
            if (p->clasp_knife) {
                release = 1.0f - (1.0f - p->release_fraction) *
                                     smoothstep(s * (phi - p->release_angle) / p->release_width);
            }
            total += s * p->reflex_stiffness * release * activation;
        }
    }
    return clampf(total, p->max_torque);
}

static float spasticity_peak(const cr_spasticity *p)
{
    float bound = p->passive_stiffness * SPASTICITY_ANGLE_BOUND +
                  p->passive_damping * SPASTICITY_VELOCITY_BOUND +
                  p->reflex_stiffness * p->reflex_saturation;
    return bound < p->max_torque ? bound : p->max_torque;
}

/* -- rigidity ------------------------------------------------------------------------------ */

static uint8_t rigidity_load(checker *c, const float *v, cr_rigidity *p)
{
    REQUIRE(c, 0u, v[0] > 0.0f, 0.0f);
    REQUIRE(c, 1u, v[1] > 0.0f, 0.0f);
    REQUIRE(c, 2u, v[2] == 0.0f || v[2] == 1.0f || v[2] == 2.0f, 2.0f);
    REQUIRE(c, 3u, v[3] >= 0.0f && v[3] < 1.0f, 1.0f);
    REQUIRE(c, 4u, v[4] >= 4.0f && v[4] <= 8.0f, 8.0f);
    REQUIRE(c, 5u, v[5] >= DIVISOR_MIN, DIVISOR_MIN);
    p->torque = v[0];
    p->stiffness = v[1];
    p->cogwheel = (uint8_t)v[2];
    p->modulation = v[3];
    p->tremor_frequency = v[4];
    p->detent_pitch = v[5];
    return CR_OK;
}

static float rigidity_step(const cr_rigidity *p, cr_rigidity_state *s, float phi, float dt)
{
    float h = 0.0f;
    if (p->cogwheel == 1u) {
        /* t += dt kept as the tremor phase f t in cycles, wrapped, with Kahan compensation
         * (a float32 clock would drift by ~1e-2 s over 10^5 steps). */
        float y = p->tremor_frequency * dt - s->carry;
        float t = s->cycles + y;
        s->carry = (t - s->cycles) - y;
        s->cycles = t;
        if (s->cycles >= 1.0f) {
            s->cycles -= 1.0f;
        }
        h = 0.5f * (1.0f - cosf(TWO_PI_F * s->cycles));
    } else if (p->cogwheel == 2u) {
        h = 0.5f * (1.0f - cosf(TWO_PI_F * frac(phi / p->detent_pitch)));
    }
    float limit = p->torque * (1.0f - p->modulation * h);
    float value = clampf(s->torque + p->stiffness * (phi - s->phi), limit);
    s->torque = value;
    s->phi = phi;
    return value;
}

/* -- contracture --------------------------------------------------------------------------- */

static uint8_t contracture_load(checker *c, const float *v, const cr_render_limits *limits,
                                cr_contracture *p)
{
    REQUIRE(c, 1u, is_sign(v[1]), 1.0f);
    REQUIRE(c, 2u, v[2] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 3u, v[3] >= DIVISOR_MIN, DIVISOR_MIN);
    REQUIRE(c, 4u, v[4] >= 0.0f, 0.0f);
    REQUIRE(c, 5u, v[5] > 0.0f, 0.0f);
    p->limit_angle = v[0];
    p->sign = v[1];
    p->stiffness = v[2];
    p->toe = v[3];
    p->damping = v[4];
    p->max_torque = v[5];
    p->travel = p->toe * log1pf(p->max_torque / (p->stiffness * p->toe));
    float lo = limits->joint_min;
    float hi = limits->joint_max;
    REQUIRE(c, 0u, lo < p->limit_angle && p->limit_angle < hi, p->sign > 0.0f ? hi : lo);
    float end = p->limit_angle + p->sign * p->travel;
    /* The whole end-feel, up to T_max, inside the joint range (names the toe that sets it). */
    REQUIRE(c, 0u, lo < end && end < hi, p->sign > 0.0f ? hi - p->travel : lo + p->travel);
    return CR_OK;
}

static float contracture_torque(const cr_contracture *p, float phi, float phi_dot)
{
    float depth = p->sign * (phi - p->limit_angle);
    if (depth <= 0.0f) {
        return 0.0f;
    }
    float toe = p->toe;
    float bent = depth < p->travel ? depth : p->travel;
    float spring = p->stiffness * toe * expm1f(bent / toe);
    float total = p->sign * spring + p->damping * phi_dot * smoothstep(depth / toe);
    return clampf(total, p->max_torque);
}

/* -- the render model ---------------------------------------------------------------------- */

float cr_render_roughness_factor(const cr_render_model *model, uint8_t component, float phi)
{
    if (component >= model->count || model->component[component].kind != CR_KIND_ROUGHNESS) {
        return 0.0f;
    }
    cr_roughness_state s;
    roughness_init(&s, phi, 0.0f);
    return roughness_factor(&model->component[component].p.roughness, &s, phi);
}

/* The component whose object RENDER_SAMPLE reports: the first crepitus or roughness. */
static int8_t first_stick_slip(const cr_render_model *model)
{
    for (uint8_t i = 0; i < model->count; i++) {
        uint8_t kind = model->component[i].kind;
        if (kind == CR_KIND_CREPITUS || kind == CR_KIND_ROUGHNESS) {
            return (int8_t)i;
        }
    }
    return -1;
}

uint32_t cr_component_value_count(uint8_t kind, float trigger_kind)
{
    switch (kind) {
    case CR_KIND_CREPITUS:
        return CR_CREPITUS_VALUES;
    case CR_KIND_ROUGHNESS:
        return CR_ROUGHNESS_VALUES;
    case CR_KIND_SLIP_TRANSIENT:
        if (trigger_kind == (float)CR_KIND_CREPITUS) {
            return CR_SLIP_TRANSIENT_HEAD + CR_CREPITUS_VALUES;
        }
        if (trigger_kind == (float)CR_KIND_ROUGHNESS) {
            return CR_SLIP_TRANSIENT_HEAD + CR_ROUGHNESS_VALUES;
        }
        return 0u;
    case CR_KIND_SPASTICITY:
        return CR_SPASTICITY_VALUES;
    case CR_KIND_RIGIDITY:
        return CR_RIGIDITY_VALUES;
    case CR_KIND_CONTRACTURE:
        return CR_CONTRACTURE_VALUES;
    default:
        return 0u;
    }
}

/* Peak torque bound [N m], its value index, stiffness [N m/rad] and its value index. */
static void component_bounds(const cr_component *c, float *peak, uint8_t *peak_field,
                             float *stiffness, uint8_t *stiffness_field)
{
    switch (c->kind) {
    case CR_KIND_CREPITUS:
        *peak = crepitus_peak(&c->p.crepitus);
        *peak_field = 3u;
        *stiffness = crepitus_stiffness(&c->p.crepitus);
        *stiffness_field = 1u;
        break;
    case CR_KIND_ROUGHNESS:
        *peak = c->p.roughness.model.max_static * (1.0f + c->p.roughness.depth);
        *peak_field = 3u;
        *stiffness = c->p.roughness.model.stiffness;
        *stiffness_field = 1u;
        break;
    case CR_KIND_SLIP_TRANSIENT:
        *peak = c->p.slip.max_torque;
        *peak_field = 5u;
        *stiffness = 0.0f;
        *stiffness_field = 2u;
        break;
    case CR_KIND_SPASTICITY:
        *peak = spasticity_peak(&c->p.spasticity);
        *peak_field = 12u;
        *stiffness = c->p.spasticity.passive_stiffness + c->p.spasticity.reflex_stiffness;
        *stiffness_field = 6u;
        break;
    case CR_KIND_RIGIDITY:
        *peak = c->p.rigidity.torque;
        *peak_field = 0u;
        *stiffness = c->p.rigidity.stiffness;
        *stiffness_field = 1u;
        break;
    default: /* contracture */
        *peak = c->p.contracture.max_torque;
        *peak_field = 5u;
        *stiffness = c->p.contracture.stiffness + c->p.contracture.max_torque / c->p.contracture.toe;
        *stiffness_field = 3u;
        break;
    }
}

uint8_t cr_render_model_load(cr_render_model *model, uint8_t count, const uint8_t *kinds,
                             const float (*values)[CR_COMPONENT_VALUES], const uint8_t *lengths,
                             const cr_render_limits *limits, cr_refusal *why)
{
    cr_refusal none = {CR_OK, 255u, 255u, 0.0f};
    *why = none;
    checker whole = {why, 255u, 0u};
    if (count == 0u || count > CR_MAX_COMPONENTS) {
        return refuse(&whole, CR_ERR_RANGE, 255u - 0u, (float)CR_MAX_COMPONENTS);
    }
    if (!(limits->period > 0.0f) || !isfinite(limits->period)) {
        return refuse(&whole, CR_ERR_RANGE, 255u, 0.0f);
    }
    /* Built in place (no copy on the small MCU stack); a refusal leaves an empty model. */
    cr_render_model *built = model;
    memset(built, 0, sizeof(*built));
    for (uint8_t i = 0; i < count; i++) {
        checker c = {why, i, 0u};
        const float *v = values[i];
        uint32_t need = cr_component_value_count(kinds[i], v[0]);
        if (need == 0u) {
            /* an unknown kind (or a slip transient's unknown trigger kind, value 0) */
            return refuse(&c, CR_ERR_RANGE, kinds[i] == CR_KIND_SLIP_TRANSIENT ? 0u : 255u,
                          (float)(CR_KIND_COUNT - 1));
        }
        if (lengths[i] != need) {
            return refuse(&c, CR_ERR_MALFORMED, 255u, (float)need);
        }
        for (uint32_t k = 0; k < need; k++) {
            if (!isfinite(v[k]) || fabsf(v[k]) > VALUE_MAX) {
                return refuse(&c, CR_ERR_RANGE, k, VALUE_MAX);
            }
        }
        cr_component *out = &built->component[i];
        out->kind = kinds[i];
        uint8_t r;
        switch (kinds[i]) {
        case CR_KIND_CREPITUS:
            r = crepitus_load(&c, v, &out->p.crepitus);
            break;
        case CR_KIND_ROUGHNESS:
            r = roughness_load(&c, v, &out->p.roughness);
            break;
        case CR_KIND_SLIP_TRANSIENT:
            r = slip_load(&c, v, kinds, values, lengths, i, limits, &out->p.slip);
            break;
        case CR_KIND_SPASTICITY:
            r = spasticity_load(&c, v, &out->p.spasticity);
            break;
        case CR_KIND_RIGIDITY:
            r = rigidity_load(&c, v, &out->p.rigidity);
            break;
        default:
            r = contracture_load(&c, v, limits, &out->p.contracture);
            break;
        }
        if (r != CR_OK) {
            built->count = 0;
            return r;
        }
        built->count = (uint8_t)(i + 1u);
    }
    /* What the device can present: each component, then the sum (render.validate). */
    float total_peak = 0.0f;
    float total_stiffness = 0.0f;
    uint8_t worst = 0;
    float worst_stiffness = -1.0f;
    uint8_t worst_field = 255u;
    uint8_t largest = 0;
    float largest_peak = -1.0f;
    uint8_t largest_field = 255u;
    for (uint8_t i = 0; i < count; i++) {
        float peak, stiffness;
        uint8_t peak_field, stiffness_field;
        component_bounds(&built->component[i], &peak, &peak_field, &stiffness, &stiffness_field);
        if (peak > limits->presentable) {
            checker c = {why, i, 0u};
            built->count = 0;
            return refuse(&c, CR_ERR_DELIVERABLE, peak_field, limits->presentable);
        }
        total_peak += peak;
        total_stiffness += stiffness;
        if (peak > largest_peak) {
            largest = i;
            largest_peak = peak;
            largest_field = peak_field;
        }
        if (stiffness > worst_stiffness) {
            worst = i;
            worst_stiffness = stiffness;
            worst_field = stiffness_field;
        }
    }
    if (total_peak > limits->presentable) {
        checker c = {why, largest, 0u};
        built->count = 0;
        return refuse(&c, CR_ERR_DELIVERABLE, largest_field,
                      limits->presentable - (total_peak - largest_peak));
    }
    /* Sampled-spring passivity at this period (Colgate and Schenkel): b > K T / 2. */
    if (!(total_stiffness * limits->period * 0.5f < limits->damping)) {
        checker c = {why, worst, 0u};
        built->count = 0;
        return refuse(&c, CR_ERR_PASSIVITY, worst_field, 2.0f * limits->damping / limits->period);
    }
    built->reported = first_stick_slip(built);
    return CR_OK;
}

void cr_render_model_stick_slip(cr_render_model *model, const cr_model_params *params)
{
    memset(model, 0, sizeof(*model));
    model->count = 1;
    model->component[0].kind = CR_KIND_CREPITUS;
    cr_crepitus *p = &model->component[0].p.crepitus;
    p->model[0] = *params;
    p->channels = 1;
    p->plain = 1;
    p->taper = 0.1f;
    p->direction_velocity = 0.05f;
    model->reported = 0;
}

void cr_render_init(const cr_render_model *model, cr_render_state *state, float phi,
                    float phi_dot)
{
    memset(state, 0, sizeof(*state));
    for (uint8_t i = 0; i < model->count; i++) {
        const cr_component *c = &model->component[i];
        cr_component_state *s = &state->component[i];
        switch (c->kind) {
        case CR_KIND_CREPITUS:
            crepitus_init(&c->p.crepitus, &s->crepitus, phi);
            break;
        case CR_KIND_ROUGHNESS:
            roughness_init(&s->roughness, phi, phi_dot);
            break;
        case CR_KIND_SLIP_TRANSIENT:
            if (c->p.slip.trigger_kind == CR_KIND_CREPITUS) {
                crepitus_init(&c->p.slip.trigger.crepitus, &s->slip.trigger.crepitus, phi);
            } else {
                roughness_init(&s->slip.trigger.roughness, phi, phi_dot);
            }
            break;
        case CR_KIND_RIGIDITY:
            s->rigidity.phi = phi;
            break;
        default:
            break;
        }
    }
}

float cr_render_step(const cr_render_model *model, cr_render_state *state, float phi,
                     float phi_dot, float phi_ddot, float dt, cr_model_events *events)
{
    if (events != 0) {
        events->count = 0;
    }
    int reported = model->reported;
    float total = 0.0f;
    for (uint8_t i = 0; i < model->count; i++) {
        const cr_component *c = &model->component[i];
        cr_component_state *s = &state->component[i];
        cr_model_events *ev = (int)i == reported ? events : 0;
        float torque;
        switch (c->kind) {
        case CR_KIND_CREPITUS:
            torque = crepitus_step(&c->p.crepitus, &s->crepitus, phi, phi_dot, phi_ddot, dt, ev);
            break;
        case CR_KIND_ROUGHNESS:
            torque =
                roughness_step(&c->p.roughness, &s->roughness, phi, phi_dot, phi_ddot, dt, ev);
            break;
        case CR_KIND_SLIP_TRANSIENT: {
            int8_t k = c->p.slip.follows;
            const cr_component_state *followed = k >= 0 ? &state->component[k] : 0;
            torque = slip_step(&c->p.slip, &s->slip, followed, phi, phi_dot, phi_ddot, dt);
            break;
        }
        case CR_KIND_SPASTICITY:
            torque = spasticity_torque(&c->p.spasticity, phi, phi_dot);
            break;
        case CR_KIND_RIGIDITY:
            torque = rigidity_step(&c->p.rigidity, &s->rigidity, phi, dt);
            break;
        default:
            torque = contracture_torque(&c->p.contracture, phi, phi_dot);
            break;
        }
        state->torque[i] = torque;
        total += torque;
    }
    return total;
}

void cr_render_theta_phase(const cr_render_model *model, const cr_render_state *state,
                           float *theta, uint8_t *phase)
{
    int i = model->reported;
    if (i < 0 || i >= model->count) {
        *theta = 0.0f;
        *phase = CR_PHASE_STICK;
        return;
    }
    const cr_model_state *m = model->component[i].kind == CR_KIND_CREPITUS
                                  ? &state->component[i].crepitus.channel[0]
                                  : &state->component[i].roughness.model;
    *theta = m->theta;
    *phase = m->phase;
}
