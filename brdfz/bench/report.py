"""Bench output: the summary table (stdout), markdown, JSON and the plot."""

from __future__ import annotations

import json

from ..fileio import atomic_output
from .curves import curve_data, markdown_section, save_png


def human_bytes(n: int) -> str:
    if n < 1024:
        return f"{n} B"
    for unit, div in (("KiB", 1024), ("MiB", 1024 ** 2), ("GiB", 1024 ** 3)):
        if n < div * 1024 or unit == "GiB":
            return f"{n / div:.1f} {unit}"
    return f"{n} B"


def _db(v) -> str:
    return "inf" if v is None else f"{v:.2f}"


def _rows(report: dict, per_material: bool = True, splits: bool = True):
    envs = [e["name"] for e in report["protocol"]["envmaps"]]
    header = ["material", "method", "bytes/BRDF", "shared"] + [f"PSNR {e}" for e in envs] + \
             ["table RMSE", "enc s", "dec s"]
    body = []
    if per_material:
        for r in report["results"]:
            if "error" in r:
                body.append([r["material"], r["method"], "error", "", *([""] * len(envs)), r["error"][:40], "", ""])
                continue
            body.append([r["material"], r["method"], f"{r['bytes']:,}", human_bytes(r["shared_bytes"]),
                         *[_db(r["psnr"][e]) for e in envs], f"{r['table_rmse']:.4f}",
                         f"{r['encode_s']:.2f}", f"{r['decode_s']:.2f}"])
    groups = [("MEAN", report["summary"])]
    if splits:
        groups += [(f"MEAN {sp}", rows) for sp, rows in (report.get("summary_by_split") or {}).items()]
    for label, rows in groups:
        for s in rows:
            body.append(_mean_row(label, s, envs))
    return header, body


def _mean_row(label, s, envs):
    return [f"{label} ({s['n']})", s["method"], f"{s['bytes']:,}", human_bytes(s["shared_bytes"]),
            *[_db(s["psnr"][e]) for e in envs], f"{s['table_rmse']:.4f}",
            f"{s['encode_s']:.2f}", f"{s['decode_s']:.2f}"]


