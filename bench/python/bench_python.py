"""The Python package against the C++ job and the C++ frame engine, on one pair, in one run.

    PYTHONPATH=build/python python3 bench/python/bench_python.py [A B] [--repetitions 5]

1. The job: pipe.prepare(a, b) + pair.write(out) against the C++ job run_morph (pipe.morph with
   two paths: the library's job, called once) and against the command line (facetween morph,
   its report.json total, which leaves out loading the models, as the others do), alternated
   run by run, the CLI's default options (60 frames at 512, every output).
2. The frame: pair.frame(t, out=frame) and pair.frame(t) (a new frame each time) against
   the C++ FrameEngine::frame in a loop without Python (Pair._time_frames), at 3448 vertices,
   texture 1024; and the mesh alone (texture=False).
3. No allocation per frame: the frame's arrays keep their data pointers over the loop, and
   tracemalloc (which numpy reports its buffers to) sees no growth of the arrays' size.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

import facetween as ft

ROOT = Path(__file__).resolve().parents[2]


def median_range(values, scale=1.0, digits=3):
    v = [x * scale for x in values]
    return f"{statistics.median(v):.{digits}f} ({min(v):.{digits}f}-{max(v):.{digits}f})"


def bench_job(pipe, a, b, repetitions, cli, work):
    times = {"prepare+write": [], "run_morph": [], "cli": []}
    for r in range(repetitions):
        for variant in times:
            out = work / f"{variant}_{r}"
            if variant == "prepare+write":
                start = time.perf_counter()
                pipe.prepare(a, b).write(out)
                times[variant].append(time.perf_counter() - start)
            elif variant == "run_morph":
                start = time.perf_counter()
                pipe.morph(a, b, out)
                times[variant].append(time.perf_counter() - start)
            elif cli:
                subprocess.run([cli, "morph", str(a), str(b), "-o", str(out), "-q"], check=True)
                report = json.loads((out / "report.json").read_text())
                times[variant].append(report["timings_ms"]["total"] / 1000)
            shutil.rmtree(out, ignore_errors=True)
    return {k: v for k, v in times.items() if v}


def python_frames(pair, count, reuse, texture):
    frame = pair.frame(0.0, texture=texture)
    start = time.perf_counter()
    for i in range(count):
        t = (i % 101) / 100.0
        if reuse:
            pair.frame(t, out=frame, texture=texture)
        else:
            pair.frame(t, texture=texture)
    return (time.perf_counter() - start) / count


def bench_frames(pair, count, repetitions):
    rows = {}
    for texture in (True, False):
        n = count if texture else count * 20
        cpp, reuse, new = [], [], []
        for _ in range(repetitions):  # interleaved, so a load change hits all three alike
            cpp.append(pair._time_frames(n, texture=texture))
            reuse.append(python_frames(pair, n, True, texture))
            new.append(python_frames(pair, n, False, texture))
        rows["frame (mesh + texture 1024)" if texture else "mesh only"] = (cpp, reuse, new)
    return rows


def allocation_check(pair, count):
    frame = pair.frame(0.0)
    arrays = (frame.vertices, frame.normals, frame.texture)
    pointers = [a.__array_interface__["data"][0] for a in arrays]
    tracemalloc.start()
    before, _ = tracemalloc.get_traced_memory()
    for i in range(count):
        pair.frame(i / count, out=frame)
    after, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    same = pointers == [a.__array_interface__["data"][0] for a in
                        (frame.vertices, frame.normals, frame.texture)]
    return same, after - before, peak - before, arrays[0].nbytes


def main():
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "facetween" / "samples"
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", nargs="?", default=cache / "london_001_neutral.jpg", type=Path)
    parser.add_argument("b", nargs="?", default=cache / "london_001_smile.jpg", type=Path)
    parser.add_argument("--repetitions", type=int, default=5)
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--cli", default=os.environ.get("FACETWEEN_CLI", ROOT / "build/bin/facetween"))
    parser.add_argument("--skip-job", action="store_true")
    args = parser.parse_args()

    print(f"load average before: {os.getloadavg()}")
    pipe = ft.Pipeline()
    with tempfile.TemporaryDirectory() as work:
        if not args.skip_job:
            pipe.morph(args.a, args.b, Path(work) / "warm-up")  # first-use costs (rasters, EGL)
            job = bench_job(pipe, args.a, args.b, args.repetitions,
                            str(args.cli) if Path(args.cli).is_file() else None, Path(work))
            base = job["run_morph"]
            print("job, seconds, median (range) of", args.repetitions, "; ratio to run_morph: "
                  "median of the runs' ratios to the run_morph run beside them")
            for name, values in job.items():
                ratios = [x / y for x, y in zip(values, base)]
                print(f"  {name:14s} {median_range(values, digits=2)}  ratio "
                      f"{median_range(ratios)}")
    pair = pipe.prepare(args.a, args.b)
    pair.frame(0.0)
    print(f"frame at {pair.vertex_count} vertices, ms per frame, median (range) of "
          f"{args.repetitions}")
    for name, (cpp, reuse, new) in bench_frames(pair, args.frames, args.repetitions).items():
        r_reuse = [x / y for x, y in zip(reuse, cpp)]
        r_new = [x / y for x, y in zip(new, cpp)]
        print(f"  {name}: C++ {median_range(cpp, 1e3, 4)}\n"
              f"    pair.frame(t, out=f) {median_range(reuse, 1e3, 4)}, ratio {median_range(r_reuse)}\n"
              f"    pair.frame(t)        {median_range(new, 1e3, 4)}, ratio {median_range(r_new)}")
    same, grown, peak, nbytes = allocation_check(pair, args.frames)
    print(f"allocation: data pointers unchanged over {args.frames} frames: {same}; tracemalloc "
          f"growth {grown} B, peak {peak} B (one vertex array is {nbytes} B)")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
