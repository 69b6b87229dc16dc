"""``python -m susp_ros.report --animate BAG``: an animated picture of the half-vehicle over a run.

Drawn from the bag alone (its recorded state, road heights, applied areas, body acceleration and
strut compressions; no simulation): each frame (:func:`picture`) is the picture of
``/suspension/markers`` (:func:`susp_ros.wire.markers.vehicle_shapes`, seen from behind: body box,
wheels, struts coloured by orifice opening, road line under the tires) at the frame's time, with a
vertical scale bar of the motion scale beside it; to its right the body's vertical acceleration
ddz_b over the whole run with a cursor at the frame's time; below both a strip of body
displacement and roll with the same cursor; and a line of the time and the metrics so far: the
running RMS body acceleration and the largest strut compression |s| up to that time. The model
file (``--config``) gives only the drawing's geometry (a, A_min, A_max).

Frames: at t_i = i / fps from t = 0 to the bag's last state, both ends included, so a run of
duration T gives ``floor(T * fps + 1e-9) + 1`` frames (a 1 s run at 20 fps: 21). Each quantity is
taken at t_i from its own recorded times (linear interpolation between the two nearest samples;
a lock-step bag has a sample at every frame time when fps divides the control rate). The
animation plays in sim time (one second of run per second of animation).

GIF through matplotlib's PillowWriter; MP4 through FFMpegWriter when ffmpeg is installed; a ``.png``
``--out`` is the one frame nearest ``--at`` (a picture for a document, 64 colours). The
file is written to a temporary file beside ``--out`` and moved into place at the end, so a
failure leaves no partial file and an existing one unchanged.

Motion scale: the body heaves millimetres and rolls milliradians under a body metres wide, which at
true scale no frame shows. Every position drawn (z_b, theta, z_lw, z_rw and the road heights) is
multiplied by one factor N, the same for the whole run and printed on every frame ("motion x N");
N = 1 is true scale. ``auto`` (the default) takes the smallest N of the series 1, 2, 5, 10, 20, 50,
... with which the run's largest excursion (the largest |z| of a body corner, |z_b| + a |theta|, of a
wheel or of the road) is drawn at least :data:`AUTO_MOTION_M` tall (so at most 2.5 times that: the
steps grow by at most 2.5), capped at :data:`MAX_MOTION_SCALE`; a run that already moves that much is
drawn at true scale. The strip below the picture and the acceleration beside it always show the true
values. The scale bar (:func:`scale_bar_m`) is a true length L of the series ..., 1, 2, 5, 10, 20, 50, ...
mm drawn N L tall (more than 0.2 and at most 0.5 m of the picture) from the road datum up, right of
the body, labelled with L and N (at N = 20: "20 mm" over "motion x 20"). The scaling is the markers' own
(:func:`susp_ros.wire.markers.vehicle_shapes`, ``motion_scale``).
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from susp_ros.analysis.checks import bag_problems, problem_line
from susp_ros.analysis.runs import RecordedRun, read_run
from susp_ros.bag.reader import BagError
from susp_ros.errors import UserError
from susp_ros.files import check_output_dir, check_writable
from susp_ros.model.params import Params
from susp_ros.wire import markers as mk

SUFFIXES = (".gif", ".mp4", ".png")  # .png: one frame (``--at``)
DEFAULT_FPS = 20
MAX_FPS = 100
#: ``auto`` motion scale: the run's largest excursion is drawn at least this tall [m].
AUTO_MOTION_M = 0.15
#: The largest motion scale accepted.
MAX_MOTION_SCALE = mk.MAX_MOTION_SCALE
#: The tallest the scale bar is drawn [m of the picture]; it is at least 0.4 times that.
SCALE_BAR_MAX_M = 0.5
#: ``gid`` of the artists a frame is made of besides the vehicle's shapes (tests find them by it).
GID_SCALE_BAR, GID_SCALE_LABEL, GID_ACCEL, GID_ACCEL_CURSOR, GID_STRIP_CURSOR, GID_TEXT = (
    "scale_bar", "scale_bar_label", "accel", "accel_cursor", "strip_cursor", "frame_text")
#: The columns a frame's vehicle is drawn from.
COLUMNS = ("z_b", "theta", "z_lw", "z_rw", "z_lr", "z_rr", "area_l", "area_r", "ddz_b", "s_l", "s_r")


def frame_count(duration_s: float, fps: int) -> int:
    """Frames of a run of ``duration_s`` at ``fps``: t_i = i / fps for t_i <= duration, both ends in."""
    return int(math.floor(duration_s * fps + 1e-9)) + 1


def auto_motion_scale(largest_excursion_m: float) -> float:
    """The ``auto`` motion scale for a run whose largest excursion is ``largest_excursion_m`` [m]
    (the module docstring gives the rule): 1, 2, 5, 10, 20, 50, ..."""
    x = float(largest_excursion_m)
    if not math.isfinite(x) or x <= 0.0 or x >= AUTO_MOTION_M:
        return 1.0
    decade = 1.0
    while True:
        for step in (1.0, 2.0, 5.0):
            n = step * decade
            if n * x >= AUTO_MOTION_M or n >= MAX_MOTION_SCALE:
                return n
        decade *= 10.0


def scale_bar_m(motion_scale: float) -> float:
    """The true length L [m] the scale bar stands for at ``motion_scale`` N: the largest of ..., 0.5, 1,
    2, 5, 10, 20, ... mm (from 1 um) whose drawn length N L is at most :data:`SCALE_BAR_MAX_M` (so more
    than 0.4 times it: the steps grow by at most 2.5)."""
    n = float(motion_scale)
    lengths = [step * 10.0**k for k in range(-6, 1) for step in (1.0, 2.0, 5.0)]  # 1 um .. 5 m
    return max((x for x in lengths if n * x <= SCALE_BAR_MAX_M), default=lengths[0])


def _length_text(length_m: float) -> str:
    return f"{1e3 * length_m:g} mm" if length_m < 1.0 else f"{length_m:g} m"


def parse_motion_scale(text: str) -> float | None:
    """``--motion-scale``: ``auto`` (None) or a number in [1, MAX_MOTION_SCALE].

    Raises
    ------
    UserError
        One line naming the option and the rule.
    """
    if text.strip().lower() == "auto":
        return None
    try:
        n = float(text)
    except ValueError:
        n = math.nan
    if not (math.isfinite(n) and 1.0 <= n <= MAX_MOTION_SCALE):
        raise UserError(f"--motion-scale: 'auto' or a number in [1, {MAX_MOTION_SCALE:g}] (got {text!r})")
    return n


def check_animation_options(out: str | os.PathLike, fps: int) -> Path:
    """``--out`` and ``--fps`` of ``--animate``, checked before any bag is read.

    Raises
    ------
    UserError
        One line naming the option and the rule.
    """
    path = Path(out)
    if path.suffix.lower() not in SUFFIXES:
        raise UserError(f"--out {path}: the animation is a .gif or .mp4 file, one frame a .png (got suffix "
                        f"{path.suffix!r})")
    if not isinstance(fps, int) or not 1 <= fps <= MAX_FPS:
        raise UserError(f"--fps {fps}: must be an integer in [1, {MAX_FPS}] (frames per second)")
    if path.parent.exists() or path.parent.is_symlink():
        check_writable(path, "--out")
    else:  # created once the bag has been read
        check_output_dir(path.parent, "--out")
    if path.suffix.lower() == ".mp4":
        from matplotlib.animation import FFMpegWriter

        if not FFMpegWriter.isAvailable():
            raise UserError(f"--out {path}: an .mp4 needs ffmpeg, which is not installed here: write a .gif")
    return path


@dataclass(frozen=True)
class Timeline:
    """The run's quantities at the frame times, and the running metrics."""

    t: np.ndarray
    values: dict[str, np.ndarray]
    rms_accel: np.ndarray  # running RMS of ddz_b over the samples recorded up to t_i [m/s^2]
    max_stroke: np.ndarray  # largest |s_l|, |s_r| recorded up to t_i [m]


