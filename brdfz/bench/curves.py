"""PSNR against bytes per entry: one curve per method family, one panel per environment and set.

A family is a registered method and the concrete names it expands to (``pca`` -> ``pca-k1 ..``,
``brdfz-level`` -> ``brdfz-level-tiny .. -max``); a method of no family is a one-point family of
its own. Each point is the mean over a set's materials of one method's bytes per entry and PSNR
per environment. Shared data (a decoder, a basis) is stored once per library, so it is kept apart
from the bytes per entry: on each point and in the legend, never on the x axis.

The curve data (:func:`curve_data`) is what ``brdfz bench --json`` stores under ``curves``; the
SVG writer needs nothing but the standard library, the PNG one needs matplotlib.
``benchmarks/size_curve.py`` draws its points with the same writer.
"""

from __future__ import annotations

import io
import math
from xml.sax.saxutils import escape, quoteattr

import numpy as np

from ..fileio import atomic_output

X_LABEL = "bytes per entry (log scale; shared data apart)"
Y_LABEL = "mean rendering PSNR (dB)"

COLORS = {"brdfz-level": "#d62728", "pca": "#1f77b4", "paper-np": "#2ca02c", "npf": "#9467bd",
          "brdfz-mainnet": "#ff7f0e", "brdfz-latent": "#8c564b"}
PALETTE = ("#e377c2", "#17becf", "#bcbd22", "#7f7f7f", "#393b79", "#637939", "#8c6d31", "#843c39")


# --- the data ------------------------------------------------------------------------------------


def mean_psnr(rows: list[dict], envs) -> dict:
    """Mean PSNR of result rows per environment (None where any row has none), as reports show it."""
    out = {}
    for e in envs:
        vals = [r["psnr"][e] for r in rows]
        out[e] = None if any(v is None for v in vals) else round(float(np.mean(vals)), 4)
    return out

def point_label(method: str, family: str) -> str:
    """``pca-k3`` in family ``pca`` -> ``k3``; a method that is its own family keeps its name."""
    if method != family and method.startswith(family + "-"):
        return method[len(family) + 1:]
    return method


def curve_data(report: dict) -> dict:
    """The curves of a bench report: per set (the materials' splits: held-out, train, rgl, user,
    ...), per family, one point per method: mean bytes per entry, largest shared bytes,
    mean PSNR per environment (None when a material's is infinite), and how many materials.

    Rows without bytes (failed encodes, Mitsuba's noise-floor rows) have no place on a log axis."""
    envs = [e["name"] for e in report["protocol"]["envmaps"]]
    family = {m["name"]: m.get("family", m["name"]) for m in report["methods"]}
    splits: dict = {}
    for m in report["materials"]:
        splits.setdefault(m["split"], []).append(m["name"])
    groups = []
    for set_name, names in splits.items():
        members = set(names)
        families: dict = {}
        for method in family:
            rows = [r for r in report["results"] if r["method"] == method and r["material"] in members
                    and "error" not in r and r.get("bytes", 0) > 0]
            if not rows:
                continue
            psnr = mean_psnr(rows, envs)
            fam = family[method]
            families.setdefault(fam, []).append({
                "method": method, "label": point_label(method, fam),
                "bytes": round(float(np.mean([r["bytes"] for r in rows])), 1),
                "shared_bytes": int(max(r["shared_bytes"] for r in rows)), "psnr": psnr, "n": len(rows)})
        fams = [{"family": f, "points": sorted(p, key=lambda q: q["bytes"])} for f, p in families.items()]
        groups.append({"name": set_name, "materials": names,
                       "families": [dict(f, shared=shared_text(f["points"])) for f in fams]})
    return {"x": X_LABEL, "y": Y_LABEL, "environments": envs, "groups": groups}


def decimal_bytes(n: float) -> str:
    """Decimal units, as the axis ticks sit at powers of ten."""
    for unit, div in (("GB", 1e9), ("MB", 1e6), ("KB", 1e3)):
        if n >= div:
            return f"{n / div:.3g} {unit}"
    return f"{n:.0f} B"


