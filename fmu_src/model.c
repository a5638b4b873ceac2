/* InsectHover model: checks, derived quantities, right-hand side, CS integrator.
 * The equations are written out in docs/model.md. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "model.h"
#include "kinematics.h"
#include "aero.h"
#include "quadrature.h"
#include "start_values.h"
#include "nominals.h"

#define TWO_PI 6.283185307179586

#define STATE_VR_ENTRY(id) VR_##id,
const unsigned STATE_VR[N_STATES] = {FMU_STATES(STATE_VR_ENTRY)};

/* The filter states follow the command inputs in the same order (VR 0..8). */
#define FILTER0 S_frequency_filtered

void model_set_start_values(ModelData *d)
{
    memset(d, 0, sizeof *d);
    for (int i = 0; i < N_REALS; i++) d->real[i] = REAL_START[i];
    for (int i = 0; i < N_INTEGERS; i++) d->integer[i] = INTEGER_START[i];
    for (int i = 0; i < N_BOOLEANS; i++) d->boolean[i] = BOOLEAN_START[i];
}

/* ---------------------------------------------------------------- checks */

#define NAME_ENTRY(id, name, ...) name,
#define DER_NAME_ENTRY(id) "der(" #id ")",
static const char *const REAL_NAME[N_REALS] = {
    FMU_REALS(NAME_ENTRY) FMU_STATES(DER_NAME_ENTRY)
};

static int fail(ModelMessage *msg, const char *name, double value, const char *range)
{
    snprintf(msg->text, sizeof msg->text, "%s = %.17g is not admissible: %s", name, value, range);
    return -1;
}

const char *model_real_name(unsigned vr)
{
    return vr < N_REALS ? REAL_NAME[vr] : "an unknown variable";
}

/* The admissible range of each Real with one, closed: [lo, hi].  modelDescription.xml declares
 * exactly these as min and max (variables.h; tests/test_ranges.py walks them), so a value
 * the FMU accepts is one the XML allows and the other way round.  Where zero itself is not
 * admissible (a frequency, a mass, a length) the minimum is a small positive value. */
typedef struct {
    double lo, hi;
    const char *text;   /* the range as the messages state it */
} RealRange;

static int real_range(unsigned vr, RealRange *r)
{
    static const RealRange
        frequency = {1e-3, 1e4, "admissible range [0.001, 10000] Hz"},
        amplitude = {0.0, M_PI, "admissible range [0, pi] rad (at most 180 deg peak to peak)"},
        offset = {-0.5 * M_PI, 0.5 * M_PI, "admissible range [-pi/2, pi/2] rad"},
        aoa = {0.0, 0.5 * M_PI, "admissible range [0, pi/2] rad"},
        force = {-1e4, 1e4, "admissible range [-10000, 10000] N"},
        torque = {-1e4, 1e4, "admissible range [-10000, 10000] N m"},
        mass = {1e-12, 10.0, "admissible range [1e-12, 10] kg"},
        length = {1e-6, 1.0, "admissible range [1e-06, 1] m"},
        moment = {0.01, 0.99, "admissible range [0.01, 0.99], with r1_hat < r2_hat < sqrt(r1_hat)"},
        hinge = {-1.0, 1.0, "admissible range [-1, 1] m"},
        lateral = {0.0, 1.0, "admissible range [0, 1] m"},
        inertia = {1e-20, 1.0, "admissible range [1e-20, 1] kg m2, with Ixx*Izz > Ixz^2"},
        product = {-1.0, 1.0, "admissible range [-1, 1] kg m2, with Ixx*Izz > Ixz^2"},
        density = {0.0, 1e4, "admissible range [0, 10000] kg/m3 (0 = vacuum)"},
        gravity = {0.0, 1e3, "admissible range [0, 1000] m/s2"},
        duration = {0.01, 0.5, "admissible range [0.01, 0.5] of the wingbeat"},
        phase = {-0.25, 0.25, "admissible range [-0.25, 0.25] of the wingbeat"},
        time_constant = {1e-6, 10.0, "admissible range [1e-06, 10] s"},
        chord_fraction = {0.0, 1.0, "admissible range [0, 1] of the chord"},
        gain = {0.0, 2.0, "admissible range [0, 2]"},
        wake_time = {0.005, 0.25, "admissible range [0.005, 0.25] of the wingbeat"};
    const RealRange *range = NULL;
    switch (vr) {
    case VR_frequency: range = &frequency; break;
    case VR_stroke_amplitude_left: case VR_stroke_amplitude_right: range = &amplitude; break;
    case VR_stroke_offset_left: case VR_stroke_offset_right: range = &offset; break;
    case VR_aoa_down_left: case VR_aoa_down_right: case VR_aoa_up_left: case VR_aoa_up_right: range = &aoa; break;
    case VR_dist_force_x: case VR_dist_force_y: case VR_dist_force_z: range = &force; break;
    case VR_dist_torque_x: case VR_dist_torque_y: case VR_dist_torque_z: range = &torque; break;
    case VR_mass: range = &mass; break;
    case VR_wing_length: case VR_mean_chord: range = &length; break;
    case VR_r1_hat: case VR_r2_hat: range = &moment; break;
    case VR_hinge_height: case VR_hinge_forward: range = &hinge; break;
    case VR_hinge_lateral: range = &lateral; break;
    case VR_Ixx: case VR_Iyy: case VR_Izz: range = &inertia; break;
    case VR_Ixz: range = &product; break;
    case VR_air_density: range = &density; break;
    case VR_gravity: range = &gravity; break;
    case VR_rotation_duration: range = &duration; break;
    case VR_rotation_phase: range = &phase; break;
    case VR_command_time_constant: range = &time_constant; break;
    case VR_pitch_axis: range = &chord_fraction; break;
    case VR_wake_capture_gain: range = &gain; break;
    case VR_wake_capture_time: range = &wake_time; break;
    default: return 0;
    }
    *r = *range;
    return 1;
}

int model_check_real(unsigned vr, double value, ModelMessage *msg)
{
    RealRange r;
    const int ranged = real_range(vr, &r);
    if (!isfinite(value)) return fail(msg, model_real_name(vr), value, ranged ? r.text : "it must be a finite number");
    return !ranged || (value >= r.lo && value <= r.hi) ? 0 : fail(msg, model_real_name(vr), value, r.text);
}

int model_check_integer(unsigned vr, int value, ModelMessage *msg)
{
    if (vr == FIRST_INTEGER_VR + VR_n_blade_elements && (value < 1 || value > MAX_BLADE_ELEMENTS)) {
        snprintf(msg->text, sizeof msg->text, "n_blade_elements = %d is not admissible: admissible range [1, %d]", value, MAX_BLADE_ELEMENTS);
        return -1;
    }
    if (vr == FIRST_INTEGER_VR + VR_steps_per_wingbeat && (value < 4 || value > 1000000)) {
        snprintf(msg->text, sizeof msg->text, "steps_per_wingbeat = %d is not admissible: admissible range [4, 1000000]", value);
        return -1;
    }
    return 0;
}

