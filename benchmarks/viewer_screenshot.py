"""A screenshot of a recording in Rerun's own web viewer in headless Chromium (README picture).

    python benchmarks/viewer_screenshot.py FILE.rrd OUT.png [--wait-s 60] [--size 1600x1000]

Serves FILE.rrd with ``rerun --serve-web`` (the viewer bundled in rerun-sdk), opens it in
Chromium through Playwright, waits for the software renderer to draw, and saves the page.
Needs, beside the project's venv: Debian's ``chromium`` (``apt-get install chromium``) and
Playwright's Python package (``pip install playwright``; no browser download: Debian's is used).
Not part of the project's dependencies: this only makes the documentation's picture.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
from urllib.parse import quote

CHROMIUM = "/usr/bin/chromium"
# a closed network: no background connections; WebGL through SwiftShader (no GPU)
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--use-gl=angle", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(port: int, timeout_s: float) -> None:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise SystemExit(f"error: the Rerun web viewer did not start on port {port}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("recording")
    ap.add_argument("out")
    ap.add_argument("--wait-s", type=float, default=60.0, help="time to draw [s] (CPU renderer)")
    ap.add_argument("--size", default="1600x1000", help="viewport WIDTHxHEIGHT [px]")
    args = ap.parse_args(argv)
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("error: needs Playwright: pip install playwright", file=sys.stderr)
        return 2
    if not os.path.isfile(args.recording):
        print(f"error: {args.recording}: no such recording", file=sys.stderr)
        return 2
    width, height = (int(v) for v in args.size.lower().split("x"))
    web, grpc = _free_port(), _free_port()
    server = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--serve-web", "--web-viewer-port", str(web),
         "--port", str(grpc), args.recording],
        env={**os.environ, "RERUN_ANALYTICS": "0"},
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        _wait_for(web, 30.0)
        source = quote(f"rerun+http://localhost:{grpc}/relay", safe="")
        url = f"http://127.0.0.1:{web}/?url={source}&renderer=webgl"
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url)
            time.sleep(args.wait_s)
            page.screenshot(path=args.out, timeout=180_000)  # the software renderer is slow
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=10)
    print(f"saved {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
