"""Starting and stopping the user's ``arducopter`` SITL binary, as ArduPilot's sim_vehicle.py does.

ArduPilot is GPLv3 and not part of solo-sim: the user builds ``arducopter`` from ArduPilot's
source (``./waf configure --board sitl && ./waf copter``) and names it (``--arducopter`` or
``$ARDUCOPTER``). It runs in a temporary folder of its own (it writes ``eeprom.bin``, ``logs/``
and ``terrain/`` where it runs; its DataFlash logs are copied to ``<out>/arducopter_logs`` when it
stops), with its output in ``<out>/arducopter.log``, and never outlives
solo-sim: on Linux the kernel ends it when solo-sim dies (``PR_SET_PDEATHSIG``); otherwise, and
on every normal exit, solo-sim sends it SIGTERM, then SIGKILL after 5 s.
"""

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from ..errors import InputError

STOP_WAIT_S = 5.0


def find_binary(given: str | None) -> Path:
    """``--arducopter``, else ``$ARDUCOPTER``; a clear error when neither names a program."""
    name = given or os.environ.get("ARDUCOPTER")
    where = "--arducopter" if given else "$ARDUCOPTER"
    if not name:
        raise InputError(
            "--arducopter: no ArduCopter SITL binary given; build one from ArduPilot's source "
            "(./waf configure --board sitl && ./waf copter, then build/sitl/bin/arducopter) and "
            "pass --arducopter PATH or set ARDUCOPTER, or start it yourself and use --connect-only"
        )
    path = Path(name).expanduser()
    found = path if path.is_file() else (Path(w) if (w := shutil.which(name)) else None)
    if found is None:
        raise InputError(f"{where}: {name}: no such file")
    if not os.access(found, os.X_OK):
        raise InputError(f"{where}: {found}: not executable")
    return found.resolve()


def command(binary: Path, speedup: float, defaults: list[Path], instance: int) -> list[str]:
    """The command line sim_vehicle.py uses for a JSON-backend copter."""
    return [str(binary), "--model", "JSON:127.0.0.1", "--speedup", f"{speedup:g}",
            "--defaults", ",".join(str(p) for p in defaults), "--sim-address=127.0.0.1",
            f"-I{instance}", "-w"]  # fmt: skip


def _die_with_parent() -> None:  # in the child, between fork and exec
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


class ArduCopter:
    """The running SITL process."""

    def __init__(self, argv: list[str], log_path: Path) -> None:
        self.workdir = Path(tempfile.mkdtemp(prefix="solo-sim-sitl-"))
        self.log_path = log_path
        self._log = open(log_path, "wb")
        try:
            # Its own session: a Ctrl-C in the terminal reaches solo-sim, which stops it.
            self.proc = subprocess.Popen(argv, cwd=self.workdir, stdin=subprocess.DEVNULL,
                                         stdout=self._log, stderr=subprocess.STDOUT,
                                         start_new_session=True,
                                         preexec_fn=_die_with_parent)  # fmt: skip
        except OSError as exc:
            self._log.close()
            shutil.rmtree(self.workdir, ignore_errors=True)
            raise InputError(f"--arducopter: {argv[0]}: cannot start: {exc.strerror}") from None

    def exited(self) -> str | None:
        """Why the flight must end (the process exited), or None while it runs."""
        code = self.proc.poll()
        if code is None:
            return None
        return f"arducopter exited with status {code} (its output: {self.log_path})"

    def stop(self) -> Path | None:
        """End the process; its own DataFlash logs (its EKF's estimate among them) are kept as
        ``<out>/arducopter_logs``, returned if there were any. The working folder is removed."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        kept = None
        logs = self.workdir / "logs"
        if logs.is_dir() and any(logs.iterdir()):
            kept = self.log_path.with_name("arducopter_logs")
            shutil.rmtree(kept, ignore_errors=True)
            shutil.copytree(logs, kept)
        shutil.rmtree(self.workdir, ignore_errors=True)
        return kept
