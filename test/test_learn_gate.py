"""
The learning KF's gate sits off the values a clipped statistic takes.

With a bounded SPRT (``evidence_time``) each increment is capped at B / n_c and floored at
-B / (4 n_c) (n_c = n - 1/8, bound_steps), so after clipping S / B takes the values
k / n_c - j / (4 n_c). A gate on one of them (then 1 / n with the cap at B / n: one capped
step) was decided by the last bit of a float sum: on a held-out array
recording a 3 % change of B flipped, at one epoch, whether the KF dropped its queue, and the
learned misalignment then took a healthy channel from 0.14 B to 0.90 B in a later turn.
"""
import numpy as np
import pytest
from redundant_imu_fdi.core.compensator import Compensator
from redundant_imu_fdi.core.sequential import bound_steps, EVIDENCE_FLOOR_RATIO


@pytest.mark.parametrize('n', [31.25, 50.0, 60.0, 62.5])
def test_one_capped_step_closes_the_gate_for_any_threshold(n):
    comp = Compensator(1.0 / 120.0, 60.0, True, evidence_steps=n,
                       floor_steps=n * EVIDENCE_FLOOR_RATIO)
    gate = comp.learn_gate
    for b in np.linspace(20.0, 30.0, 2001):
        n_c, n_f = bound_steps(n, n * EVIDENCE_FLOOR_RATIO)
        cap, floor = b / n_c, b / n_f
        one = cap / b
        # the same lattice point reached by sums in another order: 5 caps, then 16 floors
        s = 0.0
        for _ in range(5):
            s += cap
        for _ in range(16):
            s -= floor
        for value in (one, np.nextafter(one, 0.0), s / b):
            assert value >= gate, (b, value, gate)


@pytest.mark.parametrize('n', [31.25, 60.0])
def test_the_gate_is_half_a_floor_step_from_the_nearest_lattice_values(n):
    comp = Compensator(1.0 / 120.0, 60.0, True, evidence_steps=n,
                       floor_steps=n * EVIDENCE_FLOOR_RATIO)
    n_c, n_f = bound_steps(n, n * EVIDENCE_FLOOR_RATIO)
    step = 1.0 / n_f
    lattice = np.arange(0, 2 * EVIDENCE_FLOOR_RATIO + 1) * step
    # below one capped step and above one capped step less a floor step: a rounding error of a
    # sum of a few hundred steps (~1e-14 relative) cannot carry a lattice value across it
    assert np.min(np.abs(lattice - comp.learn_gate)) == pytest.approx(step / 2, rel=1e-12)
    assert comp.learn_gate < 1.0 / n_c
    assert comp.hold_gate > comp.learn_gate
