/* Quasi-steady blade-element aerodynamics (docs/model.md, "Aerodynamics").
 *
 * Each element moves with V = v + omega x (hinge + r e_s) + r phidot e_t relative to still
 * air.  Its component normal to the span, V_c c + V_p n in the chord/normal basis, sets the
 * effective angle of attack alpha = atan(|V_p| / |V_c|) and the dynamic pressure; drag acts
 * along -V, lift normal to V on the leading-edge side.  Body translation and rotation enter
 * only through V: the flapping counter-forces and counter-torques are not put in by hand.
 * The coefficients of alpha are read from their table in t = |V_p| / (|V_c| + |V_p|)
 * (CoefficientTable, aero.h): no atan2, sin or cos per element.
 *
 * Optional unsteady terms, all normal to the wing and applied on the span axis like the
 * translational force:
 *   rotational circulation (Sane & Dickinson 2002): dF = C_rot rho c^2 omega_s |V| dr, omega_s
 *     the wing's angular velocity about its span; its sign follows the chordwise flow and it
 *     is tapered away with the lift where the flow is normal to the chord;
 *   added mass of a flat plate (Kirchhoff): each strip carries the fluid impulse
 *     P = rho pi c^2 / 4 v_n n dr, v_n the normal velocity of its mid-chord point; the force is
 *     -dP/dt and the torque -dL/dt - v x P in the inertial frame, written in the body frame
 *     (the terms -omega x P and -(v + omega x r) x P included), with the body's velocities held
 *     in dv_n/dt (its accelerations would make the right-hand side implicit);
 *   wake capture (a proxy): air moving with the previous half-stroke adds a stroke rate
 *     wake_rate to every element's velocity relative to the air. */
#include <math.h>
#include <string.h>
#include "aero.h"

#define DEG (M_PI / 180.0)
/* Dickinson's lift fit is 0.027 at 0 deg and 0.10 at 90 deg, where the leading-edge side
 * (and so the lift direction) flips: tapering it to zero over the last 5 deg keeps the force
 * continuous (and smooth) when the flow reverses.  Normal strokes (alpha 20-60 deg) are
 * untouched; only wing flips pass through these windows. */
#define LIFT_TAPER (5.0 * DEG)

static double ramp(double t) { return t - sin(2.0 * M_PI * t) / (2.0 * M_PI); }

double lift_coefficient(double alpha)
{
    double cl = 0.225 + 1.58 * sin(2.13 * alpha - 7.20 * DEG);
    if (alpha < LIFT_TAPER) cl *= ramp(alpha / LIFT_TAPER);
    else if (alpha > 0.5 * M_PI - LIFT_TAPER) cl *= ramp((0.5 * M_PI - alpha) / LIFT_TAPER);
    return cl;
}

static double dickinson_drag(double alpha) { return 1.92 - 1.55 * cos(2.04 * alpha - 9.82 * DEG); }

/* The drag fit has its extrema at 4.8 and 93 deg, not at 0 and 90 deg where alpha (an acute
 * angle) reflects, so its slope there would put a kink into the force when the flow passes
 * the chord line or its normal.  Within LIFT_TAPER of 0 and 90 deg it is blended towards its
 * end value, C_D(edge) + (C_D - C_D(edge)) s(.), which is flat to third order at the ends
 * and changes C_D by less than 0.03 there. */
double drag_coefficient(double alpha)
{
    const double cd = dickinson_drag(alpha);
    if (alpha < LIFT_TAPER) {
        const double end = dickinson_drag(0.0);
        return end + (cd - end) * ramp(alpha / LIFT_TAPER);
    }
    if (alpha > 0.5 * M_PI - LIFT_TAPER) {
        const double end = dickinson_drag(0.5 * M_PI);
        return end + (cd - end) * ramp((0.5 * M_PI - alpha) / LIFT_TAPER);
    }
    return cd;
}

/* Weight of the rotational force: 1, tapered with the lift to 0 where the flow meets the
 * chord at 90 deg (there its sign, set by the chordwise flow, flips). */
static double rotational_taper(double alpha)
{
    return alpha > 0.5 * M_PI - LIFT_TAPER ? ramp((0.5 * M_PI - alpha) / LIFT_TAPER) : 1.0;
}

/* ---------------------------------------------------------------- tabulated coefficients */

/* alpha of t = tan(alpha) / (1 + tan(alpha)) */
static double table_alpha(double t) { return atan2(t, 1.0 - t); }

