"""Runner throughput with the ideal sensor, and the store's overhead per sample.

Runs the NXT protocol (1 frame and 50 frames per sample) through the real runner into a real
SQLite store, and measures the experiment alone (same steps, no store) to isolate what the
store costs per sample. Medians of several repetitions. Target: store overhead < 2 ms/sample.

    python benchmarks/runner_throughput.py
"""

from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

from seeprobe import api
from seeprobe.protocol import step_seed
from seeprobe.store import Store

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results" / "runner_throughput.json"


def timed_run(store, frames: int, repeats: int) -> tuple[int, float, float]:
    """The NXT protocol (ideal sensor) run into ``store``: (samples, run seconds, seconds the
    same steps take measured without a store)."""
    loaded = api.load_protocol(REPO / "protocols" / "nxt-arcs.yaml", ["measurement=ideal", f"repeats={repeats}", f"frames={frames}"])
    runner = api.runner(loaded, store)
    t0 = time.perf_counter()
    outcome = runner.start()
    total = time.perf_counter() - t0
    experiment = runner.experiment
    experiment.open(runner.steps)
    t0 = time.perf_counter()
    for step in runner.steps:
        experiment.measure(step, step_seed(loaded.model.seed, step))
    return outcome.samples, total, time.perf_counter() - t0


def measure_once(frames: int, repeats: int) -> dict[str, float]:
    with tempfile.TemporaryDirectory() as tmp, Store(Path(tmp) / "b.sqlite") as store:
        n, total, measure_only = timed_run(store, frames, repeats)
    return {
        "samples": n,
        "samples_per_s": n / total,
        "ms_per_sample": 1e3 * total / n,
        "store_overhead_ms_per_sample": 1e3 * (total - measure_only) / n,
    }


def main() -> None:
    out = {}
    for frames in (1, 50):
        runs = [measure_once(frames, repeats=100) for _ in range(5)]
        out[f"frames={frames}"] = {
            k: round(statistics.median(r[k] for r in runs), 3) for k in runs[0]
        }
    out["target"] = "store overhead < 2 ms per sample"
    out["note"] = "medians of 5 runs of the NXT protocol (600 samples each), ideal sensor, WAL, synchronous=NORMAL"
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
