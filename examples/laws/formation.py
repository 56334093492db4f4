"""`Formation`: a port to Python of the Rust law `formation`.

The original is `agents/src/control/formation/mod.rs`: chapter 3's Stage 1 (consensus around
the virtual vehicle with collision avoidance, eq. 3.6-3.12) over a computed-torque velocity
loop on the reduced dynamics (eq. 3.5), with no fault tolerance. This file does the same
thing with the same 14 gains (same defaults and ranges), the same 22 diagnostics in the same
order and the same events, so a team running it moves like a team running the Rust law:

    fleet run ch3-formation --set 'control.law="python:examples/laws/formation.py:Formation"'

The floating-point operations come in the Rust's order, because the goal is the same
trajectories to the last bit, not just close ones. What nalgebra does is written out:
`norm()` is sqrt(x*x + y*y) (not math.hypot, which rounds differently), `dot` is
x1*x2 + y1*y2, `Rotation2::new(a) * v` is (c x - s y, s x + c y), and `signum`, `clamp`,
`f64::min` / `f64::max` (which ignore a NaN) and `round` (ties away from zero) behave as in
Rust. The nominal model's matrices M̄, V̄, B̄ come from the Rust model itself
(`ctx.model.m_bar` / `v_bar` / `b_bar`), and the virtual vehicle from the scenario's path
(`ctx.path(t)`).

One step, in order (the Rust module's doc argues each choice; docs/thesis-map.md too):

1. Virtual vehicle: a `virtual` leader is the path evaluated at t; a `car` leader's broadcast is
   extrapolated over its age. Hearing the leader sets the pinning weight b_i.
2. Slots: p_s = p_L + R(φ_L) l, v_s = ṗ_L + φ̇_L J R l, a_s = p̈_L − φ̇_L² R l, φ_s = atan2(v_s).
3. Controlled point (eq. 3.6): h = p + d (cos φ, sin φ); its target h_s = p_s + d (cos φ_s, sin φ_s).
4. Consensus (eq. 3.7): c = b_i p̃_i + Σ a_ij (p̃_i − p̃_j), p̃ = h − h_s (neighbours unfaded by δ*,
   eq. 4.11); u = ḣ_s − K_c c along / across the slot heading, capped.
5. Collision avoidance: Khatib's FIRAS repulsion inside the safety radius, capped, added to u.
6. Map to the car (eq. 3.12): (v_d, φ̇_d) = B̄_v⁻¹ u, ψ_d = atan(L φ̇_d v_d / (v_d² + ε²)),
   w_d = k_ψ (ψ_d − ψ).
7. Velocity loop: τ = B̄⁻¹(M̄ (ω̄̇_d − K_v e) + V̄ ω̄ − f), saturated to ±tau_max.
"""

import math
from decimal import Decimal

import fleet

LEADER = 0  # plant::bus::LEADER


# --- nalgebra and f64, operation for operation ------------------------------------------------


def _unit(a):
    """(cos a, sin a)."""
    return (math.cos(a), math.sin(a))


def _perp(v):
    """J v = (−y, x)."""
    return (-v[1], v[0])


def _rotate(a, v):
    """Rotation2::new(a) * v."""
    s, c = math.sin(a), math.cos(a)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1]


def _norm(v):
    return math.sqrt(v[0] * v[0] + v[1] * v[1])


def _signum(x):
    """f64::signum: ±1 by the sign bit (so −0 gives −1), NaN for NaN."""
    return x if x != x else math.copysign(1.0, x)


def _fmin(a, b):
    """f64::min: the other operand when one is NaN."""
    if a != a:
        return b
    return b if b < a else a


def _fmax(a, b):
    """f64::max: the other operand when one is NaN."""
    if a != a:
        return b
    return b if b > a else a


def _clamp(x, lo, hi):
    """f64::clamp (NaN stays NaN)."""
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    return x


def _round(x):
    """f64::round: half-way cases away from zero (Python's round goes to even)."""
    if not math.isfinite(x):
        return x
    r = math.copysign(float(math.trunc(x)), x)
    if abs(x - r) >= 0.5:
        r += math.copysign(1.0, x)
    return r


def _wrap_angle(a):
    """plant::scenario::path::wrap_angle: a wrapped into [−π, π]."""
    return a - 2.0 * math.pi * _round(a / (2.0 * math.pi))


