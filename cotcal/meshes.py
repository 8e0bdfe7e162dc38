"""Wall geometry generated with numpy and written with meshio as ASCII STL.

LIGGGHTS reads STL only (its VTK reader rejects standard legacy files, see the notes), and a
binary STL whose header starts with "solid" is misread, so cotcal always writes ASCII STL.
"""

from __future__ import annotations

import io

import meshio
import numpy as np


def box(center, size) -> meshio.Mesh:
    """Closed axis-aligned box (12 triangles, outward normals). ``size`` = (lx, ly, lz), m."""
    c = np.asarray(center, float)
    h = np.asarray(size, float) / 2.0
    corners = np.array(
        [[sx, sy, sz] for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)], float
    ) * h + c
    # corner index = ix + 2 iy + 4 iz
    faces = [
        (0, 2, 3), (0, 3, 1),  # bottom z-
        (4, 5, 7), (4, 7, 6),  # top z+
        (0, 1, 5), (0, 5, 4),  # y-
        (2, 6, 7), (2, 7, 3),  # y+
        (0, 4, 6), (0, 6, 2),  # x-
        (1, 3, 7), (1, 7, 5),  # x+
    ]
    return meshio.Mesh(corners, [("triangle", np.array(faces))])


def rectangle(center, size_xy) -> meshio.Mesh:
    """Horizontal rectangle (2 triangles, normal +z)."""
    c = np.asarray(center, float)
    hx, hy = np.asarray(size_xy, float) / 2.0
    pts = c + np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]])
    return meshio.Mesh(pts, [("triangle", np.array([(0, 1, 2), (0, 2, 3)]))])


def merge(*meshes: meshio.Mesh) -> meshio.Mesh:
    points, cells, offset = [], [], 0
    for mesh in meshes:
        points.append(mesh.points)
        cells.append(mesh.cells_dict["triangle"] + offset)
        offset += len(mesh.points)
    return meshio.Mesh(np.vstack(points), [("triangle", np.vstack(cells))])


