#!/usr/bin/env python3
"""One SDK cycle of `stovsg bench soak`: UFACTORY's xArm Python SDK connects to the emulator,
readies the arm, makes a joint move to TARGET and back with wait=True, and disconnects. Exits
non-zero, naming the step, on any failure.

usage: xarm_soak_client.py HOST COMMAND_PORT TARGET
  TARGET: six joint angles in degrees, comma-separated (the soak passes soak.sdk of
  assets/scenes/tabletop_moves.toml). The report port is the standard 30002.
"""

import sys

from xarm.core.config.x_config import XCONF

if len(sys.argv) != 4:
    sys.exit("usage: xarm_soak_client.py HOST COMMAND_PORT J1,J2,J3,J4,J5,J6 (degrees)")
host, port = sys.argv[1], int(sys.argv[2])
try:
    target = [float(v) for v in sys.argv[3].split(",")]
except ValueError:
    sys.exit(f"xarm_soak_client: TARGET {sys.argv[3]!r} is not six numbers")
if len(target) != 6:
    sys.exit(f"xarm_soak_client: TARGET has {len(target)} angles, not 6")
XCONF.SocketConf.TCP_CONTROL_PORT = port
from xarm.wrapper import XArmAPI  # noqa: E402  (after the port override)

arm = XArmAPI(host, is_radian=False, forbid_uds=True)
if not arm.connected:
    sys.exit("xarm_soak_client: connect failed")
for name, code in [
    ("clean_error", arm.clean_error()),
    ("motion_enable", arm.motion_enable(enable=True)),
    ("set_mode(0)", arm.set_mode(0)),
    ("set_state(0)", arm.set_state(state=0)),
]:
    if code != 0:
        sys.exit(f"xarm_soak_client: {name} returned {code}")
_, start = arm.get_servo_angle()
for goal in (target, start[:6]):
    code = arm.set_servo_angle(angle=goal, speed=60, mvacc=600, wait=True)
    if code != 0:
        sys.exit(f"xarm_soak_client: set_servo_angle({goal}) returned {code}")
arm.disconnect()
