"""Screenshot a viewer.html in headless Chromium (network off), e.g. for the README.

    python scripts/viewer_screenshot.py runs/room-astar/viewer.html docs/figures/viewer_room.png [--at 0.5]
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from sim.cli import Parser, number  # noqa: E402
from sim.outputs import OutputError, atomic_output, check_file  # noqa: E402
from sim.views.browser import find_browser, offline_chromium, open_viewer, screenshot  # noqa: E402


def main(argv=None) -> int:
    p = Parser(prog="viewer_screenshot", description=__doc__.splitlines()[0])
    p.add_argument("viewer", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("--at", type=number, default=0.5, help="where the time slider is put, 0..1 of the rollout")
    args = p.parse_args(argv)
    if not 0.0 <= args.at <= 1.0:
        p.error(f"--at must be from 0 to 1, got {args.at:g}")
    if not args.viewer.is_file():
        print(f"viewer_screenshot: error: {args.viewer}: no such file", file=sys.stderr)
        return 2
    try:
        page = args.viewer.read_bytes()
    except OSError as exc:
        print(f"viewer_screenshot: error: {args.viewer}: cannot read: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if b'id="time"' not in page or b"Plotly.newPlot" not in page:
        print(f"viewer_screenshot: error: {args.viewer}: not a viewer.html written by run_sim.py or validate.py",
              file=sys.stderr)
        return 2
    try:
        check_file(args.out, "screenshot", make_parents=False)
    except OutputError as exc:
        print(f"viewer_screenshot: error: {exc}", file=sys.stderr)
        return 2
    if find_browser() is None:
        print("viewer_screenshot: error: needs chromium and chromium-driver (apt-get install chromium chromium-driver)",
              file=sys.stderr)
        return 2
    with offline_chromium() as driver:
        open_viewer(driver, args.viewer)
        driver.execute_script("var s = document.getElementById('time');"
                              "s.value = Math.round(arguments[0] * s.max); s.dispatchEvent(new Event('input'));",
                              min(max(args.at, 0.0), 1.0))
        time.sleep(1.0)
        with atomic_output(args.out) as tmp:
            screenshot(driver, tmp)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
