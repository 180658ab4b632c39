"""The MCAP chunks' zstd level: compression time and size on the bundled scenarios' own logs.

    python bench/bench_compression.py [scenario ...] [--seconds 5] [--repeats 5]

Each scenario (default: paper_fig10_12_tsm, paper_fig13_15_formation, fleet_grid100, otter_waves)
is logged for ``--seconds`` through ``usv_mj.run.record`` into a temp dir; its chunks are read back
uncompressed and compressed again at zstd levels 3 (the ``mcap`` library's), 1 (the recorder's,
``usv_mj.recording.mcap_writer.ZSTD_LEVEL``) and -1, best of ``--repeats``: the time for all of
them, nanoseconds per uncompressed byte and the compression ratio. Then, per scenario, the
recorder itself (``Recorder(background=False)``: encoding, compression and writes on the calling
thread) writes the run's own records at level 3 and at the recorder's level alternately, best of
``--repeats``: its process CPU time per record and the file's size.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

os.environ.setdefault("MUJOCO_GL", "egl")

import zstandard  # noqa: E402
from mcap.records import Chunk  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402

from usv_mj.recording import mcap_writer  # noqa: E402
from usv_mj.recording.mcap_writer import ZSTD_LEVEL  # noqa: E402
from runs import write_records  # noqa: E402
from usv_mj.run import record  # noqa: E402
from usv_mj.scenario import load  # noqa: E402
from usv_mj.sim import Simulation  # noqa: E402

DEFAULT = ("paper_fig10_12_tsm", "paper_fig13_15_formation", "fleet_grid100", "otter_waves")
LEVELS = (3, ZSTD_LEVEL, -1)


def chunks_of(path: Path) -> list[bytes]:
    out = []
    with open(path, "rb") as f:
        for r in StreamReader(f, skip_magic=False, emit_chunks=True).records:
            if isinstance(r, Chunk):
                out.append(zstandard.ZstdDecompressor().decompress(r.data, max_output_size=r.uncompressed_size))
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenarios", nargs="*", default=DEFAULT)
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    print(f"zstandard {zstandard.__version__}; best of {args.repeats}; the recorder's level: {ZSTD_LEVEL}")
    print(f"{'scenario':28s} {'chunks':>6s} {'raw bytes':>10s} " + " ".join(
        f"{'level ' + str(level) + ': ms':>12s} {'ns/B':>5s} {'ratio':>5s}" for level in LEVELS))
    rows = []
    for name in args.scenarios:
        scenario = load(name)
        with tempfile.TemporaryDirectory() as tmp:
            sim = Simulation(scenario.with_simulation(duration=args.seconds))
            record(sim, Path(tmp) / "run.mcap", {})
            chunks = chunks_of(Path(tmp) / "run.mcap")
        raw = sum(len(c) for c in chunks)
        cells = []
        for level in LEVELS:
            compressor, best, size = zstandard.ZstdCompressor(level=level), float("inf"), 0
            for _ in range(args.repeats):
                start = time.perf_counter()
                size = sum(len(compressor.compress(c)) for c in chunks)
                best = min(best, time.perf_counter() - start)
            cells.append(f"{best * 1e3:12.2f} {best / raw * 1e9:5.2f} {raw / size:5.2f}")
        print(f"{name:28s} {len(chunks):6d} {raw:10d} " + " ".join(cells))
        rows.append(recorder_cost(name, sim, args.repeats))
    print(f"\nthe recorder without its thread, the runs' own records (process CPU per record, file size):")
    for name, cost in rows:
        print(f"{name:28s} " + "   ".join(f"level {level}: {us:6.2f} us {size / 1e6:6.2f} MB" for level, (us, size) in cost.items()))


def recorder_cost(name: str, sim: Simulation, repeats: int):
    """(name, {level: (us of process CPU per record, bytes)}) of the recorder writing ``sim``'s run."""
    arrays = sim.run().arrays
    defaults = mcap_writer.FastWriter.__init__.__defaults__  # the level the Recorder's writer gets
    best = {}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(repeats):
                for level in (3, ZSTD_LEVEL):
                    mcap_writer.FastWriter.__init__.__defaults__ = (level,)
                    path = Path(tmp) / f"{k}_{level}.mcap"
                    start = time.process_time()
                    write_records(path, sim.names, arrays)
                    us = (time.process_time() - start) / len(arrays["t"]) * 1e6
                    best[level] = min(best.get(level, (float("inf"), 0)), (us, path.stat().st_size))
    finally:
        mcap_writer.FastWriter.__init__.__defaults__ = defaults
    return name, best


if __name__ == "__main__":
    main()
