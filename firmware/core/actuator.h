/*
 * actuator.h - from the model's torque to a motor current (port of backend/model/actuator.py),
 * and the motion estimate from encoder angles (port of backend/model/estimator.py).
 */
#ifndef CR_ACTUATOR_H
#define CR_ACTUATOR_H

#include <stdbool.h>

typedef struct {
    float gear_friction;      /* kinetic gear friction at the joint [N m] */
    float compensation_gain;  /* fraction compensated, 0..1 */
    float smoothing_velocity; /* tanh fade-in velocity [rad/s], > 0 */
    float torque_per_amp;     /* N * k_t * eta [N m/A], > 0 */
    float torque_limit;       /* joint torque saturation [N m], > 0 */
} cr_actuator;

/* Saturated joint torque [N m] for the presented torque T [N m] at velocity v [rad/s]. */
float cr_actuator_joint_torque(const cr_actuator *a, float presented, float velocity,
                               bool *saturated);
/* Motor current [A] for that joint torque (before the motor direction sign). */
float cr_actuator_current(const cr_actuator *a, float presented, float velocity, bool *saturated);

typedef struct {
    float alpha_v;      /* 1 - exp(-w_v dt) */
    float alpha_a;      /* 1 - exp(-w_a dt) */
    float dt;           /* [s] */
    float angle;        /* [rad] */
    float velocity;     /* [rad/s] */
    float acceleration; /* [rad/s^2] */
    bool has_angle;
} cr_estimator;

void cr_estimator_init(cr_estimator *e, float velocity_cutoff_hz, float acceleration_cutoff_hz,
                       float dt);
void cr_estimator_reset(cr_estimator *e, float angle);
void cr_estimator_update(cr_estimator *e, float angle);

#endif
