"""Monte Carlo verification campaign of a controller on the flapping FMU, run on Dask.

Each *sample* is one plant drawn from the declared uncertainty (``pyfmu.species``: the species
values with a ``range``, the unsteady terms' strengths, the sensing-to-wing delay; and, declared
here, the sampling phase within the wingbeat and the sensor noise).  Every scenario of
``design.verify`` (perturbations, disturbances, disturbances at the bound, the unsteady
scenarios) runs on every sample, through ``design.verify.simulate_closed_loop`` on the one
FMU: the species values are FMU parameters set at instantiation, nothing is rebuilt per sample.
A run counts as recovered only by ``design.recovery.assess`` (the project's one criterion).

All samples are drawn up front from ``numpy.random.SeedSequence(seed)`` (one child sequence per
sample, in sample order), so the table depends on the seed alone, not on the number of workers
or on the order in which Dask runs the batches; a run's sensor noise is seeded by its sample and
its scenario's place in ``all_scenarios()``, not by the scenarios asked for.

    result = run_campaign("lqr.json", samples=50, seed=1)       # a local Dask cluster
    result.table            # pandas DataFrame, one row per (sample, scenario)
    result.summary          # success rates with Wilson intervals, recovery-time percentiles
    write_outputs(result, "campaign/")                           # Parquet, JSON, Markdown, plots
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tempfile
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pyfmu.species import Species, Uncertainty, load_species

from .lmitools import spectral_radius
from .recovery import DEFAULT_WINGBEATS    # the campaign's run length is verify's

# -- what is drawn ---------------------------------------------------------------------------

# species values that are FMU parameters of the plant (body_angle and the principal inertias
# become Ixx, Iyy, Izz, Ixz)
PLANT_FIELDS = ("mass", "wing_length", "mean_chord", "r1_hat", "r2_hat", "body_angle",
                "inertia_roll", "inertia_pitch", "inertia_yaw", "hinge_height", "hinge_forward",
                "rotation_duration", "air_density", "gravity",
                "wake_capture_gain", "wake_capture_time", "pitch_axis")
# declared uncertain but not drawn, and why
NOT_DRAWN = {
    "frequency": "a kinematic command: the controller's trim sets it",
    "stroke_amplitude": "a kinematic command: the controller's trim sets it",
    "stroke_offset": "a kinematic command: the controller's trim sets it",
    "aoa_down": "a kinematic command: the controller's trim sets it",
    "aoa_up": "a kinematic command: the controller's trim sets it",
    "r3_hat": "not an FMU input: the FMU derives the third moment from r1_hat and r2_hat",
}
FOLLOWS = {"r1_hat": "follows the drawn r2_hat by Ellington's regression (how the file estimates it)"}

SAMPLING_PHASE = Uncertainty(
    "sampling_phase", 0.0, 0.0, 1.0, "uniform", None, "1",
    "Where in the wingbeat the body state is sampled, fraction of the controller period. Nothing ties "
    "a sensor's sampling to the stroke, so any phase; the controller files are designed at phase 0. "
    "Deviations are taken from the nominal orbit at the sampled phase.")
# Standard deviations of the Gaussian noise added to each sample the controller reads [SI].
# ASSUMED: the project has no sensor model; of the order of a fly's visual and haltere resolution.
SENSOR_NOISE = {"x": 1e-4, "y": 1e-4, "z": 1e-4, "u": 0.005, "v": 0.005, "w": 0.005,
                "phi": math.radians(0.5), "theta": math.radians(0.5), "psi": math.radians(0.5),
                "p": 0.5, "q": 0.5, "r": 0.5}
SENSOR_NOISE_REASON = ("Assumed, not sourced (the project has no sensor model): 0.1 mm, 5 mm/s, 0.5 deg and "
                       "0.5 rad/s, independent Gaussian per sample read.")


def campaign_uncertainty(species: str | Path | Species = "drosophila") -> list[dict]:
    """Every declared uncertainty the campaign knows of, as rows: the species file's (with
    whether the campaign draws it and why not), then the sampling phase and the sensor noise."""
    sp = species if isinstance(species, Species) else load_species(species)
    rows = []
    for name, unc in sp.uncertainty.items():
        row = {**unc.to_dict(), "declared_in": str(sp.path), "drawn": name in PLANT_FIELDS or name == "sensing_delay"}
        if name in NOT_DRAWN:
            row["not_drawn_because"] = NOT_DRAWN[name]
        if name in FOLLOWS:
            row["drawn_as"] = FOLLOWS[name]
        rows.append(row)
    rows.append({**SAMPLING_PHASE.to_dict(), "declared_in": "design/campaign.py", "drawn": True})
    rows.append({"name": "sensor_noise", "nominal": 0.0, "range": None, "distribution": "normal",
                 "sigma": dict(SENSOR_NOISE), "unit": "SI", "reason": SENSOR_NOISE_REASON,
                 "declared_in": "design/campaign.py", "drawn": True})
    return rows


@dataclass(frozen=True)
class PlantSample:
    """One plant of the campaign.  values: the drawn species values (SI); delay [s];
    sample_phase: fraction of the controller period; unsteady: the FMU's unsteady terms on in
    every scenario (else only in the unsteady scenarios, as in verify); noise_seed: None for no
    sensor noise."""
    index: int
    values: dict
    delay: float
    sample_phase: float
    unsteady: bool
    noise_seed: int | None
    nominal: bool = False


def _ellington_r1(r2: float) -> float:
    """r1_hat from r2_hat by Ellington's (1984) regression r2_hat = 0.929 r1_hat^0.732."""
    return (r2 / 0.929) ** (1 / 0.732)


