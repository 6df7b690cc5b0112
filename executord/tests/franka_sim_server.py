"""Starts franka-sim's FrankaSimServer on 127.0.0.1 (never every interface), for the daemon's Franka tests.

usage: franka_sim_server.py PORT   (with FR3_MJCF set to the local model set-up wrote)
Runs until killed. The communication-constraints check is on, as on the real FCI.
"""
import sys

from franka_sim import FrankaSimServer


def main() -> None:
    port = int(sys.argv[1])
    server = FrankaSimServer(host="127.0.0.1", port=port, enable_gripper=False, enforce_comm_constraints=True)
    try:
        server.start()
    finally:
        server.stop()


if __name__ == "__main__":
    main()
