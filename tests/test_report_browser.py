"""The HTML report: its table of contents and anchors (one block list renders both the
Markdown and the HTML), and the generated report.html opened in a real browser (headless
Chromium, driven over the DevTools protocol on a pipe): every image loads, every link to a
section lands on one, and the page logs no error."""

from __future__ import annotations

import base64
import json
import os
import select
import shutil
import subprocess
import time
from html.parser import HTMLParser
from pathlib import Path

import pytest
from click.testing import CliRunner

from manipctl.cli import main
from manipctl.paper.document import (
    Contents,
    Heading,
    Image,
    Para,
    slug,
    to_html,
    to_markdown,
)

PNG = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNkYPhfDwAC"
                       "hwGA60e6kgAAAABJRU5ErkJggg==")


class Structure(HTMLParser):
    """The ids, the in-page links and the nesting of an HTML document (raises on a tag
    closed out of order)."""

    def __init__(self, text):
        super().__init__()
        self.ids, self.links, self.stack = [], [], []
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if "id" in attrs:
            self.ids.append(attrs["id"])
        if tag == "a" and attrs.get("href", "").startswith("#"):
            self.links.append(attrs["href"][1:])
        if tag not in ("meta", "img", "br"):
            self.stack.append(tag)

    def handle_endtag(self, tag):
        assert self.stack and self.stack.pop() == tag, f"</{tag}> closes nothing open"


def sections(n=5):
    return [Heading("Report", 1), Para("intro")] + [
        b for i in range(n) for b in (Heading(f"Part {i}", 2), Heading("Metrics (ranked)", 3),
                                      Heading("Claim 'l2': holds", 4), Para("text"))]


# ---------------------------------------------------------------- contents and anchors
@pytest.mark.parametrize("text, want", [
    ("Summary of verdicts", "summary-of-verdicts"),
    ("Plant model `printed`", "plant-model-printed"),
    ("Claim 'l2-lemma1': holds", "claim-l2-lemma1-holds"),
    ("Gamma study (Figs. 9-10)", "gamma-study-figs-9-10"),
    ("How to read the comparison (fairness caveats)",
     "how-to-read-the-comparison-fairness-caveats"),
])
def test_anchors_are_githubs(text, want):
    assert slug(text) == want


def test_every_heading_has_one_anchor_in_both_renderings(tmp_path):
    blocks = sections()
    html = to_html(blocks, tmp_path)
    doc = Structure(html)
    assert not doc.stack                                   # every tag closed, in order
    assert len(doc.ids) == len(set(doc.ids)) == 16         # the title and 15 sections
    assert {"metrics-ranked", "metrics-ranked-1", "metrics-ranked-4"} <= set(doc.ids)
    md = to_markdown(blocks)
    assert [i for i in doc.ids if i != "report"] == [
        line[len('<a id="'):-len('"></a>')] for line in md.splitlines()
        if line.startswith('<a id="')]
    # the contents link every section, and every link lands on an anchor
    assert set(doc.links) <= set(doc.ids)
    assert sum(link.startswith("metrics-ranked") for link in doc.links) == 2 * 5
    assert "[Metrics (ranked)](#metrics-ranked-2)" in md


def test_the_contents_nest_by_level_and_stand_before_the_first_section(tmp_path):
    md = to_markdown(sections(2))
    lines = md.splitlines()
    first = lines.index("**Contents**")
    assert first < lines.index('<a id="part-0"></a>')
    assert lines[first + 2:first + 5] == ["- [Part 0](#part-0)",
                                          "    - [Metrics (ranked)](#metrics-ranked)",
                                          "        - [Claim 'l2': holds](#claim-l2-holds)"]
    html = to_html(sections(2), tmp_path)
    assert html.count("<nav") == 1 and html.index("<nav") < html.index('id="part-0"')


def test_a_short_document_gets_no_contents_unless_asked(tmp_path):
    short = [Heading("Note", 1), Heading("One", 2), Para("x")]
    assert "Contents" not in to_markdown(short) and "<nav" not in to_html(short, tmp_path)
    asked = [Heading("Note", 1), Contents("On this page"), Heading("One", 2)]
    assert "**On this page**\n\n- [One](#one)" in to_markdown(asked)