def _at(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    keep = np.isfinite(values)
    if not np.any(keep):
        return np.full_like(t, np.nan)
    return np.interp(t, times[keep], values[keep])


def _running(times: np.ndarray, values: np.ndarray, t: np.ndarray, kind: str) -> np.ndarray:
    """Running RMS or max |x| of the finite samples recorded at or before each t_i (NaN before the first)."""
    keep = np.isfinite(values)
    times, values = times[keep], values[keep]
    n = np.searchsorted(times, t + 1e-12, side="right")  # samples up to t_i
    if kind == "rms":
        cum = np.concatenate(([0.0], np.cumsum(values**2)))
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(n > 0, np.sqrt(cum[n] / np.maximum(n, 1)), np.nan)
    cum = np.concatenate(([np.nan], np.maximum.accumulate(np.abs(values)))) if values.size else np.array([np.nan])
    return cum[n]


def timeline(run: RecordedRun, fps: int) -> Timeline:
    """The quantities of ``run`` at its frame times (:func:`frame_count`)."""
    cols = run.columns
    state_t = cols["t"]
    end = float(state_t[-1])
    t = np.arange(frame_count(end, fps)) / fps
    values = {name: _at(cols.time_of(name), cols[name], t) for name in COLUMNS}
    s_t = cols.time_of("s_l")
    stroke = np.fmax(np.abs(cols["s_l"]), np.abs(cols["s_r"]))
    return Timeline(t=t, values=values, rms_accel=_running(cols.time_of("ddz_b"), cols["ddz_b"], t, "rms"),
                    max_stroke=_running(s_t, stroke, t, "max"))


def _box(shape: mk.Shape) -> np.ndarray:
    """Corners (screen x = -y, screen y = z) of a shape's y-z section, turned by its roll."""
    _, sy, sz = shape.scale
    if shape.kind == mk.CYLINDER:  # axis along y: seen from behind, width along y by diameter along z
        sy, sz = shape.scale[2], shape.scale[0]
        theta = 0.0
    else:
        qx, _, _, qw = shape.orientation
        theta = 2.0 * math.atan2(qx, qw)
    c, s = math.cos(theta), math.sin(theta)
    corners = np.array([(-sy / 2, -sz / 2), (sy / 2, -sz / 2), (sy / 2, sz / 2), (-sy / 2, sz / 2)])
    y = shape.position[1] + c * corners[:, 0] - s * corners[:, 1]
    z = shape.position[2] + s * corners[:, 0] + c * corners[:, 1]
    return np.column_stack((-y, z))


def _line(shape: mk.Shape) -> tuple[list[float], list[float]]:
    return [-p[1] for p in shape.points], [p[2] for p in shape.points]


def largest_excursion(tl: Timeline, half_track_m: float) -> float:
    """The run's largest excursion drawn [m]: the largest |z| of a body corner (|z_b| + a |theta|), a
    wheel or the road under a tire, over the frames."""
    v = tl.values
    body = np.abs(v["z_b"]) + abs(float(half_track_m)) * np.abs(v["theta"])
    parts = [body, np.abs(v["z_lw"]), np.abs(v["z_rw"]), np.abs(v["z_lr"]), np.abs(v["z_rr"])]
    finite = [p[np.isfinite(p)] for p in parts]
    return max((float(p.max()) for p in finite if p.size), default=0.0)


def _frame_text(tl: Timeline, i: int, scale: float = 1.0) -> str:
    rms, stroke = tl.rms_accel[i], tl.max_stroke[i]
    rms_text = f"{rms:.3f} m/s²" if math.isfinite(rms) else "n/a"
    stroke_text = f"{1e3 * stroke:.1f} mm" if math.isfinite(stroke) else "n/a"
    motion = "true scale" if scale == 1.0 else f"motion x {scale:g}"
    return f"t = {tl.t[i]:.3f} s   RMS body acc. so far {rms_text}   max |s| so far {stroke_text}   ({motion})"


def _read(bag: str | os.PathLike, allow_incomplete: bool) -> RecordedRun:
    run = read_run(bag)
    problems = bag_problems(run)
    if problems and not allow_incomplete:
        raise BagError(problem_line(run, problems) + " (--allow-incomplete animates it anyway)")
    return run


def picture(run: RecordedRun, tl: Timeline, params: Params, fps: int, motion_scale: float | None = None):
    """The figure of ``run`` (the module docstring: vehicle and scale bar, acceleration beside it, the
    strip below), ``draw(i)``, which sets it to frame i, and the motion scale drawn. The artists carry a
    ``gid``: ``marker_<id>`` the vehicle's shapes (:mod:`susp_ros.wire.markers` ids), the others
    :data:`GID_SCALE_BAR` ...)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    a, lo, hi = params.vehicle.half_track, params.valve.orifice_area_min, params.valve.orifice_area_max
    scale = auto_motion_scale(largest_excursion(tl, a)) if motion_scale is None else float(motion_scale)

    def shapes(i: int) -> list[mk.Shape]:
        v = {name: float(tl.values[name][i]) for name in COLUMNS}
        frame = mk.VehicleFrame(z_b=v["z_b"], theta=v["theta"], z_lw=v["z_lw"], z_rw=v["z_rw"], z_lr=v["z_lr"],
                                z_rr=v["z_rr"], area_l=v["area_l"], area_r=v["area_r"])
        return mk.vehicle_shapes(frame, a, lo, hi, motion_scale=scale)

    fig = plt.figure(figsize=(8.0, 5.2))
    grid = fig.add_gridspec(2, 2, height_ratios=[3, 1], width_ratios=[3, 2], left=0.09, right=0.9, top=0.87,
                            bottom=0.1, hspace=0.35, wspace=0.3)
    ax, accel, strip = fig.add_subplot(grid[0, 0]), fig.add_subplot(grid[0, 1]), fig.add_subplot(grid[1, :])
    fig.suptitle(f"{run.scenario} / {run.controller} ({run.mode}), seen from behind", fontsize=10, y=0.985)
    first = shapes(0)
    patches = {s.id: ax.add_patch(Polygon(_box(s), closed=True, color=s.colour[:3], gid=f"marker_{s.id}"))
               for s in first if s.kind != mk.LINE_STRIP}
    lines = {s.id: ax.plot(*_line(s), color=s.colour[:3], lw=4 if s.id != mk.ROAD else 2, gid=f"marker_{s.id}")[0]
             for s in first if s.kind == mk.LINE_STRIP}
    half = 0.5 * mk.BODY_SIZE[1] + 0.45  # (room for the scale bar right of the body)
    ax.set_xlim(-half, half)
    ax.set_ylim(-0.3, mk.BODY_HEIGHT + 0.5 * mk.BODY_SIZE[2] + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("lateral position [m] (the vehicle's left on the left)", fontsize=8)
    ax.set_ylabel("height [m]", fontsize=8)
    ax.tick_params(labelsize=7)
    # the scale bar: a true length L drawn N L tall, in the margin right of the body, from the road datum up
    bar_m = scale_bar_m(scale)
    bar_x = 0.5 * mk.BODY_SIZE[1] + 0.22
    ax.plot([bar_x, bar_x], [0.0, scale * bar_m], color="k", lw=2, solid_capstyle="butt", gid=GID_SCALE_BAR)
    motion = "true scale" if scale == 1.0 else f"motion x {scale:g}"
    ax.text(bar_x, scale * bar_m + 0.05, f"{_length_text(bar_m)}\n{motion}", ha="center", va="bottom", fontsize=6,
            gid=GID_SCALE_LABEL)
    text = fig.text(0.5, 0.925, _frame_text(tl, 0, scale), ha="center", fontsize=7, gid=GID_TEXT)
    fig.text(0.01, 0.01, "strut colour: red = A_min (hardest), blue = A_max", fontsize=7)
    cols = run.columns  # the acceleration and the strip at the recorded rate, the cursors at the frame's time
    end_s = max(float(tl.t[-1]), 1.0 / fps)
    accel.plot(cols.time_of("ddz_b"), cols["ddz_b"], color="tab:green", lw=1, gid=GID_ACCEL)
    accel.set_title("body acceleration (true)", fontsize=8)
    accel.set_ylabel("ddz_b [m/s²]", fontsize=8)
    accel.set_xlabel("t [s]", fontsize=8)
    accel.set_xlim(0.0, end_s)
    accel.tick_params(labelsize=7)
    accel_cursor = accel.axvline(0.0, color="k", lw=1, gid=GID_ACCEL_CURSOR)
    strip.plot(cols.time_of("z_b"), 1e3 * cols["z_b"], color="tab:blue", lw=1)
    strip.set_ylabel("z_b [mm]", fontsize=8, color="tab:blue")
    roll = strip.twinx()
    roll.plot(cols.time_of("theta"), 1e3 * cols["theta"], color="tab:orange", lw=1)
    roll.set_ylabel("theta [mrad]", fontsize=8, color="tab:orange")
    for axis in (strip, roll):
        axis.tick_params(labelsize=7)
    strip.set_xlabel("t [s]", fontsize=8)
    strip.set_xlim(0.0, end_s)
    cursor = strip.axvline(0.0, color="k", lw=1, gid=GID_STRIP_CURSOR)

    def draw(i: int) -> None:
        for s in shapes(i):
            if s.kind == mk.LINE_STRIP:
                lines[s.id].set_data(*_line(s))
                lines[s.id].set_color(s.colour[:3])
            else:
                patches[s.id].set_xy(_box(s))
        text.set_text(_frame_text(tl, i, scale))
        for line in (cursor, accel_cursor):
            line.set_xdata([tl.t[i], tl.t[i]])

    return fig, draw, scale


def _replace_at_end(out: Path, write) -> None:
    """``write(tmp)`` to a temporary file beside ``out``, then moved onto it: a failure leaves ``out`` as it was."""
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent if str(out.parent) else ".", prefix=f".{out.stem}.", suffix=out.suffix)
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # a new file's mode (mkstemp makes it 0600)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_animation(bag: str | os.PathLike, out: str | os.PathLike, params: Params, *, fps: int = DEFAULT_FPS,
                    allow_incomplete: bool = False, dpi: int = 80,
                    motion_scale: float | None = None) -> tuple[Path, int, float]:
    """Write the animation of ``bag`` to ``out`` (.gif or .mp4); returns (out, frames written, the
    motion scale drawn). ``motion_scale`` None: ``auto`` (the module docstring).

    Raises
    ------
    BagError
        The bag cannot be read, or (without ``allow_incomplete``) does not hold the whole run
        its label names (one line naming the bag and the problem); nothing is written then.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter

    out = Path(out)
    run = _read(bag, allow_incomplete)
    tl = timeline(run, fps)
    fig, draw, scale = picture(run, tl, params, fps, motion_scale)
    writer = PillowWriter(fps=fps) if out.suffix.lower() == ".gif" else FFMpegWriter(fps=fps)

    def write(tmp: str) -> None:
        with writer.saving(fig, tmp, dpi):
            for i in range(len(tl.t)):
                draw(i)
                writer.grab_frame()

    try:
        _replace_at_end(out, write)
    finally:
        plt.close(fig)
    return out, len(tl.t), scale


def write_frame(bag: str | os.PathLike, out: str | os.PathLike, params: Params, t_s: float, *,
                fps: int = DEFAULT_FPS, dpi: int = 80, motion_scale: float | None = None) -> Path:
    """The animation's frame nearest ``t_s`` as a PNG of 64 colours (the README's picture)."""
    import matplotlib.pyplot as plt
    from PIL import Image

    out = Path(out)
    run = _read(bag, False)
    tl = timeline(run, fps)
    fig, draw, _ = picture(run, tl, params, fps, motion_scale)
    draw(int(np.argmin(np.abs(tl.t - t_s))))

    def write(tmp: str) -> None:
        fig.savefig(tmp, dpi=dpi, format="png")
        with Image.open(tmp) as im:
            small = im.convert("RGB").convert("P", palette=Image.Palette.ADAPTIVE, colors=64)
        small.save(tmp, format="PNG", optimize=True)

    try:
        _replace_at_end(out, write)
    finally:
        plt.close(fig)
    return out