int model_prepare(ModelData *d, ModelMessage *msg)
{
    for (unsigned vr = 0; vr < N_REALS; vr++)
        if (model_check_real(vr, d->real[vr], msg)) return -1;
    for (int i = 0; i < N_INTEGERS; i++)
        if (model_check_integer(FIRST_INTEGER_VR + i, d->integer[i], msg)) return -1;

    const double r1 = R_(d, r1_hat), r2 = R_(d, r2_hat);
    if (!(r2 > r1 && r2 * r2 < r1)) {
        snprintf(msg->text, sizeof msg->text,
                 "r2_hat = %.17g is not admissible with r1_hat = %.17g: admissible range r1_hat < r2_hat < sqrt(r1_hat) "
                 "(a chord shape with these area moments must exist)", r2, r1);
        return -1;
    }
    const double ixx = R_(d, Ixx), iyy = R_(d, Iyy), izz = R_(d, Izz), ixz = R_(d, Ixz);
    const double det_xz = ixx * izz - ixz * ixz;
    if (!(det_xz > 0.0)) {
        snprintf(msg->text, sizeof msg->text,
                 "Ixz = %.17g is not admissible with Ixx = %.17g, Izz = %.17g: the inertia tensor must be positive "
                 "definite, admissible range |Ixz| < sqrt(Ixx*Izz) = %.17g", ixz, ixx, izz, sqrt(ixx * izz));
        return -1;
    }
    /* J = [[Ixx, 0, -Ixz], [0, Iyy, 0], [-Ixz, 0, Izz]] */
    memset(d->inertia_inverse, 0, sizeof d->inertia_inverse);
    d->inertia_inverse[0][0] = izz / det_xz;
    d->inertia_inverse[0][2] = ixz / det_xz;
    d->inertia_inverse[2][0] = ixz / det_xz;
    d->inertia_inverse[2][2] = ixx / det_xz;
    d->inertia_inverse[1][1] = 1.0 / iyy;

    double p, q, node[MAX_BLADE_ELEMENTS], weight[MAX_BLADE_ELEMENTS];
    beta_shape(r1, r2, &p, &q);
    const int n = d->integer[VR_n_blade_elements];
    if (beta_gauss_nodes(n, p, q, node, weight) != 0) {
        snprintf(msg->text, sizeof msg->text,
                 "the spanwise quadrature did not converge for r1_hat = %.17g, r2_hat = %.17g, n_blade_elements = %d "
                 "(beta shape p = %g, q = %g); try fewer blade elements", r1, r2, n, p, q);
        return -1;
    }
    const double area = R_(d, wing_length) * R_(d, mean_chord);
    d->n_nodes = n;
    for (int i = 0; i < n; i++) {
        d->node_radius[i] = node[i] * R_(d, wing_length);
        d->node_area[i] = weight[i] * area;
        /* chord = mean chord x the beta density of the span fraction */
        d->node_chord[i] = R_(d, mean_chord) * exp((p - 1.0) * log(node[i]) + (q - 1.0) * log1p(-node[i])
                                                   - log_gamma(p) - log_gamma(q) + log_gamma(p + q));
    }
    R_(d, wing_area) = area;
    coefficient_table_init(&d->coefficients);
    /* third moment of the beta distribution: p (p+1) (p+2) / ((p+q) (p+q+1) (p+q+2)) */
    R_(d, r3_hat) = cbrt(p * (p + 1.0) * (p + 2.0) / ((p + q) * (p + q + 1.0) * (p + q + 2.0)));
    return 0;
}

int model_check_states(const double *xs, ModelMessage *msg)
{
    const double *q = xs + S_quat_w;
    const double norm2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    if (norm2 > 1e-150 && norm2 < 1e150) return 0;
    snprintf(msg->text, sizeof msg->text, "the attitude quaternion (quat_w, quat_x, quat_y, quat_z) = (%g, %g, %g, %g) "
             "has no direction: admissible are quaternions of norm in (1e-75, 1e75)", q[0], q[1], q[2], q[3]);
    return 1;
}

int model_check_prepared(const ModelData *d, ModelMessage *msg)
{
    if (d->n_nodes == d->integer[VR_n_blade_elements]) return 0;
    snprintf(msg->text, sizeof msg->text, "blade elements %d, expected %d", d->n_nodes, d->integer[VR_n_blade_elements]);
    return 1;
}

int model_check_snapshot(const ModelData *d, ModelMessage *msg)
{
    for (unsigned vr = 0; vr < N_REALS; vr++)
        if (model_check_real(vr, d->real[vr], msg)) return -1;
    for (int i = 0; i < N_INTEGERS; i++)
        if (model_check_integer(FIRST_INTEGER_VR + i, d->integer[i], msg)) return -1;
    for (int i = 0; i < N_BOOLEANS; i++)
        if (d->boolean[i] != 0 && d->boolean[i] != 1) {
            snprintf(msg->text, sizeof msg->text, "a Boolean holds %d", d->boolean[i]);
            return -1;
        }
    if (!isfinite(d->time) || d->n_nodes < 0 || d->n_nodes > MAX_BLADE_ELEMENTS) {
        snprintf(msg->text, sizeof msg->text, "time or blade-element count out of range");
        return -1;
    }
    for (int i = 0; i < d->n_nodes; i++)
        if (!isfinite(d->node_radius[i]) || !isfinite(d->node_area[i]) || !isfinite(d->node_chord[i])) {
            snprintf(msg->text, sizeof msg->text, "blade element %d is not finite", i);
            return -1;
        }
    const double *table = &d->coefficients.t_low;   /* the table holds doubles only */
    for (size_t i = 0; i < sizeof d->coefficients / sizeof *table; i++)
        if (!isfinite(table[i])) {
            snprintf(msg->text, sizeof msg->text, "the coefficient table is not finite");
            return -1;
        }
    for (int i = 0; i < 9; i++)
        if (!isfinite(d->inertia_inverse[i / 3][i % 3])) {
            snprintf(msg->text, sizeof msg->text, "inverse inertia is not finite");
            return -1;
        }
    return 0;
}

/* ---------------------------------------------------------------- states */

typedef char start_parameters_follow_states[VR_r_start - VR_x_start == VR_r - VR_x ? 1 : -1];

void model_initialize_states(ModelData *d)
{
    /* the body state from the operating-point parameters x_start ... r_start, wing_phase_start */
    for (int k = 0; k <= VR_r - VR_x; k++) d->real[VR_x + k] = d->real[VR_x_start + k];
    R_(d, wing_phase) = R_(d, wing_phase_start);
    const double hp = 0.5 * R_(d, phi_start), ht = 0.5 * R_(d, theta_start), hs = 0.5 * R_(d, psi_start);
    const double cp = cos(hp), sp = sin(hp), ct = cos(ht), st = sin(ht), cs = cos(hs), ss = sin(hs);
    R_(d, quat_w) = cp * ct * cs + sp * st * ss;   /* ZYX Euler angles to quaternion */
    R_(d, quat_x) = sp * ct * cs - cp * st * ss;
    R_(d, quat_y) = cp * st * cs + sp * ct * ss;
    R_(d, quat_z) = cp * ct * ss - sp * st * cs;
    for (int k = 0; k < N_COMMANDS; k++) d->real[STATE_VR[FILTER0 + k]] = d->real[k];
}

