# ---- from here on the script is the same for every staged specimen ----
# Walls are Wall bodies (infinite planes, as the core's), dynamic = False, moved by
# NewtonIntegrator at the velocity the servo PyRunner sets. The PyRunner runs after
# InteractionLoop and before NewtonIntegrator: it reads the forces and positions of t_n and sets
# the speeds for the step to t_{n+1}, as the core's controller does. Stage end conditions are
# tested at output rows only (every EVERY iterations), where the core and the LIGGGHTS deck test
# them too.

# Materials, packing.csv and PLANES refer to each other by index, and materials carry no label:
# no name reaches a YADE object.
material_ids = []
for p in MATERIALS:
    mat = ViscElMat(kn=p['kn'], cn=p['cn'], ks=p['ks'], cs=p['cs'],
                    frictionAngle=p['frictionAngle'], density=real('1'))
    material_ids.append(O.materials.append(mat))

spheres = []
with open(PACKING) as fh:
    next(fh)
    for line in fh:
        c = line.strip().split(',')
        mat, r, m = int(c[0]), real(c[1]), real(c[2])
        x = Vector3(real(c[3]), real(c[4]), real(c[5]))
        b = utils.sphere(x, r, material=material_ids[mat])
        b.state.mass = m
        inertia = real('0.4') * m * r * r
        b.state.inertia = Vector3(inertia, inertia, inertia)
        b.state.vel = Vector3(real(c[6]), real(c[7]), real(c[8]))
        b.state.angVel = Vector3(real(c[9]), real(c[10]), real(c[11]))
        spheres.append(O.bodies.append(b))

planes = []
for name, mat, axis, sense, position in PLANES:
    planes.append(O.bodies.append(utils.wall(position, axis=axis, sense=sense,
                                             material=material_ids[mat])))
plane_axis = [p[2] for p in PLANES]
plane_sense = [p[3] for p in PLANES]

O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()]),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()],
        [Ip2_ViscElMat_ViscElMat_ViscElPhys()],
        [Law2_ScGeom_ViscElPhys_Basic()]),
    PyRunner(command='control()', iterPeriod=1, initRun=True),
    NewtonIntegrator(damping=0.0, gravity=GRAVITY),  # damping=0: YADE's default is 0.2
]
O.dt = DT

rows = []
state = {'stage': 0, 'start': 0, 'h0': None}
sphere_set = set(spheres)


def plane_force(k):
    # The core's plane force: the normal force on the spheres along the plane's normal, the
    # reaction of the force on the wall.
    return -O.forces.f(planes[k], sync=True)[plane_axis[k]] * plane_sense[k]


def position(k):
    return O.bodies[planes[k]].state.pos[plane_axis[k]]


def extent(a):
    lo, hi = WALLS[a]
    return position(hi) - position(lo)


def area(a):
    return extent((a + 1) % 3) * extent((a + 2) % 3)


def axis_of(k):
    for a in range(3):
        if k in WALLS[a]:
            return a


def stress(k):
    return plane_force(k) / area(axis_of(k))


def wall_contacts(k):
    return sum(1 for i in O.bodies[planes[k]].intrs()
               if i.isReal and i.geom.penetrationDepth > 0)


def measures():
    vel_sum = real('0')
    ek = real('0')
    er = real('0')
    half = DT / 2
    for bid in spheres:
        s = O.bodies[bid].state
        # Synchronous velocities v_n = v_{n-1/2} + a_n*dt/2 (the PyRunner sees v_{n-1/2}).
        v = s.vel + (O.forces.f(bid, sync=True) / s.mass + GRAVITY) * half
        w = s.angVel + O.forces.t(bid, sync=True) / s.inertia[0] * half
        vel_sum += v.norm()
        ek += s.mass * v.squaredNorm() / 2
        er += s.inertia[0] * w.squaredNorm() / 2
    pairs = 0
    for i in O.interactions:
        if i.isReal and i.id1 in sphere_set and i.id2 in sphere_set \
                and i.geom.penetrationDepth > 0:
            pairs += 1
    return vel_sum / len(spheres), 2.0 * pairs / len(spheres), ek, er


