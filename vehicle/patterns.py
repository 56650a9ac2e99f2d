"""Trajectory factories over the playground (world ENU, origin at the centre of the football pitch).

Geometry defaults: the pitch is 105×68 m centred on the origin; the 400 m running track is the IAAF
standard shape around it: two 84.39 m straights along x (east) and two semicircles of inner radius
36.5 m centred at x = ±42.195 m. Its measurement line runs 0.30 m outside the kerb, which makes a lap
exactly 400 m. Altitudes default to 3–8 m (docs/DESIGN.md: camera pitch and depth range).

Every pattern is a `SplinePath`; `mission(path, ...)` wraps one in a take-off from the ground, a smooth
turn to the path's heading, the pattern itself, and a landing. Altitude arguments are a height [m]
above the ground or a (low, high) pair, which makes the height swing once per lap between the two.
"""

from __future__ import annotations

import math

import numpy as np

from skytwin.core.errors import VehicleError
from skytwin.core.frames import STANDARD_GRAVITY_M_S2
from skytwin.vehicle.trajectory import (
    HoldSegment,
    PathSegment,
    Segment,
    SplinePath,
    Trajectory,
    turn_duration,
)

TRACK_STRAIGHT_M = 84.39
TRACK_INNER_RADIUS_M = 36.5
TRACK_CENTRE_X_M = 42.195
TRACK_LINE_OFFSET_M = 0.30
PITCH_SIZE_M = (105.0, 68.0)
GRAVITY_M_S2 = STANDARD_GRAVITY_M_S2

Altitude = float | tuple[float, float]


def heights_along(altitude_m: Altitude, fraction: np.ndarray) -> np.ndarray:
    """Height along a path: constant, or low→high→low once over `fraction` ∈ [0, 1)."""
    if isinstance(altitude_m, int | float):
        low = high = float(altitude_m)
    else:
        low, high = (float(x) for x in altitude_m)
    if not (math.isfinite(low) and math.isfinite(high)) or not 0.0 < low <= high:
        raise VehicleError(f"altitude_m: expected a height > 0 or (low, high) with 0 < low <= high, got {altitude_m!r}")
    return low + (high - low) * 0.5 * (1.0 - np.cos(2.0 * math.pi * fraction))


def _heading(a: np.ndarray, b: np.ndarray, otherwise: float) -> float:
    """ENU yaw from a to b, or `otherwise` when b is (nearly) straight above or below a."""
    d = np.asarray(b, dtype=float)[:2] - np.asarray(a, dtype=float)[:2]
    return math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 0.5 else float(otherwise)


def track_path(
    altitude_m: Altitude = 5.0,
    straight_m: float = TRACK_STRAIGHT_M,
    inner_radius_m: float = TRACK_INNER_RADIUS_M,
    line_offset_m: float = TRACK_LINE_OFFSET_M,
    centre_x_m: float = TRACK_CENTRE_X_M,
    spacing_m: float = 2.0,
) -> SplinePath:
    """One anticlockwise lap (as athletes run) of the running track, starting at the west end of the
    south straight heading east. A closed path of 400 m with the defaults."""
    r = inner_radius_m + line_offset_m
    if r <= 0 or straight_m <= 0:
        raise VehicleError(f"track: radius {r!r} m and straight {straight_m!r} m must be positive")
    lap = 2.0 * straight_m + 2.0 * math.pi * r
    s = np.arange(0.0, lap, spacing_m)
    s = s[lap - s > 0.5 * spacing_m]
    xy = np.empty((len(s), 2))
    arc = math.pi * r
    for i, d in enumerate(s):
        if d < straight_m:  # south straight, eastwards
            xy[i] = (-centre_x_m + d, -r)
        elif d < straight_m + arc:  # east bend, anticlockwise about (+cx, 0)
            th = -math.pi / 2 + (d - straight_m) / r
            xy[i] = (centre_x_m + r * math.cos(th), r * math.sin(th))
        elif d < 2 * straight_m + arc:  # north straight, westwards
            xy[i] = (centre_x_m - (d - straight_m - arc), r)
        else:  # west bend
            th = math.pi / 2 + (d - 2 * straight_m - arc) / r
            xy[i] = (-centre_x_m + r * math.cos(th), r * math.sin(th))
    z = heights_along(altitude_m, s / lap)
    return SplinePath(np.column_stack([xy, z]), closed=True)


