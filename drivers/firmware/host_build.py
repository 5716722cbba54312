"""The reference firmware built for this computer and run behind a pseudo-terminal.

``drivers/firmware/pwb_lights/pwb_lights.ino`` is the firmware of the real lamp board. The
same source compiles on a PC against the shim in ``drivers/firmware/host/`` (``Serial`` on
stdin/stdout, pins that log their changes), so the host driver can be tested against the
firmware's own code, and an operator can dry-run a rig before the board is wired:

    python -m drivers.firmware.host_build            # builds, serves, prints the pty path
    pwb doctor --backend cv:under=0,lights=/dev/pts/7

Needs a C++11 compiler (``g++`` or ``c++``; ``CXX`` overrides).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import threading
import tty
from pathlib import Path

from pwb.errors import BackendError
from pwb.types import LightState

FIRMWARE_DIR = Path(__file__).resolve().parent
SKETCH = FIRMWARE_DIR / "pwb_lights" / "pwb_lights.ino"
SHIM = FIRMWARE_DIR / "host"
CXXFLAGS = ("-std=c++11", "-O1", "-Wall", "-Wextra", "-Werror")


def compiler() -> str | None:
    """The C++ compiler to use (``$CXX``, ``g++``, ``c++``); None when there is none."""
    for name in (os.environ.get("CXX"), "g++", "c++"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def build_host_firmware(out_dir: str | Path, *, ceiling: int = 7) -> Path:
    """Compile the firmware with the host shim; the executable's path.

    Parameters
    ----------
    out_dir : path
        Build folder (created); the binary is ``pwb_lights_host_c<ceiling>`` in it.
    ceiling : int
        ``PWB_CEILING_LIGHTS`` (1..16).

    Raises
    ------
    BackendError
        No compiler, or the build failed (the compiler's message is included).
    """
    cxx = compiler()
    if cxx is None:
        raise BackendError("no C++ compiler found for the firmware's host build; install one "
                           "(apt-get install g++) or set CXX")
    if not 1 <= int(ceiling) <= 16:
        raise BackendError(f"ceiling={ceiling}: the firmware drives 1..16 ceiling lights")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exe = out / f"pwb_lights_host_c{int(ceiling)}"
    cmd = [cxx, *CXXFLAGS, f"-DPWB_CEILING_LIGHTS={int(ceiling)}", "-I", str(SHIM),
           str(SHIM / "host_main.cpp"), "-o", str(exe)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BackendError(f"the firmware's host build failed ({' '.join(cmd)}):\n"
                           f"{proc.stderr.strip()}")
    return exe


class HostFirmware:
    """The compiled firmware running on the master side of a pty (one board, powered).

    Attributes
    ----------
    port_name : str
        The slave side's path: open it with pyserial (or ``SerialLightController``).
    pins : dict of int to int
        Each pin's last level, as the firmware wrote it.
    channel_pins : list of int
        The pins in channel order (the order the firmware set them up).
    """

    def __init__(self, exe: str | Path):
        self.exe = str(exe)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port_name = os.ttyname(self._slave)
        self._proc: subprocess.Popen | None = None
        self.power_on()

    def power_on(self) -> None:
        """Start the firmware (setup(), its boot frame, then loop())."""
        self.pins: dict[int, int] = {}
        self.channel_pins: list[int] = []
        self._changed = threading.Condition()
        self._proc = subprocess.Popen([self.exe], stdin=self._master, stdout=self._master,
                                      stderr=subprocess.PIPE, text=True)
        threading.Thread(target=self._watch_pins, args=(self._proc,), daemon=True).start()

    def _watch_pins(self, proc: subprocess.Popen) -> None:
        with proc.stderr:  # ends when the process dies
            self._read_pins(proc.stderr)

    def _read_pins(self, stream) -> None:
        for line in stream:
            parts = line.split()
            with self._changed:
                if parts[:1] == ["MODE"]:
                    self.channel_pins.append(int(parts[1]))
                elif parts[:1] == ["PIN"]:
                    self.pins[int(parts[1])] = int(parts[2])
                self._changed.notify_all()

    def levels(self) -> list[int]:
        """Each channel's pin level, in channel order."""
        with self._changed:
            return [self.pins.get(p, 0) for p in self.channel_pins]

    def lamps(self, ceiling: int) -> LightState:
        """What the pins drive now, as a light state (``ceiling`` ceiling channels)."""
        lv = self.levels()
        return LightState(tuple(k for k in range(ceiling) if lv[k]), bool(lv[ceiling]),
                          bool(lv[ceiling + 1]))

    def power_off(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait(timeout=5)
        self._proc = None

    def reset(self) -> None:
        """A power cycle: the process is killed and started again on the same pty."""
        self.power_off()
        self.power_on()

    def inject(self, data: bytes) -> None:
        """Bytes to the host as if from the board."""
        os.write(self._master, data)

    def close(self) -> None:
        self.power_off()
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    unplug = close

    def __enter__(self) -> HostFirmware:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main() -> int:  # pragma: no cover - operator's tool
    import argparse
    import tempfile
    import time

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--ceiling", type=int, default=7, help="PWB_CEILING_LIGHTS (default 7)")
    p.add_argument("--build-dir", type=Path, default=Path(tempfile.gettempdir()) / "pwb_fw")
    a = p.parse_args()
    exe = build_host_firmware(a.build_dir, ceiling=a.ceiling)
    with HostFirmware(exe) as fw:
        import sys

        sys.stdout.write(f"firmware {exe} serving on {fw.port_name} (Ctrl-C ends)\n")
        sys.stdout.flush()
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
