"""``view --record``: frames streamed to the file (memory does not grow with the length), exact on the
renderer's palette, bounded in number, and no partial file on failure."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.conftest import assert_one_line_error
from wallfollow.app.cli import main
from wallfollow.app.render import RGBArray
from wallfollow.app.viewer import MAX_RECORD_FRAMES, Viewer, record
from wallfollow.config_io import load_config
from wallfollow.errors import WallfollowError


def _viewer() -> Viewer:
    rng = np.random.default_rng(3)
    return Viewer(load_config("paper"), rng.random((81, 3)), "small_room", seed=1, max_s=20.0)


def test_the_gif_holds_exactly_the_frames_drawn(tmp_path: Path) -> None:
    drawn, viewer = [], _viewer()
    draw = viewer.frame

    def frame() -> RGBArray:
        drawn.append(draw())
        return drawn[-1]

    viewer.frame = frame  # type: ignore[method-assign]
    assert record(viewer, tmp_path / "clip.gif", 40) == 41
    with Image.open(tmp_path / "clip.gif") as gif:
        assert getattr(gif, "n_frames", 1) == 41 and gif.info["loop"] == 0 and gif.info["duration"] == 250
        for i, expected in enumerate(drawn):
            gif.seek(i)
            np.testing.assert_array_equal(np.asarray(gif.convert("RGB")), expected, err_msg=f"frame {i}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["clip.gif"]


def _peak_bytes(path: Path, steps: int) -> int:
    viewer = _viewer()
    tracemalloc.start()
    try:
        record(viewer, path, steps)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_memory_does_not_grow_with_the_length(tmp_path: Path, suffix: str) -> None:
    frame_bytes = _viewer().frame().nbytes
    short = _peak_bytes(tmp_path / f"short{suffix}", 10)
    long = _peak_bytes(tmp_path / f"long{suffix}", 120)  # held, 120 frames would be 120 frame_bytes more
    assert long < short + 10 * frame_bytes, (short, long, frame_bytes)


def test_more_frames_than_the_limit_are_refused_before_any_work(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    q = tmp_path / "q.npz"
    np.savez(q, q=np.zeros((81, 3)))
    for extra in (["--steps", str(MAX_RECORD_FRAMES)], ["--max-s", "86400"]):  # a day: 345,600 frames
        rc = main(["view", str(q), "--world", "small_room", "--record", str(tmp_path / "x.gif"), *extra])
        assert_one_line_error(rc, capsys.readouterr().err, f"limit of {MAX_RECORD_FRAMES:,}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["q.npz"]


def test_a_failure_part_way_leaves_no_file(tmp_path: Path) -> None:
    viewer, calls = _viewer(), iter(range(10**6))
    advance = viewer.advance

    def failing() -> None:
        if next(calls) == 5:
            raise OSError(28, "No space left on device")
        advance()

    viewer.advance = failing  # type: ignore[method-assign]
    with pytest.raises(WallfollowError, match=r"clip\.gif: cannot write video: No space left on device"):
        record(viewer, tmp_path / "clip.gif", 20)
    assert list(tmp_path.iterdir()) == []