def _draw_shape(sp: Species, rng) -> dict:
    """The drawn species values, in PLANT_FIELDS order.  r1_hat is not drawn on its own: it
    follows the drawn r2_hat by Ellington's regression (how the files estimate it), scaled to
    the file's nominal pair and kept within its declared range; independent draws would give
    chord shapes no wing has (r1 close to r2: a beta shape with p, q in the thousands)."""
    out = {}
    for name in PLANT_FIELDS:
        unc = sp.uncertainty.get(name)
        if unc is not None and name != "r1_hat":
            out[name] = unc.draw(rng)
    r1u = sp.uncertainty.get("r1_hat")
    if r1u is not None and "r2_hat" in out:
        scale = sp.values["r1_hat"] / _ellington_r1(sp.values["r2_hat"])
        out["r1_hat"] = min(max(scale * _ellington_r1(out["r2_hat"]), r1u.low), r1u.high)
    r1, r2 = out.get("r1_hat", sp.values["r1_hat"]), out.get("r2_hat", sp.values["r2_hat"])
    if not r1 < r2 < math.sqrt(r1):
        raise ValueError(f"{sp.path}: drawn r1_hat {r1:g}, r2_hat {r2:g} admit no wing shape")
    return out


def draw_samples(species: Species, n: int, seed: int, controller_delay: float,
                 sampling_phase: Uncertainty = SAMPLING_PHASE) -> list[PlantSample]:
    """n plants from the declared distributions, sample i from child i of SeedSequence(seed)
    (so sample i does not depend on n).  The delay is drawn from the species' sensing_delay
    range if it declares one (else the controller's own delay), the sampling phase from
    sampling_phase (e.g. a narrower range for a controller synchronized to the stroke); the
    unsteady terms are on in every sample."""
    if n < 1:
        raise ValueError(f"samples must be >= 1, got {n}")
    out = []
    for i, child in enumerate(np.random.SeedSequence(int(seed)).spawn(int(n))):
        rng = np.random.default_rng(child)
        values = _draw_shape(species, rng)
        delay_unc = species.uncertainty.get("sensing_delay")
        delay = delay_unc.draw(rng) if delay_unc is not None else float(controller_delay)
        phase = sampling_phase.draw(rng) % 1.0
        noise_seed = int(rng.integers(2 ** 62))
        out.append(PlantSample(i, values, delay, phase, True, noise_seed))
    return out


def nominal_sample(species: Species, controller_delay: float, index: int = 0) -> PlantSample:
    """The nominal plant as ``hoverfmu verify`` flies it: nominal values, the controller's own
    delay, phase 0, no noise, the unsteady terms only in the unsteady scenarios."""
    values = {n: species.values[n] for n in PLANT_FIELDS if n in species.values}
    return PlantSample(index, values, float(controller_delay), 0.0, False, None, nominal=True)


def linear_radius(controller, plant, input_gain: float = 1.0) -> float:
    """Spectral radius of a controller file's law closed on a plant's one-wingbeat map at the
    map's own delay (``design.scaled.closed_loop_on_delayed_model``; the controller's delay is
    taken from the map, as the campaign's plant imposes its delay on the controller).  Below one:
    the linear sampled loop of that plant is stable.  input_gain: the plant's commands scaled by
    it (``design.margins``)."""
    import copy
    from .scaled import closed_loop_on_delayed_model
    c = copy.copy(controller)
    c.delay = plant.delay
    return spectral_radius(closed_loop_on_delayed_model(c, plant, input_gain=input_gain))


def fmu_parameters(species: Species, values: dict) -> dict[str, float]:
    """FMU parameters of a plant: the drawn values over the species', inertias rotated into the
    stroke-plane frame by the (drawn) body angle."""
    merged = dataclasses.replace(species, values={**species.values, **values})
    names = ("mass", "wing_length", "mean_chord", "r1_hat", "r2_hat", "hinge_height", "hinge_forward",
             "rotation_duration", "air_density", "gravity", "wake_capture_gain", "wake_capture_time", "pitch_axis")
    out = {n: float(merged.values[n]) for n in names if n in merged.values}
    out.update(merged.stroke_plane_inertia())
    return out


# -- scenarios ---------------------------------------------------------------------------------

# A drawn plant is not trimmed by the design's trim commands (a hinge off the centre of mass is a
# pitch torque at t = 0), so its scenarios start from its own hover under the controller: the
# loop flown undisturbed from the nominal trim commands for SETTLE_WINGBEATS, itself a scenario
# (TRIM_SCENARIO).  240 wingbeats (1.1 s for Drosophila) brought the worst trim transient we
# measured (seed 2, sample 38: 11.3 ms delay, hinge 0.14 mm forward) back within 0.04 deg.
TRIM_SCENARIO = "hover_from_trim"
SETTLE_WINGBEATS = 240


