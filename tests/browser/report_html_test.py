#!/usr/bin/env python3
"""report.html in a real browser (docs/evaluation.md, "report.html").

Makes a tiny trained run with the CLI (synth -> prepare -> train configs/smoke.json -> eval), or
takes --report, opens the page in headless Chromium through the DevTools protocol
(--remote-debugging-pipe), waits until the page says every view is drawn, takes a screenshot and
checks that
  - the canvases on screen are not blank: many distinct colours each, the mesh covering part of
    the tile, and at least one error map in colour (not grey);
  - nothing reached the console as an error, no exception was thrown, and no request left the file
    (every URL is file:, data: or blob:);
  - the report's tables are there as HTML tables;
  - a mouse drag turns the first view and, the cameras being linked, its neighbour.
Exit 0 when all hold, 1 otherwise (with what failed), also when Chromium or python3-pil is missing.

  report_html_test.py --cli build/bin/meshgrad --source DIR --work DIR [--screenshot OUT.png]
  report_html_test.py --report REPORT.html --screenshot OUT.png      # e.g. the docs' screenshot
"""
import argparse
import base64
import fcntl
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

WIDTH, HEIGHT = 1600, 1200


def fail(msg):
    print("report_html_test: FAIL: " + msg, file=sys.stderr)
    sys.exit(1)


def tiny_report(cli, source, work):
    """The eval CLI test's recipe: 14 identities x 5 expressions, ~300 vertices, the smoke config."""
    def run(*args):
        r = subprocess.run([cli, *args, "--quiet"], capture_output=True, text=True)
        if r.returncode != 0:
            fail(f"meshgrad {' '.join(args)} exited {r.returncode}:\n{r.stdout}{r.stderr}")
    shutil.rmtree(work, ignore_errors=True)
    os.makedirs(work)
    run("synth", "--out", f"{work}/synth", "--identities", "14", "--expressions", "5", "--vertices", "300", "--seed", "3")
    run("prepare", "--data", f"{work}/synth", "--layout", "fwh", "--out", f"{work}/prep", "--test-identities", "2",
        "--augment", "8")
    run("train", "--prep", f"{work}/prep", "--config", f"{source}/configs/smoke.json", "--out", f"{work}/run")
    run("eval", "--run", f"{work}/run", "--prep", f"{work}/prep", "--baselines", "bilinear,linear", "--out",
        f"{work}/eval", "--figure-meshes", "2")
    page = f"{work}/eval/report.html"
    if not os.path.exists(page):
        fail(f"meshgrad eval wrote no {page} (was the CLI built without npm? see the CMake configure's warning)")
    return page


