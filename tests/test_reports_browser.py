"""report.html in a real headless browser (Debian's chromium): no image overflows the page width."""

from __future__ import annotations

import html
import json
import re
import subprocess
import tempfile
from pathlib import Path

import pytest

from tests.reports_fixtures import limits_run_folder, load_fixture

CHROMIUM = Path("/usr/bin/chromium")
WIDTH = 1366

#: Appended to a copy of the page: after load, every image's box and the page's widths go into the DOM.
PROBE = """<script>
window.addEventListener("load", () => {
  const root = document.documentElement;
  const imgs = [...document.images].map(i => ({src: i.getAttribute("src"), natural: i.naturalWidth,
    right: i.getBoundingClientRect().right, width: i.getBoundingClientRect().width}));
  const pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify({client: root.clientWidth, scroll: root.scrollWidth, imgs: imgs});
  document.body.appendChild(pre);
});
</script>"""


def _chromium(*args: str, timeout: float = 120) -> str:
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run([str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu",
                               "--disable-background-networking", "--disable-component-update", "--disable-sync",
                               "--no-first-run", f"--user-data-dir={profile}", f"--window-size={WIDTH},900",
                               *args], check=False, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.mark.slow
@pytest.mark.skipif(not CHROMIUM.exists(), reason="needs Debian's chromium at /usr/bin/chromium (apt install chromium)")
def test_no_image_overflows_the_page_in_chromium(tmp_path):
    out, _ = limits_run_folder(load_fixture("cert_maze_limits.json"), tmp_path)
    page = (out / "report.html").read_text()
    probe = out / "probe.html"
    probe.write_text(page.replace("</body>", PROBE + "</body>"))
    dom = _chromium("--virtual-time-budget=20000", "--dump-dom", probe.as_uri())
    m = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.DOTALL)
    assert m, dom[-500:]
    data = json.loads(html.unescape(m.group(1)))
    assert data["scroll"] <= data["client"], data  # the page itself never scrolls sideways
    assert len(data["imgs"]) == len(re.findall(r"<img ", page))
    for img in data["imgs"]:
        assert img["natural"] > 0, img  # the image loaded
        assert img["right"] <= data["client"] + 0.5, img
    assert any(img["natural"] > img["width"] + 1 for img in data["imgs"])  # some were scaled down to fit