def figure_eight_path(
    altitude_m: Altitude = 5.0,
    half_length_m: float = 40.0,
    half_width_m: float = 25.0,
    centre_m: tuple[float, float] = (0.0, 0.0),
    samples: int = 240,
) -> SplinePath:
    """A figure-eight (lemniscate of Gerono: x = A·sin θ, y = B·sin θ·cos θ... scaled so |y| ≤ B) over
    the pitch, crossing at `centre_m`; 80×50 m by default. Closed."""
    if half_length_m <= 0 or half_width_m <= 0:
        raise VehicleError(f"figure-eight: half sizes must be positive, got {half_length_m!r}, {half_width_m!r}")
    th = np.linspace(0.0, 2.0 * math.pi, samples, endpoint=False)
    x = centre_m[0] + half_length_m * np.sin(th)
    y = centre_m[1] + half_width_m * np.sin(2.0 * th)
    return SplinePath(np.column_stack([x, y, heights_along(altitude_m, th / (2.0 * math.pi))]), closed=True)


def lawnmower_path(
    altitude_m: float = 5.0,
    size_m: tuple[float, float] = (95.0, 60.0),
    lane_spacing_m: float = 10.0,
    centre_m: tuple[float, float] = (0.0, 0.0),
    spacing_m: float = 1.0,
) -> SplinePath:
    """A boustrophedon survey over the pitch: lanes along x (east), `lane_spacing_m` apart, joined by
    semicircular turns of radius lane_spacing/2, from the south-west corner. Open."""
    width, height = size_m
    if width <= 0 or height <= 0 or lane_spacing_m <= 0 or lane_spacing_m > height:
        raise VehicleError(f"lawn-mower: bad size {list(size_m)} m or lane spacing {lane_spacing_m!r} m")
    lanes = int(math.floor(height / lane_spacing_m)) + 1
    r = lane_spacing_m / 2.0
    x0, x1 = centre_m[0] - width / 2.0 + r, centre_m[0] + width / 2.0 - r
    y0 = centre_m[1] - (lanes - 1) * lane_spacing_m / 2.0
    points = []
    for lane in range(lanes):
        y = y0 + lane * lane_spacing_m
        xs = np.arange(x0, x1, spacing_m)
        xs = np.append(xs[x1 - xs > 0.5 * spacing_m], x1)
        forward = lane % 2 == 0
        points.extend((x, y) for x in (xs if forward else xs[::-1]))
        if lane < lanes - 1:  # semicircle to the next lane
            cx = x1 if forward else x0
            sign = 1.0 if forward else -1.0
            n = max(4, int(math.pi * r / spacing_m))
            for th in np.linspace(-math.pi / 2, math.pi / 2, n + 1)[1:-1]:
                points.append((cx + sign * r * math.cos(th), y + r + r * math.sin(th)))
    xy = np.array(points)
    return SplinePath(np.column_stack([xy, np.full(len(xy), float(altitude_m))]), closed=False)


def waypoint_path(waypoints: np.ndarray, closed: bool = False) -> SplinePath:
    """A smooth spline through `waypoints` (N×3, world ENU [m])."""
    return SplinePath(np.asarray(waypoints, dtype=float), closed=closed)


