/* Wing kinematics (docs/model.md, "Wing kinematics").
 *
 * Stroke: phi = offset - amplitude/2 cos(phase), so the downstroke (wing moving forward) is
 * phase in (0, pi).  Rotation: eta = aoa_down in the downstroke and pi - aoa_up in the
 * upstroke; around each reversal it turns over a phase window of 2 pi rotation_duration with
 * the C2 ramp s(t) = t - sin(2 pi t)/(2 pi), so the wing angles never jump. */
#include <math.h>
#include "kinematics.h"

#define TWO_PI 6.283185307179586

/* 2 pi = TWO_PI_HI + TWO_PI_LO exactly, each of 25 significant bits */
#define TWO_PI_HI 6.283185243606567       /* 0x1.921fb5p+2 */
#define TWO_PI_LO 6.357301884918343e-08   /* 0x1.110b46p-24 */

/* fmod(x, TWO_PI) to the bit, with less work than the library's */
static double fmod_two_pi(double x)
{
    /* x - n 2 pi with n = trunc(x / 2 pi): n TWO_PI_HI and n TWO_PI_LO are exact for |n| < 2^28, and so
     * is x - n TWO_PI_HI (x and n TWO_PI_HI agree in their leading bits), and the remainder itself is
     * a double: it comes out exact, as fmod's.  Where x / 2 pi rounds across an integer, n is one
     * off and the remainder outside fmod's range: n is corrected. */
    if (!(fabs(x) < 67108864.0 * TWO_PI)) return fmod(x, TWO_PI);   /* (also NaN and infinities) */
    const double sign = x < 0.0 ? -1.0 : 1.0;
    double n = (double)(long long)(x / TWO_PI);
    double r = (x - n * TWO_PI_HI) - n * TWO_PI_LO;
    if (r * sign < 0.0 || fabs(r) >= TWO_PI) {
        n += r * sign < 0.0 ? -sign : sign;
        r = (x - n * TWO_PI_HI) - n * TWO_PI_LO;
    }
    return copysign(r, x);   /* (fmod's zero has the sign of x) */
}

/* pi/2 = PIO2_HI + PIO2_LO to about 2^-86: PIO2_HI of 33 significant bits, PIO2_LO the rest rounded */
#define PIO2_HI 1.5707963267341256       /* 0x1.921fb544p+0 */
#define PIO2_LO 6.077100506506192e-11    /* 0x1.0b4611a626331p-34 */
#define SIN_COS_LIMIT 1048576.0   /* |x| below which sin_cos reduces x itself */

/* sin x and cos x together, within 1.5 ulp, and 1.2 ulp of 1 absolute (tests/test_kinematics_math.py).
 * x is reduced to r in about [-pi/4, pi/4] by a multiple n of pi/2, exactly but for PIO2_LO's
 * rounding (n PIO2_HI is exact for |n| < 2^20, and so is x - n PIO2_HI), and sin r, cos r are
 * their Taylor series to r^17 and r^16 (the next terms are below 1e-19 and 3e-18).  About half
 * the work of the library's sin and cos, and the same numbers with every C library; at 0 (the
 * sign of sin(-0)) and beyond SIN_COS_LIMIT the library's. */
static void sin_cos(double x, double *s, double *c)
{
    if (!(fabs(x) < SIN_COS_LIMIT) || x == 0.0) {   /* (and sin(-0) = -0) */
        *s = sin(x);
        *c = cos(x);
        return;
    }
    const long long n = (long long)(x * (2.0 / M_PI) + (x < 0.0 ? -0.5 : 0.5));   /* nearest */
    const double r = (x - n * PIO2_HI) - n * PIO2_LO, z = r * r;
    const double sr = r + r * z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362880.0
                      + z * (-1.0 / 39916800.0 + z * (1.0 / 6227020800.0 + z * (-1.0 / 1307674368000.0
                      + z * (1.0 / 355687428096000.0))))))));
    const double hz = 0.5 * z, w = 1.0 - hz;   /* cos r = w + the rounding error of w + the rest */
    const double cr = w + (((1.0 - w) - hz) + z * z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40320.0
                      + z * (-1.0 / 3628800.0 + z * (1.0 / 479001600.0 + z * (-1.0 / 87178291200.0
                      + z * (1.0 / 20922789888000.0))))))));
    switch (n & 3) {   /* the quadrant (two's complement: also for negative n) */
    case 0: *s = sr; *c = cr; break;
    case 1: *s = cr; *c = -sr; break;
    case 2: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
    }
}