void model_get_states(const ModelData *d, double *xs)
{
    for (int i = 0; i < N_STATES; i++) xs[i] = d->real[STATE_VR[i]];
}

void model_nominals(const ModelData *d, double *nominal)
{
    state_nominals(R_(d, wing_length), R_(d, frequency), R_(d, mass), R_(d, gravity), nominal);
}

void model_set_states(ModelData *d, const double *xs)
{
    for (int i = 0; i < N_STATES; i++) d->real[STATE_VR[i]] = xs[i];
}

/* ---------------------------------------------------------------- dynamics */

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* Rotation matrix body -> inertial of the quaternion (normalized here, so that its norm,
 * which the integrator does not hold exactly, never enters the dynamics). */
static double quaternion_norm2(const double *q)
{
    return q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
}

static void rotation_matrix(const double *quat, double m[3][3])
{
    double w = quat[0], x = quat[1], y = quat[2], z = quat[3];
    double n2 = quaternion_norm2(quat);
    if (!(n2 > 1e-280 && n2 < 1e280)) {   /* far from unit norm: scale first, so n2 neither under- nor overflows */
        double big = fabs(w);
        if (fabs(x) > big) big = fabs(x);
        if (fabs(y) > big) big = fabs(y);
        if (fabs(z) > big) big = fabs(z);
        if (big > 0.0 && isfinite(big)) {
            w /= big; x /= big; y /= big; z /= big;
            n2 = w * w + x * x + y * y + z * z;
        }
    }
    const double s = 2.0 / n2;
    m[0][0] = 1.0 - s * (y * y + z * z); m[0][1] = s * (x * y - w * z); m[0][2] = s * (x * z + w * y);
    m[1][0] = s * (x * y + w * z); m[1][1] = 1.0 - s * (x * x + z * z); m[1][2] = s * (y * z - w * x);
    m[2][0] = s * (x * z - w * y); m[2][1] = s * (y * z + w * x); m[2][2] = 1.0 - s * (x * x + y * y);
}

static WingCommand wing_command(const double *xs, const double *dxs, int right, double inv_tau)
{
    WingCommand c;
    c.amplitude = xs[S_stroke_amplitude_left_filtered + right];
    c.offset = xs[S_stroke_offset_left_filtered + right];
    c.aoa_down = xs[S_aoa_down_left_filtered + right];
    c.aoa_up = xs[S_aoa_up_left_filtered + right];
    c.amplitude_rate = dxs[S_stroke_amplitude_left_filtered + right];
    c.offset_rate = dxs[S_stroke_offset_left_filtered + right];
    c.aoa_down_rate = dxs[S_aoa_down_left_filtered + right];
    c.aoa_up_rate = dxs[S_aoa_up_left_filtered + right];
    /* filters with constant commands: d2x/dt2 = -(dx/dt) / tau */
    c.amplitude_accel = -c.amplitude_rate * inv_tau;
    c.offset_accel = -c.offset_rate * inv_tau;
    c.aoa_down_accel = -c.aoa_down_rate * inv_tau;
    c.aoa_up_accel = -c.aoa_up_rate * inv_tau;
    return c;
}

/* The wings move alike when their filtered commands and the commands they approach are equal
 * (the usual, symmetric case): then one evaluation of the kinematics serves both. */
static int same_commands(const double *in, const double *xs)
{
    for (int k = 0; k < N_COMMANDS - 1; k += 2)   /* left, right pairs after the frequency */
        if (xs[S_stroke_amplitude_left_filtered + k] != xs[S_stroke_amplitude_right_filtered + k]
            || in[VR_stroke_amplitude_left + k] != in[VR_stroke_amplitude_right + k])
            return 0;
    return 1;
}

/* The wake proxy's air velocity at the wing, as a stroke rate [rad/s]: the previous
 * half-stroke's peak stroke rate pi f Phi, times the gain, times a pulse in the time s since
 * the reversal, g(s/T_w) = (s/T_w) e^(1 - s/T_w) minus its straight line to zero at the next
 * reversal (so that it is continuous there); its sign is that of the present stroke. */
static double wake_rate(const ModelData *d, const double *xs, double amplitude, double phase_rate)
{
    if (!d->boolean[VR_wake_capture]) return 0.0;
    double ph = fmod(xs[S_wing_phase], TWO_PI);
    if (ph < 0.0) ph += TWO_PI;
    const double direction = ph < M_PI ? 1.0 : -1.0;       /* downstroke: stroke angle increasing */
    const double since = ph < M_PI ? ph : ph - M_PI;      /* phase since the last reversal */
    const double width = TWO_PI * R_(d, wake_capture_time);
    const double u = since / width, u_end = M_PI / width;
    const double pulse = u * exp(1.0 - u) - u_end * exp(1.0 - u_end) * (since / M_PI);
    return direction * R_(d, wake_capture_gain) * 0.5 * amplitude * phase_rate * pulse;
}

/* The wings' kinematics are a function of the phase and the command filters alone (the
 * inputs are fixed during a step): stages with equal nodes share them, and so do a step's end
 * and the next step's start; rk_step keeps them per node, looked up by their exact values. */
typedef struct {
    int valid;
    double key[1 + N_COMMANDS];   /* wing_phase and the filter states, contiguous in the state vector */
    WingState ws[2];
    double wake[2];
    int alike;
} KinematicsMemo;

typedef char phase_precedes_filters[S_wing_phase + 1 == FILTER0 ? 1 : -1]; /* the key's layout */

/* Both wings' kinematics and wake rates, in memo (looked up there, or computed into it). */
static const KinematicsMemo *wings_kinematics(const ModelData *d, const double *xs, const double *dxs, double inv_tau,
                                              KinematicsMemo *memo)
{
    if (memo->valid && memcmp(memo->key, xs + S_wing_phase, sizeof memo->key) == 0) return memo;
    const double phase_rate = TWO_PI * xs[S_frequency_filtered];
    const WingPhase phase = wing_phase(xs[S_wing_phase], phase_rate, TWO_PI * dxs[S_frequency_filtered]);
    memo->alike = same_commands(d->real, xs);
    for (int right = 0; right < 2; right++) {
        if (right && memo->alike) {
            memo->ws[1] = memo->ws[0];
            memo->wake[1] = memo->wake[0];
        } else {
            const WingCommand cmd = wing_command(xs, dxs, right, inv_tau);
            memo->ws[right] = wing_kinematics(&cmd, &phase, R_(d, rotation_duration), R_(d, rotation_phase));
            memo->wake[right] = wake_rate(d, xs, cmd.amplitude, phase_rate);
        }
    }
    memo->valid = 1;
    memcpy(memo->key, xs + S_wing_phase, sizeof memo->key);
    return memo;
}

