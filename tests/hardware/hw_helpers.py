"""Helpers of the hardware tests: serve an emulator on a pty or TCP 127.0.0.1."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy.typing as npt

from corobot_env.hardware.adapter import CorobotHardware
from corobot_env.hardware.emulators.emulated_robot import EmulatedRobot
from corobot_env.hardware.emulators.transport import EmulatedDevice, EmulatorServer, LinkFaults
from corobot_env.hardware.loop import open_devices


@contextmanager
def serve(device: EmulatedDevice, kind: str = "pty", **faults: object) -> Iterator[EmulatorServer]:
    """Serve ``device`` for the duration of the block; link faults as keyword arguments."""
    with EmulatorServer(device, kind=kind, faults=LinkFaults(**faults)) as server:  # type: ignore[arg-type]
        assert server.url.startswith(("/dev/", "socket://127.0.0.1:"))
        yield server


def emulated_hardware(emu: EmulatedRobot, goal_ne: npt.ArrayLike) -> CorobotHardware:
    """The adapter on a running emulator's devices (its robot file, clock, body and origin)."""
    rf = emu.robot_file()
    sources, enc, mot = open_devices(rf, emu.clock, body=emu.body)
    return CorobotHardware(
        rf,
        sources=sources,
        encoders=enc,
        motors=mot,
        goal_ne=goal_ne,
        clock=emu.clock,
        origin=emu.origin,
    )


class DevicePort:
    """A pyserial-like port wired to an emulated device in-process (no thread, no OS link).

    ``mutate(bytes) -> bytes`` may corrupt what the device sends (fault injection inside
    blocks). Time advances ``step_s`` per read, so streaming devices produce data.
    """

    def __init__(self, device: EmulatedDevice, step_s: float = 0.005, mutate=None) -> None:
        self.device = device
        self.step_s = step_s
        self.mutate = mutate or (lambda data: data)
        self.now_s = 0.0
        self.rx = bytearray()
        self.closed = False

    def __call__(self, url: str, **kwargs: object) -> DevicePort:
        """Act as the ``opener`` (``serial_for_url``) of a driver."""
        self.closed = False
        return self

    @property
    def in_waiting(self) -> int:
        return len(self.rx)

    def write(self, data: bytes) -> int:
        self.rx += self.mutate(self.device.receive(bytes(data), self.now_s))
        return len(data)

    def flush(self) -> None:
        """Nothing is buffered."""

    def read(self, size: int = 1) -> bytes:
        self.now_s += self.step_s
        self.rx += self.mutate(self.device.poll(self.now_s))
        out = bytes(self.rx[:size])
        del self.rx[:size]
        return out

    def reset_input_buffer(self) -> None:
        self.rx.clear()

    def close(self) -> None:
        self.closed = True
