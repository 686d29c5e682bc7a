"""The GIL is released during long calls: two threads prepare two pairs at once, and Python
threads run while a pair is prepared."""

import threading
import time

import numpy as np

import facetween as ft


def test_python_runs_while_prepare_runs(pipe, london):
    ticks = 0
    stop = threading.Event()

    def count():
        nonlocal ticks
        while not stop.is_set():
            ticks += 1
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    start = time.perf_counter()
    pipe.prepare(*london, texture_size=512)
    elapsed = time.perf_counter() - start
    stop.set()
    counter.join()
    # A prepare() holding the GIL would stop the counter for the whole call; released, it ticks
    # about once a millisecond (less on a loaded machine, hence the margin).
    assert ticks > 0.05 * elapsed * 1000, (ticks, elapsed)


def test_two_threads_prepare_two_pairs(pipe, london, london_005):
    expected = [pipe.prepare(*p, texture_size=512) for p in (london, london_005)]
    results = [None, None]
    errors = []

    def job(i, photos):
        try:
            results[i] = pipe.prepare(*photos, texture_size=512)
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=job, args=(i, p)) for i, p in enumerate((london, london_005))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for got, want in zip(results, expected):
        np.testing.assert_array_equal(got.vertices_a, want.vertices_a)
        np.testing.assert_array_equal(got.texture_b, want.texture_b)
    # Frames of both pairs from two threads at once.
    frames = [None, None]
    threads = [threading.Thread(target=lambda i=i: frames.__setitem__(i, results[i].frame(0.5)))
               for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        np.testing.assert_array_equal(frames[i].vertices, expected[i].frame(0.5).vertices)
