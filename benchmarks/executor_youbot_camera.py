"""A planar camera-mode run (every frame rendered and tracked) with --workers 1 and 2.

By default the youBot protocol reduced to ``--set measurement=camera --set repeats=R --set
frames=F`` (all nine conditions, R placements each, F rendered 1920x1080 frames per
placement); ``--protocol nxt-arcs.yaml --frames 0`` runs the NXT study as declared (camera
mode, 3 paths x 20 runs x start/end, one frame per sample: 120 frames). Each run goes
through the command line, ``seeprobe run ... --workers N``, in alternating order (1, 2, 2,
1, ...), each into its own store; the wall time includes starting the command and the
workers, as a user sees it. Then each store's ``export`` (samples) and ``export --frames``
are compared byte for byte across all runs: the results must not depend on the worker count.

The 1-minute load average is recorded before each run. On this shared machine the kernel
groups processes per session (``sched_autogroup``), so the other sessions' ``nice -n 15``
does not lower their share against this one; run it as ``setsid sh -c 'echo -15 >
/proc/$$/autogroup; exec python benchmarks/executor_youbot_camera.py ...'`` to give it the
share a normal-priority process has against nice-15 ones (the results say which was used).

Usage: ``python benchmarks/executor_youbot_camera.py [--repeats 1] [--frames 10] [--rounds 3]
[--protocol youbot-pick-place.yaml] [--out NAME.json]``.
Writes ``benchmarks/results/executor_youbot_camera.json`` (or ``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import autogroup_nice  # benchmarks/ is on sys.path when a benchmark runs as a script

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
SEEPROBE = [sys.executable, "-m", "seeprobe"]


def run(protocol: Path, store: Path, workers: int, overrides: list[str]) -> float:
    cmd = [*SEEPROBE, "run", str(protocol), "--store", str(store), "--workers", str(workers),
           "--json", *[a for o in overrides for a in ("--set", o)]]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def export(store: Path, *extra: str) -> str:
    return subprocess.run([*SEEPROBE, "export", "latest", "--store", str(store), *extra],
                          check=True, capture_output=True, text=True).stdout



def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--protocol", default="youbot-pick-place.yaml")
    ap.add_argument("--repeats", type=int, default=1, help="0: the protocol's")
    ap.add_argument("--frames", type=int, default=10, help="per sample; 0: the protocol's")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--out", default="executor_youbot_camera.json")
    args = ap.parse_args()
    protocol = REPO / "protocols" / args.protocol
    overrides = ["measurement=camera"]
    overrides += [f"repeats={args.repeats}"] if args.repeats else []
    overrides += [f"frames={args.frames}"] if args.frames else []
    order = [w for r in range(args.rounds) for w in ((1, 2) if r % 2 == 0 else (2, 1))]
    times: dict[int, list[float]] = {1: [], 2: []}
    exports = []
    load = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, w in enumerate(order):
            store = Path(tmp) / f"run{i}-w{w}.sqlite"
            load.append(round(os.getloadavg()[0], 2))
            times[w].append(run(protocol, store, w, overrides))
            exports.append((export(store), export(store, "--frames")))
            print(f"workers={w}: {times[w][-1]:.1f} s (load {load[-1]:.1f})", file=sys.stderr)
    n_frames = exports[0][1].count("\n") - 1
    med = {w: statistics.median(v) for w, v in times.items()}
    pairs = [a / b for a, b in zip(times[1], times[2], strict=True)]  # run back to back
    doc = {
        "benchmark": "planar camera-mode run, --workers 2 vs --workers 1",
        "protocol": str(protocol.relative_to(REPO)), "overrides": overrides,
        "rendered_frames_per_run": n_frames, "rounds": args.rounds,
        "order": order, "load_average_1min": load, "cpu_count": os.cpu_count(),
        "autogroup_nice": autogroup_nice(),
        "wall_s": {f"workers={w}": [round(t, 2) for t in v] for w, v in times.items()},
        "median_wall_s": {f"workers={w}": round(v, 2) for w, v in med.items()},
        "median_frames_per_s": {f"workers={w}": round(n_frames / v, 2) for w, v in med.items()},
        "speedup_workers2_over_workers1": round(med[1] / med[2], 3),
        "speedup_per_round": [round(p, 3) for p in pairs],
        "exports_identical": all(e == exports[0] for e in exports),
        "target": "speed-up >= 1.6x, identical exports",
    }
    doc["pass"] = bool(doc["exports_identical"] and doc["speedup_workers2_over_workers1"] >= 1.6)
    (RESULTS / args.out).write_text(json.dumps(doc, indent=2) + "\n")
    print(json.dumps(doc, indent=2))


if __name__ == "__main__":
    main()
