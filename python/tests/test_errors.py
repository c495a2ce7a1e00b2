"""Bad input raises ValueError with the command's message; Ctrl-C interrupts."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

import granular

CASES = [
    # (python call, command flags)
    (lambda: granular.estimate(restitution=1.5), ["tail", "--restitution", "1.5"]),
    (lambda: granular.estimate(particles=10), ["tail", "--particles", "10"]),
    (lambda: granular.estimate(packing_fraction=-1.0), ["tail", "--packing-fraction", "-1"]),
    (lambda: granular.estimate(bin_width=5.0), ["tail", "--bin-width", "5"]),
    (lambda: granular.estimate(snapshot_interval=0.0), ["tail", "--snapshot-interval", "0"]),
    (lambda: granular.estimate(deep=dict(depth=2.0)), None),
    (lambda: granular.cool(restitution=0.0), ["cool", "--restitution", "0"]),
    (lambda: granular.cool(samples=1), ["cool", "--samples", "1"]),
    (lambda: granular.cool(packing_fraction=0.99), ["cool", "--packing-fraction", "0.99"]),
    (lambda: granular.md(particles=1), ["md", "--particles", "1"]),
    (lambda: granular.md(radius=0.0), ["md", "--radius", "0"]),
    (lambda: granular.md(top_fraction=1.5), ["md", "--top-fraction", "1.5"]),
    (lambda: granular.md(container="box", wall="thermal"), ["md", "--container", "box", "--wall", "thermal"]),
    (lambda: granular.phase(restitution_range=(0.9, 0.5)), ["phase", "--restitution-range", "0.9,0.5"]),
    (lambda: granular.phase(control_range=(0, 5)), ["phase", "--control-range", "0,5"]),
    (lambda: granular.phase(points=(4, 65)), ["phase", "--points", "4,65"]),
    (lambda: granular.phase(bootstrap=5), ["phase", "--bootstrap", "5"]),
    (lambda: granular.phase(collisions=50, windows=[10, 40]), ["phase", "--collisions", "50", "--windows", "10,40"]),
    (lambda: granular.phase(packing_fraction=0.9), ["phase", "--packing-fraction", "0.9"]),
    # found by test_fuzz.py: 16 TB of sample times allocated (an abort); a radius
    # refused as the derived box-side = inf; 200 000 threads started (minutes);
    # a box with too many cells refused only after minutes of placing its
    # particles, a box too small only when its run began, one of more
    # particles than the engine takes with a saturated count
    (lambda: granular.md(samples=10**12), ["md", "--samples", "1000000000000"]),
    (lambda: granular.md(radius=1e200), ["md", "--radius", "1e200"]),
    (lambda: granular.phase(threads=200_000), ["phase", "--threads", "200000"]),
    (lambda: granular.phase(points=1, control_range=(1000, 2000)),
     ["phase", "--points", "1", "--control-range", "1000,2000"]),
    (lambda: granular.phase(points=1, control_range=(1e-9, 1e-8), packing_fraction=0.7),
     ["phase", "--points", "1", "--control-range", "1e-9,1e-8", "--packing-fraction", "0.7"]),
    # (refused as "invalid particles = 18446744073709551615")
    (lambda: granular.phase(points=1, packing_fraction=1e-57),
     ["phase", "--points", "1", "--packing-fraction", "1e-57"]),
]


@pytest.mark.parametrize("call,flags", CASES)
def test_value_error_with_the_command_message(call, flags, granular_bin):
    with pytest.raises(ValueError) as e:
        call()
    msg = str(e.value)
    assert msg and "panicked" not in msg
    if flags is None:
        assert "depth" in msg
        return
    p = subprocess.run([str(granular_bin), *flags, "--quiet"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 2
    assert p.stderr.strip() == f"error: {msg}", (p.stderr, msg)


def test_unknown_choices_and_options():
    with pytest.raises(ValueError, match="model"):
        granular.estimate(model="sticky")
    with pytest.raises(ValueError, match="deepness"):
        granular.estimate(deep=dict(deepness=3))
    with pytest.raises(ValueError, match="seed"):
        granular.estimate(seed=-1)
    with pytest.raises(ValueError, match="preset"):
        granular.phase("medium")


def _seconds_to_keyboard_interrupt(call, wait):
    """Runs ``granular.<call>`` in a fresh interpreter, sends it SIGINT after
    `wait` seconds and returns the seconds from the signal to the process's
    end, which must come from a caught ``KeyboardInterrupt``."""
    code = textwrap.dedent(
        f"""
        import sys, granular
        print("start", flush=True)
        try:
            granular.{call}
        except KeyboardInterrupt:
            print("interrupted", flush=True)
            sys.exit(0)
        sys.exit(3)
        """
    )
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "start"
        time.sleep(wait)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        p.kill()
    assert p.returncode == 0 and "interrupted" in out, (p.returncode, out)
    return elapsed


def test_sigint_interrupts_a_run_within_a_second():
    # a run of minutes, interrupted by SIGINT sent to the interpreter well
    # inside the warm-up
    elapsed = _seconds_to_keyboard_interrupt(
        "estimate(3, 0.5, particles=200000, replicas=2, collisions=1e5, threads=1)", 1.5)
    assert elapsed < 1.0, f"{elapsed:.2f} s from SIGINT to the end of the process"


def test_sigint_interrupts_a_phase_batch():
    # one batch of two whole MD runs of ~1.4e5 disks (minutes each) on the
    # worker threads: Python runs its signal handlers on the main thread
    # between bytecodes only, so before the SIGINT hook the batch ran to its
    # end (minutes; the test timed out after 30 s) before KeyboardInterrupt;
    # now the runs stop within 2^16 events (measured 0.19 s)
    elapsed = _seconds_to_keyboard_interrupt(
        "phase(points=2, replicas=1, control_range=(30, 31), packing_fraction=0.02, "
        "restitution_range=(0.99, 0.995), windows=[25, 400], adaptive_rounds=0, "
        "elastic_controls=False, threads=1)", 2.0)
    assert elapsed < 10.0, f"{elapsed:.2f} s from SIGINT to the end of the process"
