"""The robust design over a polytope of one-wingbeat maps at the vertices of the declared box and
at several delays (pyfmu.polytope, design.robust_maps), against an independent oracle: the map
at a vertex built here from the FMU (pyfmu.sampled directly, the vertex's inertias computed
here from the species), the closed loop of the delivered controller file assembled here in SI
from the map and the controller's own law (its linear form), and the Lyapunov inequality
A^T P A < rho^2 P checked with the certificate's P at each vertex (a P per vertex map: the
default, parameter-dependent Lyapunov function), and at convex combinations of the independently
built closed loops with P(a)^-1 = sum a_j P_j^-1.  A design that ignores the delay range fails
that check at the long delay.  Few vertices (one parameter, two delays) keep it short."""
import math

import numpy as np
import pytest

from design.mixer import VIRTUAL, mixer_matrix
from design.plant import DiscretePlant
from design.robust_maps import padded_model, robust_polytope
from design.scaled import scaled_discrete_model
from design.verify import controller_reference, simulate_closed_loop
from pyfmu import analysis, sampled
from pyfmu.polytope import _weights, delay_nodes, map_family

PARAMETER = "inertia_roll"        # the parameter that moves Drosophila's map most (measured)
# One Lyapunov function over the roll inertia's declared range and the 5-12 ms delays holds only a
# slow decay with the commands within their ranges (the lateral block is infeasible at 1/s).  The
# tests take the delays 5-9 ms (one layout, two whole periods: the check at the long delay is
# then a Lyapunov inequality on the same state, not a missing command) at a fixed rate, no bisection.
RATE = 2.0
DELAYS = (5e-3, 9e-3)


@pytest.fixture(scope="module")
def family():
    return map_family("drosophila", dominant=1, include=(PARAMETER,), remainder_samples=1, delay_spacing=1.0,
                      delay_range=DELAYS)


def _design(fam, vertices, rate=None, lyapunov="vertex"):
    return robust_polytope([v.plant for v in vertices], nominal=fam.nominal.plant,
                           remainder=[(r.plant, r.weights) for r in fam.remainder] if vertices is fam.vertices else (),
                           decay_rate=rate, input_limits=True, labels=[v.label for v in vertices],
                           family_info=fam.summary(), lyapunov=lyapunov)


@pytest.fixture(scope="module")
def controller(family):
    return _design(family, family.vertices, RATE)


@pytest.fixture(scope="module")
def short_delay_controller(family):
    """The same design at the same decay rate with only the nominal delay's vertices: it
    ignores the delay range.  With one common Lyapunov function, whose P the check at the long
    delay can use (a map that is not a vertex has no P of its own)."""
    return _design(family, [v for v in family.vertices if v.delay == family.nominal.delay], RATE, "common")


def vertex_plant(values: dict, delay: float, phase: float = 0.0) -> DiscretePlant:
    """The one-wingbeat map of the FMU with the named species values, built here: the inertia
    tensor in the stroke-plane frame written out from the principal inertias and the body angle
    (sampled at ``phase``, a fraction of the wingbeat)."""
    a = analysis.analysis("drosophila")
    sp = a.species
    v = {**sp.values, **values}
    c, s = math.cos(v["body_angle"]), math.sin(v["body_angle"])
    params = {"Ixx": v["inertia_roll"] * c * c + v["inertia_yaw"] * s * s, "Iyy": v["inertia_pitch"],
              "Izz": v["inertia_roll"] * s * s + v["inertia_yaw"] * c * c,
              "Ixz": s * c * (v["inertia_roll"] - v["inertia_yaw"])}
    tr = sampled.sampled_trim(a.fmu, a.trim.inputs, sp.wing_length, parameters=params)
    lm = sampled.sampled_linear_model(a.fmu, tr, sp.wing_length, sp.mass, sp.gravity, None, delay, parameters=params,
                                      phase=phase)
    return DiscretePlant.from_dict(lm.to_dict())


