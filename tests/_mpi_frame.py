"""Run by tests/sim/test_mpi_ranks.py, on 1 or N MPI ranks: one frame of a restart, gathered.

``python _mpi_frame.py SCENE.json RESTART ANCHOR0 STEPS OUT.npz`` reads the restart into a
layer (:class:`grandata.sim.parallel.ParallelLayer` on several ranks), runs LAMMPS' set-up
and ``STEPS`` steps, and rank 0 writes the assembled frame and the layer's reductions.
"""
from __future__ import annotations

import json
import sys

import numpy as np


def main() -> None:
    from grandata.sim.parallel import layer_class, world
    from grandata.sim.scene import load_scene

    scene = load_scene(json.loads(open(sys.argv[1]).read()))
    restart, anchor0, steps, out = sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
    ranks = world()
    layer = layer_class().from_restart(scene, restart, anchor0=anchor0)
    layer.run(steps, setup_=True)
    layout = layer.slot_layout(omega=True)
    slot = layout.new_slot() if ranks.root else None
    if ranks.size > 1:
        layer._omega = True
    layer.snapshot_into(slot)
    red = {"ke": layer.kinetic_energy(), "pe": layer.elastic_energy(),
           "vmax": layer.max_speed(), "wall": layer.wall_position(), "nlocal": layer.nlocal,
           "ranks": ranks.size, "radius": layer.radius, "mass": layer.mass}
    i, j, fn, ft = layer.contacts()
    if ranks.root:
        fr = layer.assemble(slot.raw())
        order = np.lexsort((fr.contact_j, fr.contact_i))
        o2 = np.lexsort((j, i))
        np.savez(out, x=fr.x, y=fr.y, vx=fr.vx, vy=fr.vy, omega=fr.omega, wall_x=fr.wall_x,
                 wall_vx=fr.wall_vx, spring_x=fr.spring_x, step=fr.step,
                 ci=fr.contact_i[order], cj=fr.contact_j[order], fn=fr.fn[order],
                 ft=fr.ft[order], gi=i[o2], gj=j[o2], gfn=fn[o2],
                 ke=red["ke"], pe=red["pe"], vmax=red["vmax"], wall=np.asarray(red["wall"]),
                 nlocal=red["nlocal"], ranks=red["ranks"], radius=red["radius"],
                 mass=red["mass"])
    layer.close()


if __name__ == "__main__":
    main()
