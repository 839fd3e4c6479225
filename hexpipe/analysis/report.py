"""The one report module of `hexpipe compare` and `hexpipe calibrate`.

Both write `report.html` through `Html`: interactive plotly figures (zoomable, with buttons for
short windows and for the whole log), tables, the paper-layout PNGs inlined, and a headline
section first that names the largest sim-to-real gaps in terms a user acts on: which joints,
which quantity, which parameter would explain it (`compare_findings`, `calibrate_findings`).

Offline: plotly.js (~4.8 MB) is embedded once in every report.html, so the file opens with no
network and can be copied or mailed alone; no <script src> / <link href> points anywhere.

The PNGs and JSON that the stages also write (compare: joints_left/right, stability, speed, path
.png + metrics.json; calibrate: overlay.png, residuals.png + calibration.json) are drawn here too
(`write_figures`, `calibrate_pngs`), from the same numbers.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from dataclasses import dataclass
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
from hexpipe.robot.names import JOINT_KINDS, JOINT_NAMES, LEGS

JOINT_WINDOW_S = 20.0  # joint PNGs show the first 20 s: a whole log is unreadable there
ZOOM_S = 4.0  # the short windows the interactive overlays open on
MAX_POINTS = 4000  # per trace; longer series are strided (the whole-log view stays fast)
COLOURS = {"real": "#222222", "log": "#222222", "a": "#222222", "sim": "#1f77b4",
           "b": "#1f77b4", "command": "#aaaaaa", "before": "#ff7f0e", "after": "#1f77b4",
           "sim (closed loop)": "#1f77b4", "nominal": "#ff7f0e", "calibrated": "#1f77b4"}


# ---- PNG outputs (kept: people rely on the files) ---------------------------------------------
def write_figures(out_dir: Path, ref: Trajectory, other: Trajectory, labels: tuple[str, str],
                  v_tar_mps: float, heightmap=None, extent=None) -> dict[str, Path]:
    """compare's PNGs into out_dir; returns {name: path}."""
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


