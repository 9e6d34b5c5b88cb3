/* actuator.c - actuator chain and motion estimator (see actuator.h). */
#include "actuator.h"

#include <math.h>

float cr_actuator_joint_torque(const cr_actuator *a, float presented, float velocity,
                               bool *saturated)
{
    float torque = -presented + a->compensation_gain * a->gear_friction *
                                    tanhf(velocity / a->smoothing_velocity);
    bool clamp = false;
    if (torque != torque) { /* NaN: zero torque is the safe value */
        torque = 0.0f;
        clamp = true;
    } else if (torque > a->torque_limit) {
        torque = a->torque_limit;
        clamp = true;
    } else if (torque < -a->torque_limit) {
        torque = -a->torque_limit;
        clamp = true;
    }
    if (saturated != 0) {
        *saturated = clamp;
    }
    return torque;
}

float cr_actuator_current(const cr_actuator *a, float presented, float velocity, bool *saturated)
{
    return cr_actuator_joint_torque(a, presented, velocity, saturated) / a->torque_per_amp;
}

void cr_estimator_init(cr_estimator *e, float velocity_cutoff_hz, float acceleration_cutoff_hz,
                       float dt)
{
    const float two_pi = 6.28318530717959f;
    e->alpha_v = 1.0f - expf(-two_pi * velocity_cutoff_hz * dt);
    e->alpha_a = 1.0f - expf(-two_pi * acceleration_cutoff_hz * dt);
    e->dt = dt;
    cr_estimator_reset(e, 0.0f);
    e->has_angle = false;
}

void cr_estimator_reset(cr_estimator *e, float angle)
{
    e->angle = angle;
    e->velocity = 0.0f;
    e->acceleration = 0.0f;
    e->has_angle = true;
}

void cr_estimator_update(cr_estimator *e, float angle)
{
    if (!e->has_angle) {
        e->angle = angle;
        e->has_angle = true;
        return;
    }
    float raw_velocity = (angle - e->angle) / e->dt;
    float old_velocity = e->velocity;
    float velocity = old_velocity + (raw_velocity - old_velocity) * e->alpha_v;
    float raw_acceleration = (velocity - old_velocity) / e->dt;
    e->acceleration += (raw_acceleration - e->acceleration) * e->alpha_a;
    e->velocity = velocity;
    e->angle = angle;
}
