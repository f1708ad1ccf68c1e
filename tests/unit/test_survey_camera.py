"""A camera's footprint from its optics, as QGC's camera calculator works it out, and the spacings it gives."""

from __future__ import annotations

import pytest

from missions.model import Footprint
from missions.survey import footprint_from_optics, lane_spacing, photo_distance

# a 1-inch 20 MP camera (13.2 × 8.8 mm, 5472 × 3648 px) with an 8.8 mm lens
OPTICS = dict(sensor_width=13.2, sensor_height=8.8, focal_length=8.8, image_width=5472, image_height=3648)


def test_footprint_grows_with_altitude_as_the_sensor_over_the_focal_length():
    f = footprint_from_optics(**OPTICS, altitude=40)
    # ground sample distance 40 m × 13.2 mm / (5472 px × 8.8 mm) = 1.0965 cm/px; QGC's figures
    assert f.across == pytest.approx(60.0)
    assert f.along == pytest.approx(40.0)
    g = footprint_from_optics(**OPTICS, altitude=80)
    assert (g.across, g.along) == (pytest.approx(120.0), pytest.approx(80.0))


def test_portrait_puts_the_image_height_across():
    f = footprint_from_optics(**OPTICS, altitude=40, landscape=False)
    assert f.across == pytest.approx(40.0)
    assert f.along == pytest.approx(60.0)


def test_overlaps_shorten_the_lane_spacing_and_photo_distance():
    f = Footprint(across=60, along=45)
    assert lane_spacing(f, 0.2) == pytest.approx(48.0)
    assert photo_distance(f, 0.3) == pytest.approx(31.5)
    assert lane_spacing(f, 0.0) == 60