static void rhs(const ModelData *d, const double *xs, double *dxs, ModelOutputs *out, KinematicsMemo *memo)
{
    const double *in = d->real;

    /* command filters, then the wingbeat phase */
    const double inv_tau = 1.0 / R_(d, command_time_constant);
    for (int k = 0; k < N_COMMANDS; k++) dxs[FILTER0 + k] = (in[k] - xs[FILTER0 + k]) * inv_tau;
    dxs[S_wing_phase] = TWO_PI * xs[S_frequency_filtered];

    /* wings */
    const double *vel = xs + S_u, *omega = xs + S_p;
    const BladeElements be = {d->n_nodes, d->node_radius, d->node_area, d->node_chord};
    UnsteadyTerms ut = {0.0, d->boolean[VR_added_mass], R_(d, pitch_axis), 0.0};
    if (d->boolean[VR_rotational_circulation]) ut.rotational_coefficient = M_PI * (0.75 - R_(d, pitch_axis));
    const double hf = R_(d, hinge_forward), hl = R_(d, hinge_lateral), hh = R_(d, hinge_height);
    const double hinge[2][3] = {{hf, -hl, -hh}, {hf, hl, -hh}};
    const double rho = R_(d, air_density);
    double force[3] = {0, 0, 0}, torque[3] = {0, 0, 0};
    KinematicsMemo own;   /* without a memo (model_rhs): the kinematics of this state only */
    if (!memo) {
        own.valid = 0;
        memo = &own;
    }
    const KinematicsMemo *kin = wings_kinematics(d, xs, dxs, inv_tau, memo);
    const WingState *ws = kin->ws;
    const double *wake = kin->wake;
    const int alike = kin->alike;
    /* Mirror-symmetric flight (wings alike, no sideslip, roll or yaw rate): the left wing's
     * loads are the right wing's mirrored in the x-z plane, and exactly so, for wing_loads
     * computes them by the same operations with the side-dependent signs flipped and IEEE
     * rounding is symmetric in the sign.  So only the right wing is computed then. */
    const int mirrored = alike && vel[1] == 0.0 && omega[0] == 0.0 && omega[2] == 0.0;
    if (rho > 0.0 && mirrored) {
        double fr[3] = {0, 0, 0}, tr[3] = {0, 0, 0};
        ut.wake_rate = wake[1];
        wing_loads(1, &ws[1], hinge[1], vel, omega, rho, &be, &d->coefficients, &ut, fr, tr);
        const double fl[3] = {fr[0], -fr[1], fr[2]}, tl[3] = {-tr[0], tr[1], -tr[2]};
        for (int k = 0; k < 3; k++) {  /* in the order of the two-wing sum below: left, then right */
            force[k] = fl[k] + fr[k];
            torque[k] = tl[k] + tr[k];
        }
    } else if (rho > 0.0) {
        for (int right = 0; right < 2; right++) {
            ut.wake_rate = wake[right];
            wing_loads(right ? 1 : -1, &ws[right], hinge[right], vel, omega, rho, &be, &d->coefficients, &ut,
                       force, torque);
        }
    }

    /* rigid body */
    double rot[3][3];
    rotation_matrix(xs + S_quat_w, rot);
    for (int i = 0; i < 3; i++)
        dxs[S_x + i] = rot[i][0] * vel[0] + rot[i][1] * vel[1] + rot[i][2] * vel[2];

    if (d->boolean[VR_tethered]) {
        for (int i = 0; i < 3; i++) dxs[S_u + i] = dxs[S_p + i] = 0.0;
    } else {
        const double m = R_(d, mass), g = R_(d, gravity);
        double wv[3];
        cross(omega, vel, wv);
        for (int i = 0; i < 3; i++)  /* gravity in body axes is R^T (0, 0, g) */
            dxs[S_u + i] = (force[i] + in[VR_dist_force_x + i]) / m + rot[2][i] * g - wv[i];

        const double ixx = R_(d, Ixx), iyy = R_(d, Iyy), izz = R_(d, Izz), ixz = R_(d, Ixz);
        const double h[3] = {ixx * omega[0] - ixz * omega[2], iyy * omega[1], izz * omega[2] - ixz * omega[0]};
        double wh[3], net[3];
        cross(omega, h, wh);
        for (int i = 0; i < 3; i++) net[i] = torque[i] + in[VR_dist_torque_x + i] - wh[i];
        for (int i = 0; i < 3; i++)
            dxs[S_p + i] = d->inertia_inverse[i][0] * net[0] + d->inertia_inverse[i][1] * net[1]
                           + d->inertia_inverse[i][2] * net[2];
    }

    /* quaternion kinematics: dq/dt = q (x) (0, omega) / 2 */
    const double qw = xs[S_quat_w], qx = xs[S_quat_x], qy = xs[S_quat_y], qz = xs[S_quat_z];
    dxs[S_quat_w] = -0.5 * (qx * omega[0] + qy * omega[1] + qz * omega[2]);
    dxs[S_quat_x] = 0.5 * (qw * omega[0] + qy * omega[2] - qz * omega[1]);
    dxs[S_quat_y] = 0.5 * (qw * omega[1] + qz * omega[0] - qx * omega[2]);
    dxs[S_quat_z] = 0.5 * (qw * omega[2] + qx * omega[1] - qy * omega[0]);

    for (int i = 0; i < 3; i++) {
        dxs[S_aero_impulse_x + i] = force[i];
        dxs[S_aero_angular_impulse_x + i] = torque[i];
    }

    if (out) {
        for (int i = 0; i < 3; i++) { out->force[i] = force[i]; out->torque[i] = torque[i]; }
        for (int k = 0; k < 2; k++) {
            out->stroke_angle[k] = ws[k].stroke;
            out->aoa[k] = ws[k].aoa;
            out->wing_rotation[k] = ws[k].rotation;
        }
    }
}

void model_rhs(const ModelData *d, const double *xs, double *dxs, ModelOutputs *out)
{
    rhs(d, xs, dxs, out, NULL);
}

void model_update(ModelData *d)
{
    double xs[N_STATES], dxs[N_STATES];
    ModelOutputs o;
    model_get_states(d, xs);
    model_rhs(d, xs, dxs, &o);
    for (int i = 0; i < N_STATES; i++) d->real[VR_der_x + i] = dxs[i];
    for (int i = 0; i < 3; i++) {
        d->real[VR_aero_force_x + i] = o.force[i];
        d->real[VR_aero_torque_x + i] = o.torque[i];
    }
    R_(d, stroke_angle_left) = o.stroke_angle[0];
    R_(d, stroke_angle_right) = o.stroke_angle[1];
    R_(d, aoa_left) = o.aoa[0];
    R_(d, aoa_right) = o.aoa[1];
    R_(d, wing_rotation_left) = o.wing_rotation[0];
    R_(d, wing_rotation_right) = o.wing_rotation[1];

    double rot[3][3];   /* ZYX Euler angles */
    rotation_matrix(xs + S_quat_w, rot);
    const double s = rot[2][0] > 1.0 ? 1.0 : (rot[2][0] < -1.0 ? -1.0 : rot[2][0]);
    R_(d, phi) = atan2(rot[2][1], rot[2][2]);
    R_(d, theta) = -asin(s);
    R_(d, psi) = atan2(rot[1][0], rot[0][0]);
}