/* Chebyshev interpolant through values at the points x_k = cos(pi (k + 1/2) / N), k < N =
 * COEF_DEGREE + 1 (cosines[j N + k] = cos(pi j (k + 1/2) / N)), as coefficients of powers of x,
 * lowest order first, written every stride-th double of out. */
static void chebyshev_powers(const double *value, const double *cosines, double *out, int stride)
{
    enum { N = COEF_DEGREE + 1 };
    double poly[N] = {0.0}, t_prev[N] = {0.0}, t_cur[N] = {0.0}, t_next[N];
    /* sum_j c_j T_j(x) with c_j = (2 - [j = 0]) / N sum_k value_k T_j(x_k), and T_0 = 1,
     * T_1 = x, T_j+1 = 2 x T_j - T_j-1 in powers of x */
    t_prev[0] = 1.0;
    t_cur[1] = 1.0;
    for (int j = 0; j < N; j++) {
        double c = 0.0;
        for (int k = 0; k < N; k++) c += value[k] * cosines[j * N + k];
        c *= (j == 0 ? 1.0 : 2.0) / N;
        if (j >= 2) {
            for (int m = 0; m < N; m++) t_next[m] = (m > 0 ? 2.0 * t_cur[m - 1] : 0.0) - t_prev[m];
            for (int m = 0; m < N; m++) { t_prev[m] = t_cur[m]; t_cur[m] = t_next[m]; }
        }
        for (int m = 0; m < N; m++) poly[m] += c * (j == 0 ? t_prev[m] : t_cur[m]);
    }
    for (int m = 0; m < N; m++) out[m * stride] = poly[m];
}

/* Start of interval i of the table in t, and its end */
static void table_interval(const CoefficientTable *tab, int i, double *a, double *b)
{
    if (i < COEF_TAPER_INTERVALS) {
        *a = i / tab->scale_taper;
        *b = (i + 1) / tab->scale_taper;
    } else if (i < COEF_TAPER_INTERVALS + COEF_MID_INTERVALS) {
        *a = tab->t_low + (i - COEF_TAPER_INTERVALS) / tab->scale_mid;
        *b = tab->t_low + (i + 1 - COEF_TAPER_INTERVALS) / tab->scale_mid;
    } else {
        *a = tab->t_high + (i - COEF_TAPER_INTERVALS - COEF_MID_INTERVALS) / tab->scale_taper;
        *b = tab->t_high + (i + 1 - COEF_TAPER_INTERVALS - COEF_MID_INTERVALS) / tab->scale_taper;
    }
    if (i == COEF_TAPER_INTERVALS - 1) *b = tab->t_low;   /* the breakpoints exactly */
    if (i == COEF_TAPER_INTERVALS + COEF_MID_INTERVALS - 1) *b = tab->t_high;
    if (i == COEF_INTERVALS - 1) *b = 1.0;
}

void coefficient_table_init(CoefficientTable *tab)
{
    enum { N = COEF_DEGREE + 1 };
    double cosines[N * N];
    for (int j = 0; j < N; j++)
        for (int k = 0; k < N; k++) cosines[j * N + k] = cos(M_PI * j * (k + 0.5) / N);
    tab->t_low = tan(LIFT_TAPER) / (1.0 + tan(LIFT_TAPER));
    tab->t_high = 1.0 - tab->t_low;                       /* alpha -> pi/2 - alpha is t -> 1 - t */
    tab->scale_taper = COEF_TAPER_INTERVALS / tab->t_low;
    tab->scale_mid = COEF_MID_INTERVALS / (tab->t_high - tab->t_low);
    for (int i = 0; i < COEF_INTERVALS; i++) {
        double a, b, lift[N], drag[N], rotational[N];
        table_interval(tab, i, &a, &b);
        for (int k = 0; k < N; k++) {
            const double alpha = table_alpha(0.5 * (a + b) + 0.5 * (b - a) * cosines[N + k]);
            lift[k] = lift_coefficient(alpha);
            drag[k] = drag_coefficient(alpha);
            rotational[k] = rotational_taper(alpha);
        }
        chebyshev_powers(lift, cosines, &tab->lift_drag[i][0][0], 2);
        chebyshev_powers(drag, cosines, &tab->lift_drag[i][0][1], 2);
        if (i >= COEF_TAPER_INTERVALS + COEF_MID_INTERVALS)
            chebyshev_powers(rotational, cosines, tab->rotational[i - COEF_TAPER_INTERVALS - COEF_MID_INTERVALS], 1);
    }
}