class Browser:
    """Chromium with the DevTools protocol on fds 3 (commands) and 4 (replies), NUL-separated JSON."""

    def __init__(self, exe, profile):
        cmd_r, cmd_w = os.pipe()
        res_r, res_w = os.pipe()
        # Chromium reads fd 3 and writes fd 4; the pipe ends are moved out of the way first so that
        # placing them there cannot overwrite one another.
        high = [fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in (cmd_r, cmd_w, res_r, res_w)]
        for fd in (cmd_r, cmd_w, res_r, res_w):
            os.close(fd)
        cmd_r, self.out, self.inp, res_w = high
        os.dup2(cmd_r, 3)
        os.dup2(res_w, 4)
        args = [exe, "--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                "--remote-debugging-pipe", f"--user-data-dir={profile}", f"--window-size={WIDTH},{HEIGHT}",
                "--hide-scrollbars", "--no-first-run", "--no-default-browser-check", "--disable-extensions",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "about:blank"]
        self.proc = subprocess.Popen(args, pass_fds=(3, 4), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.PIPE)
        for fd in (3, 4, cmd_r, res_w):
            os.close(fd)
        self.next_id, self.buf, self.events = 0, b"", []

    def _read(self, deadline):
        while b"\0" not in self.buf:
            if time.time() > deadline:
                fail("Chromium did not answer within the time limit")
            chunk = os.read(self.inp, 1 << 16)
            if not chunk:
                err = self.proc.stderr.read().decode(errors="replace")[-2000:]
                fail("Chromium closed the DevTools pipe (did it start?):\n" + err)
            self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def send(self, method, params=None, session=None, timeout=60):
        self.next_id += 1
        m = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            m["sessionId"] = session
        os.write(self.out, json.dumps(m).encode() + b"\0")
        deadline = time.time() + timeout
        while True:
            r = self._read(deadline)
            if r.get("id") == self.next_id:
                if "error" in r:
                    fail(f"DevTools {method}: {r['error']}")
                return r.get("result", {})
            self.events.append(r)

    def close(self):
        try:
            self.send("Browser.close", timeout=10)
        except SystemExit:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def problems_in(events):
    """Console errors, uncaught exceptions, log errors and requests that leave the file."""
    out = []
    for e in events:
        m, p = e.get("method"), e.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append("console." + p["type"] + ": " + " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif m == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + d.get("exception", {}).get("description", d.get("text", "")))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append("log error: " + p["entry"].get("text", ""))
        elif m == "Network.requestWillBeSent":
            url = p.get("request", {}).get("url", "")
            if not url.startswith(("file:", "data:", "blob:", "about:")):
                out.append("network request: " + url[:200])
    return out


def check_pixels(png, rects):
    """Each canvas wholly on screen: >= 64 distinct colours (a shaded grey mesh gives ~140, a blank
    tile 1) and >= 5 % of it differing from its corner; at least one error map in colour."""
    try:
        import numpy as np
        from PIL import Image
    except ImportError as e:
        fail(f"{e}: the pixel check needs numpy and PIL (Debian python3-numpy, python3-pil; scripts/install-deps.sh)")
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(np.int32)
    checked, coloured, report = 0, 0, []
    for x, y, w, h in rects:
        x0, y0, x1, y1 = int(x) + 2, int(y) + 2, int(x + w) - 2, int(y + h) - 2
        if x0 < 0 or y0 < 0 or x1 > img.shape[1] or y1 > img.shape[0] or x1 - x0 < 20 or y1 - y0 < 20:
            continue  # not wholly on screen
        tile = img[y0:y1, x0:x1].reshape(-1, 3)
        distinct = len(np.unique(tile[:, 0] << 16 | tile[:, 1] << 8 | tile[:, 2]))
        covered = float(np.mean(np.abs(tile - tile[0]).sum(axis=1) > 24))
        chroma = tile.max(axis=1) - tile.min(axis=1)
        if float(np.mean(chroma > 40)) > 0.05:
            coloured += 1
        checked += 1
        if distinct < 64 or covered < 0.05:
            report.append(f"canvas at ({x0}, {y0}): {distinct} distinct colours, {covered:.1%} covered")
    if checked < 4:
        fail(f"only {checked} canvases lie wholly on the {WIDTH}x{HEIGHT} screenshot")
    if report:
        fail("blank or nearly blank canvases:\n  " + "\n  ".join(report))
    if coloured == 0:
        fail("no canvas on screen shows an error map in colour")
    return checked, coloured


def drag_first_view(b, s, rects):
    """Drags across the first view (a left-button drag rotates it) and returns the new screenshot."""
    x, y, w, h = rects[0]
    cx, cy = x + w / 2, y + h / 2
    b.send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": cx, "y": cy}, session=s)
    b.send("Input.dispatchMouseEvent", {"type": "mousePressed", "x": cx, "y": cy, "button": "left", "buttons": 1,
                                        "clickCount": 1}, session=s)
    for k in range(1, 9):
        b.send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": cx + 8 * k, "y": cy, "button": "left",
                                            "buttons": 1}, session=s)
    b.send("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": cx + 64, "y": cy, "button": "left",
                                        "clickCount": 1}, session=s)
    time.sleep(0.5)
    return base64.b64decode(b.send("Page.captureScreenshot", {"format": "png"}, session=s)["data"])


