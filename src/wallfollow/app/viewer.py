"""Watch a policy live in a pygame window, or record it to a GIF / MP4 without one (``wallfollow view``).

Keys: space pause, n or right arrow single-step (when paused), + / - speed up / slow down, b toggle the
beams, r restart the episode from its start pose, q or escape quit. pygame and imageio are the
``wallfollow[viewer]`` extra.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import BinaryIO

import numpy as np
from numpy.typing import NDArray
from PIL import GifImagePlugin, Image

from wallfollow.agent.policy import GreedyPolicy
from wallfollow.app.env import RENDER_FPS, WallFollowEnv
from wallfollow.app.render import RGBArray, palette_rgb, to_palette
from wallfollow.config import Config
from wallfollow.errors import WallfollowError
from wallfollow.optional import MP4_BACKEND_HINT, import_imageio, import_pygame
from wallfollow.run.evaluate import RolloutRecorder
from wallfollow.task.encoding import CLASS_NAMES
from wallfollow.task.reward import action_name

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)  # multiples of real time
VIDEO_SUFFIXES = (".gif", ".mp4")
MAX_RECORD_FRAMES = 20_000  # one recording: 83 minutes of simulated time at 4 frames a second


class Viewer:
    """A greedy policy driving a ``WallFollowEnv``; what the window shows and what the keys do.

    Args:
        cfg: the policy's config.
        q: Q table (states, actions); the policy is greedy in it, ties broken from the viewer's generator.
        world: built-in world name or Stage world path.
        seed: seeds the start poses and the tie-breaks.
        max_s: time cap of one episode [s]; the next episode starts when one ends.
    """

    def __init__(self, cfg: Config, q: NDArray[np.float64], world: str, seed: int = 0, max_s: float = 120.0):
        self.env = WallFollowEnv(cfg, world=world, max_episode_s=max_s, render_mode="rgb_array")
        self.policy = GreedyPolicy(q)
        self.rng = np.random.default_rng(seed)
        self.seed = seed
        self.paused = False
        self.speed_index = SPEEDS.index(1.0)
        self.episode = 0
        self.total_steps = 0
        self.last_end = ""
        self.state = 0
        self._start = np.zeros(3)
        self.recorder = RolloutRecorder(self.env.task.encoder, self.env.task.state_s)  # for view --bag
        self._new_episode(seed)

    @property
    def speed(self) -> float:
        return SPEEDS[self.speed_index]

    @property
    def fps(self) -> float:
        """Steps per wall-clock second at the current speed."""
        return RENDER_FPS * self.speed

    def _new_episode(self, seed: int | None = None) -> None:
        _, info = self.env.reset(seed=seed)
        self.state = int(info["state"])
        self._start = self.env.task.pose.copy()
        self.recorder.begin(self._start, self.state)

    def restart(self) -> None:
        """The current episode again, from its start pose."""
        _, info = self.env.reset(options={"pose": self._start})
        self.state = int(info["state"])
        self.recorder.begin(self.env.task.pose, self.state)

    def advance(self) -> None:
        """One step of the policy; a new episode begins after one ends."""
        a = self.policy.act(self.state, self.rng)
        _, reward, terminated, truncated, info = self.env.step(a)
        self.state = int(info["state"])
        self.total_steps += 1
        end = str(info["end"]) if terminated or truncated else ""
        self.recorder.step(a, float(reward), self.env.task.pose, self.state, end)
        if terminated or truncated:
            self.last_end = str(info["end"])
            self.episode += 1
            self._new_episode()

    def handle_key(self, name: str) -> bool:
        """Act on a key (pygame's key name); False means quit."""
        if name in ("q", "escape"):
            return False
        if name == "space":
            self.paused = not self.paused
        elif name in ("n", "right") and self.paused:
            self.advance()
        elif name in ("+", "=", "[+]", "keypad +"):
            self.speed_index = min(len(SPEEDS) - 1, self.speed_index + 1)
        elif name in ("-", "[-]", "keypad -"):
            self.speed_index = max(0, self.speed_index - 1)
        elif name == "b":
            self.env.show_beams = not self.env.show_beams
        elif name == "r":
            self.restart()
        return True

    def frame(self) -> RGBArray:
        """The current frame, the panel showing the policy's Q row of the current state."""
        return self.env.frame(self.policy.q[self.state])

    def caption(self) -> str:
        """One status line: time, state, last action and reward, speed."""
        task = self.env.task
        classes = " ".join(CLASS_NAMES[c][0] for c in task.encoder.decode(self.state))
        if task.encoder.sonar is not None:
            classes += "  sonar " + ("NEAR" if task.encoder.sonar_near(self.state) else "clear")
        act = self.env._last_action
        rew = self.env._last_reward
        parts = [
            f"{self.env.world_name}  ep {self.episode}  t {task.sim_s:6.2f} s  {task.distance_m:6.2f} m",
            f"R1-R4 {classes}",
            f"{action_name(act) if act is not None else '-':7s} r {rew if rew is not None else 0.0:+.2f}",
            f"x{self.speed:g}" + ("  PAUSED" if self.paused else ""),
        ]
        if self.last_end:
            parts.append(f"last end: {self.last_end}")
        return "   ".join(parts)


def run_window(viewer: Viewer, max_steps: int | None = None) -> int:
    """The live window until quit (or ``max_steps`` policy steps); returns the steps taken."""
    pg = import_pygame()
    try:
        pg.display.init()  # not pg.init(): no audio device needed
    except pg.error as exc:
        raise WallfollowError(f"cannot open a window: {exc} (DISPLAY={os.environ.get('DISPLAY')})") from None
    pg.font.init()
    try:
        img = viewer.frame()
        screen = pg.display.set_mode((img.shape[1], img.shape[0] + 22))
        pg.display.set_caption("wallfollow view")
        font = pg.font.Font(None, 20) if pg.font.get_init() else None
        clock = pg.time.Clock()
        running = True
        while running:
            for event in pg.event.get():
                if event.type == pg.QUIT:
                    running = False
                elif event.type == pg.KEYDOWN:
                    running = viewer.handle_key(pg.key.name(event.key)) and running
            if not running:
                break
            if not viewer.paused:
                viewer.advance()
            if max_steps is not None and viewer.total_steps >= max_steps:
                break
            img = viewer.frame()
            screen.fill((0, 0, 0))
            screen.blit(pg.surfarray.make_surface(img.swapaxes(0, 1)), (0, 22))
            if font is not None:
                screen.blit(font.render(viewer.caption(), True, (230, 230, 230)), (4, 4))
            pg.display.flip()
            clock.tick(viewer.fps if not viewer.paused else 30)
        return viewer.total_steps
    finally:
        pg.display.quit()
        pg.quit()


class _GifStream:
    """An endlessly looping GIF written one frame at a time, only the last frame held: each frame after the
    first is the rectangle that changed, on the renderer's exact palette (Pillow's GIF encoder; fast)."""

    def __init__(self, path: Path, frame_ms: int) -> None:
        self.out: BinaryIO = open(path, "wb")  # closed by close()
        self.frame_ms = frame_ms
        self.palette = palette_rgb().reshape(-1).tolist()
        self.previous: NDArray[np.uint8] | None = None

    def _indexed(self, frame: RGBArray) -> NDArray[np.uint8]:
        idx = to_palette(frame)
        if idx is None:  # not a renderer frame: the nearest colours of the palette
            ref = Image.new("P", (1, 1))
            ref.putpalette(self.palette)
            idx = np.asarray(Image.fromarray(frame).quantize(palette=ref, dither=Image.Dither.NONE))
        return idx

    def write(self, frame: RGBArray) -> None:
        idx = self._indexed(frame)
        im = Image.fromarray(idx, mode="P")
        im.putpalette(self.palette)
        if self.previous is None:
            header, _ = GifImagePlugin.getheader(im, None, {"loop": 0, "duration": self.frame_ms})
            chunks = [*header, *GifImagePlugin.getdata(im, (0, 0), duration=self.frame_ms)]
        else:
            changed = idx != self.previous
            rows, cols = np.flatnonzero(changed.any(axis=1)), np.flatnonzero(changed.any(axis=0))
            x0, y0, x1, y1 = (
                (0, 0, 1, 1) if rows.size == 0 else (cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)
            )
            part = im.crop((int(x0), int(y0), int(x1), int(y1)))
            chunks = GifImagePlugin.getdata(part, (int(x0), int(y0)), duration=self.frame_ms, disposal=1)
        for chunk in chunks:
            self.out.write(chunk)
        self.previous = idx

    def close(self) -> None:
        try:
            self.out.write(b";")  # the GIF trailer
        finally:
            self.out.close()


class _Mp4Stream:
    """An MP4 written one frame at a time through imageio's ffmpeg writer."""

    def __init__(self, path: Path, fps: float) -> None:
        self.writer = import_imageio().get_writer(path, format="FFMPEG", fps=fps)

    def write(self, frame: RGBArray) -> None:
        self.writer.append_data(frame)

    def close(self) -> None:
        self.writer.close()


def record(viewer: Viewer, path: Path, steps: int, every: int = 1) -> int:
    """Write ``steps`` policy steps (plus the first frame) as a GIF or MP4, headless; returns frames.

    One frame is kept in ``every`` (the video plays ``every`` times faster than real time). Frames are
    streamed to the file as they are drawn, never held, so memory does not grow with the length (at most
    ``MAX_RECORD_FRAMES``); the file is written under a temporary name and renamed into place complete. GIFs
    are written with Pillow on the renderer's exact palette; MP4 needs imageio with an ffmpeg backend
    (``imageio-ffmpeg``).
    """
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise WallfollowError(f"--record writes {' or '.join(VIDEO_SUFFIXES)}, got {suffix or 'no suffix'}")
    if steps // every + 2 > MAX_RECORD_FRAMES:
        raise WallfollowError(
            f"--record would write {steps // every + 2:,} frames, more than the limit of "
            f"{MAX_RECORD_FRAMES:,}; record fewer --steps (or a shorter --max-s)"
        )
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")  # (ffmpeg reads the suffix)
    stream: _GifStream | _Mp4Stream | None = None
    try:
        stream = (
            _GifStream(tmp, round(1000 / viewer.fps)) if suffix == ".gif" else _Mp4Stream(tmp, viewer.fps)
        )
        stream.write(viewer.frame())
        frames = 1
        for k in range(1, steps + 1):
            viewer.advance()
            if k % every == 0 or k == steps:
                stream.write(viewer.frame())
                frames += 1
        done, stream = stream, None
        done.close()
        os.replace(tmp, path)
    except (ImportError, OSError, ValueError, RuntimeError) as exc:
        cause = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        hint = f" ({MP4_BACKEND_HINT})" if suffix == ".mp4" and not isinstance(exc, OSError) else ""
        raise WallfollowError(f"cannot write video: {cause}{hint}", str(path)) from None
    finally:
        if stream is not None:  # failed part way: close what is open before removing it
            with contextlib.suppress(Exception):
                stream.close()
        tmp.unlink(missing_ok=True)
    return frames
