"""Previews and figures: a numpy rasteriser, MP4/GIF/PNG writers and paper-style plots.

* :mod:`pdeanim.render.raster` -- :func:`render` (software z-buffer, smooth
  Lambert + Blinn-Phong shading, polyline overlays, several meshes), cameras
  (:func:`look_at`, :func:`fit_camera`) and the optional pyvista backend
  :func:`render_vtk`.
* :mod:`pdeanim.render.video` -- :func:`write_video` (.mp4, .gif, .png) and
  :func:`render_animation` (a seamless preview of a whole cycle).
* :mod:`pdeanim.render.plots` -- :func:`plot_spine_cycle`, :func:`filmstrip`,
  :func:`surface_picture`, :func:`side_by_side` (the paper's Figs. 1, 7, 9, 12-15).

Nothing here imports matplotlib, imageio or pyvista until it is used.
"""

from .plots import filmstrip, plot_spine_cycle, side_by_side, surface_picture
from .raster import VIEWS, Camera, Polyline, VtkScene, fit_camera, look_at, render, render_vtk, vertex_normals
from .video import VIDEO_FORMATS, animation_camera, render_animation, render_frames, write_video

__all__ = [
    "VIEWS", "VIDEO_FORMATS", "Camera", "Polyline", "look_at", "fit_camera", "vertex_normals", "render",
    "render_vtk", "VtkScene", "write_video", "render_frames", "render_animation", "animation_camera",
    "plot_spine_cycle", "filmstrip", "surface_picture", "side_by_side",
]
