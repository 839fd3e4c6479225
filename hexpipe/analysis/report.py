"""The compare report: PNG figures and one self-contained `report.html` (PNGs inlined as
base64, no external links, opens offline)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np

from hexpipe import jsonio
from hexpipe.analysis.metrics import METRIC_NAMES, METRIC_UNITS
from hexpipe.analysis.plots import (
    plot_joint_overlays,
    plot_path_topview,
    plot_speed,
    plot_stability,
)
from hexpipe.analysis.trajectory import Trajectory

JOINT_WINDOW_S = 20.0  # joint overlays show the first 20 s: a whole log is unreadable there


def write_figures(out_dir: Path, ref: Trajectory, other: Trajectory, labels: tuple[str, str],
                  v_tar_mps: float, heightmap=None, extent=None) -> dict[str, Path]:
    """All report PNGs into out_dir; returns {name: path}."""
    out_dir.mkdir(parents=True, exist_ok=True)
    n = min(len(ref), max(2, round(JOINT_WINDOW_S / ref.dt_s) + 1))
    figs: dict[str, Path] = {}
    if ref.joint_pos_rad is not None and other.joint_pos_rad is not None:
        series = {labels[0]: ref.joint_pos_rad[:n], labels[1]: other.joint_pos_rad[:n]}
        if ref.joint_cmd_rad is not None and labels[1] == "sim":
            series["command"] = ref.joint_cmd_rad[:n]
        for side, legs in (("left", (0, 2, 4)), ("right", (1, 3, 5))):
            figs[f"joints_{side}"] = plot_joint_overlays(
                ref.t_s[:n], series, out_dir / f"joints_{side}.png", legs=legs,
                title=f"Joint angles, {side} legs ({labels[0]} vs {labels[1]}, first "
                      f"{ref.t_s[n - 1] - ref.t_s[0]:.0f} s)")
    figs["stability"] = plot_stability([ref, other], out_dir / "stability.png", labels=labels)
    figs["speed"] = plot_speed([ref, other], out_dir / "speed.png", v_tar_mps=v_tar_mps,
                               labels=labels)
    figs["path"] = plot_path_topview([ref, other], out_dir / "path.png", heightmap=heightmap,
                                     extent=extent, labels=labels)
    return figs


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not np.isfinite(v):
            return "–"
        return f"{v:.4g}"
    return html.escape(str(v))


def _table(header: list[str], rows: list[list]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode()
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"/>' \
           f"<figcaption>{html.escape(alt)}</figcaption></figure>"


_CSS = """body{font-family:sans-serif;margin:2em;max-width:1100px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;
padding:3px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}
img{max-width:100%}figure{margin:1em 0}figcaption{color:#666;font-size:90%}
pre{background:#f6f6f6;padding:0.8em;overflow-x:auto;font-size:85%}li{margin:0.2em 0}"""


def write_html(path: Path, metrics: dict, figs: dict[str, Path], labels: tuple[str, str],
               title: str) -> Path:
    """report.html from metrics.json's content and the figure files."""
    a, b = labels
    ma, mb = metrics.get(a, {}), metrics.get(b, {})
    rows = []
    for name in METRIC_NAMES:
        va, vb = ma.get(name), mb.get(name)
        d = vb - va if isinstance(va, (int, float)) and isinstance(vb, (int, float)) else None
        rows.append([name, METRIC_UNITS.get(name, ""), va, vb, d])
    parts = [f"<h1>{html.escape(title)}</h1>", "<h2>Summary</h2>",
             _table(["metric", "unit", a, b, f"{b} − {a}"], rows)]
    diff = {k: v for k, v in metrics.get("diff", {}).items() if k != "metrics"}
    if diff:
        parts += ["<h2>Body differences</h2>", _table(["quantity", "value"],
                                                       [[k, v] for k, v in diff.items()])]
    al = metrics.get("alignment", {})
    parts += ["<h2>Alignment</h2>", _table(["field", "value"], [[k, v] for k, v in al.items()])]
    joints = metrics.get("joints", {})
    if joints.get("per_joint"):
        parts += ["<h2>Joints</h2>",
                  (f"<p>mean RMSE {_fmt(joints['mean_rmse_rad'])} rad, worst "
                  f"{html.escape(joints['worst_joint'])} ({_fmt(joints['max_rmse_rad'])} rad), "
                  f"mean correlation {_fmt(joints.get('mean_corr'))}</p>"),
                  _table(["joint", "RMSE [rad]", "MAE [rad]", "corr", "lag [s]"],
                         [[n, v["rmse_rad"], v["mae_rad"], v["corr"], v["lag_s"]]
                          for n, v in joints["per_joint"].items()])]
    captions = {"joints_left": "Joint angles, left legs (paper Figs. 4-6)",
                "joints_right": "Joint angles, right legs (paper Figs. 4-6)",
                "stability": "Vertical acceleration, roll and pitch angular acceleration "
                             "(paper Figs. 16-18)",
                "speed": "Forward speed (paper Fig. 15)",
                "path": "Top view of the path (paper Figs. 19-21)"}
    parts.append("<h2>Figures</h2>")
    parts += [_img(p, captions.get(k, k)) for k, p in figs.items()]
    inp = metrics.get("input", {})
    issues = [i for side in (inp.get(a, inp), inp.get(b, {})) if isinstance(side, dict)
              for i in side.get("issues", [])]
    if issues:
        parts.append("<h2>What the log needed</h2><ul>" + "".join(
            f"<li><b>{html.escape(i['kind'])}</b> ({html.escape(i['topic'])}, "
            f"{i['count']}): {html.escape(i['detail'])}</li>" for i in issues) + "</ul>")
    parts += ["<h2>Input and configuration</h2>",
              f"<pre>{html.escape(jsonio.dumps(inp, indent=2, default=str))}</pre>"]
    doc = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
           f"</title><style>{_CSS}</style></head><body>{''.join(parts)}</body></html>")
    path.write_text(doc, encoding="utf-8")
    return path
