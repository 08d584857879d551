"""pdeanim.viewer: a local three.js page that plays pdeanim's .glb loops.

:class:`~pdeanim.viewer.server.ViewerServer` serves the page, three.js (from a local
``node_modules``, see :func:`~pdeanim.viewer.server.find_three`) and only the files it was
given, on 127.0.0.1. The command line is ``pdeanim view FILE.glb [FILE2.glb ...]``.

Page query parameters: ``t=SECONDS`` (paused, deterministic still via ``mixer.setTime``),
``loop=once`` (clamp at the closing key instead of wrapping, so ``t=T`` shows the key at T),
``speed=X``, ``wireframe=1``, ``spine=0|1``, ``floor=0``, ``inplace=0`` (a forward walk as
stored), ``view=iso|side|top|front``, ``fit=shared`` (one scale for all views), ``hud=0``
(canvas only), ``files=0,2`` (a subset). When loaded it sets ``window.__viewer.ready = true``
and ``document.title = 'ready'``. See ``docs/viewer.md``.
"""

from .server import STATIC_DIR, ViewerServer, check_model_file, find_three

__all__ = ["ViewerServer", "find_three", "check_model_file", "STATIC_DIR"]