def closed_loop(controller, plant: DiscretePlant) -> tuple[np.ndarray, list[str]]:
    """The closed loop on (x, f_v, c_H, ..., c_1) in SI: x the body states, f_v = M^+ f the FMU's
    filter states in virtual controls, c_i = v[k-i]; H the longer of the plant's whole periods of
    delay and the controller's command memory (its internal states, which must be a shift
    register of its own commands: checked)."""
    T, n, m = plant.sample_time, len(plant.states), len(VIRTUAL)
    l = math.ceil(plant.delay / T - 1e-12)
    split = T - (l * T - plant.delay)
    assert plant.split == pytest.approx(split if l else 0.0, abs=1e-12)
    A_w, B_w, C_w, D_w = controller.linear_form()
    Lc = controller.n_internal // m
    shift = np.zeros((Lc * m, Lc * m))
    for i in range(Lc - 1):
        shift[i * m:(i + 1) * m, (i + 1) * m:(i + 2) * m] = np.eye(m)
    assert np.allclose(controller.F_internal, shift) and np.allclose(controller.G_internal[-m:], np.eye(m))
    H = max(l, Lc)
    M = mixer_matrix(plant.inputs)
    Mp = np.linalg.pinv(M)
    N = n + m + H * m
    A = np.zeros((N, N))

    def c(i):                       # columns of c_i, i = 1..H
        return slice(n + m + (H - i) * m, n + m + (H - i + 1) * m)
    v_row = np.zeros((m, N))        # v[k] = C_w w + D_w x, w = (c_Lc, ..., c_1)
    v_row[:, :n] = D_w
    for i in range(1, Lc + 1):
        v_row[:, c(i)] = C_w[:, (Lc - i) * m:(Lc - i + 1) * m]

    def command(i):                 # the row block giving c_i (c_0 = v[k])
        if i == 0:
            return v_row
        r = np.zeros((m, N))
        r[:, c(i)] = np.eye(m)
        return r
    a, b = command(l), command(l - 1) if l else command(0)
    A[:n, :n] = plant.Phi
    A[:n, n:n + m] = plant.Phi_lag @ M
    A[:n] += (plant.Gamma_first @ M @ a if l else 0) + plant.Gamma_second @ M @ b
    A[n:n + m, n:n + m] = Mp @ plant.Lag @ M
    A[n:n + m] += Mp @ ((plant.Lag_first @ M @ a if l else 0) + plant.Lag_second @ M @ b)
    for i in range(H, 1, -1):
        A[c(i)] = command(i - 1)
    if H:
        A[c(1)] = v_row
    names = [*plant.states, *(f"lag_{v}" for v in VIRTUAL), *(f"{v}[k-{i}]" for i in range(H, 0, -1) for v in VIRTUAL)]
    return A, names


def certificate_P(controller, weights: dict | None = None) -> np.ndarray:
    """The certificate's P on its own state: the common one, or for a P per vertex map the P(a)
    of the convex combination weights {vertex label: a_j}, P(a)^-1 = sum a_j P_j^-1."""
    cert = controller.certificate
    if "lyapunov_matrix" in cert:
        return np.array(cert["lyapunov_matrix"])
    P = {label: np.array(M) for label, M in zip(cert["lyapunov_points"], cert["lyapunov_matrices"])}
    return np.linalg.inv(sum(a * np.linalg.inv(P[label]) for label, a in weights.items()))


def lyapunov_check(controller, plant, weights: dict | None = None, A=None) -> tuple[float, float]:
    """(least eigenvalue of rho^2 P - A^T P A, spectral radius / rho) on the closed loop (of the
    plant, unless A is given), P the certificate's (``certificate_P``), put on the closed loop's
    state by name (a state it does not name counts zero: V does not see it)."""
    cert = controller.certificate
    rho = cert["required_radius"]
    A_plant, names = closed_loop(controller, plant)
    A = A_plant if A is None else A
    P_cert, where = certificate_P(controller, weights), {s: i for i, s in enumerate(cert["lyapunov_state"])}
    P = np.zeros((len(names), len(names)))
    idx = [(i, where[s]) for i, s in enumerate(names) if s in where]
    rows, cols = zip(*idx)
    P[np.ix_(rows, rows)] = P_cert[np.ix_(cols, cols)]
    S = np.sqrt(np.maximum(np.abs(np.diag(P)), 1e-300))       # scale for a meaningful eigenvalue
    D = np.diag(1 / S)
    Q = D @ (rho ** 2 * P - A.T @ P @ A) @ D
    return float(np.linalg.eigvalsh(0.5 * (Q + Q.T)).min()), float(np.max(np.abs(np.linalg.eigvals(A)))) / rho


