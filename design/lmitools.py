"""Shared pieces of the LMI designs: the decoupled blocks of a scaled model, the cvxpy solve
(Clarabel first, SCS as fallback, status optimal only) and the checks on the numbers.

Decoupled blocks.  At hover the left-right symmetry of the insect decouples the longitudinal
from the lateral dynamics, and heave from surge and pitch (X_w, Z_u, M_w, Z_q and the pitch
moment of the amplitude vanish at the trim, the down- and upstroke mirroring each other): the linear model falls into independent blocks, each with its own states
(body states, command lag, delayed commands), virtual controls and disturbance channels.
Drosophila: (x, u, theta, q; collective offset, fore-aft AoA; force x, torque y),
(y, v, phi, psi, p, r; differential amplitude, differential AoA; force y, torques x and z) and
(z, w; collective amplitude; force z).  The entries that couple the blocks in the averaged
linear model are zero by symmetry up to the noise of its finite differences (below 1e-8 of the
largest entry of F, G or Gw in scaled units; Drosophila: below 1e-11).  Clarabel's cost grows
with about the sixth power of an LMI's size (each n x n cone is a dense block of n(n+1)/2 rows
in its KKT system): one 54 x 54 pole LMI of the whole 27-state model takes 8-11 s, 16 of them
(the vertices) did not finish in 5 minutes, while per block (10, 12 and 5 states) the whole
robust design takes about 8 s.  Solving the blocks apart loses nothing: a solution of the whole
problem restricted to a block (a principal submatrix of each LMI) solves the block's problem.
What the blocks drop, the coupling entries, is accounted for when the certificate is checked on
the full model (``coupling_gain``).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy.sparse.csgraph import connected_components

COUPLING_TOLERANCE = 1e-8
# Clarabel to 1e-7 for the block LMIs of the robust and peak designs: at its default 1e-8 it
# stalls at optimal_inaccurate on the larger blocks (and the heave block sometimes goes to the
# much slower SCS); every solution is certified on the numbers afterwards
CLARABEL_1E7 = {"CLARABEL": {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7}}


@dataclass
class Block:
    states: np.ndarray          # indices into z (body states, lag states, delayed commands)
    inputs: np.ndarray          # indices into the virtual controls
    disturbances: np.ndarray    # indices into the disturbance channels

    def label(self, state_names) -> str:
        n = len(state_names)
        return "(" + ", ".join(state_names[i] for i in self.states if i < n) + ")"


def spectral_radius(A) -> float:
    """max |eig A| (0 for an empty matrix)."""
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if np.size(A) else 0.0


def decoupled_blocks(F, G, Gw=None, tolerance: float = COUPLING_TOLERANCE) -> list[Block]:
    """The connected components of z[k+1] = F z + G v + Gw w, an entry counting as a link when
    it exceeds tolerance times the largest entry of its matrix.  Components without a state
    (an input or a channel that acts on nothing) are left out."""
    N, m = G.shape
    q = 0 if Gw is None else Gw.shape[1]
    links = np.zeros((N + m + q, N + m + q), bool)
    for M, cols in ((F, slice(0, N)), (G, slice(N, N + m)), (Gw, slice(N + m, N + m + q))):
        if M is not None and M.size:
            links[:N, cols] = np.abs(M) > tolerance * np.max(np.abs(M))
    links |= links.T
    links[np.arange(N), np.arange(N)] = True
    count, label = connected_components(links, directed=False)
    blocks = []
    for c in range(count):
        states = np.nonzero(label[:N] == c)[0]
        if states.size:
            blocks.append(Block(states=states, inputs=np.nonzero(label[N:N + m] == c)[0],
                                disturbances=np.nonzero(label[N + m:] == c)[0]))
    return blocks


def solve(problem, solver: str | None = None, fallback=True, options: dict | None = None,
          accept_inaccurate=None) -> str | None:
    """Solve a cvxpy problem with Clarabel, then with SCS if Clarabel does not reach status
    optimal; the name of the solver that did, or None.  Only a status optimal counts.

    fallback  True: SCS whenever Clarabel fails; False: Clarabel only; a function of the
              (inaccurate) solution: SCS after an inaccurate Clarabel status only if it says so
              (and always after a solver error).  A margin maximization whose true optimum is 0
              (an infeasible specification: X = W = 0 is then the best) ends Clarabel at status
              optimal_inaccurate with a margin of about -1e-8, and SCS takes minutes to say the
              same; the callers pass a function to skip it then.
    options   {solver name: keyword arguments} passed to it.
    accept_inaccurate  a function of the solution: a status optimal_inaccurate counts (returned as
              "<solver> (optimal_inaccurate)") if it says so; for callers that check the solution on
              the numbers afterwards."""
    import cvxpy as cp
    names = [solver] if solver else (["CLARABEL", "SCS"] if fallback is not False else ["CLARABEL"])
    for k, name in enumerate(names):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                problem.solve(solver=name, **(options or {}).get(name, {}))
            except cp.error.SolverError:
                continue
        if problem.status == "optimal":
            return name
        if problem.status == "optimal_inaccurate" and accept_inaccurate is not None and accept_inaccurate():
            return f"{name} (optimal_inaccurate)"
        if callable(fallback) and k + 1 < len(names) and not fallback():
            return None
    return None


def sym(M):
    return 0.5 * (M + M.T)


def sqrtm_psd(X: np.ndarray) -> np.ndarray:
    e, V = np.linalg.eigh(sym(X))
    return (V * np.sqrt(np.clip(e, 0.0, None))) @ V.T


def coupling_gain(A_cl: np.ndarray, Gw: np.ndarray | None, blocks: list[Block], Xs: list[np.ndarray]) -> list[float]:
    """For each block b, how far the entries that the block design dropped can move z_b[k+1]
    in the block's own ellipsoid norm |.|_b = sqrt(z' X_b^-1 z), for z_c in every other block's
    ellipsoid and |w_i| <= 1 on the other blocks' channels:

        gamma_b = sum_c || X_b^-1/2 A_bc X_c^1/2 ||_2 + sum_{i not in b} | X_b^-1/2 Gw[b, i] |.

    If a block's own map takes its ellipsoid into the one shrunk by the factor c_b < 1, the
    product of the ellipsoids stays invariant on the full model when c_b + gamma_b <= 1."""
    out = []
    roots = [sqrtm_psd(X) for X in Xs]
    for b, Xb in zip(blocks, Xs):
        inv_half = np.linalg.inv(sqrtm_psd(Xb))
        g = 0.0
        for c, Rc in zip(blocks, roots):
            if c is not b:
                g += float(np.linalg.norm(inv_half @ A_cl[np.ix_(b.states, c.states)] @ Rc, 2))
        if Gw is not None:
            others = [i for i in range(Gw.shape[1]) if i not in set(b.disturbances.tolist())]
            g += float(sum(np.linalg.norm(inv_half @ Gw[b.states, i]) for i in others))
        out.append(g)
    return out
