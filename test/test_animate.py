"""``python -m susp_ros.report --animate BAG``: the frame count, a file that decodes, one-line refusals,
and what a frame holds.

The bag is the committed frozen bag (a 0.05 s lock-step run): a run of duration T at fps gives
floor(T * fps) + 1 frames (t_i = i / fps, both ends in), checked at a rate that divides T and
one that does not; PIL opens the GIF and counts its frames and their durations. A frame's artists
are read back from the figure: the body drawn at N times the bag's heave and roll, the scale bar
N L tall with its label, the acceleration beside the vehicle equal to the bag's, the cursors at t_i.
"""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pytest
from helpers import ROOT, assert_one_line_error, run_cli
from PIL import Image

from susp_ros.analysis import animate
from susp_ros.bag.reader import read_bag
from susp_ros.bag.series import bag_columns
from susp_ros.model.params import load_params
from susp_ros.wire import topics as tp

FROZEN = ROOT / "test" / "resources" / "frozen_bag"
TRUNCATED = ROOT / "test" / "resources" / "frozen_bag_truncated"


def _duration_s() -> float:
    return float(bag_columns(FROZEN)["t"][-1])


@pytest.mark.slow
@pytest.mark.parametrize("fps", [100, 30])
def test_frame_count_is_duration_times_fps_and_the_gif_decodes(tmp_path, fps):
    out = tmp_path / "run.gif"
    proc = run_cli("susp_ros.report", "--animate", str(FROZEN), "--out", str(out), "--fps", str(fps))
    assert proc.returncode == 0, proc.stderr
    duration = _duration_s()
    assert duration == 0.05 and read_bag(FROZEN).counts[tp.JOINT_STATES.name] == 51
    expected = math.floor(duration * fps + 1e-9) + 1  # 100 fps: 6 frames (t = 0 .. 0.05); 30 fps: 2 (0, 1/30)
    assert expected == {100: 6, 30: 2}[fps]
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == expected
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            im.convert("RGB").load()  # every frame decodes
            durations.append(im.info["duration"])
    assert all(abs(d - 1000 / fps) <= 10 for d in durations), durations  # GIF delays are in 10 ms steps
    assert f"({expected} frames at {fps} fps, motion x " in proc.stderr
    assert not [p for p in tmp_path.iterdir() if p.name != "run.gif"]  # no temporary file left


@pytest.mark.slow
def test_the_default_output_is_created_with_its_folder(tmp_path):
    proc = run_cli("susp_ros.report", "--animate", str(FROZEN), "--fps", "20", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with Image.open(tmp_path / "out" / "animation.gif") as im:
        assert im.n_frames == 2


def _refused(tmp_path, *args: str, needles: tuple[str, ...]) -> None:
    out = tmp_path / "old.gif"
    out.write_bytes(b"the user's file")
    proc = run_cli("susp_ros.report", *args)
    assert proc.returncode == 2, proc.stderr
    assert_one_line_error(proc, *needles)
    assert out.read_bytes() == b"the user's file"  # nothing overwritten
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "copy") == ["old.gif"]  # nothing left behind


@pytest.mark.slow
def test_bad_input_is_one_line_exit_2_and_nothing_overwritten(tmp_path):
    out = str(tmp_path / "old.gif")
    _refused(tmp_path, "--animate", str(tmp_path / "nowhere"), "--out", out, needles=("nowhere",))
    not_a_bag = tmp_path / "copy"
    not_a_bag.mkdir()
    _refused(tmp_path, "--animate", str(not_a_bag), "--out", out, needles=(str(not_a_bag),))
    not_a_bag.rmdir()
    shutil.copytree(TRUNCATED, not_a_bag)  # a bag cut short, without metadata.yaml
    _refused(tmp_path, "--animate", str(not_a_bag), "--out", out, needles=(str(not_a_bag),))
    shutil.rmtree(not_a_bag)
    _refused(tmp_path, "--animate", str(FROZEN), "--out", str(tmp_path / "x.txt"), needles=("--out", ".gif"))
    _refused(tmp_path, "--animate", str(FROZEN), "--out", out, "--at", "0.01", needles=("--at", ".png"))
    _refused(tmp_path, "--animate", str(FROZEN), "--out", str(tmp_path / "f.png"), "--at", "-1", needles=("--at",))
    _refused(tmp_path, "--animate", str(FROZEN), "--out", out, "--fps", "0", needles=("--fps", "[1, 100]"))
    _refused(tmp_path, "--animate", str(FROZEN), "--out", out, "--fps", "2.5", needles=("--fps",))
    _refused(tmp_path, "--animate", str(FROZEN), str(FROZEN), "--out", out, needles=("--animate", "one bag"))
    _refused(tmp_path, str(FROZEN), "--out", str(tmp_path / "r"), "--fps", "10", needles=("--fps", "--animate"))
    _refused(tmp_path, "--animate", str(FROZEN), "--out", "/proc/x.gif", needles=("--out", "/proc"))
    if shutil.which("ffmpeg") is None:
        _refused(tmp_path, "--animate", str(FROZEN), "--out", str(tmp_path / "a.mp4"), needles=("ffmpeg", ".gif"))


