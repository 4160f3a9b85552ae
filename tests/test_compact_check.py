"""``check`` describes the reduction of a game of any size (issue 18: 30x30, 12 robots)."""

from __future__ import annotations

from mcsynth.checking.consistency import _magnitude


def test_joint_valuations_beyond_a_float_are_written_as_a_power_of_two() -> None:
    # a 30x30 C_E with 12 robots has about 2^4000 joint valuations: no float holds it
    assert _magnitude(2 ** 4000 + 7) == "2^4000"
    assert _magnitude(12345) == "1.23e+04"