int model_check_outputs(const ModelData *d, ModelMessage *msg)
{
    const double *quat = &R_(d, quat_w);
    double big = 0.0;
    for (int k = 0; k < 4; k++)
        if (!(fabs(quat[k]) <= big)) big = fabs(quat[k]);   /* NaN propagates */
    if (!(big > 0.0 && big <= 1e300)) {
        snprintf(msg->text, sizeof msg->text,
                 "the attitude quaternion (quat_w, quat_x, quat_y, quat_z) = (%.17g, %.17g, %.17g, %.17g) is not "
                 "an attitude: its norm must be positive and finite", quat[0], quat[1], quat[2], quat[3]);
        return -1;
    }
    for (unsigned vr = 0; vr < N_REALS; vr++)
        if (!isfinite(d->real[vr])) {
            snprintf(msg->text, sizeof msg->text,
                     "%s = %.17g is not finite (the inputs, parameters and states give no finite value; nothing "
                     "is reported)", model_real_name(vr), d->real[vr]);
            return -1;
        }
    return 0;
}

/* ---------------------------------------------------------------- Co-Simulation */

/* The wingbeat phase and the command filters (the wings' clock) do not depend on the body.
 * With the inputs fixed during a communication step they are linear, and the integrator takes
 * them exactly at every stage time t after a sub-step's start:
 *   x_f(t) = u + (x_f0 - u) e^(-t/tau),   psi(t) = psi0 + 2 pi (f t + (f_f0 - f) tau (1 - e^(-t/tau))).
 * That is stable for every time constant, and it is the ODE Model Exchange's derivatives state. */
typedef struct {
    double phase0, filter0[N_COMMANDS], command[N_COMMANDS], tau;
    int settled;      /* every filter at its command: nothing to filter in, psi linear in t */
    int transient;    /* a command is still being filtered in, beyond SETTLED of it */
} WingClock;

#define SETTLED 1e-12          /* a filter this close to its command (relative to max(1, |command|)) is in */
#define TRANSIENT_STEP 0.25    /* while a command is being filtered in: time steps of at most this x tau */

static void clock_start(const ModelData *d, const double *x, WingClock *c)
{
    c->phase0 = x[S_wing_phase];
    c->tau = R_(d, command_time_constant);
    c->settled = 1;
    c->transient = 0;
    for (int k = 0; k < N_COMMANDS; k++) {
        const double u = d->real[k], xf = x[FILTER0 + k];
        c->command[k] = u;
        c->filter0[k] = xf;
        if (xf != u) {
            c->settled = 0;
            if (fabs(xf - u) > SETTLED * (fabs(u) > 1.0 ? fabs(u) : 1.0)) c->transient = 1;
        }
    }
}

/* The phase and the filter states of x at time t after the clock's start. */
static void clock_at(const WingClock *c, double t, double *x)
{
    const double f = c->command[0];
    if (c->settled) {
        x[S_wing_phase] = c->phase0 + TWO_PI * f * t;
        for (int k = 0; k < N_COMMANDS; k++) x[FILTER0 + k] = c->command[k];
        return;
    }
    const double decay = exp(-t / c->tau), rise = -expm1(-t / c->tau);
    for (int k = 0; k < N_COMMANDS; k++) x[FILTER0 + k] = c->command[k] + (c->filter0[k] - c->command[k]) * decay;
    x[S_wing_phase] = c->phase0 + TWO_PI * (f * t + (c->filter0[0] - f) * c->tau * rise);
}

/* The time [s] in which the phase advances by dpsi: psi(t) - psi0 = dpsi by Newton's method,
 * which converges monotonically from t = dpsi / (2 pi f_f0), for psi(t) is convex when the
 * frequency rises (and t starts right of the root) and concave when it falls (left of it). */
static double clock_time(const WingClock *c, double dpsi)
{
    const double f = c->command[0], f0 = c->filter0[0], tau = c->tau;
    if (f0 == f) return dpsi / (TWO_PI * f);
    double t = dpsi / (TWO_PI * f0);
    for (int it = 0; it < 100; it++) {
        const double g = TWO_PI * (f * t - (f0 - f) * tau * expm1(-t / tau)) - dpsi;
        const double slope = TWO_PI * (f + (f0 - f) * exp(-t / tau));
        const double next = t - g / slope;
        if (!(fabs(next - t) > 1e-15 * t)) return next;
        t = next;
    }
    return t;
}

/* The integrator: explicit Runge-Kutta methods as Butcher tableaux for the body states and the
 * impulses, the clock's states exact at every stage time (docs/model.md, "Integration").  Three
 * methods: Kutta's of order 3 for the steps near the stroke reversals and flip centres, where the
 * blade elements' velocities pass zero at times that are not step boundaries (the right-hand side
 * is only C1-C3 there: a step's error is that of Simpson's rule on the forces' time course, the
 * same for RK4 with one right-hand side more); Calvo, Montijano and Randez's method of order 6 on
 * the longer steps of the smooth stretches between them; the classical RK4 where the body's
 * damping or a command's filter sets the step.  Stages with equal nodes have the same clock, so
 * they share the wings' kinematics; every tableau puts its node c = 1 last (END_NODE), whose
 * kinematics are those of the next step's start. */
#define RK_STAGES 9
#define RK_NODES 8
#define END_NODE (RK_NODES - 1)
typedef struct {
    int stages;
    double a[RK_STAGES][RK_STAGES], b[RK_STAGES], c[RK_STAGES];
    int node[RK_STAGES];   /* which of the distinct nodes each stage's c is */
    int fsal;              /* the last stage is the step's result (its a = b, c = 1): its k is f there */
} ButcherTableau;

static const ButcherTableau RK4 = {
    4,
    {{0}, {0.5}, {0.0, 0.5}, {0.0, 0.0, 1.0}},
    {1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0},
    {0.0, 0.5, 0.5, 1.0},
    {0, 1, 1, END_NODE},
    0};

/* Kutta's third-order method (Simpson's weights): 3 right-hand sides a step */
static const ButcherTableau RK3 = {
    3,
    {{0}, {0.5}, {-1.0, 2.0}},
    {1.0 / 6.0, 2.0 / 3.0, 1.0 / 6.0},
    {0.0, 0.5, 1.0},
    {0, 1, END_NODE},
    0};

/* Calvo, Montijano & Randez (1990), the 6th-order solution of their 6(5) pair, as rationals
 * accurate to double precision; 9 stages, the last at the result, so that a step costs 8
 * right-hand sides after the first (stages 8 and 9 share the node c = 1). */