def _heading_of(vel, acc):
    """plant::scenario::path::heading_of: θ = atan2(ẏ, ẋ), θ̇ = (ẋÿ − ẏẍ) / (ẋ² + ẏ²)."""
    v2 = vel[0] * vel[0] + vel[1] * vel[1]
    if v2 > 1e-18:
        return (math.atan2(vel[1], vel[0]), (vel[0] * acc[1] - vel[1] * acc[0]) / v2)
    return (math.atan2(acc[1], acc[0]), 0.0)


def _display(x):
    """A float as Rust's `{}` prints it: shortest digits, no exponent, no trailing `.0`."""
    if not math.isfinite(x):
        return {True: "inf", False: "-inf"}[x > 0] if x == x else "NaN"
    text = format(Decimal(repr(x)), "f")
    return text[:-2] if text.endswith(".0") else text


# --- the law's pieces -------------------------------------------------------------------------


class _Slot:
    """A slot of the formation: where a car should be, and where its look-ahead point should be."""

    __slots__ = ("pos", "acc", "heading", "h", "h_dot")

    def __init__(self, pos, acc, heading, h, h_dot):
        self.pos, self.acc, self.heading, self.h, self.h_dot = pos, acc, heading, h, h_dot


class _Frame:
    """The virtual vehicle as this car reconstructs it."""

    __slots__ = ("pos", "vel", "acc", "phi", "phi_rate")

    def __init__(self, pos, vel, acc, phi, phi_rate):
        self.pos, self.vel, self.acc, self.phi, self.phi_rate = pos, vel, acc, phi, phi_rate

    @staticmethod
    def from_broadcast(b, ahead):
        """Extrapolated by `ahead` s: position and velocity to second order with the broadcast
        acceleration, heading with its rate, the acceleration turned with the heading."""
        vel = (b.vel[0], b.vel[1])
        acc = (b.acc[0], b.acc[1])
        _, phi_rate = _heading_of(vel, acc)
        half = 0.5 * ahead * ahead
        return _Frame(
            (b.x + vel[0] * ahead + acc[0] * half, b.y + vel[1] * ahead + acc[1] * half),
            (vel[0] + acc[0] * ahead, vel[1] + acc[1] * ahead),
            _rotate(phi_rate * ahead, acc),
            b.phi + phi_rate * ahead,
            phi_rate,
        )

    @staticmethod
    def from_path(ctx, t):
        s = ctx.path(t)
        return _Frame((s.x, s.y), (s.vx, s.vy), (s.ax, s.ay), s.heading, s.heading_rate)

    def slot(self, offset, d):
        """The slot at `offset` (leader frame) and its look-ahead target."""
        rate = self.phi_rate
        r = _rotate(self.phi, offset)
        jr = (-r[1], r[0])
        pos = (self.pos[0] + r[0], self.pos[1] + r[1])
        vel = (self.vel[0] + jr[0] * rate, self.vel[1] + jr[1] * rate)
        rate2 = rate * rate
        acc = (self.acc[0] - r[0] * rate2, self.acc[1] - r[1] * rate2)
        if _norm(vel) > 1e-3:
            heading, heading_rate = _heading_of(vel, acc)
        else:
            heading, heading_rate = self.phi, rate
        t = _unit(heading)
        n = _perp(t)
        turn = d * heading_rate
        return _Slot(
            pos,
            acc,
            heading,
            (pos[0] + t[0] * d, pos[1] + t[1] * d),
            (vel[0] + n[0] * turn, vel[1] + n[1] * turn),
        )


def computed_torque(model, m, accel):
    """agents::control::consensus::computed_torque: τ = B̄⁻¹(M̄ a + V̄ ω̄ − f), f = (−rolling·v, 0),
    on the nominal model (B̄ is diagonal)."""
    mb = model.m_bar(m.psi)
    vb = model.v_bar(m.psi, m.v, m.w)
    bb = model.b_bar(m.psi)
    f = (-model.rolling * m.v, 0.0)
    force = (
        (mb[0][0] * accel[0] + mb[0][1] * accel[1]) + (vb[0][0] * m.v + vb[0][1] * m.w) - f[0],
        (mb[1][0] * accel[0] + mb[1][1] * accel[1]) + (vb[1][0] * m.v + vb[1][1] * m.w) - f[1],
    )
    return (force[0] / bb[0][0], force[1] / bb[1][1])


