#!/usr/bin/env python3
"""Browser test of the demo in web/dist/ (built by web/build.sh).

Serves web/dist/ on a free localhost port, drives headless Chromium through
chromedriver (the W3C WebDriver protocol, standard library only), waits
until the page has drawn frames, checks that it opened in compare mode with
both egos (ego_liu2022, ego_ours) loaded, takes a screenshot and checks that
the canvas is not one colour, sets one car's beta through the page's
window.tjunction_set_beta, and checks in window.tjunction_status() that the
simulation applied it in both worlds and stepped on with it. Writes the
screenshot to web/screenshot.png (or --screenshot PATH). Exits non-zero on
any failure.

With --measure it checks nothing but measures instead: the page's frames/s
and simulation steps/s (every car learned, compare mode and one ego alone)
at 1x and at the fastest speed, each over --seconds, and prints a table.

Needs Debian's chromium and chromium-driver.
"""

import argparse
import base64
import functools
import http.server
import json
import os
import shutil
import socket
import struct
import subprocess
import sys
import threading
import time
import urllib.request
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
CHROME_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    # WebGL2 on the CPU (SwiftShader) without a GPU.
    "--enable-unsafe-swiftshader",
    "--window-size=1280,760",
]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


def serve(directory):
    """An HTTP server of `directory` on a free localhost port, in a thread."""
    handler = functools.partial(QuietHandler, directory=directory)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server


class WebDriver:
    """The few W3C WebDriver commands the test needs."""

    def __init__(self, port):
        self.base = f"http://127.0.0.1:{port}"
        self.session = None

    def call(self, method, path, body=None, timeout=60):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=timeout) as r:
                return json.load(r)["value"]
        except urllib.error.HTTPError as e:
            raise RuntimeError(f"webdriver {method} {path}: {e.read().decode(errors='replace')}") from None

    def start(self, binary, gpu=False):
        flags = [f for f in CHROME_FLAGS if not (gpu and f == "--disable-gpu")]
        opts = {"args": flags}
        if binary:
            opts["binary"] = binary
        caps = {"capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": opts}}}
        self.session = self.call("POST", "/session", caps, timeout=120)["sessionId"]

    def s(self, path):
        return f"/session/{self.session}{path}"

    def get(self, url):
        self.call("POST", self.s("/url"), {"url": url}, timeout=120)

    def js(self, script, *args):
        return self.call("POST", self.s("/execute/sync"), {"script": script, "args": list(args)})

    def screenshot(self):
        return base64.b64decode(self.call("GET", self.s("/screenshot")))

    def quit(self):
        if self.session:
            try:
                self.call("DELETE", self.s(""), timeout=20)
            except Exception:
                pass


def decode_png(data):
    """(width, height, rows of RGBA/RGB byte strings, bytes per pixel) of an 8-bit PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
    width, height, depth, colour, _, _, interlace = header
    assert depth == 8 and colour in (2, 6) and interlace == 0, f"unsupported PNG {header}"
    bpp = 4 if colour == 6 else 3
    raw = zlib.decompress(idat)
    stride = width * bpp
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, rows, bpp


def colours_in(png, rect):
    """The distinct RGB colours of the screenshot inside rect (x, y, w, h in pixels), sampled."""
    width, height, rows, bpp = decode_png(png)
    x0, y0 = max(0, int(rect[0])), max(0, int(rect[1]))
    x1, y1 = min(width, int(rect[0] + rect[2])), min(height, int(rect[1] + rect[3]))
    seen = set()
    for y in range(y0, y1, 3):
        row = rows[y]
        for x in range(x0, x1, 3):
            seen.add(row[x * bpp:x * bpp + 3])
    return seen


def wait_for(what, check, timeout):
    """Polls check() until it returns a true value; fails after timeout seconds."""
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        try:
            last = check()
            if last:
                return last
        except (RuntimeError, OSError) as e:  # OSError: chromedriver not listening yet
            last = e
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout}s waiting for {what}; last: {last}")


STATUS = "try { return window.tjunction_status(); } catch (e) { return {unavailable: String(e)}; }"
PAGE_ERROR = "const e = document.getElementById('error'); return e && !e.hidden ? e.textContent : null;"


def page_status(wd):
    """The page's status, or an AssertionError with the error the page shows."""
    err = wd.js(PAGE_ERROR)
    if err:
        raise AssertionError(f"the page shows an error: {err}")
    return wd.js(STATUS)


MAX_SPEED = 256
DT = 0.1