@pytest.mark.slow
def test_one_frame_as_a_small_png(tmp_path):
    out = tmp_path / "frame.png"
    proc = run_cli("susp_ros.report", "--animate", str(FROZEN), "--out", str(out), "--at", "0.03")
    assert proc.returncode == 0, proc.stderr
    assert "t = 0.03 s" in proc.stderr
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size == (640, 416)  # 8.0 x 5.2 in at 80 dpi
    assert out.stat().st_size < 150_000
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # a new file's mode, not the temporary file's 0600


def test_the_auto_motion_scale_is_the_smallest_1_2_5_step_that_shows_the_motion():
    series = [s * 10.0**k for k in range(5) for s in (1, 2, 5)]
    for x in (2e-5, 4e-4, 3e-3, 7.5e-3, 0.02, 0.149):
        want = min(n for n in series if n * x >= animate.AUTO_MOTION_M)
        assert animate.auto_motion_scale(x) == want, x
        assert animate.AUTO_MOTION_M <= want * x <= 2.5 * animate.AUTO_MOTION_M
    assert animate.auto_motion_scale(0.15) == animate.auto_motion_scale(0.3) == 1.0  # already visible
    assert animate.auto_motion_scale(0.0) == animate.auto_motion_scale(math.nan) == 1.0
    assert animate.auto_motion_scale(1e-12) == animate.MAX_MOTION_SCALE


@pytest.mark.slow
def test_the_animation_draws_the_bags_motion_scaled_and_says_by_how_much(tmp_path):
    cols = bag_columns(FROZEN)
    a = load_params().vehicle.half_track
    body = np.abs(cols["z_b"]) + a * np.abs(cols["theta"])
    excursion = max(float(np.max(v)) for v in (body, np.abs(cols["z_lw"]), np.abs(cols["z_rw"]),
                                                 np.abs(cols["z_lr"]), np.abs(cols["z_rr"])))
    want = animate.auto_motion_scale(excursion)
    assert want > 1.0  # millimetres: true scale would show nothing
    out = tmp_path / "run.gif"
    proc = run_cli("susp_ros.report", "--animate", str(FROZEN), "--out", str(out), "--fps", "100")
    assert proc.returncode == 0 and f"motion x {want:g})" in proc.stderr, proc.stderr
    proc = run_cli("susp_ros.report", "--animate", str(FROZEN), "--out", str(out), "--motion-scale", "1")
    assert proc.returncode == 0 and "motion x 1)" in proc.stderr, proc.stderr


@pytest.mark.slow
def test_a_bad_motion_scale_is_refused(tmp_path):
    out = str(tmp_path / "x.gif")
    for bad in ("0.5", "abc", "inf", "20000"):
        _refused(tmp_path, "--animate", str(FROZEN), "--out", out, "--motion-scale", bad, needles=("--motion-scale",))
    _refused(tmp_path, str(FROZEN), "--out", str(tmp_path / "r"), "--motion-scale", "5",
             needles=("--motion-scale", "--animate"))


def test_the_scale_bar_is_a_1_2_5_length_drawn_between_0_2_and_0_5_m():
    series = [step * 10.0**k for k in range(-6, 1) for step in (1, 2, 5)]
    for n in (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 3.0, 250.0, animate.MAX_MOTION_SCALE):
        length = animate.scale_bar_m(n)
        assert any(math.isclose(length, x, rel_tol=1e-12) for x in series), (n, length)
        assert 0.2 < n * length <= 0.5, (n, length)  # the next length of the series would be drawn > 0.5 m
    assert animate.scale_bar_m(20.0) == 0.02 and animate.scale_bar_m(1.0) == 0.5 and animate.scale_bar_m(5.0) == 0.1


