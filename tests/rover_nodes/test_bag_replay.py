"""Replay into the estimators: a recorded sim run drives new posture and force estimators, simulator off.

``stack --replay BAG`` (the README's command) plays the map, the clock and the simulator's sensors of the sample
bag ``bags/slope18_verge_fuzzy`` (its first 20 s, copied here) into ``posture_estimator`` and
``force_estimator`` started with the run's parameters, records their estimates and compares them, stamp by
stamp, with the estimates recorded in the run.  Stated tolerances: the posture is the same computation on the
same odometry and terrain, so it matches to 1e-6 m and 1e-6 rad.  The force estimator pairs each joint state
with the newest posture, which came at 10 Hz in the run and as fast as it is estimated in the replay: where both
paired the same posture the forces are identical (to 1e-6 N; at least half of them), and 95 % of the normal
forces agree within 0.5 N.  The largest differences, a few newtons, are near a change of contact, where a
posture 0.1 s apart lifts or sets down a wheel: they are reported, not bounded.
"""

import subprocess

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SAMPLE = "bags/slope18_verge_fuzzy"
REPLAYED_S = 20.0
POSITION_TOLERANCE_M = 1e-6
ORIENTATION_TOLERANCE_RAD = 1e-6
FORCE_P95_TOLERANCE_N = 0.5


def _first_seconds(source, target, seconds):
    """Copy the first ``seconds`` of the bag ``source`` into the new bag ``target`` (topics, QoS, custom data)."""
    from rover_msgs_py.bag_reader import open_bag
    from rover_msgs_py.bag_writer import BagWriter, WriterOptions

    with open_bag(source) as bag:
        meta = bag.metadata
        writer = BagWriter(target, WriterOptions(storage_preset_profile="zstd_fast", custom_data=meta.custom_data))
        handles = {t.name: writer.add_topic(t.name, t.type, offered_qos_profiles=t.offered_qos_profiles,
                                            type_hash=t.type_description_hash, definition=bag.definition(t.name)[1])
                   for t in meta.topics}
        for message in bag.messages(end_ns=meta.starting_time_ns + int(seconds * 1e9)):
            writer.write(handles[message.topic], message.log_time_ns, message.data)
    writer.close()
    return target


def test_replayed_run_drives_the_estimators_to_the_recorded_estimates(installed, repo_root, tmp_path):
    from rover_msgs_py.bag_report import compare_estimates

    run = _first_seconds(repo_root / SAMPLE, tmp_path / "run", REPLAYED_S)
    stack = installed.run("rover_nodes", "stack", "--replay", str(run), "--bag", str(tmp_path / "replay"),
                          "--run-dir", str(tmp_path / "logs"), "--real-time-factor", "0.5")
    try:
        code = stack.wait(timeout=REPLAYED_S / 0.5 + 90)
    except subprocess.TimeoutExpired:
        pytest.fail(f"the replay did not finish:\n{stack.log()}")
    assert code == 0, stack.log()
    result = compare_estimates(run, tmp_path / "replay")
    assert result.text().splitlines()[0] in stack.log()
    # Most recorded estimates have a replayed one at their stamp, and those agree.
    assert result.posture_recorded >= 150 and result.posture_matched >= 0.3 * result.posture_recorded, result
    assert result.position_error_m <= POSITION_TOLERANCE_M, result
    assert result.orientation_error_rad <= ORIENTATION_TOLERANCE_RAD, result
    assert result.forces_matched >= 0.1 * result.forces_recorded and result.forces_matched >= 100, result
    assert result.forces_identical >= 0.5 * result.forces_matched, result
    assert result.normal_force_error_p95_n <= FORCE_P95_TOLERANCE_N, result