@dataclass(frozen=True)
class Scenario:
    name: str
    group: str           # perturbation, disturbance, bound, unsteady, trim
    spec: dict           # perturbation {state: deviation} or disturbance spec (design.verify)


def all_scenarios() -> list[Scenario]:
    from .verify import BOUND_SCENARIOS, DISTURBANCE_SCENARIOS, SCENARIOS, UNSTEADY_SCENARIOS
    groups = (("perturbation", SCENARIOS), ("unsteady", UNSTEADY_SCENARIOS),
              ("disturbance", DISTURBANCE_SCENARIOS), ("bound", BOUND_SCENARIOS))
    # the trim scenario last: the other scenarios' places (which seed their noise) stay as they were
    return [*(Scenario(n, g, dict(spec)) for g, table in groups for n, spec in table.items()),
            Scenario(TRIM_SCENARIO, "trim", {})]


def select_scenarios(names=None) -> list[Scenario]:
    """The scenarios named (all of them for None or "all"); an unknown name raises ValueError."""
    every = all_scenarios()
    if names is None or list(names) == ["all"]:
        return every
    known = {s.name: s for s in every}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown scenario(s) {', '.join(unknown)} (known: {', '.join(known)}, all)")
    return [known[n] for n in dict.fromkeys(names)]


# -- one run and one batch (these run on the Dask workers) --------------------------------------

@dataclass
class Context:
    """What every task needs, sent to each worker once."""
    controller: dict              # the controller file's content
    fmu_bytes: bytes
    fmu_digest: str
    species: Species
    reference: dict               # the nominal orbit at phase 0 (design.verify.orbit_reference)
    bound: dict                   # the disturbance bound of the bound scenarios [N, N m]
    wingbeats: int
    sensor_noise: dict = field(default_factory=lambda: dict(SENSOR_NOISE))
    label: str = ""               # the design's name in the table: the controller file's stem
    settle_wingbeats: int = SETTLE_WINGBEATS   # the trim scenario's length; 0: every run from the trim commands


def _fmu_file(ctx: Context) -> Path:
    """The FMU on this machine: a worker writes the bytes it was sent once (a remote cluster
    need not share the file system)."""
    path = Path(tempfile.gettempdir()) / "insecthover-campaign" / ctx.fmu_digest / "InsectHover.fmu"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.part")
        tmp.write_bytes(ctx.fmu_bytes)
        os.replace(tmp, path)
    return path


def _controller(d: dict):
    from .controller import CONTROLLER_TYPES
    return CONTROLLER_TYPES[d["type"]].from_dict(d, origin="campaign controller")


def phase_reference(controller, fmu: Path, reference: dict, phase: float) -> dict:
    """The nominal orbit's body state ``phase`` controller periods after the controller's own
    sampling instant: the FMU flown from the reference (started at the controller's wingbeat
    phase, as verify starts it) at the trim commands.  The positions and the yaw keep their
    reference (the orbit's drift within one period is not a deviation)."""
    if phase == 0.0:
        return dict(reference)
    from fmpy.fmi2 import FMU2Slave
    from pyfmu.floquet import ORBIT_STATES
    from pyfmu.simulate import model_description, operating_point, unzipped
    md = model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    T = controller.sample_time or 1.0 / controller.trim_inputs["frequency"]
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped(fmu), modelIdentifier="InsectHover",
                      instanceName="phase_reference")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        slave.setReal([vr[k] for k in controller.trim_inputs], list(controller.trim_inputs.values()))
        start = dict(reference)
        if getattr(controller, "sampling_phase", 0.0):
            start["wing_phase"] = 2 * math.pi * controller.sampling_phase
        start = operating_point(start)
        slave.setReal([vr[k] for k in start], list(start.values()))
        slave.exitInitializationMode()
        slave.doStep(0.0, phase * T)
        values = slave.getReal([vr[s] for s in ORBIT_STATES])
        slave.terminate()
    finally:
        slave.freeInstance()
    return {**reference, **dict(zip(ORBIT_STATES, values))}


def _time_at_limits(run, inputs, T: float) -> float:
    """[s] controller periods during which any command sat at a kinematic limit."""
    from .mixer import limits_of
    if not inputs or not run.commands[inputs[0]].size:
        return 0.0
    at = np.zeros(run.commands[inputs[0]].size, bool)
    for name in inputs:
        lo, hi = limits_of(name)
        c = run.commands[name]
        at |= (c <= lo) | (c >= hi)
    return float(np.count_nonzero(at) * T)


def _settles(ctx: Context, sample: PlantSample) -> bool:
    """Whether the sample's scenarios start from its own hover: a drawn plant does; the nominal
    one flies from the design's orbit, as verify flies it."""
    return ctx.settle_wingbeats > 0 and not sample.nominal


