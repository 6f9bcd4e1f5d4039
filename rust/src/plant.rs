//! The simulated TRUE robot (the plant) of the simulation study: the reduced dynamics of spec section 1
//! with the plant's own parameters, and a wheel-slip variant. It shares nothing with [`crate::model`]
//! on purpose: the controller must not know the plant's parameters.
//!
//! State of one robot, `[X, Y, θ, u, w, ω, φ_R, φ_L, ω_R, ω_L]`: position of the axle midpoint P,
//! heading, forward and lateral velocity of P in the body frame, yaw rate, wheel angles and wheel spin
//! rates. Point C (the controlled point) is P + a (cos θ, sin θ).
//!
//! Two traction models:
//! - **rolling** (`traction = None`): no slip; `w = 0` and `r ω_{R,L} = u ± L ω` hold exactly. With wheel
//!   inertia J = 0 this is exactly spec section 1: `m u̇ − m d ω² = (τ_R+τ_L)/r − F_v`,
//!   `I ω̇ + m d ω u = L (τ_R−τ_L)/r − F_ω`. With J > 0 the wheels' spin adds 2J/r² to m and 2JL²/r² to I.
//! - **slip** (`traction = Some(..)`): the wheels are free bodies (spin inertia J > 0) coupled to the
//!   ground by friction-limited contact forces: one longitudinal force per wheel, limited to μ N_wheel,
//!   and one lateral force at the axle, limited to μ_R N_R + μ_L N_L. Each contact sticks (Karnopp
//!   model: its slip velocity is held at zero by the force that the constraint needs) while that force is
//!   within its limit, and slides with kinetic friction μ N against its slip velocity otherwise. With μ
//!   high every contact sticks, and the motion is the rolling model's exactly (same J).
//!
//! The actuator ([`Actuator`]) sits between the command and the wheel: an ideal one (contract v1) applies
//! each call's torques, clipped at ±torque_limit, over that call; contract v2's applies the command of the
//! previous call (one period of computation and link delay) through a first-order lag (H-bridge and
//! motor current), then clips. The lag is solved exactly for the command it is given, and its output is
//! evaluated at every RK4 stage time, so the wheels feel the torque rise inside the period rather than a
//! zero-order-held staircase (a 2 ms lag against a 1 ms period is far from a hold).
//!
//! Integration: classical RK4 in fixed substeps over each call to [`Plant::step`]; with the ideal actuator
//! the torques are held (zero-order hold) over the call.

use nalgebra::{Matrix3, Vector3};

use crate::bounds::{self, Bound};
use crate::error::ParameterError;
use crate::fastmath;

mod params;
mod rolling;
pub use params::{Actuator, FrictionPatch, PlantParams, Traction, CONTRACT_V2_WHEEL_INERTIA};
use rolling::RollingModel;

/// Number of state variables of one robot.
pub const STATE_LEN: usize = 10;

pub type State = [f64; STATE_LEN];

/// Constant matrices of the slip model, precomputed once per parameter set.
#[derive(Debug, Clone, Copy)]
struct SlipModel {
    /// Rows of the contact Jacobian A (slip velocities s = A z, z = [u, w, ω, ω_R, ω_L]).
    contact: [[f64; 5]; 3],
    /// M⁻¹ of the generalised mass matrix (body block 3×3, wheel block diag(J, J)).
    mass_inverse: [[f64; 5]; 5],
    /// A M⁻¹ Aᵀ, the contacts' inverse effective mass.
    delassus: Matrix3<f64>,
}

impl SlipModel {
    fn new(p: &PlantParams) -> Self {
        let (m, i, d, r, l, j) = (
            p.mass,
            p.inertia,
            p.com_offset,
            p.wheel_radius,
            p.half_track,
            p.wheel_inertia,
        );
        let contact = [
            [1.0, 0.0, l, -r, 0.0],
            [1.0, 0.0, -l, 0.0, -r],
            [0.0, 1.0, 0.0, 0.0, 0.0],
        ];
        // [[m, m d], [m d, I]] inverse for the (w, ω) block; det = m (I − m d²) > 0 by validation.
        let det = m * i - m * m * d * d;
        let mut mass_inverse = [[0.0; 5]; 5];
        mass_inverse[0][0] = 1.0 / m;
        mass_inverse[1][1] = i / det;
        mass_inverse[1][2] = -m * d / det;
        mass_inverse[2][1] = -m * d / det;
        mass_inverse[2][2] = m / det;
        mass_inverse[3][3] = 1.0 / j;
        mass_inverse[4][4] = 1.0 / j;
        let mut delassus = Matrix3::zeros();
        for a in 0..3 {
            for b in 0..3 {
                let mut sum = 0.0;
                for k in 0..5 {
                    for n in 0..5 {
                        sum += contact[a][k] * mass_inverse[k][n] * contact[b][n];
                    }
                }
                delassus[(a, b)] = sum;
            }
        }
        Self {
            contact,
            mass_inverse,
            delassus,
        }
    }

    fn apply_inverse(&self, f: &[f64; 5]) -> [f64; 5] {
        let mut out = [0.0; 5];
        for (k, row) in self.mass_inverse.iter().enumerate() {
            out[k] = row.iter().zip(f).map(|(a, b)| a * b).sum();
        }
        out
    }
}