def test_images_are_embedded_by_their_type(tmp_path):
    (tmp_path / "a.svg").write_text('<svg xmlns="http://www.w3.org/2000/svg"/>')
    html = to_html([Image("a.svg", "vector")], tmp_path)
    assert "data:image/svg+xml;base64," in html
    (tmp_path / "a.pdf").write_bytes(b"%PDF-1.4")
    with pytest.raises(ValueError, match="a.pdf: a browser cannot show this image"):
        to_html([Image("a.pdf")], tmp_path)


# ---------------------------------------------------------------- in a browser
def browser() -> str:
    found = os.environ.get("MANIPCTL_BROWSER") or next(
        (shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome")
         if shutil.which(b)), None)
    if not found:
        pytest.skip("no Chromium: `apt-get install chromium` (or set MANIPCTL_BROWSER) to "
                    "render the report in a browser")
    return found


class DevTools:
    """Chromium's DevTools protocol over --remote-debugging-pipe: the browser reads
    NUL-terminated JSON commands on its fd 3 and answers on its fd 4."""

    def __init__(self, exe: str, profile: Path, timeout: float = 60.0):
        to_browser, self._out = os.pipe()       # the browser reads commands on its fd 3
        self._in, from_browser = os.pipe()      # and writes its answers on its fd 4

        def fds():
            # in the child, before exec: copies first, so that neither end is overwritten
            # if it already sits at 3 or 4; dup2's copies are inherited, the originals not
            a, b = os.dup(to_browser), os.dup(from_browser)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
             "--no-first-run", "--remote-debugging-pipe", f"--user-data-dir={profile}",
             "about:blank"],
            close_fds=False, preexec_fn=fds, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(to_browser)
        os.close(from_browser)
        self.deadline = time.monotonic() + timeout
        self.events, self._buf, self._id = [], b"", 0

    def _message(self) -> dict:
        while b"\0" not in self._buf:
            left = self.deadline - time.monotonic()
            ready, _, _ = select.select([self._in], [], [], max(0.0, left))
            if not ready:
                raise TimeoutError("the browser did not answer in time")
            chunk = os.read(self._in, 1 << 16)
            if not chunk:
                raise RuntimeError("the browser closed the pipe")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._message()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_for(self, method: str) -> dict:
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        while True:
            ev = self._message()
            self.events.append(ev)
            if ev.get("method") == method:
                return ev

    def close(self):
        try:
            self.call("Browser.close")
        except (OSError, RuntimeError, TimeoutError):
            pass
        finally:
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            os.close(self._in)
            os.close(self._out)


#: what the page reports once loaded: each image, and the in-page links that land nowhere
PROBE = """JSON.stringify({
  images: Array.from(document.images).map(i => ({alt: i.alt,
                                                 ok: i.complete && i.naturalWidth > 0})),
  dangling: Array.from(document.querySelectorAll('a[href^="#"]'))
    .map(a => decodeURIComponent(a.getAttribute('href').slice(1)))
    .filter(id => !document.getElementById(id)),
  interactive: Array.from(document.querySelectorAll('div.interactive')).map(d => ({
    id: d.id, traces: (d.data || []).length, drawn: d.querySelector('.main-svg') !== null}))
})"""
#: the page's zoomable figures drawn (or failed): what PROBE waits for first
SETTLED = "(window.manipctlPlots || Promise.resolve()).catch(e => console.error(String(e)))"


