//! Planar articulated chains on a cart: a slider along x, then hinges about +y, each
//! link carrying a rigid body. This is the multibody model of every cart-pole here
//! (dm_control's cartpole, Gymnasium's InvertedPendulum and InvertedDoublePendulum),
//! integrated with classical RK4 as MuJoCo's `RK4` integrator does.
//!
//! Coordinates: `q = (x, theta_1, ..., theta_n)`, each theta relative to the previous
//! link, 0 meaning upright along +z. The equations of motion come from the Lagrangian in
//! absolute coordinates `u = (x, phi_1, ..., phi_n)`, `phi_i = theta_1 + ... + theta_i`:
//! `M_u(u) u'' + h_u(u, u') = Q_u`, with `M_u = sum m_i J_i^T J_i + I_i e_i e_i^T` and
//! `h_u = sum m_i J_i^T (dJ_i/dt u' - g)`, `J_i` the Jacobian of body i's centre of mass.
//! Since `u = T q` with a constant lower-triangular `T`, the joint-space system is
//! `T^T M_u T q'' = tau - T^T h_u`.
//!
//! The slider's range is MuJoCo's soft joint limit ([`SoftLimit`]): a unilateral
//! constraint whose force makes the slider's acceleration `d * a_ref + (1 - d) * a_free`,
//! with MuJoCo's reference acceleration, impedance `d` and regularisation, evaluated at
//! every RK4 stage as MuJoCo's constraint solver does. Hinge limits and contacts are not
//! modelled.

use nalgebra::{SMatrix, SVector};

/// One rigid body of the chain, in its own frame (x forward, z along the link).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Mass, kg.
    pub mass: f64,
    /// Moment of inertia about the centre of mass, around the world y axis, kg m^2.
    pub inertia: f64,
    /// Centre of mass `(x, z)` in the body frame.
    pub com: [f64; 2],
    /// Origin of the next body's frame (its hinge) `(x, z)` in this frame.
    pub next: [f64; 2],
}

/// MuJoCo's soft limit on the slider, `|x| <= range` (parameters as MuJoCo compiles them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SoftLimit {
    /// The joint range `[-range, range]`.
    pub range: f64,
    /// The joint's `margin`: the constraint acts within this distance of the bound.
    pub margin: f64,
    /// `solref[0]` after MuJoCo's safety floor of twice the timestep.
    pub timeconst: f64,
    /// `solref[1]`.
    pub dampratio: f64,
    /// `solimp`: `(d0, d_width, width, midpoint, power)`.
    pub solimp: [f64; 5],
    /// `dof_invweight0` of the slider, MuJoCo's approximation of its inverse inertia.
    pub invweight: f64,
}

impl SoftLimit {
    /// MuJoCo's impedance for a constraint violated by `depth` (>= 0).
    fn impedance(&self, depth: f64) -> f64 {
        let [d0, dwidth, width, mid, power] = self.solimp;
        let x = (depth / width).clamp(0.0, 1.0);
        let y = if x <= mid {
            x.powf(power) / mid.powf(power - 1.0)
        } else {
            1.0 - (1.0 - x).powf(power) / (1.0 - mid).powf(power - 1.0)
        };
        d0 + y * (dwidth - d0)
    }
}

/// A cart (body 0, moved by the slider) and `D - 1` hinged links.
#[derive(Clone, Debug, PartialEq)]
pub struct Chain<const D: usize> {
    /// Bodies; `bodies[0]` is the cart (only its mass and `next` matter).
    pub bodies: [Body; D],
    /// Viscous damping per joint (force or torque per unit velocity).
    pub damping: [f64; D],
    /// Gravity `(x, z)`, m/s^2.
    pub gravity: [f64; 2],
    /// The slider's soft limit, if its joint is limited.
    pub limit: Option<SoftLimit>,
}

