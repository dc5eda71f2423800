#!/usr/bin/env python3
"""UFACTORY's official xArm Python SDK (xarm-python-sdk from PyPI) driving `stovsg emulator`:
connect, clean errors and warnings, enable, set mode and state, several joint moves with
wait=True whose read-back angles must match within 0.5 degrees, a TCP pose read, a move into the
table that stops with C31 until cleared, the gripper enabled, opened and closed with waits, and
closed on a soda can it cannot close over (it reports where its fingers stopped). Exits non-zero,
naming the step, on any failure.

usage: xarm_sdk_check.py HOST COMMAND_PORT
The joint moves (above the can, then the free moves) are those of assets/scenes/tabletop_moves.toml,
which a test drives in the scene to show they touch nothing.
The SDK hard-codes the command port 502; this script overrides that constant before connecting.
The report port is the standard 30002 (the SDK picks its report parser by that number).
"""

import json
import pathlib
import time
import sys

try:
    import tomllib
except ModuleNotFoundError:
    sys.exit("xarm_sdk_check: needs Python 3.11 or later (tomllib)")

from xarm.core.config.x_config import XCONF

host, port = sys.argv[1], int(sys.argv[2])
moves_file = pathlib.Path(__file__).resolve().parent.parent / "assets/scenes/tabletop_moves.toml"
with open(moves_file, "rb") as f:
    moves = tomllib.load(f)["sdk_check"]
XCONF.SocketConf.TCP_CONTROL_PORT = port
from xarm.wrapper import XArmAPI  # noqa: E402  (after the port override)

steps = []


def check(name, ok, detail=""):
    steps.append({"step": name, "ok": bool(ok), "detail": detail})
    if not ok:
        print(json.dumps({"steps": steps}, indent=1))
        sys.exit(f"xarm_sdk_check: {name} failed: {detail}")


arm = XArmAPI(host, is_radian=False, forbid_uds=True)
check("connect", arm.connected, f"version {arm.version}")
check("clean_error", arm.clean_error() == 0)
check("clean_warn", arm.clean_warn() == 0)
check("motion_enable", arm.motion_enable(enable=True) == 0)
check("set_mode(0)", arm.set_mode(0) == 0)
check("set_state(0)", arm.set_state(state=0) == 0)
check("set_gripper_enable", arm.set_gripper_enable(True) == 0)
check("set_gripper_mode(0)", arm.set_gripper_mode(0) == 0)
# First, while the scene is as the file has it, the gripper closing on an object it cannot close
# over: the tabletop's soda can (6.6 cm across, at x 0.30, y 0.10), taken from above. The gripper stops on the can and reports where it stopped,
# about 6.6 cm of its 8.5 cm stroke (850 pulses), not the 0 it was told.
above_can = moves["above_can"]
at_can = [18.43, -18.91, -21.71, 0, 40.62, 18.43]
check("set_gripper_position(850, wait=True) before the can", arm.set_gripper_position(850, wait=True) == 0)
for name, t in [("above the can", above_can), ("around the can", at_can)]:
    code = arm.set_servo_angle(angle=t, speed=30, mvacc=300, wait=True)
    check(f"set_servo_angle({t}, wait=True) {name}", code == 0, f"code {code}, error/warning {arm.get_err_warn_code()[1]}")
code = arm.set_gripper_position(0, wait=True)
check("set_gripper_position(0, wait=True) on the can", code == 0, f"code {code}")
code, p = arm.get_gripper_position()
expected = 0.066 / 0.085 * 850
check("get_gripper_position on the can reports where the fingers stopped", code == 0 and abs(p - expected) <= 50, f"code {code}, position {p}, expected about {expected:.0f}")
code, (err, warn) = arm.get_err_warn_code()
check("no error after closing on the can", code == 0 and err == 0, f"code {code}, error {err}, warning {warn}")
check("set_gripper_position(850, wait=True) off the can", arm.set_gripper_position(850, wait=True) == 0)
code = arm.set_servo_angle(angle=above_can, speed=30, mvacc=300, wait=True)
check("set_servo_angle back above the can", code == 0, f"code {code}")
for t in moves["free"]:
    code = arm.set_servo_angle(angle=t, speed=60, mvacc=600, wait=True)
    check(f"set_servo_angle({t}, wait=True)", code == 0, f"code {code}")
    code, angles = arm.get_servo_angle()
    err = max(abs(a - b) for a, b in zip(angles[:6], t))
    check(f"get_servo_angle after {t}", code == 0 and err <= 0.5, f"code {code}, angles {angles}, error {err:.3f} deg")
# A move into the table: the controller stops the arm with C31 and the SDK reports it; motion
# works again after clean_error + motion_enable + set_state(0).
into_table = [0, 49.62, -48.8, 0, -0.81, 0]
code = arm.set_servo_angle(angle=into_table, speed=60, mvacc=600, wait=True)
check(f"set_servo_angle({into_table}, wait=True) into the table", code != 0, f"code {code}")
code, (err, warn) = arm.get_err_warn_code()
check("get_err_warn_code after the collision", code == 0 and err == 31, f"code {code}, error {err}, warning {warn}")
check("clean_error after C31", arm.clean_error() == 0)
check("motion_enable after C31", arm.motion_enable(enable=True) == 0)
check("set_state(0) after C31", arm.set_state(state=0) == 0)
# The SDK takes the error from the report stream; let a report without it arrive (UFACTORY's own
# examples sleep after set_state too).
time.sleep(1.0)
free = [0, -34, -57, 0, 92, 0]
code = arm.set_servo_angle(angle=free, speed=60, mvacc=600, wait=True)
check(f"set_servo_angle({free}, wait=True) after clearing", code == 0, f"code {code}, error/warning {arm.get_err_warn_code()[1]}, state {arm.get_state()[1]}, angles {arm.get_servo_angle()[1]}")
code, angles = arm.get_servo_angle()
err = max(abs(a - b) for a, b in zip(angles[:6], free))
check("a free move after clearing reaches its target within 0.5°", code == 0 and err <= 0.5, f"angles {angles}, error {err:.3f} deg")
code, pose = arm.get_position()
check("get_position", code == 0 and len(pose) == 6 and abs(pose[0]) < 1000, f"code {code}, pose {pose}")
code = arm.set_gripper_position(850, wait=True)
check("set_gripper_position(850, wait=True)", code == 0, f"code {code}")
code, p = arm.get_gripper_position()
check("get_gripper_position (open)", code == 0 and abs(p - 850) <= 10, f"code {code}, position {p}")
code = arm.set_gripper_position(0, wait=True)
check("set_gripper_position(0, wait=True)", code == 0, f"code {code}")
code, p = arm.get_gripper_position()
check("get_gripper_position (closed)", code == 0 and abs(p) <= 10, f"code {code}, position {p}")
arm.disconnect()
print(json.dumps({"ok": True, "steps": steps}))
