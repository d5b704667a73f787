"""A step that jumps to a neighbouring branch is not mistaken for a branch point.

A beam with a weak lateral force (1e-5 EA) has an imperfect pitchfork with a narrow gap; with
the default steps the corrector can converge onto the complementary branch. The determinant
then changes sign, and bisection converges to the edge of Newton's basin, where the Jacobian is
regular. The engine checks singularity at every located branch point and retries such a step
with a shorter one.
"""

import numpy as np

from slitcont import ContinuationSettings, explore
from slitcont._modes import ModeSystem
from slitcont.beam import Imperfection, beam_model


def test_weak_imperfection_followed_without_spurious_branch_points():
    prob = beam_model(t=0.125, segments=40, imperfection=Imperfection("force", 1e-5)).problem()
    ex = explore(prob, np.zeros(prob.n), 0.001,
                 ContinuationSettings(p_min=0.001, p_max=0.1, ds=0.002, ds_max=0.005))
    assert ex.failures == []
    (br,) = ex.branches
    assert br.status.name == "PARAM_BOUND" and not br.select("branch_point")
    xm = br.outputs["x_m"]
    assert np.all(np.diff(np.abs(xm)) >= -1e-12)  # one side, growing: the primary branch
    assert abs(xm[-1]) > 0.1
    # a genuine branch point still passes: the unslit, perfect beam's pitchfork
    perfect = beam_model(t=0.125, segments=40).problem()
    ex2 = explore(perfect, np.zeros(perfect.n), 0.001,
                  ContinuationSettings(p_min=0.001, p_max=0.06, ds=0.002, ds_max=0.005))
    bps = [s for b in ex2.branches for s in b.select("branch_point")]
    assert bps and abs(bps[0].param - 0.0459) < 2e-4
    sys = ModeSystem(perfect, (), 0.5)
    J = sys.hessian(sys.linearize(sys.pack(bps[0].state, bps[0].param))[1]).toarray()
    assert np.min(np.abs(np.linalg.eigvalsh(J))) < 1e-8 * np.max(np.abs(J))
