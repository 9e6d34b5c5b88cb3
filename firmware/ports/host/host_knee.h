/*
 * host_knee.h - the simulated knee of the host board (backend/model/knee.py, rigid cuffs).
 *
 * Host-only: the wearer and the dummy's link, motor current loop and encoder, stepped in C so
 * that the simulated device and the emulator run their 4-10 kHz ticks without a Python call per
 * tick. The Python plant (KneePlant) is the reference; backend/hardware/native_knee.py fills this
 * struct from it and tests/hardware/test_native_knee.py checks the two agree to the bit.
 * All doubles, in the units of knee.py (rad, rad/s, N·m, kg·m², A, s).
 */
#ifndef CR_HOST_KNEE_H
#define CR_HOST_KNEE_H

#include <stdint.h>

enum { CR_KNEE_NO_HAND = 0, CR_KNEE_SINUSOID = 1, CR_KNEE_CONSTANT_VELOCITY = 2 };

typedef struct {
    /* constants (set once from the Python plant) */
    double per_amp;      /* N·k_t·η [N·m/A] */
    double damping;      /* passive knee damping [N·m·s/rad] */
    double stiffness;    /* passive knee stiffness [N·m/rad] */
    double rest;         /* rest angle [rad] */
    double gravity;      /* m·g·l [N·m]; 0: off */
    double f0;           /* gear friction [N·m] */
    double v_s;          /* gear friction velocity [rad/s] */
    double inertia;      /* leg + link [kg·m²] */
    double ref_a;        /* sinusoid amplitude [rad] | constant velocity [rad/s] */
    double ref_f;        /* sinusoid frequency [Hz] | start angle [rad] */
    double ref_c;        /* sinusoid center [rad] */
    double hand_k;       /* hand stiffness [N·m/rad] */
    double hand_b;       /* hand damping [N·m·s/rad] */
    double hand_max;     /* hand torque limit [N·m] */
    double limit;        /* amplifier current limit [A] */
    double h;            /* substep [s] */
    double blend;        /* current-loop blend per substep */
    double motor_sign;   /* ±1: positive current vs flexion torque */
    double counts_per_radian;
    double zero_counts;  /* joint zero in encoder counts */
    int32_t encoder_sign;
    int32_t reference;   /* CR_KNEE_* */
    int32_t substeps;
    int32_t pad;
    /* state */
    double t;            /* [s] */
    double q;            /* leg = link angle [rad] */
    double v;            /* [rad/s] */
    double current;      /* motor current [A] */
    double hand_torque;  /* [N·m] */
    double acceleration; /* link acceleration [rad/s²] */
} cr_knee;

void cr_knee_step(cr_knee *k, double current_command_a);
int32_t cr_knee_encoder(const cr_knee *k);
double cr_knee_measured(const cr_knee *k);

#endif
