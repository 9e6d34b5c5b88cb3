/*
 * host_knee.c - the rigid-cuff knee of backend/model/knee.py (KneePlant._step_rigid) in C, and
 * the board loop of host_port.c (cr_knee_run) steps it with the firmware core tick by tick.
 *
 * The expressions are those of knee.py in the same order, in double precision (the library is
 * built with -ffp-contract=off), so a run here equals the Python plant's to the bit.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>

#include "host_knee.h"

#define CR_EXPORT __attribute__((visibility("default")))
#define CR_PI 3.141592653589793 /* Python's math.pi */

CR_EXPORT size_t cr_knee_size(void) { return sizeof(cr_knee); }

/* One plant period with the current set-point [A] (device direction), as ProfiledKnee.step. */
CR_EXPORT void cr_knee_step(cr_knee *k, double current_command_a)
{
    double command = k->motor_sign * current_command_a;
    if (command != command) {
        command = 0.0; /* NaN: the amplifier disables */
    }
    if (command > k->limit) {
        command = k->limit;
    } else if (command < -k->limit) {
        command = -k->limit;
    }
    double t = k->t, q = k->q, v = k->v, current = k->current, hand_torque = k->hand_torque;
    const double h = k->h;
    for (int32_t i = 0; i < k->substeps; i++) {
        current += (command - current) * k->blend;
        double motor = current * k->per_amp;
        double passive = -k->damping * v - k->stiffness * (q - k->rest);
        if (k->gravity != 0.0) {
            passive -= k->gravity * sin(q);
        }
        if (k->reference != CR_KNEE_NO_HAND) {
            double q_ref, v_ref;
            if (k->reference == CR_KNEE_SINUSOID) {
                double w = 2.0 * CR_PI * k->ref_f;
                double s = sin(w * t);
                q_ref = k->ref_c + k->ref_a * s;
                v_ref = k->ref_a * w * cos(w * t);
            } else {
                q_ref = k->ref_f + k->ref_a * t;
                v_ref = k->ref_a;
            }
            double tau = k->hand_k * (q_ref - q) + k->hand_b * (v_ref - v);
            hand_torque = tau > k->hand_max ? k->hand_max : tau < -k->hand_max ? -k->hand_max : tau;
        } else {
            hand_torque = 0.0;
        }
        double th = tanh(v / k->v_s);
        double slope = k->f0 * (1.0 - th * th) / k->v_s;
        double force = hand_torque + passive + motor - k->f0 * th + slope * v;
        double v_new = (v + h * force / k->inertia) / (1.0 + h * slope / k->inertia);
        k->acceleration = (v_new - v) / h;
        q = q + h * v_new;
        v = v_new;
        t = t + h;
    }
    k->t = t;
    k->q = q;
    k->v = v;
    k->current = current;
    k->hand_torque = hand_torque;
}

/* The encoder count in device direction (round half to even, as Python's round). */
CR_EXPORT int32_t cr_knee_encoder(const cr_knee *k)
{
    return k->encoder_sign * (int32_t)nearbyint(k->q * k->counts_per_radian + k->zero_counts);
}

/* The measured motor current in device direction [A]. */
CR_EXPORT double cr_knee_measured(const cr_knee *k) { return k->motor_sign * k->current; }
