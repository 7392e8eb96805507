"""Render the demo recording headless to docs/images/demo.png (not a CI test).

Needs Debian `mesa-vulkan-drivers` (CPU Vulkan): starts the native viewer headless, bound to 127.0.0.1,
loads the recording, puts the time cursor at the grasp and saves a screenshot.

    python scripts/render_demo.py [--rrd twin.rrd] [--out docs/images/demo.png] [--time SECONDS]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from processes import free_port, stop  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rrd", type=Path, default=None, help="recording to render (default: record the demo now)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "demo.png")
    ap.add_argument("--time", type=float, default=None, help="time cursor in seconds (default: end of the grasp)")
    ap.add_argument("--size", default="1600x900", help="viewer window size in points")
    ap.add_argument("--wait", type=float, default=8.0, help="seconds to let the viewer load meshes before the shot")
    args = ap.parse_args(argv)

    from semantic_twin.app.demo import record_demo
    from semantic_twin.viz.viewer import start_headless_viewer
    from semantic_twin.world import World

    tmp = tempfile.TemporaryDirectory(prefix="render-demo-")
    rrd = args.rrd
    cursor = args.time
    if rrd is None:
        world = World.open(None)
        home = world.load_bundled_scene("paper_lab")
        rrd = Path(tmp.name) / "twin.rrd"
        summary = record_demo(world, home, rrd)
        print(f"recorded {rrd} ({summary.seconds:.2f} s); grasp {summary.grasp_reason}")
        if cursor is None:
            cursor = summary.contact_time if summary.contact_time is not None else summary.end_time
    proc, client = start_headless_viewer(free_port(), extra_args=("--window-size", args.size, "--renderer", "vulkan"),
                                         delay_s=0.2)
    try:
        if client is None:
            raise SystemExit("the headless viewer did not come up")
        client.open(str(Path(rrd).resolve()))
        time.sleep(2.0)
        if cursor is not None:
            client.set_time("time", duration=float(cursor), play_state="paused")
        time.sleep(args.wait)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        client.save_screenshot(str(args.out))
        print(f"wrote {args.out}")
    finally:
        stop(proc)
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
