/* A discrete controller of the InsectHover file format (docs/controller_file.md), in plain C99
 * with no FMI include: a robot's firmware compiles controller_law.c alone.
 *
 * Both kinds of the file in one form, on the deviation e = y - reference of the read states:
 *     v      = C w + D e,            each v_i clipped to +-virtual_limit[i]
 *     u_ask  = trim + mixer v,       u = u_ask clipped to [input_low, input_high]
 *     w_next = A w + B e + G v + AW (u - u_ask)
 * State feedback:  C = -K_internal, D = -K_virtual, A = F_internal, B = H_internal,
 *                  G = G_internal (with the clipped v), AW = anti_windup (or 0).
 * Output feedback: C = Cc, D = Dc, A = Ac, B = Bc, G = 0, AW = anti_windup (or 0),
 *                  no virtual limits (infinite).
 *
 * The schedule (ControllerClock) is design.verify's: samples at start + k sample_time, each
 * command released sample time + delay later and held until the next one falls due; on a
 * clock that only ticks at communication points, a sample is taken at the first point at or
 * after its instant and a command released at the first point at or after its due time (exact
 * when the communication step divides the sample time and the delay).
 * Units SI (rad, m, s). No globals, no allocation. */
#ifndef CONTROLLER_LAW_H
#define CONTROLLER_LAW_H

#include <stddef.h>

#define CTL_MAX_STATES 12     /* the plant's twelve body states */
#define CTL_MAX_INPUTS 9      /* the plant's kinematic commands (frequency, 8 wing inputs) */
#define CTL_MAX_VIRTUAL 9
#define CTL_MAX_INTERNAL 40   /* internal states w (command filter, delayed commands, integrators) */
#define CTL_MAX_PENDING 16    /* commands sampled but not yet due: delay < (CTL_MAX_PENDING - 1) sample times */

typedef struct {
    int n_states, n_virtual, n_inputs, n_internal;
    double sample_time;                           /* [s] > 0 */
    double delay;                                 /* [s] >= 0 */
    double reference[CTL_MAX_STATES];             /* y at the sampling instant on the orbit */
    double trim[CTL_MAX_INPUTS];                  /* u at trim */
    double input_low[CTL_MAX_INPUTS], input_high[CTL_MAX_INPUTS];   /* may be -+INFINITY */
    double virtual_limit[CTL_MAX_VIRTUAL];        /* > 0, INFINITY = none */
    double mixer[CTL_MAX_INPUTS][CTL_MAX_VIRTUAL];
    double A[CTL_MAX_INTERNAL][CTL_MAX_INTERNAL];
    double B[CTL_MAX_INTERNAL][CTL_MAX_STATES];
    double C[CTL_MAX_VIRTUAL][CTL_MAX_INTERNAL];
    double D[CTL_MAX_VIRTUAL][CTL_MAX_STATES];
    double G[CTL_MAX_INTERNAL][CTL_MAX_VIRTUAL];
    double AW[CTL_MAX_INTERNAL][CTL_MAX_INPUTS];
} ControllerLaw;

/* 0 if the law is admissible; else 1 and msg names the offending quantity and its range. */
int controller_law_check(const ControllerLaw *law, char *msg, size_t msg_size);

/* One sample: the command u [n_inputs] from the measurement y [n_states] (absolute values of
 * the read states), and w [n_internal] advanced in place. Returns 1 if a command was clipped. */
int controller_law_command(const ControllerLaw *law, const double y[], double w[], double u[]);

typedef struct {
    double due;                    /* [s] */
    double u[CTL_MAX_INPUTS];
} PendingCommand;

typedef struct {
    double start_time;             /* [s] time of sample 0 */
    long next_sample;              /* index of the next sample to take */
    double w[CTL_MAX_INTERNAL];
    double output[CTL_MAX_INPUTS]; /* the command applied now */
    int n_pending;
    PendingCommand pending[CTL_MAX_PENDING];
} ControllerClock;

/* w = 0, output = trim, the first sample at start_time. */
void controller_clock_reset(const ControllerLaw *law, ControllerClock *c, double start_time);

/* At time t with the measurement y: take the sample that is due (if any) and release every
 * command that is due, in order (the last one due is the output). */
void controller_clock_advance(const ControllerLaw *law, ControllerClock *c, double t, const double y[]);

/* The commands due by time t without a new sample (after a step ending at t). */
void controller_clock_release(const ControllerLaw *law, ControllerClock *c, double t);

#endif
