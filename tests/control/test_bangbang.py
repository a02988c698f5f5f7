"""The thesis's bang-bang law (eq. 2.9) with the slow zone."""

from __future__ import annotations

import pytest

from gh_bt.control.bangbang import BangBang, default_slow_zone


def test_equation_2_9_signs_and_band():
    law = BangBang(speed=0.2, threshold=5.0)
    assert law(12.0) == 0.2
    assert law(-12.0) == -0.2
    assert law(5.0) == 0.0 and law(-5.0) == 0.0 and law(0.0) == 0.0
    assert law.aligned(4.9) and not law.aligned(5.1)


def test_slow_zone_is_a_tenth_of_full_speed():
    law = BangBang(speed=0.2, threshold=5.0, slow_zone=20.0)
    assert law(20.0) == pytest.approx(0.02)
    assert law(-6.0) == pytest.approx(-0.02)
    assert law(20.5) == pytest.approx(0.2)


def test_default_slow_zone_covers_the_coasting_distance():
    # 0.2 m/s for 0.3 s dead time at 427 px/m coasts 25.6 px; x1.5 plus T.
    zone = default_slow_zone(0.2, 0.3, 427.0, 4.0)
    assert zone == pytest.approx(4.0 + 1.5 * 0.2 * 0.3 * 427.0)
    assert default_slow_zone(0.01, 0.1, 1.0, 4.0) == pytest.approx(12.0)


def test_invalid_parameters():
    with pytest.raises(ValueError):
        BangBang(speed=0.0, threshold=1.0)
    with pytest.raises(ValueError):
        BangBang(speed=1.0, threshold=-1.0)
    with pytest.raises(ValueError):
        BangBang(speed=1.0, threshold=1.0, slow_factor=0.0)
