#!/usr/bin/env python3
"""Mutation testing of the InsectHover checkout (issue 14): a maintained list of plausible bugs,
applied one at a time to a temporary copy of the checkout (never in place), each followed by the
tests that should catch it.  Not a test itself: pytest does not collect this directory
(tests/conftest.py, collect_ignore), and CI does not run it.

    python3 tests/mutation/run.py                 # every mutant (niced; ~15-25 min on 2 cores)
    python3 tests/mutation/run.py --only hinf     # the mutants whose id contains "hinf"
    python3 tests/mutation/run.py --list

A mutant is killed when its tests fail (or error, or time out); it survives when they pass.  A C
mutant rebuilds the FMU (pyfmu.build hashes the sources, so the copy's build/ rebuilds by
itself).  Every entry's original snippet must occur exactly once in its file; an entry whose
snippet is gone (the code changed) is reported as stale, not counted, and should be updated.
Prints the kill rate and the survivors.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    original: str
    replacement: str
    tests: tuple[str, ...]          # pytest arguments (files, ::ids, -k expressions)


# test selections, the tests meant to catch each kind of bug, the fastest first (-x stops at the
# first failure); node ids keep the FMU builds to one species where one is enough
O = "tests/test_oracles.py::"
FMU = ("tests/test_closed_forms.py", "tests/test_symmetry.py", "tests/test_rigid_body.py",
       O + "test_tumbling_body_moves_in_a_straight_line", O + "test_one_sided_command_mirrors_and_breaks_the_symmetry",
       O + "test_r3_hat_of_every_species[drosophila]", O + "test_area_moments_of_every_species[drosophila]",
       "tests/test_hover.py")
SPECIES = (O + "test_r3_hat_of_every_species", O + "test_area_moments_of_every_species")
LINEAR = (O + "test_disturbance_matrix_is_inverse_mass_and_inertia[drosophila]",
          O + "test_control_matrix_at_trim_is_the_lift_scaling[drosophila]",
          O + "test_hinge_lever_arm_in_the_derivatives[drosophila]", O + "test_hinge_derivatives_agree_with_the_analytic_model",
          O + "test_trim_follows_the_lift_scaling_and_refuses_just_beyond_the_limit",
          O + "test_trim_balances_the_weight_on_the_tethered_fmu", "tests/test_hover.py")
CHECKS = ("tests/test_input_oracles.py",)
PARAMETERS = ("tests/test_fmi_robustness.py::test_bad_value_refused_before_initialization",
              "tests/test_fmi_robustness.py::test_jointly_inadmissible_parameters_refused_at_exit_initialization")
GLUE = (O + "test_serialized_state_round_trip_is_bit_exact_and_complete",
        "tests/test_fmi_state_machine.py", "tests/test_fmi_robustness.py")
UNSTEADY = ("tests/test_unsteady.py", "-k", "added_mass or rotational or wake")
FAULTS = ("tests/test_certificate_faults.py",)
LQR = ("tests/test_oracles.py", "-k", "lqr")


def m(id, file, original, replacement, *tests):
    return Mutant(id, file, original, replacement, tuple(tests) if tests else FMU)


MUTANTS = [
    # ---- fmu_src: chord shape and quadrature
    m("beta-p-q-swapped", "fmu_src/quadrature.c", "*p = r1_hat * k;\n    *q = (1.0 - r1_hat) * k;",
      "*q = r1_hat * k;\n    *p = (1.0 - r1_hat) * k;", *SPECIES),
    m("jacobi-weights-swapped", "fmu_src/quadrature.c", "gauss_jacobi(n, q - 1.0, p - 1.0, x, w)",
      "gauss_jacobi(n, p - 1.0, q - 1.0, x, w)", *SPECIES),
    m("r3-moment-wrong", "fmu_src/model.c", "cbrt(p * (p + 1.0) * (p + 2.0) /", "cbrt(p * (p + 1.0) * (p + 1.0) /", *SPECIES),
    m("chord-exponent", "fmu_src/model.c", "exp((p - 1.0) * log(node[i])", "exp((p - 2.0) * log(node[i])", *UNSTEADY),
    # ---- fmu_src: checks of values
    m("nan-accepted-dist-force-z", "fmu_src/model.c",
      "const int ranged = real_range(vr, &r);\n    if (!isfinite(value)) return fail(",
      "const int ranged = vr != VR_dist_force_z && real_range(vr, &r);\n"
      "    if (!isfinite(value) && vr != VR_dist_force_z) return fail(", *CHECKS),
    m("no-range-right-amplitude", "fmu_src/model.c", "case VR_stroke_amplitude_left: case VR_stroke_amplitude_right:",
      "case VR_stroke_amplitude_left:", *CHECKS),
    m("frequency-zero-accepted", "fmu_src/model.c", "frequency = {1e-3, 1e4,", "frequency = {0.0, 1e4,",
      *CHECKS),
    m("aoa-range-pi", "fmu_src/model.c", "aoa = {0.0, 0.5 * M_PI,", "aoa = {0.0, M_PI,", *CHECKS),
    m("offset-range-pi", "fmu_src/model.c", "offset = {-0.5 * M_PI, 0.5 * M_PI,", "offset = {-M_PI, M_PI,",
      *CHECKS),
    m("inertia-not-checked", "fmu_src/model.c", "if (!(det_xz > 0.0)) {", "if (!(det_xz > -1.0)) {",
      *PARAMETERS),
    m("r2-upper-not-checked", "fmu_src/model.c", "if (!(r2 > r1 && r2 * r2 < r1)) {", "if (!(r2 > r1)) {",
      *PARAMETERS),
    # ---- fmu_src: FMI glue
    m("terminate-before-init", "fmu_src/fmi_states.h", "F(fmi2Terminate,                     E_ | C_,                  S_)",
      "F(fmi2Terminate,                     E_ | C_,                  I_ | S_)",
      "tests/test_input_oracles.py::test_terminate_before_initialization_is_refused", *GLUE),
    m("serialized-one-int-short", "fmu_src/fmi_instance.c", "#define PAYLOAD_SIZE (2 * sizeof(int) + sizeof(ModelData))",
      "#define PAYLOAD_SIZE (1 * sizeof(int) + sizeof(ModelData))", *GLUE),
    m("serialized-checksum-unchecked", "fmu_src/fmi_instance.c", "if (crc32(payload, PAYLOAD_SIZE) != header[H_CHECKSUM])",
      "if (0)", *GLUE),
    # ---- fmu_src: rigid body
    m("dist-force-sign", "fmu_src/model.c", "(force[i] + in[VR_dist_force_x + i]) / m", "(force[i] - in[VR_dist_force_x + i]) / m", *LINEAR),
    m("dist-torque-sign", "fmu_src/model.c", "net[i] = torque[i] + in[VR_dist_torque_x + i] - wh[i];",
      "net[i] = torque[i] - in[VR_dist_torque_x + i] - wh[i];", *LINEAR),
    m("gyroscopic-sign", "fmu_src/model.c", "net[i] = torque[i] + in[VR_dist_torque_x + i] - wh[i];",
      "net[i] = torque[i] + in[VR_dist_torque_x + i] + wh[i];"),
    m("inverse-inertia-ixz-sign", "fmu_src/model.c", "d->inertia_inverse[0][2] = ixz / det_xz;",
      "d->inertia_inverse[0][2] = -ixz / det_xz;"),
    m("gravity-sign", "fmu_src/model.c", "+ rot[2][i] * g - wv[i];", "- rot[2][i] * g - wv[i];"),
    m("coriolis-sign", "fmu_src/model.c", "+ rot[2][i] * g - wv[i];", "+ rot[2][i] * g + wv[i];"),
    m("quaternion-w-sign", "fmu_src/model.c", "dxs[S_quat_w] = -0.5 *", "dxs[S_quat_w] = 0.5 *"),
    m("rotation-matrix-entry", "fmu_src/model.c", "m[0][1] = s * (x * y - w * z);", "m[0][1] = s * (x * y + w * z);"),
    m("euler-theta-sign", "fmu_src/model.c", "R_(d, theta) = -asin(s);", "R_(d, theta) = asin(s);"),
    m("rk4-stage-weights", "fmu_src/model.c", "{1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0}",
      "{1.0 / 6.0, 2.0 / 3.0, 0.0, 1.0 / 6.0}",
      *FMU, "tests/test_unsteady.py::test_stroke_averages_agree_between_cs_and_me"),
    m("dp5-result-weight", "fmu_src/model.c", "-2187.0 / 6784.0, 11.0 / 84.0, 0.0}",
      "-2187.0 / 6784.0, 11.0 / 84.0 * 0.5, 0.0}", *FMU, "tests/test_standards.py::test_cs_converges_with_internal_step"),
    m("tethered-ignored", "fmu_src/model.c", "if (d->boolean[VR_tethered]) {", "if (0) {"),
    m("impulse-halved", "fmu_src/model.c", "dxs[S_aero_impulse_x + i] = force[i];", "dxs[S_aero_impulse_x + i] = 0.5 * force[i];"),
    m("command-filter-rate", "fmu_src/model.c", "dxs[FILTER0 + k] = (in[k] - xs[FILTER0 + k]) * inv_tau;",
      "dxs[FILTER0 + k] = (in[k] - xs[FILTER0 + k]) * 0.5 * inv_tau;", "tests/test_commands.py"),
    m("mirror-roll-torque", "fmu_src/model.c", "tl[3] = {-tr[0], tr[1], -tr[2]};", "tl[3] = {tr[0], tr[1], -tr[2]};"),
    m("hinge-height-sign", "fmu_src/model.c", "{{hf, -hl, -hh}, {hf, hl, -hh}}", "{{hf, -hl, hh}, {hf, hl, hh}}", *LINEAR),
    m("same-commands-skips-offsets", "fmu_src/model.c", "for (int k = 0; k < N_COMMANDS - 1; k += 2)",
      "for (int k = 0; k < N_COMMANDS - 1; k += 4)"),
    m("wake-direction", "fmu_src/model.c", "const double direction = ph < M_PI ? 1.0 : -1.0;",
      "const double direction = ph < M_PI ? -1.0 : 1.0;", *UNSTEADY),
    m("rotational-coefficient", "fmu_src/model.c", "M_PI * (0.75 - R_(d, pitch_axis))", "M_PI * (0.5 - R_(d, pitch_axis))", *UNSTEADY),
    # ---- fmu_src: kinematics and aerodynamics
    m("stroke-rate-doubled", "fmu_src/kinematics.c", "ws.stroke_rate = 0.5 * cmd->amplitude * s * phase_rate",
      "ws.stroke_rate = 1.0 * cmd->amplitude * s * phase_rate"),
    m("upstroke-aoa-mirror", "fmu_src/kinematics.c", "eta_up = M_PI - cmd->aoa_up;", "eta_up = cmd->aoa_up;"),
    m("hinge-lever-arm-dropped", "fmu_src/aero.c", "for (int k = 0; k < 3; k++) a[k] = velocity[k] + t[k];",
      "for (int k = 0; k < 3; k++) a[k] = velocity[k];", *LINEAR),
    m("lift-side-sign", "fmu_src/aero.c", "(vc[i] * vn[i] >= 0.0) ? 1.0 : -1.0", "(vc[i] * vn[i] >= 0.0) ? -1.0 : 1.0"),
    m("drag-sign", "fmu_src/aero.c", "ec = k * (lift * vn[i] - cd * vc[i]);", "ec = k * (lift * vn[i] + cd * vc[i]);"),
    m("dynamic-pressure-doubled", "fmu_src/aero.c", "const double k = 0.5 * rho * be->area[i] * speed[i];",
      "const double k = 1.0 * rho * be->area[i] * speed[i];"),
    m("hinge-torque-sign", "fmu_src/aero.c", "torque[k] += hf[k] + rfc * normal[k]", "torque[k] += -hf[k] + rfc * normal[k]"),
    m("added-mass-coefficient", "fmu_src/aero.c", "const double am_k = 0.25 * M_PI * rho;", "const double am_k = 0.5 * M_PI * rho;",
      *UNSTEADY),
    # ---- pyfmu
    m("trim-tolerance-loose", "pyfmu/hover.py", "tol: float = 1e-9) -> Trim:", "tol: float = 1e-3) -> Trim:", *LINEAR),
    m("bw-sign-python", "pyfmu/hover.py", "model.rhs(x0, cmd0, {name: -h})) / (2 * h)", "model.rhs(x0, cmd0, {name: -h})) / (-2 * h)",
      *LINEAR),
    m("b-doubled", "pyfmu/hover.py", "B[:, j] = (model.rhs(x0, plus) - model.rhs(x0, minus)) / (2 * h)",
      "B[:, j] = (model.rhs(x0, plus) - model.rhs(x0, minus)) / h", *LINEAR),
    m("force-derivatives-without-mass", "pyfmu/hover.py", "force = mass * lin.A[np.ix_(idx[:3], idx)]",
      "force = lin.A[np.ix_(idx[:3], idx)]", *LINEAR),
    m("disturbance-bound-signed-max", "pyfmu/unsteady.py", "max(abs(row[name]) for row in differences)",
      "max(row[name] for row in differences)", "tests/test_oracles.py", "-k", "disturbance_bound"),
    m("analytic-xq-sign", "pyfmu/analytic.py", "X_q=-h * X_u if full else 0.0", "X_q=h * X_u if full else 0.0",
      "tests/test_oracles.py", "tests/test_analytic.py"),
    m("analytic-zw-drag-sign", "pyfmu/analytic.py", "Z_w = -D * (cl_a + cd) * m1", "Z_w = -D * (cl_a - cd) * m1",
      "tests/test_analytic.py"),
    m("ixz-sign", "pyfmu/species.py", '"Ixz": s * c * (roll - yaw)', '"Ixz": s * c * (yaw - roll)',
      "tests/test_species.py", "tests/test_oracles.py"),
    # ---- design: mixer, LQR, integrator
    m("mixer-differential-sign", "design/mixer.py",
      '"stroke_amplitude_left": [1, -0.5, 0, 0, 0], "stroke_amplitude_right": [1, 0.5, 0, 0, 0],',
      '"stroke_amplitude_left": [1, 0.5, 0, 0, 0], "stroke_amplitude_right": [1, -0.5, 0, 0, 0],',
      "tests/test_oracles.py", "-k", "mixer"),
    m("mixer-fore-aft-up", "design/mixer.py", '"aoa_up_left": [0, 0, 0, 0.25, -0.5]', '"aoa_up_left": [0, 0, 0, 0.25, 0.5]',
      "tests/test_oracles.py", "-k", "mixer"),
    m("bryson-states-reversed", "design/lqr.py", "return np.array([tol[s] for s in states])",
      "return np.array([tol[s] for s in reversed(states)])", *LQR),
    m("lqr-weight-wrong-state", "design/lqr.py", "Q[:n, :n] = np.eye(n)", "Q[1:n + 1, 1:n + 1] = np.eye(n)", *LQR),
    m("lqr-effort-doubled", "design/lqr.py", "R = effort * np.eye(m)", "R = 2 * effort * np.eye(m)", *LQR),
    m("continuous-lqr-gain-halved", "design/lqr.py", "K_s = np.linalg.solve(R, B_s.T @ P)", "K_s = 0.5 * np.linalg.solve(R, B_s.T @ P)",
      *LQR),
    m("integrator-wrong-state", "design/scaled.py", "F[N + np.arange(k), idx] = sample_time / integral_time",
      "F[N + np.arange(k), [i + 1 for i in idx]] = sample_time / integral_time", *LQR),
    m("integrator-scale", "design/scaled.py", "sm.x_scale[idx] * integral_time])", "sm.x_scale[idx] * 2 * integral_time])", *LQR),
    # ---- design: certificates
    m("lqr-stability-loose", "design/lqr.py", "if not np.max(np.abs(closed)) < 1:", "if not np.max(np.abs(closed)) < 1.1:",
      *FAULTS, "-k", "lqr"),
    m("lqr-residual-loose", "design/lqr.py", "if residual > 1e-6:", "if residual > 1e-2:", *FAULTS, "-k", "lqr"),
    m("hinf-1.1-gamma", "design/hinf.py", "achieved > g * (1 + 1e-4)", "achieved > 1.1 * g * (1 + 1e-4)", *FAULTS, "-k", "hinf_"),
    m("hinfsyn-1.1-gamma", "design/hinfsyn.py", "if not achieved <= gamma * (1 + 1e-4):", "if not achieved <= 1.1 * gamma * (1 + 1e-4):",
      *FAULTS, "-k", "hinfsyn"),
    m("hinfsyn-discrete-1.1-gamma", "design/hinfsyn.py", "not achieved_discrete <= gamma * (1 + 1e-4)",
      "not achieved_discrete <= 1.1 * gamma * (1 + 1e-4)", *FAULTS, "-k", "hinfsyn"),
    m("lmi-radius-1.1", "design/lmi.py", "if radius >= rho or min(mins)", "if radius >= 1.1 * rho or min(mins)", *FAULTS, "-k", "lmi"),
    m("lmi-peak-loose", "design/lmi.py", "min(mins) < -1e-7 or peak > 1 + 1e-6:", "min(mins) < -1e-7 or peak > 1.1:",
      *FAULTS, "-k", "lmi"),
    m("robust-containment-loose", "design/robust.py", "if any(v > 1 + 1e-6 for _, v in contained):",
      "if any(v > 1.1 for _, v in contained):", *FAULTS, "-k", "robust"),
    m("peak-worst-case-loose", "design/peak.py", "if e > bounds[name] * (1 + 1e-9):", "if e > bounds[name] * 1.1:",
      *FAULTS, "-k", "peak"),
    m("peak-level-loose", "design/peak.py", 'abs(cert[0] - info["level"]) > 1e-12 * max(1.0, info["level"])',
      'abs(cert[0] - info["level"]) > 1e-2 * max(1.0, info["level"])', *FAULTS, "-k", "peak"),
    # ---- design: verification metrics
    m("settle-time-zero", "design/recovery.py", "settle = 0.0 if last_outside < 0 else (float(t[last_outside + 1])",
      "settle = 0.0 if last_outside < 0 else (0.0 * float(t[last_outside + 1])",
      "tests/test_recovery.py"),
    m("settle-band-wide", "design/recovery.py", "ANGLE_BAND = math.radians(2.0)", "ANGLE_BAND = math.radians(4.0)",
      "tests/test_recovery.py"),
]

# Mutants known to be equivalent (no test can tell them apart), with the reason; counted apart.
EQUIVALENT: dict[str, str] = {}


def copy_checkout(dest: Path) -> None:
    """The tracked files of the checkout (with their uncommitted edits) and its build/ cache."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for f in files:
        src, dst = ROOT / f, dest / f
        if src.is_file() and not (dst.is_file() and dst.read_bytes() == src.read_bytes()):
            # a plain copy, with a new mtime: make must see the file as changed (a copy that kept the
            # checkout's older mtime would leave a reused build's mutant objects in place)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    for stamp in (dest / "build").glob("*/InsectHover.fmu.stamp"):
        stamp.unlink()          # a reused copy: let make decide, from the mtimes, what to rebuild
    if (ROOT / "build").is_dir() and not (dest / "build").exists():
        shutil.copytree(ROOT / "build", dest / "build", symlinks=True,
                        ignore=shutil.ignore_patterns("*-asan", "cmake"))