/* The interval of t in the table and the local variable u in [-1, 1] */
static int table_locate(const CoefficientTable *tab, double t, double *u)
{
    double x;
    int base, last;
    if (t >= tab->t_low && t <= tab->t_high) {   /* between the tapers: most elements */
        x = (t - tab->t_low) * tab->scale_mid;
        base = COEF_TAPER_INTERVALS;
        last = COEF_MID_INTERVALS - 1;
    } else {
        const int high = t > tab->t_high;
        x = (high ? t - tab->t_high : t) * tab->scale_taper;
        base = high ? COEF_TAPER_INTERVALS + COEF_MID_INTERVALS : 0;
        last = COEF_TAPER_INTERVALS - 1;
        if (!(x >= 0.0)) x = 0.0;   /* NaN (a diverged state): any piece, the force is NaN anyway */
    }
    int i = (int)x;
    if (i > last) i = last;
    *u = 2.0 * (x - i) - 1.0;
    return base + i;
}

/* p(u) = c[0] + c[1] u + ... + c[7] u^7 by Estrin's scheme (every s-th double): the products
 * are independent, so the latency is three multiply-adds instead of Horner's seven */
static double estrin7(const double *c, int s, double u)
{
    const double u2 = u * u, u4 = u2 * u2;
    const double p01 = c[0] + c[s] * u, p23 = c[2 * s] + c[3 * s] * u;
    const double p45 = c[4 * s] + c[5 * s] * u, p67 = c[6 * s] + c[7 * s] * u;
    return (p01 + p23 * u2) + (p45 + p67 * u2) * u4;
}

/* Where the compiler has vectors of two doubles (pair), the blade elements' polynomials and
 * sums use them: the same operations in each lane as the scalar code's, so the results do not
 * depend on which is compiled. */
#if defined(__GNUC__) && defined(__SSE2__)
#define AERO_PAIRS 1
typedef double pair __attribute__((vector_size(16)));

static pair load_pair(const double *p)
{
    pair v;
    memcpy(&v, p, sizeof v);
    return v;
}

#endif

/* C_L and C_D of piece i at u.  With pairs both at once (C_L and C_D interleaved in the
 * table): the same operations in each lane as estrin7's. */
#ifdef AERO_PAIRS
static void table_lift_drag(const CoefficientTable *tab, int i, double u, double *cl, double *cd)
{
    const double *c = &tab->lift_drag[i][0][0];
    const double u2 = u * u, u4 = u2 * u2;
    const pair vu = {u, u}, vu2 = {u2, u2}, vu4 = {u4, u4};
    const pair p01 = load_pair(c) + load_pair(c + 2) * vu, p23 = load_pair(c + 4) + load_pair(c + 6) * vu;
    const pair p45 = load_pair(c + 8) + load_pair(c + 10) * vu, p67 = load_pair(c + 12) + load_pair(c + 14) * vu;
    const pair p = (p01 + p23 * vu2) + (p45 + p67 * vu2) * vu4;
    *cl = p[0];
    *cd = p[1];
}
#else
static void table_lift_drag(const CoefficientTable *tab, int i, double u, double *cl, double *cd)
{
    *cl = estrin7(&tab->lift_drag[i][0][0], 2, u);
    *cd = estrin7(&tab->lift_drag[i][0][1], 2, u);
}
#endif

static double table_rotational(const CoefficientTable *tab, int i, double u)
{
    if (i < COEF_TAPER_INTERVALS + COEF_MID_INTERVALS) return 1.0;
    return estrin7(tab->rotational[i - COEF_TAPER_INTERVALS - COEF_MID_INTERVALS], 1, u);
}

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* The added mass's force, subtracted from f, and its torque beyond hinge x f, written to extra
 * (UnsteadyTerms.added_mass), from the wing's axes, the angular velocity about the span omega_s
 * and a = v + omega x hinge with its normal component an (wing_loads). */
