"""Anti-windup for the state-feedback laws with internal states (``design.controller.StateFeedback``).

The internal states w of a state-feedback file are of two kinds (``design.scaled``):

- the **command model** (the command filter's states and the delayed commands), propagated from
  the controller's own virtual commands v: they predict what the wings are doing.  When the
  commands are clipped at the kinematic limits the wings do something else, and the prediction
  is wrong from then on.  The fix is exact: propagate them from the applied commands,
  v_applied = v + mixer^+ (u_applied - u_asked) (u_asked - u_trim = mixer v, and the mixer has
  full column rank), i.e. w += G_internal mixer^+ (u_applied - u_asked) on these rows.
- the **integrators** (rows that read the measured state, H_internal != 0): with the commands
  clipped they go on integrating an error the commands cannot remove (windup).  Back-calculation
  (Astrom & Rundqwist 1989): after each clipped update the integrators move so that their share
  of the command, -K_xi xi, takes up ``share`` of the clipped excess, in the least-squares sense
  in the Bryson-scaled units of the design (``scale``: the virtual controls' ranges and the
  integrators' scales), xi += -share K_xi^+ mixer^+ (u_applied - u_asked).

Both are the file's ``anti_windup`` matrix (w += anti_windup (u_applied - u_asked)), which
design.verify's loop and Controller.fmu apply alike.  Without clipping the correction is zero:
the linear law, and every certificate on the linear loop, are unchanged.
"""
from __future__ import annotations

import numpy as np

from .controller import StateFeedback

DEFAULT_SHARE = 1.0


def integrator_rows(controller: StateFeedback) -> np.ndarray:
    """The indices of the internal states that read the measured state (the integrators)."""
    return np.flatnonzero(np.any(controller.H_internal != 0.0, axis=1))


def anti_windup_matrix(controller: StateFeedback, share: float = DEFAULT_SHARE, v_scale=None) -> np.ndarray:
    """The anti_windup matrix (len(w) x len(inputs)) of the module docstring.  share in [0, 1]:
    the fraction of the clipped excess the integrators take up at each clipped sample (0: the
    command model only).  v_scale: the virtual controls' ranges the least squares is weighted by
    (default Bryson's, ``design.lqr.CONTROL_RANGE``; the integrators' own scales cancel when
    K_xi has full column rank)."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"anti-windup share {share} must be in [0, 1]")
    nw, n = controller.n_internal, len(controller.states)
    M_pinv = np.linalg.pinv(controller.mixer)                    # virtual per FMU input deviation
    AW = np.zeros((nw, len(controller.inputs)))
    integ = integrator_rows(controller)
    model = np.setdiff1d(np.arange(nw), integ)
    AW[model] = controller.G_internal[model] @ M_pinv
    if integ.size and share > 0:
        if v_scale is None:
            from .lqr import bryson_weights
            v_scale = bryson_weights(controller.states, controller.virtual)[1]
        v_scale = np.asarray(v_scale, float)
        K_xi_s = np.diag(1 / v_scale) @ controller.K[:, n + integ]    # scaled virtual per integrator
        # d xi = -share K_xi_s^+ dv_s, dv_s = diag(1/v_scale) mixer^+ du: the integrators' share
        # of the command, -K_xi xi, moves by -share (the clipped excess), as far as K_xi reaches
        AW[integ] = -share * np.linalg.pinv(K_xi_s) @ np.diag(1 / v_scale) @ M_pinv
    return AW


def with_anti_windup(controller: StateFeedback, share: float = DEFAULT_SHARE, v_scale=None) -> StateFeedback:
    """The controller with its anti_windup set (``anti_windup_matrix``) and the choice recorded in
    its certificate.  Changes the controller in place and returns it."""
    controller.anti_windup = anti_windup_matrix(controller, share, v_scale)
    controller.certificate = {**controller.certificate, "anti_windup": {
        "command_model": "the command filter's and the delayed commands' states propagated from the applied "
                         "(clipped) commands: w += G_internal mixer^+ (u_applied - u_asked)",
        "integrators": f"back-calculation (Astrom & Rundqwist 1989): xi += -{share:g} K_xi^+ mixer^+ "
                       "(u_applied - u_asked), least squares weighted by the virtual controls' ranges",
        "share": share, "integrator_rows": integrator_rows(controller).tolist(),
        "linear_loop": "unchanged (zero correction without clipping)"}}
    return controller