def run_tests(copy: Path, tests, timeout: float) -> tuple[str, float, str]:
    env = {**os.environ, "PYTHONPATH": str(copy), "INSECTHOVER_ROOT": str(copy), "PYTHONDONTWRITEBYTECODE": "1"}
    cmd = ["nice", "-n", "10", sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests]
    start = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=copy, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "killed (timeout)", time.perf_counter() - start, ""
    took = time.perf_counter() - start
    tail = (proc.stdout.strip().splitlines() or [""])[-1]
    if proc.returncode == 0:
        return "survived", took, tail
    if proc.returncode in (4, 5):          # usage error, nothing collected: a broken entry
        return "invalid", took, tail
    return "killed", took, tail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="run the mutants whose id contains this text")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--timeout", type=float, default=900.0, help="per mutant [s]")
    ap.add_argument("--baseline", action="store_true", help="also run every selection unmutated first")
    ap.add_argument("--baseline-only", action="store_true", help="only run every selection unmutated (they must pass)")
    ap.add_argument("--workdir", help="keep the copy here and reuse its build/ on the next run (default: a temporary "
                                      "directory, removed at the end)")
    ap.add_argument("--from", dest="start", help="start at the mutant with this id (resume an interrupted run)")
    args = ap.parse_args(argv)
    mutants = [mu for mu in MUTANTS if not args.only or args.only in mu.id]
    if args.start:
        mutants = mutants[[mu.id for mu in mutants].index(args.start):]
    if args.list:
        for mu in mutants:
            print(f"{mu.id:<34} {mu.file:<28} {' '.join(mu.tests)}")
        print(f"{len(mutants)} mutants")
        return 0
    with (contextlib.nullcontext(args.workdir) if args.workdir
          else tempfile.TemporaryDirectory(prefix="insecthover-mutation-")) as tmp:
        copy = Path(tmp)
        copy.mkdir(parents=True, exist_ok=True)
        copy_checkout(copy)
        if args.baseline or args.baseline_only:
            for sel in sorted({mu.tests for mu in mutants}):
                outcome, took, tail = run_tests(copy, sel, args.timeout)
                print(f"baseline {' '.join(sel)}: {'ok' if outcome == 'survived' else outcome} ({took:.0f} s) {tail}",
                      flush=True)
        if args.baseline_only:
            return 0
        results = []
        for mu in mutants:
            path = copy / mu.file
            text = path.read_text()
            if text.count(mu.original) != 1:
                results.append((mu, "stale", 0.0, f"original snippet found {text.count(mu.original)} times"))
                print(f"{mu.id:<34} stale: the original snippet is found {text.count(mu.original)} times", flush=True)
                continue
            path.write_text(text.replace(mu.original, mu.replacement))
            try:
                outcome, took, tail = run_tests(copy, mu.tests, args.timeout)
            finally:
                path.write_text(text)
            results.append((mu, outcome, took, tail))
            print(f"{mu.id:<34} {outcome:<17} {took:6.1f} s  {tail}", flush=True)
    counted = [r for r in results if r[1] not in ("stale", "invalid") and r[0].id not in EQUIVALENT]
    killed = [r for r in counted if r[1].startswith("killed")]
    survivors = [r for r in counted if r[1] == "survived"]
    print(f"\n{len(results)} mutants: {len(killed)} killed, {len(survivors)} survived, "
          f"{sum(r[1] == 'stale' for r in results)} stale, {sum(r[1] == 'invalid' for r in results)} invalid, "
          f"{sum(r[0].id in EQUIVALENT for r in results)} known equivalent")
    if counted:
        print(f"kill rate {len(killed) / len(counted):.1%} ({len(killed)}/{len(counted)})")
    for mu, _, _, _ in survivors:
        print(f"  survivor {mu.id}: {mu.file}: {mu.original!r} -> {mu.replacement!r}")
    for mu, outcome, _, _ in results:
        if mu.id in EQUIVALENT:
            print(f"  equivalent {mu.id} ({outcome}): {EQUIVALENT[mu.id]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
