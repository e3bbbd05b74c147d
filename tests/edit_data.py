"""Latent archives of embedded analytic materials for the tests of brdfz.edit.

The tables are tabulated analytic BRDFs written as MERL files; their latents come from the
model's own encoder (ONNX Runtime), the mean of its posterior, as ``brdfz encode --no-refine``
stores them. Encoding goes through the runtime directly so that these tests depend on the model,
not on the encoder's CLI options.
"""

import os

from brdfz.archive import Archive, LatentEntry, write_archive
from brdfz.runtime.model import NPRuntime
from helpers import analytic_files, cached_analytic_table


def encode_analytic(folder, names, model=None, library=None):
    """Write NAME.binary and NAME.brdfz for each analytic material into ``folder`` (and ``library``
    with all); the encoder reads the session's table, the observations of the file it writes."""
    folder = str(folder)
    analytic_files(folder, list(names))
    rt = NPRuntime(model)
    entries = []
    for n in names:
        src = os.path.join(folder, f"{n}.binary")
        mu, _ = rt.encode(cached_analytic_table(n).to_observations())
        e = LatentEntry(n, mu, rt.sha256, rt.name, {"source_file": os.path.basename(src), "source_format": "merl"})
        write_archive(Archive([e]), os.path.join(folder, f"{n}.brdfz"), force=True)
        entries.append(e)
    if library:
        write_archive(Archive(entries), os.path.join(folder, library), force=True)
    return entries
