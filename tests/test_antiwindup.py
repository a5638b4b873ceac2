"""Anti-windup of the state-feedback laws (design.antiwindup): closed forms on a saturated scalar
loop, the command model holding what was applied, and the file field's round trip."""
import json

import numpy as np
import pytest

from design.antiwindup import anti_windup_matrix, integrator_rows, with_anti_windup
from design.controller import ControllerError, StateFeedback, load_controller
from design.mixer import clip

T = 1e-3
LIMIT = 0.1          # [rad] the one input's limits +-LIMIT
KX, KXI = 2.0, 50.0  # v = -KX e - KXI xi


def scalar_integrator_loop(anti_windup=None):
    """v = -KX e - KXI xi, xi+ = xi + T e: one state (theta), one virtual control and one input,
    mixer 1, the input clipped to +-LIMIT."""
    return StateFeedback(design="scalar", states=("theta",), virtual=("collective_offset",),
                         inputs=("stroke_offset_left",), mixer=np.array([[1.0]]), K=np.array([[KX, KXI]]),
                         F_internal=np.array([[1.0]]), G_internal=np.array([[0.0]]), H_internal=np.array([[T]]),
                         sample_time=T, delay=0.0, trim_inputs={"stroke_offset_left": 0.0, "frequency": 1 / T},
                         trim_states={}, input_limits={"stroke_offset_left": (-LIMIT, LIMIT)},
                         anti_windup=anti_windup)


def fly(ctrl, e, steps):
    """The loop of design.verify on a constant error e: (integrator, applied command) per step."""
    w = np.zeros(ctrl.n_internal)
    out = []
    for _ in range(steps):
        v, w_next = ctrl.command(np.array([e]), w)
        asked = ctrl.mixer @ v
        u, _ = clip(dict(zip(ctrl.inputs, asked)), ctrl.input_limits)
        u = np.array([u[i] for i in ctrl.inputs])
        w = ctrl.conditioned(w_next, asked, u)
        out.append((float(w[-1]), float(u[0])))
    return out


def test_saturated_integrator_stops_growing():
    """Constant error e = 0.5 rad: the command asks -KX e = -1 rad, beyond -LIMIT, at every step.
    Without anti-windup the integrator grows as k T e; with back-calculation (share 1, v_scale 1)
    xi+ = xi + T e - (u - u_asked) / KXI holds it after the first step at the closed form
    xi* = T e + (LIMIT - KX e) / KXI, where the command asks -LIMIT - KXI T e: clipped, as it must be."""
    e = 0.5
    plain = fly(scalar_integrator_loop(), e, 200)
    assert [x for x, _ in plain] == pytest.approx([(k + 1) * T * e for k in range(200)], rel=1e-12)
    ctrl = scalar_integrator_loop()
    with_anti_windup(ctrl, share=1.0, v_scale=[1.0])
    assert ctrl.anti_windup == pytest.approx(np.array([[-1.0 / KXI]]), rel=1e-12)
    held = fly(ctrl, e, 200)
    star = T * e + (LIMIT - KX * e) / KXI
    assert [x for x, _ in held] == pytest.approx([star] * 200, rel=1e-12)
    assert all(u == -LIMIT for _, u in held)
    # without it the integrator alone asks beyond the limit after 200 steps (it would hold the
    # command clipped long after the error is gone); with it the command asked sits just past the limit
    assert -KXI * plain[-1][0] < -LIMIT
    assert -KX * e - KXI * star == pytest.approx(-LIMIT - KXI * T * e, rel=1e-12)


def test_share_zero_leaves_the_integrator_alone():
    ctrl = scalar_integrator_loop()
    assert anti_windup_matrix(ctrl, share=0.0, v_scale=[1.0]) == pytest.approx(np.zeros((1, 1)))
    assert integrator_rows(ctrl).tolist() == [0]
    with pytest.raises(ValueError, match="share"):
        anti_windup_matrix(ctrl, share=1.5)


def test_command_model_holds_the_applied_command():
    """A law whose one internal state is the last command (w+ = v, a delay line): with the
    anti-windup the state after a clipped step is the clipped command itself, not the one asked."""
    ctrl = StateFeedback(design="delay line", states=("theta",), virtual=("collective_offset",),
                         inputs=("stroke_offset_left", "stroke_offset_right"), mixer=np.array([[1.0], [1.0]]),
                         K=np.array([[KX, 0.3]]), F_internal=np.array([[0.0]]), G_internal=np.array([[1.0]]),
                         H_internal=np.zeros((1, 1)), sample_time=T, delay=T,
                         trim_inputs={"stroke_offset_left": 0.0, "stroke_offset_right": 0.0, "frequency": 1 / T},
                         trim_states={}, input_limits={"stroke_offset_left": (-LIMIT, LIMIT),
                                                       "stroke_offset_right": (-LIMIT, LIMIT)})
    with_anti_windup(ctrl)
    assert integrator_rows(ctrl).size == 0
    assert ctrl.anti_windup == pytest.approx(np.array([[0.5, 0.5]]), rel=1e-12)   # mixer^+ of [1, 1]
    out = fly(ctrl, 0.5, 3)
    assert all(x == pytest.approx(-LIMIT, rel=1e-12) for x, _ in out)
    plain = copy_without(ctrl)
    w = fly(plain, 0.5, 1)[0][0]
    assert w == pytest.approx(-KX * 0.5, rel=1e-12)


def copy_without(ctrl):
    import copy
    c = copy.deepcopy(ctrl)
    c.anti_windup = None
    return c


def test_file_round_trip_and_old_files(tmp_path):
    """The field is written only when set; a file with it loads to the same matrix and saves to
    the same bytes; a file without it (the old format) loads with none; a wrong shape is refused
    naming the field."""
    ctrl = scalar_integrator_loop()
    old = ctrl.save(tmp_path / "old.json")
    assert "anti_windup" not in json.loads(old.read_text())
    assert load_controller(old).anti_windup is None
    with_anti_windup(ctrl, v_scale=[1.0])
    new = ctrl.save(tmp_path / "new.json")
    back = load_controller(new)
    assert np.array_equal(back.anti_windup, ctrl.anti_windup)
    assert back.save(tmp_path / "again.json").read_bytes() == new.read_bytes()
    d = json.loads(new.read_text())
    d["anti_windup"] = [[1.0, 2.0]]
    (tmp_path / "bad.json").write_text(json.dumps(d))
    with pytest.raises(ControllerError, match="anti_windup"):
        load_controller(tmp_path / "bad.json")


def test_cli_design_writes_the_anti_windup(tmp_path):
    """`design lqr --anti-windup`: the file carries the matrix of design.antiwindup for its own law
    (the command model's rows G_internal mixer^+, no integrators here), and without the flag none."""
    from pyfmu.cli import main
    with_aw, without = tmp_path / "aw.json", tmp_path / "plain.json"
    assert main(["design", "lqr", "--anti-windup", "--out", str(with_aw)]) == 0
    assert main(["design", "lqr", "--out", str(without)]) == 0
    plain = load_controller(without)
    assert plain.anti_windup is None
    c = load_controller(with_aw)
    assert integrator_rows(c).size == 0
    np.testing.assert_allclose(c.anti_windup, plain.G_internal @ np.linalg.pinv(plain.mixer), rtol=1e-12, atol=1e-15)