/// Where MuJoCo's RK4 leaves its derived quantities: the last stage of a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stage<const D: usize> {
    /// Positions of the last stage, `q0 + dt * v3`.
    pub q: SVector<f64, D>,
    /// The slider limit's generalised force there (MuJoCo's `qfrc_constraint[0]`).
    pub constraint: f64,
}

/// `[q, qd]` as one vector, the state order of every chain plant.
pub fn state_of<const D: usize>(q: &SVector<f64, D>, qd: &SVector<f64, D>) -> Vec<f64> {
    q.iter().chain(qd.iter()).copied().collect()
}

/// Sets `q` and `qd` from `[q, qd]`; a state of the wrong length is ignored.
pub fn set_state_of<const D: usize>(
    q: &mut SVector<f64, D>,
    qd: &mut SVector<f64, D>,
    state: &[f64],
) {
    if state.len() == 2 * D {
        *q = SVector::from_column_slice(&state[..D]);
        *qd = SVector::from_column_slice(&state[D..]);
    }
}

/// `R(phi) v` given `(sin phi, cos phi)`: a vector of a link's frame in the world.
fn rotate((s, c): (f64, f64), v: [f64; 2]) -> [f64; 2] {
    [v[0] * c + v[1] * s, -v[0] * s + v[1] * c]
}

/// `dR(phi)/dphi v` given `(sin phi, cos phi)`.
fn rotate_d((s, c): (f64, f64), v: [f64; 2]) -> [f64; 2] {
    [-v[0] * s + v[1] * c, -v[0] * c - v[1] * s]
}

impl<const D: usize> Chain<D> {
    /// Absolute angles `phi_i` (index 0 unused).
    fn absolute(q: &SVector<f64, D>) -> [f64; D] {
        let mut phi = [0.0; D];
        let mut sum = 0.0;
        for i in 1..D {
            sum += q[i];
            phi[i] = sum;
        }
        phi
    }

    /// Joint accelerations for joint forces `tau` (generalised forces, damping excluded),
    /// and the slider limit's force.
    pub fn accel(
        &self,
        q: &SVector<f64, D>,
        qd: &SVector<f64, D>,
        tau: &SVector<f64, D>,
    ) -> (SVector<f64, D>, f64) {
        let trig = Self::absolute(q).map(f64::sin_cos);
        let phid = Self::absolute(qd);
        let mut m_u = SMatrix::<f64, D, D>::zeros();
        let mut h_u = SVector::<f64, D>::zeros();
        let g = self.gravity;
        // cart: moves with x only
        let cart = self.bodies[0].mass;
        m_u[(0, 0)] += cart;
        h_u[0] -= cart * g[0];
        for i in 1..D {
            let body = &self.bodies[i];
            // Jacobian columns (x, z) of this body's centre of mass, and dJ/dt u'.
            let mut jac = [[0.0; 2]; D];
            jac[0] = [1.0, 0.0];
            let mut bias = [0.0; 2];
            for k in 1..i {
                let p = self.bodies[k].next;
                jac[k] = rotate_d(trig[k], p);
                let r = rotate(trig[k], p);
                bias[0] -= r[0] * phid[k] * phid[k];
                bias[1] -= r[1] * phid[k] * phid[k];
            }
            jac[i] = rotate_d(trig[i], body.com);
            let r = rotate(trig[i], body.com);
            bias[0] -= r[0] * phid[i] * phid[i];
            bias[1] -= r[1] * phid[i] * phid[i];
            for a in 0..=i {
                for b in 0..=i {
                    m_u[(a, b)] += body.mass * (jac[a][0] * jac[b][0] + jac[a][1] * jac[b][1]);
                }
                h_u[a] += body.mass * (jac[a][0] * (bias[0] - g[0]) + jac[a][1] * (bias[1] - g[1]));
            }
            m_u[(i, i)] += body.inertia;
        }
        // joint space: T^T M_u T, T^T h_u, with T lower-triangular ones below the cart
        let mut t = SMatrix::<f64, D, D>::zeros();
        t[(0, 0)] = 1.0;
        for i in 1..D {
            for j in 1..=i {
                t[(i, j)] = 1.0;
            }
        }
        let m_q = t.transpose() * m_u * t;
        let rhs = tau - t.transpose() * h_u - SVector::from(self.damping).component_mul(qd);
        let Some(chol) = m_q.cholesky() else {
            return (SVector::zeros(), 0.0);
        };
        let free = chol.solve(&rhs);
        match self
            .limit
            .and_then(|l| self.limit_force(&l, q[0], qd[0], free[0], &chol))
        {
            Some((force, response)) => (free + response * force, force),
            None => (free, 0.0),
        }
    }