def test_delay_nodes_and_weights_by_hand():
    T = 1 / 218.0
    nodes = delay_nodes(5e-3, 12e-3, T)
    assert nodes[0] == 5e-3 and nodes[-1] == 12e-3 and 2 * T in nodes
    assert max(np.diff(nodes)) <= 0.5 * T + 1e-15
    assert delay_nodes(5e-3, 12e-3, T, 1.0) == [5e-3, 2 * T, 12e-3]
    box, nominal = {"a": (1.0, 3.0)}, {"a": 2.0}
    # a = 1.5 is a quarter of the way: weights 3/4 low, 1/4 high; delay midway between nodes 0, 1
    w = _weights(["a"], box, nominal, [0.0, 1.0], {"a": 1.5}, False, 0.5)
    assert w == pytest.approx({0: 0.375, 1: 0.375, 2: 0.125, 3: 0.125})
    assert _weights(["a"], box, nominal, [0.0, 1.0], {"a": 3.0}, False, 1.0) == pytest.approx({3: 1.0})


def test_padded_model_matches_the_delayed_layout(family):
    """At its own delay layout the padded model is design.scaled's (design.discrete.delayed_layout)."""
    from design.lqr import bryson_weights
    p = family.nominal.plant
    xs, vs = bryson_weights(p.states, VIRTUAL)
    F, G = padded_model(p, p.whole_periods, xs, vs)
    sm = scaled_discrete_model(p, p.sample_time, p.delay, xs, vs)
    assert np.allclose(F, sm.F, rtol=0, atol=1e-12 * np.abs(sm.F).max())
    assert np.allclose(G, sm.G, rtol=0, atol=1e-12 * np.abs(sm.G).max())


def test_padded_model_of_a_shorter_delay(family):
    """Padded to one more period than its delay takes, the oldest command acts on nothing and is
    shifted out; the rest is the plant's own layout."""
    from design.lqr import bryson_weights
    p = family.nominal.plant
    xs, vs = bryson_weights(p.states, VIRTUAL)
    l, m, n = p.whole_periods, len(VIRTUAL), len(p.states) + len(VIRTUAL)
    F1, G1 = padded_model(p, l, xs, vs)
    F2, G2 = padded_model(p, l + 1, xs, vs)
    assert not np.any(F2[:, n:n + m])                     # c_(l+1) is read by nothing
    assert np.array_equal(F2[n:n + m, n + m:n + 2 * m], np.eye(m))   # it was c_l one period before
    keep = [j for j in range(F2.shape[0]) if not n <= j < n + m]
    assert np.array_equal(F2[np.ix_(keep, keep)], F1) and np.array_equal(G2[keep], G1)


def test_certificate_holds_at_every_vertex_built_independently(family, controller):
    """Each vertex of the family (inertia_roll at both ends x the two delays) built again here
    from the FMU satisfies the Lyapunov inequality with the certificate's P at the decay rate."""
    cert = controller.certificate
    assert cert["vertices"] == 4 and cert["lmi_min_eigenvalue"] > 0
    assert sorted(set(cert["vertex_delays_s"])) == pytest.approx(list(DELAYS)) == family.delays
    unc = analysis.analysis("drosophila").species.uncertainty[PARAMETER]
    lo, hi = unc.low, unc.high
    seen = set()
    for v in family.vertices:
        value = v.values[PARAMETER]
        assert value in (lo, hi)
        seen.add((value, v.delay))
        least, radius = lyapunov_check(controller, vertex_plant({PARAMETER: value}, v.delay), {v.label: 1.0})
        assert least > 0 and radius < 1, (v.label, least, radius)
    assert len(seen) == 4
    assert controller.n_internal == 2 * len(VIRTUAL)