def measure(wd, url, args):
    """Prints the page's frames/s and simulation steps/s at 1x and at the fastest speed."""
    rows = []

    def drawing():
        s = page_status(wd)
        return s if s.get("frames", 0) >= 10 else None

    for label, query in [("compare mode, 2 egos, every car learned", ""),
                         ("one ego, every car learned", "compare=none")]:
        for speed in (1, MAX_SPEED):
            page = f"{url}?speed={speed}" + (f"&{query}" if query else "")
            wd.get(page)
            wait_for(f"{page} to draw", drawing, args.timeout)
            time.sleep(2)  # warm-up: the first frames load the policies' code paths
            s0, t0 = wd.js(STATUS), time.time()
            time.sleep(args.seconds)
            s1, t1 = wd.js(STATUS), time.time()
            dt = t1 - t0
            fps = (s1["frames"] - s0["frames"]) / dt
            steps = (s1["total_steps"] - s0["total_steps"]) / dt
            worlds = len(s1["worlds"])
            rows.append((label, speed, fps, steps, steps * worlds, steps * DT, s1["fps"], s1["steps_per_s"]))
            print(f"  {label}, {speed}x: {fps:.1f} frames/s, {steps:.0f} steps/s", flush=True)
    # The simulation alone in this browser (wasm, candle's inference; no
    # drawing), the page's first screen and its first ego alone.
    wd.get(url)
    wait_for(f"{url} to draw", drawing, args.timeout)
    wd.call("POST", wd.s("/timeouts"), {"script": int((4 * args.seconds + 60) * 1000)})
    bench = wd.call("POST", wd.s("/execute/sync"),
                    {"script": "return window.tjunction_bench_simulation(arguments[0]);", "args": [args.seconds]},
                    timeout=4 * args.seconds + 60)
    print(f"\nbackend {s1['backend']}, {args.seconds:.0f} s per row (headless Chromium: "
          "WebGL2 on SwiftShader unless --gpu)")
    print("| scene | speed | frames/s | lockstep steps/s | world steps/s | x real time | page's own fps, steps/s |")
    print("|---|---|---|---|---|---|---|")
    for label, speed, fps, steps, wsteps, x, own_fps, own_steps in rows:
        own = f"{own_fps:.0f}, {own_steps:.0f}" if own_fps is not None and own_steps is not None else "-"
        print(f"| {label} | {speed}x | {fps:.1f} | {steps:.0f} | {wsteps:.0f} | {x:.0f}x | {own} |")
    print()
    for key, label in [("compare", "compare mode"), ("one_ego", "one ego")]:
        b = bench[key]
        rate = b["lockstep_steps_per_s"]
        errors = f" (errors: {b['errors']})" if b["errors"] else ""
        print(f"simulation alone in the browser, {label} ({b['worlds']} worlds), every car learned: "
              f"{rate:.0f} lockstep steps/s ({rate * DT:.0f}x real time){errors}")