    /// The slider limit's generalised force and `M^-1 e_x`, when the limit is active.
    fn limit_force(
        &self,
        limit: &SoftLimit,
        x: f64,
        xd: f64,
        free_xdd: f64,
        chol: &nalgebra::Cholesky<f64, nalgebra::Const<D>>,
    ) -> Option<(f64, SVector<f64, D>)> {
        // distance to the nearer bound, and the direction that pushes away from it
        let (dist, side) = if x < 0.0 {
            (x + limit.range, 1.0)
        } else {
            (limit.range - x, -1.0)
        };
        if dist >= limit.margin {
            return None;
        }
        let depth = limit.margin - dist;
        let imp = limit.impedance(depth);
        let dmax = limit.solimp[1];
        let k = 1.0
            / (dmax * dmax * limit.timeconst * limit.timeconst * limit.dampratio * limit.dampratio);
        let b = 2.0 / (dmax * limit.timeconst);
        let aref = -b * (side * xd) - k * imp * (dist - limit.margin);
        let regularisation = (1.0 - imp) / imp * limit.invweight;
        let mut e = SVector::<f64, D>::zeros();
        e[0] = 1.0;
        let response = chol.solve(&e);
        let a = response[0]; // J M^-1 J^T
        let lambda = (aref - side * free_xdd) / (a + regularisation);
        (lambda > 0.0).then_some((side * lambda, response))
    }

    /// One classical RK4 step of length `dt` with `tau` held.
    ///
    /// Returns the last RK4 stage: MuJoCo leaves its kinematics (site positions) and
    /// constraint forces there, and Gymnasium reads them.
    pub fn rk4(
        &self,
        q: &mut SVector<f64, D>,
        qd: &mut SVector<f64, D>,
        tau: &SVector<f64, D>,
        dt: f64,
    ) -> Stage<D> {
        let (q0, v0) = (*q, *qd);
        let (a1, _) = self.accel(&q0, &v0, tau);
        let (q2, v2) = (q0 + v0 * (dt / 2.0), v0 + a1 * (dt / 2.0));
        let (a2, _) = self.accel(&q2, &v2, tau);
        let (q3, v3) = (q0 + v2 * (dt / 2.0), v0 + a2 * (dt / 2.0));
        let (a3, _) = self.accel(&q3, &v3, tau);
        let (q4, v4) = (q0 + v3 * dt, v0 + a3 * dt);
        let (a4, constraint) = self.accel(&q4, &v4, tau);
        *q = q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
        *qd = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        Stage { q: q4, constraint }
    }

    /// World position `(x, z)` of point `p` of body `i`'s frame.
    pub fn point(&self, q: &SVector<f64, D>, i: usize, p: [f64; 2]) -> [f64; 2] {
        let trig = Self::absolute(q).map(f64::sin_cos);
        let mut pos = [q[0], 0.0];
        for k in 1..=i.min(D - 1) {
            let prev = self.bodies[k - 1].next;
            let r = if k == 1 {
                prev
            } else {
                rotate(trig[k - 1], prev)
            };
            pos = [pos[0] + r[0], pos[1] + r[1]];
        }
        let r = rotate(trig[i.min(D - 1)], p);
        [pos[0] + r[0], pos[1] + r[1]]
    }
}
