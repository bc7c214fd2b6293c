"""The campaign report opened in a real browser (Debian's chromium, headless): the HTML file
shows its figures, embedded as data URIs, and not broken-image icons.

Marker ``viewer`` (excluded from the default run): skipped, with the reason, when chromium is
absent; with ``SOILBIN_REQUIRE_VIEWER=1`` (CI) a missing chromium fails instead, so the step
cannot pass by skipping.

How a figure is told from a broken image: the figures use colormaps (viridis, coolwarm) and
coloured lines, while text, rules, table borders, the broken-image icon and its alt text are
grey or black. A pixel is *strongly coloured* when its largest and smallest RGB channels
differ by more than :data:`CHROMA` (grey and anti-aliased black text: 0 to a few units).
"""
import base64
import io
import os
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pytest
from PIL import Image

from tiny import run_tiny

pytestmark = pytest.mark.viewer

REASON = "Debian's chromium is not installed (apt-get install chromium)"
WINDOW = (1400, 6000)  # [CSS px]; the tiny report is about 3,900 px tall (asserted below)
CONTENT_WIDTH = 960  # the report's body: max-width 60em at the default 16 px font
CHROMA = 60  # max - min of R, G, B above which a pixel is strongly coloured
BED_CAPTION = "The bed and the tool at the end of the pass"  # the bed view's alt text


def chromium():
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser():
    exe = chromium()
    if exe is None:
        if os.environ.get("SOILBIN_REQUIRE_VIEWER") == "1":
            pytest.fail(REASON + " (SOILBIN_REQUIRE_VIEWER=1)")
        pytest.skip(REASON)
    return exe


@pytest.fixture(scope="module")
def report(browser, tmp_path_factory):
    """The report folder of a one-run tiny campaign (medium sweep, 2 m/s, cohesion), written
    by ``soilbin run`` as it finishes."""
    tmp = tmp_path_factory.mktemp("viewer")
    _, results = run_tiny(tmp, "--tools", "medium", "--models", "cohesion", speeds=(2.0,))
    folder = results / "paper" / "tiny"
    assert (folder / "report.html").is_file()
    return folder


def _chromium(exe, html, *options, profile):
    """Run headless chromium on the file ``html`` with ``options``; returns its stdout."""
    done = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                           "--hide-scrollbars", f"--user-data-dir={profile}", *options,
                           html.as_uri()], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def screenshot(exe, html, tmp_path, name):
    """The page ``html`` as rendered in a WINDOW-sized window: an (h, w, 3) int array."""
    png = tmp_path / f"{name}.png"
    _chromium(exe, html, f"--screenshot={png}", "--window-size={},{}".format(*WINDOW),
              profile=tmp_path / "profile")
    with Image.open(png) as img:
        return np.asarray(img.convert("RGB")).astype(int)


def coloured(rgb):
    """How many pixels of ``rgb`` are strongly coloured."""
    return int(((rgb.max(axis=2) - rgb.min(axis=2)) > CHROMA).sum())


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.src = []

    def handle_starttag(self, tag, attrs):
        if tag == "img":
            self.src.append(dict(attrs).get("src") or "")


def img_sources(html_text):
    parser = _Images()
    parser.feed(html_text)
    return parser.src


def displayed_colour(src):
    """Strongly coloured pixels the embedded PNG ``src`` (a data URI) should show on the page:
    its own count, scaled by the area it is shrunk to (``img{max-width:100%}`` of the
    body's content width; the browser's device pixel ratio is 1)."""
    with Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1]))) as img:
        rgb = np.asarray(img.convert("RGB")).astype(int)
    scale = min(rgb.shape[1], CONTENT_WIDTH) / rgb.shape[1]
    return coloured(rgb) * scale ** 2


def with_broken(html_text, which=None):
    """``html_text`` with the src of every <img> (or of those whose alt text contains
    ``which``) replaced by a file that does not exist: the browser shows broken images."""
    def breaks(match):
        tag = match.group(0)
        if which is not None and which not in tag:
            return tag
        return re.sub(r'src="[^"]*"', 'src="figures/no-such-figure.png"', tag)

    return re.sub(r"<img [^>]*>", breaks, html_text)


def test_the_report_shows_its_figures_in_chromium(browser, report, tmp_path):
    html = report / "report.html"
    text = html.read_text()
    md = (report / "report.md").read_text()
    figures = re.findall(r"\]\((figures/[^)]+\.png)\)", md)
    assert "figures/bed_view.png" in figures and "figures/coordination.png" in figures

    # every <img> of the page chromium loaded is a PNG embedded as a data URI (one file)
    dom = _chromium(browser, html, "--dump-dom", profile=tmp_path / "profile")
    sources = img_sources(dom)
    assert len(sources) == len(figures) >= 4
    assert all(s.startswith("data:image/png;base64,") for s in sources), \
        [s[:40] for s in sources]
    assert img_sources(text) == sources

    # the whole page fits in the window (the last 200 rows are white): every figure is on it
    intact = screenshot(browser, html, tmp_path, "intact")
    assert (intact[-200:] >= 250).all()

    # What the figures should show: measured on this report 518,000 strongly coloured pixels
    # at display size (coordination view 496,000 - a viridis bed; bed view 19,700; the line
    # plots 1,000-2,000 each) and 520,000 on the screenshot. A threshold of half the
    # expected count allows for the browser's resampling and fails when the coordination
    # view (96 % of the count) is not shown; the bed view (4 %) is checked on its own below.
    expected = sum(displayed_colour(s) for s in sources)
    assert expected > 50_000  # the figures themselves are coloured
    shown = coloured(intact)
    assert shown > 0.5 * expected, (shown, expected)

    # The same page with broken images (icon and alt text, grey): measured 132 strongly
    # coloured pixels (anti-aliased text). Requiring fewer than 2 % of the intact count (about
    # 10,000) shows that the count above comes from the figures, not from the page around.
    broken_html = tmp_path / "broken.html"
    broken_html.write_text(with_broken(text))
    broken = coloured(screenshot(browser, broken_html, tmp_path, "broken"))
    assert broken < 0.02 * shown, (broken, shown)

    # Only the bed view broken: the page loses at least half of that figure's own count
    # (measured: 19,700 at display size, above a floor of 5,000 - its lifted and sunk
    # clumps - and the whole of it lost).
    without_bed = with_broken(text, BED_CAPTION)
    changed = [s for s, b in zip(sources, img_sources(without_bed)) if s != b]
    assert len(changed) == 1, "the bed view's <img> (by its alt text) not found"
    assert displayed_colour(changed[0]) > 5_000
    (tmp_path / "without_bed.html").write_text(without_bed)
    lost = shown - coloured(screenshot(browser, tmp_path / "without_bed.html", tmp_path,
                                       "without_bed"))
    assert lost > 0.5 * displayed_colour(changed[0]), (lost, displayed_colour(changed[0]))