/// N robots with one parameter set, stepped together.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    slip: Option<SlipModel>,
    /// The rolling model's fast path (`None` with the slip model).
    rolling: Option<RollingModel>,
    states: Vec<State>,
    /// Forward acceleration of P in the body frame (u̇ − ω w) at the end of the last step, m/s².
    forward_acceleration: Vec<f64>,
    /// Which contacts slid at the end of the last step: [right, left, lateral] (all false when rolling).
    sliding: Vec<[bool; 3]>,
    /// Which contacts slid at any substep start of the last step or at its end.
    slid_in_step: Vec<[bool; 3]>,
    /// Commands not yet acting, `delay` calls deep, robot-major rows of the ring (see [`Actuator`]).
    queue: Vec<[f64; 2]>,
    /// The ring's slot that the next call reads and refills.
    queue_slot: usize,
    /// The lag's output (the torque the drive is producing now, before saturation), per robot.
    drive: Vec<[f64; 2]>,
    time: f64,
    /// The last step's starting point, to undo a step whose result is not finite.
    saved: Saved,
}

impl Plant {
    /// N robots at rest with point C at `poses_c[i]` = [x_C, y_C, θ].
    pub fn new(params: PlantParams, poses_c: &[[f64; 3]]) -> Result<Self, ParameterError> {
        params.validate()?;
        if poses_c.is_empty() {
            return Err(ParameterError::new("poses", "need at least one robot"));
        }
        bounds::check_rows("poses", poses_c, &bounds::POSE)?;
        let a = params.offset;
        let states = poses_c
            .iter()
            .map(|q| {
                let mut s = [0.0; STATE_LEN];
                s[0] = q[0] - a * q[2].cos();
                s[1] = q[1] - a * q[2].sin();
                s[2] = q[2];
                s
            })
            .collect::<Vec<_>>();
        let n = states.len();
        let slip = params.traction.map(|_| SlipModel::new(&params));
        let rolling = params.traction.is_none().then(|| RollingModel::new(&params));
        Ok(Self {
            params,
            slip,
            rolling,
            states,
            forward_acceleration: vec![0.0; n],
            sliding: vec![[false; 3]; n],
            slid_in_step: vec![[false; 3]; n],
            queue: vec![[0.0; 2]; n * params.actuator.delay],
            queue_slot: 0,
            drive: vec![[0.0; 2]; n],
            time: 0.0,
            saved: Saved::default(),
        })
    }