def text_table(report: dict, per_material: bool = True) -> str:
    header, body = _rows(report, per_material)
    widths = [max(len(str(x)) for x in col) for col in zip(header, *body)] if body else [len(h) for h in header]
    right = set(range(2, len(header)))

    def line(cells):
        return "  ".join(str(c).rjust(w) if i in right else str(c).ljust(w)
                         for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    out = [line(header), line(["-" * w for w in widths])]
    prev = None
    for row in body:
        if prev is not None and row[0] != prev and (row[0].startswith("MEAN") or prev.startswith("MEAN")):
            out.append("")
        out.append(line(row))
        prev = row[0]
    lines = out + [""]
    for s in report.get("skipped", []):
        lines.append(f"skipped {s['name']}: {s['reason']}")
    for n in report.get("notes", []):
        lines.append(f"note: {n}")
    return "\n".join(lines).rstrip() + "\n"


def markdown(report: dict, curves_image: str | None = None) -> str:
    """The report as markdown; with a curve of two points or more (or ``curves_image``, the
    drawn figure's path relative to the markdown file), a PSNR-against-bytes section too."""
    m = report["machine"]
    p = report["protocol"]
    envs = ", ".join(f"{e['name']} ({e['lights']} lights)" for e in p["envmaps"])
    out = [
        "# brdfz bench results", "",
        f"- Date: {report['date']}",
        f"- Machine: {m['cpu']} ({m['cpu_count']} logical CPUs), {m['platform']}, Python {m['python']}, "
        f"numpy {m['numpy']}",
        f"- Command: `{report['command']}`",
        f"- Protocol: sphere {p['resolution']}x{p['resolution']}, {p['camera']}; environments: {envs}; "
        f"PSNR on {p['psnr']}; table error = {p['table_error']} (see benchmarks/PROTOCOL.md).",
        f"- Materials: {len(report['materials'])} "
        f"({_split_counts(report['materials'])})", "",
        "## Mean over materials", "",
    ]

    def md_table(per_material):
        header, body = _rows(report, per_material, splits=False)
        if not per_material:
            header = header[1:]
            body = [r[1:] for r in body]
        t = ["| " + " | ".join(header) + " |", "|" + "|".join("---" if i < (1 if not per_material else 2) else "---:"
                                                               for i in range(len(header))) + "|"]
        t += ["| " + " | ".join(str(c) for c in r) + " |" for r in body]
        return t

    out += md_table(False)
    out += ["", "Storage per the paper's Eq. 13: N x bytes/BRDF + shared (model, basis or decoder) once."]
    for split, rows in (report.get("summary_by_split") or {}).items():
        sub = dict(report, summary=rows)
        header, body = _rows(sub, per_material=False, splits=False)
        out += ["", f"### Mean over the {split} materials", "",
                "| " + " | ".join(header[1:]) + " |", "|---|" + "---:|" * (len(header) - 2)]
        out += ["| " + " | ".join(str(c) for c in r[1:]) + " |" for r in body]
    out += [""]
    curves = report.get("curves") or curve_data(report)
    if curves_image or any(len(f["points"]) > 1 for g in curves["groups"] for f in g["families"]):
        out += markdown_section(curves, curves_image)
    split_of = {m["name"]: m["split"] for m in report["materials"]}
    header, body = _rows(report, per_material=True, splits=False)
    body = [r for r in body if not str(r[0]).startswith("MEAN")]
    out += ["## Per material", "", "| " + " | ".join(["material", "split"] + header[1:]) + " |",
            "|---|---|---|" + "---:|" * (len(header) - 2)]
    out += ["| " + " | ".join([str(r[0]), split_of.get(r[0], "")] + [str(c) for c in r[1:]]) + " |" for r in body]
    if report.get("skipped") or report.get("notes"):
        out += ["", "## Notes", ""]
        out += [f"- skipped `{s['name']}`: {s['reason']}" for s in report.get("skipped", [])]
        out += [f"- {n}" for n in report.get("notes", [])]
    return "\n".join(out) + "\n"


def _split_counts(materials) -> str:
    counts: dict = {}
    for m in materials:
        counts[m["split"]] = counts.get(m["split"], 0) + 1
    return ", ".join(f"{v} {k}" for k, v in counts.items())


def to_json(report: dict) -> str:
    return json.dumps(report, indent=2, sort_keys=False, allow_nan=False) + "\n"


def write_text(path: str, text: str, force: bool = False) -> None:
    with atomic_output(path, force=force) as f:
        f.write(text.encode("utf-8"))


def plot_available() -> bool:
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        return False
    return True


def write_plot(report: dict, path: str, force: bool = False) -> bool:
    """Per-material PSNR bars and mean PSNR vs bytes per BRDF; False when matplotlib is missing."""
    if not plot_available():
        return False
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = [r for r in report["results"] if "error" not in r]
    mats = [m["name"] for m in report["materials"]]
    methods = [s["method"] for s in report["summary"]]
    envs = [e["name"] for e in report["protocol"]["envmaps"]]

    def mean_psnr(r):
        vals = [r["psnr"][e] for e in envs]
        return float("nan") if any(v is None for v in vals) else float(np.mean(vals))

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(max(10, 1.2 * len(mats) + 6), 4.8),
                                   gridspec_kw={"width_ratios": [max(2, len(mats) / 3), 1.4]})
    width = 0.8 / max(1, len(methods))
    x = np.arange(len(mats))
    for k, name in enumerate(methods):
        vals = [next((mean_psnr(r) for r in rows if r["method"] == name and r["material"] == m), np.nan)
                for m in mats]
        ax1.bar(x + (k - (len(methods) - 1) / 2) * width, vals, width, label=name)
    ax1.set_xticks(x)
    ax1.set_xticklabels(mats, rotation=60, ha="right", fontsize=7)
    ax1.set_ylabel(f"PSNR (dB), mean over {', '.join(envs)}")
    ax1.set_title("Rendering PSNR per material")
    ax1.legend(fontsize=7, ncol=2)
    for s in report["summary"]:
        vals = [s["psnr"][e] for e in envs]
        if any(v is None for v in vals):
            continue
        ax2.scatter([s["bytes"]], [np.mean(vals)])
        ax2.annotate(s["method"], (s["bytes"], np.mean(vals)), fontsize=7, xytext=(3, 3),
                     textcoords="offset points")
    ax2.set_xscale("log")
    ax2.set_xlabel("bytes per BRDF (shared model/basis not included)")
    ax2.set_ylabel("mean PSNR (dB)")
    ax2.set_title("PSNR vs size")
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    save_png(fig, path, force)
    return True