static const ButcherTableau CMR6 = {
    9,
    {{0},
     {2.0 / 15.0},
     {1.0 / 20.0, 3.0 / 20.0},
     {3.0 / 40.0, 0.0, 9.0 / 40.0},
     {86727015.0 / 196851553.0, -60129073.0 / 52624712.0, 957436434.0 / 1378352377.0, 83886832.0 / 147842441.0},
     {-86860849.0 / 45628967.0, 111022885.0 / 25716487.0, 108046682.0 / 101167669.0, -141756746.0 / 36005461.0,
      73139862.0 / 60170633.0},
     {77759591.0 / 16096467.0, -49252809.0 / 6452555.0, -381680111.0 / 51572984.0, 879269579.0 / 66788831.0,
      -90453121.0 / 33722162.0, 111179552.0 / 157155827.0},
     {237564263.0 / 39280295.0, -100523239.0 / 10677940.0, -265574846.0 / 27330247.0, 317978411.0 / 18988713.0,
      -124494385.0 / 35453627.0, 86822444.0 / 100138635.0, -12873523.0 / 724232625.0},
     {17572349.0 / 289262523.0, 0.0, 57513011.0 / 201864250.0, 15587306.0 / 354501571.0, 71783021.0 / 234982865.0,
      29672000.0 / 180480167.0, 65567621.0 / 127060952.0, -79074570.0 / 210557597.0}},
    {17572349.0 / 289262523.0, 0.0, 57513011.0 / 201864250.0, 15587306.0 / 354501571.0, 71783021.0 / 234982865.0,
     29672000.0 / 180480167.0, 65567621.0 / 127060952.0, -79074570.0 / 210557597.0, 0.0},
    {0.0, 2.0 / 15.0, 1.0 / 5.0, 3.0 / 10.0, 14.0 / 25.0, 19.0 / 25.0, 0.9870637639881713, 1.0, 1.0},
    {0, 1, 2, 3, 4, 5, 6, END_NODE, END_NODE},
    1};

/* t = x + dt sum_j a_j k_j, the sum in the order of j from 0, over the states from .. to - 1.
 * The same operations for a stage with a = b as for the result, so that an FSAL stage is the
 * result bit for bit; a zero weight adds nothing (k is finite). */
static void combine_range(double *t, const double *x, double dt, const double *a, const double (*k)[N_STATES],
                          int s, int from, int to)
{
    double sum[N_STATES] = {0.0};
    for (int j = 0; j < s; j++)
        if (a[j] != 0.0)
            for (int i = from; i < to; i++) sum[i] += a[j] * k[j][i];
    for (int i = from; i < to; i++) t[i] = x[i] + dt * sum[i];
}

/* ... over the body's states and the impulses; the clock's, between them, are set by clock_at */
typedef char clock_states_between[S_wing_phase == S_r + 1 && FILTER0 + N_COMMANDS == S_aero_impulse_x ? 1 : -1];
static void combine(double *t, const double *x, double dt, const double *a, const double (*k)[N_STATES], int s)
{
    combine_range(t, x, dt, a, k, s, 0, S_wing_phase);
    combine_range(t, x, dt, a, k, s, FILTER0 + N_COMMANDS, N_STATES);
}

/* ... for a stage: only the states the right-hand side reads, the velocities, the attitude and the
 * angular velocities (neither the position nor the impulses enter it; the clock is clock_at's) */
typedef char stage_states_contiguous[S_u + 3 == S_quat_w && S_quat_w + 4 == S_p && S_p + 3 == S_wing_phase ? 1 : -1];
static void combine_stage(double *t, const double *x, double dt, const double *a, const double (*k)[N_STATES], int s)
{
    combine_range(t, x, dt, a, k, s, S_u, S_wing_phase);
}

/* One step of dt from x with k1 = f(x) (memo[0] holds its kinematics) by tableau bt.  On return
 * memo[END_NODE] holds the kinematics of the step's end, and the result is 1 if k1 then holds
 * f at the new x (an FSAL tableau), 0 if it must be evaluated. */
static int rk_step(const ModelData *d, const ButcherTableau *bt, const WingClock *c, double *x, double *k1,
                   double dt, KinematicsMemo memo[RK_NODES])
{
    double k[RK_STAGES][N_STATES], t[N_STATES];
    memcpy(k[0], k1, sizeof k[0]);
    memcpy(t, x, sizeof t);   /* (the states combine_stage leaves alone: defined, unused) */
    for (int n = 1; n < RK_NODES; n++) memo[n].valid = 0;
    for (int s = 1; s < bt->stages; s++) {
        combine_stage(t, x, dt, bt->a[s], (const double (*)[N_STATES])k, s);
        clock_at(c, bt->c[s] * dt, t);
        rhs(d, t, k[s], NULL, &memo[bt->node[s]]);
    }
    combine(x, x, dt, bt->b, (const double (*)[N_STATES])k, bt->stages);
    clock_at(c, dt, x);
    if (!bt->fsal) return 0;
    memcpy(k1, k[bt->stages - 1], sizeof k[0]);   /* f at the last stage, which is this x to the bit */
    return 1;
}

/* Co-Simulation steps, chosen in the wingbeat phase (docs/model.md, "Integration").  A method's
 * order needs a right-hand side that is smooth within each step.  It is not smooth at the stroke
 * reversals (phase 0, pi), where the blade elements' velocities pass through zero and the force
 * ~ |V| V, nor at the edges of the flip windows, where the wing rotation's ramp is only C2: no
 * step crosses these phases.  The steps shrink towards the reversals and the flip centres (where
 * the wing passes 90 deg and the coefficients' 5-degree tapers): broadly, and within a few
 * degrees of phase further, for there the elements' angle of attack sweeps through 0..90 deg as
 * the flapping velocity falls to the body's.  Within SMOOTH_DISTANCE of a reversal or flip centre
 * the steps are Kutta's RK3's (its error there is Simpson's rule's on the forces' time course,
 * as RK4's is); beyond it they are SMOOTH_STRETCH times longer and of Calvo et al.'s order 6,
 * which on the smooth stretches buys the same error in fewer right-hand sides, and they end
 * SMOOTH_ENTRY before the next reversal or flip centre, where the elements' velocities near zero
 * begin again (RK4's where the damping or a command's filter shortens the step). */
/* The phase step at distance d [rad] from the nearest stroke reversal or flip centre, as a
 * fraction of 2 pi / N: min(GRADE_BROAD + (1 - GRADE_BROAD) sin d, d / GRADE_NEAR), but at
 * least GRADE_MIN; SMOOTH_STRETCH times that beyond SMOOTH_DISTANCE. */
#define GRADE_BROAD 0.4
#define GRADE_NEAR 0.2   /* [rad] */
#define GRADE_MIN 0.1
#define SMOOTH_DISTANCE 0.13   /* [rad] */
#define SMOOTH_STRETCH 5.0
#define SMOOTH_ENTRY 0.06   /* [rad] */
#define SLIVER 1e-3      /* a rough phase nearer than this fraction of the smallest step counts as reached */

/* The phases in [0, 2 pi) where the right-hand side is not smooth: the two stroke reversals
 * and the four edges of the flip windows (kinematics.c). */
static void rough_phases(const ModelData *d, double rough[6])
{
    const double half = M_PI * R_(d, rotation_duration), shift = TWO_PI * R_(d, rotation_phase);
    const double edge[6] = {0.0, M_PI, shift - half, shift + half, shift + M_PI - half, shift + M_PI + half};
    for (int k = 0; k < 6; k++) {
        const double p = fmod(edge[k], TWO_PI);
        rough[k] = p < 0.0 ? p + TWO_PI : p;
    }
}

/* Distance [rad] of phase p from the nearest of the points centre + k pi */
static double half_period_distance(double p, double centre)
{
    double q = fmod(p - centre, M_PI);
    if (q < 0.0) q += M_PI;
    return q < 0.5 * M_PI ? q : M_PI - q;
}