/* eta = from + (to - from) s(xi) with xi = (ph - ph_start) / width, and its two time
 * derivatives (from, to and their rates vary with the filtered commands). */
static void flip(WingState *ws, double from, double from_rate, double from_accel, double to, double to_rate,
                 double to_accel, double xi, double xi_rate, double xi_accel)
{
    const double turn = to - from, turn_rate = to_rate - from_rate, turn_accel = to_accel - from_accel;
    /* the ramp s(xi) = xi - sin(2 pi xi) / (2 pi) and its two derivatives */
    double sn, cs;
    sin_cos(TWO_PI * xi, &sn, &cs);
    const double s = xi - sn / TWO_PI, s1 = 1.0 - cs, s2 = TWO_PI * sn;
    ws->rotation = from + turn * s;
    ws->rotation_rate = from_rate + turn_rate * s + turn * s1 * xi_rate;
    ws->rotation_accel = from_accel + turn_accel * s + 2.0 * turn_rate * s1 * xi_rate
                         + turn * (s2 * xi_rate * xi_rate + s1 * xi_accel);
}

WingPhase wing_phase(double phase, double phase_rate, double phase_accel)
{
    WingPhase p = {phase, 0.0, 0.0, phase_rate, phase_accel};
    sin_cos(phase, &p.sin, &p.cos);
    return p;
}

WingState wing_kinematics(const WingCommand *cmd, const WingPhase *phase, double rotation_duration,
                          double rotation_phase)
{
    WingState ws;
    const double c = phase->cos, s = phase->sin, phase_rate = phase->rate, phase_accel = phase->accel;
    ws.stroke = cmd->offset - 0.5 * cmd->amplitude * c;
    ws.stroke_rate = 0.5 * cmd->amplitude * s * phase_rate + cmd->offset_rate
                     - 0.5 * cmd->amplitude_rate * c;
    ws.stroke_accel = cmd->offset_accel - 0.5 * cmd->amplitude_accel * c + cmd->amplitude_rate * s * phase_rate
                      + 0.5 * cmd->amplitude * (c * phase_rate * phase_rate + s * phase_accel);

    const double eta_down = cmd->aoa_down, eta_up = M_PI - cmd->aoa_up;
    const double up_rate = -cmd->aoa_up_rate, up_accel = -cmd->aoa_up_accel;
    const double half = M_PI * rotation_duration;         /* half-width of the flip window */
    const double xi_rate = phase_rate / (2.0 * half), xi_accel = phase_accel / (2.0 * half);
    double ph = fmod_two_pi(phase->phase - TWO_PI * rotation_phase);
    if (ph < 0.0) ph += TWO_PI;
    if (ph < half) ph += TWO_PI;                          /* flip around the dorsal reversal */
    if (ph <= M_PI - half) {
        ws.rotation = eta_down;
        ws.rotation_rate = cmd->aoa_down_rate;
        ws.rotation_accel = cmd->aoa_down_accel;
    } else if (ph < M_PI + half) {                        /* ventral reversal: supination */
        flip(&ws, eta_down, cmd->aoa_down_rate, cmd->aoa_down_accel, eta_up, up_rate, up_accel,
             (ph - (M_PI - half)) / (2.0 * half), xi_rate, xi_accel);
    } else if (ph <= TWO_PI - half) {
        ws.rotation = eta_up;
        ws.rotation_rate = up_rate;
        ws.rotation_accel = up_accel;
    } else {                                              /* dorsal reversal: pronation */
        flip(&ws, eta_up, up_rate, up_accel, eta_down, cmd->aoa_down_rate, cmd->aoa_down_accel,
             (ph - (TWO_PI - half)) / (2.0 * half), xi_rate, xi_accel);
    }
    ws.aoa = ws.rotation <= 0.5 * M_PI ? ws.rotation : M_PI - ws.rotation;
    sin_cos(ws.stroke, &ws.stroke_sin, &ws.stroke_cos);
    sin_cos(ws.rotation, &ws.rotation_sin, &ws.rotation_cos);
    return ws;
}
