"""Compiled kernels of the plant's force evaluation (numba, cached): plain float64 arrays in, preallocated arrays out.

One call per force evaluation (`evaluate`: body kinematics -> media -> contact -> joint torques -> generalized
forces and joint-space added mass, everything of docs/models.md (3.2) but the rigid-body algorithms, which stay in
pinocchio) and one per physics substep (`drive_substep`: servos, roles, motors, unit loads and, near the ground,
the contact frames). The formulas are those of the numpy reference implementations, which remain the public
API: `sitl.dynamics.RigidBodyDynamics.kinematics`, `sitl.media` (water, air), `sitl.contact.GroundContact`,
`sitl.drives` (servo, motor lag, units, joint motors); tests/unit/sitl/test_kernels.py holds the two to rounding.
Every loop is scalar code over the 7 bodies or 6 units; no allocation in the hot path but the small locals.

Packed constant arrays (built once by the plant, `sitl.plant.Plant`):
- geometry (7, 12) per body: clearance, half extent, centre of buoyancy (3), axis (3), length, radius, fixed
  extent, smooth (1.0 / 0.0) (`WaterMedium`, `HydroBodies`);
- damping (3, 7, 6): water linear, water quadratic, air quadratic (hydro frames);
- contact_params (11,): stiffness, damping, μ_x, μ_l, f_r, ε_lat, ε_slip, ε_foot, τ_max / r_w, r_w, clearance;
- joint_params (3, 6): viscous friction, q_min, q_max (rad); joint_gains (2,): end-stop k, c (`JointMotors`);
- drive_params (6,): the `DrivesDescription` coefficients shared by the units, in the order of `DRIVE_PARAMS`;
- unit_params (6, 6): the per-unit coefficients (`sitl.drives.unit.UnitCoefficients.packed`), rows in the order
  of `UNIT_PARAMS`, column i = unit i;
- switches (int64, 6): buoyancy, damping, added mass, contact, joint limits, joint friction (1 = on).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from autopilot.vehicle._kernels import chain_placements

# the DrivesDescription fields packed into drive_params, in this order
DRIVE_PARAMS = ("rotor_drag_coefficient", "rotor_max_speed_rad_s", "water_max_speed_rad_s", "wheel_max_speed_rad_s",
                "wheel_radius_m", "bevel_inclination_rad")
# the UnitCoefficients rows of unit_params, in this order
UNIT_PARAMS = ("rotor_thrust_coefficient", "water_thrust_coefficient", "rotor_moment_constant_m",
               "water_moment_constant_m", "servo_rate_rad_s", "motor_time_constant_s")
TRANSITION, ROTOR, WHEEL, THRUSTER = 0, 1, 2, 3  # DriveRole values (checked in sitl.plant)


@numba.njit(cache=True)
def _interp(x: float, xs: np.ndarray, zs: np.ndarray) -> float:
    """np.interp(x, xs, zs) for one float, with numpy's arithmetic."""
    n = len(xs)
    if not x >= xs[0]:
        return zs[0] if x == x else x
    if x >= xs[n - 1]:
        return zs[n - 1]
    j = np.searchsorted(xs, x, side="right") - 1
    if xs[j] == x:
        return zs[j]
    return (zs[j + 1] - zs[j]) / (xs[j + 1] - xs[j]) * (x - xs[j]) + zs[j]


