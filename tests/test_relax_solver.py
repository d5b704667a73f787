"""IPOPT's landing NLP: an SX energy is inlined into an SX NLP (about 2x faster per landing on the
rod than through an MX call node, docs/engine.md). It takes the same iterates as the MX NLP, for a
landing in the closed state and one that opens the slit."""

import casadi as ca
import numpy as np
import pytest

import slitcont.relax as R
from slitcont.beam import Slit, beam_model, beam_params


@pytest.fixture(scope="module")
def rod():
    m = beam_model(t=0.125, segments=40, slits=[Slit("right", 0.0, 0.6)])
    return m, m.problem().with_params(**beam_params(m.layout))


def _mx_solver(prob):
    fE = prob.functions["energy"]
    x = ca.MX.sym("q", prob.n)
    par = ca.MX.sym("pk", 1 + len(prob.param_values))
    return ca.nlpsol("mx_relax", "ipopt", {"x": x, "p": par, "f": fE(x, par[0], par[1:])}, dict(R.IPOPT_OPTIONS))


@pytest.mark.parametrize("side, opens", [(1.0, False), (-1.0, True)])
def test_the_sx_landing_takes_the_mx_landings_iterates(rod, side, opens):
    model, prob = rod
    assert prob.functions["energy"].is_a("SXFunction")
    sx = R._solver(prob)
    assert sx.oracle().is_a("SXFunction")
    q0 = np.zeros(prob.n)       # a first-mode shape of rotations, to one side
    S = model.layout.node_arclength
    for i, c in enumerate(model.coords):
        if str(c).startswith("phi_"):
            q0[i] = side * 0.4 * np.sin(2 * np.pi * S[int(str(c).split("_")[1])])
    lbx = np.full(prob.n, -np.inf)
    lbx[list(prob.unilateral)] = 0.0
    args = dict(x0=q0, p=np.concatenate([[0.065], prob.param_values]), lbx=lbx, ubx=np.inf)
    a, b = sx(**args), _mx_solver(prob)(**args)
    assert sx.stats()["success"]
    qa, qb = np.asarray(a["x"]).ravel(), np.asarray(b["x"]).ravel()
    assert np.max(np.abs(qa - qb)) < 1e-12
    assert (np.max(qa[list(prob.unilateral)]) > 1e-3) == opens
    res = R.relax(prob, q0, 0.065)          # the landing through relax: admissible and stable
    assert res.admissible and res.stability == "stable" and bool(res.mode) == opens
