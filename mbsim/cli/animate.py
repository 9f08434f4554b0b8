"""``mbsim animate``: the mechanism moving, as a GIF (or MP4 where ffmpeg exists)."""
from __future__ import annotations

import click

from mbsim.cli import options

MOVIE_EXTENSIONS = (".gif", ".mp4")
TRACE_POINTS = 120  # points of the fading trace, whatever its length


@click.command(short_help="Animate the mechanism as a GIF or MP4.")
@options.results_file
@options.output("<model>.gif", "Animation to write: GIF or MP4 (MP4 needs ffmpeg)")
@click.option("--fps", type=click.IntRange(min=1, max=60), default=20, show_default=True,
              help="Frames per second of the movie.")
@click.option("--speed", type=options.FiniteFloat(min=1e-6, max=1e6, hint="give a speed "
                                                                    "from 1e-06 to 1e+06"),
              default=1.0,
              show_default=True, help="Simulated seconds per second of movie (2 = twice as "
                                      "fast as real time).")
@options.t_from
@options.until
@click.option("--max-frames", type=options.count(1, 100_000), default=400, show_default=True,
              help="At most this many frames; a longer span is cut (and says so).")
@click.option("--trace", type=options.FiniteFloat(min=0, max=1e6), default=3.0,
              show_default=True,
              help="Length of the last body's fading trace (simulated s); 0 for none.")
@click.option("--dpi", type=click.IntRange(min=20, max=300), default=80, show_default=True,
              help="Resolution: the movie is 5 x 5 in, so 80 dpi gives 400 x 400 px.")
@options.force
@options.reports_errors
def command(file, output, fps, speed, t_from, until, max_frames, trace, dpi, force):
    """Animate the rods and bobs of a run, with a fading trace of the last body.

    Bars are drawn from end to end, other rigid bodies from their centre of mass to each
    of their points; named points are dots, hinges at points open circles, ground pivots
    triangles and each body's centre of mass a coloured bob. Markers are sized to the
    scene: never wider than about half the shortest link, so a 50-link chain stays readable.

    \b
    Examples:
      mbsim animate dp.h5
      mbsim animate dp.h5 -o dp.gif --speed 2 --until 60
      mbsim animate dp.h5 -o dp.mp4 --fps 30 --max-frames 900   # needs ffmpeg

    Frames are sampled at --fps of the movie, --speed simulated seconds per movie second,
    and the bodies are interpolated there (cubic Hermite on the stored positions and
    velocities), so the cost depends on the number of frames, not on the run's length.
    The rods come from the mechanism stored in the file. The time is shown in a corner.
    """
    (res,) = options.open_all([file], samples=2)
    out = f"{res.name}.gif" if output is None else output
    options.check_image_path(out, MOVIE_EXTENSIONS)
    options.check_outputs([(out, "-o")], [file], force)
    from matplotlib import animation

    if out.lower().endswith(".mp4") and not animation.writers.is_available("ffmpeg"):
        raise click.BadParameter("writing .mp4 needs ffmpeg, which is not installed: write a "
                                 ".gif instead", param_hint="-o")
    t = res.time
    lo = t[0] if t_from is None else max(t_from, t[0])
    hi = t[-1] if until is None else min(until, t[-1])
    if hi < lo:
        raise click.BadParameter(f"the window is empty (the file has t = {t[0]:g} … "
                                 f"{t[-1]:g} s)", param_hint="--from/--until")
    from mbsim.post.frames import frame_times, sample_frames

    times = frame_times(lo, hi, fps, speed, max_frames)
    frames = sample_frames(res, times)
    if times[-1] < hi - speed / fps:
        click.echo(f"note: {max_frames} frames cover t = {lo:g} … {times[-1]:.4g} s of "
                   f"{hi:g} s; raise --max-frames or --speed for more", err=True)
    _movie(res, frames, trace, fps, dpi, out)
    click.echo(f"wrote {out}: {len(times)} frames, t = {times[0]:.4g} … {times[-1]:.4g} s at "
               f"{speed:g}x, {fps} fps")
    res.close()


