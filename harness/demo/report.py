"""``report.json`` (the bench shape) and ``report.html`` with its pictures."""

from __future__ import annotations

import html
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from mecanav.benchmark import Metric, report
from mecanav.mapfile import GridMap

from .phases import GoalOutcome
from .score import FREE, OCCUPIED, MapScore

SCALE = 4  # pixels per map cell
COLOURS = {FREE: (250, 250, 250), OCCUPIED: (30, 30, 30)}
UNKNOWN_COLOUR = (190, 190, 200)


@dataclass
class Pictures:
    """What the pictures are drawn from: world-frame arrays."""

    truth_grid: GridMap
    score: MapScore
    path_xy: np.ndarray
    """(N, 2) the true path, world metres."""
    error_t_s: np.ndarray
    error_m: np.ndarray
    goals_xy: np.ndarray
    spawns: list[tuple[float, float, float, float]]
    """(x, y, length, width) of each box added after mapping."""


def _grid_image(cls: np.ndarray, reachable: np.ndarray | None = None) -> Image.Image:
    rgb = np.empty((*cls.shape, 3), np.uint8)
    rgb[:] = UNKNOWN_COLOUR
    for value, colour in COLOURS.items():
        rgb[cls == value] = colour
    if reachable is not None:
        rgb[~reachable & (cls == FREE)] = (225, 225, 235)
    image = Image.fromarray(rgb[::-1])  # row 0 is the bottom of the map
    return image.resize((cls.shape[1] * SCALE, cls.shape[0] * SCALE), Image.NEAREST)


def _to_px(grid: GridMap, x: np.ndarray, y: np.ndarray) -> list[tuple[float, float]]:
    rows = grid.cells.shape[0]
    px = (np.asarray(x) - grid.origin.x) / grid.resolution_m * SCALE
    py = (rows - (np.asarray(y) - grid.origin.y) / grid.resolution_m) * SCALE
    return list(zip(px.tolist(), py.tolist(), strict=True))


def map_picture(p: Pictures) -> Image.Image:
    """The true map (left) beside the built one (right), the path on both."""
    truth = _grid_image(p.score.truth, p.score.reachable)
    built = _grid_image(p.score.built)
    gap = 16
    image = Image.new("RGB", (truth.width * 2 + gap, truth.height), "white")
    image.paste(truth, (0, 0))
    image.paste(built, (truth.width + gap, 0))
    draw = ImageDraw.Draw(image)
    for dx in (0, truth.width + gap):
        if len(p.path_xy) > 1:
            points = [(x + dx, y) for x, y in _to_px(p.truth_grid, *p.path_xy[::5].T)]
            draw.line(points, fill=(40, 110, 220), width=2)
        for x, y, length, width in p.spawns:
            (a, b), (c, d) = _to_px(
                p.truth_grid,
                np.array([x - length / 2, x + length / 2]),
                np.array([y + width / 2, y - width / 2]),
            )
            draw.rectangle((a + dx, b, c + dx, d), outline=(230, 120, 0), width=3)
        for x, y in _to_px(p.truth_grid, *p.goals_xy.T):
            draw.ellipse(
                (x + dx - 6, y - 6, x + dx + 6, y + 6), outline=(0, 160, 60), width=3
            )
    return image


def error_picture(t_s: np.ndarray, error_m: np.ndarray) -> Image.Image:
    """AMCL's position error against the truth over sim time."""
    width, height, margin = 720, 260, 40
    image = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(image)
    draw.rectangle((margin, 10, width - 10, height - margin), outline=(120, 120, 120))
    if len(t_s) < 2:
        draw.text((margin + 10, 20), "no AMCL poses", fill="black")
        return image
    top = max(0.5, float(np.percentile(error_m, 98)))
    x = margin + (t_s - t_s[0]) / max(t_s[-1] - t_s[0], 1e-9) * (width - 10 - margin)
    y = height - margin - np.minimum(error_m, top) / top * (height - margin - 10)
    draw.line(
        list(zip(x.tolist(), y.tolist(), strict=True)), fill=(200, 40, 40), width=2
    )
    draw.text((4, 8), f"{top:.2f} m", fill="black")
    draw.text((4, height - margin - 6), "0", fill="black")
    draw.text(
        (margin, height - margin + 8),
        f"sim time since AMCL started: 0 .. {t_s[-1] - t_s[0]:.0f} s",
        fill="black",
    )
    return image


def write(
    out: Path, metrics: dict[str, Metric], pictures: Pictures,
    goals: list[GoalOutcome], world: str,
) -> None:  # fmt: skip
    """Write ``report.json``, ``map.png``, ``localization.png``, ``report.html``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_bytes(report("demo", metrics) + b"\n")
    map_picture(pictures).save(out / "map.png")
    error_picture(pictures.error_t_s, pictures.error_m).save(out / "localization.png")
    rows = "\n".join(
        f"<tr><td>{html.escape(name)}</td><td>{m.value:.3g} {html.escape(m.unit)}</td>"
        f"<td>{'' if m.target is None else f'{m.target:g}'}</td></tr>"
        for name, m in metrics.items()
    )
    goal_rows = "\n".join(
        f"<tr><td>{html.escape(g.goal.name)}</td><td>{g.state}</td>"
        f"<td>{g.time_s:.0f} s</td><td>{g.error_m * 100:.1f} cm</td>"
        f"<td>{g.yaw_error_deg:.1f}°</td></tr>"
        for g in goals
    )
    (out / "report.html").write_text(
        f"""<!doctype html>
<html><head><meta charset="utf-8"><title>mecanav demo: {html.escape(world)}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
td,th{{padding:2px 12px;text-align:left}} img{{max-width:100%}}</style></head>
<body><h1>mecanav demo on the {html.escape(world)} world</h1>
<h2>The map</h2>
<p>Left: the world's true map (grey: free space the robot cannot reach, not
scored). Right: the map SLAM built and saved, put in the world frame through
the start pose. Blue: the path the robot drove; orange: boxes added after
mapping; green: the goals.</p>
<img src="map.png" alt="true map beside the built map">
<h2>Localization</h2>
<p>AMCL's position error against the simulator's truth, from the moment it
started with no initial pose.</p>
<img src="localization.png" alt="localization error over time">
<h2>Goals</h2>
<table><tr><th>goal</th><th>result</th><th>time</th><th>position error</th>
<th>yaw error</th></tr>
{goal_rows}</table>
<h2>Figures</h2>
<table><tr><th>metric</th><th>value</th><th>target</th></tr>
{rows}</table>
</body></html>
"""
    )