def render(page: Path, profile: Path) -> dict:
    """Open ``page`` in headless Chromium: its images, dangling links and logged errors."""
    tools = DevTools(browser(), profile)
    try:
        target = tools.call("Target.createTarget", url="about:blank")["targetId"]
        session = tools.call("Target.attachToTarget", targetId=target,
                             flatten=True)["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            tools.call(f"{domain}.enable", session)
        tools.call("Page.navigate", session, url=page.resolve().as_uri())
        tools.wait_for("Page.loadEventFired")
        tools.call("Runtime.evaluate", session, expression=SETTLED, awaitPromise=True)
        found = json.loads(tools.call("Runtime.evaluate", session, expression=PROBE,
                                      returnByValue=True)["result"]["value"])
    finally:
        tools.close()
    errors = []
    for ev in tools.events:
        p = ev.get("params", {})
        if ev.get("method") == "Runtime.exceptionThrown":
            errors.append(p["exceptionDetails"].get("text", "exception"))
        elif ev.get("method") == "Runtime.consoleAPICalled" and p["type"] in ("error",
                                                                              "assert"):
            errors.append(" ".join(str(a.get("value", a.get("description")))
                                   for a in p["args"]))
        elif ev.get("method") == "Log.entryAdded" and p["entry"]["level"] == "error":
            errors.append(p["entry"]["text"])
    return {**found, "errors": errors}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    browser()                                   # skip before the comparison, not after
    out = tmp_path_factory.mktemp("browser") / "cmp"
    res = CliRunner().invoke(main, ["compare", "paper", "--out", str(out),
                                    "--set", "sim.horizon=1.5", "--gammas", "0.4,0.8"])
    assert res.exit_code == 0, res.output
    return out / "report.html"


def test_the_report_renders_in_a_browser(report, tmp_path):
    page = render(report, tmp_path / "profile")
    assert len(page["images"]) >= 14                       # Figs. 1-10 and the gamma study
    assert [i["alt"] for i in page["images"] if not i["ok"]] == []
    assert page["dangling"] == []
    assert page["errors"] == []
    # the zoomable tracking errors, torques and Pareto trade-offs, each drawn by plotly.js
    # (embedded once: the page needs no network) with a trace per law
    assert len(page["interactive"]) == 3
    assert all(p["drawn"] and p["traces"] >= 10 for p in page["interactive"]), page
    html = report.read_text()
    assert html.count("<script>") == 2 and "https://" not in html.split("<body>")[0][:2000]


def test_the_browser_check_sees_a_broken_image_a_dangling_link_and_an_error(tmp_path):
    """The same check on a page with each fault: it reports every one."""
    good = base64.b64encode(PNG).decode()
    page = tmp_path / "bad.html"
    page.write_text(
        '<!DOCTYPE html><html><head><meta charset="utf-8"><title>t</title></head><body>'
        f'<img alt="fine" src="data:image/png;base64,{good}">'
        '<img alt="broken" src="data:image/png;base64,bm90IGEgcG5n">'
        '<a href="#nowhere">x</a><h2 id="here">h</h2><a href="#here">y</a>'
        '<div class="interactive" id="plot-1"></div>'
        '<script>console.error("boom"); undefined_function();</script></body></html>')
    found = render(page, tmp_path / "profile")
    assert [(i["alt"], i["ok"]) for i in found["images"]] == [("fine", True),
                                                              ("broken", False)]
    assert found["dangling"] == ["nowhere"]
    assert found["interactive"] == [{"id": "plot-1", "traces": 0, "drawn": False}]
    assert any("boom" in e for e in found["errors"])
    assert any("undefined_function" in e or "Uncaught" in e for e in found["errors"])


def test_an_interactive_figure_is_json_in_the_page_and_its_caption_in_markdown(tmp_path):
    from manipctl.paper.document import Interactive

    spec = json.dumps({"data": [{"y": [1, 2], "name": "</script><b>x"}], "layout": {}})
    blocks = [Heading("R", 1), Interactive(spec, "zoom me")]
    with pytest.raises(ValueError, match="script"):
        to_html(blocks, tmp_path)                       # no plotly.js: no silent blank
    html = to_html(blocks, tmp_path, scripts=["var Plotly = {};"])
    assert html.count("<script>var Plotly = {};</script>") == 1
    start = html.index('id="plot-1-data">') + len('id="plot-1-data">')
    assert json.loads(html[start:html.index("</script>", start)]) == json.loads(spec)
    assert "*Zoomable in report.html: zoom me*" in to_markdown(blocks)


def test_without_plotly_the_report_says_how_to_install_it(monkeypatch):
    from manipctl import extras
    from manipctl.paper import interactive

    def missing():
        from manipctl.extras import MissingExtra

        raise MissingExtra("report", "plotly")

    monkeypatch.setattr(interactive, "plotly", missing)
    (head, para) = interactive.section(object())
    assert extras.install_hint("report") in para.text and "\n" not in para.text
