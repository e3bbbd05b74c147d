"""``brdfz info|ls|add|extract|rm``: inspect and edit .brdfz archives (material libraries).

The verbs follow zip/tar/ar: ``add`` merges archives into a library (creating it), ``extract`` writes
a new archive with some entries (and the embedded models they need), ``rm`` deletes entries.
Edits hold the library's lock (``LIB.lock``) and rewrite it atomically; other outputs are never
overwritten without ``-f``.
"""

from __future__ import annotations

import json
import os

import click

from .common import emit_json, force_option, json_option, quiet_option, verbose_option, wait_option


def register(cli: click.Group) -> None:
    for cmd in (info_cmd, ls_cmd, add_cmd, extract_cmd, rm_cmd):
        cli.add_command(cmd)


def _fmt_bytes(n: int) -> str:
    return f"{n:,} B" if n < 10_000 else (f"{n / 1024:.1f} KiB" if n < 10 << 20 else f"{n / (1 << 20):.1f} MiB")


def entry_info(arc, e, size: int) -> dict:
    """JSON description of one entry (``brdfz info --json``)."""
    from ..archive import LatentEntry, MainnetEntry, ModelEntry

    d = {"name": e.name, "kind": e.kind, "size_bytes": size, "metadata": e.metadata}
    if isinstance(e, LatentEntry):
        model = arc.model_for(e)
        d.update(dim=e.dim, dtype=e.dtype, z=[float(v) for v in e.z], model_name=e.model_name,
                 model_sha256=e.model_hash.hex(), model_embedded=model is not None,
                 model_entry=model.name if model else None,
                 correction=None if e.correction is None else
                 {"kind": e.correction[0], "values": [float(v) for v in e.correction[1]]},
                 residual=None if e.residual is None else
                 {"dtype": e.residual.dtype, "widths": list(e.residual.widths), "params": e.residual.n_params,
                  "payload_bytes": len(e.residual.quantized_bytes)})
    elif isinstance(e, MainnetEntry):
        d.update(dtype=e.dtype, widths=list(e.widths), params=e.n_params,
                 quantization=_quantization(e.dtype), payload_bytes=len(e.quantized_bytes))
    elif isinstance(e, ModelEntry):
        d.update(format="onnx", sha256=e.sha256_hex, model_bytes=len(e.onnx_bytes),
                 used_by=[z.name for z in arc.latents() if z.matches_model(e.sha256)])
    else:
        d.update(kind_code=e.kind_code, optional=True, body_bytes=len(e.body))
    if isinstance(e, (LatentEntry, MainnetEntry)):
        from ..levels import level_of_entry

        errors = e.metadata.get("errors") if isinstance(e.metadata, dict) else None
        check = errors.get("check_psnr") if isinstance(errors, dict) else None
        d.update(level=level_of_entry(e), check_psnr=check if isinstance(check, (int, float)) else None)
    return d


def _quantization(dtype: str) -> str:
    return {"float32": "none (IEEE binary32)", "float16": "IEEE binary16 (round to nearest even)",
            "int8": "per-tensor float32 scale, value = scale * q, q in [-127, 127]",
            "mixed": "first and last layer float16; int8 matrices between them, a float16 scale per column; "
                     "float16 biases",
            "mixed8": "first layer float16; every other matrix int8 with a float16 scale per column, hidden "
                      "biases int8 with one float16 scale each, output bias float16"}[dtype]


def _read(path):
    from ..archive import read_archive

    return read_archive(path)


def _sizes(arc):
    return arc.sizes if arc.sizes is not None else arc.entry_sizes()