def shared_text(points: list) -> str:
    """What a family shares, per point when its points differ: 'shared 3.23 MB (tiny); none
    (small, default)', 'shared 4.39 MB (k1) .. 8.77 MB (k2)'."""
    values = [p["shared_bytes"] for p in points]
    if not any(values):
        return "no shared data"
    if len(set(values)) == 1:
        return f"shared {decimal_bytes(values[0])}"
    by: dict = {}
    for p in points:
        by.setdefault(p["shared_bytes"], []).append(p["label"])
    if len(by) == 2 or len(points) == 2:
        return "shared " + "; ".join(f"{decimal_bytes(v) if v else 'none'} ({', '.join(labels)})"
                                     for v, labels in by.items())
    return f"shared {decimal_bytes(values[0])} ({points[0]['label']}) .. {decimal_bytes(values[-1])} ({points[-1]['label']})"


def _cut(title: str, chars: int) -> str:
    """A title (the command, its paths may be long) cut to the figure's width."""
    return title if len(title) <= chars else title[:chars - 1] + "\u2026"


def family_colors(curves: dict) -> dict:
    colors, spare = {}, iter(PALETTE * 4)
    for g in curves["groups"]:
        for f in g["families"]:
            if f["family"] not in colors:
                colors[f["family"]] = COLORS.get(f["family"]) or next(spare)
    return colors


def legend_entries(curves: dict) -> list[tuple[str, str]]:
    """(family, 'title: shared ...') for every family, its points taken from every set."""
    seen: dict = {}
    for g in curves["groups"]:
        for f in g["families"]:
            seen.setdefault(f["family"], (f.get("title") or f["family"], []))[1].extend(f["points"])
    out = []
    for fam, (title, pts) in seen.items():
        uniq = {p["label"]: p for p in pts}  # the same point in several sets shares the same data
        out.append((fam, f"{title}: {shared_text(sorted(uniq.values(), key=lambda p: p['bytes']))}"))
    return out


def _x_range(curves):
    b = [p["bytes"] for g in curves["groups"] for f in g["families"] for p in f["points"] if p["bytes"] > 0]
    if not b:
        return 0, 1
    lo, hi = math.floor(math.log10(min(b))), math.ceil(math.log10(max(b)))
    return lo, max(hi, lo + 1)


def _y_range(group, envs):
    ys = [p["psnr"][e] for f in group["families"] for p in f["points"] for e in envs if p["psnr"].get(e) is not None]
    if not ys:
        return 0, 10, 5
    lo, hi = math.floor(min(ys) / 5) * 5, math.ceil(max(ys) / 5) * 5
    hi = max(hi, lo + 5)
    return lo, hi, 5 if hi - lo <= 60 else 10


# --- SVG -----------------------------------------------------------------------------------------

PANEL_W, PANEL_H, MARGIN_L, MARGIN_T, GAP_X, GAP_Y = 330, 240, 50, 30, 50, 60


