"""Where a batch's entries go: one library, written in input order whatever order workers finish in.

Entries are placed in the library in input order. With ``checkpoint`` (``encode --update``), each
time the run of finished inputs from the first one grows, those entries are saved into the
library under its lock (:func:`brdfz.archive.storage.update_library`); an entry finished out of
order waits for the ones before it. So a batch killed at any moment leaves the library as it was
plus whole entries, always a prefix of the inputs, and a re-run with ``--update`` appends the rest
in the same places: the bytes equal those of an uninterrupted run. Without ``checkpoint`` the
library is written once, at the end.
"""

from __future__ import annotations

from ..archive import Archive, ModelEntry
from ..archive.storage import save_archive, update_library

_PENDING = object()


def place_entry(lib: Archive, entry) -> None:
    """Put ``entry`` into ``lib``: in place of an entry of the same name, else after the last
    non-model entry (embedded models stay at the end, where ``encode --embed-model`` puts them)."""
    if entry.name in lib or isinstance(entry, ModelEntry):
        lib.add(entry, replace=True)
        return
    at = len(lib.entries)
    while at > 0 and isinstance(lib.entries[at - 1], ModelEntry):
        at -= 1
    lib.add(entry)
    lib.entries.insert(at, lib.entries.pop())


class LibraryBatch:
    def __init__(self, path: str, count: int, model: ModelEntry | None, checkpoint: bool, force: bool,
                 wait: float):
        self.path, self.model, self.checkpoint, self.force, self.wait = path, model, checkpoint, force, wait
        self.slots = [_PENDING] * count
        self.saved = 0  # inputs [0, saved) are in the library (or failed, or skipped)
        self.written = False

    def settle(self, index: int, entry=None) -> None:
        """Input ``index`` is done: its entry, or None if it failed or was skipped."""
        self.slots[index] = entry
        if self.checkpoint:
            self._save_ready()

    def finish(self) -> None:
        if self.checkpoint:
            self._save_ready()
            return
        entries = [e for e in self.slots if e is not None and e is not _PENDING]
        if not entries:
            return  # nothing encoded: leave no output
        arc = Archive([])
        for e in entries:
            arc.add(e)
        if self.model is not None:
            arc.add(self.model)
        save_archive(arc, self.path, force=self.force, wait=self.wait)
        self.written = True

    def _save_ready(self) -> None:
        end = self.saved
        while end < len(self.slots) and self.slots[end] is not _PENDING:
            end += 1
        ready = [e for e in self.slots[self.saved:end] if e is not None]
        if ready:
            def put(lib):
                for e in ready:
                    place_entry(lib, e)
                if self.model is not None and not any(m.sha256 == self.model.sha256 for m in lib.models()):
                    lib.add(self.model)

            update_library(self.path, put, wait=self.wait)
            self.written = True
        self.saved = end