def _movie(res, frames, trace, fps, dpi, out) -> None:
    import numpy as np
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgb

    from mbsim.post import figures
    from mbsim.post.norms import interpolate_positions

    model = res.model()
    masses = np.array([model.bodies[model.body_index(b)].mass for b in res.bodies])
    fig, ax = figures.movie_figure(5.0, dpi)
    pts = np.concatenate([frames.position.reshape(-1, 2), frames.pivots] +
                         [frames.ends(f).reshape(-1, 2) for f in
                          range(0, len(frames.time), max(1, len(frames.time) // 50))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.08 * max(hi - lo) + 0.1
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(figures.axis_label("x", "m"))
    ax.set_ylabel(figures.axis_label("y", "m"))
    figures.finish(fig, ax, f"{res.name} ({res.method})")
    d = marker_diameter(frames.link_length(), max(hi - lo) + 2 * pad, 0.8 * 5.0 * 72)
    ax.plot(frames.pivots[:, 0], frames.pivots[:, 1], "k^", ms=min(10.0, 1.4 * d))
    rods = LineCollection([], colors="0.25", linewidths=float(np.clip(0.15 * d, 0.6, 2.0)))
    ax.add_collection(rods)
    sizes = (d / 14.0) ** 2 * (60 + 140 * (masses / masses.max()))
    bobs = ax.scatter(frames.position[0, :, 0], frames.position[0, :, 1], s=sizes, zorder=3,
                      color=[figures.colour(i) for i in range(len(masses))])
    dots = ax.scatter(*np.zeros((2, len(frames.points))), s=(0.3 * d) ** 2, zorder=4,
                      color="0.15", linewidths=0)
    hinges = ax.scatter(*np.zeros((2, len(frames.hinges))), s=(0.55 * d) ** 2, zorder=5,
                        facecolors="white", edgecolors="0.15",
                        linewidths=float(np.clip(0.08 * d, 0.5, 1.2)))
    stamp = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", family="monospace")
    last = len(res.bodies) - 1
    trail = LineCollection([], linewidths=2.0, zorder=2)
    ax.add_collection(trail)
    if trace > 0:
        t = res.time
        # spacing: TRACE_POINTS per trace, but no finer than needed between two frames
        step = trace / TRACE_POINTS
        if len(frames.time) > 1:
            step = max(step, (frames.time[1] - frames.time[0]) / TRACE_POINTS)
        dense = np.arange(max(frames.time[0] - trace, t[0]), frames.time[-1], step)
        tip = interpolate_positions(t, res.body(res.bodies[last], "position"),
                                    res.body(res.bodies[last], "velocity"), dense)
    rgb = np.array(to_rgb(figures.colour(last)))

    def draw(f):
        rods.set_segments(frames.ends(f))
        bobs.set_offsets(frames.position[f])
        dots.set_offsets(frames.place(f, frames.points))
        hinges.set_offsets(frames.place(f, frames.hinges))
        stamp.set_text(f"t = {frames.time[f]:8.2f} s")
        if trace > 0:
            now = frames.time[f]
            sel = (dense >= now - trace) & (dense <= now)
            p = np.concatenate([tip[sel], frames.position[f, last][None]])
            seg = np.stack([p[:-1], p[1:]], axis=1)
            alpha = np.linspace(0.0, 1.0, len(seg))
            trail.set_segments(seg)
            trail.set_color(np.column_stack([np.tile(rgb, (len(seg), 1)), alpha]))
        return rods, bobs, dots, hinges, stamp, trail

    # Draw the still parts (axes, ticks, labels, pivots) once and only the moving artists
    # per frame (blitting). matplotlib.animation's writers redraw the whole figure for every
    # frame, twice, which is ~10x slower; frames go straight to Pillow (GIF) or ffmpeg.
    for artist in (rods, bobs, dots, hinges, stamp, trail):
        artist.set_animated(True)
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    def render(f):
        canvas.restore_region(background)
        for artist in draw(f):
            ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())

    with options.replacing(out) as tmp:
        if out.lower().endswith(".gif"):
            _write_gif(tmp, (render(f) for f in range(len(frames.time))), fps)
        else:
            _write_mp4(tmp, (render(f) for f in range(len(frames.time))), fps,
                       canvas.get_width_height())
    import matplotlib.pyplot as plt

    plt.close(fig)


def marker_diameter(link: float, span: float, width: float, largest: float = 14.0) -> float:
    """The largest bob's diameter (pt): ``largest`` where the links are long on screen,
    else 45% of the shortest link's length there (``link`` m of a ``span`` m wide scene
    drawn ``width`` pt wide), so that 50 short links still show between their bobs; never
    below 2 pt."""
    if link <= 0 or span <= 0:
        return largest
    return float(min(largest, max(2.0, 0.45 * link * width / span)))


def _write_gif(out, images, fps) -> None:
    """An animated GIF, every frame on the first frame's palette (quantising once)."""
    from PIL import Image

    first = None
    rest = []
    for rgba in images:
        im = Image.fromarray(rgba[..., :3].copy())
        if first is None:
            first = im.quantize(colors=128, dither=Image.Dither.NONE)
        else:
            rest.append(im.quantize(palette=first, dither=Image.Dither.NONE))
    first.save(out, save_all=True, append_images=rest, duration=round(1000 / fps), loop=0,
               optimize=False)


def _write_mp4(out, images, fps, size) -> None:
    """An H.264 MP4 by piping raw frames to ffmpeg."""
    import subprocess

    import numpy as np

    from matplotlib import rcParams

    w, h = size
    cmd = [rcParams["animation.ffmpeg_path"], "-y", "-loglevel", "error", "-f", "rawvideo",
           "-pix_fmt", "rgba", "-s", f"{w}x{h}", "-r", str(fps), "-i", "-",
           "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p", out]
    with subprocess.Popen(cmd, stdin=subprocess.PIPE) as proc:
        for rgba in images:
            proc.stdin.write(np.ascontiguousarray(rgba).tobytes())
        proc.stdin.close()
        if proc.wait():
            raise click.ClickException(f"ffmpeg failed writing {out}")
