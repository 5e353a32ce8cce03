"""A loss curve as a PNG, drawn with Pillow (no plotting library needed)."""

from __future__ import annotations

from pathlib import Path

from PIL import Image, ImageDraw

WIDTH, HEIGHT, MARGIN = 640, 360, 40


def loss_png(steps: list[int], losses: list[float], path: Path, title: str) -> None:
    image = Image.new("RGB", (WIDTH, HEIGHT), "white")
    draw = ImageDraw.Draw(image)
    draw.rectangle([MARGIN, MARGIN, WIDTH - MARGIN, HEIGHT - MARGIN], outline="black")
    draw.text((MARGIN, 10), title, fill="black")
    if len(steps) >= 2:
        top, low = max(losses), min(losses)
        span_x, span_y = max(steps[-1] - steps[0], 1), max(top - low, 1e-9)
        points = [
            (MARGIN + (s - steps[0]) / span_x * (WIDTH - 2 * MARGIN),
             HEIGHT - MARGIN - (v - low) / span_y * (HEIGHT - 2 * MARGIN))
            for s, v in zip(steps, losses, strict=True)
        ]  # fmt: skip
        draw.line(points, fill="blue", width=2)
        draw.text((MARGIN + 4, MARGIN + 4), f"max {top:.3f}", fill="black")
        draw.text((MARGIN + 4, HEIGHT - MARGIN - 14), f"min {low:.3f}", fill="black")
        draw.text((WIDTH - MARGIN - 80, HEIGHT - MARGIN + 6), f"step {steps[-1]}", fill="black")
    image.save(path)
