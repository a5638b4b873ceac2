/* The one table of the FMU's variables.
 *
 * Both the C value references (model.h) and modelDescription.xml (gen_model_description.c)
 * are generated from this list, so the two can never drift apart.  The order here is the
 * order of <ModelVariables>: Reals first, then Integers, then Booleans.
 *
 * REAL(id, name, causality, variability, initial, start, unit, displayUnit, min, max,
 *      derivativeOf, dependencies, description)
 *   start         default start value (Drosophila melanogaster, see models/drosophila.toml;
 *                 the build from Python overrides these per species)
 *   min, max      strings for the XML ("" = none): exactly the closed ranges model.c's checks accept
 *                 (real_range; tests/test_ranges.py walks them)
 *   derivativeOf  id of the state this variable is the derivative of ("" = none)
 *   dependencies  space-separated ids for ModelStructure, or NULL for "depends on all knowns"
 *
 * Value references: Reals 0.., Integers 1000.., Booleans 2000.. (unique across types).
 * Angles in rad, SI everywhere.  Body frame: x forward, y right wing, z down, at the CG.
 */

/* What the instantaneous aerodynamic loads depend on: the body's velocity and rates, the wing
 * phase, the command filters and, through the filters' rates (wing velocities and
 * accelerations), the kinematic commands.  Not on the attitude, position or disturbances. */
#define AERO_DEPENDENCIES \
    "u v w p q r wing_phase frequency_filtered stroke_amplitude_left_filtered stroke_amplitude_right_filtered stroke_offset_left_filtered stroke_offset_right_filtered aoa_down_left_filtered aoa_down_right_filtered aoa_up_left_filtered aoa_up_right_filtered frequency stroke_amplitude_left stroke_amplitude_right stroke_offset_left stroke_offset_right aoa_down_left aoa_down_right aoa_up_left aoa_up_right"

/* ---- inputs: wing-kinematic commands (first-order filtered, see command_time_constant) ---- */
#define FMU_INPUTS(REAL) \
REAL(frequency, "frequency", input, continuous, none, 218.0, "Hz", "", "0.001", "10000", "", NULL, \
     "Wingbeat frequency command, both wings (admissible [0.001, 10000] Hz)") \
REAL(stroke_amplitude_left, "stroke_amplitude_left", input, continuous, none, 2.4435, "rad", "deg", "0", "3.141592653589793", "", NULL, \
     "Peak-to-peak stroke amplitude command, left wing (admissible [0, pi] rad)") \
REAL(stroke_amplitude_right, "stroke_amplitude_right", input, continuous, none, 2.4435, "rad", "deg", "0", "3.141592653589793", "", NULL, \
     "Peak-to-peak stroke amplitude command, right wing (admissible [0, pi] rad)") \
REAL(stroke_offset_left, "stroke_offset_left", input, continuous, none, 0.0, "rad", "deg", "-1.5707963267948966", "1.5707963267948966", "", NULL, \
     "Mean stroke angle command, left wing, positive forward (admissible [-pi/2, pi/2] rad)") \
REAL(stroke_offset_right, "stroke_offset_right", input, continuous, none, 0.0, "rad", "deg", "-1.5707963267948966", "1.5707963267948966", "", NULL, \
     "Mean stroke angle command, right wing, positive forward (admissible [-pi/2, pi/2] rad)") \
REAL(aoa_down_left, "aoa_down_left", input, continuous, none, 0.8029, "rad", "deg", "0", "1.5707963267948966", "", NULL, \
     "Mid-downstroke geometric angle of attack command, left wing (admissible [0, pi/2] rad)") \
REAL(aoa_down_right, "aoa_down_right", input, continuous, none, 0.8029, "rad", "deg", "0", "1.5707963267948966", "", NULL, \
     "Mid-downstroke geometric angle of attack command, right wing (admissible [0, pi/2] rad)") \
