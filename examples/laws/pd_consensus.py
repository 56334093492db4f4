"""`PdConsensus`: a short control law written in Python (an example, not a port of a Rust law).

The look-ahead point h = p + d (cos φ, sin φ) is steered to its slot on the scenario's path: its
velocity command is u = ḣ_s − kp e − kc Σ a_ij (e − e_j) (e = h − h_s; each neighbour's e_j from
its broadcast, unfaded by δ*), then (v, φ̇) = B̄_v⁻¹ u, ψ_d = atan(L φ̇ / v), and a damped velocity
loop (kd) gives the torques through the nominal model, saturated to ±tau_max.
    fleet run ch3-formation --set 'control.law="python:examples/laws/pd_consensus.py:PdConsensus"'
"""
import math

import fleet


class PdConsensus:
    diagnostics = ("e_along", "e_cross", "consensus")
    gains = {"kp": 1.0, "kc": 0.5, "kd": [4.0, 40.0], "k_psi": 20.0, "look_ahead": 0.2, "max_correction": 0.5}

    def __init__(self, ctx):
        self.ctx, self.model, self.g = ctx, ctx.model, ctx.gains

    def reset(self):
        pass

    def slot(self, t, offset):
        """The slot at `offset` at t: its look-ahead point h_s, ḣ_s, and its pose (x, y, heading)."""
        s, d = self.ctx.path(t), self.g["look_ahead"]
        c, sn, rate = math.cos(s.heading), math.sin(s.heading), s.heading_rate
        x, y = s.x + c * offset[0] - sn * offset[1], s.y + sn * offset[0] + c * offset[1]
        vx, vy = s.vx - rate * (y - s.y), s.vy + rate * (x - s.x)  # a rigid frame turning at `rate`
        th = math.atan2(vy, vx)
        h = (x + d * math.cos(th), y + d * math.sin(th))
        return h, (vx - d * rate * math.sin(th), vy + d * rate * math.cos(th)), (x, y, th)

    def step(self, inp):
        g, m, mdl, d = self.g, inp.meas, self.model, self.g["look_ahead"]
        (hx, hy), (ux, uy), ref = self.slot(inp.t, inp.offset)
        ex, ey = m.x + d * math.cos(m.phi) - hx, m.y + d * math.sin(m.phi) - hy
        cx = cy = 0.0
        for n in inp.neighbours:  # consensus: my error against theirs (their broadcast is one period old)
            s = n.state.unfaded(n.delta_mean)
            if n.weight == 0.0 or s.health <= 0.0:
                continue
            (jx, jy), _, _ = self.slot(inp.t - inp.dt, n.offset)
            cx += n.weight * (ex - (s.x + d * math.cos(s.phi) - jx))
            cy += n.weight * (ey - (s.y + d * math.sin(s.phi) - jy))
        fx, fy = g["kp"] * ex + g["kc"] * cx, g["kp"] * ey + g["kc"] * cy
        k = min(1.0, g["max_correction"] / max(math.sqrt(fx * fx + fy * fy), 1e-9))
        ux, uy = ux - k * fx, uy - k * fy
        c, sn = math.cos(m.phi), math.sin(m.phi)
        v_d, phidot_d = max(ux * c + uy * sn, 0.0), (uy * c - ux * sn) / d  # (v, φ̇) = B̄_v⁻¹ u
        psi_d = max(-mdl.psi_max, min(mdl.psi_max, math.atan2(mdl.l * phidot_d, max(v_d, 0.05))))
        w_d = g["k_psi"] * (psi_d - m.psi)
        a = (-g["kd"][0] * (m.v - v_d), -g["kd"][1] * (m.w - w_d))
        M, V, B = mdl.m_bar(m.psi), mdl.v_bar(m.psi, m.v, m.w), mdl.b_bar(m.psi)
        tau = [(M[i][0] * a[0] + M[i][1] * a[1] + V[i][0] * m.v + V[i][1] * m.w + (mdl.rolling * m.v, 0.0)[i]) / B[i][i]
               for i in (0, 1)]
        tau = [max(-lim, min(lim, x)) for x, lim in zip(tau, mdl.tau_max)]
        e_along = (m.x - ref[0]) * math.cos(ref[2]) + (m.y - ref[1]) * math.sin(ref[2])
        e_cross = (m.y - ref[1]) * math.cos(ref[2]) - (m.x - ref[0]) * math.sin(ref[2])
        return fleet.Output(tau, ref, diag=(e_along, e_cross, math.sqrt(cx * cx + cy * cy)))
