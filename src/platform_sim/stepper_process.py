"""Python-stepped rollouts (:mod:`platform_sim.stepping`) in a second process.

The stepping loop holds the GIL, so in one process the trajectories that need it run on
one core however many the machine has. A :class:`Stepper` hands batches of them to a
child process that runs the same :func:`platform_sim.simulation.rollout_runs` on the same
models (pickled), so the trajectories are the same to the bit whichever process stepped
them (tests/test_stepper_process.py); only the time changes. Diagnose's rollout threads
use it (:meth:`platform_sim.diagnose.rollouts.Simulator.true_theta`).

One child serves the whole process (:func:`shared`; its start costs about as much as
importing MuJoCo, once). It is started on first use, in its own session (a Ctrl-C at the
terminal reaches the parent only, which stops it), with its standard error and anything
printed discarded (it answers through a copy of its standard output) and MuJoCo's
warnings dropped (never a MUJOCO_LOG.TXT in the working folder: the parent's divergence
check catches the runs they announce). It exits when its input closes, so
also when the parent dies. Run as ``python -m platform_sim.stepper_process`` it is that
child.
"""

from __future__ import annotations

import atexit
import os
import pickle
import signal
import subprocess
import sys
import threading
from pathlib import Path

import mujoco
from mujoco import rollout

from . import simulation


class StepperFailed(RuntimeError):
    """The child process failed or died; the batch was not stepped."""


def request(models, states0, ctrl) -> bytes:
    """A batch for :meth:`Stepper.rollout_runs`: the models (one per trajectory), the
    initial states (nbatch, nstate) and controls (nbatch, nstep, nu), pickled now.

    The stepping loop sets a model's friction levels while it steps and restores them
    after, so a model that another thread may be stepping is pickled before it starts.
    """
    return pickle.dumps((list(models), states0, ctrl), protocol=pickle.HIGHEST_PROTOCOL)


def step(batch: bytes, datas: dict, pool):
    """Steps a :func:`request` here, on copies of its models: its runs (the fallback
    where there is no child). ``datas``: MjData by
    :func:`~platform_sim.simulation.data_signature`, filled as needed; ``pool``: a
    ``mujoco.rollout.Rollout`` of no threads."""
    return _step(*pickle.loads(batch), datas, pool)


def _step(models, states0, ctrl, datas: dict, pool):
    key = simulation.data_signature(models[0])
    data = datas.get(key)
    if data is None:
        data = datas[key] = mujoco.MjData(models[0])
    return simulation.rollout_runs(models, states0, ctrl, data, pool)[0]


class Stepper:
    """A child process that steps batches, one at a time (thread-safe)."""

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._lock = threading.Lock()

    def _start(self) -> subprocess.Popen:
        # The child imports this very tree (the folder holding platform_sim first on its
        # path), whatever the parent's path was made of.
        root = str(Path(__file__).resolve().parent.parent)
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])])}
        return subprocess.Popen([sys.executable, "-m", "platform_sim.stepper_process"], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=env, start_new_session=True)

    def rollout_runs(self, batch: bytes):
        """:func:`platform_sim.simulation.rollout_runs` of a batch (:func:`request`; one
        thread, no hook) in the child: its runs, a list of
        :class:`~platform_sim.simulation.Run`.

        Raises:
            StepperFailed: the child failed or died (or was stopped by :meth:`kill`).
        """
        with self._lock:
            try:
                if self._proc is None or self._proc.poll() is not None:
                    self._proc = self._start()
                proc = self._proc
                proc.stdin.write(batch)  # one pickle: the child reads it as it comes
                proc.stdin.flush()
                status, payload = pickle.load(proc.stdout)
            except (OSError, EOFError, pickle.UnpicklingError) as exc:
                # Reaped here: its pipe can close a moment before it can be waited for,
                # and the next batch must not find it "still running".
                self._discard()
                raise StepperFailed(f"the stepping process died ({type(exc).__name__})") from None
        if status != "ok":
            raise StepperFailed(f"the stepping process failed: {payload}")
        return payload

    def kill(self) -> None:
        """Stops the child at once (a batch it was stepping fails with StepperFailed);
        the next batch starts a new one."""
        proc = self._proc
        if proc is not None and proc.poll() is None:
            proc.kill()

    def close(self) -> None:
        """Ends the child (its input closed; killed if it does not exit in 5 s)."""
        self._discard(timeout=5)

    def _discard(self, timeout: float = 0) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        try:
            proc.stdin.close()
            proc.wait(timeout=timeout)
        except (OSError, subprocess.TimeoutExpired):
            proc.kill()
            proc.wait()
        finally:
            proc.stdout.close()


_SHARED: Stepper | None = None
_SHARED_LOCK = threading.Lock()


def shared() -> Stepper:
    """The process's one :class:`Stepper` (its child ends when the process does)."""
    global _SHARED
    with _SHARED_LOCK:
        if _SHARED is None:
            _SHARED = Stepper()
            atexit.register(_SHARED.close)
        return _SHARED


def main() -> None:
    """The child: steps each batch read from standard input, answers on standard output."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    mujoco.set_mju_user_warning(lambda msg: None)
    # The answers go through a copy of the standard output; the standard output itself
    # is pointed at /dev/null, so that nothing printed here can break the protocol.
    inp, out = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    datas: dict = {}
    pool = rollout.Rollout(nthread=0)
    while True:
        try:
            models, states0, ctrl = pickle.load(inp)
        except EOFError:
            return
        try:
            reply = ("ok", _step(models, states0, ctrl, datas, pool))
        except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises
            reply = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(reply, out, protocol=pickle.HIGHEST_PROTOCOL)
        out.flush()


if __name__ == "__main__":
    main()