def stage_met(st, mean_speed):
    if st['tol'] is not None:
        for k, (kind, value) in st['controls'].items():
            if kind == 'stress' and abs(stress(k) - value) > st['tol'] * value:
                return False
    if st['speed'] is not None and not mean_speed < st['speed']:
        return False
    if st['strain'] is not None and not (state['h0'] - extent(2)) / state['h0'] >= st['strain']:
        return False
    return True


def begin():
    state['start'] = O.iter
    if state['stage'] < len(STAGES) and STAGES[state['stage']]['origin'] or state['h0'] is None:
        state['h0'] = extent(2)


def row(mean_speed, coordination, ek, er):
    s = [stress(k) for k in range(len(PLANES))]
    sig = [(s[WALLS[a][0]] + s[WALLS[a][1]]) / 2 for a in range(3)]
    e = [extent(a) for a in range(3)]
    volume = e[0] * e[1] * e[2]
    values = {
        'sigma_xx': sig[0], 'sigma_yy': sig[1], 'sigma_zz': sig[2],
        'stress_ratio': sig[2] / sig[0] if sig[0] != 0 else real('0'),
        'eps11': (state['h0'] - e[2]) / state['h0'],
        'box_x': e[0], 'box_y': e[1], 'box_z': e[2],
        'void_ratio': (volume - SOLID) / SOLID,
        'mean_speed': mean_speed, 'coordination': coordination,
        'stage': state['stage'], 'e_kin_trans': ek, 'e_kin_rot': er,
    }
    out = [O.iter * DT] + [plane_force(k) for k in range(len(PLANES))]
    out.extend(values[c] for c in SPECIMEN_COLUMNS)
    rows.append(out)


def control():
    n = O.iter
    if n % EVERY == 0 or n == NSTEPS:
        m = measures()
        while state['stage'] < len(STAGES):
            st = STAGES[state['stage']]
            if stage_met(st, m[0]) or n - state['start'] >= st['max_steps']:
                state['stage'] += 1
                begin()
            else:
                break
        row(*m)
        if state['stage'] >= len(STAGES) or n == NSTEPS:
            O.stopAtIter = n + 1
    controls = STAGES[state['stage']]['controls'] if state['stage'] < len(STAGES) else {}
    # Every step, so written lean (the servo was a third of the dense specimen's time): the
    # walls' bodies looked up once, their positions read once per step; the same arithmetic
    # as stress() and area(), in the same order.
    pos = [plane_bodies[k].state.pos[plane_axis[k]] for k in range(len(PLANES))]
    ext = [pos[hi] - pos[lo] for lo, hi in WALLS]
    for k in range(len(PLANES)):
        kind, value = controls.get(k, ('held', 0))
        if kind == 'velocity':
            v = value
        elif kind == 'stress':
            nc = max(sum(1 for i in plane_bodies[k].intrs()
                         if i.isReal and i.geom.penetrationDepth > 0), 1)
            a = plane_axis_of[k]
            area_k = ext[(a + 1) % 3] * ext[(a + 2) % 3]
            v = GAIN * (value - plane_force(k) / area_k) * area_k / (RESPONSE[k] * nc)
            v = min(max(v, -VMAX), VMAX)
        else:
            v = 0
        vel = Vector3(0, 0, 0)
        vel[plane_axis[k]] = v * plane_sense[k]
        plane_bodies[k].state.vel = vel


plane_bodies = [O.bodies[i] for i in planes]
plane_axis_of = [axis_of(k) for k in range(len(PLANES))]
begin()
O.run(NSTEPS + 1, True)   # stops early, at the output row where the last stage ends

with open(OUT + '.part', 'w') as fh:
    fh.write(','.join(COLUMNS) + '\n')
    for r in rows:
        fh.write(','.join(text(x) if not isinstance(x, int) else str(x) for x in r) + '\n')
import os
os.replace(OUT + '.part', OUT)
with open('version.txt', 'w') as fh:
    fh.write('%s %s\n' % (yade.config.version, 'double' if not HP else yade.config.highPrecisionName))