def run_one(ctx: Context, controller, fmu: Path, sample: PlantSample, scenario: Scenario, reference: dict,
            scenario_index: int, start=None) -> dict:
    """One closed-loop run of one sample in one scenario: a row of the table.  scenario_index:
    the scenario's place in ``all_scenarios()``, which seeds the run's sensor noise with the
    sample's (so a run is the same whichever other scenarios the campaign flies).  start: the
    sample's own hover (``design.verify.LoopState``, the trim scenario's last sample) the
    scenario starts from, else the nominal orbit at the trim commands."""
    return _fly(ctx, controller, fmu, sample, scenario, reference, scenario_index, start)[0]


def _fly(ctx: Context, controller, fmu: Path, sample: PlantSample, scenario: Scenario, reference: dict,
         scenario_index: int, start=None):
    """(row, Run or None when the FMU refused it): run_one's run.  The trim scenario flies
    ctx.settle_wingbeats from the trim commands without sensor noise (its end is where the
    sample's other scenarios start, the same whichever of them are flown)."""
    from fmpy.fmi1 import FMICallException
    from pyfmu.simulate import SimulationError
    from .recovery import assess
    from .verify import UNSTEADY_TERMS, bound_signals, disturbance_signals, simulate_closed_loop
    unsteady = sample.unsteady or scenario.group == "unsteady"
    parameters = {} if sample.nominal else fmu_parameters(ctx.species, sample.values)
    if unsteady:
        parameters.update(UNSTEADY_TERMS)
    perturbation, disturbance, wingbeats = {}, None, ctx.wingbeats
    trim = scenario.group == "trim"
    if trim:
        wingbeats, start = ctx.settle_wingbeats or ctx.wingbeats, None
    elif scenario.group in ("perturbation", "unsteady"):
        perturbation = scenario.spec
    elif scenario.group == "disturbance":
        disturbance = disturbance_signals(fmu, scenario.spec)
    else:
        disturbance = bound_signals(scenario.spec, ctx.bound)
    noise, seed = None, 0
    if sample.noise_seed is not None and not trim:
        noise = {s: ctx.sensor_noise[s] for s in controller.states if s in ctx.sensor_noise}
        seed = int(np.random.SeedSequence([sample.noise_seed, scenario_index]).generate_state(1)[0])
    T = controller.sample_time or 1.0 / controller.trim_inputs["frequency"]
    row = {"design": ctx.label or controller.design, "method": controller.design, "sample": sample.index, "scenario": scenario.name, "group": scenario.group,
           "nominal": sample.nominal, "unsteady": unsteady, "flown": True, "from_own_hover": start is not None, "delay_s": sample.delay, "sampling_phase": sample.sample_phase,
           **{f"p_{k}": float(v) for k, v in sample.values.items()}}
    started, cpu_started = _time.perf_counter(), _time.process_time()
    try:
        where = ({"start": start} if start is not None else
                 {"sample_phase": sample.sample_phase, "start_reference": ctx.reference})
        run = simulate_closed_loop(controller, fmu, reference, perturbation, wingbeats=wingbeats,
                                   name=scenario.name, disturbance=disturbance, sensor_noise=noise, seed=seed,
                                   parameters=parameters or None, delay=sample.delay, **where)
    except (SimulationError, FMICallException) as exc:
        row.update({"recovered": False, "held": False, "settle_time_s": math.inf, "attitude_settle_time_s": math.inf,
                "tumbled": False,
                    "reason": f"the FMU refused the run: {exc}"[:300], "run_seconds": _time.perf_counter() - started,
                    "run_cpu_seconds": _time.process_time() - cpu_started})
        return row, None
    verdict = assess(run.time, run.states)
    from .fly import attitude_recovery
    attitude = attitude_recovery(run.time, run.states)
    deg = math.degrees(1.0)
    row.update({"recovered": bool(verdict.recovered), "settle_time_s": float(verdict.settle_time),
                "tumbled": bool(verdict.tumbled), "reason": verdict.reason,
                # verify's own verdict: under a persisting disturbance a run is held unless it tumbles
                "held": not getattr(run, "lost", ""),
                # the angles alone back within 2 deg and staying (what the flies' times measure)
                "attitude_settle_time_s": float(attitude.settle_time) if attitude.recovered else math.inf,
                "peak_tilt_deg": float(verdict.peak_tilt) * deg,
                **{f"peak_{s}_deg": float(np.max(np.abs(run.states[s]))) * deg for s in ("phi", "theta", "psi")},
                **{f"peak_{s}": float(np.max(np.abs(run.states[s]))) for s in ("u", "v", "w", "p", "q", "r")},
                **{f"final_{s}_deg": float(run.states[s][-1]) * deg for s in ("phi", "theta", "psi")},
                **{f"final_{s}": float(run.states[s][-1]) for s in ("u", "v", "w", "x", "y", "z")},
                "clipped": bool(run.metrics["clipped"]),
                "time_at_limits_s": _time_at_limits(run, list(controller.inputs), T),
                "run_seconds": _time.perf_counter() - started, "run_cpu_seconds": _time.process_time() - cpu_started})
    return row, run


