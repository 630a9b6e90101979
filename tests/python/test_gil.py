"""Long calls release the GIL: two threads finish in clearly less than twice the time
of one."""

import os
import threading
import time

import pytest

import standstill as ss


BIKE = ss.model("small-bike-lateral")
GAIN = ss.place(*BIKE.linearize(), BIKE.preset["design"]["poles"])


def _long_call():
    # A search of about a dozen nonlinear runs of 250k RK4 steps each: CPU-bound, with
    # little memory traffic, so that two of them can really run side by side.
    ss.max_recoverable(BIKE, GAIN, input_limit=6.0, duration=5.0, internal_step=2e-5,
                       output_period=0.01)


def _wall(threads):
    workers = [threading.Thread(target=_long_call) for _ in range(threads)]
    start = time.perf_counter()
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return time.perf_counter() - start


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs at least 2 CPUs to run in parallel")
def test_two_threads_run_in_parallel():
    _long_call()  # warm up
    attempts = []
    for _ in range(4):
        one = min(_wall(1) for _ in range(2))
        two = min(_wall(2) for _ in range(2))
        attempts.append((one, two))
        # Serialized by the GIL, two would take 2x; in parallel about 1x.
        if two < 1.6 * one:
            return
    report = ", ".join(f"{one:.3f} s / {two:.3f} s" for one, two in attempts)
    # On a machine whose second core is taken by other work two threads cannot run side
    # by side, GIL or not; the load-independent test below still checks the release.
    busy = os.getloadavg()[0]
    if busy > 1.5:
        pytest.skip(f"no free second core (load average {busy:.1f}); one / two threads: {report}")
    pytest.fail(f"two threads took about twice one thread's time: {report}")


def test_python_code_runs_while_rust_computes():
    # Independent of how busy the machine is: while a long call runs in one thread,
    # the main thread keeps executing Python, which it could not if the GIL were held.
    worker = threading.Thread(target=_long_call)
    ticks = 0
    worker.start()
    while worker.is_alive():
        ticks += 1
        time.sleep(0)
    worker.join()
    assert ticks > 1000, f"the main thread ran only {ticks} iterations during the call"
