"""Worker threads for the vectorised environment's step, woken by spinning, not by the kernel.

A step of 64 vehicles is a few hundred µs; waking a sleeping thread (a future, a condition
variable, numba's workqueue) took 50-150 µs of it on a virtual machine, where the idle vCPU the
thread sleeps on has to be rescheduled by the hypervisor, so two threads gave 1.0x-1.3x one
(numba's OpenMP layer, which also spins, 1.28x). Here each worker runs its share of every step
inside one compiled call that spins on a step counter between steps, as OpenMP's runtime does,
and after about half a millisecond without work (an RL loop busy with its policy) goes back to
sleep on an Event, so an idle environment does not burn a core.

The handshake, per worker, on an int64 array: the caller bumps ``GO`` (release), and the
worker, seeing ``GO != DONE``, runs its share, stores its result and sets ``DONE = GO``
(release). Going to sleep is the Dekker pattern with sequentially consistent fences on both
sides: the worker stores ``SLEEPING = 1`` and then looks at ``GO`` once more; the caller stores
``GO`` and then looks at ``SLEEPING``; at least one of them sees the other's store, so a step is
never left waiting for a sleeping worker.
"""

import functools
import threading
import weakref

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

# The handshake's slots, in the middle of a 512-byte array: the lines they share are touched by
# nothing else (a neighbouring allocation written by the caller would make every spin a miss).
GO, DONE, RESULT, STOP, SLEEPING = range(24, 29)
# Spins without work before sleeping: about 0.5 ms on a current CPU (two atomic loads each).
SPINS = 200_000
# Spins of the caller's wait between checks that the workers are alive.
WAIT_SPINS = 50_000_000


@intrinsic
def _load(typingctx, arr, idx):
    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, sig.args[0], ary, [args[1]])
        return builder.load_atomic(ptr, "acquire", 8)

    return types.int64(arr, idx), codegen


@intrinsic
def _store(typingctx, arr, idx, val):
    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, sig.args[0], ary, [args[1]])
        builder.store_atomic(args[2], ptr, "release", 8)
        return context.get_dummy_value()

    return types.void(arr, idx, types.int64), codegen


@intrinsic
def _fence(typingctx):
    def codegen(context, builder, sig, args):
        builder.fence("seq_cst")
        return context.get_dummy_value()

    return types.void(), codegen


@functools.cache  # one per work function: a second environment does not compile it again
def make_serve(work):
    """A compiled worker loop around ``work(*args) -> int`` (a nogil numba function): it runs
    ``work`` once per bump of ``ctrl[GO]`` until ``SPINS`` spins pass without one (returns 0)
    or ``ctrl[STOP]`` is set (returns 1)."""

    @njit(nogil=True)
    def serve(ctrl, args):
        while True:
            spins = 0
            while _load(ctrl, GO) == _load(ctrl, DONE):
                if _load(ctrl, STOP):
                    return 1
                spins += 1
                if spins >= SPINS:
                    _store(ctrl, SLEEPING, 1)
                    _fence()
                    if _load(ctrl, GO) == _load(ctrl, DONE):
                        return 0
                    _store(ctrl, SLEEPING, 0)
            go = _load(ctrl, GO)
            _store(ctrl, RESULT, work(*args))
            _store(ctrl, DONE, go)

    return serve


@njit(nogil=True)
def _bump(ctrl):
    """Start a step; returns whether the worker has gone to sleep (wake it)."""
    _store(ctrl, GO, _load(ctrl, GO) + 1)
    _fence()
    if _load(ctrl, SLEEPING):
        _store(ctrl, SLEEPING, 0)
        return True
    return False


@njit(nogil=True)
def _wait(ctrl):
    """The worker's result once it has done the step, or -1 after ``WAIT_SPINS`` spins."""
    for _ in range(WAIT_SPINS):
        if _load(ctrl, DONE) == _load(ctrl, GO):
            return _load(ctrl, RESULT)
    return -1


class Crew:
    """``len(shares)`` worker threads: between ``start()`` and ``finish()`` worker ``k`` calls
    ``work(*shares[k])`` once; ``finish`` returns the sum of their results (counts: ``work``
    returns an int >= 0, as ``-1`` is the wait's "not yet"). ``setup(k)`` runs
    first in thread ``k`` (its thread-local state). A share holds arrays and scalars that live
    as long as the crew: the caller changes their contents between steps, never the objects."""

    def __init__(self, work, shares: list[tuple], setup=None) -> None:
        serve = make_serve(work)
        self._ctrl = [np.zeros(64, np.int64) for _ in shares]
        for ctrl in self._ctrl:
            ctrl[SLEEPING] = 1  # each thread starts waiting on its Event
        self._wake = [threading.Event() for _ in shares]
        self._errors: list[BaseException] = []
        jobs = enumerate(zip(self._ctrl, self._wake, shares, strict=True))
        self._threads = [
            threading.Thread(target=_worker, args=(serve, k, c, w, s, setup, self._errors),
                             name=f"solo-sim-vec-{k}", daemon=True)
            for k, (c, w, s) in jobs
        ]  # fmt: skip
        for t in self._threads:
            t.start()
        self._finalizer = weakref.finalize(self, _stop, self._ctrl, self._wake, self._threads)

    def start(self) -> None:
        """Every worker starts its share now (the caller then does its own)."""
        for ctrl, wake in zip(self._ctrl, self._wake, strict=True):
            if _bump(ctrl):
                wake.set()

    def finish(self) -> int:
        """The sum of the workers' results, once every one is done."""
        total = 0
        for ctrl, thread in zip(self._ctrl, self._threads, strict=True):
            while (r := _wait(ctrl)) < 0:
                if self._errors or not thread.is_alive():
                    raise RuntimeError("SoloAttitudeVec: a step worker failed") from (
                        self._errors[0] if self._errors else None
                    )
            total += r
        return total

    def close(self) -> None:
        self._finalizer()


def _worker(serve, k, ctrl, wake, share, setup, errors) -> None:
    if setup is not None:
        setup(k)
    try:
        while True:
            wake.wait()
            wake.clear()
            if serve(ctrl, share):
                return
    except BaseException as e:  # handed to the caller's finish()
        errors.append(e)


@njit(nogil=True)
def _set_stop(ctrl):
    _store(ctrl, STOP, 1)


def _stop(ctrls, wakes, threads) -> None:
    for ctrl, wake in zip(ctrls, wakes, strict=True):
        _set_stop(ctrl)
        wake.set()
    for t in threads:
        if t is not threading.current_thread():
            t.join()