def _no_hover_row(trim_row: dict, scenario: Scenario) -> dict:
    """The row of a scenario not flown because the sample's own hover was lost."""
    keep = ("design", "method", "sample", "nominal", "unsteady", "delay_s", "sampling_phase")
    return {**{k: v for k, v in trim_row.items() if k in keep or k.startswith("p_")},
            "scenario": scenario.name, "group": scenario.group, "flown": False, "from_own_hover": False,
            "recovered": False, "held": False, "tumbled": False, "settle_time_s": math.inf,
            "attitude_settle_time_s": math.inf, "run_seconds": 0.0, "run_cpu_seconds": 0.0,
            "reason": f"not flown: no hover to start from ({TRIM_SCENARIO}: {trim_row['reason']})"[:300]}


def _own_hover(ctx: Context, controller, fmu: Path, sample: PlantSample, trim: Scenario, reference: dict,
               trim_index: int):
    """(the trim scenario's row, the loop state at its end, or None when it was lost: refused,
    tumbled or not finite)."""
    row, run = _fly(ctx, controller, fmu, sample, trim, reference, trim_index)
    lost = run is None or row["tumbled"] or row["reason"].startswith("non-finite")
    return row, None if lost else run.final


def run_batch(ctx: Context, samples: list[PlantSample], scenarios: list[Scenario]) -> list[dict]:
    """All scenarios of some samples (one Dask task): rows in (sample, scenario) order."""
    controller = _controller(ctx.controller)
    fmu = _fmu_file(ctx)
    rows = []
    catalogue = {s.name: j for j, s in enumerate(all_scenarios())}
    trim = next(s for s in all_scenarios() if s.group == "trim")
    for sample in samples:
        reference = phase_reference(controller, fmu, ctx.reference, sample.sample_phase)
        hovers = {}                      # the sample's own hover (trim row, loop state), per unsteady-terms setting
        for scenario in scenarios:
            unsteady = sample.unsteady or scenario.group == "unsteady"
            if scenario.group == "trim" or _settles(ctx, sample):
                if unsteady not in hovers:
                    flown = dataclasses.replace(sample, unsteady=unsteady)
                    hovers[unsteady] = _own_hover(ctx, controller, fmu, flown, trim, reference, catalogue[trim.name])
                trim_row, start = hovers[unsteady]
            if scenario.group == "trim":
                rows.append(trim_row)
            elif not _settles(ctx, sample):
                rows.append(run_one(ctx, controller, fmu, sample, scenario, reference, catalogue[scenario.name]))
            elif start is None:
                rows.append(_no_hover_row(trim_row, scenario))
            else:
                rows.append(run_one(ctx, controller, fmu, sample, scenario, reference, catalogue[scenario.name], start))
    return rows


# -- the campaign ------------------------------------------------------------------------------

@dataclass
class CampaignResult:
    table: "object"               # pandas.DataFrame, one row per run
    summary: dict
    seed: int
    workers: int
    wall_seconds: float
    compute_seconds: float        # sum of the runs' own times on the workers
    scheduler: str = ""


def prepare(controller_path: str | Path, species: str | Path | None = None, wingbeats: int = DEFAULT_WINGBEATS,
            settle_wingbeats: int = SETTLE_WINGBEATS):
    """(controller object, Species, Context) for a controller file: the FMU built for the
    species (the file's own species unless given), its orbit reference and disturbance bound.
    settle_wingbeats: the trim scenario's length, from whose end a drawn plant's scenarios start
    (0: every run starts from the trim commands)."""
    import json
    from pyfmu import analysis
    from .controller import load_controller
    from .verify import controller_reference
    controller = load_controller(controller_path)
    species = species or json.loads(Path(controller_path).read_text()).get("species", "drosophila")
    a = analysis.analysis(species)
    reference = controller_reference(controller)          # the file's own, as verify takes it
    bound = controller.certificate.get("disturbance_bound") or analysis.disturbance_bound(species)
    data = Path(a.fmu).read_bytes()
    ctx = Context(controller.to_dict(), data, hashlib.sha256(data).hexdigest()[:16], a.species, reference,
                  {k: float(v) for k, v in bound.items()}, int(wingbeats), label=Path(controller_path).stem,
                  settle_wingbeats=int(settle_wingbeats))
    if ctx.settle_wingbeats < 0:
        raise ValueError(f"settle_wingbeats must be >= 0, got {settle_wingbeats}")
    return controller, a.species, ctx


