"""A small seeded re-run of the thesis's slope experiment (5.3.2.1): fuzzy traction control beats PI.

On an 18 degree slope with the friction on the verge of slipping (the thesis's margin of mu_s over what the rover
needs), PI velocity control keeps the wheels turning at the asked speed once they slip, so they stay on the lower,
dynamic friction and the rover stalls or slides back; the fuzzy controller lowers the torque of a slipping wheel
until it grips again. The full experiment (200 trials per controller) is run by ``rover-eval``; this is its seeded
miniature. That mu_s = 0.33 itself is below what this rover needs on the slope is checked statically in
test_tasks.py.
"""

from __future__ import annotations

import numpy as np

from rover_traction.controller import make_controller
from rover_traction.simulation import Outcome, simulate
from rover_traction.tasks import make_task

TRIALS = 12
SEED = 3


def test_fuzzy_climbs_the_verge_slope_more_often_than_pi():
    task = make_task("slope18_verge")
    fuzzy = simulate(task, make_controller("fuzzy"), n_trials=TRIALS, seed=SEED).trials
    pi = simulate(task, make_controller("pi"), n_trials=TRIALS, seed=SEED).trials
    # The same randomised rovers for both controllers.
    assert np.array_equal(fuzzy.mu_static, pi.mu_static)
    n_fuzzy = int(np.sum(fuzzy.outcome == Outcome.REACHED))
    n_pi = int(np.sum(pi.outcome == Outcome.REACHED))
    assert n_fuzzy > n_pi, (n_fuzzy, n_pi)
    # PI's failures are the thesis's: the wheels slip and the rover stops or slides back, it does not tip.
    failed = pi.outcome[pi.outcome != Outcome.REACHED]
    assert failed.size and np.all(np.isin(failed, [Outcome.STALLED, Outcome.SLID_BACK]))
    # Slip is where the controllers differ: PI slips more on average.
    assert pi.mean_slip.mean() > fuzzy.mean_slip.mean()
