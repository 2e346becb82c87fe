"""Two meshcat geometries that meshcat-python 0.3 lacks: an indexed triangle mesh with normals, a plane.

``g`` is the ``meshcat.geometry`` module (passed in, so this module imports without meshcat).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shoulder_pin.viz.meshes import TriMesh

__all__ = ["buffer_geometry", "plane_geometry"]

_BUFFER_CLASS: list[Any] = []
_PLANE_CLASS: list[Any] = []


def plane_geometry(g: Any, width: float, height: float) -> Any:
    """three.js ``PlaneGeometry`` (in the local x–y plane, facing +z, with texture coordinates)."""
    if not _PLANE_CLASS:

        class _Plane(g.Geometry):
            def __init__(self, width: float, height: float):
                super().__init__()
                self.width, self.height = width, height

            def lower(self, object_data: Any) -> dict:
                return {"uuid": self.uuid, "type": "PlaneGeometry", "width": self.width, "height": self.height,
                        "widthSegments": 1, "heightSegments": 1}

        _PLANE_CLASS.append(_Plane)
    return _PLANE_CLASS[0](float(width), float(height))


def buffer_geometry(g: Any, mesh: TriMesh) -> Any:
    """A meshcat geometry of a triangle mesh with vertex normals (so Phong shading works)."""
    if not _BUFFER_CLASS:

        class _Buffer(g.Geometry):
            def __init__(self, mesh: TriMesh):
                super().__init__()
                self.mesh = mesh

            def lower(self, object_data: Any) -> dict:
                m = self.mesh
                return {
                    "uuid": self.uuid,
                    "type": "BufferGeometry",
                    "data": {
                        "attributes": {
                            "position": g.pack_numpy_array(m.vertices.astype(np.float32).T),
                            "normal": g.pack_numpy_array(m.vertex_normals().astype(np.float32).T),
                        },
                        "index": g.pack_numpy_array(m.faces.astype(np.uint32).T),
                    },
                }

        _BUFFER_CLASS.append(_Buffer)
    return _BUFFER_CLASS[0](mesh)
