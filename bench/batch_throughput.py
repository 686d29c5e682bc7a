#!/usr/bin/env python3
"""Throughput of `facetween batch` against separate `facetween morph` commands on the same pairs.

    python3 bench/batch_throughput.py [--cli build/bin/facetween] [--shared ../shared]
                                      [--repetitions 2] [--json FILE]

The 8 shared pairs (london_001, 005, 006, 021, 025, 042, sadtalker_A, webcam_B) are morphed by
each variant in turn, the variants alternated repetition by repetition so that a change of the
machine's load hits all of them alike:

  morph x8          8 `facetween morph` commands one after the other, every output
  morph x8 lean     the same with --no-video --no-gif --no-glb --no-meshes (sheet, overlays,
                    report and the viewer's scene stay: what a morph cannot leave out)
  batch             `facetween batch` of the same 8 pairs, every output, --jobs default (the cores)
  batch --jobs 1    the same with one pair at a time
  batch sheet,report   `--outputs sheet,report`

Wall time from before the first command to after the last, pairs per minute, and the peak
resident memory (the largest of the commands for morph x8), from /usr/bin/time. The load average
is printed before and after.
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

PAIRS = [
    ("london_001", "london_001_neutral.jpg", "london_001_smile.jpg"),
    ("london_005", "london_005_neutral.jpg", "london_005_smile.jpg"),
    ("london_006", "london_006_neutral.jpg", "london_006_smile.jpg"),
    ("london_021", "london_021_neutral.jpg", "london_021_smile.jpg"),
    ("london_025", "london_025_neutral.jpg", "london_025_smile.jpg"),
    ("london_042", "london_042_neutral.jpg", "london_042_smile.jpg"),
    ("sadtalker_A", "sadtalker_A_happy.png", "sadtalker_A_sad.png"),
    ("webcam_B", "webcam_B_neutral.jpg", "webcam_B_smile.jpg"),
]


def timed(command):
    """Runs command under /usr/bin/time; returns (seconds, peak RSS in MB)."""
    with tempfile.NamedTemporaryFile("r", suffix=".time") as report:
        start = time.monotonic()
        result = subprocess.run(["/usr/bin/time", "-o", report.name, "-f", "%M"] + command,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        seconds = time.monotonic() - start
        if result.returncode != 0:
            sys.exit(f"batch_throughput: {' '.join(command)} failed ({result.returncode}):\n"
                     f"{result.stderr}")
        return seconds, int(report.read().split()[-1]) / 1024.0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser.add_argument("--cli", default=os.path.join(root, "build", "bin", "facetween"))
    parser.add_argument("--shared", default=os.path.join(root, "..", "shared"))
    parser.add_argument("--repetitions", type=int, default=2)
    parser.add_argument("--json", help="also write the figures here")
    args = parser.parse_args()
    pairs_dir = os.path.join(args.shared, "faces", "pairs")
    model = os.path.join(args.shared, "models", "sfm")
    work = tempfile.mkdtemp(prefix="facetween-batch-bench-")
    manifest = os.path.join(work, "pairs.csv")
    with open(manifest, "w") as f:
        f.write("name,a,b\n")
        for name, a, b in PAIRS:
            f.write(f"{name},{os.path.join(pairs_dir, a)},{os.path.join(pairs_dir, b)}\n")

    lean = ["--no-video", "--no-gif", "--no-glb", "--no-meshes"]

    def morphs(extra):
        def run(out):
            total, peak = 0.0, 0.0
            for name, a, b in PAIRS:
                s, m = timed([args.cli, "-q", "morph", os.path.join(pairs_dir, a),
                              os.path.join(pairs_dir, b), "-o", os.path.join(out, name),
                              "--model", model] + extra)
                total, peak = total + s, max(peak, m)
            return total, peak
        return run

    def batch(extra):
        return lambda out: timed([args.cli, "-q", "batch", manifest, "-o", out, "--model", model]
                                 + extra)

    variants = [("morph x8", morphs([])), ("morph x8 lean", morphs(lean)), ("batch", batch([])),
                ("batch --jobs 1", batch(["--jobs", "1"])),
                ("batch sheet,report", batch(["--outputs", "sheet,report"]))]
    figures = {name: [] for name, _ in variants}
    print(f"load average before: {os.getloadavg()}", flush=True)
    for rep in range(args.repetitions):
        for name, run in variants:
            out = os.path.join(work, "out")
            seconds, peak = run(out)
            shutil.rmtree(out)
            figures[name].append((seconds, peak))
            print(f"  rep {rep + 1} {name:20s} {seconds:6.1f} s  peak {peak:6.0f} MB", flush=True)
    print(f"load average after: {os.getloadavg()}")
    base = min(s for s, _ in figures["morph x8"])
    print(f"\n{'variant':20s} {'best s':>7s} {'pairs/min':>9s} {'x morph x8':>10s} {'peak MB':>8s}")
    summary = {}
    for name, runs in figures.items():
        best = min(s for s, _ in runs)
        peak = max(m for _, m in runs)
        summary[name] = {"seconds": [s for s, _ in runs], "peak_mb": peak,
                         "pairs_per_minute": 60 * len(PAIRS) / best, "speedup": base / best}
        print(f"{name:20s} {best:7.1f} {60 * len(PAIRS) / best:9.1f} {base / best:10.2f} "
              f"{peak:8.0f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=1)
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