/* The next phase step from phase psi: graded as above, but no further than the next of the
 * rough phases (a smooth step: nor than SMOOTH_ENTRY before the next reversal or flip centre),
 * and half the way there if the step would end closer to it than that (no slivers).
 * *smooth is 1 where the step is a smooth stretch's (order 6), 0 where it is RK3's. */
static double phase_step(const ModelData *d, const double rough[6], double psi, int *smooth)
{
    const double largest = TWO_PI / d->integer[VR_steps_per_wingbeat], smallest = GRADE_MIN * largest;
    const double p0 = psi - TWO_PI * floor(psi / TWO_PI);  /* in [0, 2 pi) */
    double distance = half_period_distance(p0, 0.0);
    const double to_centre = half_period_distance(p0, TWO_PI * R_(d, rotation_phase));
    if (to_centre < distance) distance = to_centre;
    double grade = GRADE_BROAD + (1.0 - GRADE_BROAD) * sin(distance);
    if (distance / GRADE_NEAR < grade) grade = distance / GRADE_NEAR;
    *smooth = distance >= SMOOTH_DISTANCE;
    const double step = (grade > GRADE_MIN ? largest * grade : smallest) * (*smooth ? SMOOTH_STRETCH : 1.0);

    double next = INFINITY;
    for (int k = 0; k < 6; k++)
        for (int turn = 0; turn < 2; turn++) {
            const double p = rough[k] + turn * TWO_PI;
            if (p > p0 + SLIVER * smallest && p < next) next = p;
        }
    if (*smooth)   /* a smooth step ends SMOOTH_ENTRY before the next reversal or flip centre, if not before */
        for (int k = 0; k < 4; k++)
            for (int turn = 0; turn < 3; turn++) {
                const double p = (k < 2 ? 0.0 : TWO_PI * R_(d, rotation_phase)) + (k % 2) * M_PI - SMOOTH_ENTRY
                                 + turn * TWO_PI;
                if (p > p0 + SLIVER * smallest && p < next) next = p;
            }
    const double to_rough = next - p0;
    if (step >= to_rough * (1.0 - 1e-9)) return to_rough;
    return step > 0.5 * to_rough ? 0.5 * to_rough : step;
}

/* The phase steps form a grid fixed in phase: from each rough phase they march by phase_step.
 * A communication point between two grid phases splits that step, and the next communication step
 * goes on to the same grid phase (the step is not graded afresh from the split: a long smooth step
 * graded from there could reach into a reversal's neighbourhood).  The next grid phase after psi
 * (a grid phase within SLIVER of the smallest step counts as reached), marching from the last rough
 * phase at or before psi; *smooth as phase_step's for that step. */
/* A grid phase within this [rad] (SLIVER of the smallest step) counts as reached */
static double grid_tolerance(const ModelData *d)
{
    return SLIVER * GRADE_MIN * TWO_PI / d->integer[VR_steps_per_wingbeat];
}

static double next_grid_phase(const ModelData *d, const double rough[6], double psi, int *smooth)
{
    const double tolerance = grid_tolerance(d);
    const double base = TWO_PI * floor(psi / TWO_PI), p0 = psi - base;
    double last = -INFINITY;
    for (int k = 0; k < 6; k++)
        for (int turn = -1; turn < 1; turn++) {
            const double p = rough[k] + turn * TWO_PI;
            if (p <= p0 + tolerance && p > last) last = p;
        }
    double g = base + last;
    for (;;) {
        const double next = g + phase_step(d, rough, g, smooth);
        if (next > psi + tolerance) return next;
        g = next;
    }
}

/* The work of one fmi2DoStep is bounded: at most MAX_SUBSTEPS internal steps, refused up front
 * when the estimate, SUBSTEPS_PER_PERIOD N per wingbeat at the larger of the commanded and the
 * filtered frequency (phase_step gives about 0.64 N, at most about 1.06 N) plus
 * TRANSIENT_SUBSTEPS for a command being filtered in, and the damping's steps (below), exceeds
 * it (1e6 steps are about 1 s of work, about 70 s of hover at the defaults). */
#define MAX_SUBSTEPS 1e6
#define SUBSTEPS_PER_PERIOD 2.0
#define TRANSIENT_SUBSTEPS 200.0   /* 4 ln(1e4 / SETTLED) steps of tau / 4, rounded up */

/* The body's own aerodynamic damping sets a time scale that the wingbeat does not: with slow
 * flapping (a low frequency) steps of a wingbeat's fraction would exceed it and diverge.
 * A blade element's force ~ rho A U^2 C changes with the body's velocity at a rate of at most
 * about rho A U C_MAX (C_MAX bounds C_L, C_D and their slopes), so the body's translational and
 * rotational eigenvalues are at most lambda = rho C_MAX U max(2 S / m, 2 sum A_k (|h| + r_k)^2 / I_min),
 * U the largest element speed; steps of at most 2 / lambda stay inside the stability intervals
 * of RK3 (2.51 on the negative real axis), RK4 (2.78) and Calvo et al.'s order 6 (4.46).  At hover it lies far above
 * the wingbeat's step. */
#define C_MAX 4.0

typedef struct {
    double per_speed;   /* lambda / U [1/m] */
    double arm;         /* |h| + R [m] */
    double flapping;    /* largest element speed of the flapping, wake included [m/s] */
} DampingScale;

static void damping_scale(const ModelData *d, const double *x, double f, DampingScale *ds)
{
    const double hf = R_(d, hinge_forward), hl = R_(d, hinge_lateral), hh = R_(d, hinge_height);
    const double hinge = sqrt(hf * hf + hl * hl + hh * hh), length = R_(d, wing_length);
    double moment = 0.0;
    for (int i = 0; i < d->n_nodes; i++) moment += d->node_area[i] * (hinge + d->node_radius[i]) * (hinge + d->node_radius[i]);
    const double ixx = R_(d, Ixx), izz = R_(d, Izz), ixz = R_(d, Ixz);
    double i_min = 0.5 * (ixx + izz) - sqrt(0.25 * (ixx - izz) * (ixx - izz) + ixz * ixz);
    if (R_(d, Iyy) < i_min) i_min = R_(d, Iyy);
    const double translation = 2.0 * R_(d, wing_area) / R_(d, mass), rotation = 2.0 * moment / i_min;
    ds->per_speed = d->boolean[VR_tethered] ? 0.0
                    : R_(d, air_density) * C_MAX * (translation > rotation ? translation : rotation);
    ds->arm = hinge + length;
    double amplitude = 0.0;
    for (int k = VR_stroke_amplitude_left; k <= VR_stroke_amplitude_right; k++) {
        if (d->real[k] > amplitude) amplitude = d->real[k];
        if (x[FILTER0 + k] > amplitude) amplitude = x[FILTER0 + k];
    }
    const double wake = d->boolean[VR_wake_capture] ? R_(d, wake_capture_gain) : 0.0;
    ds->flapping = (1.0 + wake) * M_PI * f * amplitude * length;
}