def test_certificate_holds_on_the_hull_of_the_vertices_built_independently(family, controller):
    """The parameter-dependent Lyapunov function: at convex combinations a of the four vertices'
    closed loops (built here from the FMU; one delay layout, so they live on one state and the
    closed loop is affine in the map), rho^2 P(a) - A(a)^T P(a) A(a) > 0 with P(a)^-1 =
    sum a_j P_j^-1, the P_j the certificate's."""
    assert controller.certificate["lyapunov"] == "vertex"
    loops = {v.label: closed_loop(controller, vertex_plant({PARAMETER: v.values[PARAMETER]}, v.delay))[0]
             for v in family.vertices}
    plant = vertex_plant({}, family.nominal.delay)
    rng = np.random.default_rng(5)
    for a in [np.full(4, 0.25), *rng.dirichlet(np.ones(4), 12), *np.eye(4)[:, ::-1] * 0.9 + 0.025]:
        weights = dict(zip(loops, a))
        A = sum(w * loops[label] for label, w in weights.items())
        least, radius = lyapunov_check(controller, plant, weights, A)
        assert least > 0 and radius < 1, (a, least, radius)


def test_the_remainder_ball_needs_one_common_lyapunov_function(family):
    """Petersen's lemma is written for one X: the ball with a P per map is refused up front,
    naming the option to use."""
    from design.lqr import DesignError
    with pytest.raises(DesignError, match="remainder_as='ball'.*lyapunov='common'"):
        robust_polytope([v.plant for v in family.vertices], nominal=family.nominal.plant, remainder_as="ball")


def test_a_rate_no_gain_holds_is_refused_naming_the_block_and_the_maps(family):
    """A decay of 500/s (V shrinking to a hundredth every wingbeat at every vertex map at once, the
    commands within their ranges on ellipsoids that hold 20 deg: no gain does) is refused with a
    DesignError that names the block and every vertex map, so a species whose family cannot be
    held says which maps (the demo puts the message in its report)."""
    from design.lqr import DesignError
    with pytest.raises(DesignError) as info:
        robust_polytope([v.plant for v in family.vertices], nominal=family.nominal.plant, decay_rate=500.0,
                        labels=[v.label for v in family.vertices])
    text = str(info.value)
    assert "cannot be held" in text and "block (" in text
    assert all(v.label in text for v in family.vertices)


def test_contraction_by_hand():
    """|X^-1/2 A X^1/2|: A = [[0, c], [0, 0]] in X = diag(1, s^2) shrinks V by c s per period,
    whatever X is for A = a I."""
    from design.robust_maps import contraction
    assert contraction(np.array([[0.0, 0.6], [0.0, 0.0]]), np.diag([1.0, 0.25])) == pytest.approx(0.3, rel=1e-12)
    X = np.array([[2.0, 0.3], [0.3, 0.5]])
    assert contraction(0.7 * np.eye(2), X) == pytest.approx(0.7, rel=1e-12)


def test_a_design_that_ignores_the_delay_range_fails_at_the_long_delay(family, short_delay_controller):
    """Designed at 5 ms alone, the certificate holds at 5 ms and fails at 9 ms (the test can fail)."""
    value = analysis.analysis("drosophila").species.uncertainty[PARAMETER].high
    least, radius = lyapunov_check(short_delay_controller, vertex_plant({PARAMETER: value}, 5e-3))
    assert least > 0 and radius < 1
    least, radius = lyapunov_check(short_delay_controller, vertex_plant({PARAMETER: value}, DELAYS[1]))
    assert least < 0