def saturate(raw, tau_max):
    """agents::control::consensus::saturate: raw clamped to ±tau_max, and 1 (drive) +
    2 (steering) for the saturated channels."""
    tau = (_clamp(raw[0], -tau_max[0], tau_max[0]), _clamp(raw[1], -tau_max[1], tau_max[1]))
    return tau, float(int(tau[0] != raw[0]) + 2 * int(tau[1] != raw[1]))


# Each gain's range, as `Gains::read` checks it: (low, low open, high, high open).
_POSITIVE = (0.0, True, math.inf, True)
_NON_NEGATIVE = (0.0, False, math.inf, True)
_FINITE = (-math.inf, True, math.inf, True)
_RANGES = {
    "k_c": _POSITIVE,
    "k_o": _NON_NEGATIVE,
    "safety_radius": _NON_NEGATIVE,
    "avoid_max": _NON_NEGATIVE,
    "look_ahead": _POSITIVE,
    "max_correction": _POSITIVE,
    "accel_fraction": (0.0, True, 1.0, False),
    "v_min": _FINITE,
    "v_max": _FINITE,
    "speed_eps": _POSITIVE,
    "k_psi": _POSITIVE,
    "k_v": _POSITIVE,
    "max_age": _NON_NEGATIVE,
}


def _checked(key, value):
    """A gain as floats, or ValueError naming `control.gains.<key>`."""
    values = value if isinstance(value, (list, tuple)) else [value]
    lo, lo_open, hi, hi_open = _RANGES[key]
    out = []
    for x in values:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ValueError(f"control.gains.{key}: expected a number, got {x!r}")
        x = float(x)
        inside = math.isfinite(x) and (x > lo if lo_open else x >= lo) and (x < hi if hi_open else x <= hi)
        if not inside:
            raise ValueError(f"control.gains.{key}: out of range, got {x}")
        out.append(x)
    return out if isinstance(value, (list, tuple)) else out[0]