def svg_text(curves: dict, title: str = "") -> str:
    """The curves as a standalone SVG: rows = sets, columns = environments, x = log10 bytes per
    entry with a tick at every power of ten, y = mean PSNR; one polyline per family per panel
    (``data-family``), its points as circles with a tooltip."""
    envs = curves["environments"]
    groups = curves["groups"]
    colors = family_colors(curves)
    legend = legend_entries(curves)
    x0, x1 = _x_range(curves)
    top = MARGIN_T + (18 if title else 0)
    W = max(MARGIN_L + len(envs) * (PANEL_W + GAP_X), 720)  # room for the legend's lines
    H = top + len(groups) * (PANEL_H + GAP_Y) + 14 * len(legend) + 4
    parts = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" '
             f'font-family="sans-serif" font-size="11">', f'<rect width="{W}" height="{H}" fill="white"/>']
    if title:
        parts.append(f'<title>{escape(title)}</title><text x="{MARGIN_L}" y="16" font-size="12">'
                     f'{escape(_cut(title, (W - MARGIN_L) // 7))}</text>')
    for gi, g in enumerate(groups):
        lo, hi, step = _y_range(g, envs)
        for ei, env in enumerate(envs):
            ox, oy = MARGIN_L + ei * (PANEL_W + GAP_X), top + gi * (PANEL_H + GAP_Y)

            def X(b, ox=ox):
                return ox + (math.log10(b) - x0) / (x1 - x0) * PANEL_W

            def Y(v, oy=oy, lo=lo, hi=hi):
                return oy + PANEL_H - (v - lo) / (hi - lo) * PANEL_H

            n = len(g["materials"])
            parts.append(f'<g class="panel" data-set={quoteattr(g["name"])} data-environment={quoteattr(env)}>')
            parts.append(f'<rect x="{ox}" y="{oy}" width="{PANEL_W}" height="{PANEL_H}" fill="none" stroke="#888"/>')
            parts.append(f'<text x="{ox + PANEL_W / 2}" y="{oy - 8}" text-anchor="middle">'
                         f'{escape(g["name"])} ({n} material{"s" * (n != 1)}), {escape(env)}</text>')
            parts.append(f'<g class="x-axis" data-scale="log10" data-min="{10 ** x0:g}" data-max="{10 ** x1:g}">')
            for d in range(x0, x1 + 1):
                x = X(10.0 ** d)
                parts.append(f'<line class="tick" data-value="{10 ** d:g}" x1="{x:.2f}" y1="{oy}" x2="{x:.2f}" '
                             f'y2="{oy + PANEL_H}" stroke="#eee"/>')
                parts.append(f'<text x="{x:.2f}" y="{oy + PANEL_H + 14}" text-anchor="middle">'
                             f'{decimal_bytes(10.0 ** d)}</text>')
            parts.append('</g><g class="y-axis">')
            for v in range(int(lo), int(hi) + 1, step):
                parts.append(f'<line x1="{ox}" y1="{Y(v):.2f}" x2="{ox + PANEL_W}" y2="{Y(v):.2f}" stroke="#eee"/>')
                parts.append(f'<text x="{ox - 4}" y="{Y(v) + 4:.2f}" text-anchor="end">{v}</text>')
            parts.append('</g>')
            for f in g["families"]:
                c = colors[f["family"]]
                pts = [p for p in f["points"] if p["psnr"].get(env) is not None]
                xy = [(X(p["bytes"]), Y(p["psnr"][env])) for p in pts]
                parts.append(f'<polyline class="curve" data-family={quoteattr(f["family"])} fill="none" '
                             f'stroke="{c}" stroke-width="1.5" points="'
                             + " ".join(f"{a:.2f},{b:.2f}" for a, b in xy) + '"/>')
                for (a, b), p in zip(xy, pts):
                    tip = (f'{f["family"]} {p["label"]}: {p["bytes"]:,.0f} B per entry, {p["psnr"][env]:.2f} dB'
                           + (f', shared {decimal_bytes(p["shared_bytes"])}' if p["shared_bytes"] else ""))
                    parts.append(f'<circle cx="{a:.2f}" cy="{b:.2f}" r="3" fill="{c}"><title>{escape(tip)}'
                                 f'</title></circle>')
                    if len(pts) > 1:
                        parts.append(f'<text x="{a + 4:.2f}" y="{b - 4:.2f}" fill="{c}" font-size="9">'
                                     f'{escape(p["label"])}</text>')
            parts.append('</g>')
    ly = top + len(groups) * (PANEL_H + GAP_Y) - 20
    parts.append('<g class="legend">')
    for i, (fam, text) in enumerate(legend):
        parts.append(f'<circle cx="{MARGIN_L + 6}" cy="{ly + 14 * i - 4}" r="4" fill="{colors[fam]}"/>'
                     f'<text x="{MARGIN_L + 16}" y="{ly + 14 * i}">{escape(text)}</text>')
    parts.append('</g>')
    parts.append(f'<text x="{MARGIN_L}" y="{H - 8}">x: {escape(curves.get("x", X_LABEL))}; '
                 f'y: {escape(curves.get("y", Y_LABEL))}</text></svg>')
    return "\n".join(parts) + "\n"


