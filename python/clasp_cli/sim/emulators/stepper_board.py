"""The stepper firmware in the loop: build the sketch (arduino-mk) and the simavr host if
needed, run the real ELF in simavr, and give the pseudo-terminal its UART is on."""

from __future__ import annotations

import subprocess
from pathlib import Path

from ...errors import DeviceError
from ...paths import project_root

SKETCH = Path("firmware/arduino/clasp_steppers")
ELF = SKETCH / "build-mega-atmega2560" / "clasp_steppers_.elf"
HOST_SOURCE = Path("firmware/simavr/clasp_sim.c")


def _run(cmd, what: str) -> str:
    try:
        return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    except FileNotFoundError as exc:
        raise DeviceError(
            f"{what}: {exc.filename} is missing (make installs gcc-avr, arduino-mk, simavr, libsimavr-dev)"
        ) from None
    except subprocess.CalledProcessError as exc:
        raise DeviceError(f"{what} failed: {(exc.stderr or exc.stdout).strip().splitlines()[-1:]}") from None


def build(out_dir: Path) -> tuple[Path, Path]:
    """The firmware ELF and the simavr host, built (make and gcc skip what is up to date)."""
    root = project_root()
    _run(["make", "-s", "-C", str(root / SKETCH)], "building the firmware")
    out_dir.mkdir(parents=True, exist_ok=True)
    host = out_dir / "clasp_sim"
    source = root / HOST_SOURCE
    if not host.exists() or host.stat().st_mtime < source.stat().st_mtime:
        flags = _run(["pkg-config", "--cflags", "--libs", "simavr", "simavrparts"], "finding simavr").split()
        _run(
            ["gcc", "-O2", "-Wall", "-o", str(host), str(source), *flags, "-lelf", "-lpthread"],
            "building the simavr host",
        )
    return root / ELF, host


class StepperBoard:
    """The Mega 2560 in simavr; `port` is its UART. Plant: steps per joint revolution and the
    step count at which each limit switch closes."""

    def __init__(self, steps_per_rev=(18800, 16000), switch_at=(-30000, -300), build_dir: Path | None = None):
        elf, host = build(build_dir or project_root() / "build" / "simavr")
        self.proc = subprocess.Popen(
            [str(host), str(elf), *map(str, steps_per_rev), *map(str, switch_at)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        line = self.proc.stdout.readline()
        while line and not line.startswith("PTY"):
            line = self.proc.stdout.readline()
        if not line:
            raise DeviceError("the simavr host ended before it opened the firmware's UART")
        self.port = line.split()[1]

    def send(self, command: str) -> None:
        """A plant command (e.g. `jam 0`: the encoder of axis 0 turns no more; see clasp_sim.c)."""
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def where(self) -> tuple[int, int]:
        """The plant's shaft positions in steps (what the motors did, whatever the firmware believes)."""
        self.send("where")
        line = self.proc.stdout.readline()
        if not line.startswith("AT "):
            raise DeviceError(f"the simavr host answered {line.strip()!r} to where")
        a, b = line.split()[1:3]
        return int(a), int(b)

    def pull_cable(self) -> None:
        """The board gone at once (USB cable pulled): its UART's pseudo-terminal closes with it."""
        self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("quit")
                self.proc.wait(timeout=3)
            except (BrokenPipeError, subprocess.TimeoutExpired):
                self.proc.kill()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
