"""The twin's own table kinematics: what the gyro on the two-axis table feels, from rotations.

The analysis keeps its own closed forms for the same quantities; the twin builds them here by
composing rotation matrices instead and shares no code with it, so a geometry error on either
side shows up as a difference between true and assumed rate rather than cancelling end to end.
Conventions are those of docs/decisions/0001-table-geometry.md:

- Site frame ENU (x east, y north, z up); Earth turns about Omega_E (0, cos(lat), sin(lat)).
- Outer axis vertical, azimuth clockwise from north seen from above, i.e. a turn about down.
- Inner axis horizontal, carried by the outer gimbal, to the left of the mount's reference
  direction (west at azimuth 0); a positive inner angle pitches the mount normal toward the
  reference, i.e. a turn about that left-pointing axis.
- The fixture leans the sensitive axis `tilt` from the mount normal toward the reference: a
  fixed turn about the same inner-axis direction.
- Gyro body frame: z along the sensitive axis, x along the inner axis, y = z cross x.

A real table is set up only so well: its zero may point off north and its outer axis may lean off
the vertical. `TableAlignment` turns the whole table, base and all, in the site frame; the gyro
feels the turned geometry while the table's own angles (commands, read-backs) stay nominal.

All functions take angles in deg as numpy arrays (or scalars) and broadcast.
"""

import functools
from dataclasses import dataclass

import numpy as np

EARTH_RATE_DPH = 15.04107  # Earth's sidereal rotation, deg/h (DESIGN.md sensor facts)

UP = np.array([0.0, 0.0, 1.0])           # ENU
OUTER_AXIS = -UP                         # clockwise from above is a right-hand turn about down
INNER_AXIS_HOME = np.array([-1.0, 0.0, 0.0])  # ENU at outer = 0: west, left of north
# body axes in ENU with the table at home and no fixture tilt (columns x, y, z of the body)
BODY_HOME = np.column_stack((INNER_AXIS_HOME, np.cross(UP, INNER_AXIS_HOME), UP))


def rotation(axis: np.ndarray, angle_deg) -> np.ndarray:
    """Right-hand rotation by `angle_deg` about the unit vector `axis` (Rodrigues), (..., 3, 3)."""
    angle = np.radians(np.asarray(angle_deg, float))[..., None, None]
    cross = np.array([[0.0, -axis[2], axis[1]],
                      [axis[2], 0.0, -axis[0]],
                      [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * cross + (1.0 - np.cos(angle)) * (cross @ cross)


@dataclass(frozen=True)
class TableAlignment:
    """How the table stands in the site frame; all zero: exactly as the analysis assumes."""

    azimuth_offset_deg: float = 0.0     # the table's zero, clockwise from true north, deg
    outer_tilt_deg: float = 0.0         # the outer axis off the local vertical, deg
    outer_tilt_toward_deg: float = 0.0  # azimuth its top leans toward, clockwise from north, deg

    def matrix(self) -> np.ndarray:
        """Rotation from the nominal table frame to the site frame, (3, 3) (exactly I when aligned);
        read-only, computed once per alignment (the twin asks at every sub-step of a spinning table)."""
        return _alignment_matrix(self.azimuth_offset_deg, self.outer_tilt_deg, self.outer_tilt_toward_deg)


@functools.cache
def _alignment_matrix(azimuth_offset_deg: float, outer_tilt_deg: float, outer_tilt_toward_deg: float) -> np.ndarray:
    toward = np.radians(outer_tilt_toward_deg)
    lean_to = np.array([np.sin(toward), np.cos(toward), 0.0])  # ENU
    # a right-hand turn about up x lean_to carries up toward lean_to
    matrix = rotation(np.cross(UP, lean_to), outer_tilt_deg) @ rotation(OUTER_AXIS, azimuth_offset_deg)
    matrix.flags.writeable = False
    return matrix


ALIGNED = TableAlignment()


def body_to_enu(outer_deg, inner_deg, tilt_deg, alignment: TableAlignment = ALIGNED) -> np.ndarray:
    """Matrix whose columns are the gyro body axes in ENU, (..., 3, 3).

    Outer gimbal, then the inner gimbal it carries, then the fixture on the inner gimbal; the
    alignment turns the whole table in the site frame.
    """
    return (alignment.matrix() @ rotation(OUTER_AXIS, outer_deg) @ rotation(INNER_AXIS_HOME, inner_deg)
            @ rotation(INNER_AXIS_HOME, tilt_deg) @ BODY_HOME)


def sensitive_axis(outer_deg, inner_deg, tilt_deg, alignment: TableAlignment = ALIGNED) -> np.ndarray:
    """Unit vector of the sensitive axis (body z) in ENU, (..., 3)."""
    return body_to_enu(outer_deg, inner_deg, tilt_deg, alignment)[..., :, 2]


def earth_rate_on_axis(outer_deg, inner_deg, latitude_deg, tilt_deg,
                       alignment: TableAlignment = ALIGNED, body: np.ndarray | None = None) -> np.ndarray:
    """Earth's rotation seen on the sensitive axis, deg/h (`body`: body_to_enu of the same
    arguments, when the caller has it already)."""
    lat = np.radians(np.asarray(latitude_deg, float))[..., None]
    earth = EARTH_RATE_DPH * np.concatenate((np.zeros_like(lat), np.cos(lat), np.sin(lat)), axis=-1)
    if body is None:
        body = body_to_enu(outer_deg, inner_deg, tilt_deg, alignment)
    return np.sum(earth * body[..., :, 2], axis=-1)


def table_rate_on_axis(outer_deg, inner_deg, outer_rate_dps, inner_rate_dps,
                       tilt_deg) -> np.ndarray:
    """The table's own rotation seen on the sensitive axis, deg/h (rates in deg/s).

    The body turns with the outer rate about the vertical plus the inner rate about the inner
    axis, which the outer gimbal has carried to its current azimuth. Both are projected, not
    assumed: that the inner rate is never seen (ADR 0001) follows from the geometry here. A
    misaligned table turns the spin and the axis alike, so their product needs no alignment.
    """
    outer_rate = np.asarray(outer_rate_dps, float)[..., None]
    inner_rate = np.asarray(inner_rate_dps, float)[..., None]
    inner_axis = rotation(OUTER_AXIS, outer_deg) @ INNER_AXIS_HOME
    spin_dph = 3600.0 * (outer_rate * OUTER_AXIS + inner_rate * inner_axis)
    return np.sum(spin_dph * sensitive_axis(outer_deg, inner_deg, tilt_deg), axis=-1)


def up_in_body(outer_deg, inner_deg, tilt_deg, alignment: TableAlignment = ALIGNED,
               body: np.ndarray | None = None) -> np.ndarray:
    """The local vertical in the gyro body frame, (..., 3): where convection rises (`body` as in
    earth_rate_on_axis)."""
    if body is None:
        body = body_to_enu(outer_deg, inner_deg, tilt_deg, alignment)
    return np.swapaxes(body, -1, -2) @ UP