def test_undisturbed_hover_stays_on_the_orbit(controller):
    """Flown on the FMU from its own reference, no perturbation: |w| below 1e-4 m/s after 40 wingbeats."""
    a = analysis.analysis("drosophila")
    run = simulate_closed_loop(controller, a.fmu, controller_reference(controller), {}, wingbeats=40)
    assert abs(run.states["w"][-1]) < 1e-4
    assert max(abs(run.states[s][-1]) for s in ("u", "v")) < 1e-4


def test_cli_design_robust_on_the_maps(monkeypatch, capsys, family, controller):
    """`hoverfmu design robust` designs on the maps by default: the options reach map_family and
    robust_polytope (stand-ins returning the family and controller above, no second synthesis),
    and the output says what is proved, what is measured and what is only sampled."""
    import design.robust_maps
    import pyfmu.polytope
    from pyfmu.cli import main
    seen = {}

    def fake_family(species, **kwargs):
        seen["family"] = kwargs
        return family

    def fake_design(vertices, **kwargs):
        seen["design"] = (len(vertices), kwargs)
        return controller
    monkeypatch.setattr(pyfmu.polytope, "map_family", fake_family)
    monkeypatch.setattr(design.robust_maps, "robust_polytope", fake_design)
    assert main(["design", "robust", "--dominant", "2", "--delay-range", "0.005", "0.009",
                 "--decay-rate", "2", "--remainder-samples", "3"]) == 0
    text = capsys.readouterr().out
    assert seen["family"]["dominant"] == 2 and seen["family"]["delay_range"] == [0.005, 0.009]
    assert seen["family"]["remainder_samples"] == 3 and seen["family"]["nominal_delay"] == 5e-3
    assert seen["design"][0] == len(family.vertices) and seen["design"][1]["decay_rate"] == 2.0
    assert seen["design"][1]["input_limits"] is True and seen["design"][1]["lyapunov"] == "vertex"
    assert "# PROVED" in text and "# MEASURED, not proved" in text and "# SAMPLED only" in text
    assert PARAMETER in text


@pytest.mark.parametrize("argv, option", [(["design", "robust", "--model", "averaged", "--dominant", "2"], "--dominant"),
                                          # (lqr takes --delay-range: one gain over the delays, design.lqr_delays)
                                          (["design", "lmi", "--delay-range", "0.005", "0.009"], "--delay-range"),
                                          (["design", "robust", "--model", "averaged", "--no-input-limits"],
                                           "--no-input-limits")])
def test_cli_maps_options_without_the_maps_design_are_refused(argv, option, capsys):
    """The maps design's options are not silently ignored by the averaged robust design or
    another method: exit 2, a line naming the option and how to ask for the maps."""
    from pyfmu.cli import main
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{option}: options of the robust design on the maps" in err and "--model sampled" in err
    assert "Traceback" not in err


def test_a_plant_has_an_ellipsoid_of_its_own_exactly_below_its_spectral_radius():
    """Lyapunov's theorem as the oracle: A X A^T < rho^2 X has a solution X > 0 iff the spectral
    radius of A is below rho.  A has radius 0.9 (its eigenvalues set by hand) and is far from
    normal, so the identity is no ellipsoid for it at 0.95."""
    from design.robust_maps import contraction, plant_ellipsoid
    rng = np.random.default_rng(3)
    T = rng.normal(size=(4, 4))
    A = T @ np.diag([0.9, -0.7, 0.5, 0.2]) @ np.linalg.inv(T)
    K = np.zeros((1, 4))
    assert contraction(A, np.eye(4)) > 0.95
    X = plant_ellipsoid(A, K, 0.95, [], input_limits=False)
    assert X is not None and np.all(np.linalg.eigvalsh(X) > 0)
    assert contraction(A, X) < 0.95
    assert plant_ellipsoid(A, K, 0.88, [], input_limits=False) is None


