"""Figures of shared control: top-view trajectory, camera animation, kappa trade-off, replay errors."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

from bayesdrive.control.blend import SHARE_MODES  # noqa: E402
from bayesdrive.control.world import Road  # noqa: E402


def trajectory_plot(
    path: Path, road: Road, trace: dict[str, np.ndarray], half_width_m: float, departure_m: float
) -> None:
    """Top view: road edges, the departure band and the car's path coloured by the human share s."""
    s_max = float(trace["end_s"]) + 20.0
    s = np.linspace(0.0, min(s_max, road.length_m), 800)
    fig, (top, lat) = plt.subplots(2, 1, figsize=(9, 8), gridspec_kw={"height_ratios": [2, 1]})
    for offset, style in (
        (half_width_m, "k-"),
        (-half_width_m, "k-"),
        (0.0, "k--"),
        (departure_m, "r:"),
        (-departure_m, "r:"),
    ):
        xy = road.to_xy(s, np.full_like(s, offset))
        top.plot(xy[:, 0], xy[:, 1], style, lw=0.8)
    car = road.to_xy(trace["s"], trace["e"])
    points = top.scatter(car[:, 0], car[:, 1], c=trace["share"], cmap="coolwarm", vmin=0, vmax=1, s=4)
    fig.colorbar(points, ax=top, label="human share s")
    top.set_aspect("equal", adjustable="datalim")
    top.set(xlabel="x (m)", ylabel="y (m)", title="top view (red dotted: departure threshold)")
    lat.plot(trace["t"], trace["e"], label="offset e (m)")
    lat.plot(trace["t"], trace["share"], label="human share s")
    lat.axhline(departure_m, color="r", ls=":")
    lat.axhline(-departure_m, color="r", ls=":")
    _shade_conditions(lat, trace)
    lat.set(xlabel="time (s)")
    lat.legend(loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _shade_conditions(ax: plt.Axes, trace: dict[str, np.ndarray]) -> None:
    cond, t = trace["condition"], trace["t"]
    for i in np.flatnonzero(np.r_[True, cond[1:] != cond[:-1]]):
        if cond[i] != "clear":
            end = np.flatnonzero(cond[i:] != cond[i])
            stop = t[i + end[0]] if len(end) else t[-1]
            ax.axvspan(t[i], stop, color="0.85", zorder=0)
            ax.text(t[i], ax.get_ylim()[1], cond[i], va="top", fontsize=8)


BAR_FULL_SCALE = 0.08  # 1/m at either end of the curvature bar


def _bar_x(k: float, w: int) -> float:
    """Column of curvature k on the bar; + curvature (left turn) is drawn to the left."""
    return w / 2 - float(np.clip(k / BAR_FULL_SCALE, -1, 1)) * (w / 2 - 4)


def overlay(frame: np.ndarray, trace: dict[str, np.ndarray], i: int, scale: int) -> Image.Image:
    """Step i's camera frame, enlarged, over bars of predicted (white, blue +-1 sigma) and true (green)
    curvature, a red bar of the human share s and a line of numbers."""
    h, w = frame.shape[0] * scale, frame.shape[1] * scale
    canvas = Image.new("RGB", (w, h + 46), (20, 20, 20))
    canvas.paste(Image.fromarray(frame).resize((w, h), Image.NEAREST), (0, 0))
    draw = ImageDraw.Draw(canvas)
    mean, var, truth, share = (float(trace[k][i]) for k in ("mean", "var", "k_road", "share"))
    sigma = math.sqrt(max(var, 0.0))
    y = h + 6
    draw.rectangle([_bar_x(mean + sigma, w), y, _bar_x(mean - sigma, w), y + 8], fill=(90, 140, 230))
    draw.line([_bar_x(mean, w), y - 2, _bar_x(mean, w), y + 10], fill=(255, 255, 255), width=2)
    draw.line([_bar_x(truth, w), y - 2, _bar_x(truth, w), y + 10], fill=(80, 220, 80), width=2)
    draw.rectangle([4, h + 22, 4 + share * (w - 8), h + 30], fill=(230, 90, 70))
    draw.text(
        (4, h + 32),
        f"t={trace['t'][i]:5.2f}s {trace['condition'][i]} k={mean:+.4f}+-{sigma:.4f} "
        f"true={truth:+.4f} s={share:.2f} e={trace['e'][i]:+.2f}m",
        fill=(240, 240, 240),
    )
    return canvas


def animation(
    path: Path,
    frames: Sequence[np.ndarray],
    trace: dict[str, np.ndarray],
    every: int,
    hz: float,
    scale: int = 3,
) -> None:
    """GIF of the kept camera frames (every `every`-th step) with the overlay, in real time."""
    images = [
        overlay(f, trace, j * every, scale).quantize(128, method=Image.Quantize.FASTOCTREE)
        for j, f in enumerate(frames)
    ]
    if images:
        duration = int(round(1000.0 * every / hz))
        images[0].save(path, save_all=True, append_images=images[1:], duration=duration, loop=0)


def tradeoff_plot(
    path: Path,
    rows: list[dict],
    x: str = "mean_share",
    ys: Sequence[str] = ("departures_per_km", "mean_abs_offset_m"),
) -> None:
    """Safety (each of `ys`) against human effort (x), one curve per share rule: over kappa for the
    variance rules, over the tolerance for the conformal one, so the two read at equal human share; both
    baselines marked."""
    fig, axes = plt.subplots(1, len(ys), figsize=(5.5 * len(ys), 4.5), squeeze=False)
    curves = _rule_curves([r for r in rows if r["policy"] == "shared"])
    for ax, y in zip(axes[0], ys, strict=True):
        for (label, knob), line in curves.items():
            style = {"kappa": "o-", "tolerance": "D--"}.get(knob, "s:")
            ax.plot([r[x] for r in line], [r[y] for r in line], style, label=label)
            for r in line:
                ax.annotate(
                    f"{r[knob]:g}", (r[x], r[y]), textcoords="offset points", xytext=(4, 4), fontsize=8
                )
        for policy, marker in (("network", "s"), ("human", "^")):
            base = [r for r in rows if r["policy"] == policy]
            if base:
                ax.scatter(
                    [r[x] for r in base],
                    [r[y] for r in base],
                    marker=marker,
                    s=70,
                    zorder=3,
                    label=f"{policy} only",
                )
        ax.set(xlabel=x.replace("_", " "), ylabel=y.replace("_", " "))
        ax.legend()
    fig.suptitle("shared control: safety against human effort")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _rule_curves(shared: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """(legend label, the knob that moves along it) -> its rows in order: one curve per variance read of
    the kappa rules, one per (tracker, level, variance read) of the conformal rule."""
    kappa = sorted((r for r in shared if r.get("share") in SHARE_MODES), key=lambda r: r["kappa"])
    conformal = sorted(
        (r for r in shared if r.get("share") == "conformal"), key=lambda r: -float(r["tolerance"])
    )
    parts = sorted({r["uncertainty"] for r in kappa})
    curves: dict[tuple[str, str], list[dict]] = {}
    for part in parts:
        label = "shared (kappa)" if len(parts) == 1 else f"shared (kappa), {part} variance"
        curves[(label, "kappa")] = [r for r in kappa if r["uncertainty"] == part]
    for r in conformal:
        tracker = f" {r['tracker']}" if r.get("tracker") else ""
        label = f"conformal{tracker} {100 * float(r['level']):g}% (tolerance, 1/m)"
        if r.get("uncertainty", "total") != "total":
            label += f", {r['uncertainty']} variance"
        curves.setdefault((label, "tolerance"), []).append(r)
    for r in sorted((r for r in shared if r.get("share") == "novelty"), key=lambda r: float(r["delta"])):
        curves.setdefault((f"novelty {r['score']} p <= delta", "delta"), []).append(r)
    for r in sorted((r for r in shared if r.get("share") == "either"), key=lambda r: -float(r["tolerance"])):
        label = f"either: novelty {r['score']} p <= {r['delta']:g} or conformal (tolerance, 1/m)"
        curves.setdefault((label, "tolerance"), []).append(r)
    return curves


def replay_plot(path: Path, rows: list[dict]) -> None:
    """Blended-command RMSE (and that of a constant share of the same mean) and mean s against kappa;
    the baselines as horizontal lines. With rows of other rules (or at `replay.shares`), a second panel:
    RMSE against mean s, one curve per rule, so they compare at equal human share."""
    kappa_rows = [r for r in rows if r.get("share") in SHARE_MODES and r.get("target_share") is None]
    tolerance_rows = [r for r in rows if r not in kappa_rows]  # every other rule, and the matched rows
    finite = [r for r in kappa_rows if r["policy"] == "shared"]
    fig, axes = plt.subplots(1, 2 if tolerance_rows else 1, figsize=(12 if tolerance_rows else 6, 4))
    ax = axes[0] if tolerance_rows else axes
    ax.semilogx([r["kappa"] for r in finite], [r["rmse"] for r in finite], "o-", label="blended RMSE (1/m)")
    ax.semilogx(
        [r["kappa"] for r in finite],
        [r["rmse_same_effort"] for r in finite],
        "x:",
        label="constant s, same mean",
    )
    for r in kappa_rows:
        if r["policy"] != "shared":
            ax.axhline(
                r["rmse"],
                ls="--",
                color="C2" if r["policy"] == "network" else "C3",
                label=f"{r['policy']} only",
            )
    ax.set(xlabel="kappa", ylabel="RMSE vs recorded command (1/m)")
    twin = ax.twinx()
    twin.semilogx([r["kappa"] for r in finite], [r["mean_share"] for r in finite], "k:", label="mean s")
    twin.set(ylabel="mean human share s", ylim=(0, 1.02))
    ax.legend(loc="upper left")
    if tolerance_rows:
        _equal_share_panel(axes[1], rows)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _equal_share_panel(ax: plt.Axes, rows: list[dict]) -> None:
    """RMSE against mean s: one curve per rule through its rows (knobs and matched shares alike)."""
    shared = [r for r in rows if r["policy"] == "shared"]
    for i, share in enumerate(dict.fromkeys(r["share"] for r in shared)):
        line = sorted((r for r in shared if r["share"] == share), key=lambda r: r["mean_share"])
        label = "variance (kappa)" if share in SHARE_MODES else share
        ax.plot([r["mean_share"] for r in line], [r["rmse"] for r in line], "oD^v"[i % 4] + "-", label=label)
    ax.set(xlabel="mean human share s", ylabel="RMSE vs recorded command (1/m)")
    ax.legend()