@numba.njit(cache=True)
def _wrap(angle: float) -> float:
    """autopilot.vehicle.angles.wrap_angle: to [-π, π) (rad)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True)
def _kinematics(q, v, placement_rot, placement_pos, rot, pos, twist, jac, bias):
    """Poses (world), LOCAL Jacobians, twists and bias accelerations J̇ζ of the free-flyer + RZ chain
    (sitl.dynamics.RigidBodyDynamics.kinematics): joint k > 0 at placement (R_k, p_k) in its parent, turned by
    Rz(q_k)."""
    nb, nv = rot.shape[0], len(v)
    local = np.empty((nb, 3, 3))  # parent -> body rotation of each joint
    chain_placements(q, placement_rot, placement_pos, rot, pos, local)
    jac[:] = 0.0
    r = np.empty((3, 3))
    p = np.empty(3)
    for j in range(nb):
        for k in range(j + 1):  # motion transform body k -> body j: R = R_jᵀ R_k, p = R_jᵀ (p_k - p_j)
            for i in range(3):
                for m in range(3):
                    r[i, m] = rot[j, 0, i] * rot[k, 0, m] + rot[j, 1, i] * rot[k, 1, m] + rot[j, 2, i] * rot[k, 2, m]
                p[i] = rot[j, 0, i] * (pos[k, 0] - pos[j, 0]) + rot[j, 1, i] * (pos[k, 1] - pos[j, 1]) \
                    + rot[j, 2, i] * (pos[k, 2] - pos[j, 2])
            first, last = (0, 3) if k == 0 else (2, 3)  # the free flyer: all six columns; RZ: its z column
            for m in range(first, last):
                col = 3 + m if k == 0 else 5 + k
                jac[j, 0, col] = p[1] * r[2, m] - p[2] * r[1, m]  # S(p) R
                jac[j, 1, col] = p[2] * r[0, m] - p[0] * r[2, m]
                jac[j, 2, col] = p[0] * r[1, m] - p[1] * r[0, m]
                jac[j, 3, col], jac[j, 4, col], jac[j, 5, col] = r[0, m], r[1, m], r[2, m]
                if k == 0:
                    jac[j, 0, m], jac[j, 1, m], jac[j, 2, m] = r[0, m], r[1, m], r[2, m]
        for i in range(6):
            acc = 0.0
            for c in range(min(nv, 6 + j)):
                acc += jac[j, i, c] * v[c]
            twist[j, i] = acc
    bias[0, :] = 0.0  # free flyer: constant motion subspace
    for k in range(1, nb):  # a_k = X_{k<-k-1} a_{k-1} + v_k x (e_6 q̇_k)
        lr, lp, a = local[k], placement_pos[k - 1], bias[k - 1]
        ux = a[0] - (lp[1] * a[5] - lp[2] * a[4])
        uy = a[1] - (lp[2] * a[3] - lp[0] * a[5])
        uz = a[2] - (lp[0] * a[4] - lp[1] * a[3])
        qd = v[5 + k]
        for i in range(3):
            bias[k, i] = lr[0, i] * ux + lr[1, i] * uy + lr[2, i] * uz
            bias[k, 3 + i] = lr[0, i] * a[3] + lr[1, i] * a[4] + lr[2, i] * a[5]
        bias[k, 0] += twist[k, 1] * qd
        bias[k, 1] -= twist[k, 0] * qd
        bias[k, 3] += twist[k, 4] * qd
        bias[k, 4] -= twist[k, 3] * qd


@numba.njit(cache=True)
def _submersion(rot, pos, geometry, surface_z, submerged):
    """Submerged fractions (7,) into `submerged` (sitl.media.water.WaterMedium.submersion); returns 0 dry,
    1 partly wet, 2 every body clear below the surface (fully submerged)."""
    nb = len(submerged)
    above, below = 0, 0
    for k in range(nb):
        height = surface_z - pos[k, 2]
        clearance = geometry[k, 0]
        if height <= clearance:
            above += 1
        if height >= -clearance:
            below += 1
    if above == 0:
        submerged[:] = 0.0
        return 0
    if below == 0:
        submerged[:] = 1.0
        return 2
    wet = 0
    for k in range(nb):
        g = geometry[k]
        depth = rot[k, 2, 0] * g[2] + rot[k, 2, 1] * g[3] + rot[k, 2, 2] * g[4] - (surface_z - pos[k, 2])
        if depth > -g[1]:
            wet += 1
        if g[10] > 0.0:
            extent = g[10]
        else:
            az = abs(rot[k, 2, 0] * g[5] + rot[k, 2, 1] * g[6] + rot[k, 2, 2] * g[7])
            extent = g[8] * az + 2.0 * g[9] * math.sqrt(min(max(1.0 - az * az, 0.0), 1.0))
        s = min(max(0.5 + depth / extent, 0.0), 1.0)
        submerged[k] = s * s * (3.0 - 2.0 * s) if g[11] != 0.0 else s
    if wet == 0:
        submerged[:] = 0.0
        return 0
    return 1


@numba.njit(cache=True)
def _damping(to_hydro, linear, quadratic, nu, out, scale):
    """out += scale · T_kᵀ D(ν_h) ν_h, ν_h = T_k ν (one body; autopilot.vehicle.hydrodynamics.damping_wrenches)."""
    d = np.empty(6)
    for i in range(6):
        nh = 0.0
        for m in range(6):
            nh += to_hydro[i, m] * nu[m]
        d[i] = (linear[i] + quadratic[i] * abs(nh)) * nh
    for i in range(6):
        acc = 0.0
        for m in range(6):
            acc += to_hydro[m, i] * d[m]
        out[i] += scale * acc


@numba.njit(cache=True)
def _fluid(rot, twist, bias, submerged, state, to_hydro, added_mass, damping, full_buoyancy, current, wind,
           switches, wrenches):
    """Water and air wrenches (7, 6) on the bodies (LOCAL frames; sitl.media.Media.loads) for the submersion
    `state` of `_submersion`."""
    nb = len(submerged)
    wrenches[:] = 0.0
    nu, resist, a, p, inertial, no_linear = np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6), \
        np.zeros(6)
    moving = current[0] != 0.0 or current[1] != 0.0 or current[2] != 0.0
    windy = wind[0] != 0.0 or wind[1] != 0.0 or wind[2] != 0.0
    for k in range(nb):
        f = submerged[k]
        r = rot[k]
        if state != 0 and f != 0.0:  # water, docs/models.md §4, (3.2)
            resist[:] = 0.0
            c_x = current[0] * r[0, 0] + current[1] * r[1, 0] + current[2] * r[2, 0]  # R_kᵀ v_c
            c_y = current[0] * r[0, 1] + current[1] * r[1, 1] + current[2] * r[2, 1]
            c_z = current[0] * r[0, 2] + current[1] * r[1, 2] + current[2] * r[2, 2]
            for i in range(6):
                nu[i] = twist[k, i]
            if moving:
                nu[0] -= c_x
                nu[1] -= c_y
                nu[2] -= c_z
            if switches[1]:
                _damping(to_hydro[k], damping[0, k], damping[1, k], nu, resist, 1.0)
            if switches[2]:
                ma = added_mass[k]
                a[:] = bias[k]
                if moving:  # a + [w x R_kᵀ v_c; 0]
                    a[0] += twist[k, 4] * c_z - twist[k, 5] * c_y
                    a[1] += twist[k, 5] * c_x - twist[k, 3] * c_z
                    a[2] += twist[k, 3] * c_y - twist[k, 4] * c_x
                for i in range(6):
                    acc, mom = 0.0, 0.0
                    for m in range(6):
                        acc += ma[i, m] * a[m]
                        mom += ma[i, m] * nu[m]
                    inertial[i], p[i] = acc, mom
                # M_A a + C_A(ν_r) ν_r, C_A(ν_r) ν_r = ν_r ×* (M_A ν_r) = [w x p_lin; v x p_lin + w x p_ang]
                inertial[0] += nu[4] * p[2] - nu[5] * p[1]
                inertial[1] += nu[5] * p[0] - nu[3] * p[2]
                inertial[2] += nu[3] * p[1] - nu[4] * p[0]
                inertial[3] += nu[1] * p[2] - nu[2] * p[1] + nu[4] * p[5] - nu[5] * p[4]
                inertial[4] += nu[2] * p[0] - nu[0] * p[2] + nu[5] * p[3] - nu[3] * p[5]
                inertial[5] += nu[0] * p[1] - nu[1] * p[0] + nu[3] * p[4] - nu[4] * p[3]
                for i in range(6):
                    resist[i] += inertial[i]
            if switches[0]:  # f ρ g ∇ at the centre of buoyancy (its lowering is along the force's line)
                for i in range(6):
                    b = full_buoyancy[k, i, 0] * r[2, 0] + full_buoyancy[k, i, 1] * r[2, 1] \
                        + full_buoyancy[k, i, 2] * r[2, 2]
                    wrenches[k, i] = b * f
            for i in range(6):
                wrenches[k, i] -= f * resist[i]
        if state != 2 and f < 1.0 and switches[1]:  # air drag of the dry share
            for i in range(6):
                nu[i] = twist[k, i]
            if windy:
                nu[0] -= wind[0] * r[0, 0] + wind[1] * r[1, 0] + wind[2] * r[2, 0]
                nu[1] -= wind[0] * r[0, 1] + wind[1] * r[1, 1] + wind[2] * r[2, 1]
                nu[2] -= wind[0] * r[0, 2] + wind[1] * r[1, 2] + wind[2] * r[2, 2]
            _damping(to_hydro[k], no_linear, damping[2, k], nu, wrenches[k], f - 1.0)


@numba.njit(cache=True)
def _contact(rot, base_pos, twist_body, wheel_speed, unit_positions, params, force_map, cos_slope, wheel,
             twist_map, wrench_map, xs, zs, out):
    """Contact wrench on the base (sitl.contact.GroundContact.evaluate) into out = [wrench (6); normal forces (6);
    wheel torques (6)]; returns the contact mask."""
    stiffness, damping, mu_x, mu_l, f_r = params[0], params[1], params[2], params[3], params[4]
    eps_lat, eps_slip, eps_foot, traction, r_w = params[5], params[6], params[7], params[8], params[9]
    out[:] = 0.0
    pen, hub, body = np.empty(6), np.empty(3), np.empty(3)
    any_pen = False
    for i in range(6):
        for m in range(3):
            hub[m] = unit_positions[i, 0] * rot[m, 0] + unit_positions[i, 1] * rot[m, 1] \
                + unit_positions[i, 2] * rot[m, 2] + base_pos[m]
        pen[i] = hub[2] + r_w - _interp(hub[0], xs, zs)
        any_pen = any_pen or pen[i] > 0.0
    if not any_pen:
        return 0
    world = np.empty(21)  # [v_hub,i; r_w w] in the world frame
    for row in range(7):
        for m in range(3):
            acc = 0.0
            for c in range(6):
                acc += twist_map[3 * row + m, c] * twist_body[c]
            body[m] = acc
        for m in range(3):
            world[3 * row + m] = rot[m, 0] * body[0] + rot[m, 1] * body[1] + rot[m, 2] * body[2]
    local = np.empty(24)
    for i in range(24):
        acc = 0.0
        for c in range(21):
            acc += force_map[i, c] * world[c]
        local[i] = acc
    forces = np.zeros(24)
    mask = 0
    for i in range(6):
        if not pen[i] > 0.0:
            continue
        v_n, v_r, v_l, v_roll = local[3 * i], local[3 * i + 1], local[3 * i + 2], local[18 + i]
        n_force = stiffness * pen[i] * cos_slope[i] - damping * v_n  # docs/drives.md (4.1)
        if not n_force > 0.0:
            continue
        out[6 + i], forces[3 * i] = n_force, n_force
        mask |= 1 << i
        if wheel[i]:  # docs/drives.md (4.2)
            forces[3 * i + 2] = -(mu_l * n_force * math.tanh(v_l / eps_lat))
            f_long = -min(mu_x * n_force, traction) * math.tanh((v_roll - wheel_speed[i] * r_w) / eps_slip)
            forces[18 + i] = f_long - f_r * n_force * math.tanh(v_roll / eps_lat)
            out[12 + i] = r_w * f_long
        else:  # foot, docs/drives.md (4.3)
            speed_t = math.sqrt(v_r * v_r + v_l * v_l)
            foot = mu_x * n_force * math.tanh(speed_t / eps_foot) / max(speed_t, 1e-12)
            forces[3 * i + 1], forces[3 * i + 2] = -foot * v_r, -foot * v_l
    frd, wv = np.empty(21), np.empty(3)
    for row in range(7):
        for m in range(3):
            acc = 0.0
            for i in range(24):
                acc += forces[i] * force_map[i, 3 * row + m]
            wv[m] = acc
        for m in range(3):
            frd[3 * row + m] = wv[0] * rot[0, m] + wv[1] * rot[1, m] + wv[2] * rot[2, m]
    for i in range(6):
        acc = 0.0
        for c in range(21):
            acc += wrench_map[i, c] * frd[c]
        out[i] = acc
    return mask


@numba.njit(cache=True)
def evaluate(q, v, unit_wrench, frames_on, wheel_speed, joint_applied, surface_z, current, wind, placement_rot,
             placement_pos, geometry, to_hydro, added_mass, damping, full_buoyancy, switches, unit_positions,
             contact_params, force_map, cos_slope, wheel, twist_map, wrench_map, xs, zs, joint_params, joint_gains, rot,
             pos, twist, jac, bias, submerged, wrenches, contact_out, tau, joint_mass):
    """One force evaluation at (q, v) but the rigid-body algorithms: body kinematics, media, contact (when
    `frames_on`, with the wheel speeds), joint torques (applied N m), for the water surface z and current, wind
    (NED); the constants and output buffers follow, as the plant keeps them. Fills `tau` = τ + Σ_j J_jᵀ w_j (nv,)
    and, with added mass, `joint_mass` = Σ_j J_jᵀ (f_j M_A,j) J_j (nv, nv, both triangles). Returns
    state | mask << 2 | added << 8: state the submersion (0 dry, 1 partly wet, 2 fully submerged), mask the
    contact bits, added 1 when `joint_mass` is filled."""
    nb, nv = rot.shape[0], len(v)
    _kinematics(q, v, placement_rot, placement_pos, rot, pos, twist, jac, bias)
    state = _submersion(rot, pos, geometry, surface_z, submerged)
    _fluid(rot, twist, bias, submerged, state, to_hydro, added_mass, damping, full_buoyancy, current, wind, switches,
           wrenches)
    mask = 0
    if frames_on and switches[3]:
        mask = _contact(rot[0], pos[0], twist[0], wheel_speed, unit_positions, contact_params, force_map, cos_slope,
                        wheel, twist_map, wrench_map, xs, zs, contact_out)
    else:
        contact_out[:] = 0.0
    for i in range(6):  # base: drive units + contact
        tau[i] = unit_wrench[i] + contact_out[i] if mask else unit_wrench[i]
    limits_on = False
    for i in range(nv - 6):
        if not joint_params[1, i] <= q[7 + i] <= joint_params[2, i]:
            limits_on = switches[4] != 0
    for i in range(nv - 6):  # joints: applied - F_v q̇ (docs/models.md (3.1)) - end stop beyond a limit
        t = joint_applied[i] - joint_params[0, i] * v[6 + i] if switches[5] else joint_applied[i]
        if limits_on:
            over = max(q[7 + i] - joint_params[2, i], 0.0) + min(q[7 + i] - joint_params[1, i], 0.0)
            if over != 0.0:
                t -= joint_gains[0] * over + joint_gains[1] * v[6 + i]
        tau[6 + i] = t
    for c in range(nv):  # Σ_j J_jᵀ w_j
        acc = 0.0
        for k in range(nb):
            for i in range(6):
                acc += wrenches[k, i] * jac[k, i, c]
        tau[c] += acc
    added = False
    for k in range(nb):
        added = added or (submerged[k] != 0.0 and switches[2] != 0)
    if added:
        mj = np.empty((6, nv))
        joint_mass[:] = 0.0
        for k in range(nb):
            f = submerged[k]
            if f == 0.0:
                continue
            ncol = min(nv, 6 + k)
            for i in range(6):
                for c in range(ncol):
                    acc = 0.0
                    for m in range(6):
                        acc += (f * added_mass[k, i, m]) * jac[k, m, c]
                    mj[i, c] = acc
            for r in range(ncol):
                for c in range(r, ncol):
                    acc = 0.0
                    for i in range(6):
                        acc += jac[k, i, r] * mj[i, c]
                    joint_mass[r, c] += acc
        for r in range(nv):
            for c in range(r):
                joint_mass[r, c] = joint_mass[c, r]
    return state | mask << 2 | int(added) << 8


@numba.njit(cache=True)
def _ground_gap(rot, base_pos, unit_positions, r_w, xs, zs, hubs):
    """Hub positions (world) into `hubs` (6, 3); returns the smallest height of a contact point above the
    ground (m)."""
    gap = np.inf
    for i in range(len(hubs)):
        for m in range(3):
            hubs[i, m] = unit_positions[i, 0] * rot[m, 0] + unit_positions[i, 1] * rot[m, 1] \
                + unit_positions[i, 2] * rot[m, 2] + base_pos[m]
        g = _interp(hubs[i, 0], xs, zs) - hubs[i, 2] - r_w
        if not g >= gap:
            gap = g
    return gap


@numba.njit(cache=True)
def contact_frames(rot, base_pos, unit_axes, roles, unit_positions, contact_params, xs, zs, slopes, force_map,
                   cos_slope, wheel):
    """Contact frames of the units (sitl.contact.GroundContact.frames, ContactFrames.force_map) into
    `force_map` (24, 21), `cos_slope` (6,), `wheel` (6,); returns False (buffers untouched) when every contact
    point is more than the clearance above the ground. `unit_axes` None: only that test."""
    hubs = np.empty((len(roles), 3))
    if not _ground_gap(rot, base_pos, unit_positions, contact_params[9], xs, zs, hubs) <= contact_params[10]:
        return False
    if unit_axes is None:
        return True
    force_map[:] = 0.0
    for i in range(len(roles)):
        s = slopes[np.searchsorted(xs, hubs[i, 0], side="right")]
        inv = 1.0 / math.sqrt(1.0 + s * s)
        n_x, n_z = s * inv, -inv  # n = [s, 0, -1] / sqrt(1 + s²)
        a_x, a_y, a_z = unit_axes[i, 0], unit_axes[i, 1], unit_axes[i, 2]
        if roles[i] == WHEEL:  # body x without its component along the unit axis
            b_x, b_y, b_z = 1.0 - a_x * a_x, -a_x * a_y, -a_x * a_z
            f_x = rot[0, 0] * b_x + rot[0, 1] * b_y + rot[0, 2] * b_z
            f_y = rot[1, 0] * b_x + rot[1, 1] * b_y + rot[1, 2] * b_z
            f_z = rot[2, 0] * b_x + rot[2, 1] * b_y + rot[2, 2] * b_z
        else:
            f_x, f_y, f_z = rot[0, 0], rot[1, 0], rot[2, 0]
        along = f_x * n_x + f_z * n_z
        f_x, f_z = f_x - along * n_x, f_z - along * n_z  # onto the ground plane
        norm = math.sqrt(f_x * f_x + f_y * f_y + f_z * f_z)
        if norm > 1e-6:
            f_x, f_y, f_z = f_x / norm, f_y / norm, f_z / norm
        else:  # nose down
            f_x, f_y, f_z = 1.0, 0.0, 0.0
        axes = (n_x, 0.0, n_z, f_x, f_y, f_z, -n_z * f_y, n_z * f_x - n_x * f_z, n_x * f_y)
        for k in range(3):  # [diag(axes_i), e_z x axes rows; diag(e_roll,i), 0]
            row = 3 * i + k
            for m in range(3):
                force_map[row, 3 * i + m] = axes[3 * k + m]
            force_map[row, 18] = -axes[3 * k + 1]
            force_map[row, 19] = axes[3 * k]
        for m in range(3):
            force_map[18 + i, 3 * i + m] = axes[3 + m]
        cos_slope[i] = inv
        wheel[i] = roles[i] == WHEEL
    return True


@numba.njit(cache=True)
def drive_substep(q, v, v_dot, t, dt, wind, beta, beta_cmd, motor_cmd, speed, role, unit_sub, thrust, wrench,
                  unit_axes, unit_positions, spin, azimuth_trig, drive_params, unit_params, role_tolerances,
                  unit_extent, surface_z, want_frames, contact_params, xs, zs, slopes, force_map, cos_slope, wheel):
    """One physics step of the drives at time `t` (s) after the period start (q, v), the base twist and the hubs
    predicted to first order with the mean acceleration `v_dot` (t = 0: the state itself; sitl.plant.Plant):
    unit submersion, servos (sitl.drives.servo), roles, setpoints and limits (sitl.drives.unit.DriveUnits.targets),
    motor lag (sitl.drives.motor), unit axes and loads (DriveUnits.loads), in place into the state and output
    arrays (beta, speed, role, unit_sub, thrust, wrench (6,), unit_axes (6, 3)). `wind` is NED (m/s).
    With `want_frames`, then the contact frames at (q, the new axes and roles) as `contact_frames`, whose
    result it returns (False otherwise)."""
    rotor_drag, rotor_max, water_max, wheel_max = drive_params[0], drive_params[1], drive_params[2], drive_params[3]
    x, y, z, w = q[3], q[4], q[5], q[6]  # base rotation, as _kinematics
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz, tyy, tyz, tzz = tx * x, ty * x, tz * x, ty * y, tz * y, tz * z
    rot = np.array([[1.0 - (tyy + tzz), txy - twz, txz + twy], [txy + twz, 1.0 - (txx + tzz), tyz - twx],
                    [txz - twy, tyz + twx, 1.0 - (txx + tyy)]])
    tw = np.empty(6)
    for i in range(6):
        tw[i] = v[i] + t * v_dot[i] if t != 0.0 else v[i]
    air = np.empty(3)  # wind in the body, Rᵀ v_wind, and its rate -w x Rᵀ v_wind
    for m in range(3):
        air[m] = rot[0, m] * wind[0] + rot[1, m] * wind[1] + rot[2, m] * wind[2]
    if t != 0.0:
        ax, ay, az = air[0], air[1], air[2]
        air[0] -= t * (v[4] * az - v[5] * ay)
        air[1] -= t * (v[5] * ax - v[3] * az)
        air[2] -= t * (v[3] * ay - v[4] * ax)
    n = len(beta)
    for i in range(n):  # submersion of the units (smoothstep over their extent; WaterMedium.point_submersion)
        r = unit_positions[i]
        hz = rot[2, 0] * r[0] + rot[2, 1] * r[1] + rot[2, 2] * r[2] + q[2]
        if t != 0.0:  # + t R (v + w x r)
            hv = v[2] + (v[3] * r[1] - v[4] * r[0])
            hx = v[0] + (v[4] * r[2] - v[5] * r[1])
            hy = v[1] + (v[5] * r[0] - v[3] * r[2])
            hz += t * (rot[2, 0] * hx + rot[2, 1] * hy + rot[2, 2] * hv)
        s = min(max(0.5 + (hz - surface_z) / unit_extent, 0.0), 1.0)
        unit_sub[i] = s * s * (3.0 - 2.0 * s)
    settled = True
    for i in range(n):
        settled = settled and beta[i] == beta_cmd[i]
    if not settled:  # rate-limited servo, the shortest way round
        for i in range(n):
            max_step = unit_params[4, i] * dt
            beta[i] = _wrap(beta[i] + min(max(_wrap(beta_cmd[i] - beta[i]), -max_step), max_step))
    cg, sg = math.cos(drive_params[5]), math.sin(drive_params[5])
    forces = np.zeros(21)
    for i in range(n):
        sub, u = unit_sub[i], motor_cmd[i]
        if abs(_wrap(beta_cmd[i] - beta[i])) > role_tolerances[0]:
            role[i] = TRANSITION
        elif sub > role_tolerances[2]:
            role[i] = THRUSTER
        else:
            role[i] = WHEEL if abs(_wrap(beta[i] - math.pi)) < role_tolerances[1] else ROTOR
        if role[i] == ROTOR:
            setpoint = min(max(u, 0.0), 1.0) * rotor_max
        elif role[i] == THRUSTER:
            setpoint = u * water_max
        else:
            setpoint = u * wheel_max if role[i] == WHEEL else 0.0
        limit = wheel_max if role[i] == WHEEL else (1.0 - sub) * rotor_max + sub * water_max
        low = -limit
        target = min(max(setpoint, low), limit)
        decay = math.exp(-dt / unit_params[5, i])
        omega = min(max(target + (speed[i] - target) * decay, low), limit)
        speed[i] = omega
        cb, sb = math.cos(beta[i]), math.sin(beta[i])  # unit axis, docs/drives.md §1 (DriveUnits.axes_frd)
        lx, ly, lz = (1.0 - cb) * cg * sg, -sb * sg, cb + (1.0 - cb) * cg * cg
        ca, sa = azimuth_trig[0, i], azimuth_trig[1, i]
        a_x, a_y, a_z = ca * lx - sa * ly, sa * lx + ca * ly, -lz
        unit_axes[i, 0], unit_axes[i, 1], unit_axes[i, 2] = a_x, a_y, a_z
        thrust[i] = 0.0
        if role[i] == WHEEL:
            continue
        dry = 1.0 - sub
        w2 = omega * abs(omega)
        k_air, k_water = unit_params[0, i], unit_params[1, i]
        th = (dry * k_air + sub * k_water) * w2  # thrust and drag torque, docs/drives.md (3.1)
        qm = (dry * k_air * unit_params[2, i] + sub * k_water * unit_params[3, i]) * w2
        thrust[i] = th
        f_x, f_y, f_z = a_x * th, a_y * th, a_z * th
        drag = rotor_drag * dry * abs(omega)
        if drag:  # RotorS rotor drag on the airspeed perpendicular to the axis, docs/drives.md (3.3)
            r_x, r_y, r_z = unit_positions[i, 0], unit_positions[i, 1], unit_positions[i, 2]
            h_x = tw[0] + (tw[4] * r_z - tw[5] * r_y) - air[0]  # v + w x r - v_air
            h_y = tw[1] + (tw[5] * r_x - tw[3] * r_z) - air[1]
            h_z = tw[2] + (tw[3] * r_y - tw[4] * r_x) - air[2]
            along = h_x * a_x + h_y * a_y + h_z * a_z
            f_x -= drag * (h_x - along * a_x)
            f_y -= drag * (h_y - along * a_y)
            f_z -= drag * (h_z - along * a_z)
        forces[3 * i], forces[3 * i + 1], forces[3 * i + 2] = f_x, f_y, f_z
        sq = spin[i] * qm  # reaction torque s_i Q_i a_i, docs/drives.md (1.2)
        forces[18] += sq * a_x
        forces[19] += sq * a_y
        forces[20] += sq * a_z
    wrench[0], wrench[1], wrench[2] = 0.0, 0.0, 0.0  # [Σ f_i; Σ r_i x f_i + m] (sitl.drives.unit.wrench_map)
    wrench[3], wrench[4], wrench[5] = forces[18], forces[19], forces[20]
    for i in range(n):
        f_x, f_y, f_z = forces[3 * i], forces[3 * i + 1], forces[3 * i + 2]
        r_x, r_y, r_z = unit_positions[i, 0], unit_positions[i, 1], unit_positions[i, 2]
        wrench[0] += f_x
        wrench[1] += f_y
        wrench[2] += f_z
        wrench[3] += r_y * f_z - r_z * f_y
        wrench[4] += r_z * f_x - r_x * f_z
        wrench[5] += r_x * f_y - r_y * f_x
    if not want_frames:
        return False
    return contact_frames(rot, q[:3], unit_axes, role, unit_positions, contact_params, xs, zs, slopes, force_map,
                          cos_slope, wheel)


@numba.njit(cache=True)
def solve_spd(mass, added_joint_mass, tau_total, bias_forces, out):
    """ζ̇ = (M + M_A)⁻¹ (τ_total − bias) into `out` by Cholesky (reads the upper triangles of `mass`, crba's, and
    of `added_joint_mass`; sitl.dynamics.RigidBodyDynamics.acceleration); returns False, `out` undefined, when
    M + M_A is not positive definite (LAPACK dposv's info != 0)."""
    n = len(out)
    u = np.empty((n, n))  # M + M_A = Uᵀ U, U upper triangular
    for j in range(n):
        s = mass[j, j] + added_joint_mass[j, j]
        for k in range(j):
            s -= u[k, j] * u[k, j]
        if not s > 0.0:
            return False
        u[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = mass[j, i] + added_joint_mass[j, i]
            for k in range(j):
                s -= u[k, j] * u[k, i]
            u[j, i] = s / u[j, j]
    for i in range(n):  # Uᵀ y = rhs
        s = tau_total[i] - bias_forces[i]
        for k in range(i):
            s -= u[k, i] * out[k]
        out[i] = s / u[i, i]
    for i in range(n - 1, -1, -1):  # U x = y
        s = out[i]
        for k in range(i + 1, n):
            s -= u[i, k] * out[k]
        out[i] = s / u[i, i]
    return True
