"""A seeded miniature of the thesis's slope experiment (5.3.2.1) and what it shows here.

On an 18 degree slope with the friction on the verge of slipping (the thesis's margin of mu_s over what the rover
needs), a PI velocity loop stiff enough to keep each wheel at the asked speed keeps slipping wheels turning, so they
stay on the lower dynamic friction and the rover stalls or slides back; the fuzzy controller lowers the torque of a
slipping wheel until it grips again. That is the thesis's explanation, and it holds here against a stiff PI
(Kp = 1 N m s/rad); a softer PI (the default Kp = 0.5 N m s/rad) lets the wheels slow down by itself and climbs more
often than the fuzzy controller (the 200-trial table and the gain sweep are in the README). The full experiment is
``experiments/thesis_5_3_2/run.sh``.
"""

from __future__ import annotations

import numpy as np

from rover_traction.registry import make_controller
from rover_traction.pi import PIParams
from rover_traction.simulation import Outcome, simulate
from rover_traction.tasks import make_task

TRIALS = 100
SEED = 3
STIFF_PI = PIParams(kp_nm_s_per_rad=1.0, ki_nm_per_rad=1.0)


def test_fuzzy_climbs_the_verge_slope_more_often_than_a_stiff_pi():
    task = make_task("slope18_verge")
    fuzzy = simulate(task, make_controller("fuzzy"), n_trials=TRIALS, seed=SEED).trials
    pi = simulate(task, make_controller("pi", STIFF_PI), n_trials=TRIALS, seed=SEED).trials
    # The same randomised rovers for both controllers.
    assert np.array_equal(fuzzy.mu_static, pi.mu_static)
    n_fuzzy = int(np.sum(fuzzy.outcome == Outcome.REACHED))
    n_pi = int(np.sum(pi.outcome == Outcome.REACHED))
    assert n_fuzzy > n_pi, (n_fuzzy, n_pi)
    # The failures are the thesis's: the rover stops or slides back; nothing tips over or leaves the path.
    for trials in (fuzzy, pi):
        failed = trials.outcome[trials.outcome != Outcome.REACHED]
        assert failed.size and np.all(np.isin(failed, [Outcome.STALLED, Outcome.SLID_BACK]))
    # Slip is where the controllers differ: the stiff PI slips more on average.
    assert pi.mean_slip.mean() > fuzzy.mean_slip.mean()