def connect(scheduler: str | None = None, workers: int | None = None):
    """(Dask Client, LocalCluster or None).  Without an address, a local cluster of one worker
    process per core (or ``workers``), single-threaded, connected to by its address like any
    other cluster."""
    from dask.distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler), None
    import logging
    # CRITICAL: a worker whose heartbeat races the scheduler's shutdown logs a CommClosedError
    # traceback at ERROR; a task's own failure still reaches us as the future's exception
    cluster = LocalCluster(n_workers=int(workers or os.cpu_count() or 1), threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    return Client(cluster.scheduler_address), cluster


def batches(samples: list, n_workers: int, per_task: int | None = None) -> list[list]:
    """Samples in consecutive groups, a few tasks per worker (so a slow task does not leave a
    worker idle at the end) and at least one sample's scenarios per task."""
    if per_task is None:
        per_task = max(1, min(8, math.ceil(len(samples) / (4 * max(1, n_workers)))))
    return [samples[i:i + per_task] for i in range(0, len(samples), per_task)]


def run_plan(ctx: Context, plan: list[PlantSample], scenarios: list[Scenario], *, client=None,
             per_task: int | None = None, progress: bool = True):
    """Run the plan on a Dask client (the rows sorted by sample and scenario), or in this
    process without one.  Returns (rows, wall seconds, workers)."""
    started = _time.perf_counter()
    if client is None:
        rows = run_batch(ctx, plan, scenarios)
        return rows, _time.perf_counter() - started, 1
    from dask.distributed import as_completed
    n_workers = max(1, len(client.scheduler_info(n_workers=-1).get("workers", {})))
    # a key of its own (hash=False): with the content hash a second call on the same context would
    # share the first one's key, and the first future's release would drop the data under it
    ctx_future = client.scatter(ctx, broadcast=True, hash=False)
    groups = batches(plan, n_workers, per_task)
    futures = [client.submit(run_batch, ctx_future, g, scenarios, pure=False) for g in groups]
    rows = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(plan) * len(scenarios), unit="run", desc="campaign", dynamic_ncols=True)
    try:
        for fut in as_completed(futures):
            part = fut.result()
            rows.extend(part)
            if bar is not None:
                bar.update(len(part))
    finally:
        if bar is not None:
            bar.close()
    order = {s.name: j for j, s in enumerate(scenarios)}
    rows.sort(key=lambda r: (r["sample"], order[r["scenario"]]))
    return rows, _time.perf_counter() - started, n_workers


def run_campaign(controller_path: str | Path, *, species: str | Path | None = None, samples: int = 20,
                 seed: int = 0, scenarios=None, scheduler: str | None = None, workers: int | None = None,
                 wingbeats: int = DEFAULT_WINGBEATS, per_task: int | None = None, progress: bool = True,
                 client=None, sampling_phase: tuple[float, float] | None = None,
                 delay_range: tuple[float, float] | None = None,
                 settle_wingbeats: int = SETTLE_WINGBEATS) -> CampaignResult:
    """The campaign of one controller file: ``samples`` plants drawn with ``seed``, every
    selected scenario on each, on Dask (``client``, else the cluster at ``scheduler``, else a
    local cluster of ``workers`` processes)."""
    import pandas as pd
    controller, sp, ctx = prepare(controller_path, species, wingbeats, settle_wingbeats)
    chosen = select_scenarios(scenarios)
    phase = SAMPLING_PHASE
    if sampling_phase is not None:
        lo, hi = (float(x) for x in sampling_phase)
        if not 0.0 <= lo < hi <= 1.0:
            raise ValueError(f"sampling_phase: need 0 <= low < high <= 1 (fractions of the period), got {lo}, {hi}")
        phase = dataclasses.replace(SAMPLING_PHASE, low=lo, high=hi, nominal=lo,
                                    reason=f"restricted to [{lo:g}, {hi:g}] of the period by the caller")
    if delay_range is not None:
        lo, hi = (float(x) for x in delay_range)
        if not 0.0 <= lo < hi:
            raise ValueError(f"delay_range: need 0 <= low < high [s], got {lo}, {hi}")
        sp = dataclasses.replace(sp, uncertainty={**sp.uncertainty, "sensing_delay": Uncertainty(
            "sensing_delay", lo, lo, hi, "uniform", None, "s", f"restricted to [{lo:g}, {hi:g}] s by the caller")})
    plan = draw_samples(sp, samples, seed, controller.delay, phase)
    own = None
    if client is None:
        client, own = connect(scheduler, workers)
        close = True
    else:
        close = False
    try:
        address = client.scheduler.address
        rows, wall, n_workers = run_plan(ctx, plan, chosen, client=client, per_task=per_task, progress=progress)
    finally:
        if close:
            client.close()
            if own is not None:
                own.close()
    table = pd.DataFrame(rows)
    compute = float(table["run_seconds"].sum())
    table = table.drop(columns=["run_seconds", "run_cpu_seconds"])      # timings differ run to run
    return CampaignResult(table, summarize(table), int(seed), n_workers, wall, compute, address)


def run_campaigns(controller_paths, **kwargs) -> CampaignResult:
    """Several controller files on the same plants (same species, seed and samples), on one
    cluster: the tables concatenated, one summary per design."""
    import pandas as pd
    paths = list(controller_paths)
    client = kwargs.pop("client", None)
    scheduler, workers = kwargs.pop("scheduler", None), kwargs.pop("workers", None)
    ours = client is None
    cluster = None
    if ours:
        client, cluster = connect(scheduler, workers)
    try:
        results = [run_campaign(p, client=client, **kwargs) for p in paths]
    finally:
        if ours:
            client.close()
            if cluster is not None:
                cluster.close()
    table = pd.concat([r.table for r in results], ignore_index=True)
    return CampaignResult(table, summarize(table), results[0].seed, results[0].workers,
                          sum(r.wall_seconds for r in results), sum(r.compute_seconds for r in results),
                          results[0].scheduler)


