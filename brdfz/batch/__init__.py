"""Batches of per-input work (encode, decode, render) run in worker processes, surviving failures.

``workers`` runs tasks in a pool of spawned processes with the threads of each worker capped so N
workers share the cores without oversubscribing them; ``encode_job`` is the per-input encode a
worker runs; ``digest`` fingerprints an input and its settings so ``encode --update`` can skip
inputs already encoded; ``library_batch`` saves finished entries into a library as they come,
in input order, under the library's lock.
"""
