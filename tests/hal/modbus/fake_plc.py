#!/usr/bin/python3
"""A Modbus/TCP server (pymodbus) that plays the robot, the welding power source and the
cell PLC for the modbus backend's tests (tests/hal/modbus/).

Run with Debian's /usr/bin/python3 (python3-pymodbus 3.0). Binds 127.0.0.1 only; --port 0
picks a free port. Prints "PORT <n>" once it listens. Exits when its stdin closes (the test
that started it is gone) or on SIGTERM/SIGKILL.

Tables (addresses as the backend's config, zero-based, zero_mode):
  holding registers  command block (vx vy vz wx wy wz), heartbeat, pose block
                     (x y z rx ry rz), robot fault register, welder fault register,
                     welder heartbeat; 1000 = test control: non-zero turns the welder's
                     arc-fault discrete input on.
  coils              the robot's enable coil (the PLC's; the test writes it), the arc coil.
  discrete inputs    arc fault input, arc established input (the simulation sets them).

The robot: every --cycle-ms it decodes the velocity setpoints (value type, word order,
byte swap, scales as the backend's config) and, while the enable coil is on (or there is
none) and the robot fault register is 0, integrates them into the pose registers:
p += v dt, R = exp([w] dt) R. The welder: the arc-established input follows the arc coil
after --arc-delay-ms unless a fault is active.
"""
import argparse
import asyncio
import logging
import math
import os
import struct
import sys
import threading
import time


def _stub_serial():
    """pymodbus' server module imports pyserial and pyserial-asyncio at the top, for its serial
    server only. When they are not installed, stand-ins let the TCP server load."""
    import types
    try:
        import serial  # noqa: F401
        import serial_asyncio  # noqa: F401
        return
    except ImportError:
        pass
    ser = types.ModuleType("serial")
    ser.serialutil = types.SimpleNamespace(SerialException=Exception)
    sa = types.ModuleType("serial_asyncio")

    def create_serial_connection(*args, **kwargs):
        raise RuntimeError("pyserial-asyncio is not installed")

    sa.create_serial_connection = create_serial_connection
    sys.modules.setdefault("serial", ser)
    sys.modules.setdefault("serial_asyncio", sa)


_stub_serial()
from pymodbus.datastore import ModbusSequentialDataBlock, ModbusServerContext, ModbusSlaveContext  # noqa: E402
from pymodbus.server.async_io import ModbusTcpServer  # noqa: E402

CONTROL_WELDER_FAULT = 1000


def swap16(v):
    return ((v & 0xFF) << 8) | (v >> 8)


class Codec:
    def __init__(self, vtype, order, byte_swap):
        self.type, self.order, self.swap = vtype, order, byte_swap
        self.width = 1 if vtype == "int16" else 2

    def decode(self, regs):
        if self.type == "int16":
            u = swap16(regs[0]) if self.swap else regs[0]
            return struct.unpack(">h", struct.pack(">H", u))[0]
        hi, lo = (regs[0], regs[1]) if self.order == "high_first" else (regs[1], regs[0])
        if self.swap:
            hi, lo = swap16(hi), swap16(lo)
        raw = struct.pack(">HH", hi, lo)
        return struct.unpack(">f" if self.type == "float32" else ">i", raw)[0]

    def encode(self, value):
        if self.type == "int16":
            u = struct.unpack(">H", struct.pack(">h", int(round(value))))[0]
            return [swap16(u) if self.swap else u]
        raw = struct.pack(">f", value) if self.type == "float32" else struct.pack(">i", int(round(value)))
        hi, lo = struct.unpack(">HH", raw)
        if self.swap:
            hi, lo = swap16(hi), swap16(lo)
        return [hi, lo] if self.order == "high_first" else [lo, hi]


# Rotations (R = Rz Ry Rx for rpy), 3x3 as nested lists.
def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def rot_rpy(rx, ry, rz):
    cx, sx, cy, sy, cz, sz = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry), math.cos(rz), math.sin(rz)
    rxm = [[1, 0, 0], [0, cx, -sx], [0, sx, cx]]
    rym = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    rzm = [[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]]
    return matmul(rzm, matmul(rym, rxm))


def rpy_of(r):
    ry = math.asin(max(-1.0, min(1.0, -r[2][0])))
    if abs(math.cos(ry)) < 1e-9:
        return 0.0, ry, math.atan2(-r[0][1], r[1][1])
    return math.atan2(r[2][1], r[2][2]), ry, math.atan2(r[1][0], r[0][0])


