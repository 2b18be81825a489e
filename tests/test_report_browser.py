"""report.html in a real headless browser (Debian's Chromium): every image loads, the page logs no error.

The browser is driven over the Chrome DevTools protocol (``--remote-debugging-port``)
with the small websocket client below (standard library only). Where Chromium is
missing the test is skipped, except in CI (CI=true), where scripts/install-browser.sh
has installed it and a missing browser is a failure.
"""
import base64
import json
import os
import shutil
import socket
import struct
import subprocess
import tempfile
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

from handreach.outputs.report import write_report

CHROMIUM = Path("/usr/bin/chromium")
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync")
TIMEOUT = 60.0   # s, for the browser to start and for a page to load


def _need_chromium():
    if CHROMIUM.is_file() and os.access(CHROMIUM, os.X_OK):
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"{CHROMIUM} is missing in CI: scripts/install-browser.sh should have installed it")
    pytest.skip(f"{CHROMIUM} is not installed (bash scripts/install-browser.sh installs Debian's chromium)")


class WebSocket:
    """The client side of RFC 6455, enough for the DevTools protocol: text frames, masked out, unmasked in."""

    def __init__(self, url: str, timeout: float):
        parts = urllib.parse.urlsplit(url)
        self.sock = socket.create_connection((parts.hostname, parts.port), timeout=timeout)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {parts.path} HTTP/1.1\r\nHost: {parts.hostname}:{parts.port}\r\n"
                           f"Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                           f"Sec-WebSocket-Version: 13\r\n\r\n").encode())
        self.buffer = b""
        while b"\r\n\r\n" not in self.buffer:
            self._fill()
        head, self.buffer = self.buffer.split(b"\r\n\r\n", 1)
        status = head.split(b"\r\n", 1)[0]
        if b" 101 " not in status:
            raise ConnectionError(f"websocket handshake refused: {status!r}")

    def _fill(self):
        chunk = self.sock.recv(1 << 16)
        if not chunk:
            raise ConnectionError("the browser closed the connection")
        self.buffer += chunk

    def _take(self, n: int) -> bytes:
        while len(self.buffer) < n:
            self._fill()
        out, self.buffer = self.buffer[:n], self.buffer[n:]
        return out

    def _frame(self, opcode: int, data: bytes):
        n = len(data)
        header = bytearray([0x80 | opcode])
        if n < 126:
            header.append(0x80 | n)
        elif n < 1 << 16:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(bytes(header) + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def send(self, text: str):
        self._frame(0x1, text.encode())

    def recv(self) -> str:
        message = b""
        while True:
            b0, b1 = self._take(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._take(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._take(8))[0]
            mask = self._take(4) if b1 & 0x80 else None
            payload = self._take(n)
            if mask:
                payload = bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
            opcode = b0 & 0x0F
            if opcode == 0x8:
                raise ConnectionError("the browser closed the websocket")
            if opcode == 0x9:
                self._frame(0xA, payload)   # pong
                continue
            if opcode in (0x0, 0x1, 0x2):
                message += payload
                if b0 & 0x80:
                    return message.decode()

    def close(self):
        self.sock.close()


class Browser:
    """A headless Chromium with a fresh profile, and one page driven over the DevTools protocol."""

    def __init__(self, profile: Path):
        # Chromium leaves its singleton socket's folder (org.chromium.Chromium.*) in TMPDIR: a
        # TMPDIR of its own, removed at quit (short: a socket's path has at most 107 bytes).
        self.temp = tempfile.mkdtemp(prefix="handreach-chromium-")
        self.process = subprocess.Popen([str(CHROMIUM), *FLAGS, f"--user-data-dir={profile}",
                                         "--remote-debugging-port=0", "about:blank"],
                                        env=dict(os.environ, TMPDIR=self.temp),
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            port = self._port(profile / "DevToolsActivePort")
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=TIMEOUT) as response:
                targets = json.load(response)
            page = next(t for t in targets if t.get("type") == "page")
            self.ws = WebSocket(page["webSocketDebuggerUrl"], TIMEOUT)
        except BaseException:
            self.quit()
            raise
        self.next_id = 0
        self.events = []

    def _port(self, path: Path) -> int:
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"chromium exited with code {self.process.returncode} at start")
            try:
                return int(path.read_text().split()[0])
            except (OSError, ValueError, IndexError):
                time.sleep(0.1)
        raise TimeoutError(f"chromium wrote no {path.name} within {TIMEOUT} s")

    def call(self, method: str, **params):
        """Send one command and return its result; events that arrive meanwhile are kept."""
        self.next_id += 1
        self.ws.send(json.dumps(dict(id=self.next_id, method=method, params=params)))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, method: str):
        for event in self.events:
            if event.get("method") == method:
                return event
        while True:
            event = json.loads(self.ws.recv())
            self.events.append(event)
            if event.get("method") == method:
                return event

    def quit(self):
        if getattr(self, "ws", None):
            self.ws.close()
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        shutil.rmtree(self.temp, ignore_errors=True)


