"""A screenshot of ``shared-control live --view`` in the rerun viewer, made without a display.

1. Generates the synthetic twin of one user (``open_jar``, ``drink_from_cup``, 3 trials,
   seed 0), fits a controller on trials 0 and 1 and saves it, and writes the first
   ``--frames`` frames (default 900, 45 s) of the held-out, labelled ``open_jar`` trial 2.
2. Publishes them with ``shared-control stream --emg mav`` and runs ``shared-control live
   --hand sim --truth scTruth --view --view-save SESSION.rrd`` on them: the ``.rrd`` is what
   ``--view`` sends to the viewer, through the same code (``shared_control.live._view``).
3. Serves the ``.rrd`` with the rerun web viewer (``rerun --web-viewer``, from the rerun-sdk
   beside this Python), opens it in headless Chromium (playwright driving Debian's
   ``chromium`` by its path, WebGL on SwiftShader), waits for the plots and saves a PNG.

Everything runs in a network namespace of its own with only loopback up (``unshare -rn``;
LSL with ``ResolveScope = machine``, IPv6 off). Run::

    NUMBA_CACHE_DIR=.numba-cache .venv/bin/python benchmarks/live_view_screenshot.py \
        --png docs/images/live_view.png --rrd /tmp/live_view.rrd

It needs rerun-sdk (the ``view`` extra), Chromium (``apt-get install chromium``) and the
``playwright`` Python package in some Python (``--playwright-python``, default: the first of
this Python and ``python3`` that imports it); without one of them it prints what is missing
and exits 0 (skipped).
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LSL_CFG = "[ports]\nIPv6 = disable\n[multicast]\nResolveScope = machine\n"
_NETNS = ('ip link set lo up && [ "$(ip -o link | cut -d: -f2 | tr -d " ")" = "lo" ] || '
          '{ echo "network namespace has more than lo" >&2; exit 97; }; exec "$@"')

# Run by the playwright Python: open the viewer, wait for the data, save a PNG.
SHOT = r'''
import sys, time
from playwright.sync_api import sync_playwright
chromium, url, png, width, height, wait_s = sys.argv[1:7]
args = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist", "--disable-dev-shm-usage"]
with sync_playwright() as p:
    b = p.chromium.launch(executable_path=chromium, headless=True, args=args)
    page = b.new_page(viewport={"width": int(width), "height": int(height)})
    page.on("console", lambda m: m.type in ("error",) and print("console:", m.text[:300],
                                                                 file=sys.stderr))
    page.goto(url, wait_until="load", timeout=120_000)
    # the wasm viewer compiles, connects, loads the recording and lays it out: wait at least
    # wait_s, then until two screenshots 10 s apart are the same (at most 5 minutes more)
    time.sleep(float(wait_s))
    last = page.screenshot()
    for _ in range(30):
        time.sleep(10.0)
        shot = page.screenshot()
        if shot == last:
            break
        last = shot
    else:
        print("the viewer was still changing; screenshot taken anyway", file=sys.stderr)
    open(png, "wb").write(last)
    b.close()
'''


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _missing(args: argparse.Namespace) -> str | None:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return "rerun-sdk is not installed (pip install -e '.[view]')"
    if not Path(sys.executable).with_name("rerun").is_file() and shutil.which("rerun") is None:
        return "the rerun CLI is not installed"
    if args.chromium is None:
        return "chromium is not installed (apt-get install chromium)"
    if args.playwright_python is None:
        return "no Python here imports playwright (pip install playwright; no browser download)"
    for tool in ("unshare", "ip"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed"
    return None


def _find_playwright() -> str | None:
    for py in (sys.executable, shutil.which("python3")):
        if py and subprocess.run([py, "-c", "import playwright.sync_api"],
                                 capture_output=True).returncode == 0:
            return py
    return None


def make_session(work: Path, frames: int, dim: int, n_kernels: int) -> Path:
    """Fit, publish the held-out trial, run ``live --view --view-save``; the ``.rrd``."""
    from shared_control.control import SharedController
    from shared_control.data import Dataset, Trial, default_profile
    from shared_control.data.synthetic import generate

    ds = generate(default_profile(), n_subjects=1, n_trials=3, seed=0,
                  adls=["open_jar", "drink_from_cup"])
    ctl = SharedController(default_profile(), dim=dim, n_kernels=n_kernels,
                           random_state=0).fit(ds.select(trials=[0, 1]))
    ctl.save(work / "model")
    t = ds.select(adl="open_jar", trials=[2]).trials[0]
    n = min(frames, t.n_frames)
    Dataset([Trial(t.subject, t.adl, t.trial, t.emg[:n], t.acc[:n], t.subtask[:n],
                   t.segment[:n], t.force_state[:n], t.last_rep[:n], t.frame_rate_hz)],
            meta={"source": "twin, open_jar trial 2 (held out)"}).save(work / "trial.h5")
    print(f"fitted; streaming {n} frames ({n / t.frame_rate_hz:.0f} s) of {t.id}",
          file=sys.stderr, flush=True)
    sc = [sys.executable, "-m", "shared_control.cli"]
    rrd = work / "session.rrd"
    stream = subprocess.Popen([*sc, "stream", "--replay", str(work / "trial.h5"), "--emg", "mav",
                               "--wait-s", "60", "--linger-s", "10"])
    live = subprocess.run([*sc, "live", "--model", str(work / "model"), "--emg", "scEMG",
                           "--acc", "scACC", "--truth", "scTruth", "--hand", "sim",
                           "--max-lag-s", "2", "--max-frames", str(n), "--idle-exit-s", "3",
                           "--wait-s", "30", "--view", "--view-save", str(rrd)], timeout=900)
    stream.wait(timeout=60)
    if live.returncode != 0:
        raise SystemExit(f"live exited {live.returncode}")
    return rrd


def screenshot(args: argparse.Namespace, rrd: Path, png: Path) -> None:
    rerun = Path(sys.executable).with_name("rerun")
    rerun_cmd = str(rerun) if rerun.is_file() else "rerun"
    web, grpc = _free_port(), _free_port()
    env = dict(os.environ, BROWSER="true")  # rerun would open a browser: let it open none
    log = png.with_suffix(".rerun.log")
    raw = png.with_suffix(".raw.png")
    with open(log, "w", encoding="utf-8") as out:
        # its own process group: the ``rerun`` script runs the viewer as a child process
        viewer = subprocess.Popen([rerun_cmd, "--web-viewer", "--web-viewer-port", str(web),
                                   "--port", str(grpc), "--hide-welcome-screen", "--renderer",
                                   "webgl", "--threads", "1", str(rrd)], env=env, stdout=out,
                                  stderr=subprocess.STDOUT, start_new_session=True)
    try:
        time.sleep(3.0)
        url = (f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Frelay"
               f"&renderer=webgl")
        print(f"viewer at {url}", file=sys.stderr, flush=True)
        subprocess.run([args.playwright_python, "-c", SHOT, args.chromium, url, str(raw),
                        str(args.width), str(args.height), str(args.wait_s)], check=True,
                       timeout=900)
    finally:
        try:
            os.killpg(viewer.pid, signal.SIGTERM)
            viewer.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(viewer.pid, signal.SIGKILL)
            viewer.wait()
        except ProcessLookupError:
            pass
        if args.verbose:
            print(log.read_text(encoding="utf-8"), file=sys.stderr)
        log.unlink()
    from PIL import Image

    im = Image.open(raw).convert("RGB")
    if im.width > args.max_width:
        im = im.resize((args.max_width, round(im.height * args.max_width / im.width)),
                       Image.LANCZOS)
    png.parent.mkdir(parents=True, exist_ok=True)
    im.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
    raw.unlink()
    print(f"wrote {png} ({png.stat().st_size / 1024:.0f} KiB, {im.width}x{im.height})",
          file=sys.stderr)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--png", type=Path, default=ROOT / "docs" / "images" / "live_view.png")
    ap.add_argument("--rrd", type=Path, default=None,
                    help="keep the session's .rrd here (default: a temporary file)")
    ap.add_argument("--from-rrd", type=Path, default=None,
                    help="take this .rrd instead of making a session")
    ap.add_argument("--frames", type=int, default=900)
    ap.add_argument("--dim", type=int, default=4096)
    ap.add_argument("--n-kernels", type=int, default=1000)
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--max-width", type=int, default=1920)
    ap.add_argument("--wait-s", type=float, default=60.0,
                    help="seconds the page gets to load before the screenshot")
    ap.add_argument("--chromium", default=None)
    ap.add_argument("--playwright-python", default=None)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()
    args.chromium = args.chromium or shutil.which("chromium") or shutil.which("chromium-browser")
    args.playwright_python = args.playwright_python or _find_playwright()
    reason = _missing(args)
    if reason is not None:
        print(f"live_view_screenshot: skipped: {reason}", file=sys.stderr)
        return 0
    if os.environ.get("SC_LIVE_VIEW_SHOT_INSIDE") != "1":
        tmp = Path(tempfile.mkdtemp(prefix="live-view-shot-"))
        (tmp / "lsl.cfg").write_text(LSL_CFG, encoding="utf-8")
        env = dict(os.environ, LSLAPICFG=str(tmp / "lsl.cfg"), SC_LIVE_VIEW_SHOT_INSIDE="1")
        argv = [*sys.argv[1:], "--chromium", args.chromium, "--playwright-python",
                args.playwright_python]
        try:
            return subprocess.run(["unshare", "-rn", "sh", "-c", _NETNS, "sh", sys.executable,
                                   __file__, *argv], env=env).returncode
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    work = Path(tempfile.mkdtemp(prefix="live-view-work-"))
    try:
        if args.from_rrd is not None:
            rrd = args.from_rrd
        else:
            rrd = make_session(work, args.frames, args.dim, args.n_kernels)
            if args.rrd is not None:
                shutil.copy(rrd, args.rrd)
            print(f"session: {rrd.stat().st_size / 1e6:.1f} MB of .rrd", file=sys.stderr)
        screenshot(args, rrd, args.png.resolve())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