def calibrate_pngs(traces: list[dict], rmse_before, rmse_after) -> dict[str, bytes]:
    """calibrate's overlay.png (first window, 3 joints) and residuals.png (RMSE per joint)."""
    from hexpipe.analysis.plots import _pyplot

    plt = _pyplot()
    figs: dict[str, bytes] = {}
    w = traces[0]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, j in zip(axes, (0, 1, 2)):
        ax.plot(w["t_s"], w["q"]["log"][:, j], "k", label="log")
        ax.plot(w["t_s"], w["q"]["before"][:, j], "C1--", label="before (nominal)")
        ax.plot(w["t_s"], w["q"]["after"][:, j], "C0", label="after (calibrated)")
        ax.set_ylabel(f"{JOINT_NAMES[j]} [rad]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("log time [s]")
    fig.tight_layout()
    figs["overlay.png"] = _png(fig)
    fig, ax = plt.subplots(figsize=(10, 3.5))
    x = np.arange(18)
    ax.bar(x - 0.2, np.degrees(rmse_before), 0.4, label="before")
    ax.bar(x + 0.2, np.degrees(rmse_after), 0.4, label="after")
    ax.set_xticks(x, JOINT_NAMES, rotation=60, fontsize=7)
    ax.set_ylabel("joint RMSE [deg]")
    ax.legend()
    fig.tight_layout()
    figs["residuals.png"] = _png(fig)
    plt.close("all")
    return figs


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return buf.getvalue()


# ---- interactive figures ----------------------------------------------------------------------
@dataclass
class Series:
    """One line per channel: label, times [s] (N,), values (N, C)."""

    label: str
    t_s: np.ndarray
    values: np.ndarray
    dash: str | None = None


def _stride(n: int) -> slice:
    return slice(None, None, max(1, int(np.ceil(n / MAX_POINTS))))


def _go():
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    return go, make_subplots


def _zoom_buttons(fig, n_axes: int, windows: Sequence[tuple[str, float, float]],
                  initial: int | None) -> None:
    """Buttons that set every x axis to one window (label, t0, t1); t0 = t1 = None: autorange."""
    keys = ["xaxis"] + [f"xaxis{i}" for i in range(2, n_axes + 1)]
    buttons = []
    for label, t0, t1 in windows:
        if t0 is None:
            args = {f"{k}.autorange": True for k in keys}
        else:
            args = {f"{k}.range": [t0, t1] for k in keys}
        buttons.append({"label": label, "method": "relayout", "args": [args]})
    fig.update_layout(updatemenus=[{"type": "dropdown" if len(buttons) > 6 else "buttons",
                                    "direction": "right" if len(buttons) <= 6 else "down",
                                    "x": 0.0, "xanchor": "left", "y": 1.0, "yanchor": "bottom",
                                    "pad": {"b": 30}, "buttons": buttons,
                                    "active": initial if initial is not None else 0}])
    if initial is not None and windows[initial][1] is not None:
        fig.update_xaxes(range=[windows[initial][1], windows[initial][2]])


def grid_figure(series: Sequence[Series], title: str, *, rows: int, cols: int,
                channel_titles: Sequence[str], y_title: str,
                windows: Sequence[tuple[str, float | None, float | None]] = (),
                initial: int | None = None, height: int | None = None):
    """One subplot per channel (row-major), every series drawn in each; shared, linked x axes;
    zoom/pan with the mouse, window buttons above."""
    go, make_subplots = _go()
    fig = make_subplots(rows=rows, cols=cols, shared_xaxes=True, subplot_titles=channel_titles,
                        vertical_spacing=0.06 if rows > 3 else 0.1, horizontal_spacing=0.05)
    for s in series:
        k = _stride(len(s.t_s))
        colour = COLOURS.get(s.label)
        for c in range(min(len(channel_titles), s.values.shape[1])):
            fig.add_trace(go.Scatter(
                x=np.asarray(s.t_s)[k], y=np.asarray(s.values)[k, c], mode="lines",
                name=s.label, legendgroup=s.label, showlegend=c == 0,
                line={"width": 1.2, "color": colour, "dash": s.dash}),
                row=c // cols + 1, col=c % cols + 1)
    fig.update_xaxes(matches="x")
    fig.update_layout(title=title, height=height or max(300, 190 * rows + 120),
                      margin={"t": 110, "l": 50, "r": 20, "b": 40},
                      legend={"orientation": "h", "y": -0.04})
    for r in range(1, rows + 1):
        fig.update_yaxes(title_text=y_title if r == 1 else None, row=r, col=1)
    if windows:
        _zoom_buttons(fig, rows * cols, windows, initial)
    return fig


def joint_figure(series: Sequence[Series], title: str, **kw):
    """The 18 joints (rows: legs, columns: hip/knee/ankle), like the paper's Figs. 4-6."""
    return grid_figure(series, title, rows=len(LEGS), cols=len(JOINT_KINDS),
                       channel_titles=list(JOINT_NAMES), y_title="angle [rad]", **kw)


def joint_bars(values: dict[str, np.ndarray], title: str, y_title: str):
    """Grouped bars per joint (degrees for rad inputs are the caller's choice)."""
    go, _ = _go()
    fig = go.Figure()
    for label, v in values.items():
        fig.add_trace(go.Bar(x=list(JOINT_NAMES), y=np.asarray(v, dtype=float), name=label,
                             marker_color=COLOURS.get(label)))
    fig.update_layout(title=title, barmode="group", height=380, yaxis_title=y_title,
                      margin={"t": 60, "l": 50, "r": 20, "b": 80})
    return fig


def log_windows(t0: float, t1: float, n: int = 3) -> list[tuple[str, float | None, float | None]]:
    """Zoom buttons for a whole log: the first ZOOM_S, n more spread over it, the whole log."""
    out: list[tuple[str, float | None, float | None]] = []
    span = t1 - t0
    if span > 1.5 * ZOOM_S:
        starts = [t0] + [t0 + f * (span - ZOOM_S) for f in np.linspace(0, 1, n + 1)[1:]]
        for s in starts:
            out.append((f"{s - t0:.0f}-{s - t0 + ZOOM_S:.0f} s", float(s), float(s + ZOOM_S)))
    out.append(("whole log", None, None))
    return out


# ---- the HTML document ------------------------------------------------------------------------
_CSS = """body{font-family:sans-serif;margin:2em;max-width:1200px;color:#222}
table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;
padding:3px 8px;text-align:right}th{background:#eee}td:first-child{text-align:left}
img{max-width:100%}figure{margin:1em 0}figcaption{color:#666;font-size:90%}
pre{background:#f6f6f6;padding:0.8em;overflow-x:auto;font-size:85%}li{margin:0.3em 0}
.headline{background:#fff8e6;border:1px solid #f0c36d;padding:0.6em 1.2em;margin:1em 0}
.headline li b{color:#8a4b00}.note{color:#666;font-size:90%}"""


def fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, (bool, int, np.integer)):
        return str(v)
    if isinstance(v, (float, np.floating)):
        return f"{v:.4g}" if np.isfinite(v) else "–"
    return html.escape(str(v))


@dataclass
class Finding:
    """One headline item: where (joints / body), what (the quantity and how far), which
    parameter would explain it, and what to run."""

    where: str
    what: str
    explain: str
    action: str = ""
    size: float = 0.0  # for ordering: larger first

    def html(self) -> str:
        act = f" <span class='note'>{html.escape(self.action)}</span>" if self.action else ""
        return (f"<li><b>{html.escape(self.where)}</b>: {html.escape(self.what)} &rarr; "
                f"{html.escape(self.explain)}.{act}</li>")

    def to_dict(self) -> dict:
        return {"where": self.where, "what": self.what, "explain": self.explain,
                "action": self.action}


class Html:
    """A report: add sections in order, then `render()` (plotly.js embedded once)."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.parts: list[str] = [f"<h1>{html.escape(title)}</h1>"]
        self._figures = 0

    def heading(self, text: str, level: int = 2) -> Html:
        self.parts.append(f"<h{level}>{html.escape(text)}</h{level}>")
        return self

    def text(self, text: str, cls: str | None = None) -> Html:
        c = f" class='{cls}'" if cls else ""
        self.parts.append(f"<p{c}>{html.escape(text)}</p>")
        return self

    def raw(self, fragment: str) -> Html:
        self.parts.append(fragment)
        return self

    def headline(self, findings: Sequence[Finding], intro: str) -> Html:
        items = "".join(f.html() for f in findings) or "<li>no gap above the noise found</li>"
        self.parts.append(f"<div class='headline' id='headline'><h2>Largest sim-to-real gaps"
                          f"</h2><p>{html.escape(intro)}</p><ol>{items}</ol></div>")
        return self

    def table(self, header: Sequence[str], rows: Sequence[Sequence]) -> Html:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = "".join("<tr>" + "".join(f"<td>{fmt(c)}</td>" for c in row) + "</tr>"
                       for row in rows)
        self.parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        return self

    def figure(self, fig, caption: str = "") -> Html:
        self._figures += 1
        div = fig.to_html(full_html=False, include_plotlyjs=False,
                          div_id=f"fig{self._figures}", config={"displaylogo": False,
                                                                "scrollZoom": True})
        cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self.parts.append(f"<figure>{div}{cap}</figure>")
        return self

    def png(self, data: bytes, caption: str) -> Html:
        b64 = base64.b64encode(data).decode()
        self.parts.append(f'<figure><img alt="{html.escape(caption)}" '
                          f'src="data:image/png;base64,{b64}"/>'
                          f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        return self

    def json(self, obj) -> Html:
        self.parts.append(f"<pre>{html.escape(jsonio.dumps(obj, indent=2, default=str))}</pre>")
        return self

    def render(self) -> str:
        js = ""
        if self._figures:
            from plotly.offline import get_plotlyjs

            js = f"<script type='text/javascript'>{get_plotlyjs()}</script>"
        return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
                f"{html.escape(self.title)}</title><style>{_CSS}</style>{js}</head><body>"
                f"{''.join(self.parts)}</body></html>")


# ---- what a gap means -------------------------------------------------------------------------
def _kind_of(j: int) -> str:
    return JOINT_KINDS[j % 3]


def joint_gap_stats(real: np.ndarray, sim: np.ndarray, t_s: np.ndarray,
                    valid: np.ndarray | None = None) -> dict:
    """Per joint (18,): rmse [rad], and the residual real - sim split by least squares into
    offset c [rad] + gain a * (sim - mean) + lag: real(t) ~ sim(t - tau), i.e. -tau * d(sim)/dt
    (tau [s] > 0: the real joint trails the sim's); "share" (18, 3): the part of the residual's
    mean square each of (offset, gain, lag) explains on its own."""
    real, sim = np.asarray(real, dtype=float), np.asarray(sim, dtype=float)
    ds = np.gradient(sim, np.asarray(t_s, dtype=float), axis=0)
    if valid is not None:
        real, sim, ds = real[valid], sim[valid], ds[valid]
    d = real - sim
    n = d.shape[1]
    out = {"rmse": np.sqrt(np.mean(d ** 2, axis=0)), "offset": np.zeros(n), "gain": np.zeros(n),
           "lag_s": np.zeros(n), "share": np.zeros((n, 3))}
    for j in range(n):
        sc = sim[:, j] - sim[:, j].mean()
        A = np.column_stack([np.ones(len(sc)), sc, -ds[:, j]])
        coef, *_ = np.linalg.lstsq(A, d[:, j], rcond=None)
        ms = max(float(np.mean(d[:, j] ** 2)), 1e-18)
        out["offset"][j], out["gain"][j], out["lag_s"][j] = coef
        out["share"][j] = [coef[0] ** 2 / ms, coef[1] ** 2 * np.mean(sc ** 2) / ms,
                           coef[2] ** 2 * np.mean(ds[:, j] ** 2) / ms]
    return out


def _worst_joints(rmse: np.ndarray, sel: np.ndarray, n: int = 3) -> str:
    idx = [j for j in np.argsort(rmse)[::-1] if sel[j]][:n]
    return ", ".join(f"{JOINT_NAMES[j]} {np.degrees(rmse[j]):.2f}°" for j in idx)


def compare_findings(metrics: dict, real: Trajectory, sim: Trajectory,
                     valid: np.ndarray | None, labels: tuple[str, str] = ("real", "sim"),
                     tick_s: float = 0.02) -> list[Finding]:
    """The largest gaps of a comparison, each with the parameter that would explain it.

    Joints, per kind (hip/knee/ankle), ordered by the kind's RMSE: the residual is split into
    offset, gain and lag (`joint_gap_stats`) and the part that explains most of it names the
    cause -- lag (the robot's joints trail the model's): a slower servo, kp_<kind> below nominal
    or damping/armature above (the same lag in every kind: a command delay); gain < 0 (they
    move less): a weaker or more loaded servo, kp lower / frictionloss higher; gain > 0: kp
    higher / damping lower; offset: servo zeros (`hexpipe robot calibrate`). Timing: the global
    alignment lag. Body: roll/pitch and path differences (torso mass, friction). Only gaps above
    the noise are reported (joint RMSE > 0.3°, body > 1°, path > 2 cm)."""
    a, b = labels
    out: list[Finding] = []
    if real.joint_pos_rad is not None and sim.joint_pos_rad is not None:
        st = joint_gap_stats(real.joint_pos_rad, sim.joint_pos_rad, real.t_s, valid)
        kinds = np.array([_kind_of(j) for j in range(18)])
        kind_lag = {k: float(np.median(st["lag_s"][kinds == k])) for k in JOINT_KINDS}
        for kind in JOINT_KINDS:
            sel = kinds == kind
            rmse = float(np.sqrt(np.mean(st["rmse"][sel] ** 2)))
            if np.degrees(rmse) < 0.3:
                continue
            share = st["share"][sel].mean(axis=0)
            gain = float(np.median(st["gain"][sel]))
            lag = kind_lag[kind]
            others = [abs(kind_lag[k]) for k in JOINT_KINDS if k != kind]
            what = f"joint angle RMSE {np.degrees(rmse):.2f}° (worst {_worst_joints(st['rmse'], sel)})"
            cause = int(np.argmax(share))
            if cause == 2 and lag > 0:
                what += f"; the {a} {kind}s trail the {b}'s by {lag * 1e3:.0f} ms"
                if min(others) > 0.5 * lag:
                    explain = ("every joint kind trails alike: a command-to-motion delay "
                               "(delay / action_latency_steps)")
                else:
                    explain = (f"a slower {kind} servo than the model: kp_{kind} below nominal "
                               f"(or damping_{kind} / armature_{kind} above)")
            elif cause == 2:
                what += f"; the {a} {kind}s lead the {b}'s by {-lag * 1e3:.0f} ms"
                explain = (f"a faster {kind} servo than the model: kp_{kind} above nominal "
                           f"(or damping_{kind} / armature_{kind} below)")
            elif cause == 1 and gain < 0:
                what += f"; the {a} {kind}s move {-100 * gain:.0f} % less than the {b}'s"
                explain = (f"a weaker or more loaded {kind} servo than the model: kp_{kind} "
                           f"below nominal (or frictionloss_{kind} above)")
            elif cause == 1:
                what += f"; the {a} {kind}s move {100 * gain:.0f} % more than the {b}'s"
                explain = (f"a stiffer or less damped {kind} servo than the model: kp_{kind} "
                           f"above nominal (or damping_{kind} below)")
            else:
                off = st["offset"][sel]
                what += (f"; mostly a constant offset (up to "
                         f"{np.degrees(np.max(np.abs(off))):.2f}°)")
                explain = "servo zero offsets, not physics: recalibrate the servo zeros"
            action = ("run: hexpipe robot calibrate (servo zeros)" if cause == 0 else
                      f"run: hexpipe calibrate LOG --fit kp_{kind},damping_{kind}")
            out.append(Finding(f"{kind} joints", what, explain, action, np.degrees(rmse)))
    al = metrics.get("alignment") or {}
    lag = al.get("lag_s")
    if isinstance(lag, (int, float)) and abs(lag) >= tick_s / 2:
        trails = b if lag > 0 else a  # lag > 0: the sim trails the log
        other = a if lag > 0 else b
        out.append(Finding("timing", f"the {trails} trails the {other} by {abs(lag) * 1e3:.0f} ms "
                           "(cross-correlation of all joints)",
                           "a command-to-motion delay missing from the model: delay / "
                           "action_latency_steps" if trails == a else
                           "the model is slower than the robot: kp or delay too large",
                           "run: hexpipe calibrate LOG --fit delay", abs(lag) * 1e3 / 5))
    diff = metrics.get("diff") or {}
    rp = max(diff.get("roll_rms_diff_rad") or 0.0, diff.get("pitch_rms_diff_rad") or 0.0)
    if np.degrees(rp) > 1.0:
        out.append(Finding("torso attitude", f"roll/pitch differ by {np.degrees(rp):.1f}° RMS",
                           "torso_mass (or its centre, torso_com_offset_m) and foot friction",
                           "run: hexpipe calibrate LOG --fit torso_mass,friction",
                           np.degrees(rp)))
    xy = diff.get("xy_final_diff_m")
    if isinstance(xy, (int, float)) and xy > 0.02:
        out.append(Finding("path", f"the end positions differ by {xy * 100:.1f} cm",
                           "foot/ground friction (slip) or stride: friction, kp",
                           "run: hexpipe calibrate LOG --fit friction,kp", xy * 20))
    return sorted(out, key=lambda f: -f.size)


def calibrate_findings(summary: dict, attribution: dict[str, float]) -> list[Finding]:
    """The largest gaps before calibration, per joint kind, and which fitted parameter
    explains each (the attribution: share of the cost drop that parameter gives on its own);
    then what the fit could not explain (largest RMSE after) and what it could not identify."""
    before = np.asarray(summary["joint_rmse_rad_before"])
    after = np.asarray(summary["joint_rmse_rad_after"])
    params = summary["parameters"]
    out: list[Finding] = []
    kinds = np.array([_kind_of(j) for j in range(18)])
    moved = {n: p for n, p in params.items() if not p["frozen"]}
    for kind in JOINT_KINDS:
        sel = kinds == kind
        rb = float(np.sqrt(np.mean(before[sel] ** 2)))
        ra = float(np.sqrt(np.mean(after[sel] ** 2)))
        if np.degrees(rb) < 0.3:
            continue
        own = {n: attribution.get(n, 0.0) for n in moved if n.endswith(f"_{kind}")}
        shared = {n: attribution.get(n, 0.0) for n in moved
                  if n in ("torso_mass", "friction", "delay")}
        cands = sorted({**own, **shared}.items(), key=lambda kv: -kv[1])
        cands = [(n, s) for n, s in cands if s > 0.05][:2]
        if cands:
            explain = "; ".join(f"{n} {_pv(params[n])} ({100 * s:.0f} % of the fit's gain on "
                                f"its own)" for n, s in cands)
        else:
            explain = "no fitted parameter: the gap is outside the model (see the overlays)"
        out.append(Finding(f"{kind} joints", f"joint angle RMSE {np.degrees(rb):.2f}° -> "
                           f"{np.degrees(ra):.2f}° calibrated (worst "
                           f"{_worst_joints(before, sel)})", explain, size=np.degrees(rb)))
    worst = int(np.argmax(after))
    if np.degrees(after[worst]) > 0.3:
        out.append(Finding("left after calibration", f"{JOINT_NAMES[worst]} still "
                           f"{np.degrees(after[worst]):.2f}° RMSE",
                           "not explained by the fitted parameters: check that joint's servo "
                           "(zero offset, backlash, load) or fit more (--fit all)", size=-1.0))
    frozen = [f"{n} ({p['reason']})" for n, p in params.items() if p["frozen"]]
    if frozen:
        out.append(Finding("not identified", ", ".join(frozen), "kept at nominal: these logs do "
                           "not excite them; record an excitation log (hexpipe run --excite)",
                           size=-2.0))
    return sorted(out, key=lambda f: -f.size)


def _pv(p: dict) -> str:
    if p.get("unit") == "ms":
        return f"{p['value']:.0f} ms"
    return f"{p['nominal']:.3g} -> {p['value']:.3g}"


# ---- compare's report -------------------------------------------------------------------------
_CAPTIONS = {"stability": "Vertical acceleration, roll and pitch angular acceleration "
                          "(paper Figs. 16-18)",
             "speed": "Forward speed (paper Fig. 15)",
             "path": "Top view of the path (paper Figs. 19-21)"}


def imu_series(traj: Trajectory, label: str) -> Series:
    from hexpipe.analysis.signals import quat_to_rpy

    rpy = quat_to_rpy(traj.quat_wxyz)
    return Series(label, traj.t_s, np.column_stack([traj.ang_vel_body_radps, rpy[:, :2]]))


IMU_CHANNELS = ("gyro x [rad/s]", "gyro y [rad/s]", "gyro z [rad/s]", "roll [rad]",
                "pitch [rad]")


def write_html(path: Path, metrics: dict, figs: dict[str, Path], labels: tuple[str, str],
               title: str, pair: tuple[Trajectory, Trajectory, np.ndarray | None]) -> Path:
    """compare's report.html: headline, tables, interactive joint / IMU overlays and
    residuals, and the paper-layout PNGs."""
    a, b = labels
    ref, other, valid = pair
    doc = Html(title)
    findings = compare_findings(metrics, ref, other, valid, labels)
    doc.headline(findings, f"{a} vs {b}; each gap with the parameter that would explain it "
                 "(hexpipe calibrate fits them).")
    ma, mb = metrics.get(a, {}), metrics.get(b, {})
    rows = []
    for name in METRIC_NAMES:
        va, vb = ma.get(name), mb.get(name)
        d = vb - va if isinstance(va, (int, float)) and isinstance(vb, (int, float)) else None
        rows.append([name, METRIC_UNITS.get(name, ""), va, vb, d])
    doc.heading("Summary").table(["metric", "unit", a, b, f"{b} − {a}"], rows)
    diff = {k: v for k, v in metrics.get("diff", {}).items() if k != "metrics"}
    if diff:
        doc.heading("Body differences").table(["quantity", "value"],
                                              [[k, v] for k, v in diff.items()])
    al = metrics.get("alignment", {})
    doc.heading("Alignment").table(["field", "value"], [[k, v] for k, v in al.items()])
    t0, t1 = float(ref.t_s[0]), float(ref.t_s[-1])
    wins = log_windows(t0, t1)
    joints = metrics.get("joints", {})
    if ref.joint_pos_rad is not None and other.joint_pos_rad is not None:
        series = [Series(a, ref.t_s, ref.joint_pos_rad), Series(b, other.t_s, other.joint_pos_rad)]
        if ref.joint_cmd_rad is not None and b == "sim":
            series.append(Series("command", ref.t_s, ref.joint_cmd_rad, dash="dot"))
        doc.heading("Joint angles").figure(
            joint_figure(series, f"Joint angles, {a} vs {b} (drag to zoom, double-click to "
                         "reset)", windows=wins, initial=0 if len(wins) > 1 else None),
            "Per joint overlay (paper Figs. 4-6); buttons: short windows or the whole log.")
        st = joint_gap_stats(ref.joint_pos_rad, other.joint_pos_rad, ref.t_s, valid)
        doc.heading("Residuals per joint").figure(
            joint_bars({"RMSE [deg]": np.degrees(st["rmse"]),
                        "offset [deg]": np.degrees(st["offset"]),
                        "lag [ms]": 1e3 * st["lag_s"], "gain [%]": 100 * st["gain"]},
                       f"{a} − {b} per joint: RMSE, and the residual split into offset, lag "
                       f"({a} trails {b}: > 0) and gain", ""))
        doc.figure(joint_figure([Series(f"{a} − {b}", ref.t_s,
                                        ref.joint_pos_rad - other.joint_pos_rad)],
                                f"Residual {a} − {b} over time", windows=wins, initial=None),
                   "The joint residual per joint over the log.")
    if joints.get("per_joint"):
        doc.text(f"mean RMSE {fmt(joints['mean_rmse_rad'])} rad, worst "
                 f"{joints['worst_joint']} ({fmt(joints['max_rmse_rad'])} rad), mean "
                 f"correlation {fmt(joints.get('mean_corr'))}")
        doc.table(["joint", "RMSE [rad]", "MAE [rad]", "corr", "lag [s]"],
                  [[n, v["rmse_rad"], v["mae_rad"], v["corr"], v["lag_s"]]
                   for n, v in joints["per_joint"].items()])
    doc.heading("IMU").figure(
        grid_figure([imu_series(ref, a), imu_series(other, b)], f"Body rates and attitude, "
                    f"{a} vs {b}", rows=len(IMU_CHANNELS), cols=1, channel_titles=IMU_CHANNELS,
                    y_title="", windows=wins, initial=0 if len(wins) > 1 else None, height=900))
    doc.heading("Paper figures")
    for k, p in figs.items():
        if k in _CAPTIONS:
            doc.png(Path(p).read_bytes(), _CAPTIONS[k])
    inp = metrics.get("input", {})
    issues = [i for side in (inp.get(a, inp), inp.get(b, {})) if isinstance(side, dict)
              for i in side.get("issues", [])]
    if issues:
        doc.raw("<h2>What the log needed</h2><ul>" + "".join(
            f"<li><b>{html.escape(i['kind'])}</b> ({html.escape(i['topic'])}, "
            f"{i['count']}): {html.escape(i['detail'])}</li>" for i in issues) + "</ul>")
    doc.heading("Input and configuration").json(inp)
    from hexpipe.atomic import write_text_atomic

    write_text_atomic(path, doc.render())
    return path


# ---- calibrate's report -----------------------------------------------------------------------
def _windows_end_to_end(traces: list[dict], key: str) -> tuple[list[Series], list]:
    """The fit windows on one axis (logs end to end, a NaN gap between windows) and a zoom
    button per window."""
    labels = list(traces[0][key])
    t_all, v_all = {lab: [] for lab in labels}, {lab: [] for lab in labels}
    buttons: list = []
    offset, prev_log, shift = 0.0, None, 0.0
    for k, w in enumerate(traces):
        if w["log"] != prev_log:  # a new log starts after the previous one's last window
            shift = offset - float(w["t_s"][0]) + (1.0 if prev_log is not None else 0.0)
            prev_log = w["log"]
        t = np.asarray(w["t_s"]) + shift
        for lab in labels:
            v = w[key][lab]
            t_all[lab] += [t, [np.nan]]
            v_all[lab] += [v, np.full((1, v.shape[1]), np.nan)]
        buttons.append((f"window {k + 1}: {Path(w['log']).name} @ {w['t0_s']:.1f} s",
                        float(t[0]), float(t[-1])))
        offset = float(t[-1])
    series = [Series(lab, np.concatenate(t_all[lab]), np.vstack(v_all[lab]),
                     dash="dash" if lab == "before" else None) for lab in labels]
    return series, [("all windows", None, None)] + buttons


def calibrate_html(summary: dict, traces: list[dict], attribution: dict[str, float],
                   holdout_pairs: dict | None = None) -> str:
    """calibrate's report.html: headline, parameter table, before/after joint and IMU
    overlays over the fit windows, residuals per joint, the --holdout numbers (windowed and
    compare's whole-log metrics) and the whole held-out log replayed nominal vs calibrated."""
    doc = Html("hexpipe calibrate")
    findings = calibrate_findings(summary, attribution)
    doc.headline(findings, "Per joint kind: the gap before calibration, after, and the "
                 "calibrated parameter(s) that explain it.")
    doc.text(f"{len(summary['logs'])} log(s), {len(summary['windows'])} windows, delay "
             f"{summary['delay_ms']:.1f} ms; cost {summary['cost_before']:.4g} -> "
             f"{summary['cost_after']:.4g}")
    rows = []
    for name, p in summary["parameters"].items():
        ci = p.get("ci95")
        state = "frozen: " + str(p["reason"]) if p["frozen"] else "fitted"
        rows.append([name, p["value"], f"{ci[0]:.4g} .. {ci[1]:.4g}" if ci else "–",
                     p["nominal"], attribution.get(name), state])
    doc.heading("Parameters").table(["parameter", "value", "95 %", "nominal",
                                     "share of the gain alone", "status"], rows)
    if summary["notes"]:
        doc.raw("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in summary["notes"]) +
                "</ul>")
    series, wins = _windows_end_to_end(traces, "q")
    doc.heading("Joint angles in the fit windows").figure(
        joint_figure(series, "Log vs before (nominal) vs after (calibrated), fit windows",
                     windows=wins, initial=1),
        "Each window is re-initialised from the log at its start (1 s windows, logs end to "
        "end); the menu zooms to one window.")
    if traces[0]["gyro"] is not None:
        g, _ = _windows_end_to_end(traces, "gyro")
        tl, _ = _windows_end_to_end(traces, "tilt")
        imu = [Series(s.label, s.t_s, np.column_stack([s.values, u.values]), s.dash)
               for s, u in zip(g, tl)]
        doc.heading("IMU in the fit windows").figure(grid_figure(
            imu, "Gyro and tilt (world up in the torso frame), fit windows", rows=5, cols=1,
            channel_titles=("gyro x [rad/s]", "gyro y [rad/s]", "gyro z [rad/s]",
                            "up x [-]", "up y [-]"), y_title="", windows=wins, initial=1,
            height=900))
    doc.heading("Residuals per joint").figure(joint_bars(
        {"before": np.degrees(summary["joint_rmse_rad_before"]),
         "after": np.degrees(summary["joint_rmse_rad_after"])},
        "Joint RMSE over the fit windows", "RMSE [deg]"))
    ho = summary.get("holdout")
    doc.heading("Held-out log")
    if not ho:
        doc.text("No --holdout log given.")
    else:
        doc.text(f"{ho['log']}: {ho['windows']} windows, mean joint RMSE "
                 f"{np.degrees(ho['mean_joint_rmse_rad_before']):.3f}° before, "
                 f"{np.degrees(ho['mean_joint_rmse_rad_after']):.3f}° after")
        doc.figure(joint_bars({"before": np.degrees(ho["joint_rmse_rad_before"]),
                               "after": np.degrees(ho["joint_rmse_rad_after"])},
                              "Held-out joint RMSE (windows)", "RMSE [deg]"))
        if ho.get("compare_before"):
            b, a = ho["compare_before"], ho["compare_after"]
            keys = ["mean_joint_rmse_rad", "max_joint_rmse_rad", "worst_joint",
                    "mean_joint_corr"]
            rows = [[k, b.get(k), a.get(k)] for k in keys]
            rows += [[f"diff.{k}", (b.get("diff") or {}).get(k), v]
                     for k, v in (a.get("diff") or {}).items() if k != "metrics"]
            doc.text("hexpipe compare's metrics of the whole held-out log (open-loop replay "
                     "from its start; this replay does not model the fitted delay):")
            doc.table(["metric", "before (nominal)", "after (calibrated)"], rows)
        if holdout_pairs:
            real = holdout_pairs["before"][0]
            series = [Series("log", real.t_s, real.joint_pos_rad)]
            series += [Series(lab, p[1].t_s, p[1].joint_pos_rad,
                              dash="dash" if lab == "before" else None)
                       for lab, p in holdout_pairs.items()]
            w = log_windows(float(real.t_s[0]), float(real.t_s[-1]))
            doc.figure(joint_figure(series, "Whole held-out log: log vs compare's replay, "
                                    "before vs after", windows=w,
                                    initial=0 if len(w) > 1 else None))
    return doc.render()