# Runs in the page after its load event: every <img> with whether it decoded.
IMAGES_JS = ("JSON.stringify(Array.from(document.images).map(i => "
             "({alt: i.alt, complete: i.complete, width: i.naturalWidth, height: i.naturalHeight})))")


def open_page(path: Path, profile: Path) -> dict:
    """Load ``path`` in a fresh headless Chromium; returns {"images": [...], "errors": [...]}:
    every image's decoded size, and every error the page logged (uncaught exceptions,
    console.error / console.assert, the browser's own error log: failed loads, bad markup)."""
    browser = Browser(profile)
    try:
        browser.call("Runtime.enable")
        browser.call("Log.enable")
        browser.call("Page.enable")
        browser.call("Page.navigate", url=path.resolve().as_uri())
        browser.wait_for("Page.loadEventFired")
        browser.ws.sock.settimeout(1.0)       # late errors: listen one more second
        try:
            while True:
                browser.events.append(json.loads(browser.ws.recv()))
        except (socket.timeout, TimeoutError):
            pass
        browser.ws.sock.settimeout(TIMEOUT)
        result = browser.call("Runtime.evaluate", expression=IMAGES_JS, returnByValue=True)
        images = json.loads(result["result"]["value"])
    finally:
        browser.quit()
    errors = []
    for event in browser.events:
        method, params = event.get("method"), event.get("params", {})
        if method == "Runtime.exceptionThrown":
            details = params["exceptionDetails"]
            errors.append(f"{details.get('text', 'exception')} {details.get('exception', {}).get('description', '')}")
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
        elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
            errors.append(params["entry"].get("text", ""))
    return dict(images=images, errors=errors)


@pytest.fixture(scope="module")
def report_html(tiny_run, tmp_path_factory):
    run = tmp_path_factory.mktemp("browser") / "run"
    shutil.copytree(tiny_run, run)
    return write_report(run, n=3)[1]


def test_the_checker_sees_a_broken_image_and_a_logged_error(tmp_path):
    """The browser check can fail: a page with an undecodable image and an error it logs."""
    _need_chromium()
    page = tmp_path / "bad.html"
    page.write_text('<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>bad</title></head><body>'
                    '<img alt="good" src="data:image/gif;base64,R0lGODlhAQABAAAAACwAAAAAAQABAAACAkQBADs=">'
                    '<img alt="broken" src="data:image/png;base64,AAAA">'
                    '<script>console.error("boom"); undefinedFunction();</script></body></html>')
    seen = open_page(page, tmp_path / "profile")
    assert [(i["alt"], i["width"] > 0) for i in seen["images"]] == [("good", True), ("broken", False)]
    assert any("boom" in e for e in seen["errors"]) and any("undefinedFunction" in e for e in seen["errors"])


def test_report_html_loads_every_image_and_logs_no_error(report_html, tmp_path):
    _need_chromium()
    seen = open_page(report_html, tmp_path / "profile")
    html = report_html.read_text()
    assert len(seen["images"]) == html.count("<img ") == 8   # learning curves, Figs. 3-8, the animation
    for image in seen["images"]:
        assert image["complete"] and image["width"] > 0 and image["height"] > 0, image
    animation = next(i for i in seen["images"] if i["alt"].startswith("Animation"))
    assert animation["width"] >= 800   # large enough to read
    assert seen["errors"] == []


# ---- the experiment report at a laptop's and a wide screen's width ----------------------------

# Runs in the page: the viewport's width, how wide the page is (more: it scrolls sideways), each
# table's visible box (its own, or that of the box it scrolls in), the figures' tops, and for each
# table cell of five words or more its text and lines.
LAYOUT_JS = """(() => {
  const clip = el => { for (let a = el.parentElement; a && a !== document.body; a = a.parentElement) {
      const o = getComputedStyle(a).overflowX; if (o === 'auto' || o === 'scroll' || o === 'hidden') return a; }
    return el; };
  const lines = el => { const r = document.createRange(); r.selectNodeContents(el);
    return new Set(Array.from(r.getClientRects()).map(b => Math.round(b.top))).size; };
  return JSON.stringify({
    view: document.documentElement.clientWidth, page: document.documentElement.scrollWidth, title: document.title,
    tables: Array.from(document.querySelectorAll('table')).map(t => { const b = clip(t).getBoundingClientRect();
      return {left: b.left, right: b.right}; }),
    figures: Array.from(document.querySelectorAll('figure')).map(f => Math.round(f.getBoundingClientRect().top)),
    cells: Array.from(document.querySelectorAll('td')).filter(td => td.textContent.trim().split(/\\s+/).length >= 5)
      .map(td => ({text: td.textContent, words: td.textContent.trim().split(/\\s+/).length, lines: lines(td)}))});
})()"""