    /// The same robots (states, time) with other parameters, the rolling and the slip model alike, and a
    /// drive at rest (no command queued, zero torque): what turning a contract's floor and actuator on
    /// before a run takes.
    pub fn rebuilt(&self, params: PlantParams) -> Result<Self, ParameterError> {
        let mut plant = Self::new(params, &vec![[0.0; 3]; self.len()])?;
        plant.states.copy_from_slice(&self.states);
        plant.time = self.time;
        Ok(plant)
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    /// Changes the parameters mid-run (e.g. a load put on the robot): velocities are kept.
    pub fn set_params(&mut self, params: PlantParams) -> Result<(), ParameterError> {
        params.validate()?;
        if params.traction.is_some() != self.params.traction.is_some() {
            return Err(ParameterError::new(
                "traction",
                "cannot switch between the rolling and the slip model mid-run",
            ));
        }
        if params.actuator.delay != self.params.actuator.delay {
            return Err(ParameterError::new(
                "actuator_delay",
                "cannot change mid-run (commands are queued)",
            ));
        }
        self.slip = params.traction.map(|_| SlipModel::new(&params));
        self.rolling = params.traction.is_none().then(|| RollingModel::new(&params));
        self.params = params;
        Ok(())
    }

    pub fn states(&self) -> &[State] {
        &self.states
    }

    pub fn set_states(&mut self, states: &[State]) -> Result<(), ParameterError> {
        if states.len() != self.states.len() {
            return Err(ParameterError::new(
                "states",
                format!("has {} rows, the plant has {} robots", states.len(), self.states.len()),
            ));
        }
        bounds::check_rows("states", states, &STATE_BOUNDS)?;
        self.states.copy_from_slice(states);
        Ok(())
    }

    pub fn forward_acceleration(&self) -> &[f64] {
        &self.forward_acceleration
    }

    pub fn sliding(&self) -> &[[bool; 3]] {
        &self.sliding
    }

    /// Which contacts [right, left, lateral] slid at any RK4 substep start of the last step or at its end
    /// (every 0.1 ms at contract v1's substep): what a period's slip count needs, where [`Plant::sliding`]
    /// samples only the end.
    pub fn slid_in_step(&self) -> &[[bool; 3]] {
        &self.slid_in_step
    }

    /// The drive's lag output per robot (torque before saturation), N·m; the last command when the
    /// actuator is ideal.
    pub fn drive(&self) -> &[[f64; 2]] {
        &self.drive
    }

    /// Pose of point C of robot i.
    pub fn pose_c(&self, i: usize) -> [f64; 3] {
        let s = &self.states[i];
        point_c(s, self.params.offset, s[2].sin(), s[2].cos())
    }

    /// Poses of point C of every robot into `out` (one row per robot). The heading's sine and cosine come
    /// from [`fastmath::sin_cos`], so that the loop vectorises: within 1.5 ulp of [`Plant::pose_c`].
    pub fn poses_c(&self, out: &mut [[f64; 3]]) {
        let a = self.params.offset;
        for (s, pose) in self.states.iter().zip(out.iter_mut()) {
            let (sin, cos) = fastmath::sin_cos(s[2]);
            *pose = point_c(s, a, sin, cos);
        }
        for (i, pose) in out.iter_mut().enumerate().take(self.states.len()) {
            let theta = self.states[i][2];
            if theta.is_nan() || theta.abs() >= fastmath::SIN_COS_RANGE {
                *pose = self.pose_c(i);
            }
        }
    }

    /// Advances every robot by `duration` seconds holding `torques[i]` (clipped to the actuator limit)
    /// plus `disturbance[i]` (wheel torques, N·m) constant, in `substeps` RK4 steps.
    pub fn step(
        &mut self,
        torques: &[[f64; 2]],
        disturbance: Option<&[[f64; 2]]>,
        duration: f64,
        substeps: usize,
    ) -> Result<(), ParameterError> {
        let n = self.states.len();
        if torques.len() != n {
            return Err(ParameterError::new(
                "torques",
                format!("has {} rows, the plant has {n} robots", torques.len()),
            ));
        }
        if let Some(d) = disturbance {
            if d.len() != n {
                return Err(ParameterError::new(
                    "disturbance",
                    format!("has {} rows, the plant has {n} robots", d.len()),
                ));
            }
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(ParameterError::new(
                "duration",
                format!("must be finite and > 0, got {duration}"),
            ));
        }
        if substeps == 0 {
            return Err(ParameterError::new("substeps", "must be at least 1"));
        }
        bounds::check_rows("torques", torques, &[COMMAND; 2])?;
        if let Some(d) = disturbance {
            bounds::check_rows("disturbance", d, &[DISTURBANCE; 2])?;
        }
        if duration > MAX_DURATION {
            return Err(ParameterError::new(
                "duration",
                format!("must be ≤ {MAX_DURATION} s, got {duration}"),
            ));
        }
        // a step that would leave a state non-finite (an RK4 substep far beyond the floor's stick rate,
        // say) is undone and reported: finite in, finite out
        self.save();
        self.advance(torques, disturbance, duration, substeps);
        if let Some(i) = self.states.iter().position(|s| !bounds::within(s, &STATE_BOUNDS)) {
            let state = self.states[i];
            self.restore();
            let k = (0..STATE_LEN)
                .find(|&k| !bounds::inside(state[k], STATE_BOUNDS[k].limit))
                .expect("a component broke its bound");
            return Err(ParameterError::new(
                "duration",
                format!(
                    "the step would take robot {i}'s {} to {:e} {} (bound {:e}): take smaller substeps",
                    STATE_BOUNDS[k].symbol, state[k], STATE_BOUNDS[k].unit, STATE_BOUNDS[k].limit
                ),
            ));
        }
        Ok(())
    }

    /// [`Plant::step`] on checked inputs.
    fn advance(&mut self, torques: &[[f64; 2]], disturbance: Option<&[[f64; 2]]>, duration: f64, substeps: usize) {
        let n = self.states.len();
        let h = duration / substeps as f64;
        let limit = self.params.torque_limit;
        if !self.params.actuator.is_ideal() {
            self.step_through_drive(torques, disturbance, h, substeps);
            self.time += duration;
            return;
        }
        let applied = |i: usize| {
            let mut tau = [torques[i][0].clamp(-limit, limit), torques[i][1].clamp(-limit, limit)];
            if let Some(d) = disturbance {
                tau[0] += d[i][0];
                tau[1] += d[i][1];
            }
            tau
        };
        if let Some(rolling) = &self.rolling {
            let tau: Vec<[f64; 2]> = (0..n).map(applied).collect();
            rolling.step(&mut self.states, &tau, &mut self.forward_acceleration, h, substeps);
            self.drive.copy_from_slice(torques);
            self.time += duration;
            return;
        }
        for (i, command) in torques.iter().enumerate() {
            let tau = applied(i);
            let mut s = self.states[i];
            let mut slid = [false; 3];
            for _ in 0..substeps {
                let (next, start_sliding) = self.rk4(&s, [tau; 3], h);
                s = next;
                slid = or3(slid, start_sliding);
            }
            let (ds, sliding) = self.derivative(&s, tau);
            self.forward_acceleration[i] = ds[3] - s[5] * s[4];
            self.sliding[i] = sliding;
            self.slid_in_step[i] = or3(slid, sliding);
            self.drive[i] = *command;
            self.states[i] = s;
        }
        self.time += duration;
    }

    /// [`Plant::step`] through a non-ideal [`Actuator`]: the command that has waited `delay` calls drives the
    /// lag, whose exact solution τ(t) = u + (τ₀ − u) e^{−t/T} is evaluated at each RK4 stage time, then
    /// clipped, then disturbed. Every robot takes the generic RK4 (the rolling fast path holds its torques).
    fn step_through_drive(&mut self, torques: &[[f64; 2]], disturbance: Option<&[[f64; 2]]>, h: f64, substeps: usize) {
        let n = self.states.len();
        let Actuator { delay, lag } = self.params.actuator;
        let limit = self.params.torque_limit;
        // e^{−t/T} at every stage time of the call: substep starts, midpoints, and the end
        let decay = |t: f64| if lag > 0.0 { (-t / lag).exp() } else { 0.0 };
        let starts: Vec<f64> = (0..=substeps).map(|j| decay(j as f64 * h)).collect();
        let mids: Vec<f64> = (0..substeps).map(|j| decay((j as f64 + 0.5) * h)).collect();
        for i in 0..n {
            let input = if delay == 0 {
                torques[i]
            } else {
                let row = self.queue_slot * n + i;
                std::mem::replace(&mut self.queue[row], torques[i])
            };
            let start = self.drive[i];
            let torque_at = |e: f64| -> [f64; 2] {
                std::array::from_fn(|w| {
                    let tau = (input[w] + (start[w] - input[w]) * e).clamp(-limit, limit);
                    tau + disturbance.map_or(0.0, |d| d[i][w])
                })
            };
            let mut s = self.states[i];
            let mut slid = [false; 3];
            for j in 0..substeps {
                let stages = [torque_at(starts[j]), torque_at(mids[j]), torque_at(starts[j + 1])];
                let (next, start_sliding) = self.rk4(&s, stages, h);
                s = next;
                slid = or3(slid, start_sliding);
            }
            let end = torque_at(starts[substeps]);
            let (ds, sliding) = self.derivative(&s, end);
            self.forward_acceleration[i] = ds[3] - s[5] * s[4];
            self.sliding[i] = sliding;
            self.slid_in_step[i] = or3(slid, sliding);
            self.drive[i] = std::array::from_fn(|w| input[w] + (start[w] - input[w]) * starts[substeps]);
            self.states[i] = s;
        }
        if delay > 0 {
            self.queue_slot = (self.queue_slot + 1) % delay;
        }
    }

    /// One RK4 step of `h` with the wheel torques `tau` at the step's start, midpoint and end; also which
    /// contacts slide at the start.
    fn rk4(&self, s: &State, tau: [[f64; 2]; 3], h: f64) -> (State, [bool; 3]) {
        let (k1, sliding) = self.derivative(s, tau[0]);
        let k2 = self.derivative(&axpy(s, 0.5 * h, &k1), tau[1]).0;
        let k3 = self.derivative(&axpy(s, 0.5 * h, &k2), tau[1]).0;
        let k4 = self.derivative(&axpy(s, h, &k3), tau[2]).0;
        let mut out = *s;
        for j in 0..STATE_LEN {
            out[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        (out, sliding)
    }

    /// ṡ for wheel torques `tau` (already clipped and disturbed), and which contacts slide.
    pub fn derivative(&self, s: &State, tau: [f64; 2]) -> (State, [bool; 3]) {
        let p = &self.params;
        let (theta, u, w, omega) = (s[2], s[3], s[4], s[5]);
        let (sin, cos) = theta.sin_cos();
        let (m, d, r, l) = (p.mass, p.com_offset, p.wheel_radius, p.half_track);
        let (f_v, f_w) = p.friction(u, omega);
        let mut ds = [0.0; STATE_LEN];
        ds[0] = u * cos - w * sin;
        ds[1] = u * sin + w * cos;
        ds[2] = omega;
        ds[6] = s[8];
        ds[7] = s[9];
        let (slip, traction) = match (&self.slip, &p.traction) {
            (Some(slip), Some(traction)) => (slip, traction),
            _ => {
                // Rolling: the reduced dynamics of spec section 1, the wheels' spin inertia folded in.
                let j = p.wheel_inertia;
                let mass = m + 2.0 * j / (r * r);
                let inertia = p.inertia + 2.0 * j * l * l / (r * r);
                let u_dot = ((tau[0] + tau[1]) / r + m * d * omega * omega - f_v) / mass;
                let omega_dot = (l * (tau[0] - tau[1]) / r - m * d * omega * u - f_w) / inertia;
                ds[3] = u_dot;
                ds[5] = omega_dot;
                ds[8] = (u_dot + l * omega_dot) / r;
                ds[9] = (u_dot - l * omega_dot) / r;
                return (ds, [false; 3]);
            }
        };
        // Slip: generalised velocities z = [u, w, ω, ω_R, ω_L] and forces without the contacts.
        let z = [u, w, omega, s[8], s[9]];
        let free = [
            m * omega * w + m * d * omega * omega - f_v,
            -m * omega * u,
            -m * d * omega * u - f_w,
            tau[0],
            tau[1],
        ];
        let slip_speed: [f64; 3] = std::array::from_fn(|c| dot5(&slip.contact[c], &z));
        let mu_at = |side: f64| -> f64 {
            // wheel contact point: right wheel at −L along the body's y axis, left at +L
            let x = s[0] - side * l * sin;
            let y = s[1] + side * l * cos;
            match traction.patch {
                Some(pa) if x >= pa.x_min && x <= pa.x_max && y >= pa.y_min && y <= pa.y_max => pa.mu,
                _ => traction.mu,
            }
        };
        let wheel_load = 0.5 * traction.drive_load_fraction * m * p.gravity;
        let (mu_r, mu_l) = (mu_at(-1.0), mu_at(1.0));
        let limit = [mu_r * wheel_load, mu_l * wheel_load, (mu_r + mu_l) * wheel_load];
        let mut sliding: [bool; 3] = std::array::from_fn(|c| slip_speed[c].abs() > traction.stick_speed);
        let mut force: [f64; 3] = std::array::from_fn(|c| {
            if sliding[c] {
                -limit[c] * slip_speed[c].signum()
            } else {
                0.0
            }
        });
        let free_accel = slip.apply_inverse(&free);
        // At most one contact changes from sticking to sliding per pass, so three passes settle it.
        for _ in 0..3 {
            if sliding.iter().all(|&x| x) {
                break;
            }
            let mut system = Matrix3::identity();
            let mut rhs = Vector3::zeros();
            for c in 0..3 {
                if sliding[c] {
                    rhs[c] = force[c];
                    continue;
                }
                // sticking: A_c ż = −k s_c, with ż = M⁻¹(free + Aᵀ f)
                for b in 0..3 {
                    system[(c, b)] = slip.delassus[(c, b)];
                }
                rhs[c] = -traction.stick_rate * slip_speed[c] - dot5(&slip.contact[c], &free_accel);
            }
            let solved = match system.lu().solve(&rhs) {
                Some(f) => f,
                None => break,
            };
            let mut worst: Option<(usize, f64)> = None;
            for c in 0..3 {
                force[c] = solved[c];
                if !sliding[c] {
                    let ratio = solved[c].abs() / limit[c];
                    if ratio > 1.0 && worst.is_none_or(|(_, r)| ratio > r) {
                        worst = Some((c, ratio));
                    }
                }
            }
            match worst {
                None => break,
                Some((c, _)) => {
                    // the contact cannot hold: it slides with the friction force in the direction it needed
                    sliding[c] = true;
                    force[c] = limit[c] * solved[c].signum();
                }
            }
        }
        let mut total = free;
        for (row, f) in slip.contact.iter().zip(force) {
            for (t, a) in total.iter_mut().zip(row) {
                *t += a * f;
            }
        }
        let z_dot = slip.apply_inverse(&total);
        ds[3] = z_dot[0];
        ds[4] = z_dot[1];
        ds[5] = z_dot[2];
        ds[8] = z_dot[3];
        ds[9] = z_dot[4];
        (ds, sliding)
    }

    /// Kinetic energy of robot i (body plus wheel spin), J.
    pub fn kinetic_energy(&self, i: usize) -> f64 {
        let p = &self.params;
        let s = &self.states[i];
        let (u, w, omega) = (s[3], s[4], s[5]);
        let i_c = p.inertia - p.mass * p.com_offset * p.com_offset;
        let com_lateral = w + p.com_offset * omega;
        0.5 * p.mass * (u * u + com_lateral * com_lateral)
            + 0.5 * i_c * omega * omega
            + 0.5 * p.wheel_inertia * (s[8] * s[8] + s[9] * s[9])
    }
}

/// The largest command a drive takes, N·m: beyond the saturation anyway, but the lag's arithmetic must not
/// overflow.
const COMMAND: Bound = Bound {
    symbol: "τ",
    limit: 1e6,
    unit: "N·m",
};
/// The largest wheel-torque disturbance, N·m (a hundred times contract v1's torque limit).
const DISTURBANCE: Bound = Bound {
    symbol: "δ",
    limit: 1e3,
    unit: "N·m",
};
/// The longest single call of [`Plant::step`], s.
const MAX_DURATION: f64 = 1e3;

/// The bounds of a plant state: those of [`crate::bounds`] for the pose, and, for the velocities, what a
/// diverged simulation may still reach without any square of the derivative overflowing (a wheel spun
/// freely at 10 N·m for 20 s turns at 1e5 rad/s).
pub const STATE_BOUNDS: [Bound; STATE_LEN] = [
    Bound {
        symbol: "X",
        limit: bounds::MAX_POSITION,
        unit: "m",
    },
    Bound {
        symbol: "Y",
        limit: bounds::MAX_POSITION,
        unit: "m",
    },
    Bound {
        symbol: "θ",
        limit: bounds::MAX_HEADING,
        unit: "rad",
    },
    Bound {
        symbol: "u",
        limit: 1e4,
        unit: "m/s",
    },
    Bound {
        symbol: "w",
        limit: 1e4,
        unit: "m/s",
    },
    Bound {
        symbol: "ω",
        limit: 1e5,
        unit: "rad/s",
    },
    Bound {
        symbol: "φ_R",
        limit: 1e12,
        unit: "rad",
    },
    Bound {
        symbol: "φ_L",
        limit: 1e12,
        unit: "rad",
    },
    Bound {
        symbol: "ω_R",
        limit: 1e7,
        unit: "rad/s",
    },
    Bound {
        symbol: "ω_L",
        limit: 1e7,
        unit: "rad/s",
    },
];

/// What a step changes, kept so that a step that fails its output check can be undone (a buffer reused
/// by every step: no allocation).
#[derive(Debug, Clone, Default)]
struct Saved {
    states: Vec<State>,
    forward_acceleration: Vec<f64>,
    sliding: Vec<[bool; 3]>,
    slid_in_step: Vec<[bool; 3]>,
    queue: Vec<[f64; 2]>,
    queue_slot: usize,
    drive: Vec<[f64; 2]>,
    time: f64,
}

fn copy_into<T: Copy>(to: &mut Vec<T>, from: &[T]) {
    to.clear();
    to.extend_from_slice(from);
}

impl Plant {
    fn save(&mut self) {
        let b = &mut self.saved;
        copy_into(&mut b.states, &self.states);
        copy_into(&mut b.forward_acceleration, &self.forward_acceleration);
        copy_into(&mut b.sliding, &self.sliding);
        copy_into(&mut b.slid_in_step, &self.slid_in_step);
        copy_into(&mut b.queue, &self.queue);
        copy_into(&mut b.drive, &self.drive);
        b.queue_slot = self.queue_slot;
        b.time = self.time;
    }

    fn restore(&mut self) {
        let b = &self.saved;
        self.states.copy_from_slice(&b.states);
        self.forward_acceleration.copy_from_slice(&b.forward_acceleration);
        self.sliding.copy_from_slice(&b.sliding);
        self.slid_in_step.copy_from_slice(&b.slid_in_step);
        self.queue.copy_from_slice(&b.queue);
        self.drive.copy_from_slice(&b.drive);
        self.queue_slot = b.queue_slot;
        self.time = b.time;
    }
}

/// Point C, `offset` ahead of the axle midpoint of state `s` along its heading (sine and cosine given).
fn point_c(s: &State, offset: f64, sin: f64, cos: f64) -> [f64; 3] {
    [s[0] + offset * cos, s[1] + offset * sin, s[2]]
}

fn axpy(s: &State, h: f64, k: &State) -> State {
    std::array::from_fn(|j| s[j] + h * k[j])
}

fn or3(a: [bool; 3], b: [bool; 3]) -> [bool; 3] {
    [a[0] || b[0], a[1] || b[1], a[2] || b[2]]
}

fn dot5(a: &[f64; 5], b: &[f64; 5]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frictionless() -> PlantParams {
        PlantParams {
            viscous: [0.0, 0.0],
            rolling_resistance: 0.0,
            ..PlantParams::default()
        }
    }

    #[test]
    fn spinning_in_place_is_pushed_forward_by_the_centrifugal_term() {
        let mut plant = Plant::new(frictionless(), &[[0.0, 0.0, 0.0]]).unwrap();
        let mut s = plant.states()[0];
        s[5] = 2.0;
        plant.set_states(&[s]).unwrap();
        let (ds, _) = plant.derivative(&s, [0.0, 0.0]);
        assert!((ds[3] - 0.05 * 4.0).abs() < 1e-12, "u̇ = d ω² = {}", ds[3]);
    }

    #[test]
    fn without_friction_or_torque_energy_is_conserved() {
        for traction in [
            None,
            Some(Traction {
                mu: 1e6,
                ..Traction::default()
            }),
        ] {
            let params = PlantParams {
                wheel_inertia: 0.002,
                traction,
                ..frictionless()
            };
            let mut plant = Plant::new(params, &[[0.0, 0.0, 0.3]]).unwrap();
            let mut s = plant.states()[0];
            s[3] = 0.4;
            s[5] = 1.2;
            s[8] = (s[3] + 0.3 * s[5]) / 0.06;
            s[9] = (s[3] - 0.3 * s[5]) / 0.06;
            plant.set_states(&[s]).unwrap();
            let e0 = plant.kinetic_energy(0);
            for _ in 0..1000 {
                plant.step(&[[0.0, 0.0]], None, 1e-3, 10).unwrap();
            }
            let e1 = plant.kinetic_energy(0);
            assert!((e1 - e0).abs() < 1e-6 * e0, "traction {traction:?}: {e0} -> {e1}");
        }
    }

    #[test]
    fn slip_model_reduces_to_rolling_when_friction_is_high() {
        let rolling = PlantParams {
            wheel_inertia: 0.002,
            ..PlantParams::default()
        };
        let sticky = PlantParams {
            traction: Some(Traction {
                mu: 1e4,
                ..Traction::default()
            }),
            ..rolling
        };
        let mut a = Plant::new(rolling, &[[1.0, 2.0, 0.5]]).unwrap();
        let mut b = Plant::new(sticky, &[[1.0, 2.0, 0.5]]).unwrap();
        for k in 0..2000 {
            let t = k as f64 * 1e-3;
            let tau = [[3.0 + (5.0 * t).sin(), 1.0 - 2.0 * (3.0 * t).cos()]];
            a.step(&tau, None, 1e-3, 10).unwrap();
            b.step(&tau, None, 1e-3, 10).unwrap();
        }
        for j in 0..STATE_LEN {
            assert!(
                (a.states()[0][j] - b.states()[0][j]).abs() < 1e-8,
                "state {j}: {:?} vs {:?}",
                a.states()[0],
                b.states()[0]
            );
        }
    }

    #[test]
    fn low_friction_makes_a_hard_push_spin_the_wheels() {
        let params = PlantParams {
            wheel_inertia: 0.002,
            traction: Some(Traction {
                mu: 0.05,
                ..Traction::default()
            }),
            ..PlantParams::default()
        };
        let mut plant = Plant::new(params, &[[0.0, 0.0, 0.0]]).unwrap();
        for _ in 0..200 {
            plant.step(&[[10.0, 10.0]], None, 1e-3, 10).unwrap();
        }
        let s = plant.states()[0];
        let ground = s[3];
        let wheel = 0.06 * s[8];
        assert!(wheel > 2.0 * ground, "wheel surface speed {wheel} vs ground {ground}");
        assert!(plant.sliding()[0][0] && plant.sliding()[0][1]);
        // friction-limited acceleration: μ N / m per wheel pair, less rolling resistance
        assert!(ground <= 0.2 * 0.05 * 0.8 * 9.81 + 1e-9);
    }

    #[test]
    fn rolling_fast_path_equals_the_generic_rk4() {
        // 9 robots: a full group of lanes without lateral velocity (one spins fast enough for the sin_cos
        // fallback), and a partial group with one
        let params = PlantParams {
            wheel_inertia: 0.002,
            ..PlantParams::default()
        };
        let poses: Vec<[f64; 3]> = (0..9)
            .map(|i| [0.3 * i as f64, -0.2 * i as f64, 0.9 * i as f64 - 3.0])
            .collect();
        let mut fast = Plant::new(params, &poses).unwrap();
        let mut states = fast.states().to_vec();
        for (i, s) in states.iter_mut().enumerate() {
            s[3] = 0.25 * i as f64 - 0.8;
            s[5] = if i == 6 { 150.0 } else { 0.7 - 0.2 * i as f64 };
            s[4] = if i == 8 { 0.01 } else { 0.0 };
            s[8] = (s[3] + 0.3 * s[5]) / 0.06;
            s[9] = (s[3] - 0.3 * s[5]) / 0.06;
        }
        fast.set_states(&states).unwrap();
        let generic = fast.clone();
        let mut generic_states = states.clone();
        for k in 0..300 {
            let t = k as f64 * 1e-3;
            let tau: Vec<[f64; 2]> = (0..9)
                .map(|i| [4.0 * (3.0 * t + i as f64).sin(), 12.0 * (2.0 * t - i as f64).cos()])
                .collect();
            fast.step(&tau, None, 1e-3, 10).unwrap();
            for (i, s) in generic_states.iter_mut().enumerate() {
                let limit = params.torque_limit;
                let clipped = [tau[i][0].clamp(-limit, limit), tau[i][1].clamp(-limit, limit)];
                for _ in 0..10 {
                    *s = generic.rk4(s, [clipped; 3], 1e-4).0;
                }
                let (ds, _) = generic.derivative(s, clipped);
                let accel = ds[3] - s[5] * s[4];
                assert!(
                    (fast.forward_acceleration()[i] - accel).abs() <= 1e-10 * (1.0 + accel.abs()),
                    "robot {i}"
                );
            }
        }
        for (a, b) in fast.states().iter().zip(&generic_states) {
            for j in 0..STATE_LEN {
                assert!(
                    (a[j] - b[j]).abs() <= 1e-12 * (1.0 + b[j].abs()),
                    "state {j}: {a:?} vs {b:?}"
                );
            }
        }
    }

    #[test]
    fn torque_is_saturated_by_the_actuator() {
        let mut a = Plant::new(PlantParams::default(), &[[0.0, 0.0, 0.0]]).unwrap();
        let mut b = a.clone();
        a.step(&[[10.0, 10.0]], None, 1e-2, 100).unwrap();
        b.step(&[[50.0, 50.0]], None, 1e-2, 100).unwrap();
        assert_eq!(a.states()[0], b.states()[0]);
    }

    /// A frictionless straight push from rest on the v2 floor. With both wheels sticking, each wheel's
    /// contact force F solves J φ̈ = τ − F r, m u̇ = 2F, r φ̈ = u̇: F = τ r / (r² + 2J/m) = 15 τ for r = 0.06 m,
    /// J = 0.002 kg·m², m = 10 kg. The contact holds μ N_w = 0.8 · 0.4 · 10 · 9.81 = 31.392 N, so the wheel
    /// sticks for τ < 2.0928 N·m and must slide above.
    fn straight_push(torque: f64) -> Plant {
        let params = PlantParams {
            viscous: [0.0, 0.0],
            rolling_resistance: 0.0,
            ..PlantParams::default().contract_v2()
        };
        let params = PlantParams {
            actuator: Actuator::default(),
            ..params
        };
        let mut plant = Plant::new(params, &[[0.0, 0.0, 0.0]]).unwrap();
        for _ in 0..100 {
            plant.step(&[[torque, torque]], None, 1e-3, 10).unwrap();
        }
        plant
    }

    #[test]
    fn a_wheel_below_its_grip_must_not_slide() {
        let plant = straight_push(2.0);
        let s = plant.states()[0];
        // u̇ = 2F/m = 2 · 15 · 2 / 10 = 6 m/s² for 0.1 s
        assert!((s[3] - 0.6).abs() < 1e-9, "u = {}", s[3]);
        assert!((0.06 * s[8] - s[3]).abs() < 1e-9 && (s[8] - s[9]).abs() < 1e-12);
        assert_eq!(plant.slid_in_step()[0], [false; 3]);
    }

    #[test]
    fn a_wheel_above_its_grip_must_slide() {
        let torque = 2.2;
        let plant = straight_push(torque);
        let s = plant.states()[0];
        let grip = 0.8 * 0.4 * 10.0 * 9.81;
        // the body gets the kinetic friction 2 μ N_w; each wheel spins up on what is left of its torque
        let body = 2.0 * grip / 10.0 * 0.1;
        let wheel = (torque - grip * 0.06) / 0.002 * 0.1;
        assert!((s[3] - body).abs() < 1e-9, "u = {} vs {body}", s[3]);
        assert!((s[8] - wheel).abs() < 1e-7, "ω_R = {} vs {wheel}", s[8]);
        assert!(plant.sliding()[0][0] && plant.sliding()[0][1] && plant.slid_in_step()[0][0]);
    }

    fn lagged(actuator: Actuator) -> Plant {
        // no friction and the centre of mass on the axle: u̇ = (τ_R + τ_L) / (r M), M = m + 2J/r²
        let params = PlantParams {
            viscous: [0.0, 0.0],
            rolling_resistance: 0.0,
            com_offset: 0.0,
            wheel_inertia: 0.002,
            actuator,
            ..PlantParams::default()
        };
        Plant::new(params, &[[0.0, 0.0, 0.0]]).unwrap()
    }

    #[test]
    fn the_lag_rises_exactly_and_the_body_integrates_it() {
        let (lag, ts, u0) = (0.002, 1e-3, 3.0);
        let mut plant = lagged(Actuator { delay: 0, lag });
        let gain = 2.0 / (0.06 * (10.0 + 2.0 * 0.002 / 0.0036));
        for k in 1..=10 {
            plant.step(&[[u0, u0]], None, ts, 10).unwrap();
            let t = k as f64 * ts;
            let drive = u0 * (1.0 - (-t / lag).exp());
            assert!((plant.drive()[0][0] - drive).abs() < 1e-14, "k = {k}");
            // u(t) = K u0 (t − T (1 − e^{−t/T}))
            let speed = gain * u0 * (t - lag * (1.0 - (-t / lag).exp()));
            // RK4 on a known input is Simpson's rule: relative error (h/T)⁴/2880 ≈ 2e-9 per substep
            assert!(
                (plant.states()[0][3] - speed).abs() < 2e-8 * speed,
                "k = {k}: {} vs {speed}",
                plant.states()[0][3]
            );
        }
    }

    #[test]
    fn a_command_acts_one_period_late() {
        let ts = 1e-3;
        let mut delayed = lagged(Actuator { delay: 1, lag: 0.0 });
        let mut ideal = lagged(Actuator::default());
        // the ideal plant of the generic path: the same RK4 as the drive's, fed the commands one call late
        let commands = [[1.0, 2.0], [3.0, -1.0], [0.5, 0.5], [0.0, 4.0]];
        let mut previous = [0.0, 0.0];
        for c in commands {
            delayed.step(&[c], None, ts, 10).unwrap();
            ideal.step(&[previous], None, ts, 10).unwrap();
            previous = c;
            for j in 0..STATE_LEN {
                assert!((delayed.states()[0][j] - ideal.states()[0][j]).abs() < 1e-15);
            }
        }
        // the first call moves nothing: its torque is still queued
        let mut fresh = lagged(Actuator { delay: 1, lag: 0.002 });
        let at_rest = fresh.states()[0];
        fresh.step(&[[5.0, 5.0]], None, ts, 10).unwrap();
        assert_eq!(fresh.states()[0], at_rest);
        assert_eq!(fresh.drive()[0], [0.0, 0.0]);
        fresh.step(&[[0.0, 0.0]], None, ts, 10).unwrap();
        assert!((fresh.drive()[0][0] - 5.0 * (1.0 - (-0.5f64).exp())).abs() < 1e-14);
    }

    #[test]
    fn the_drive_saturates_after_the_lag() {
        let mut plant = lagged(Actuator { delay: 0, lag: 0.002 });
        let mut clipped = lagged(Actuator { delay: 0, lag: 0.002 });
        // the lag's output is unclipped (it heads for 40 N·m); only what reaches the wheel is clipped
        for _ in 0..5 {
            plant.step(&[[40.0, 40.0]], None, 1e-3, 10).unwrap();
            clipped.step(&[[10.0, 10.0]], None, 1e-3, 10).unwrap();
        }
        assert!((plant.drive()[0][0] - 40.0 * (1.0 - (-2.5f64).exp())).abs() < 1e-12);
        assert!(plant.states()[0][3] > clipped.states()[0][3]);
        let limit_speed = 2.0 * 10.0 / (0.06 * (10.0 + 2.0 * 0.002 / 0.0036)) * 5e-3;
        assert!(plant.states()[0][3] < limit_speed);
    }

    #[test]
    fn contract_v2_keeps_a_scenarios_own_floor() {
        let wet = PlantParams {
            wheel_inertia: 0.003,
            traction: Some(Traction {
                mu: 0.3,
                ..Traction::default()
            }),
            ..PlantParams::default()
        }
        .contract_v2();
        assert_eq!(wet.traction.unwrap().mu, 0.3);
        assert_eq!(wet.wheel_inertia, 0.003);
        let dry = PlantParams::default().contract_v2();
        assert_eq!(dry.traction, Some(Traction::default()));
        assert_eq!(dry.wheel_inertia, CONTRACT_V2_WHEEL_INERTIA);
        assert_eq!(dry.actuator, Actuator::CONTRACT_V2);
        let bad = PlantParams {
            actuator: Actuator { delay: 1, lag: -1.0 },
            ..PlantParams::default()
        };
        assert_eq!(bad.validate().unwrap_err().argument, "actuator_lag");
    }

    #[test]
    fn rejects_bad_parameters_and_inputs() {
        let bad = PlantParams {
            inertia: 0.01,
            ..PlantParams::default()
        };
        assert_eq!(Plant::new(bad, &[[0.0; 3]]).unwrap_err().argument, "inertia");
        let no_wheel = PlantParams {
            traction: Some(Traction::default()),
            ..PlantParams::default()
        };
        assert_eq!(Plant::new(no_wheel, &[[0.0; 3]]).unwrap_err().argument, "wheel_inertia");
        let mut plant = Plant::new(PlantParams::default(), &[[0.0; 3]]).unwrap();
        assert_eq!(
            plant.step(&[[f64::NAN, 0.0]], None, 1e-3, 1).unwrap_err().argument,
            "torques[0, 0]"
        );
        assert_eq!(
            plant.step(&[[0.0, 0.0]; 2], None, 1e-3, 1).unwrap_err().argument,
            "torques"
        );
    }
}
