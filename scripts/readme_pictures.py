"""Make the README's pictures from real runs: docs/images/rerun_leg.png, rerun_pogo.png,
rerun_training.png and learning_curve.png.

    python scripts/readme_pictures.py [--images docs/images] [--work outputs/readme] [--wait 40]

1. A real leg recording: paper A's scripted jump (``algo=scripted``, no learning) on ``leg_jump``
   with target 0.7 m, through ``train.run_scripted``, i.e. the same
   ``hydraulic_hop.learn.recordings.record_episode`` and blueprint every leg run gets
   (``<work>/leg/leg_jump.rrd``, about 1 MB).
2. A real learning curve: a short TD3 run on ``pogo_single`` (3000 frames, about 20 s on a CPU),
   whose ``learning_curve.png`` (``hydraulic_hop.recording.plots``, written by ``run_training``) is
   copied.
3. The screenshot: the recording is served by the viewer bundled with rerun-sdk
   (``rerun --serve-web --bind 127.0.0.1``: loopback only), opened in headless Chromium through
   playwright, given ``--wait`` seconds for the wasm viewer to start and draw with its software
   rasteriser, moved to the jump's apex on the time line, and captured (``rerun_leg.png``,
   1600 x 1000).

Screenshot tools are a one-off install, not project dependencies (the tests never need them):

    apt-get install -y chromium        # Debian's /usr/bin/chromium
    pip install playwright             # the Python driver only; do NOT run `playwright install`

``--skip-screenshot`` makes only the recording and the learning curve.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--no-sandbox", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
                  "--ignore-gpu-blocklist"]
VIEWPORT = {"width": 1600, "height": 1000}


def leg_recording(work: Path) -> tuple[Path, dict]:
    from hydraulic_hop.config import AlgoConfig, LoggerConfig, TrainConfig, load_task_config
    from hydraulic_hop.learn.train import run_scripted

    cfg = TrainConfig(task=load_task_config("leg_jump", {"target": [0.7]}),
                      algo=AlgoConfig(name="scripted"), logger=LoggerConfig(), seed=0,
                      progress=False)
    summary = run_scripted(cfg, work / "leg")
    return Path(summary["recording"]), summary


def learning_curve(work: Path, images: Path) -> tuple[Path, dict]:
    from hydraulic_hop.config import AlgoConfig, LoggerConfig, TrainConfig, load_task_config
    from hydraulic_hop.learn.train import run_training

    algo = AlgoConfig(total_frames=3000, init_random_frames=1000, eval_every_frames=250,
                      hidden_sizes=[64, 64], eval_episodes=1)
    cfg = TrainConfig(task=load_task_config("pogo_single"), algo=algo, logger=LoggerConfig(),
                      seed=0, progress=False)
    summary = run_training(cfg, work / "pogo")
    out = images / "learning_curve.png"
    shutil.copyfile(summary["learning_curve"], out)
    return out, summary


def _apex_fraction(recording: Path) -> float:
    """Where the foot is highest, as a fraction of the recording's sim_time range."""
    from hydraulic_hop.recording import read_recording

    t, height = read_recording(recording, "eval/signals/foot/height")["series"][
        "eval/signals/foot/height"]
    return float((t[height.argmax()] - t[0]) / (t[-1] - t[0]))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


def screenshot(recording: Path, out: Path, *, wait: float, apex_fraction: float | None) -> None:
    """Serve ``recording`` with ``rerun --serve-web`` and capture the web viewer into ``out``."""
    from playwright.sync_api import sync_playwright

    web_port, grpc_port = _free_port(), _free_port()
    # ``python -m rerun`` runs the viewer binary as a child: give the pair a process group of
    # its own and stop that group, so no server outlives the script.
    server = subprocess.Popen(
        [sys.executable, "-m", "rerun", "--serve-web", "--bind", "127.0.0.1",
         "--web-viewer-port", str(web_port), "--port", str(grpc_port), str(recording)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        _wait_for_port(web_port, 60)
        _wait_for_port(grpc_port, 60)
        url = (f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp://127.0.0.1:{grpc_port}/proxy")
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                         args=CHROMIUM_FLAGS)
            try:
                page = browser.new_page(viewport=VIEWPORT)
                page.goto(url)
                page.wait_for_timeout(wait * 1000)
                if apex_fraction is not None:
                    _move_time_cursor(page, apex_fraction)
                    page.wait_for_timeout(5000)
                page.screenshot(path=str(out))
            finally:
                browser.close()
    finally:
        _stop_group(server)


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM, then SIGKILL, to the process group ``proc`` leads (started with a new session)."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=10)
            time.sleep(0.5)  # the group's other member (the viewer binary) exits with it
            os.killpg(proc.pid, 0)  # still there?
        except subprocess.TimeoutExpired:
            continue
        except ProcessLookupError:
            return


def _move_time_cursor(page, fraction: float) -> None:
    """Pause playback, then click in the time panel at ``fraction`` of the time range.

    The viewer draws everything on one canvas, so this goes by pixels, measured on this 1600 x
    1000 viewport with the blueprint's collapsed side panels: the pause button at the time
    panel's left end, the time axis from +0 s (x = 294) to the end of the recording (x = 1569).
    The click goes below the ruler (a drag on the ruler selects a loop range instead).
    """
    page.mouse.click(25, 864)  # pause
    page.wait_for_timeout(500)
    page.mouse.click(294 + fraction * (1569 - 294), 915)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=Path, default=REPO / "docs" / "images")
    parser.add_argument("--work", type=Path, default=REPO / "outputs" / "readme")
    parser.add_argument("--wait", type=float, default=40.0,
                        help="seconds for the web viewer to load before the screenshot")
    parser.add_argument("--skip-screenshot", action="store_true")
    parser.add_argument("--no-cursor", action="store_true",
                        help="leave the viewer's time cursor where it starts")
    args = parser.parse_args(argv)
    args.images.mkdir(parents=True, exist_ok=True)
    args.work.mkdir(parents=True, exist_ok=True)

    recording, leg = leg_recording(args.work)
    print(f"leg recording {recording} ({recording.stat().st_size / 1e3:.0f} kB): apex "
          f"{leg['eval_apex']:.3f} m, landing {leg['eval_landing_x']:+.3f} m, "
          f"{int(leg['eval_steps'])} decisions")
    curve, pogo = learning_curve(args.work, args.images)
    print(f"learning curve {curve}: pogo_single, evaluation return "
          f"{pogo['first_eval_return']:.3f} -> {pogo['last_eval_return']:.3f}")
    if not args.skip_screenshot:
        out = args.images / "rerun_leg.png"
        # The cursor at the apex (read back from the recording), not at the end.
        fraction = None if args.no_cursor else _apex_fraction(recording)
        screenshot(recording, out, wait=args.wait, apex_fraction=fraction)
        print(f"screenshot {out}")
        # The pogo run's recording as it opens: paused at the start, one unit per panel.
        out = args.images / "rerun_pogo.png"
        screenshot(Path(pogo["recording"]), out, wait=args.wait, apex_fraction=None)
        print(f"screenshot {out}")
        # Its training recording as it opens: on the step timeline, the whole run in view.
        out = args.images / "rerun_training.png"
        screenshot(Path(pogo["training_recording"]), out, wait=args.wait, apex_fraction=None)
        print(f"screenshot {out}")
    (args.work / "pictures.json").write_text(json.dumps(
        {"leg": leg, "pogo": pogo}, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
