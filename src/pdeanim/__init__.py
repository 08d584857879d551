"""pdeanim: Bloor-Wilson PDE surfaces and seamless cyclic animation.

The heavy modules are imported lazily, so ``import pdeanim`` and
``pdeanim --help`` stay fast.

>>> import pdeanim
>>> pdeanim.PDEPatch.__name__
'PDEPatch'
"""

__version__ = "0.1.0"

_LAZY = {
    "PDEPatch": ("pdeanim.pde.patch", "PDEPatch"),
    "PDEBody": ("pdeanim.pde.body", "PDEBody"),
    "Animation": ("pdeanim.animation", "Animation"),
    "PdeanimError": ("pdeanim.errors", "PdeanimError"),
    "load_curves": ("pdeanim.io.curves", "load_curves"),
    "save_curves": ("pdeanim.io.curves", "save_curves"),
}

__all__ = sorted(_LAZY) + ["__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'pdeanim' has no attribute {name!r}")
