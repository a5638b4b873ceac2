/* Wing kinematics: stroke angle and wing rotation of one wing from its commands and the phase. */
#ifndef INSECT_KINEMATICS_H
#define INSECT_KINEMATICS_H

#include "names.h"
INSECT_BEGIN_INTERNAL

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct {
    double amplitude;      /* peak-to-peak stroke amplitude [rad] */
    double offset;         /* mean stroke angle, + forward [rad] */
    double aoa_down;       /* mid-downstroke geometric angle of attack [rad] */
    double aoa_up;         /* mid-upstroke geometric angle of attack [rad] */
    /* first and second time derivatives of the filtered commands [rad/s, rad/s2] */
    double amplitude_rate, offset_rate, aoa_down_rate, aoa_up_rate;
    double amplitude_accel, offset_accel, aoa_down_accel, aoa_up_accel;
} WingCommand;

typedef struct {
    double stroke;         /* stroke angle phi, from the lateral axis, + forward [rad] */
    double stroke_rate;    /* d(phi)/dt [rad/s] */
    double rotation;       /* chord angle eta from the forward stroke direction, in [0, pi] [rad] */
    double aoa;            /* geometric angle of attack min(eta, pi - eta) [rad] */
    double stroke_accel;   /* d2(phi)/dt2 [rad/s2] */
    double rotation_rate;  /* d(eta)/dt [rad/s] */
    double rotation_accel; /* d2(eta)/dt2 [rad/s2] */
    double stroke_sin, stroke_cos, rotation_sin, rotation_cos; /* of stroke and rotation, for the wing's axes */
} WingState;

/* The wingbeat phase, shared by both wings: phase [rad] (0 = dorsal reversal, downstroke for
 * phase in (0, pi)), its cosine and sine, rate = 2 pi f [rad/s] and its time derivative [rad/s2]. */
typedef struct {
    double phase, cos, sin, rate, accel;
} WingPhase;

WingPhase wing_phase(double phase, double phase_rate, double phase_accel);

/* rotation_duration and rotation_phase as fractions of the wingbeat period (constant). */
WingState wing_kinematics(const WingCommand *cmd, const WingPhase *phase, double rotation_duration,
                          double rotation_phase);

INSECT_END_INTERNAL
#endif
