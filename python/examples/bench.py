"""What the Python call costs against the command line, on the same model.

Times, interleaved, `obbcage generate MODEL -o OUT` as a whole process and the same job in
Python (read_mesh, generate, Cage.write) in this warm interpreter, each with the default
threads, and prints the medians and their ratio:

    python python/examples/bench.py                  # models/homer.off, 9 runs each
    python python/examples/bench.py MODEL --runs 15 --bin target/release/obbcage
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import obbcage

ROOT = Path(__file__).resolve().parents[2]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", nargs="?", type=Path, default=ROOT / "models" / "homer.off")
    parser.add_argument("--runs", type=int, default=9)
    parser.add_argument("--bin", type=Path, default=ROOT / "target" / "release" / "obbcage")
    args = parser.parse_args()

    out = Path(tempfile.mkdtemp())
    cli_times: list[float] = []
    py_times: list[float] = []
    for _ in range(args.runs):
        t = time.perf_counter()
        subprocess.run([str(args.bin), "generate", str(args.model), "-o", str(out / "cli.obj"),
                        "-q"], check=True)
        cli_times.append(time.perf_counter() - t)
        t = time.perf_counter()
        V, F = obbcage.read_mesh(args.model)
        obbcage.generate(V, F).write(out / "py.obj")
        py_times.append(time.perf_counter() - t)
    same = (out / "cli.obj").read_bytes() == (out / "py.obj").read_bytes()
    cli, py = statistics.median(cli_times), statistics.median(py_times)
    print(f"{args.model.name}: {args.runs} runs each, interleaved; the same cage: {same}")
    print("| run | min (s) | median (s) | max (s) |")
    print("|---|---|---|---|")
    for name, times in [("command line (whole process)", cli_times),
                        ("Python (read, generate, write)", py_times)]:
        print(f"| {name} | {min(times):.3f} | {statistics.median(times):.3f} | "
              f"{max(times):.3f} |")
    print(f"Python / command line, medians: {py / cli:.3f}")


if __name__ == "__main__":
    main()
