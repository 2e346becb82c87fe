"""shoulder_pin.viz: the Meshcat viewer (optional extra ``viz``: ``pip install 'shoulder_pin[viz]'``).

Geometry (:mod:`~shoulder_pin.viz.scene`, :mod:`~shoulder_pin.viz.shapes`), colours
(:mod:`~shoulder_pin.viz.colors`) and mesh files (:mod:`~shoulder_pin.viz.meshes`) are plain numpy
and import without meshcat; :class:`ShoulderViewer` needs it and says how to install it. Quick start::

    import shoulder_pin as sp
    from shoulder_pin.viz import ShoulderViewer
    from shoulder_pin.statics.loads import HandLoad
    from shoulder_pin.statics import solve

    model = sp.load_model()
    posture = model.rhythm_posture(90, plane=30)
    with ShoulderViewer(model) as viewer:          # a private server on 127.0.0.1
        viewer.show(posture, solve(model, posture, [HandLoad(1.0)]), loads=[HandLoad(1.0)])
        viewer.save_html("shoulder.html")          # standalone, works offline
        print(viewer.url())
"""

from shoulder_pin.viz.colors import activation_colors, viridis
from shoulder_pin.viz.meshes import BODY_MESH_NAMES, MeshFileError, TriMesh, read_mesh, read_vtp, write_vtp
from shoulder_pin.viz.overlays import OLOArrow
from shoulder_pin.viz.scene import MESHCAT_FROM_THORAX
from shoulder_pin.viz.server import ServerError
from shoulder_pin.viz.viewer import MeshcatMissingError, ShoulderViewer

__all__ = [
    "BODY_MESH_NAMES",
    "MESHCAT_FROM_THORAX",
    "MeshFileError",
    "MeshcatMissingError",
    "OLOArrow",
    "ServerError",
    "ShoulderViewer",
    "TriMesh",
    "activation_colors",
    "read_mesh",
    "read_vtp",
    "viridis",
    "write_vtp",
]