@click.command("info")
@click.argument("file", type=click.Path(dir_okay=False, allow_dash=True))
@json_option
def info_cmd(file, as_json):
    """Describe an archive: format version, then each entry (kind, size, shape, model, metadata)."""
    arc = _read(file)
    sizes = _sizes(arc)
    entries = [entry_info(arc, e, s) for e, s in zip(arc.entries, sizes)]
    from ..edit.albedo import energy_info, energy_line  # the energy check (paper Eq. 17)

    for e, d in zip(arc.entries, entries):
        if d["kind"] in ("latent", "mainnet"):
            d.update(energy_info(e, arc))
    total = (arc.header_size if arc.header_size is not None else len(arc.to_bytes()) - sum(sizes)) + sum(sizes)
    doc = {"path": file, "format": "brdfz", "format_version": "%d.%d" % arc.version, "file_bytes": total,
           "entry_count": len(arc), "self_contained": arc.is_self_contained(), "entries": entries}
    if as_json:
        emit_json(doc)
        return
    click.echo(f"{file}: brdfz archive, format {doc['format_version']}, {len(arc)} "
               f"entr{'y' if len(arc) == 1 else 'ies'}, {total:,} bytes"
               + ("" if not arc.latents() else (", self-contained" if doc["self_contained"] else ", needs external model(s)")))
    for i, d in enumerate(entries):
        click.echo(f"[{i}] {d['name']}")
        click.echo(f"    kind:      {d['kind']}" + (f" (code {d['kind_code']}, optional, skipped)" if d["kind"] == "unknown" else ""))
        click.echo(f"    size:      {d['size_bytes']:,} bytes")
        if d["kind"] == "latent":
            click.echo(f"    latent:    {d['dim']}-D {d['dtype']} [{', '.join(f'{v:.6g}' for v in d['z'])}]")
            if d["correction"]:
                click.echo(f"    correction: kind {d['correction']['kind']} "
                           f"[{', '.join(f'{v:.4g}' for v in d['correction']['values'])}]")
            if d["residual"]:
                r = d["residual"]
                click.echo(f"    residual:  {'-'.join(map(str, r['widths']))} ({r['params']:,} parameters), "
                           f"{r['dtype']}, added to the decoder's output")
            emb = f"embedded as '{d['model_entry']}'" if d["model_embedded"] else "not embedded"
            click.echo(f"    model:     {d['model_name'] or '(name not recorded)'} ({emb})")
            label = "sha256:   " if len(d["model_sha256"]) == 64 else "model id: "  # 2.0 stores 16 bytes
            click.echo(f"    {label} {d['model_sha256']}")
        elif d["kind"] == "mainnet":
            click.echo(f"    network:   {'-'.join(map(str, d['widths']))} ({d['params']:,} parameters), ReLU MLP")
            click.echo(f"    weights:   {d['dtype']}: {d['quantization']}")
        elif d["kind"] == "model":
            click.echo(f"    model:     ONNX, {d['model_bytes']:,} bytes decoded")
            click.echo(f"    sha256:    {d['sha256']}")
            click.echo(f"    used by:   {', '.join(d['used_by']) or '(no latent entry)'}")
        else:
            click.echo(f"    body:      {d['body_bytes']:,} bytes")
        if d.get("level") or d.get("check_psnr") is not None:
            check = "" if d.get("check_psnr") is None else f"CHECK renders {d['check_psnr']:.2f} dB"
            click.echo(f"    level:     {d.get('level') or '(not a ladder level)'}" + (f" ({check})" if check else ""))
        if "albedo_max" in d:
            click.echo(f"    energy:    {energy_line(d)}")
        if d["metadata"]:
            click.echo("    metadata:")
            for k in sorted(d["metadata"]):
                v = d["metadata"][k]
                # JSON-quote anything but plain printable text: metadata may hold terminal escapes
                text = v if isinstance(v, str) and v.isprintable() else json.dumps(v, sort_keys=True, separators=(", ", ": "))
                click.echo(f"      {k}: {text}")


def _detail(d: dict) -> str:
    if d["kind"] == "latent":
        return f"d={d['dim']} {d['model_name'] or d['model_sha256'][:16]}" + ("" if d["model_embedded"] else " (model not embedded)")
    if d["kind"] == "mainnet":
        return f"{d['dtype']} {'-'.join(map(str, d['widths']))}"
    if d["kind"] == "model":
        return f"onnx sha256:{d['sha256'][:16]}"
    return f"kind {d['kind_code']}"