# -- summary -----------------------------------------------------------------------------------

def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95% for the default z)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _rate(frame) -> dict:
    n, k = int(len(frame)), int(frame["recovered"].sum())
    lo, hi = wilson_interval(k, n)
    settle = frame.loc[frame["recovered"], "settle_time_s"].to_numpy(float)
    pct = {f"p{q}": (float(np.percentile(settle, q)) if settle.size else None) for q in (50, 90, 95)}
    att = frame["attitude_settle_time_s"].to_numpy(float)
    att = att[np.isfinite(att)]
    return {"runs": n, "recovered": k, "success_rate": k / n if n else 0.0, "wilson95": [lo, hi],
            "tumbled": int(frame["tumbled"].sum()), "held": int(frame["held"].sum()),
            # not flown: the plant's own hover (the trim scenario) was lost, so there was nothing to start from
            "not_flown": int((~frame["flown"].astype(bool)).sum()) if "flown" in frame else 0,
            "settle_time_s": {**pct, "max": float(settle.max()) if settle.size else None},
            "attitude_recovered": int(att.size),
            "attitude_settle_time_s": {f"p{q}": (float(np.percentile(att, q)) if att.size else None) for q in (50, 90)}}


# the scenario groups as the summaries name them: first those scaled to what the designs are made for
GROUPS = {"trim": "the hover from the trim commands", "perturbation": "initial perturbations",
          "unsteady": "the unsteady terms on",
          "bound": "disturbances at the bound", "disturbance": "disturbances as fractions of the weight"}


def summarize(table) -> dict:
    """Success rate (Wilson 95% interval) and recovery-time percentiles of the recovered runs,
    per design, per design and scenario, per design and scenario group (``GROUPS``: the
    perturbations, the unsteady terms, the disturbances at the bound, and those given as
    fractions of the weight, which are not scaled to the bound), and over everything."""
    out = {"overall": _rate(table), "designs": {}}
    for design, frame in table.groupby("design", sort=True):
        out["designs"][design] = {"overall": _rate(frame),
                                  "scenarios": {s: _rate(f) for s, f in frame.groupby("scenario", sort=False)},
                                  "groups": {g: _rate(frame[frame["group"] == g]) for g in GROUPS
                                             if (frame["group"] == g).any()}}
    return out


def uncertain_columns(table) -> list[str]:
    """The columns of the table that were drawn per sample."""
    cols = [c for c in table.columns if c.startswith("p_")] + ["delay_s", "sampling_phase"]
    return [c for c in cols if c in table.columns and table[c].nunique() > 1]