def check_linked(before, after, rects):
    """The dragged view turned, and so did the second view of its section (linked cameras)."""
    import numpy as np
    from PIL import Image
    a, b = (np.asarray(Image.open(io.BytesIO(p)).convert("RGB")).astype(np.int32) for p in (before, after))
    for i, what in ((0, "the dragged view"), (1, "the second view of its section (cameras linked)")):
        x, y, w, h = (int(v) for v in rects[i])
        changed = float(np.mean(np.abs(a[y:y + h, x:x + w] - b[y:y + h, x:x + w]).sum(axis=2) > 24))
        if changed < 0.02:
            fail(f"dragging the first view did not turn {what}: {changed:.1%} of its pixels changed")


def check_page(chromium, page, screenshot):
    profile = tempfile.mkdtemp(prefix="mg-chromium-")
    b = Browser(chromium, profile)
    try:
        target = b.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        s = b.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Network", "Page"):
            b.send(domain + ".enable", session=s)
        b.send("Emulation.setDeviceMetricsOverride",
               {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False}, session=s)
        t0 = time.time()
        b.send("Page.navigate", {"url": "file://" + os.path.abspath(page)}, session=s)
        state = None
        while time.time() - t0 < 90:
            r = b.send("Runtime.evaluate", {"expression": "window.meshgradReport ? [meshgradReport.views, "
                       "meshgradReport.rendered, document.body.dataset.rendered || ''] : null",
                       "returnByValue": True}, session=s)
            state = r.get("result", {}).get("value")
            if state and state[0] > 0 and state[1] == state[0] and state[2]:
                break
            if problems_in(b.events):
                break
            time.sleep(0.2)
        time.sleep(0.5)  # let the frames scheduled by the controls' first update land
        rendered_s = time.time() - t0
        problems = problems_in(b.events)
        if problems:
            fail("the page reported errors:\n  " + "\n  ".join(problems))
        if not state or state[1] != state[0] or state[0] == 0:
            fail(f"the page did not finish drawing its views within 90 s (views, drawn: {state})")
        info = b.send("Runtime.evaluate", {"expression": "JSON.stringify({rects: [...document.querySelectorAll("
                      "'canvas.view')].map(c => { const r = c.getBoundingClientRect(); return [r.x, r.y, r.width, "
                      "r.height]; }), tables: document.querySelectorAll('#report table').length})",
                      "returnByValue": True}, session=s)
        info = json.loads(info["result"]["value"])
        png = base64.b64decode(b.send("Page.captureScreenshot", {"format": "png"}, session=s)["data"])
        turned = drag_first_view(b, s, info["rects"])
        problems = problems_in(b.events)
        if problems:
            fail("the page reported errors:\n  " + "\n  ".join(problems))
    finally:
        b.close()
        shutil.rmtree(profile, ignore_errors=True)
    if screenshot:
        with open(screenshot, "wb") as f:
            f.write(png)
    if info["tables"] < 3:
        fail(f"the report part has {info['tables']} HTML tables, expected report.md's tables (>= 3)")
    checked, coloured = check_pixels(png, info["rects"])
    check_linked(png, turned, info["rects"])
    print(f"report_html_test: ok: {state[0]} views drawn in {rendered_s:.1f} s, {checked} canvases on screen checked "
          f"({coloured} in colour), {info['tables']} tables, no console errors; page {os.path.getsize(page)} bytes")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cli", help="the meshgrad binary (makes a tiny run and its report)")
    ap.add_argument("--source", help="the source tree (for configs/smoke.json)")
    ap.add_argument("--work", help="scratch directory for the tiny run")
    ap.add_argument("--report", help="check this report.html instead of making one")
    ap.add_argument("--screenshot", help="also write the screenshot here")
    a = ap.parse_args()
    chromium = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome") if shutil.which(n)), None)
    if not chromium:
        fail("Chromium is not installed (Debian package chromium; scripts/install-deps.sh installs it)")
    if a.report:
        page = a.report
    elif a.cli and a.source and a.work:
        page = tiny_report(a.cli, a.source, a.work)
    else:
        ap.error("give --report, or --cli, --source and --work")
    with open(page, encoding="utf-8") as f:
        text = f.read()
    for bad in ('src="http', "src='http", 'href="http', "//cdn", "unpkg.com", "jsdelivr"):
        if bad in text:
            fail(f"{page} refers to the network ({bad!r}); it must be self-contained")
    check_page(chromium, page, a.screenshot)


if __name__ == "__main__":
    main()
