# Plain YADE script of the `lattice` benchmark scene (cases/lattice.toml), written by hand.
#
# What it is: the script a YADE user writes for this scene, with nothing of crossdem's in it:
# no packing file, no recorder, no trace; it builds the lattice, runs the steps and prints one
# line at the end. Why: it is the baseline against which `crossdem bench lattice` measures the
# overhead of the harness's generated script (issue 15: a harness run should take at most 1.5x
# the whole-process time of this script, same steps, same machine).
#
# The physics is the generated script's (src/adapters/yade/, docs/engines.md): ViscElMat with
# Ip2_ViscElMat_ViscElMat_ViscElPhys and Law2_ScGeom_ViscElPhys_Basic, no dashpot (cn = cs = 0),
# incremental tangential spring capped at tan(frictionAngle)*f_n, a fixed Box as the floor
# (torque arm R - delta/2), NewtonIntegrator without its numerical damping. YADE combines a
# material's kn and ks in series for a pair, so a like pair of materials with kn = 2e8 and
# ks = 5e7 gives the scene's k_n = 1e8 N/m and k_s = 2.5e7 N/m. Two differences from the
# generated script, both too small to matter for a timing: the spheres start at rest at
# t = -dt/2 (the generated script starts them at v(-dt/2) = -a0*dt/2, so that v(0) = 0), and
# O.run(N) does N iterations where the generated script does N + 1 (its iteration 0 records
# t = 0), which counts against the generated script.
#
# Run it as crossdem does (YADE as a plain module, no `yade` launcher, which opens sockets):
#   OMP_NUM_THREADS=1 PYTHONPATH=/usr/lib/x86_64-linux-gnu/yade-double/py \
#     /usr/bin/python3.11 lattice.py STEPS
# STEPS defaults to 1000.

import math
import sys

from yade import *
from yade import utils

steps = int(sys.argv[1]) if len(sys.argv) > 1 else 1000

grain = O.materials.append(ViscElMat(kn=2e8, cn=0.0, ks=5e7, cs=0.0,
                                     frictionAngle=math.atan(0.75), density=2600.0))

# 15 x 15 x 30 simple-cubic lattice of touching spheres, d = 0.5 m, the first at the origin.
for i in range(15):
    for j in range(15):
        for k in range(30):
            O.bodies.append(utils.sphere((0.5 * i, 0.5 * j, 0.5 * k), 0.25, material=grain))

# The floor: the top face of a fixed box at z = -0.25, wider than the lattice.
floor = O.bodies.append(utils.box((3.5, 3.5, -0.25 - 5.0), (10.0, 10.0, 5.0), fixed=True,
                                  material=grain))

O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()]),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
        [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
        [Law2_ScGeom_ViscElPhys_Basic()]),
    NewtonIntegrator(damping=0.0, gravity=(0, 0, -9.81)),
]
O.dt = 2e-5

O.run(steps, True)

# One line at the end: the kinetic energy (translational and rotational, at YADE's half-step
# velocities) and the floor's normal force on the spheres (of the last force evaluation).
print('done: %d steps, t = %.6g s, kinetic energy %.10g J, floor force %.10g N'
      % (O.iter, O.time, utils.kineticEnergy(), -O.forces.f(floor)[2]))
