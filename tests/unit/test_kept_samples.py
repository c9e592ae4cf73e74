"""Which raw samples a run keeps (trirotor.simulation.runs.kept_samples), the rule both the
Trajectory objects and the sweep metrics read: one sample per time, the last of equal times,
none past the run's count."""

from __future__ import annotations

import numpy as np

from trirotor.simulation.runs import kept_samples


def test_the_repeated_end_time_and_the_slots_past_the_count_are_dropped():
    t = np.array(
        [
            [0.0, 0.5, 1.0, 1.0],  # completed: t1 saved, then the end state at t1
            [0.0, 0.25, 0.3, 0.3],  # stopped at 0.3: three samples, the slot after repeats it
            [0.2, 0.2, 0.2, 0.2],  # stopped where it started: the end state only
        ]
    )
    kept = kept_samples(t, np.array([4, 3, 1]))
    np.testing.assert_array_equal(
        kept, [[True, True, False, True], [True, True, True, False], [True, False, False, False]]
    )
    for row, mask in zip(t, kept, strict=True):  # strictly increasing times, as Trajectory wants
        assert np.all(np.diff(row[mask]) > 0)