REAL(aoa_up_left, "aoa_up_left", input, continuous, none, 0.8029, "rad", "deg", "0", "1.5707963267948966", "", NULL, \
     "Mid-upstroke geometric angle of attack command, left wing (admissible [0, pi/2] rad)") \
REAL(aoa_up_right, "aoa_up_right", input, continuous, none, 0.8029, "rad", "deg", "0", "1.5707963267948966", "", NULL, \
     "Mid-upstroke geometric angle of attack command, right wing (admissible [0, pi/2] rad)") \
REAL(dist_force_x, "dist_force_x", input, continuous, none, 0.0, "N", "", "-10000", "10000", "", NULL, \
     "Disturbance force on the body at the CG, body x (forward) (admissible [-10000, 10000] N)") \
REAL(dist_force_y, "dist_force_y", input, continuous, none, 0.0, "N", "", "-10000", "10000", "", NULL, \
     "Disturbance force on the body at the CG, body y (right) (admissible [-10000, 10000] N)") \
REAL(dist_force_z, "dist_force_z", input, continuous, none, 0.0, "N", "", "-10000", "10000", "", NULL, \
     "Disturbance force on the body at the CG, body z (down) (admissible [-10000, 10000] N)") \
REAL(dist_torque_x, "dist_torque_x", input, continuous, none, 0.0, "N.m", "", "-10000", "10000", "", NULL, \
     "Disturbance torque on the body, body x (roll) (admissible [-10000, 10000] N m)") \
REAL(dist_torque_y, "dist_torque_y", input, continuous, none, 0.0, "N.m", "", "-10000", "10000", "", NULL, \
     "Disturbance torque on the body, body y (pitch) (admissible [-10000, 10000] N m)") \
REAL(dist_torque_z, "dist_torque_z", input, continuous, none, 0.0, "N.m", "", "-10000", "10000", "", NULL, \
     "Disturbance torque on the body, body z (yaw) (admissible [-10000, 10000] N m)")