def page_layout(path: Path, profile: Path, width: int) -> dict:
    """LAYOUT_JS's answer for ``path`` loaded in a ``width`` px wide viewport."""
    browser = Browser(profile)
    try:
        browser.call("Page.enable")
        browser.call("Emulation.setDeviceMetricsOverride", width=width, height=1000, deviceScaleFactor=1, mobile=False)
        browser.call("Page.navigate", url=path.resolve().as_uri())
        browser.wait_for("Page.loadEventFired")
        return json.loads(browser.call("Runtime.evaluate", expression=LAYOUT_JS, returnByValue=True)["result"]["value"])
    finally:
        browser.quit()


@pytest.fixture(scope="module")
def experiment_html(tmp_path_factory):
    """An experiment's report as wide as E5's: 12 named conditions, 3 seeds, 2 evaluation points, a metric
    whose comparisons carry a note (every seed equal: not tested)."""
    from handreach.experiment.report import write_outputs
    names = ["paper"] + [f"condition_number_{k}" for k in range(1, 12)]
    conditions = {name: ({} if k == 0 else {"learner.effort": round(0.1 * k, 1), "task.dt": 0.01}) for k, name in enumerate(names)}
    runs = [{"condition": name, "seed": s, "trials": t, "success_rate": 0.5 + 0.01 * k + 0.02 * s,
             "human_like_fraction": 0.0, "mean_time_s": 0.4 + 0.001 * k * s}
            for k, name in enumerate(names) for s in range(3) for t in (300_000, 1_000_000)]
    out = tmp_path_factory.mktemp("experiment") / "out"
    write_outputs(out, runs, {}, {}, conditions, "paper", '[plan]\nname = "Wide plan"\n')
    return out / "report.html"


def test_the_layout_check_sees_a_table_wider_than_the_page(tmp_path):
    _need_chromium()
    page = tmp_path / "wide.html"
    page.write_text('<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>wide</title></head><body><table>'
                    '<tr>' + "<td>cell</td>" * 400 + "</tr></table></body></html>")
    seen = page_layout(page, tmp_path / "profile", 1200)
    assert seen["page"] > seen["view"] and seen["tables"][0]["right"] > seen["view"]


def test_experiment_report_fits_a_1200_px_window(experiment_html, tmp_path):
    _need_chromium()
    seen = page_layout(experiment_html, tmp_path / "profile", 1200)
    assert seen["page"] <= seen["view"]                       # the page never scrolls sideways ...
    for table in seen["tables"]:                              # ... a wide table scrolls inside its own box
        assert 0 <= table["left"] and table["right"] <= seen["view"], (table, seen["view"])
    assert seen["title"] == "handreach experiment: Wide plan"
    tops = seen["figures"]
    assert len(tops) == 3 and len(set(tops)) < len(tops), tops   # the metrics' figures side by side
    assert seen["cells"], "the comparisons' notes"


def test_experiment_report_s_notes_wrap_at_a_readable_width(experiment_html, tmp_path):
    _need_chromium()
    for width in (1200, 1700):
        seen = page_layout(experiment_html, tmp_path / f"profile{width}", width)
        assert seen["cells"]
        for cell in seen["cells"]:
            assert len(cell["text"]) >= 15 * cell["lines"], (width, cell)   # not a word or two per line


# Runs in the page: each preformatted block's content width, visible width and right edge.
PRE_JS = ("JSON.stringify({view: document.documentElement.clientWidth, pre: Array.from(document.querySelectorAll('pre'))"
          ".map(p => ({text: p.textContent.slice(0, 40), content: p.scrollWidth, box: p.clientWidth,"
          " right: p.getBoundingClientRect().right}))})")


def test_report_s_config_lines_wrap_inside_the_page(report_html, tmp_path):
    """The config's longest lines (a setting's comment of 150 characters) wrap inside their box, at a
    laptop's and at a wide screen's width: none is cut at the box's edge."""
    _need_chromium()
    assert max(len(line) for line in report_html.read_text().split("<pre>", 1)[1].split("</pre>")[0].splitlines()) > 140
    for width in (1200, 1700):
        browser = Browser(tmp_path / f"profile{width}")
        try:
            browser.call("Page.enable")
            browser.call("Emulation.setDeviceMetricsOverride", width=width, height=1000, deviceScaleFactor=1,
                         mobile=False)
            browser.call("Page.navigate", url=report_html.resolve().as_uri())
            browser.wait_for("Page.loadEventFired")
            seen = json.loads(browser.call("Runtime.evaluate", expression=PRE_JS, returnByValue=True)["result"]["value"])
        finally:
            browser.quit()
        assert [p["text"][:26] for p in seen["pre"]] == ["# handreach config: every "], seen
        for pre in seen["pre"]:
            assert pre["content"] <= pre["box"] and pre["right"] <= seen["view"], (width, pre)