static void added_mass_loads(int side, const WingState *ws, const double span[3], const double tangent[3],
                             const double normal[3], const double omega[3], const double omega_span[3],
                             const double a[3], double an, double omega_s, double rho, const BladeElements *be,
                             const UnsteadyTerms *ut, double f[3], double extra[3])
{
    /* Added mass (Kirchhoff): each strip carries the fluid impulse P = m v_n n, m = rho pi c^2/4
     * dr, v_n = (a + r b_w) . n + (x0 - 1/2) c omega_s the normal velocity of its mid-chord
     * point (b_w: b of the wing's own motion); force and torque below.  With the body
     * velocities held, the body-frame rates are dv_n/dt = A0 + r A1 + c A2 and dn/dt = Omega x n. */
    const double Om[3] = {side * ws->rotation_rate * span[0], side * ws->rotation_rate * span[1],
                          -side * ws->stroke_rate};
    double ot[3], dn[3];
    cross(Om, normal, dn);
    cross(omega, tangent, ot);                             /* omega x d(e_s)/dphi */
    const double A0 = dot(a, dn);
    const double A1 = ws->stroke_rate * dot(ot, normal) + dot(omega_span, dn) + ws->stroke_accel * dot(tangent, normal)
                      + ws->stroke_rate * dot(tangent, dn);
    const double A2 = (ut->pitch_axis - 0.5) * (ws->stroke_rate * dot(omega, tangent) + side * ws->rotation_accel);
    const double v0 = an;
    const double v1 = dot(omega_span, normal) + ws->stroke_rate * dot(tangent, normal);
    const double v2 = (ut->pitch_axis - 0.5) * omega_s;
    const int n = be->n;
    double Sa = 0.0, Sra = 0.0, Sv = 0.0, Srv = 0.0;   /* sums of m a_n, m r a_n, m v_n, m r v_n */
    const double am_k = 0.25 * M_PI * rho;
    for (int i = 0; i < n; i++) {
        const double r = be->radius[i], m = am_k * be->chord[i] * be->area[i];
        const double acc = m * (A0 + r * A1 + be->chord[i] * A2), vel = m * (v0 + r * v1 + be->chord[i] * v2);
        Sa += acc; Sra += r * acc; Sv += vel; Srv += r * vel;
    }

    /* In the body frame, which turns at omega and moves at v (Kirchhoff):
     *   F = -(dP/dt|_B + omega x P),
     *   M = -(dL/dt|_B + omega x L + v x P),  L = sum (hinge + r e_s) x P_k about the CG,
     * with P_k = m_k v_n n, P = Sv n.  dP/dt|_B = Sa n + Sv dn/dt and dL/dt|_B give
     * sum r e_s x F_i - phidot e_t x (Srv n); omega x L + v x P, by Jacobi's identity, is
     * sum_k (hinge + r e_s) x (omega x P_k) + (v + omega x (hinge + r e_s)) x P_k: the moment
     * of -omega x P (hinge x F below, and e_s x (omega x n) Srv) plus (a x n) Sv +
     * ((omega x e_s) x n) Srv, with a = v + omega x hinge. */
    double sn[3], sdn[3], tn[3], wn[3], swn[3], an_[3], own[3];
    cross(span, normal, sn);
    cross(span, dn, sdn);
    cross(tangent, normal, tn);
    cross(omega, normal, wn);
    cross(span, wn, swn);
    cross(a, normal, an_);
    cross(omega_span, normal, own);
    for (int k = 0; k < 3; k++) {
        f[k] -= Sa * normal[k] + Sv * dn[k] + Sv * wn[k];
        extra[k] = -Sra * sn[k] - Srv * sdn[k] - ws->stroke_rate * Srv * tn[k]
                   - Srv * swn[k] - Sv * an_[k] - Srv * own[k];
    }
}

