"""Ctrl-C (SIGINT) during prepare() and write(): KeyboardInterrupt promptly, nothing
half-written, and the pipeline works on afterwards."""

import os
import signal
import threading
import time

import pytest


def interrupt_after(seconds):
    """Sends SIGINT to this process after `seconds`; returns the list the send time goes into."""
    sent = []

    def send():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    threading.Timer(seconds, send).start()
    return sent


@pytest.fixture(autouse=True)
def default_sigint():
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_interrupt_during_prepare(pipe, london):
    # prepare() takes about 0.5 s here (texture 1024) and checks its token before each stage;
    # the signal goes early, and earlier again on a machine fast enough to finish first.
    for delay in (0.15, 0.08, 0.04):
        finished = False
        sent = interrupt_after(delay)
        with pytest.raises(KeyboardInterrupt):
            pipe.prepare(*london)
            finished = True
            time.sleep(10)  # if prepare finished first, the interrupt lands here
        raised = time.perf_counter()
        if not finished:
            break
    assert not finished, "prepare finished before the signal every time"
    assert raised - sent[0] < 1.0, f"KeyboardInterrupt {raised - sent[0]:.2f} s after SIGINT"
    # The pipeline is usable after it.
    pair = pipe.prepare(*london, texture_size=256)
    assert pair.frame(0.5).vertices.shape == (pair.vertex_count, 3)


def test_interrupt_during_write(pair, tmp_path):
    out = tmp_path / "parent" / "out"
    finished = False
    sent = interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        pair.write(out, frames=120)
        finished = True
        time.sleep(10)
    raised = time.perf_counter()
    assert not finished, "write finished before the signal: make the job longer"
    assert raised - sent[0] < 1.5, f"KeyboardInterrupt {raised - sent[0]:.2f} s after SIGINT"
    # Nothing half-written: not OUT, not its temporary sibling, not the parents it created.
    assert list(tmp_path.iterdir()) == []
    result = pair.write(out, frames=4, size=64, video=False, gif=False, meshes=False)
    assert (out / "report.json").is_file() and "sheet.png" in result.files
