"""A camera's footprint on the ground from its optics, as QGroundControl's camera calculator works it out
(CameraCalc: ground sample distance from the sensor width, both sides of the image from it), and the lane
spacing and photo distance that overlaps give."""

from __future__ import annotations

from missions.model import Footprint


def footprint_from_optics(
    *,
    sensor_width: float,
    sensor_height: float,
    focal_length: float,
    image_width: int,
    image_height: int,
    altitude: float,
    landscape: bool = True,
) -> Footprint:
    """Metres across and along the track covered by one photo taken `altitude` m above the ground.

    Sensor sizes and focal length in mm, image sizes in pixels; landscape puts the image width across.

    >>> f = footprint_from_optics(sensor_width=13.2, sensor_height=8.8, focal_length=8.8,
    ...     image_width=5472, image_height=3648, altitude=50)
    >>> round(f.across, 2), round(f.along, 2)
    (75.0, 50.0)
    """
    width, height = (image_width, image_height) if landscape else (image_height, image_width)
    sensor = sensor_width if landscape else sensor_height
    gsd = altitude * sensor / (width * focal_length)  # metres per pixel (QGC works in cm)
    return Footprint(across=width * gsd, along=height * gsd)


def lane_spacing(footprint: Footprint, side: float) -> float:
    """Metres between neighbouring lanes: the footprint across, less the side overlap."""
    return footprint.across * (1.0 - side)


def photo_distance(footprint: Footprint, front: float) -> float:
    """Metres flown between successive photos: the footprint along, less the front overlap."""
    return footprint.along * (1.0 - front)