void wing_loads(int side, const WingState *ws, const double hinge[3], const double velocity[3],
                const double omega[3], double rho, const BladeElements *be, const CoefficientTable *coef,
                const UnsteadyTerms *ut, double force[3], double torque[3])
{
    /* The wing's axes; span and tangent lie in the stroke plane (z = 0), and the products with
     * their zero components, which add only zeros, are left out below. */
    const double sd = side, sp = ws->stroke_sin, cp = ws->stroke_cos;
    const double span[3] = {sp, sd * cp, 0.0};              /* e_s, hinge to tip */
    const double tangent[3] = {cp, -sd * sp, 0.0};          /* e_t = d e_s / d phi */
    const double ce = ws->rotation_cos, se = ws->rotation_sin;
    const double chord[3] = {ce * tangent[0], ce * tangent[1], -se}; /* trailing to leading edge */
    const double normal[3] = {span[1] * chord[2], -(span[0] * chord[2]), span[0] * chord[1] - span[1] * chord[0]};

    /* V(r) = a + r b relative to the air (the wake proxy moves the air against the stroke) */
    double a[3], t[3];
    cross(omega, hinge, t);
    for (int k = 0; k < 3; k++) a[k] = velocity[k] + t[k];
    const double omega_span[3] = {-(omega[2] * span[1]), omega[2] * span[0], omega[0] * span[1] - omega[1] * span[0]};
    const double rate = ws->stroke_rate + ut->wake_rate;
    const double b[3] = {omega_span[0] + rate * tangent[0], omega_span[1] + rate * tangent[1], omega_span[2]};
    const double ac = dot(a, chord), an = dot(a, normal);
    const double bc = dot(b, chord), bn = dot(b, normal);

    /* The wing turns relative to the body at Omega = phidot k + side etadot e_s, k = -side e_z
     * (k x e_s = e_t, and e_s x c = side dc/deta).  Its angular velocity about the span:   */
    const double omega_s = side * ws->rotation_rate + (omega[0] * span[0] + omega[1] * span[1]);
    const double rot_k = ut->rotational_coefficient * rho * omega_s;
    /* Every element's velocity in the chord/normal basis, its speed, its dynamic pressure
     * factor k and t = |V_n| / (|V_c| + |V_n|), which gives alpha without atan2 (0 where the
     * element is at rest: its k = 0).  The element loops are split so that all but the table
     * lookups vectorize: no branches, and every sum in the order of the elements. */
    const int n = be->n;
    double vc[MAX_BLADE_ELEMENTS], vn[MAX_BLADE_ELEMENTS], speed[MAX_BLADE_ELEMENTS], k[MAX_BLADE_ELEMENTS];
    double tr[MAX_BLADE_ELEMENTS], u[MAX_BLADE_ELEMENTS];
    int piece[MAX_BLADE_ELEMENTS];
    double cl[MAX_BLADE_ELEMENTS], cd[MAX_BLADE_ELEMENTS], e[MAX_BLADE_ELEMENTS][2];
    const double half_rho = 0.5 * rho;
    for (int i = 0; i < n; i++) {
        const double r = be->radius[i];
        const double c = ac + r * bc, nn = an + r * bn, sum = fabs(c) + fabs(nn);
        vc[i] = c;
        vn[i] = nn;
        speed[i] = sqrt(c * c + nn * nn);
        k[i] = half_rho * be->area[i] * speed[i];
        tr[i] = fabs(nn) / (sum + (sum == 0.0));   /* (a division in every lane, never 0 / 0) */
    }
    for (int i = 0; i < n; i++) {
        piece[i] = table_locate(coef, tr[i], &u[i]);
        table_lift_drag(coef, piece[i], u[i], &cl[i], &cd[i]);
    }
    /* the element forces along chord and normal */
    for (int i = 0; i < n; i++) {
        const double lift = vc[i] * vn[i] >= 0.0 ? cl[i] : -cl[i];   /* which side the leading edge is */
        e[i][0] = k[i] * (lift * vn[i] - cd[i] * vc[i]);
        e[i][1] = k[i] * (-lift * vc[i] - cd[i] * vn[i]);
    }
    if (rot_k != 0.0)
        for (int i = 0; i < n; i++)
            e[i][1] += rot_k * be->chord[i] * be->area[i] * speed[i] * (vc[i] >= 0.0 ? 1.0 : -1.0)
                       * table_rotational(coef, piece[i], u[i]);

    /* sums of the element forces (fc, fn), and of their first moments in r */
#ifdef AERO_PAIRS
    pair sum = {0.0, 0.0}, moment = {0.0, 0.0};
    for (int i = 0; i < n; i++) {
        const pair ei = load_pair(e[i]), r = {be->radius[i], be->radius[i]};
        sum += ei;
        moment += r * ei;
    }
    const double fc = sum[0], fn = sum[1], rfc = moment[0], rfn = moment[1];
#else
    double fc = 0.0, fn = 0.0, rfc = 0.0, rfn = 0.0;
    for (int i = 0; i < n; i++) {
        const double r = be->radius[i];
        fc += e[i][0]; fn += e[i][1]; rfc += r * e[i][0]; rfn += r * e[i][1];
    }
#endif
    /* torque about the CG: hinge x F + sum r e_s x (ec c + en n), e_s x c = n, e_s x n = -c */
    double f[3], hf[3];
    for (int k = 0; k < 3; k++) f[k] = fc * chord[k] + fn * normal[k];
    double extra[3] = {0.0, 0.0, 0.0};   /* the added mass's torque beyond hinge x F */
    if (ut->added_mass)
        added_mass_loads(side, ws, span, tangent, normal, omega, omega_span, a, an, omega_s, rho, be, ut, f, extra);
    cross(hinge, f, hf);
    for (int k = 0; k < 3; k++) {
        force[k] += f[k];
        torque[k] += hf[k] + rfc * normal[k] - rfn * chord[k] + extra[k];
    }
}