def run(args):
    dist = os.path.join(HERE, "dist")
    if not os.path.isfile(os.path.join(dist, "tjunction_web_bg.wasm")):
        raise AssertionError(f"{dist} has no build: run web/build.sh first")
    server = serve(dist)
    port = free_port()
    driver_log = open(os.path.join(HERE, "dist", "..", "chromedriver.log"), "w") if args.verbose else subprocess.DEVNULL
    chromedriver = subprocess.Popen([args.chromedriver, f"--port={port}"], stdout=driver_log, stderr=driver_log)
    wd = WebDriver(port)
    try:
        wait_for("chromedriver", lambda: wd.call("GET", "/status", timeout=5).get("ready"), 30)
        wd.start(args.chromium, args.gpu)
        url = f"http://127.0.0.1:{server.server_address[1]}/"
        if args.measure:
            measure(wd, url, args)
            return
        print(f"opening {url}")
        wd.get(url)

        def drawn():
            s = page_status(wd)
            return s if s.get("frames", 0) >= 10 and s.get("step", 0) >= 20 else None

        status = wait_for("frames to be drawn and the simulation to run", drawn, args.timeout)
        print(f"drawn: {status['frames']} frames, step {status['step']}, backend {status['backend']}, "
              f"{len(status['cars'])} cars, errors {status['errors']}")
        assert not status["errors"], f"driver errors: {status['errors']}"
        # The policies came from dist/checkpoints/: the index's every
        # checkpoint is in the catalogue, and the default scene drives with two.
        index = json.load(open(os.path.join(dist, "checkpoints", "index.json")))
        assert status["checkpoints"] == index, f"fetched {status['checkpoints']}, the index has {index}"
        assert "social_meta" in status["social"], f"social {status['social']}"
        # The first screen: compare mode, the baseline beside ours, both loaded.
        assert status["compare"], "the page did not open in compare mode"
        egos = [w["ego"] for w in status["worlds"]]
        assert len(egos) == 2 and "ego_liu2022" in egos[0] and "ego_ours" in egos[1], f"egos {egos}"
        assert all(w["loaded"] for w in status["worlds"]), f"an ego did not load: {status['worlds']}"
        print(f"fetched {len(index)} checkpoints; compare mode, egos {egos}, social {status['social']}")
        loading_hidden = wd.js("return document.getElementById('loading').hidden;")
        assert loading_hidden, "the loading message is still shown"

        rect = wd.js("const r = document.getElementById('the_canvas').getBoundingClientRect();"
                     "const d = window.devicePixelRatio; return [r.x * d, r.y * d, r.width * d, r.height * d];")
        png = wd.screenshot()
        with open(args.screenshot, "wb") as f:
            f.write(png)
        colours = colours_in(png, rect)
        print(f"screenshot {args.screenshot}: {len(colours)} distinct colours in the canvas")
        assert len(colours) > 10, f"the canvas is (nearly) one colour: {len(colours)} colours"

        # Bad requests are errors, not panics: a slot that is no social car's,
        # and a beta outside the slider's range.
        for bad, why in [("window.tjunction_set_beta(0, 1)", "not a social car"),
                         ("window.tjunction_set_beta(1, 99)", "outside the slider's range")]:
            msg = wd.js(f"try {{ {bad}; return null; }} catch (e) {{ return String(e.message || e); }}")
            assert msg and why in msg, f"{bad} should throw ({why}); got {msg}"
            print(f"{bad} throws: {msg}")

        # Set one car's beta through the page and see the simulation take it
        # in both worlds: applied at some step, and the car still on the road
        # with it in each world after the simulation stepped on. A car that
        # leaves first (or is on the road in one world only) is tried again.
        for attempt in range(12):
            worlds = wd.js(STATUS)["worlds"]
            in_all = [c for c in worlds[0]["cars"]
                      if all(any(d["slot"] == c["slot"] for d in w["cars"]) for w in worlds[1:])]
            if not in_all:
                time.sleep(1)
                continue
            car = in_all[-1]
            beta = -2.35 if abs(car["beta"] + 2.35) > 1e-9 else 2.35
            msg = wd.js("try { window.tjunction_set_beta(arguments[0], arguments[1]); return null; }"
                        " catch (e) { return String(e.message || e); }", car["slot"], beta)
            if msg:
                print(f"set_beta({car['slot']}, {beta}) refused ({msg}); trying again")
                continue

            def applied():
                s = wd.js(STATUS)
                a = s.get("last_set_beta")
                if a and a["slot"] == car["slot"] and a["beta"] == beta and s["step"] != a["step"]:
                    return s, a
                return None

            s, a = wait_for("the beta to be applied", applied, 30)
            now = [[c for c in w["cars"] if c["slot"] == car["slot"]] for w in s["worlds"]]
            if not a["took"] or a["worlds"] != len(s["worlds"]) or not all(now) or s["step"] < a["step"]:
                print(f"car {car['slot']} left a world (or the episode restarted) before it was seen with "
                      f"beta {beta}; trying again")
                continue
            assert all(n[0]["beta"] == beta for n in now), f"beta not kept in every world: {now}"
            print(f"car {car['slot']}: beta {car['beta']} -> {beta} applied at step {a['step']} in "
                  f"{a['worlds']} worlds; at step {s['step']} the worlds have {[n[0] for n in now]}")
            break
        else:
            raise AssertionError("could not set any car's beta in both worlds")
        # The benchmark hook steps the page's scene without the UI: both
        # egos in lockstep with the fetched drivers, and bad input throws.
        bench = wd.js("return window.tjunction_bench_simulation(0.5);")
        assert bench["compare"]["worlds"] == 2 and bench["one_ego"]["worlds"] == 1, f"bench {bench}"
        for key in ("compare", "one_ego"):
            assert bench[key]["lockstep_steps_per_s"] > 0 and not bench[key]["errors"], f"bench {bench}"
        msg = wd.js("try { window.tjunction_bench_simulation(-1); return null; }"
                    " catch (e) { return String(e.message || e); }")
        assert msg and "seconds must be" in msg, f"a negative duration should throw; got {msg}"
        print(f"simulation alone for 0.5 s: {bench['compare']['lockstep_steps_per_s']:.0f} lockstep steps/s "
              f"in compare mode, {bench['one_ego']['lockstep_steps_per_s']:.0f} with one ego")
        page_status(wd)
        print("browser test passed")
    finally:
        wd.quit()
        chromedriver.terminate()
        try:
            chromedriver.wait(10)
        except subprocess.TimeoutExpired:
            chromedriver.kill()
        server.shutdown()


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--chromium", default=shutil.which("chromium") or "", help="the browser binary")
    p.add_argument("--chromedriver", default=shutil.which("chromedriver") or "chromedriver")
    p.add_argument("--screenshot", default=os.path.join(HERE, "screenshot.png"))
    p.add_argument("--timeout", type=float, default=180, help="seconds to wait for the first frames")
    p.add_argument("--verbose", action="store_true", help="write web/chromedriver.log")
    p.add_argument("--measure", action="store_true",
                   help="measure frames/s and steps/s at 1x and the fastest speed instead of testing")
    p.add_argument("--seconds", type=float, default=10, help="--measure: seconds per measurement")
    p.add_argument("--gpu", action="store_true", help="let Chromium use the GPU (no --disable-gpu)")
    args = p.parse_args()
    try:
        run(args)
    except AssertionError as e:
        print(f"browser test FAILED: {e}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
