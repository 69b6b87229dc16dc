"""The picture of the half-vehicle: a period's state, road and areas -> the shapes of ``/suspension/markers``.

Pure geometry (no rclpy, no message package, nothing of the package): :func:`vehicle_shapes`
turns the values of one period (:class:`VehicleFrame`: the plant's row of t_k, or a bag's
columns at t_k) into plain :class:`Shape` values, which
:func:`susp_ros.ros.runtime.convert.markers_msg` writes as a ``visualization_msgs/MarkerArray`` and
``python -m susp_ros.report --animate`` draws with matplotlib.

The picture is the roll plane seen from behind, in frame ``road`` (x along the road, y to the
left, z up; the road's datum at z = 0), with the vehicle at x = 0:

- body: a box of :data:`BODY_SIZE` whose centre is at z = :data:`BODY_HEIGHT` + z_b, rolled by
  theta about x (left side up for theta > 0, as the model's z_lb = z_b + a theta);
- wheels: cylinders (axis along y) of :data:`WHEEL_DIAMETER` at y = +-a, centre at
  z = :data:`WHEEL_HEIGHT` + z_w;
- struts: a line from the body's bottom face at y = +-a (moving with the body) to the wheel
  centre, coloured by the orifice opening f = (A - A_min) / (A_max - A_min), clipped to [0, 1]:
  red (f = 0, the smallest area, the hardest damping) through to blue (f = 1, the largest);
- road: a line strip across the two tire contact points, z = the road height under each tire
  (absolute) over the tire's width, a straight line between: the road's cross-section under
  the vehicle at t_k.

Heights are drawn from the equilibrium offsets above plus the state, so the gap between the
wheel's bottom and the road is the tire's dynamic deflection z_w - z_r (and z_b, z_w, theta can
be read back from a marker: pose.z - offset).

Motion scale: the body heaves millimetres and rolls milliradians under a body metres wide, which at
true scale no picture shows. ``motion_scale`` N multiplies every displacement drawn (z_b, theta, z_lw,
z_rw and the road heights z_lr, z_rr) before the offsets are added: a marker then reads back
N times the state (pose.z - offset = N z_b, the roll 2 atan2(q.x, q.w) = N theta), and the gap
between wheel and road is N times the tire's deflection. N = 1 (the default) is true scale; N is in
[1, :data:`MAX_MOTION_SCALE`]. The plant's ``marker_motion_scale`` parameter and ``report --animate
--motion-scale`` set it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Body box size (x, y, z) [m]: drawing only (the model is a roll plane; y spans both struts).
BODY_SIZE = (2.0, 2.6, 0.6)
#: Height of the body box's centre above the road datum at equilibrium (z_b = 0) [m].
BODY_HEIGHT = 1.6
#: Wheel drawn as a cylinder: diameter and width [m].
WHEEL_DIAMETER = 0.8
WHEEL_WIDTH = 0.35
#: Height of a wheel centre above the road datum at equilibrium (z_w = 0) [m]: its radius.
WHEEL_HEIGHT = WHEEL_DIAMETER / 2
#: Width of the strut and road lines [m].
LINE_WIDTH = 0.08
#: Marker namespace and ids, in the array's order.
NAMESPACE = "susp_ros"
BODY, LEFT_WHEEL, RIGHT_WHEEL, LEFT_STRUT, RIGHT_STRUT, ROAD = range(6)

CUBE, CYLINDER, LINE_STRIP = "cube", "cylinder", "line_strip"
#: The largest motion scale a picture is drawn with.
MAX_MOTION_SCALE = 10_000.0

_BODY_COLOUR = (0.55, 0.6, 0.65, 1.0)
_WHEEL_COLOUR = (0.15, 0.15, 0.15, 1.0)
_ROAD_COLOUR = (0.45, 0.35, 0.25, 1.0)


@dataclass(frozen=True)
class Shape:
    """One marker: its id, kind, pose (position, quaternion x y z w), scale, colour (r g b a) and,
    for a line strip, its points (each (x, y, z))."""

    id: int
    kind: str
    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    scale: tuple[float, float, float]
    colour: tuple[float, float, float, float]
    points: tuple[tuple[float, float, float], ...] = ()


def roll_quaternion(theta: float) -> tuple[float, float, float, float]:
    """The quaternion (x, y, z, w) of a rotation by ``theta`` [rad] about x."""
    return (math.sin(0.5 * theta), 0.0, 0.0, math.cos(0.5 * theta))


def opening(area_m2: float, area_min_m2: float, area_max_m2: float) -> float:
    """Orifice opening f = (A - A_min) / (A_max - A_min), clipped to [0, 1] (0 = the hardest)."""
    f = (area_m2 - area_min_m2) / (area_max_m2 - area_min_m2)
    return min(1.0, max(0.0, f)) if math.isfinite(f) else 0.0


def opening_colour(f: float) -> tuple[float, float, float, float]:
    """RGBA of an opening f in [0, 1]: red at 0 (smallest area), blue at 1 (largest)."""
    return (1.0 - f, 0.2, f, 1.0)


def _body_point(y: float, z: float, z_b: float, theta: float) -> tuple[float, float, float]:
    """A point (0, y, z) of the body box (relative to its centre) in frame road."""
    c, s = math.cos(theta), math.sin(theta)
    return (0.0, c * y - s * z, BODY_HEIGHT + z_b + s * y + c * z)


@dataclass(frozen=True)
class VehicleFrame:
    """What one picture shows: the state's positions at t_k (equilibrium coordinates) [m, rad], the
    road heights under the tires at t_k (absolute) [m] and the applied orifice areas [m^2]."""

    z_b: float
    theta: float
    z_lw: float
    z_rw: float
    z_lr: float
    z_rr: float
    area_l: float
    area_r: float


def vehicle_shapes(frame: VehicleFrame, half_track_m: float, area_min_m2: float, area_max_m2: float,
                   motion_scale: float = 1.0) -> list[Shape]:
    """The markers of one period: body, wheels, struts, road, in the order of their ids (the
    module docstring gives the geometry and the motion scale).

    Parameters
    ----------
    frame : VehicleFrame
        The period's positions, road heights and applied areas.
    half_track_m : float
        a [m]: the struts and wheels are at y = +-a.
    area_min_m2, area_max_m2 : float
        The valve's area range [m^2], the ends of the strut colour scale.
    motion_scale : float
        N: the factor every displacement is drawn at, in [1, :data:`MAX_MOTION_SCALE`] (1: true scale).

    Returns
    -------
    list of Shape
        Six shapes, ids :data:`BODY` .. :data:`ROAD`.

    Raises
    ------
    ValueError
        ``motion_scale`` is not a number in [1, :data:`MAX_MOTION_SCALE`].
    """
    n = float(motion_scale)
    if not 1.0 <= n <= MAX_MOTION_SCALE:  # (NaN fails too)
        raise ValueError(f"motion_scale must be a number in [1, {MAX_MOTION_SCALE:g}] (got {motion_scale!r})")
    a = float(half_track_m)
    z_b, theta = n * float(frame.z_b), n * float(frame.theta)
    wheels = ((a, n * float(frame.z_lw)), (-a, n * float(frame.z_rw)))
    areas = (float(frame.area_l), float(frame.area_r))
    roads = (n * float(frame.z_lr), n * float(frame.z_rr))
    axis_y = roll_quaternion(0.5 * math.pi)  # a cylinder's axis is its z: turned onto y
    shapes = [Shape(BODY, CUBE, (0.0, 0.0, BODY_HEIGHT + z_b), roll_quaternion(theta), BODY_SIZE, _BODY_COLOUR)]
    for i, (y, z_w) in enumerate(wheels):
        shapes.append(Shape(LEFT_WHEEL + i, CYLINDER, (0.0, y, WHEEL_HEIGHT + z_w), axis_y,
                            (WHEEL_DIAMETER, WHEEL_DIAMETER, WHEEL_WIDTH), _WHEEL_COLOUR))
    for i, ((y, z_w), area) in enumerate(zip(wheels, areas, strict=True)):
        top = _body_point(y, -0.5 * BODY_SIZE[2], z_b, theta)
        colour = opening_colour(opening(area, area_min_m2, area_max_m2))
        shapes.append(Shape(LEFT_STRUT + i, LINE_STRIP, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0),
                            (LINE_WIDTH, 0.0, 0.0), colour, (top, (0.0, y, WHEEL_HEIGHT + z_w))))
    half = 0.5 * WHEEL_WIDTH
    (y_l, _), (y_r, _) = wheels
    road = ((0.0, y_l + half, roads[0]), (0.0, y_l - half, roads[0]),
            (0.0, y_r + half, roads[1]), (0.0, y_r - half, roads[1]))
    shapes.append(Shape(ROAD, LINE_STRIP, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (LINE_WIDTH, 0.0, 0.0),
                        _ROAD_COLOUR, road))
    return shapes


def display_every(control_rate_hz: float, display_rate_hz: float) -> int:
    """Periods between two pictures at ``display_rate_hz`` of sim time (0: never, returns 0)."""
    if display_rate_hz <= 0:
        return 0
    return max(1, int(round(control_rate_hz / display_rate_hz)))
