"""Text, markdown, JSON and bar-chart renderings of an evaluation result.

A result (:func:`.eval_tables.run_table`, or :func:`tokenizer_result` for Table 3)
is a JSON-ready dict: ``title``, ``columns`` ``[[key, label], ...]``, ``rows``
``[{method, metrics: {key: {mean, ci}}}]``, ``notes`` and ``hashes``.
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Sequence

import numpy as np

_HASH_CHARS = 12


def cell(metric: Any) -> str:
    """``mean ±ci`` (3 decimals; ``-`` when the metric is missing or not finite)."""
    if not metric or not np.isfinite(metric.get("mean", float("nan"))):
        return "-"
    if metric.get("ci") is None:
        return f"{metric['mean']:.3f}"
    return f"{metric['mean']:.3f} ±{metric['ci']:.3f}"


def _grid(result: Dict[str, Any]) -> List[List[str]]:
    head = ["Method"] + [label for _, label in result["columns"]]
    body = [[row["method"]] + [cell(row["metrics"].get(key)) for key, _ in result["columns"]]
            for row in result["rows"]]
    return [head] + body


def hash_lines(hashes: Dict[str, Any], short: bool = True) -> List[str]:
    """Return ``what/file: sha256`` lines (the first 12 hex digits when ``short``)."""
    lines = []
    for what, value in hashes.items():
        if isinstance(value, dict):
            for name, digest in value.items():
                lines.append(f"{what}/{name}: {digest[:_HASH_CHARS] if short else digest}")
        elif isinstance(value, str) and len(value) == 64:
            lines.append(f"{what}: {value[:_HASH_CHARS] if short else value}")
        else:
            lines.append(f"{what}: {value}")
    return lines


def format_text(result: Dict[str, Any]) -> str:
    """Fixed-width table with notes and (short) hashes, as the CLI prints it."""
    grid = _grid(result)
    widths = [max(len(r[c]) for r in grid) for c in range(len(grid[0]))]
    lines = [f"{result['title']} ({result.get('corpus', '')}, split "
             f"{result.get('split', '')})"]
    for n, r in enumerate(grid):
        lines.append("  ".join(f"{v:<{widths[0]}}" if c == 0 else f"{v:>{widths[c]}}"
                               for c, v in enumerate(r)))
        if n == 0:
            lines.append("-" * len(lines[-1]))
    lines.append("")
    lines += [f"* {n}" for n in result.get("notes", [])]
    lines += [f"* {r['method']}: {r['note']}" for r in result["rows"] if r.get("note")]
    if "seconds" in result:
        lines.append(f"* {result['seconds']:.1f} s (" + ", ".join(
            f"{r['method']} {r.get('seconds', 0):.1f} s" for r in result["rows"]) + ")")
    lines.append("sha256: " + "; ".join(hash_lines(result.get("hashes", {}))))
    return "\n".join(lines)


def format_markdown(result: Dict[str, Any]) -> str:
    """Render a markdown table with its notes and the full hashes."""
    grid = _grid(result)
    lines = [f"### {result['title']}", "",
             "| " + " | ".join(grid[0]) + " |",
             "| --- " + "| ---: " * (len(grid[0]) - 1) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in grid[1:]]
    lines.append("")
    if result.get("corpus"):
        lines.append(f"Corpus: {result['corpus']}, split {result.get('split', '')}.")
    lines += [f"- {n}" for n in result.get("notes", [])]
    lines += [f"- {r['method']}: {r['note']}" for r in result["rows"] if r.get("note")]
    lines.append("")
    lines += ["sha256:", ""] + [f"- `{h}`" for h in hash_lines(result.get("hashes", {}),
                                                               short=False)]
    return "\n".join(lines) + "\n"


def write_json(result: Dict[str, Any], path: str) -> None:
    """Write ``result`` as indented JSON."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(result, fh, indent=2)


def write_text(text: str, path: str) -> None:
    """Write ``text`` to ``path`` (folders made)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def plot(result: Dict[str, Any], path: str) -> None:
    """PNG bar chart: one panel per column, a bar per method, the 95% CIs as error bars."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    columns: Sequence[Sequence[str]] = result["columns"]
    methods = [r["method"] for r in result["rows"]]
    ncols = min(4, len(columns))
    nrows = (len(columns) + ncols - 1) // ncols
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.2 * ncols, 2.8 * nrows), squeeze=False)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (key, label) in zip(axes.ravel(), columns):
        means, cis = [], []
        for row in result["rows"]:
            m = row["metrics"].get(key) or {}
            means.append(m.get("mean", np.nan))
            cis.append(m.get("ci") or 0.0)
        x = np.arange(len(methods))
        ok = np.isfinite(np.asarray(means, float))  # a missing metric gets no bar
        ax.bar(x[ok], np.asarray(means, float)[ok], yerr=np.asarray(cis, float)[ok],
               capsize=3, color=[colors[i % len(colors)] for i in x[ok]])
        ax.set_title(label, fontsize=9)
        ax.set_xticks(x)
        ax.set_xticklabels(methods, rotation=30, ha="right", fontsize=7)
        ax.tick_params(axis="y", labelsize=7)
    for ax in axes.ravel()[len(columns):]:
        ax.axis("off")
    fig.suptitle(result["title"], fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_outputs(result: Dict[str, Any], json_path: str = "", markdown_path: str = "",
                  plot_path: str = "") -> List[str]:
    """Write whichever of JSON / markdown / PNG were asked for; returns the paths."""
    written = []
    if json_path:
        write_json(result, json_path)
        written.append(json_path)
    if markdown_path:
        write_text(format_markdown(result), markdown_path)
        written.append(markdown_path)
    if plot_path:
        plot(result, plot_path)
        written.append(plot_path)
    return written