def aggressive_path(
    altitude_m: Altitude = 5.0,
    speed_m_s: float = 5.0,
    tilt_deg: float = 30.0,
    centre_m: tuple[float, float] = (0.0, 0.0),
    aspect: float = 0.6,
    drag_factor_kg_m: float = 0.0366,
    mass_kg: float = 1.0,
) -> SplinePath:
    """A tight figure-eight sized so that flying it at `speed_m_s` needs `tilt_deg` at its sharpest turns:
    the lateral acceleration v²·κ_max plus the drag deceleration k·v²/m make g·tan(tilt) together.
    5 m/s and 30° give a figure-eight of about 25×15 m."""
    if not 0 < tilt_deg < 60 or not 0 < speed_m_s <= 15:
        raise VehicleError(f"aggressive: tilt {tilt_deg!r}° must be in (0, 60), speed {speed_m_s!r} m/s in (0, 15]")
    budget = GRAVITY_M_S2 * math.tan(math.radians(tilt_deg))
    drag = drag_factor_kg_m * speed_m_s**2 / mass_kg
    if drag >= budget:
        raise VehicleError(f"aggressive: drag alone ({drag:.2f} m/s²) exceeds the tilt budget ({budget:.2f} m/s²)")
    lateral = math.sqrt(budget**2 - drag**2)
    unit = figure_eight_path(1.0, 1.0, aspect, (0.0, 0.0))
    scale = speed_m_s**2 * unit.max_curvature(0.005) / lateral
    return figure_eight_path(altitude_m, scale, scale * aspect, centre_m)


# ---- missions --------------------------------------------------------------------------------------------


def mission(
    path: SplinePath | list[tuple[SplinePath, float]],
    speed_m_s: float = 3.0,
    laps: float = 1.0,
    max_accel_m_s2: float = 1.5,
    yaw_rad: float | None = None,
    home_m: tuple[float, float] | None = None,
    climb_speed_m_s: float = 1.0,
    descent_speed_m_s: float = 0.5,
    ground_z_m: float = 0.0,
    name: str = "mission",
) -> Trajectory:
    """Take off from the ground, fly `path` (`laps` times if closed), come back and land.

    `path` may also be a list of (path, laps) flown one after the other, joined by straight transits.
    `home_m` (x, y): where the vehicle starts and lands; None = right under the first path's start. The
    vehicle climbs vertically, turns to the heading of where it goes next, flies each pattern, and
    returns to home. `yaw_rad` None faces along the path; a number holds that yaw while on the
    patterns. Motors stop 1 s after touch-down.
    """
    patterns = [(path, laps)] if isinstance(path, SplinePath) else list(path)
    if not patterns:
        raise VehicleError("mission: needs at least one path")
    first = patterns[0][0].start
    home = np.array([first[0], first[1]] if home_m is None else home_m, dtype=float)
    if not np.isfinite(home).all():
        raise VehicleError(f"mission: home_m must be finite, got {home_m!r}")
    ground = np.array([home[0], home[1], ground_z_m])
    segments: list[Segment] = []

    def line(a: np.ndarray, b: np.ndarray, speed: float, yaw: float | None, fallback: float) -> PathSegment:
        return PathSegment(SplinePath(np.array([a, b])), speed, max_accel_m_s2, yaw_rad=yaw, fallback_yaw_rad=fallback)

    def go(a: np.ndarray, b: np.ndarray, yaw: float, next_yaw: float) -> float:
        """Turn at `a`, fly straight to `b` (if it is elsewhere), turn to `next_yaw`; returns the yaw at b."""
        if np.linalg.norm(b - a) > 0.5:
            heading = yaw_rad if yaw_rad is not None else _heading(a, b, yaw)
            segments.append(HoldSegment(a, turn_duration(yaw, heading), yaw, heading))
            segments.append(line(a, b, speed_m_s, heading, heading))
            yaw = heading
        segments.append(HoldSegment(b, turn_duration(yaw, next_yaw), yaw, next_yaw))
        return next_yaw

    here = np.array([home[0], home[1], first[2]])
    flights = [PathSegment(p, speed_m_s, max_accel_m_s2, laps=n, yaw_rad=yaw_rad) for p, n in patterns]
    yaw0 = float(flights[0].sample(np.array([0.0]))[3][0])
    climb_yaw = yaw_rad if yaw_rad is not None else _heading(here, first, yaw0)
    segments.append(line(ground, here, climb_speed_m_s, climb_yaw, climb_yaw))
    yaw = climb_yaw
    for flight in flights:
        p0, _, _, y0 = flight.sample(np.array([0.0]))
        yaw = go(here, p0[0], yaw, float(y0[0]))
        segments.append(flight)
        p1, _, _, y1 = flight.sample(np.array([flight.duration_s]))
        here, yaw = p1[0], float(y1[0])
    over_home = np.array([home[0], home[1], here[2]])
    yaw = go(here, over_home, yaw, yaw_rad if yaw_rad is not None else _heading(here, over_home, yaw))
    # land: descend to the ground (the body comes to rest on its box), then motors off
    segments.append(line(over_home, ground, descent_speed_m_s, yaw, yaw))
    segments.append(HoldSegment(ground, 1.5, yaw))
    trajectory = Trajectory(segments, name=name)
    trajectory.motors_off_s = trajectory.duration_s - 0.5
    return trajectory