def test_a_plant_ellipsoid_holds_the_perturbation_within_the_input_limit_or_there_is_none():
    """On paper: the ellipsoid must contain z = (1, 0), so X_11 >= 1, and hold the command k x_1
    within 1, so k^2 X_11 <= 1: there is one for |k| < 1 and none for |k| > 1 (A = 0.5 I
    contracts in any ellipsoid at rho 0.9)."""
    from design.robust_maps import plant_ellipsoid
    A, z = 0.5 * np.eye(2), np.array([1.0, 0.0])
    X = plant_ellipsoid(A, np.array([[0.9, 0.0]]), 0.9, [z], input_limits=True)
    assert X is not None
    assert z @ np.linalg.solve(X, z) <= 1 + 1e-6 and 0.81 * X[0, 0] <= 1 + 1e-6
    assert plant_ellipsoid(A, np.array([[1.1, 0.0]]), 0.9, [z], input_limits=True) is None
    assert plant_ellipsoid(A, np.array([[1.1, 0.0]]), 0.9, [z], input_limits=False) is not None


def test_the_remainder_plants_each_have_an_ellipsoid_at_the_rate(controller, family):
    """The certificate's remainder plants (here the roll inertia's ends, the drawn plant and the
    nominal plant at other sampling phases) are checked on the full model in
    their own ellipsoids: the contraction below the required radius, none left without one."""
    cert = controller.certificate
    assert cert["remainder_plants"] == len(family.remainder) >= 1
    assert cert["remainder_max_contraction"] < cert["required_radius"]
    assert cert["decay_rates_refused"] == [] and cert["decay_rate_searched"] is False
    # independently: a Lyapunov ellipsoid at rho exists only below the spectral radius rho, so the
    # closed loop of the delivered file on each remainder map, assembled here in SI, is below it
    for r in family.remainder:
        A, _ = closed_loop(controller, r.plant)
        assert np.max(np.abs(np.linalg.eigvals(A))) < cert["required_radius"], r.label


def test_the_design_holds_the_nominal_plant_at_other_sampling_phases(controller, family):
    """The family carries the nominal plant at the default phases (pyfmu.polytope.DEFAULT_PHASES)
    as remainder plants; built here from the FMU at a quarter and half a wingbeat at both
    delays, the file's law closed around it (closed_loop, here) has a spectral radius below the
    certificate's rate (a plant with an ellipsoid of its own at rho must)."""
    from pyfmu.polytope import DEFAULT_PHASES
    cert = controller.certificate
    assert cert["family"]["sampling_phases"] == [0.0, *DEFAULT_PHASES]
    assert {(r.phase, r.delay) for r in family.remainder if r.label.startswith("phase ")} \
        == {(ph, d) for ph in DEFAULT_PHASES for d in DELAYS}
    for phase in (0.25, 0.5):
        for delay in DELAYS:
            A, _ = closed_loop(controller, vertex_plant({}, delay, phase))
            assert np.max(np.abs(np.linalg.eigvals(A))) < cert["required_radius"], (phase, delay)


# -- design.hull: the decay rate proved for a given law on the family's hull --------------------

def test_the_padded_closed_loop_has_the_independent_closed_loops_spectrum(family, controller):
    """design.hull's closed loop (the law's linear form on the padded map) and the closed loop
    assembled here in SI (closed_loop) and by the campaign (design.scaled's delayed layout) are
    three assemblies of one loop: the same spectral radius at every vertex and remainder plant."""
    from design.campaign import linear_radius
    from design.hull import padded_closed_loop
    from design.lqr import bryson_weights
    xs, vs = bryson_weights(family.nominal.plant.states, VIRTUAL)
    for p in [*(v.plant for v in family.vertices), *(r.plant for r in family.remainder)]:
        mine = np.max(np.abs(np.linalg.eigvals(padded_closed_loop(controller, p, 2, xs, vs))))
        here = np.max(np.abs(np.linalg.eigvals(closed_loop(controller, p)[0])))
        assert mine == pytest.approx(here, rel=1e-9) == pytest.approx(linear_radius(controller, p), rel=1e-9)


@pytest.fixture(scope="module")
def robust_hull(family, controller):
    from design.hull import on_family
    return on_family(controller, family)


