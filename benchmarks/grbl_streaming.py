"""Streaming a queued path to GRBL: send-response (baseline) vs character-counting.

100 short feed moves (0.05 mm at 600 mm/min: 5 ms each, 0.5 s of motion) to the pty emulator
in real time (time_scale 1), with the reply latency of a USB-serial bridge: 0 (pty), 4 ms, and
16 ms (FTDI's default latency timer). Medians of 3 runs; ratio = send-response / counting.
Writes benchmarks/results/grbl_streaming.json.

    python benchmarks/grbl_streaming.py
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from grbl_emulator import GrblEmulator  # noqa: E402

from seeprobe.devices.grbl import GrblController  # noqa: E402

PATH = [{"x": 0.05 * (i + 1), "y": 0.0} for i in range(100)]
MOTION_S = 100 * 0.05 / 600 * 60


def one(streaming: str, latency_s: float) -> float:
    with GrblEmulator(time_scale=1.0, reply_latency_s=latency_s) as emu:
        with GrblController(emu.port, streaming=streaming, timeout_s=5.0) as c:
            t0 = time.perf_counter()
            c.move_path(PATH)
            elapsed = time.perf_counter() - t0
            assert emu.rx_overflows == 0
    return elapsed


def main() -> None:
    rows = []
    for latency in (0.0, 0.004, 0.016):
        times = {mode: statistics.median(one(mode, latency) for _ in range(3))
                 for mode in ("send-response", "character-counting")}
        rows.append({"reply_latency_ms": latency * 1e3, "motion_s": MOTION_S,
                     "send_response_s": times["send-response"],
                     "character_counting_s": times["character-counting"],
                     "ratio": times["send-response"] / times["character-counting"]})
        print(rows[-1])
    out = Path(__file__).parent / "results" / "grbl_streaming.json"
    out.write_text(json.dumps({"moves": len(PATH), "runs_per_cell": 3, "rows": rows}, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