@click.command("ls")
@click.argument("file", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-l", "long", is_flag=True, help="Long listing: kind, size in bytes, details, name.")
@json_option
def ls_cmd(file, long, as_json):
    """List entry names (one per line), like tar -t."""
    arc = _read(file)
    sizes = _sizes(arc)
    if as_json:
        emit_json([{"name": e.name, "kind": e.kind, "size_bytes": s} for e, s in zip(arc.entries, sizes)])
        return
    for e, s in zip(arc.entries, sizes):
        if long:
            d = entry_info(arc, e, s)
            click.echo(f"{e.kind:8s} {s:>9,d}  {_detail(d):40s} {e.name}")
        else:
            click.echo(e.name)


def _write(arc, path, force):
    from ..archive.storage import save_archive

    save_archive(arc, path, force=force)


def sorted_entries(entries) -> list:
    """The library order of ``add --sort``: BRDF (and unknown) entries by name, then embedded models by
    name. It depends only on the set of entries, so parts merged in any order give the same bytes."""
    from ..archive import ModelEntry

    return sorted(entries, key=lambda e: (isinstance(e, ModelEntry), e.name))


@click.command("add")
@click.argument("library", type=click.Path(dir_okay=False))
@click.argument("sources", nargs=-1, required=True, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("-f", "--force", is_flag=True, help="Replace entries of the same name already in LIBRARY.")
@click.option("--sort", "sort_entries", is_flag=True,
              help="Keep LIBRARY in name order (models last): the same entries give the same bytes "
                   "whatever order the sources are added in.")
@wait_option
@quiet_option
@verbose_option
@json_option
def add_cmd(library, sources, force, sort_entries, wait, quiet, verbose, as_json):
    """Add the entries of SOURCES (.brdfz archives) to LIBRARY, creating it if missing.

    Embedded models come along; a model already in LIBRARY (same SHA-256) is not added twice.
    A name already in LIBRARY is an error unless -f. Entries are appended in the order of SOURCES
    (or, with --sort, kept in name order). LIBRARY is locked while it is read, changed and rewritten
    atomically, so concurrent adds and removes all take effect.
    """
    from ..archive import Archive, InvalidEntryError, ModelEntry
    from ..archive.storage import update_library
    from ..errors import BrdfzError

    parts = [(src, _read(src)) for src in sources]  # read before locking: hold the lock briefly
    report = {"added": [], "replaced": [], "models_already_present": []}
    notes: list[str] = []

    def merge(lib):
        for key in report:
            report[key].clear()
        notes.clear()
        for src, arc in parts:
            for e in arc.entries:
                if isinstance(e, ModelEntry):
                    have = next((m for m in lib.models() if m.sha256 == e.sha256), None)
                    if have is not None:
                        report["models_already_present"].append(e.name)
                        notes.append(f"model {e.name!r} already in {library} as {have.name!r}")
                        continue
                replacing = e.name in lib
                if replacing and not force:
                    raise BrdfzError(f"entry {e.name!r} (from {src}) already exists; use -f to replace it", library)
                try:
                    lib.add(e, replace=force)
                except InvalidEntryError as err:
                    raise BrdfzError(err.message, src) from None
                report["replaced" if replacing else "added"].append(e.name)
                notes.append(f"{'replaced' if replacing else 'added'} {e.kind} {e.name!r} from {src}")
        if sort_entries:
            return Archive(sorted_entries(lib.entries))
        return None

    lib = update_library(library, merge, wait=wait)
    if as_json:
        emit_json({"library": library, **report, "entry_count": len(lib)})
    elif verbose and not quiet:
        for line in notes:
            click.echo(line, err=True)


@click.command("extract")
@click.argument("library", type=click.Path(dir_okay=False, allow_dash=True))
@click.argument("names", nargs=-1)
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False, allow_dash=True),
              help="Output archive ('-' for stdout).")
@force_option
@quiet_option
def extract_cmd(library, names, output, force, quiet):
    """Write a new archive holding the entries NAMES of LIBRARY (all if none) and the models they need."""
    from ..archive import Archive

    lib = _read(library)
    chosen = list(names) or lib.names()
    missing = [n for n in dict.fromkeys(chosen) if n not in lib]
    if missing:
        from ..archive import EntryNotFoundError

        raise EntryNotFoundError(f"entry {missing[0]!r} not found" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""), library)
    picked = {n for n in chosen}
    for n in list(picked):
        e = lib.get(n)
        if e.kind == "latent":
            m = lib.model_for(e)
            if m is not None:
                picked.add(m.name)
            elif not quiet:
                click.echo(f"brdfz: warning: {library}: model of {n!r} ({e.model_name}) is not embedded", err=True)
    out = Archive([e for e in lib.entries if e.name in picked])  # library order
    _write(out, output, force=force)


@click.command("rm")
@click.argument("library", type=click.Path(dir_okay=False))
@click.argument("names", nargs=-1, required=True)
@wait_option
@quiet_option
@verbose_option
@json_option
def rm_cmd(library, names, wait, quiet, verbose, as_json):
    """Remove entries from LIBRARY (locked, rewritten atomically). Every NAME must exist.

    Only the named entries go: an embedded model stays until it is named too.
    """
    from ..archive import EntryNotFoundError
    from ..archive.storage import update_library

    wanted = list(dict.fromkeys(names))

    def remove(lib):
        for n in wanted:  # all checked before any is removed: a missing name changes nothing
            if n not in lib:
                raise EntryNotFoundError(f"entry {n!r} not found", library)
        for n in wanted:
            lib.remove(n)

    lib = update_library(library, remove, wait=wait, create=False)
    if as_json:
        emit_json({"library": library, "removed": wanted, "entry_count": len(lib)})
    elif verbose and not quiet:
        for n in wanted:
            click.echo(f"removed {n!r} from {library}", err=True)