class Formation:
    """Chapter 3 Stage 1 formation control over a computed-torque velocity loop (the Rust
    `formation`, step for step)."""

    diagnostics = (
        "err_along",  # rear axle − slot, along the slot heading, m
        "err_cross",  # … across (left positive), m
        "err_heading",  # φ − φ_s, rad
        "cons_along",  # consensus error c, along, m
        "cons_cross",  # c, across, m
        "u_x",  # commanded velocity of the look-ahead point, world x, m/s
        "u_y",  # … world y, m/s
        "avoid_x",  # collision-avoidance part of u, world x, m/s
        "avoid_y",  # … world y, m/s
        "v_d",  # desired speed, m/s
        "phidot_d",  # desired yaw rate, rad/s
        "psi_d",  # desired steering angle, rad
        "w_d",  # desired steering rate, rad/s
        "vdot_d",  # feed-forward v̇_d, m/s²
        "e_v",  # v − v_d, m/s
        "e_w",  # w − w_d, rad/s
        "tau_drive",  # τ₁ before saturation, N·m
        "tau_steer",  # τ₂ before saturation, N·m
        "saturated",  # 1 drive saturated + 2 steering saturated
        "min_distance",  # distance to the nearest car heard, m (−1: none)
        "n_consensus",  # vehicles in the consensus sum, leader included
        "leader_age",  # age of the leader broadcast heard, s (−1: not heard)
    )

    gains = {
        "k_c": [2.0, 2.0],  # K_c of eq. 3.7 (along, across the slot heading), 1/s
        "k_o": [0.5, 0.5],  # K_o of eq. 3.10, repulsion gain (world x, y), 1/s
        "safety_radius": 0.6,  # ρ: repulsion between cars closer than this, m
        "avoid_max": 1.5,  # cap on the repulsive velocity, m/s
        "look_ahead": 0.2,  # d, the controlled point ahead of the rear axle, m
        "max_correction": 0.5,  # cap on each part of K_c c, m/s
        "accel_fraction": 0.5,  # along-track cap √(2 a_b |c| / W), a_b = this · tau_max₁ / m
        "v_min": 0.0,  # bounds of v_d, m/s
        "v_max": 3.0,
        "speed_eps": 0.05,  # ε of ψ_d = atan(L φ̇_d v_d / (v_d² + ε²)), m/s
        "k_psi": 20.0,  # k_ψ of w_d = k_ψ (ψ_d − ψ), 1/s
        "k_v": [4.0, 40.0],  # K_v of the velocity loop (v, w), 1/s
        "predict": True,  # extrapolate every broadcast over its age
        "max_age": 0.5,  # broadcasts older than this are ignored, s
    }

    def __init__(self, ctx):
        g = ctx.gains
        for key in _RANGES:
            setattr(self, key, _checked(key, g[key]))
        if not isinstance(g["predict"], bool):
            raise ValueError(f"control.gains.predict: expected true or false, got {g['predict']!r}")
        self.predict = g["predict"]
        if self.v_min >= self.v_max:
            raise ValueError(f"control.gains.v_min: need v_min < v_max, got {self.v_min} and {self.v_max}")
        self.ctx = ctx
        self.me = ctx.vehicle
        self.model = ctx.model  # the nominal car the law assumes (`scenario.vehicle`)
        self.virtual_leader = ctx.leader_kind == "virtual"
        self.reset()

    def reset(self):
        self.heard = {}  # sender → tick time t at which its latest broadcast was fresh
        self.avoiding = False  # a car is inside the safety radius (edge-triggers the events)

    def _age(self, n, t, dt):
        """Age of n's latest broadcast at tick t (s), None if never heard or too old."""
        if n.fresh:
            self.heard[n.id] = t
        last = self.heard.get(n.id)
        if last is None:
            return None
        age = t - last + dt
        return age if age <= _fmax(self.max_age, dt) + 1e-9 else None

    def step(self, inp):
        m = inp.meas
        t, dt = inp.t, inp.dt
        d = self.look_ahead
        model = self.model
        l = model.l
        predict = self.predict

        # 1. The virtual vehicle.
        leader, age = inp.leader, None
        if leader is not None:
            age = self._age(leader, t, dt)
        if age is not None and self.virtual_leader:
            # A virtual leader is a known function of time: evaluate it at t.
            frame, b_i, leader_age = _Frame.from_path(self.ctx, t), leader.weight, age
        elif age is not None:
            frame = _Frame.from_broadcast(leader.state, age if predict else 0.0)
            b_i, leader_age = leader.weight, age
        else:
            frame = _Frame.from_path(self.ctx, t)
            b_i, leader_age = (1.0 if self.me == LEADER else 0.0), -1.0

        # 2-3. My slot, my look-ahead point (eq. 3.6).
        slot = frame.slot(inp.offset, d)
        p = (m.x, m.y)
        t_car = _unit(m.phi)
        e_me = ((p[0] + t_car[0] * d) - slot.h[0], (p[1] + t_car[1] * d) - slot.h[1])

        # 4-5. Consensus (eq. 3.7) and collision avoidance over what I hear.
        cons = (e_me[0] * b_i, e_me[1] * b_i)
        n_cons = int(b_i != 0.0)
        weight = b_i
        avoid = (0.0, 0.0)
        nearest = None  # (distance, id)
        rho = self.safety_radius
        k_o = self.k_o
        for n in inp.neighbours:
            age = self._age(n, t, dt)
            if age is None:
                continue
            # p_j* = (δ_ji / δ*) p_j, ω̄_j* = (δ_ji / δ*) ω̄_j (eq. 4.11).
            s = n.state.unfaded(n.delta_mean)
            a = age if predict else 0.0
            u_j = _unit(s.phi)
            run = s.v * a
            p_j = (s.x + u_j[0] * run, s.y + u_j[1] * run)
            phi_j = s.phi + s.v * math.tan(s.psi) / l * a
            rel = (p[0] - p_j[0], p[1] - p_j[1])
            dist = _norm(rel)
            if nearest is None or dist < nearest[0]:
                nearest = (dist, n.id)
            if dist < rho and dist > 1e-6:
                # FIRAS: K_o ρ (ρ/d_ij − 1)(ρ/d_ij)² along p_i − p_j.
                q = rho / dist
                mag = rho * (q - 1.0) * q * q
                direction = (rel[0] / dist, rel[1] / dist)
                avoid = (
                    avoid[0] + k_o[0] * direction[0] * mag,
                    avoid[1] + k_o[1] * direction[1] * mag,
                )
            # An excluded car (health 0) no longer holds a slot: avoid it, don't agree with it.
            if n.weight != 0.0 and s.health > 0.0:
                slot_j = frame.slot(n.offset, d)
                u_phi = _unit(phi_j)
                e_j = (
                    (p_j[0] + u_phi[0] * d) - slot_j.h[0],
                    (p_j[1] + u_phi[1] * d) - slot_j.h[1],
                )
                cons = (
                    cons[0] + (e_me[0] - e_j[0]) * n.weight,
                    cons[1] + (e_me[1] - e_j[1]) * n.weight,
                )
                n_cons += 1
                weight += n.weight
        if _norm(avoid) > self.avoid_max:
            k = self.avoid_max / _norm(avoid)
            avoid = (avoid[0] * k, avoid[1] * k)

        # Consensus correction in the slot frame, the along-track part brakeable.
        t_s = _unit(slot.heading)
        n_s = _perp(t_s)
        c_along, c_cross = _dot(cons, t_s), _dot(cons, n_s)
        a_b = self.accel_fraction * model.tau_max[0] / model.m
        cap = self.max_correction
        brakeable = math.sqrt(2.0 * a_b * abs(c_along) / _fmax(weight, 1.0))
        fb_along = _signum(c_along) * _fmin(_fmin(self.k_c[0] * abs(c_along), brakeable), cap)
        fb_cross = _clamp(self.k_c[1] * c_cross, -cap, cap)
        u = (
            slot.h_dot[0] - t_s[0] * fb_along - n_s[0] * fb_cross + avoid[0],
            slot.h_dot[1] - t_s[1] * fb_along - n_s[1] * fb_cross + avoid[1],
        )

        # 6. (v_d, φ̇_d) = B̄_v⁻¹ u (eq. 3.12), then the steering angle and its loop.
        v_d = _clamp(_dot(u, t_car), self.v_min, self.v_max)
        phidot_d = _dot(u, _perp(t_car)) / d
        eps = self.speed_eps
        psi_max = model.psi_max
        psi_d = _clamp(math.atan(l * phidot_d * v_d / (v_d * v_d + eps * eps)), -psi_max, psi_max)
        w_d = self.k_psi * (psi_d - m.psi)

        # 7. Computed-torque velocity loop on the nominal model (eq. 3.26, 3.29 with K_v e).
        vdot_d = _dot(slot.acc, t_s)
        e = (m.v - v_d, m.w - w_d)
        accel = (vdot_d - self.k_v[0] * e[0], -self.k_v[1] * e[1])
        raw = computed_torque(model, m, accel)
        tau, saturated = saturate(raw, model.tau_max)

        # Edge-triggered, with 5 % hysteresis so that noise at the boundary does not chatter.
        events = []
        release = 1.05 * rho if self.avoiding else rho
        close = nearest if nearest is not None and nearest[0] < release else None
        if close is not None and not self.avoiding:
            self.avoiding = True
            x, who = close
            events.append(
                fleet.Event(
                    f"collision avoidance active: vehicle {who} at {x:.2f} m (safety radius {_display(rho)} m)",
                    kind="warning",
                    level="warning",
                    value=x,
                )
            )
        elif close is None and self.avoiding:
            self.avoiding = False
            events.append(
                fleet.Event(
                    "collision avoidance released",
                    kind="warning",
                    level="info",
                    value=-1.0 if nearest is None else nearest[0],
                )
            )

        err = (p[0] - slot.pos[0], p[1] - slot.pos[1])
        diag = (
            _dot(err, t_s),
            _dot(err, n_s),
            _wrap_angle(m.phi - slot.heading),
            c_along,
            c_cross,
            u[0],
            u[1],
            avoid[0],
            avoid[1],
            v_d,
            phidot_d,
            psi_d,
            w_d,
            vdot_d,
            e[0],
            e[1],
            raw[0],
            raw[1],
            saturated,
            -1.0 if nearest is None else nearest[0],
            float(n_cons),
            leader_age,
        )
        return fleet.Output(
            tau,
            (slot.pos[0], slot.pos[1], slot.heading),
            motors_on=True,
            health=1.0,
            fault_estimate=(0.0, 0.0),
            slot=-1 if self.me == LEADER else self.me - 1,
            diag=diag,
            events=events,
        )