def test_the_hull_analysis_proves_at_least_the_robust_designs_own_rate(controller, robust_hull):
    """The robust design's LMIs hold at RATE on these vertices with the gain it found; design.hull,
    given only the delivered file's law, must find Lyapunov functions at that rate too (up to its
    bisection's tolerance), and cannot prove more than the slowest vertex's own radius allows."""
    from design.hull import RATE_TOLERANCE
    h = robust_hull
    assert h.hull_decay_rate >= RATE - RATE_TOLERANCE * h.vertex_decay_rate
    assert h.hull_decay_rate <= h.vertex_decay_rate and h.lmi_min_eigenvalue > 0
    assert h.decay_rate == min(h.hull_decay_rate, h.remainder_decay_rate)
    assert h.remainder_decay_rate >= -math.log(controller.certificate["remainder_max_spectral_radius"]) / \
        controller.sample_time * (1 - 1e-9)


def test_one_vertex_alone_is_proved_at_its_own_spectral_radius(family, controller):
    """A hull of one map is that map: Lyapunov's theorem proves any rate below its radius's, so the
    bisection must end within its tolerance of the radius (campaign's linear_radius) and not above."""
    from design.campaign import linear_radius
    from design.hull import RATE_TOLERANCE, hull_decay_rate
    p = family.vertices[-1].plant
    own = -math.log(linear_radius(controller, p)) / p.sample_time
    h = hull_decay_rate(controller, [p])
    assert own * (1 - RATE_TOLERANCE) - 1e-9 <= h.hull_decay_rate <= own * (1 + 1e-9)



def test_cli_certify_proves_the_file_and_refuses_the_open_loop(monkeypatch, capsys, tmp_path, family, controller,
                                                                robust_hull):
    """`hoverfmu certify FILE ...` on the robust design's family (a stand-in returning the small
    family above): the delivered file read back from JSON gives the analysis above (exit 0; the
    JSON says so; the LMIs are not solved a second time: the file's law is checked equal to the
    fixture's first); the same file with every gain zeroed is the open loop, which the unstable
    hover makes unstable at every vertex: exit 1, named."""
    import dataclasses
    import json

    import design.hull
    from design.controller import dumps
    from design.hull import RATE_TOLERANCE
    from pyfmu.cli import main
    real = design.hull.on_family

    def on_family(c, fam):
        assert fam is family
        if np.array_equal(c.K, controller.K):
            return robust_hull
        return real(c, fam)
    monkeypatch.setattr(design.hull, "robust_family", lambda species: family)
    monkeypatch.setattr(design.hull, "on_family", on_family)
    good = tmp_path / "robust.json"
    good.write_text(dumps(controller.to_dict()))
    assert main(["certify", str(good), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    r = out["designs"]["robust"]
    assert out["vertices"] == [v.label for v in family.vertices] and r["vertices"] == len(family.vertices)
    assert r["hull_decay_rate"] >= RATE - RATE_TOLERANCE * r["vertex_decay_rate"]
    assert r["decay_rate"] == min(r["hull_decay_rate"], r["remainder_decay_rate"])
    open_loop = tmp_path / "open_loop.json"
    open_loop.write_text(dumps(dataclasses.replace(controller, K=np.zeros_like(controller.K)).to_dict()))
    assert main(["certify", str(open_loop)]) == 1
    captured = capsys.readouterr()
    assert "# PROVED" in captured.out and "open_loop" in captured.out
    assert "not proved stable on the family: open_loop" in captured.err


def test_certify_refuses_a_law_for_other_inputs_naming_them(family, controller):
    """A law made on the averaged model also commands the frequency, which the maps hold at trim:
    refused with a HullError naming the input and what fits (no silent reordering)."""
    import copy

    from design.hull import HullError, hull_decay_rate
    c = copy.copy(controller)
    c.inputs = ("frequency", *controller.inputs)
    with pytest.raises(HullError, match="it also commands frequency.*--model sampled"):
        hull_decay_rate(c, [family.vertices[0].plant])