def rot_vec(v):
    a = math.sqrt(sum(x * x for x in v))
    if a < 1e-15:
        return [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    kx, ky, kz = (x / a for x in v)
    c, s, t = math.cos(a), math.sin(a), 1 - math.cos(a)
    return [[t * kx * kx + c, t * kx * ky - s * kz, t * kx * kz + s * ky],
            [t * kx * ky + s * kz, t * ky * ky + c, t * ky * kz - s * kx],
            [t * kx * kz - s * ky, t * ky * kz + s * kx, t * kz * kz + c]]


def vec_of(r):
    c = max(-1.0, min(1.0, (r[0][0] + r[1][1] + r[2][2] - 1) / 2))
    a = math.acos(c)
    if a < 1e-12:
        return [0.0, 0.0, 0.0]
    s = 2 * math.sin(a)
    return [a * (r[2][1] - r[1][2]) / s, a * (r[0][2] - r[2][0]) / s, a * (r[1][0] - r[0][1]) / s]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=0)
    ap.add_argument("--cycle-ms", type=float, default=4)
    ap.add_argument("--type", default="float32", choices=["float32", "int32", "int16"])
    ap.add_argument("--word-order", default="high_first", choices=["high_first", "low_first"])
    ap.add_argument("--byte-swap", action="store_true")
    ap.add_argument("--linear-scale", type=float, default=1)
    ap.add_argument("--angular-scale", type=float, default=1)
    ap.add_argument("--orientation", default="rpy", choices=["rpy", "rotation_vector"])
    ap.add_argument("--command", type=int, default=0)
    ap.add_argument("--pose", type=int, default=100)
    ap.add_argument("--fault", type=int, default=-1, help="robot fault register (-1: none)")
    ap.add_argument("--enable-coil", type=int, default=-1, help="-1: none (always enabled)")
    ap.add_argument("--enabled", type=int, default=1, help="initial state of the enable coil")
    ap.add_argument("--pose0", default="500,0,300,0,0,0", help="x,y,z mm, rx,ry,rz rad")
    ap.add_argument("--arc-coil", type=int, default=20)
    ap.add_argument("--arc-established-input", type=int, default=2)
    ap.add_argument("--arc-fault-input", type=int, default=1)
    ap.add_argument("--welder-fault", type=int, default=130, help="welder fault register")
    ap.add_argument("--arc-delay-ms", type=float, default=30)
    a = ap.parse_args()
    logging.disable(logging.CRITICAL)

    codec = Codec(a.type, a.word_order, a.byte_swap)
    w = codec.width
    slave = ModbusSlaveContext(
        di=ModbusSequentialDataBlock(0, [0] * 2048),
        co=ModbusSequentialDataBlock(0, [0] * 2048),
        hr=ModbusSequentialDataBlock(0, [0] * 2048),
        ir=ModbusSequentialDataBlock(0, [0] * 2048),
        zero_mode=True,
    )
    context = ModbusServerContext(slaves=slave, single=True)
    HR, CO, DI = 3, 1, 2

    p0 = [float(x) for x in a.pose0.split(",")]
    pos = p0[:3]
    rot = rot_rpy(*p0[3:]) if a.orientation == "rpy" else rot_vec(p0[3:])
    if a.enable_coil >= 0:
        slave.setValues(CO, a.enable_coil, [bool(a.enabled)])

    def publish_pose():
        ang = rpy_of(rot) if a.orientation == "rpy" else vec_of(rot)
        regs = []
        for v in pos:
            regs += codec.encode(v * a.linear_scale)
        for v in ang:
            regs += codec.encode(v * a.angular_scale)
        slave.setValues(HR, a.pose, regs)

    publish_pose()

    # Exit with the parent: a thread that waits for stdin to close.
    def watch_stdin():
        try:
            while sys.stdin.buffer.read(1):
                pass
        finally:
            os._exit(0)

    threading.Thread(target=watch_stdin, daemon=True).start()

    async def simulate():
        nonlocal rot
        last = time.monotonic()
        arc_since = None
        while True:
            await asyncio.sleep(a.cycle_ms / 1000.0)
            now = time.monotonic()
            dt, last = now - last, now
            regs = slave.getValues(HR, a.command, 6 * w)
            vals = [codec.decode(regs[i * w:(i + 1) * w]) for i in range(6)]
            v = [x / a.linear_scale for x in vals[:3]]
            om = [x / a.angular_scale for x in vals[3:]]
            enabled = a.enable_coil < 0 or bool(slave.getValues(CO, a.enable_coil, 1)[0])
            faulted = a.fault >= 0 and slave.getValues(HR, a.fault, 1)[0] != 0
            if enabled and not faulted:
                for i in range(3):
                    pos[i] += v[i] * dt
                if any(om):
                    rot = matmul(rot_vec([x * dt for x in om]), rot)
                publish_pose()
            # The welder.
            wfault = slave.getValues(HR, CONTROL_WELDER_FAULT, 1)[0] != 0
            slave.setValues(DI, a.arc_fault_input, [wfault])
            code = slave.getValues(HR, a.welder_fault, 1)[0] if a.welder_fault >= 0 else 0
            arc = bool(slave.getValues(CO, a.arc_coil, 1)[0]) and not wfault and code == 0
            if arc:
                arc_since = now if arc_since is None else arc_since
            else:
                arc_since = None
            est = arc_since is not None and (now - arc_since) * 1000.0 >= a.arc_delay_ms
            slave.setValues(DI, a.arc_established_input, [est])

    async def run():
        server = ModbusTcpServer(context, address=("127.0.0.1", a.port), allow_reuse_address=True)
        serve = asyncio.create_task(server.serve_forever())
        await server.serving
        port = server.server.sockets[0].getsockname()[1]
        print(f"PORT {port}", flush=True)
        await asyncio.gather(serve, simulate())

    asyncio.run(run())


if __name__ == "__main__":
    main()