def summary_markdown(result: CampaignResult, plots: dict | None = None) -> str:
    """The summary as Markdown (for the report of ``hoverfmu demo``): the success rate with its
    Wilson interval and the recovery-time percentiles per design and scenario."""
    def ms(x):
        return "–" if x is None or not math.isfinite(x) else f"{x * 1e3:.0f}"
    s = result.summary
    n_samples = result.table["sample"].nunique()
    lines = [f"Monte Carlo campaign: {n_samples} plants drawn from the declared uncertainty (seed {result.seed}), "
             f"{len(result.table)} closed-loop runs on the flapping FMU, {result.workers} Dask worker(s), "
             f"{result.wall_seconds:.1f} s. Recovered = `design.recovery.assess` (angles within 2 deg, "
             "velocities within 0.02 m/s, staying there, no tumble). Sampled, not proved.", "",
             "| design | scenario | recovered | rate | Wilson 95% | settle p50 [ms] | p90 | p95 | tumbled "
             "| not flown (no hover) | attitude back | attitude p50 [ms] | p90 |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for design, d in s["designs"].items():
        for name, r in [*d["scenarios"].items(), ("**all**", d["overall"])]:
            st, at = r["settle_time_s"], r["attitude_settle_time_s"]
            lines.append(f"| {design} | {name} | {r['recovered']}/{r['runs']} | {r['success_rate']:.0%} | "
                         f"{r['wilson95'][0]:.0%}–{r['wilson95'][1]:.0%} | {ms(st['p50'])} | {ms(st['p90'])} | "
                         f"{ms(st['p95'])} | {r['tumbled']} | {r['not_flown']} | {r['attitude_recovered']}/{r['runs']} | "
                         f"{ms(at['p50'])} | {ms(at['p90'])} |")
    lines += ["", "By scenario group (the disturbances as fractions of the weight are not scaled to the bound "
              "the designs are made for):", "", "| design | " + " | ".join(GROUPS.values()) + " |",
              "|---" * (len(GROUPS) + 1) + "|"]
    for design, d in s["designs"].items():
        cells = [d["groups"].get(g) for g in GROUPS]
        lines.append(f"| {design} | " + " | ".join("–" if r is None else f"{r['recovered']}/{r['runs']} ({r['tumbled']} "
                                                   "tumbled)" for r in cells) + " |")
    lines += ["", "Not flown: the plant's own hover (hover_from_trim, flown from the trim commands first) was lost, "
              "so its other scenarios had nothing to start from; they count as not recovered.",
              "", "Attitude back: the three angles alone within 2 deg and staying (velocities not asked), the "
              "measure of the flies' times: roll up to 100 deg in 30 +- 7 ms (Beatus et al. 2015), pitch up to "
              "40 deg in 29 +- 8 ms (Whitehead et al. 2015)."]
    for title, path in (plots or {}).items():
        lines += ["", f"![{title}]({Path(path).name})"]
    return "\n".join(lines) + "\n"


def plot_recovery_times(table, path: str | Path) -> Path:
    """Recovery-time distributions (recovered runs of the perturbation scenarios) per design."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    frame = table[table["group"].isin(["perturbation", "unsteady"]) & table["recovered"]]
    scenarios = list(dict.fromkeys(frame["scenario"]))
    fig, ax = plt.subplots(figsize=(max(6, 0.9 * len(scenarios) * max(1, table["design"].nunique())), 4))
    designs = sorted(table["design"].unique())
    width = 0.8 / max(1, len(designs))
    for i, design in enumerate(designs):
        data = [frame[(frame["design"] == design) & (frame["scenario"] == s)]["settle_time_s"].to_numpy() * 1e3
                for s in scenarios]
        pos = [j + (i - (len(designs) - 1) / 2) * width for j in range(len(scenarios))]
        keep = [(p, d) for p, d in zip(pos, data) if d.size]
        if keep:
            bp = ax.boxplot([d for _, d in keep], positions=[p for p, _ in keep], widths=width * 0.9,
                            patch_artist=True, manage_ticks=False)
            for patch in bp["boxes"]:
                patch.set_facecolor(f"C{i}")
            ax.plot([], [], color=f"C{i}", lw=6, label=design)
    ax.set_xticks(range(len(scenarios)), scenarios, rotation=30, ha="right")
    ax.set_ylabel("recovery time [ms] (recovered runs)")
    if not len(frame):
        ax.text(0.5, 0.5, "no run recovered", transform=ax.transAxes, ha="center")
    else:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_failure_rates(table, path: str | Path, bins: int = 5) -> Path:
    """Failure rate against each drawn parameter (runs binned at the parameter's quantiles)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cols = uncertain_columns(table)
    n = max(1, len(cols))
    ncol = min(4, n)
    nrow = math.ceil(n / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.4 * nrow), squeeze=False)
    for ax, col in zip(axes.flat, cols):
        for i, design in enumerate(sorted(table["design"].unique())):
            f = table[table["design"] == design]
            edges = np.unique(np.quantile(f[col], np.linspace(0, 1, bins + 1)))
            if edges.size < 2:
                continue
            idx = np.clip(np.searchsorted(edges, f[col], side="right") - 1, 0, edges.size - 2)
            centres, rates = [], []
            for b in range(edges.size - 1):
                sel = idx == b
                if sel.any():
                    centres.append(f[col][sel].mean())
                    rates.append(1.0 - f["recovered"][sel].mean())
            ax.plot(centres, rates, "o-", color=f"C{i}", label=design, ms=3)
        ax.set_title(col.removeprefix("p_"), fontsize=9)
        ax.set_ylim(-0.03, 1.03)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(cols):]:
        ax.axis("off")
    axes[0][0].set_ylabel("failure rate")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def write_outputs(result: CampaignResult, out_dir: str | Path) -> dict[str, Path]:
    """campaign.parquet (one row per run), summary.json, summary.md and the two plots."""
    import json
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"table": out / "campaign.parquet", "summary": out / "summary.json", "markdown": out / "summary.md"}
    result.table.to_parquet(paths["table"], index=False)
    plots = {"recovery times": plot_recovery_times(result.table, out / "recovery_times.png")}
    if uncertain_columns(result.table):
        plots["failure rate against each uncertain parameter"] = plot_failure_rates(result.table, out / "failure_rates.png")
    paths.update({k: v for k, v in plots.items()})
    meta = {"seed": result.seed, "workers": result.workers, "wall_seconds": result.wall_seconds,
            "compute_seconds": result.compute_seconds, "scheduler": result.scheduler, **result.summary}
    paths["summary"].write_text(json.dumps(meta, indent=2, default=float))
    paths["markdown"].write_text(summary_markdown(result, plots))
    return paths


def demo_section(controller_paths, out_dir: str | Path, *, samples: int = 8, seed: int = 0,
                 wingbeats: int = DEFAULT_WINGBEATS, workers: int | None = None, scenarios=None, progress: bool = False,
                 client=None) -> str:
    """For ``hoverfmu demo``: a small campaign of each controller file on the same plants, its
    outputs written under out_dir, and the Markdown of its summary with the plots (paths
    relative to out_dir's parent, where the report is)."""
    result = run_campaigns(controller_paths, samples=samples, seed=seed, wingbeats=wingbeats, workers=workers,
                           scenarios=scenarios, progress=progress, client=client)
    out = Path(out_dir)
    paths = write_outputs(result, out)
    plots = {k: Path(out.name) / Path(v).name for k, v in paths.items() if str(v).endswith(".png")}
    text = summary_markdown(result)
    for title, rel in plots.items():
        text += f"\n![{title}]({rel})\n"
    return text
