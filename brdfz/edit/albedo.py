"""The energy check of archive entries (the paper's Eq. 17), for ``brdfz info`` and the editors:
directional albedo a(wo) = int f_r(wi, wo) cos theta_i dwi, computed by ``brdfz.render.energy``
(a half-vector quadrature that resolves sharp peaks). ``brdfz info`` reports it down to grazing
angles (89.9 degrees), where a fitted network may invent energy that no interior angle shows.
"""

from __future__ import annotations

from ..render.energy import (  # noqa: F401 (re-exported: the edit space's quadrature and albedo)
    CHECK_N_PHI, CHECK_N_U, GRAZING_THETA_O_DEG, LUMA, N_PHI, N_U, THETA_O_DEG, Albedo, Quadrature,
    directional_albedo, quadrature,
)


def entry_albedo(entry, archive=None, grazing: bool = False) -> Albedo:
    """The albedo of a latent or mainnet archive entry (latent: its model must be available), at
    the edit space's angles (0-80 degrees), or ``grazing``: the encoder's energy check, down to
    89.9 degrees."""
    angles = (GRAZING_THETA_O_DEG, CHECK_N_U, CHECK_N_PHI) if grazing else (THETA_O_DEG,)
    from ..archive import LatentEntry, MainnetEntry
    from ..errors import BrdfzError
    from ..mainnet import mainnet_brdf

    if isinstance(entry, MainnetEntry):
        layers = entry.stored_layers()
        return directional_albedo(lambda a, b, c: mainnet_brdf(layers, a, b, c), *angles)
    if isinstance(entry, LatentEntry):
        from .space import space_for_entry

        return directional_albedo(space_for_entry(entry, archive).entry_brdf(entry), *angles)
    raise BrdfzError(f"entry {entry.name!r} ({entry.kind}) is not a BRDF")


def energy_warning(name: str, albedo: Albedo) -> str | None:
    """The warning text for a physically implausible material (a > 1), or None."""
    if albedo.plausible:
        return None
    return (f"entry {name!r} reflects more energy than it receives: directional albedo "
            f"{albedo.max:.3f} > 1 at theta_o = {albedo.argmax_theta_o:g} deg (physically implausible)")


def energy_info(entry, archive=None) -> dict:
    """``brdfz info`` fields of a BRDF entry: albedo_max and where; null with the reason if the
    entry's model is not available or cannot be run (info describes any readable archive)."""
    from ..errors import BrdfzError

    try:
        return entry_albedo(entry, archive, grazing=True).to_dict()
    except BrdfzError as e:
        return {"albedo_max": None, "albedo_unavailable": e.message}
    except Exception as e:  # e.g. an embedded model that ONNX Runtime cannot load
        why = (str(e).strip().splitlines() or [type(e).__name__])[-1][:200]
        return {"albedo_max": None, "albedo_unavailable": f"cannot evaluate the model: {why}"}


def energy_line(d: dict) -> str:
    """One line of ``brdfz info`` text for the fields of :func:`energy_info`."""
    if d.get("albedo_max") is None:
        return f"not computed ({d.get('albedo_unavailable', 'model unavailable')})"
    flag = " (> 1: reflects more than it receives)" if d["albedo_max"] > 1 else ""
    return f"max directional albedo {d['albedo_max']:.3f} at theta_o {d['albedo_max_theta_o_deg']:g} deg{flag}"
