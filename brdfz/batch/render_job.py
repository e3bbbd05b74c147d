"""One entry of ``brdfz render``: render it with Mitsuba and write its image (or return the pixels
for the contact sheet)."""

from __future__ import annotations

from dataclasses import dataclass

_ENVMAPS: dict = {}  # envmap spec -> Envmap, loaded once per worker


@dataclass(frozen=True)
class RenderJob:
    path: str
    entry: str | None  # None: the one table of a MERL file
    envmap: str
    resolution: int
    spp: int
    seed: int
    sampling: str
    variant: str  # the concrete variant the command chose (workers make no choice of their own)
    target: str | None  # None: the image is returned, for the contact sheet
    force: bool


def render_job(job: RenderJob) -> dict:
    from ..bench.envmap import load_envmap
    from ..mitsuba import import_mitsuba, set_variant
    from ..mitsuba.preview import render_preview, write_image
    from .workers import cap_drjit_threads

    if import_mitsuba().variant() != job.variant:
        set_variant(job.variant)
    cap_drjit_threads()  # before the first scene: Embree sizes its own pool from Dr.Jit's then
    if job.envmap not in _ENVMAPS:
        _ENVMAPS[job.envmap] = load_envmap(job.envmap)
    p = render_preview(job.path, job.entry, _ENVMAPS[job.envmap], job.resolution, job.spp, job.seed, job.sampling)
    row = {"entry": p.name, "kind": p.kind, "seconds": round(p.seconds, 3), "output": job.target}
    if job.target is None:
        row["image"] = p.image
    else:
        write_image(job.target, p.image, job.force)
    return row
