"""The shipped rig of docs/tutorial-encoder.md: the DC-motor arm read by an encoder and a
current sensor, its speed from the EKF. The tutorial's numbers come from the full 20 s run
(its snippet checks them); this runs the first 3 s."""

from math import pi

import numpy as np
import pytest

from rabc import load_scenario, simulate_sampled


@pytest.fixture(scope="module")
def sc():
    return load_scenario("dc-motor-encoder")


def test_the_file_declares_the_rig_of_the_tutorial(sc):
    m = sc.measurement
    assert m.outputs == ("q", "i") and "w" not in m.outputs      # the speed is not measured
    assert m.quantisation[0] == pytest.approx(2 * pi / 4096, rel=1e-15)  # 4096 counts / rev
    assert m.noise[1] > 0 and m.quantisation[1] > 0               # a noisy, quantised current
    assert sc.estimator.type == "ekf"
    assert sc.sampled.Ts == 1e-3 and sc.sampled.saturation == 6.0


def test_its_start_tracks_near_the_exact_state_loop(sc):
    T = 3.0
    enc = sc.simulate(certificate=False, t_final=T).result
    exact = simulate_sampled(sc.loop(), T, options=sc.sampled)  # the law reads x(t_k)
    assert enc.success and exact.success
    m = enc.metrics([(2.0, T)])
    # the angle estimate within one encoder count, the command off its limit
    assert m.column("estimation_max_error[q]") <= 2 * pi / 4096
    assert m.column("saturation_share") <= 0.05
    assert enc.max_abs_error(2.0, T) <= 2 * exact.max_abs_error(2.0, T)
    # the speed is reconstructed, not read: no reading of w, an estimate and its deviation
    assert "x2_meas" not in enc.signals and np.all(np.isfinite(enc["x2_sd"]))
