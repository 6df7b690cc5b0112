"""Writes the FR3 MuJoCo model franka-sim runs offline (`FR3_MJCF`): the package's own models/fr3.urdf with its
meshes stripped (they are not in the wheel), converted by MuJoCo's MjSpec, each arm joint given armature and
damping (without them joint 7 spins up and trips the joint-velocity reflex).

usage: franka_fr3_mjcf.py OUT.xml   (run with the franka-sim venv's python)
"""
import re
import sys
from pathlib import Path

import franka_sim
import mujoco

ARMATURE = 0.1
DAMPING = 1.0


def main() -> int:
    out = Path(sys.argv[1])
    urdf = (Path(franka_sim.__file__).parent / "models" / "fr3.urdf").read_text()
    # Visual and collision elements only name meshes; the inertials carry the dynamics.
    stripped = re.sub(r"<(visual|collision)\b.*?</\1>", "", urdf, flags=re.S)
    spec = mujoco.MjSpec.from_string(stripped)
    n = 0
    for j in spec.joints:
        if re.fullmatch(r"(fr3_)?joint[1-7]", j.name):
            j.armature = ARMATURE
            j.damping = DAMPING
            n += 1
    if n != 7:
        print(f"expected 7 arm joints, found {n}", file=sys.stderr)
        return 1
    spec.compile()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text(spec.to_xml())
    tmp.rename(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
