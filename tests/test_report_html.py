"""``report.html``: one self-contained page beside ``report.md`` (figures and an animated trajectory per
config embedded, tables, verdicts), opened in real headless Chromium when the machine has it."""

from __future__ import annotations

import base64
import contextlib
import io
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tests.chromium import CHROMIUM, chromium_page
from wallfollow.app.cli import main
from wallfollow.experiments.report_html import inline, markdown_to_html

TINY = ["stages.0.episodes=10", "stages.1.episodes=2", "snapshot_every=5", "stages.1.max_episode_s=20",
        "stages.0.max_episode_s=20"]  # fmt: skip
EVAL = ["--starts", "2", "--cap-small-room", "10", "--cap-office", "15", "--cap-hospital", "15"]
LAPTOP_PX = (1366, 768)


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A tiny reproduce (paper and robust, one seed each, beside the rule, 3 s animations): its folder and
    its stderr."""
    out = tmp_path_factory.mktemp("report") / "rep"
    sets = [a for s in TINY for a in ("--set", s)]
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):
        rc = main(["reproduce", "--seeds", "1", "--out", str(out), "--jobs", "2", "--configs", "paper,robust",
                   *sets, *EVAL, "--animation-s", "3"])  # fmt: skip
    assert rc == 0, stderr.getvalue()
    return out, stderr.getvalue()


def test_reproduce_writes_one_self_contained_page(reproduced: tuple[Path, str]) -> None:
    out, stderr = reproduced
    page = (out / "report.html").read_text(encoding="utf-8")
    report = (out / "report.md").read_text(encoding="utf-8")
    sources = re.findall(r'<img src="([^"]*)"', page)
    assert sources and all(s.startswith("data:image/") for s in sources)  # nothing to fetch
    assert not re.search(r"<(link|script)\b", page)
    figures = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    gifs = [s for s in sources if s.startswith("data:image/gif;base64,")]
    assert len(sources) == len(figures) + len(gifs) and len(gifs) == 3  # one animation per config
    for name in ("paper", "robust", "hand_written"):
        assert f'<h2 id="config-{name.replace("_", "-")}">Config <code>{name}</code></h2>' in page
        assert f"Animated: {name}, seed 0" in page
        gif = Image.open(out / "figures" / f"{name}-office.gif")
        assert getattr(gif, "n_frames", 1) == 1 + 12 // 2  # 3 s = 12 steps, every other one kept
    assert page.count("<table>") == len(re.findall(r"^\|---", report, re.M)) and "<th>metric</th>" in page
    verdicts = re.findall(r'<strong class="verdict (yes|no|open|none)">', page)
    assert len(verdicts) >= 16  # 8 claims x 2 configs
    assert "episodes trained or evaluated" in stderr  # the progress bar names what it counts


def test_the_page_embeds_what_the_markdown_shows(tmp_path: Path) -> None:
    md = "\n".join([
        "Intro with `a<b` code, **bold**, *italic*, a [link](sweep.md) and 5 * 3 * 2.",
        "second line of the same paragraph", "", "| a | b |", "|---|---|", "| 1 | **inconclusive** |", "",
        "1. *first* claim", "2. second", "", "- one", "- two", "", "```toml", "x = \"<y>\"", "```", "",
        "<details><summary>Resolved `cfg`</summary>", "", "```", "k = 1", "```", "", "</details>", "",
        "![Fig. 1](figures/f.png)",
    ])  # fmt: skip
    page = markdown_to_html(md, lambda src: f"data:x,{src}")
    intro = ("<p>Intro with <code>a&lt;b</code> code, <strong>bold</strong>, <em>italic</em>, a "
             '<a href="sweep.md">link</a> and 5 * 3 * 2. second line of the same paragraph</p>')  # fmt: skip
    assert intro in page
    assert '<td><strong class="verdict open">inconclusive</strong></td>' in page
    assert "<ol><li><em>first</em> claim</li><li>second</li></ol>" in page
    assert "<ul><li>one</li><li>two</li></ul>" in page
    assert '<pre><code class="language-toml">x = &quot;&lt;y&gt;&quot;</code></pre>' in page
    assert "<details><summary>Resolved <code>cfg</code></summary>" in page and "</details>" in page
    assert '<img src="data:x,figures/f.png" alt="Fig. 1">' in page
    assert inline("<script>") == "&lt;script&gt;"


@pytest.mark.skipif(
    not CHROMIUM.is_file(), reason="Chromium is not installed (Debian: apt-get install chromium)"
)
def test_report_html_in_headless_chromium(reproduced: tuple[Path, str], tmp_path: Path) -> None:
    """Opened at a laptop's width: every image loads (animations included), nothing is wider than the
    window, the console stays clean, and the screenshot shows the figures."""
    out, _ = reproduced
    width, height = LAPTOP_PX
    with chromium_page(tmp_path / "profile") as page:
        for domain in ("Runtime", "Log", "Page"):
            page.call(f"{domain}.enable")
        page.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1,
                  mobile=False)  # fmt: skip
        page.call("Page.navigate", url=(out / "report.html").resolve().as_uri())
        page.wait_for("Page.loadEventFired")
        images = page.evaluate(
            "[...document.images].map(i => [i.complete, i.naturalWidth, i.naturalHeight, i.alt,"
            " i.getBoundingClientRect().top + scrollY, i.getBoundingClientRect().width])"
        )
        scroll_width = page.evaluate("document.documentElement.scrollWidth")
        full_height = page.evaluate("document.documentElement.scrollHeight")
        shot = page.call(
            "Page.captureScreenshot",
            format="png",
            captureBeyondViewport=True,
            clip={"x": 0, "y": 0, "width": width, "height": min(full_height, 4000), "scale": 1},
        )
        errors = page.errors()  # fmt: skip
    assert len(images) == (out / "report.md").read_text(encoding="utf-8").count("![") + 3  # and the GIFs
    assert all(done and w > 100 and h > 100 for done, w, h, *_ in images), images  # all decoded
    assert sum("Animated" in alt for *_, alt, _top, _w in images) == 3  # paper, robust, the rule
    assert all(0 < shown <= width for *_, shown in images)  # scaled into the page
    assert scroll_width <= width  # no sideways scrolling at a laptop's width
    assert errors == []
    png = base64.b64decode(shot["data"])
    (tmp_path / "report.png").write_bytes(png)
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int64)
    assert pixels.shape[1] == width and pixels.std() > 20  # not blank
    first = next(top for *_, top, _w in images)  # the first figure, as drawn
    figure = pixels[int(first) + 20 : int(first) + 300, 100:900]
    assert len(np.unique(figure.reshape(-1, 3), axis=0)) > 50  # a drawn map, not an empty box
