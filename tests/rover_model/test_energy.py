"""rover_model.energy: each power sample holds until the next stamp; gaps and stamps going back are not counted."""

from numpy.testing import assert_allclose

from rover_model.energy import EnergyMeter


def test_energy_meter_holds_each_sample_until_the_next_stamp():
    meter = EnergyMeter(max_gap_s=1.0)
    for t, p in [(10.0, 2.0), (10.5, 4.0), (10.75, 1.0), (12.0, 3.0), (11.0, 5.0), (11.25, 0.0)]:
        meter.add(t, p)
    # 2 W for 0.5 s, 4 W for 0.25 s; the 1.25 s gap is longer than max_gap_s; the stamp going back restarts.
    assert_allclose(meter.energy_j, 2.0 * 0.5 + 4.0 * 0.25 + 5.0 * 0.25, rtol=1e-15)
    assert meter.samples == 6


def test_energy_meter_without_a_gap_limit_integrates_every_interval():
    meter = EnergyMeter()
    for t, p in [(0.0, 1.0), (100.0, 2.0), (100.5, 0.0)]:
        meter.add(t, p)
    assert meter.energy_j == 1.0 * 100.0 + 2.0 * 0.5