def _frame(motion_scale, t_s: float, fps: int = 100):
    from susp_ros.analysis.runs import read_run

    run = read_run(FROZEN)
    tl = animate.timeline(run, fps)
    fig, draw, scale = animate.picture(run, tl, load_params(), fps, motion_scale)
    i = int(np.argmin(np.abs(tl.t - t_s)))
    draw(i)
    artists = {a.get_gid(): a for ax in fig.axes for a in (*ax.lines, *ax.texts, *ax.patches) if a.get_gid()}
    artists.update({t.get_gid(): t for t in fig.texts if t.get_gid()})
    return fig, artists, scale, float(tl.t[i])


@pytest.mark.parametrize("motion_scale", [20.0, None, 1.0])
def test_a_frame_states_the_factor_has_a_scale_bar_and_the_acceleration_with_a_cursor(motion_scale):
    import matplotlib.pyplot as plt

    from susp_ros.wire import markers as mk

    cols = bag_columns(FROZEN)  # lock-step, 1 kHz: a sample at every frame time of 100 fps
    fig, art, scale, t_i = _frame(motion_scale, 0.05)
    try:
        if motion_scale is not None:
            assert scale == motion_scale
        else:  # auto: the run's own excursion, as the test above derives it
            a = load_params().vehicle.half_track
            body = np.abs(cols["z_b"]) + a * np.abs(cols["theta"])
            assert scale == animate.auto_motion_scale(max(float(np.max(body)), *(
                float(np.max(np.abs(cols[c]))) for c in ("z_lw", "z_rw", "z_lr", "z_rr")))) > 1.0
        assert t_i == 0.05
        k = int(np.flatnonzero(np.isclose(cols["t"], t_i, rtol=0, atol=1e-12))[0])
        # the factor, stated twice: the frame's line and the scale bar's label
        stated = "true scale" if scale == 1.0 else f"motion x {scale:g}"
        assert art[animate.GID_TEXT].get_text().startswith("t = 0.050 s") and f"({stated})" in \
            art[animate.GID_TEXT].get_text()
        length = {20.0: 0.02, 1.0: 0.5}.get(scale, animate.scale_bar_m(scale))
        assert art[animate.GID_SCALE_LABEL].get_text() == f"{1e3 * length:g} mm\n{stated}"
        ys = art[animate.GID_SCALE_BAR].get_ydata()
        assert math.isclose(ys[1] - ys[0], scale * length, rel_tol=1e-12)  # N x L in the picture's metres
        xs = art[animate.GID_SCALE_BAR].get_xdata()
        assert xs[0] == xs[1] > 0.5 * mk.BODY_SIZE[1]  # vertical, right of the body
        # the body at N times the bag's heave and roll at t_i (its box's centre and its slope), the road line
        # at N times the road heights under the tires
        box = art[f"marker_{mk.BODY}"].get_xy()[:4]
        centre = box.mean(axis=0)
        assert abs(centre[1] - mk.BODY_HEIGHT - scale * cols["z_b"][k]) < 1e-11
        roll = math.atan2(box[1, 1] - box[0, 1], -(box[1, 0] - box[0, 0]))  # screen x = -y
        assert abs(roll - scale * cols["theta"][k]) < 1e-11
        assert abs(cols["theta"][k]) > 1e-6 and abs(cols["z_b"][k]) > 1e-6  # it moves at t_i
        road = art[f"marker_{mk.ROAD}"].get_ydata()
        np.testing.assert_allclose(road, scale * np.repeat([cols["z_lr"][k], cols["z_rr"][k]], 2), rtol=1e-12, atol=0)
        vehicle = art[f"marker_{mk.ROAD}"].axes
        # beside the vehicle: the bag's body acceleration over the run, the cursor at t_i
        np.testing.assert_array_equal(art[animate.GID_ACCEL].get_xdata(), cols["t"])
        np.testing.assert_array_equal(art[animate.GID_ACCEL].get_ydata(), cols["ddz_b"])
        assert art[animate.GID_ACCEL].axes is not vehicle
        assert list(art[animate.GID_ACCEL_CURSOR].get_xdata()) == [t_i, t_i]
        assert list(art[animate.GID_STRIP_CURSOR].get_xdata()) == [t_i, t_i]
    finally:
        plt.close(fig)