def write_svg(curves: dict, path: str, force: bool = False, title: str = "") -> None:
    with atomic_output(path, force=force) as f:
        f.write(svg_text(curves, title).encode("utf-8"))


# --- PNG (matplotlib) ----------------------------------------------------------------------------

def write_png(curves: dict, path: str, force: bool = False, title: str = "") -> bool:
    """The same panels through matplotlib; False (nothing written) when it is not installed."""
    try:
        import matplotlib
    except ImportError:
        return False
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs, groups = curves["environments"], curves["groups"]
    colors = family_colors(curves)
    legend = dict(legend_entries(curves))
    fig, axes = plt.subplots(len(groups), len(envs), figsize=(4.2 * len(envs), 3.2 * len(groups) + 0.4 * len(legend)),
                             squeeze=False, sharex=True)
    for gi, g in enumerate(groups):
        for ei, env in enumerate(envs):
            ax = axes[gi][ei]
            for f in g["families"]:
                pts = [p for p in f["points"] if p["psnr"].get(env) is not None]
                ax.plot([p["bytes"] for p in pts], [p["psnr"][env] for p in pts], "o-", color=colors[f["family"]],
                        ms=4, lw=1.5, label=legend[f["family"]] if gi == 0 and ei == 0 else None)
                if len(pts) > 1:
                    for p in pts:
                        ax.annotate(p["label"], (p["bytes"], p["psnr"][env]), fontsize=7, xytext=(3, 3),
                                    textcoords="offset points", color=colors[f["family"]])
            ax.set_xscale("log")
            ax.grid(True, which="major", alpha=0.3)
            n = len(g["materials"])
            ax.set_title(f"{g['name']} ({n} material{'s' * (n != 1)}), {env}", fontsize=9)
            if ei == 0:
                ax.set_ylabel(curves.get("y", Y_LABEL), fontsize=8)
            if gi == len(groups) - 1:
                ax.set_xlabel(curves.get("x", X_LABEL), fontsize=8)
    handles = [plt.Line2D([], [], color=colors[fam], marker="o", lw=1.5) for fam in legend]
    fig.legend(handles, list(legend.values()), loc="lower left", fontsize=8, frameon=False)
    if title:
        fig.suptitle(_cut(title, int(4.2 * len(envs) * 120 / 8)), fontsize=10)
    fig.tight_layout(rect=(0, 0.06 * len(legend) / max(1, len(groups)), 1, 1))
    save_png(fig, path, force)
    return True


def save_png(fig, path: str, force: bool = False) -> None:
    """Write a matplotlib figure as PNG, all at once (rendered in memory, then an atomic write)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    with atomic_output(path, force=force) as f:
        f.write(buf.getvalue())


# --- markdown ------------------------------------------------------------------------------------

def markdown_section(curves: dict, image: str | None = None) -> list[str]:
    """Lines of a report section: the figure (when drawn) and each set's points by family."""
    envs = curves["environments"]
    out = ["## PSNR against bytes per entry", ""]
    if image:
        out += [f"![PSNR against bytes per entry]({image})", ""]
    out += ["Shared data (a decoder, a basis) is stored once per library: its own column, not in bytes per "
            "entry.", ""]
    for g in curves["groups"]:
        if len(curves["groups"]) > 1:
            n = len(g["materials"])
            out += [f"### {g['name']} ({n} material{'s' * (n != 1)})", ""]
        out += ["| family | point | bytes/entry | shared | " + " | ".join(f"PSNR {e}" for e in envs) + " |",
                "|---|---|---:|---:|" + "---:|" * len(envs)]
        for f in g["families"]:
            for p in f["points"]:
                ps = " | ".join("inf" if p["psnr"][e] is None else f"{p['psnr'][e]:.2f}" for e in envs)
                shared = decimal_bytes(p["shared_bytes"]) if p["shared_bytes"] else "none"
                out.append(f"| {f['family']} | {p['label']} | {p['bytes']:,.0f} | {shared} | {ps} |")
        out.append("")
    return out
