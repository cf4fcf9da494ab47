"""Encoding a replay's frames: GIF through Pillow with one shared palette, MP4 through imageio's ffmpeg."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

PALETTE_SAMPLES = 8  # frames the shared palette is drawn from (evenly spaced through the replay)


def shared_palette(images: Sequence[np.ndarray]):
    """A 256-colour palette image for every frame: one median cut over a few frames, shrunk."""
    from PIL import Image

    picks = np.linspace(0, len(images) - 1, min(PALETTE_SAMPLES, len(images))).round().astype(int)
    sample = np.vstack([images[k][::4, ::4] for k in picks])
    return Image.fromarray(np.ascontiguousarray(sample)).quantize(colors=256)


def write_gif(path: Path, frames: Sequence[tuple[np.ndarray, int]], fps: int) -> None:
    """frames: (picture, tenths held) pairs; each picture quantised once, a held one shown once for longer.

    One palette for the whole replay (no per-frame median cut, which cost a quarter of a replay's time),
    no dithering (it multiplies the file size for shading a few colours already cover).
    """
    from PIL import Image

    pal = shared_palette([f for f, _ in frames])
    quant = [Image.fromarray(f).quantize(palette=pal, dither=Image.Dither.NONE) for f, _ in frames]
    durations = [round(1000 * held / fps) for _, held in frames]
    quant[0].save(path, format="GIF", save_all=True, append_images=quant[1:], duration=durations, loop=0,
                  optimize=False)


def write_mp4(path: Path, frames: Sequence[tuple[np.ndarray, int]], fps: int) -> None:
    """H.264 at fps, a held picture repeated (the container has one frame rate)."""
    import imageio.v3 as iio

    # even sides: the H.264 encoder's yuv420p needs them
    h, w = frames[0][0].shape[0] // 2 * 2, frames[0][0].shape[1] // 2 * 2
    seq = np.stack([f[:h, :w] for f, held in frames for _ in range(held)])
    iio.imwrite(path, seq, extension=".mp4", fps=fps, codec="libx264", plugin="FFMPEG", macro_block_size=1)


def write_frames(out: Path, frames: Sequence[tuple[np.ndarray, int]], fps: int) -> None:
    """Write out (.gif or .mp4) whole or not at all, never onto a run store."""
    from llmscaffold.core.store.outputs import atomic_output

    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(out) as tmp:
        (write_gif if out.suffix.lower() == ".gif" else write_mp4)(tmp, frames, fps)
