"""Training of the neural-process model (needs the optional ``torch`` extra: pip install brdfz[train])."""