static double norm3(const double *a) { return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

/* The largest step [s] the damping allows from state x with derivatives dx (infinite without
 * air or when tethered).  The speed grows during the step (a body falling from rest meets its
 * damping only on the way), at most by A dt with A = |dv/dt| + arm |domega/dt|: so
 * k dt (U + A dt) <= 2, k = per_speed. */
static double damping_step(const DampingScale *ds, const double *x, const double *dx)
{
    const double k = ds->per_speed;
    if (!(k > 0.0)) return INFINITY;
    const double speed = norm3(x + S_u) + norm3(x + S_p) * ds->arm + ds->flapping;
    const double accel = norm3(dx + S_u) + norm3(dx + S_p) * ds->arm;
    const double ku = k * speed;
    return 4.0 / (ku + sqrt(ku * ku + 8.0 * k * accel));
}

/* 1 if every state of x is finite (x * 0 is 0 for a finite x, NaN otherwise) */
static int states_finite(const double *x)
{
    double zero = 0.0;
    for (int i = 0; i < N_STATES; i++) zero += x[i] * 0.0;
    return zero == 0.0;
}

/* "u, w, q" into text: the states of x that are not finite */
static void non_finite_states(const double *x, char *text, size_t size)
{
    size_t used = 0;
    text[0] = 0;
    for (int i = 0; i < N_STATES && used + 40 < size; i++)
        if (!isfinite(x[i])) used += (size_t)snprintf(text + used, size - used, "%s%s", used ? ", " : "", REAL_NAME[STATE_VR[i]]);
}

/* Each communication step of length h is covered exactly: a sub-step is cut to what is left
 * of it if it would end within 1e-9 of it or beyond.  The sub-steps go to the grid phases
 * (next_grid_phase); one that the damping or a command's filter limits instead takes half of
 * what is left if it would leave less than that half (no sliver steps).  The time step never
 * exceeds 1/(f N) (on the smooth stretches SMOOTH_STRETCH / (f N)) with f the larger of the
 * commanded and the filtered frequency, nor tau / 4 while a command is being filtered in (the
 * wings' rates then change on the time scale tau), nor the damping's bound.  The step is atomic:
 * on any refusal the instance keeps its values. */
int model_step(ModelData *d, double h, ModelMessage *msg)
{
    double x[N_STATES], rough[6];
    model_get_states(d, x);
    char names[256];
    non_finite_states(x, names, sizeof names);
    if (names[0]) {
        snprintf(msg->text, sizeof msg->text, "the state(s) %s are not finite; no step from there", names);
        return -1;
    }
    RealRange fr;
    real_range(VR_frequency, &fr);
    const double f0 = x[S_frequency_filtered], f_cmd = R_(d, frequency);
    if (!(f0 >= fr.lo && f0 <= fr.hi))
        return fail(msg, "frequency_filtered", f0, "the filtered frequency lies between its start value and its "
                                                   "commands, in the admissible range [0.001, 10000] Hz");
    const int N = d->integer[VR_steps_per_wingbeat];
    const double f = f0 > f_cmd ? f0 : f_cmd;
    DampingScale damping;
    damping_scale(d, x, f, &damping);
    double k1[N_STATES];
    KinematicsMemo memo[RK_NODES];
    memo[0].valid = 0;
    rhs(d, x, k1, NULL, &memo[0]);
    const double estimate = SUBSTEPS_PER_PERIOD * N * f * h + h / damping_step(&damping, x, k1) + TRANSIENT_SUBSTEPS;
    if (!(estimate <= MAX_SUBSTEPS)) {
        snprintf(msg->text, sizeof msg->text,
                 "the communication step of %.17g s would take about %.3g internal steps (%g per wingbeat with "
                 "steps_per_wingbeat = %d at %.17g Hz, and the body's aerodynamic damping), more than the limit "
                 "of %g per step: use communication steps of at most %.6g s", h, estimate, SUBSTEPS_PER_PERIOD * N,
                 N, f, MAX_SUBSTEPS, (MAX_SUBSTEPS - TRANSIENT_SUBSTEPS)
                 / (SUBSTEPS_PER_PERIOD * N * f + 1.0 / damping_step(&damping, x, k1)));
        return -1;
    }
    const double h_max = 1.0 / (f * N);
    rough_phases(d, rough);
    double left = h;
    int have_k1 = 1;   /* k1 holds f(x) */
    const double tolerance = grid_tolerance(d);
    int target_smooth;
    double target = next_grid_phase(d, rough, x[S_wing_phase], &target_smooth);
    for (long n = 1; left > 0.0; n++) {
        if (n > MAX_SUBSTEPS) {
            snprintf(msg->text, sizeof msg->text, "the communication step of %.17g s needed more than the limit of "
                     "%g internal steps; the step is rejected and the state kept", h, MAX_SUBSTEPS);
            return -1;
        }
        WingClock clock;
        clock_start(d, x, &clock);
        if (n > 1) {   /* the last step's end node holds the kinematics at the phase and filters here */
            memo[0] = memo[END_NODE];
            if (!have_k1) rhs(d, x, k1, NULL, &memo[0]);
        }
        if (!(target - x[S_wing_phase] > tolerance))   /* on the grid phase: the next one */
            target = x[S_wing_phase] + phase_step(d, rough, x[S_wing_phase], &target_smooth);
        int smooth = target_smooth, limited = 0;   /* limited: the damping or a command's filter sets the step */
        double dt = clock_time(&clock, target - x[S_wing_phase]);
        const double dt_max = smooth ? SMOOTH_STRETCH * h_max : h_max;
        if (dt > dt_max) dt = dt_max;
        /* where the damping or a command's filter, not the wingbeat, sets the step, RK4's stages suffice */
        const double dt_damping = damping_step(&damping, x, k1);
        if (dt > dt_damping) {
            dt = dt_damping;
            smooth = 0;
            limited = 1;
        }
        if (clock.transient && dt > TRANSIENT_STEP * clock.tau) {
            dt = TRANSIENT_STEP * clock.tau;
            smooth = 0;
            limited = 1;
        }
        /* a step to a grid phase goes there (a split at the communication point is on the grid's
         * terms: halving it would only add a step); a limited step that would leave less than
         * itself takes half of what is left (no slivers) */
        if (dt >= left * (1.0 - 1e-9)) dt = left;
        else if (limited && dt > 0.5 * left) dt = 0.5 * left;
        if (!(dt > 0.0) || left - dt == left) {
            snprintf(msg->text, sizeof msg->text, "the internal time step %.17g s makes no progress on the %.17g s "
                     "left of the communication step; the step is rejected and the state kept", dt, left);
            return -1;
        }
        have_k1 = rk_step(d, smooth ? &CMR6 : (limited ? &RK4 : &RK3), &clock, x, k1, dt, memo);
        if (!states_finite(x)) {
            non_finite_states(x, names, sizeof names);
            snprintf(msg->text, sizeof msg->text,
                     "the state(s) %s became non-finite %.17g s into the step (the motion diverged); the step is "
                     "rejected and the state kept", names, h - left + dt);
            return -1;
        }
        left -= dt;
    }
    double kept[N_REALS];
    memcpy(kept, d->real, sizeof kept);
    model_set_states(d, x);
    model_update(d);
    if (model_check_outputs(d, msg)) {
        memcpy(d->real, kept, sizeof kept);
        return -1;
    }
    d->time += h;
    return 0;
}
