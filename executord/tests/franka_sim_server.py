"""Starts franka-sim's FrankaSimServer on 127.0.0.1 (never every interface), for the daemon's Franka tests.

usage: franka_sim_server.py PORT [OBJECT_WIDTH_M]   (with FR3_MJCF set to the local model set-up wrote)
With OBJECT_WIDTH_M, the Franka Hand's gripper server runs too (franka-sim's kinematic hand, on 127.0.0.1,
its fixed port 1338), holding a virtual object that wide between the fingers.
Runs until killed. The communication-constraints check is on, as on the real FCI.
"""
import sys

from franka_sim import FrankaSimServer


def main() -> None:
    port = int(sys.argv[1])
    width = float(sys.argv[2]) if len(sys.argv) > 2 else None
    server = FrankaSimServer(host="127.0.0.1", port=port, enable_gripper=width is not None,
                             gripper_object_width=width, enforce_comm_constraints=True)
    try:
        server.start()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