def hover(position_m: tuple[float, float, float] = (0.0, 0.0, 5.0), duration_s: float = 30.0, yaw_rad: float = 0.0,
          *, takeoff: bool = True, land: bool = False, climb_speed_m_s: float = 1.0) -> Trajectory:
    """Hover at `position_m` for `duration_s`: after a vertical take-off from below it unless `takeoff` is
    False (then the vehicle starts there, airborne), and followed by a landing below it if `land`."""
    p = np.asarray(position_m, dtype=float)
    ground = np.array([p[0], p[1], 0.0])
    segments: list[Segment] = []
    if takeoff:
        segments.append(PathSegment(SplinePath(np.array([ground, p])), climb_speed_m_s, 1.0, yaw_rad=yaw_rad))
    segments.append(HoldSegment(p, duration_s, yaw_rad))
    if not land:
        return Trajectory(segments, name="hover")
    segments.append(PathSegment(SplinePath(np.array([p, ground])), 0.5, 1.0, yaw_rad=yaw_rad))
    segments.append(HoldSegment(ground, 1.5, yaw_rad))
    trajectory = Trajectory(segments, name="hover")
    trajectory.motors_off_s = trajectory.duration_s - 0.5
    return trajectory


def track_laps(laps: float = 1.0, altitude_m: Altitude = 5.0, speed_m_s: float = 3.0, **geometry) -> Trajectory:
    """Laps of the running track (geometry keywords as `track_path`), with take-off and landing."""
    return mission(track_path(altitude_m, **geometry), speed_m_s, laps=laps, name="track_laps")


def figure_eight(laps: float = 1.0, altitude_m: Altitude = (4.0, 6.0), speed_m_s: float = 3.0,
                 **geometry) -> Trajectory:
    """Figure-eights over the pitch (geometry keywords as `figure_eight_path`), with take-off and landing."""
    return mission(figure_eight_path(altitude_m, **geometry), speed_m_s, laps=laps, name="figure_eight")


def lawnmower(altitude_m: float = 5.0, speed_m_s: float = 3.0, **geometry) -> Trajectory:
    """A lawn-mower survey of the pitch (geometry keywords as `lawnmower_path`), with take-off and landing."""
    return mission(lawnmower_path(altitude_m, **geometry), speed_m_s, name="lawnmower")


def aggressive(laps: float = 2.0, altitude_m: Altitude = 5.0, speed_m_s: float = 5.0, tilt_deg: float = 30.0,
               centre_m: tuple[float, float] = (0.0, 0.0)) -> Trajectory:
    """The aggressive profile: tight figure-eights at up to `speed_m_s` needing `tilt_deg` of tilt."""
    path = aggressive_path(altitude_m, speed_m_s, tilt_deg, centre_m)
    accel = 0.5 * GRAVITY_M_S2 * math.tan(math.radians(tilt_deg))
    return mission(path, speed_m_s, laps=laps, max_accel_m_s2=accel, name="aggressive")


def through_waypoints(waypoints: np.ndarray, speed_m_s: float = 3.0, closed: bool = False, laps: float = 1.0,
                      home_m: tuple[float, float] | None = None) -> Trajectory:
    """A smooth spline through `waypoints` (N×3 [m], world ENU), with take-off and landing."""
    return mission(waypoint_path(waypoints, closed), speed_m_s, laps=laps, home_m=home_m, name="waypoints")
