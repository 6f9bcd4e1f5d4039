//! Many robots stepped in one call (campaigns, the closed-loop simulator), each with its own state.

use super::{ControllerConfig, ControllerState, Law};
use crate::bounds;
use crate::error::ParameterError;

/// N independent controllers sharing one configuration, stepped together.
#[derive(Debug, Clone)]
pub struct BatchController {
    law: Law,
    states: Vec<ControllerState>,
}

impl BatchController {
    pub fn new(n: usize, config: ControllerConfig) -> Result<Self, ParameterError> {
        if n == 0 {
            return Err(ParameterError::new("n", "must be at least 1"));
        }
        Ok(Self {
            law: Law::new(config)?,
            states: vec![ControllerState::default(); n],
        })
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn states(&self) -> &[ControllerState] {
        &self.states
    }

    pub fn config(&self) -> &ControllerConfig {
        self.law.config()
    }

    pub fn reset(&mut self) {
        self.states.iter_mut().for_each(|s| *s = ControllerState::default());
    }

    /// Steps every robot; `out[i]` receives robot i's torques. All inputs are checked first, so an error
    /// leaves every robot's state as it was.
    pub fn step(
        &mut self,
        poses: &[[f64; 3]],
        velocities: &[[f64; 2]],
        ref_poses: &[[f64; 3]],
        ref_velocities: &[[f64; 3]],
        ref_accels: Option<&[[f64; 3]]>,
        out: &mut [[f64; 2]],
    ) -> Result<(), ParameterError> {
        self.step_imu(poses, velocities, ref_poses, ref_velocities, ref_accels, None, out)
    }

    /// [`BatchController::step`] with each robot's IMU yaw rate (rad/s), fused by the estimator.
    #[allow(clippy::too_many_arguments)]
    pub fn step_imu(
        &mut self,
        poses: &[[f64; 3]],
        velocities: &[[f64; 2]],
        ref_poses: &[[f64; 3]],
        ref_velocities: &[[f64; 3]],
        ref_accels: Option<&[[f64; 3]]>,
        yaw_rates: Option<&[f64]>,
        out: &mut [[f64; 2]],
    ) -> Result<(), ParameterError> {
        let n = self.states.len();
        check_row_counts(
            n,
            &[
                ("poses", poses.len()),
                ("velocities", velocities.len()),
                ("ref_poses", ref_poses.len()),
                ("ref_velocities", ref_velocities.len()),
                ("ref_accels", ref_accels.map_or(n, |a| a.len())),
                ("yaw_rates", yaw_rates.map_or(n, |a| a.len())),
                ("out", out.len()),
            ],
        )?;
        bounds::check_rows("poses", poses, &bounds::POSE)?;
        bounds::check_rows("velocities", velocities, &bounds::BODY_VELOCITY)?;
        bounds::check_rows("ref_poses", ref_poses, &bounds::POSE)?;
        bounds::check_rows("ref_velocities", ref_velocities, &bounds::POSE_RATE)?;
        if let Some(accels) = ref_accels {
            bounds::check_rows("ref_accels", accels, &bounds::POSE_ACCELERATION)?;
        }
        if let Some(rates) = yaw_rates {
            check_rates(rates)?;
        }
        self.advance(
            poses,
            velocities,
            |i| (ref_poses[i], ref_velocities[i], ref_accels.map(|a| a[i])),
            yaw_rates,
            out,
        );
        Ok(())
    }

    /// [`BatchController::step`] for robots that all follow one reference sample (a Monte Carlo batch):
    /// the same torques, without a copy of the reference per robot.
    pub fn step_shared(
        &mut self,
        poses: &[[f64; 3]],
        velocities: &[[f64; 2]],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        out: &mut [[f64; 2]],
    ) -> Result<(), ParameterError> {
        self.step_shared_imu(poses, velocities, ref_pose, ref_velocity, ref_accel, None, out)
    }

    /// [`BatchController::step_shared`] with each robot's IMU yaw rate (rad/s).
    #[allow(clippy::too_many_arguments)]
    pub fn step_shared_imu(
        &mut self,
        poses: &[[f64; 3]],
        velocities: &[[f64; 2]],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        yaw_rates: Option<&[f64]>,
        out: &mut [[f64; 2]],
    ) -> Result<(), ParameterError> {
        let n = self.states.len();
        check_row_counts(
            n,
            &[
                ("poses", poses.len()),
                ("velocities", velocities.len()),
                ("yaw_rates", yaw_rates.map_or(n, |a| a.len())),
                ("out", out.len()),
            ],
        )?;
        bounds::check_rows("poses", poses, &bounds::POSE)?;
        bounds::check_rows("velocities", velocities, &bounds::BODY_VELOCITY)?;
        bounds::check("ref_pose", &ref_pose, &bounds::POSE)?;
        bounds::check("ref_velocity", &ref_velocity, &bounds::POSE_RATE)?;
        if let Some(accel) = &ref_accel {
            bounds::check("ref_accel", accel, &bounds::POSE_ACCELERATION)?;
        }
        if let Some(rates) = yaw_rates {
            check_rates(rates)?;
        }
        self.advance(
            poses,
            velocities,
            |_| (ref_pose, ref_velocity, ref_accel),
            yaw_rates,
            out,
        );
        Ok(())
    }

    /// Steps every robot with checked inputs; `reference(i)` is robot i's (pose, velocity, accel).
    #[inline(always)]
    fn advance(
        &mut self,
        poses: &[[f64; 3]],
        velocities: &[[f64; 2]],
        reference: impl Fn(usize) -> ([f64; 3], [f64; 3], Option<[f64; 3]>),
        yaw_rates: Option<&[f64]>,
        out: &mut [[f64; 2]],
    ) {
        for i in 0..self.states.len() {
            let (ref_pose, ref_velocity, ref_accel) = reference(i);
            out[i] = self.law.advance(
                &mut self.states[i],
                poses[i],
                velocities[i],
                ref_pose,
                ref_velocity,
                ref_accel,
                yaw_rates.map(|r| r[i]),
                1,
            );
        }
    }
}

/// The IMU yaw rates of a batch, each within [`bounds::YAW_RATE`].
/// The first of `lengths` (argument, rows) that is not the batch's `n` robots, as an error naming it.
fn check_row_counts(n: usize, lengths: &[(&str, usize)]) -> Result<(), ParameterError> {
    match lengths.iter().find(|(_, len)| *len != n) {
        Some((name, len)) => Err(ParameterError::new(
            *name,
            format!("has {len} rows, the batch has {n} robots"),
        )),
        None => Ok(()),
    }
}

fn check_rates(rates: &[f64]) -> Result<(), ParameterError> {
    let limit = bounds::YAW_RATE.limit;
    if rates.iter().all(|&r| bounds::inside(r, limit)) {
        return Ok(());
    }
    let i = rates
        .iter()
        .position(|&r| !bounds::inside(r, limit))
        .expect("a rate broke its bound");
    Err(bounds::violation(
        format!("yaw_rates[{i}]"),
        rates[i],
        &bounds::YAW_RATE,
    ))
}
