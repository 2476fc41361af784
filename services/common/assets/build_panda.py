"""Builds ``services/common/assets/panda/`` from the pybullet wheel's Franka Panda (Apache-2.0).

Run once (the output is committed): ``python -m services.common.assets.build_panda``.

1. Copies ``pybullet_data/franka_panda/panda.urdf`` with its LICENSE, dropping ``<visual>`` elements
   (planning and collision checking need only collision geometry; it keeps the repo small).
2. Re-exports every collision mesh with trimesh (merging duplicate vertices and dropping degenerate faces:
   mplib rejects a face with two vertices in the original ``link6.obj``) as binary STL, and points the URDF
   at those files with relative paths.
3. Lets mplib generate the SRDF (the list of link pairs that never collide, found by sampling; ~3 minutes
   on 2 cores) and keeps it as ``panda.srdf``.
"""

from __future__ import annotations

import re
import shutil
import sys
from pathlib import Path

import trimesh

OUT = Path(__file__).resolve().parent / "panda"


def main() -> None:
    import pybullet_data

    src = Path(pybullet_data.getDataPath()) / "franka_panda"
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "meshes").mkdir(exist_ok=True)
    shutil.copy(src / "LICENSE.txt", OUT / "LICENSE.txt")
    urdf = (src / "panda.urdf").read_text()
    urdf = re.sub(r"<visual>.*?</visual>", "", urdf, flags=re.S)
    for obj in sorted(set(re.findall(r"package://meshes/collision/(\w+)\.obj", urdf))):
        m = trimesh.load(src / "meshes" / "collision" / f"{obj}.obj", force="mesh", process=True)
        m.update_faces(m.nondegenerate_faces())
        m.remove_unreferenced_vertices()
        m.export(OUT / "meshes" / f"{obj}.stl")
        urdf = urdf.replace(f"package://meshes/collision/{obj}.obj", f"meshes/{obj}.stl")
    (OUT / "panda.urdf").write_text(urdf)
    if "--no-srdf" not in sys.argv:
        import mplib

        mplib.Planner(urdf=str(OUT / "panda.urdf"), move_group="panda_hand")  # writes panda_mplib.srdf
        generated = sorted(OUT.glob("*.srdf"))
        if generated and generated[0].name != "panda.srdf":
            generated[0].rename(OUT / "panda.srdf")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
