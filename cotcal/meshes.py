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