/* ---- outputs: body states (from the *_start parameters at initialization) and instantaneous aerodynamics ---- */
#define FMU_OUTPUTS(REAL) \
REAL(x, "x", output, continuous, calculated, 0.0, "m", "", "", "", "", "x", "Position of the CG, inertial x (forward)") \
REAL(y, "y", output, continuous, calculated, 0.0, "m", "", "", "", "", "y", "Position of the CG, inertial y (right)") \
REAL(z, "z", output, continuous, calculated, 0.0, "m", "", "", "", "", "z", "Position of the CG, inertial z (down)") \
REAL(u, "u", output, continuous, calculated, 0.0, "m/s", "", "", "", "", "u", "Velocity of the CG, body x (forward)") \
REAL(v, "v", output, continuous, calculated, 0.0, "m/s", "", "", "", "", "v", "Velocity of the CG, body y (right)") \
REAL(w, "w", output, continuous, calculated, 0.0, "m/s", "", "", "", "", "w", "Velocity of the CG, body z (down)") \
REAL(phi, "phi", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "quat_w quat_x quat_y quat_z", "Roll angle (ZYX Euler)") \
REAL(theta, "theta", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "quat_w quat_x quat_y quat_z", "Pitch angle (ZYX Euler) of the stroke-plane frame") \
REAL(psi, "psi", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "quat_w quat_x quat_y quat_z", "Yaw angle (ZYX Euler)") \
REAL(p, "p", output, continuous, calculated, 0.0, "rad/s", "deg/s", "", "", "", "p", "Body angular rate about x (roll)") \
REAL(q, "q", output, continuous, calculated, 0.0, "rad/s", "deg/s", "", "", "", "q", "Body angular rate about y (pitch)") \
REAL(r, "r", output, continuous, calculated, 0.0, "rad/s", "deg/s", "", "", "", "r", "Body angular rate about z (yaw)") \
REAL(aero_force_x, "aero_force_x", output, continuous, calculated, 0.0, "N", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic force of both wings, body x") \
REAL(aero_force_y, "aero_force_y", output, continuous, calculated, 0.0, "N", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic force of both wings, body y") \
REAL(aero_force_z, "aero_force_z", output, continuous, calculated, 0.0, "N", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic force of both wings, body z (down)") \
REAL(aero_torque_x, "aero_torque_x", output, continuous, calculated, 0.0, "N.m", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic torque about the CG, body x (roll)") \
REAL(aero_torque_y, "aero_torque_y", output, continuous, calculated, 0.0, "N.m", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic torque about the CG, body y (pitch)") \
REAL(aero_torque_z, "aero_torque_z", output, continuous, calculated, 0.0, "N.m", "", "", "", "", AERO_DEPENDENCIES, "Instantaneous aerodynamic torque about the CG, body z (yaw)") \
REAL(stroke_angle_left, "stroke_angle_left", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "wing_phase stroke_amplitude_left_filtered stroke_offset_left_filtered", "Instantaneous stroke angle, left wing, positive forward") \
REAL(stroke_angle_right, "stroke_angle_right", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "wing_phase stroke_amplitude_right_filtered stroke_offset_right_filtered", "Instantaneous stroke angle, right wing, positive forward") \
REAL(aoa_left, "aoa_left", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "wing_phase aoa_down_left_filtered aoa_up_left_filtered", "Instantaneous geometric angle of attack (chord to stroke plane, in [0, pi/2]), left wing") \
REAL(aoa_right, "aoa_right", output, continuous, calculated, 0.0, "rad", "deg", "", "", "", "wing_phase aoa_down_right_filtered aoa_up_right_filtered", "Instantaneous geometric angle of attack (chord to stroke plane, in [0, pi/2]), right wing")

/* ---- parameters (fixed: set before initialization) ---- */
#define FMU_PARAMETERS(REAL) \
REAL(mass, "mass", parameter, fixed, exact, 0.96e-6, "kg", "", "1e-12", "10", "", NULL, "Body mass (admissible [1e-12, 10] kg)") \
REAL(wing_length, "wing_length", parameter, fixed, exact, 2.39e-3, "m", "", "1e-06", "1", "", NULL, "Wing length R, hinge to tip (admissible [1e-06, 1] m)") \
REAL(mean_chord, "mean_chord", parameter, fixed, exact, 0.83e-3, "m", "", "1e-06", "1", "", NULL, "Mean chord = wing area / wing length (admissible [1e-06, 1] m)") \
REAL(r1_hat, "r1_hat", parameter, fixed, exact, 0.5, "1", "", "0.01", "0.99", "", NULL, "Non-dimensional radius of the first moment of wing area r1/R (admissible [0.01, 0.99])") \
REAL(r2_hat, "r2_hat", parameter, fixed, exact, 0.5595, "1", "", "0.01", "0.99", "", NULL, "Non-dimensional radius of the second moment of wing area r2/R (admissible [0.01, 0.99], with r1_hat < r2_hat < sqrt(r1_hat))") \
REAL(hinge_height, "hinge_height", parameter, fixed, exact, 0.45e-3, "m", "", "-1", "1", "", NULL, "Height of the wing hinges above the CG, normal to the stroke plane (admissible [-1, 1] m)") \
REAL(hinge_forward, "hinge_forward", parameter, fixed, exact, 0.0, "m", "", "-1", "1", "", NULL, "Fore-aft offset of the wing hinges from the CG, positive forward (admissible [-1, 1] m)") \
REAL(hinge_lateral, "hinge_lateral", parameter, fixed, exact, 0.0, "m", "", "0", "1", "", NULL, "Lateral distance of each wing hinge from the body midline (admissible [0, 1] m)") \
REAL(Ixx, "Ixx", parameter, fixed, exact, 3.0580070268413623e-13, "kg.m2", "", "1e-20", "1", "", NULL, "Body moment of inertia about the stroke-plane x axis (roll) (admissible [1e-20, 1] kg m2)") \
REAL(Iyy, "Iyy", parameter, fixed, exact, 5.06e-13, "kg.m2", "", "1e-20", "1", "", NULL, "Body moment of inertia about the stroke-plane y axis (pitch) (admissible [1e-20, 1] kg m2)") \
REAL(Izz, "Izz", parameter, fixed, exact, 3.0579929731586371e-13, "kg.m2", "", "1e-20", "1", "", NULL, "Body moment of inertia about the stroke-plane z axis (yaw) (admissible [1e-20, 1] kg m2)") \
REAL(Ixz, "Ixz", parameter, fixed, exact, -1.9129999999870945e-13, "kg.m2", "", "-1", "1", "", NULL, "Product of inertia integral(x z dm) in the stroke-plane frame (admissible [-1, 1] kg m2); tensor [[Ixx,0,-Ixz],[0,Iyy,0],[-Ixz,0,Izz]] must be positive definite") \
REAL(air_density, "air_density", parameter, fixed, exact, 1.225, "kg/m3", "", "0", "10000", "", NULL, "Air density (admissible [0, 10000] kg/m3; 0 = vacuum)") \
REAL(gravity, "gravity", parameter, fixed, exact, 9.81, "m/s2", "", "0", "1000", "", NULL, "Gravitational acceleration, inertial +z (admissible [0, 1000] m/s2)") \
REAL(rotation_duration, "rotation_duration", parameter, fixed, exact, 0.2, "1", "", "0.01", "0.5", "", NULL, "Wing flip duration as a fraction of the wingbeat period (admissible [0.01, 0.5])") \
REAL(rotation_phase, "rotation_phase", parameter, fixed, exact, 0.0, "1", "", "-0.25", "0.25", "", NULL, "Timing of the flip centre after stroke reversal, fraction of the wingbeat: 0 symmetric, <0 advanced, >0 delayed (admissible [-0.25, 0.25])") \
REAL(command_time_constant, "command_time_constant", parameter, fixed, exact, 1.0e-3, "s", "", "1e-06", "10", "", NULL, "Time constant of the first-order filter through which kinematic commands act (admissible [1e-06, 10] s)") \
REAL(pitch_axis, "pitch_axis", parameter, fixed, exact, 0.25, "1", "", "0", "1", "", NULL, "Unsteady terms: position of the wing's rotation (span) axis behind the leading edge, fraction of the chord; sets C_rot = pi (3/4 - pitch_axis) (admissible [0, 1])") \
REAL(wake_capture_gain, "wake_capture_gain", parameter, fixed, exact, 0.2, "1", "", "0", "2", "", NULL, "Wake-capture proxy: peak air velocity of the previous half-stroke's wake met by the wing, fraction of the wing's peak stroke velocity (assumed, see docs/model.md; admissible [0, 2])") \
REAL(wake_capture_time, "wake_capture_time", parameter, fixed, exact, 0.05, "1", "", "0.005", "0.25", "", NULL, "Wake-capture proxy: time after stroke reversal at which the wake's air velocity peaks, fraction of the wingbeat period (admissible [0.005, 0.25])") \
REAL(r3_hat, "r3_hat", calculatedParameter, fixed, calculated, 0.0, "1", "", "", "", "", "r1_hat r2_hat", "Non-dimensional radius of the third moment of wing area implied by the beta-distribution chord shape") \
REAL(wing_area, "wing_area", calculatedParameter, fixed, calculated, 0.0, "m2", "", "", "", "", "wing_length mean_chord", "Area of one wing = wing_length * mean_chord")

/* ---- the operating point: the initial body state as parameters (SSP tools and co-simulation
 *      masters apply start values to parameters and inputs only) ---- */
#define FMU_START_PARAMETERS(REAL) \
REAL(x_start, "x_start", parameter, fixed, exact, 0.0, "m", "", "", "", "", NULL, "Initial position of the CG, inertial x (forward)") \
REAL(y_start, "y_start", parameter, fixed, exact, 0.0, "m", "", "", "", "", NULL, "Initial position of the CG, inertial y (right)") \
REAL(z_start, "z_start", parameter, fixed, exact, 0.0, "m", "", "", "", "", NULL, "Initial position of the CG, inertial z (down)") \
REAL(u_start, "u_start", parameter, fixed, exact, 0.0, "m/s", "", "", "", "", NULL, "Initial velocity of the CG, body x (forward); tethered: held") \
REAL(v_start, "v_start", parameter, fixed, exact, 0.0, "m/s", "", "", "", "", NULL, "Initial velocity of the CG, body y (right); tethered: held") \
REAL(w_start, "w_start", parameter, fixed, exact, 0.0, "m/s", "", "", "", "", NULL, "Initial velocity of the CG, body z (down); tethered: held") \
REAL(phi_start, "phi_start", parameter, fixed, exact, 0.0, "rad", "deg", "", "", "", NULL, "Initial roll angle (ZYX Euler)") \
REAL(theta_start, "theta_start", parameter, fixed, exact, 0.0, "rad", "deg", "", "", "", NULL, "Initial pitch angle (ZYX Euler) of the stroke-plane frame") \
REAL(psi_start, "psi_start", parameter, fixed, exact, 0.0, "rad", "deg", "", "", "", NULL, "Initial yaw angle (ZYX Euler)") \
REAL(p_start, "p_start", parameter, fixed, exact, 0.0, "rad/s", "deg/s", "", "", "", NULL, "Initial body angular rate about x (roll); tethered: held") \
REAL(q_start, "q_start", parameter, fixed, exact, 0.0, "rad/s", "deg/s", "", "", "", NULL, "Initial body angular rate about y (pitch); tethered: held") \
REAL(r_start, "r_start", parameter, fixed, exact, 0.0, "rad/s", "deg/s", "", "", "", NULL, "Initial body angular rate about z (yaw); tethered: held") \
REAL(wing_phase_start, "wing_phase_start", parameter, fixed, exact, 0.0, "rad", "deg", "", "", "", NULL, "Initial wingbeat phase (0 = dorsal reversal, start of downstroke)")

/* ---- continuous states that are not outputs, and their derivatives ---- */
#define FMU_LOCALS(REAL) \
REAL(quat_w, "quat_w", local, continuous, calculated, 0.0, "1", "", "", "", "", NULL, "Attitude quaternion (body to inertial), scalar part") \
REAL(quat_x, "quat_x", local, continuous, calculated, 0.0, "1", "", "", "", "", NULL, "Attitude quaternion, x part") \
REAL(quat_y, "quat_y", local, continuous, calculated, 0.0, "1", "", "", "", "", NULL, "Attitude quaternion, y part") \
REAL(quat_z, "quat_z", local, continuous, calculated, 0.0, "1", "", "", "", "", NULL, "Attitude quaternion, z part") \
REAL(wing_phase, "wing_phase", local, continuous, calculated, 0.0, "rad", "", "", "", "", NULL, "Wingbeat phase, integral of 2 pi frequency; 0 = dorsal reversal (start of downstroke)") \
REAL(frequency_filtered, "frequency_filtered", local, continuous, calculated, 0.0, "Hz", "", "", "", "", NULL, "Wingbeat frequency in effect (filtered command)") \
REAL(stroke_amplitude_left_filtered, "stroke_amplitude_left_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Stroke amplitude in effect, left wing") \
REAL(stroke_amplitude_right_filtered, "stroke_amplitude_right_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Stroke amplitude in effect, right wing") \
REAL(stroke_offset_left_filtered, "stroke_offset_left_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Stroke offset in effect, left wing") \
REAL(stroke_offset_right_filtered, "stroke_offset_right_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Stroke offset in effect, right wing") \
REAL(aoa_down_left_filtered, "aoa_down_left_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Downstroke angle of attack in effect, left wing") \
REAL(aoa_down_right_filtered, "aoa_down_right_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Downstroke angle of attack in effect, right wing") \
REAL(aoa_up_left_filtered, "aoa_up_left_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Upstroke angle of attack in effect, left wing") \
REAL(aoa_up_right_filtered, "aoa_up_right_filtered", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Upstroke angle of attack in effect, right wing") \
REAL(aero_impulse_x, "aero_impulse_x", local, continuous, exact, 0.0, "N.s", "", "", "", "", NULL, "Time integral of aero_force_x (its difference over a wingbeat / period = stroke average)") \
REAL(aero_impulse_y, "aero_impulse_y", local, continuous, exact, 0.0, "N.s", "", "", "", "", NULL, "Time integral of aero_force_y") \
REAL(aero_impulse_z, "aero_impulse_z", local, continuous, exact, 0.0, "N.s", "", "", "", "", NULL, "Time integral of aero_force_z") \
REAL(aero_angular_impulse_x, "aero_angular_impulse_x", local, continuous, exact, 0.0, "N.m.s", "", "", "", "", NULL, "Time integral of aero_torque_x") \
REAL(aero_angular_impulse_y, "aero_angular_impulse_y", local, continuous, exact, 0.0, "N.m.s", "", "", "", "", NULL, "Time integral of aero_torque_y") \
REAL(aero_angular_impulse_z, "aero_angular_impulse_z", local, continuous, exact, 0.0, "N.m.s", "", "", "", "", NULL, "Time integral of aero_torque_z") \
REAL(wing_rotation_left, "wing_rotation_left", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Chord angle from the forward stroke direction, left wing: aoa_down in the downstroke, pi - aoa_up in the upstroke") \
REAL(wing_rotation_right, "wing_rotation_right", local, continuous, calculated, 0.0, "rad", "deg", "", "", "", NULL, "Chord angle from the forward stroke direction, right wing")

/* The continuous states, in the order of the ME state vector: STATE(id). */
#define FMU_STATES(STATE) \
STATE(x) STATE(y) STATE(z) STATE(u) STATE(v) STATE(w) \
STATE(quat_w) STATE(quat_x) STATE(quat_y) STATE(quat_z) STATE(p) STATE(q) STATE(r) \
STATE(wing_phase) STATE(frequency_filtered) \
STATE(stroke_amplitude_left_filtered) STATE(stroke_amplitude_right_filtered) \
STATE(stroke_offset_left_filtered) STATE(stroke_offset_right_filtered) \
STATE(aoa_down_left_filtered) STATE(aoa_down_right_filtered) \
STATE(aoa_up_left_filtered) STATE(aoa_up_right_filtered) \
STATE(aero_impulse_x) STATE(aero_impulse_y) STATE(aero_impulse_z) \
STATE(aero_angular_impulse_x) STATE(aero_angular_impulse_y) STATE(aero_angular_impulse_z)

/* INTEGER(id, name, causality, variability, initial, start, min, max, description) */
#define FMU_INTEGERS(INTEGER) \
INTEGER(n_blade_elements, "n_blade_elements", parameter, fixed, exact, 8, 1, 64, \
        "Blade elements per wing (Gauss-Jacobi nodes, exact for the beta chord shape times a polynomial in span)") \
INTEGER(steps_per_wingbeat, "steps_per_wingbeat", parameter, fixed, exact, 72, 4, 1000000, \
        "Co-Simulation step control N: third-order Runge-Kutta steps of at most 1/N of the wingbeat, graded finer towards stroke reversals and flip centres, and beyond 0.13 rad of phase from them order-6 Runge-Kutta steps 5 times longer; about 0.64 N steps per wingbeat in all (docs/model.md); communication steps are subdivided")

/* BOOLEAN(id, name, causality, variability, initial, start, description) */
#define FMU_BOOLEANS(BOOLEAN) \
BOOLEAN(tethered, "tethered", parameter, fixed, exact, 0, \
        "Tethered (robotic-wing experiment): body velocity and angular velocity held at their start values") \
BOOLEAN(rotational_circulation, "rotational_circulation", parameter, fixed, exact, 0, \
        "Unsteady term: rotational circulation of the wing flip (Sane & Dickinson 2002), C_rot = pi (3/4 - pitch_axis); off by default") \
BOOLEAN(added_mass, "added_mass", parameter, fixed, exact, 0, \
        "Unsteady term: added-mass force of the wing's own accelerations (flat plate, rho pi c^2/4 per span); off by default") \
BOOLEAN(wake_capture, "wake_capture", parameter, fixed, exact, 0, \
        "Unsteady term: wake-capture proxy, the previous half-stroke's air velocity met after reversal (wake_capture_gain, wake_capture_time); off by default")

/* The knowns (states, inputs) each state derivative depends on, for ModelStructure; measured
 * from the model by finite differences through Model Exchange in tests/test_fmi_structure.py.
 * DEPENDS(state, space-separated ids), in the order of FMU_STATES. */
#define FMU_DERIVATIVE_DEPENDENCIES(DEPENDS) \
DEPENDS(x, "u v w quat_w quat_x quat_y quat_z") \
DEPENDS(y, "u v w quat_w quat_x quat_y quat_z") \
DEPENDS(z, "u v w quat_w quat_x quat_y quat_z") \
DEPENDS(u, AERO_DEPENDENCIES " dist_force_x quat_w quat_x quat_y quat_z") \
DEPENDS(v, AERO_DEPENDENCIES " dist_force_y quat_w quat_x quat_y quat_z") \
DEPENDS(w, AERO_DEPENDENCIES " dist_force_z quat_w quat_x quat_y quat_z") \
DEPENDS(quat_w, "quat_x quat_y quat_z p q r") \
DEPENDS(quat_x, "quat_w quat_y quat_z p q r") \
DEPENDS(quat_y, "quat_w quat_x quat_z p q r") \
DEPENDS(quat_z, "quat_w quat_x quat_y p q r") \
DEPENDS(p, AERO_DEPENDENCIES " dist_torque_x dist_torque_z") \
DEPENDS(q, AERO_DEPENDENCIES " dist_torque_y") \
DEPENDS(r, AERO_DEPENDENCIES " dist_torque_x dist_torque_z") \
DEPENDS(wing_phase, "frequency_filtered") \
DEPENDS(frequency_filtered, "frequency frequency_filtered") \
DEPENDS(stroke_amplitude_left_filtered, "stroke_amplitude_left stroke_amplitude_left_filtered") \
DEPENDS(stroke_amplitude_right_filtered, "stroke_amplitude_right stroke_amplitude_right_filtered") \
DEPENDS(stroke_offset_left_filtered, "stroke_offset_left stroke_offset_left_filtered") \
DEPENDS(stroke_offset_right_filtered, "stroke_offset_right stroke_offset_right_filtered") \
DEPENDS(aoa_down_left_filtered, "aoa_down_left aoa_down_left_filtered") \
DEPENDS(aoa_down_right_filtered, "aoa_down_right aoa_down_right_filtered") \
DEPENDS(aoa_up_left_filtered, "aoa_up_left aoa_up_left_filtered") \
DEPENDS(aoa_up_right_filtered, "aoa_up_right aoa_up_right_filtered") \
DEPENDS(aero_impulse_x, AERO_DEPENDENCIES) \
DEPENDS(aero_impulse_y, AERO_DEPENDENCIES) \
DEPENDS(aero_impulse_z, AERO_DEPENDENCIES) \
DEPENDS(aero_angular_impulse_x, AERO_DEPENDENCIES) \
DEPENDS(aero_angular_impulse_y, AERO_DEPENDENCIES) \
DEPENDS(aero_angular_impulse_z, AERO_DEPENDENCIES)

/* All Real variables with a start value or a value of their own, in <ModelVariables> order. */
#define FMU_REALS(REAL) FMU_INPUTS(REAL) FMU_OUTPUTS(REAL) FMU_PARAMETERS(REAL) FMU_START_PARAMETERS(REAL) FMU_LOCALS(REAL)
