"""brdfz materials in Mitsuba 3: the ``brdfz`` BSDF plugin, preview scenes, the Mitsuba bench.

    import brdfz.mitsuba
    brdfz.mitsuba.set_variant("llvm_ad_rgb")     # sets the variant and registers the plugin
    import mitsuba as mi
    scene = mi.load_dict({..., "shape": {"type": "sphere", "bsdf": {"type": "brdfz",
                          "filename": "lib.brdfz", "entry": "gold-paint"}}})

Needs ``pip install 'brdfz[render]'`` (Mitsuba 3.9.1); llvm variants need LLVM >= 16
(``brdfz.mitsuba.variants``), scalar_rgb runs anywhere.
"""

from __future__ import annotations

from .variants import MitsubaUnavailable, choose_variant, import_mitsuba, llvm_problem

__all__ = ["set_variant", "register", "MitsubaUnavailable", "choose_variant", "llvm_problem", "import_mitsuba"]


def register() -> None:
    """Register the ``brdfz`` BSDF with the current Mitsuba variant."""
    from . import plugin

    plugin.register()


def set_variant(variant: str | None = None, log=None) -> str:
    """Choose a variant (``choose_variant``: 'auto', or a name with the scalar fallback for llvm),
    then register the plugin with it. Returns the variant in use."""
    v = choose_variant(variant, log)
    import importlib

    from . import plugin

    # The plugin module binds the variant's types (mi.Float ...) at import: rebind after a change.
    plugin = importlib.reload(plugin)
    plugin.register()
    return v