def rotated(mesh: meshio.Mesh, axis: str, angle_rad: float, origin=(0.0, 0.0, 0.0)) -> meshio.Mesh:
    """Rigid rotation about a coordinate axis through ``origin`` (right-handed)."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    mats = {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }
    o = np.asarray(origin, float)
    pts = (mesh.points - o) @ mats[axis].T + o
    return meshio.Mesh(pts, [("triangle", mesh.cells_dict["triangle"])])


def stl_text(mesh: meshio.Mesh) -> str:
    """ASCII STL text of a triangle mesh (deterministic, so point hashes are stable)."""
    buffer = io.StringIO()
    rounded = meshio.Mesh(np.round(mesh.points, 9), mesh.cells)
    meshio.write(buffer, rounded, file_format="stl", binary=False)
    return buffer.getvalue()


def funnel(outlet_diameter: float, half_angle_deg: float, height: float, *,
           outlet_z: float = 0.0, segments: int = 48) -> meshio.Mesh:
    """Open conical frustum (a funnel) with a vertical axis through x = y = 0.

    Parameters
    ----------
    outlet_diameter : float, m
        Diameter of the lower (outlet) rim.
    half_angle_deg : float, degrees
        Wall angle from the vertical (30° = a 60° included cone angle).
    height : float, m
        Vertical extent of the wall; the upper rim has diameter
        ``outlet_diameter + 2 · height · tan(half_angle)``.
    outlet_z : float, m
        Height of the outlet plane.
    segments : int
        Facets around the circumference (2 triangles each; 48 → 96 triangles).

    Returns
    -------
    meshio.Mesh
        ``2 · segments`` triangles, no top or bottom cap. Vertex rings lie on the exact circles,
        so the polygonal outlet is slightly narrower between vertices (by ``1 − cos(π/segments)``,
        0.2 % at 48 segments).
    """
    if not outlet_diameter > 0 or not height > 0 or not 0 <= half_angle_deg < 90:
        raise ValueError("funnel needs outlet_diameter > 0, height > 0, 0 <= half_angle < 90")
    if segments < 3:
        raise ValueError("funnel needs at least 3 segments")
    r0 = outlet_diameter / 2.0
    r1 = r0 + height * np.tan(np.radians(half_angle_deg))
    phi = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(segments)])
    bottom = ring * [r0, r0, 0.0] + [0.0, 0.0, outlet_z]
    top = ring * [r1, r1, 0.0] + [0.0, 0.0, outlet_z + height]
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = np.vstack([np.column_stack([i, j, segments + j]),
                       np.column_stack([i, segments + j, segments + i])])
    return meshio.Mesh(np.vstack([bottom, top]), [("triangle", faces)])


# ----------------------------------------------------------------------------- spread test machine
def _quad(p0, p1, p2, p3) -> meshio.Mesh:
    """Planar quadrilateral p0-p1-p2-p3 (in order around its edge) as 2 triangles."""
    pts = np.array([p0, p1, p2, p3], float)
    return meshio.Mesh(pts, [("triangle", np.array([(0, 1, 2), (0, 2, 3)]))])


def open_box(length: float, width: float, height: float, *, floor_z: float,
             outlet_x: float = 0.0) -> meshio.Mesh:
    """Open-topped box with no front wall: the vibrating trough of the spread test.

    The floor spans ``x ∈ [outlet_x − length, outlet_x]``, ``y ∈ [−width/2, width/2]`` at
    ``z = floor_z``; walls of ``height`` stand at the back (x = outlet_x − length) and both
    sides; the front (x = outlet_x) is open towards the baffle. 8 triangles, metres.
    """
    x0, x1, hy, z0, z1 = outlet_x - length, outlet_x, width / 2.0, floor_z, floor_z + height
    return merge(
        _quad((x0, -hy, z0), (x1, -hy, z0), (x1, hy, z0), (x0, hy, z0)),  # floor
        _quad((x0, -hy, z0), (x0, hy, z0), (x0, hy, z1), (x0, -hy, z1)),  # back
        _quad((x0, -hy, z0), (x0, -hy, z1), (x1, -hy, z1), (x1, -hy, z0)),  # side y-
        _quad((x0, hy, z0), (x1, hy, z0), (x1, hy, z1), (x0, hy, z1)),  # side y+
    )


def baffle(length: float, width: float, angle_deg: float, *, lip_x: float, lip_z: float,
           side_height: float = 0.0) -> meshio.Mesh:
    """Plate hinged at the box lip, sloping down towards +x at ``angle_deg`` below horizontal.

    With ``side_height > 0`` the plate has vertical side walls of that height above its edges
    (so material cannot fall off sideways). 2 or 6 triangles, metres.
    """
    a = np.radians(angle_deg)
    x1, z1 = lip_x + length * np.cos(a), lip_z - length * np.sin(a)
    hy = width / 2.0
    parts = [_quad((lip_x, -hy, lip_z), (x1, -hy, z1), (x1, hy, z1), (lip_x, hy, lip_z))]
    if side_height > 0:
        for y in (-hy, hy):
            parts.append(_quad((lip_x, y, lip_z), (x1, y, z1), (x1, y, z1 + side_height),
                               (lip_x, y, lip_z + side_height)))
    return merge(*parts)


def belt(x_start: float, length: float, width: float, *, z: float = 0.0) -> meshio.Mesh:
    """Flat conveyor surface from ``x_start`` to ``x_start + length`` (2 triangles, normal +z)."""
    hy = width / 2.0
    x1 = x_start + length
    return _quad((x_start, -hy, z), (x1, -hy, z), (x1, hy, z), (x_start, hy, z))


def belt_frame(x_start: float, length: float, width: float, skirt_height: float, *,
               catch_z: float, catch_extent: tuple[float, float, float, float],
               catch_wall: float = 0.15) -> meshio.Mesh:
    """Static frame around the belt: two side skirts plus a walled catch tray under everything.

    The skirts stand on the belt edges (``y = ±width/2``, ``z ∈ [0, skirt_height]``) over the
    belt length. The catch floor at ``catch_z`` (below the belt) spans
    ``catch_extent = (xmin, xmax, ymin, ymax)`` with walls ``catch_wall`` high on its four edges,
    so a particle that leaves the belt at its end or spills anywhere is kept and counted instead
    of sliding out of the domain. 14 triangles, metres.
    """
    hy = width / 2.0
    x1 = x_start + length
    xa, xb, ya, yb = catch_extent
    zc, zt = catch_z, catch_z + catch_wall
    return merge(
        _quad((x_start, -hy, 0.0), (x1, -hy, 0.0), (x1, -hy, skirt_height),
              (x_start, -hy, skirt_height)),
        _quad((x_start, hy, 0.0), (x_start, hy, skirt_height), (x1, hy, skirt_height),
              (x1, hy, 0.0)),
        _quad((xa, ya, zc), (xb, ya, zc), (xb, yb, zc), (xa, yb, zc)),
        _quad((xa, ya, zc), (xa, yb, zc), (xa, yb, zt), (xa, ya, zt)),
        _quad((xb, ya, zc), (xb, ya, zt), (xb, yb, zt), (xb, yb, zc)),
        _quad((xa, ya, zc), (xa, ya, zt), (xb, ya, zt), (xb, ya, zc)),
        _quad((xa, yb, zc), (xb, yb, zc), (xb, yb, zt), (xa, yb, zt)),
    )


def gate(length: float, width: float, angle_deg: float, *, hinge_x: float,
         hinge_z: float, wall_top_z: float | None = None) -> meshio.Mesh:
    """Throttling gate of the spread box: a plate hinged at ``(hinge_x, hinge_z)`` above the
    outlet lip, sloping DOWN into the box (towards −x) at ``angle_deg`` below horizontal.

    Its lower edge, at ``x = hinge_x − length·cos a``, ``z = hinge_z − length·sin a``, leaves
    the gap through which the vibration must convey the material; a steeper angle gives a
    narrower gap. Full ``width`` (it spans the box between the side walls). With
    ``wall_top_z`` a vertical wall rises from the lower edge to that height, so material piled
    behind the gate cannot climb onto the plate and leave over the hinge. 2 or 4 triangles, m.
    """
    a = np.radians(angle_deg)
    x0, z0 = hinge_x - length * np.cos(a), hinge_z - length * np.sin(a)
    hy = width / 2.0
    parts = [_quad((x0, -hy, z0), (hinge_x, -hy, hinge_z), (hinge_x, hy, hinge_z), (x0, hy, z0))]
    if wall_top_z is not None and wall_top_z > z0:
        parts.append(_quad((x0, -hy, z0), (x0, hy, z0), (x0, hy, wall_top_z),
                           (x0, -hy, wall_top_z)))
    return merge(*parts)


def vertical_gate(x: float, width: float, *, bottom_z: float, top_z: float) -> meshio.Mesh:
    """Metering gate of the spread feeder: a vertical plate across the box at ``x``.

    It spans ``y ∈ [−width/2, width/2]`` and ``z ∈ [bottom_z, top_z]``; the gap between the box
    floor and ``bottom_z`` is the feeder's outlet. 2 triangles, metres.
    """
    hy = width / 2.0
    return _quad((x, -hy, bottom_z), (x, hy, bottom_z), (x, hy, top_z), (x, -hy, top_z))


# ----------------------------------------------------------------------------- case-defined tests
def cylinder(radius: float, height: float, *, bottom_z: float = 0.0, closed_bottom: bool = False,
             segments: int = 48) -> meshio.Mesh:
    """Vertical open tube round the z axis (a lifting cylinder), or a cup with ``closed_bottom``.

    ``2 · segments`` wall triangles, plus ``segments`` floor triangles for a cup; metres. The
    vertices lie on the circle of ``radius``: between them the wall is up to
    ``1 − cos(π/segments)`` (0.2 % at 48) closer to the axis.
    """
    diameter = 2.0 * radius
    tube = funnel(diameter, 0.0, height, outlet_z=bottom_z, segments=segments)
    if not closed_bottom:
        return tube
    phi = 2.0 * np.pi * np.arange(segments) / segments
    ring = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(segments)]) * [
        diameter / 2, diameter / 2, 0.0] + [0.0, 0.0, bottom_z]
    pts = np.vstack([[[0.0, 0.0, bottom_z]], ring])
    i = np.arange(segments) + 1
    floor = meshio.Mesh(pts, [("triangle", np.column_stack([np.zeros(segments, int), i,
                                                              i % segments + 1]))])
    return merge(tube, floor)


def _generators():
    from cotcal.specs import REQUIRED, Setting

    length = "m"
    return {
        "rectangle": (lambda center, size: rectangle(center, size), {
            "center": Setting("vector3", [0.0, 0.0, 0.0], "centre, m"),
            "size": Setting("size2", REQUIRED, "[length x, width y], m")}),
        "box": (lambda center, size: box(center, size), {
            "center": Setting("vector3", [0.0, 0.0, 0.0], "centre, m"),
            "size": Setting("size3", REQUIRED, "[lx, ly, lz], m (a closed box)")}),
        "funnel": (lambda outlet_diameter, cone_half_angle_deg, height, outlet_z: funnel(
            outlet_diameter, cone_half_angle_deg, height, outlet_z=outlet_z), {
            "outlet_diameter": Setting("positive", REQUIRED, length),
            "cone_half_angle_deg": Setting("nonnegative", REQUIRED, "wall from the vertical, deg"),
            "height": Setting("positive", REQUIRED, length),
            "outlet_z": Setting("float", 0.0, "height of the outlet plane, m")}),
        "cylinder": (lambda radius, height, bottom_z, closed_bottom: cylinder(
            radius, height, bottom_z=bottom_z, closed_bottom=closed_bottom), {
            "radius": Setting("positive", REQUIRED, "inner radius, m"),
            "height": Setting("positive", REQUIRED, length),
            "bottom_z": Setting("float", 0.0, "height of the lower rim, m"),
            "closed_bottom": Setting("bool", False, "true: a cup (a floor at bottom_z)")}),
    }


def generated_mesh(table: dict) -> meshio.Mesh:
    """The mesh a case's ``{generator = "...", ...settings}`` table describes (settings checked
    by :func:`check_generator`)."""
    settings = dict(table)
    function, _ = _generators()[settings.pop("generator")]
    return function(**check_generator(table)[1])


def check_generator(table: dict) -> tuple[str, dict]:
    """(generator name, checked settings) of a mesh table, or ValueError naming what is wrong."""
    from cotcal.specs import check_settings

    generators = _generators()
    name = table.get("generator")
    if not isinstance(name, str) or name not in generators:  # a list is unhashable: no TypeError
        raise ValueError(f"unknown mesh generator {name!r}; known: {', '.join(generators)} "
                         "(or give an STL file beside the case as a string)")
    settings = {k: v for k, v in table.items() if k != "generator"}
    checked = check_settings(f"mesh generator {name!r}", generators[name][1], settings)
    if name == "funnel" and not checked["cone_half_angle_deg"] < 90:
        raise ValueError("mesh generator 'funnel', setting `cone_half_angle_deg`: expected < 90")
    return name, checked
