//! The AFDSC step of spec section 2: dynamic surface control with a sliding-mode torque law whose
//! reaching gain c3 is adapted per axis by a Sugeno fuzzy system. With the fuzzy systems off and a
//! fixed c3 it is the paper's DSC baseline.
//!
//! ```
//! use afdsc::controller::{Controller, ControllerConfig};
//! let mut controller = Controller::new(ControllerConfig::default()).unwrap();
//! let torque = controller
//!     .step([0.05, -0.05, 0.05], [0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], None)
//!     .unwrap();
//! assert!(torque.iter().all(|t| t.abs() <= 10.0));
//! ```

use nalgebra::{Matrix2, Vector2, Vector3};

use crate::bounds;
use crate::error::ParameterError;
use crate::estimator::{
    AdaptationConfig, ChannelGain, ChannelState, DriveModel, DriveState, HighPass, LeastSquares, RateChannelGain,
    StateVariableFilter, Track, TrackGain,
};
use crate::model::wrap_angle;

mod batch;
mod config;

pub use batch::BatchController;
pub use config::{
    ControllerConfig, FrictionEstimate, GainPreset, TractionLimit, DEFAULT_ERROR_RANGE, DEFAULT_RATE_RANGE,
};

/// Share of the heading innovation per period that the gyro's bias learns (about `pose_gain²/4`, a
/// critically damped pair with the heading's pull).
const GYRO_BIAS_GAIN: f64 = 1e-4;

/// What one step computed, for logging.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Diagnostics {
    /// e1 = q − q_d, heading wrapped.
    pub tracking_error: [f64; 3],
    /// ė1 = H(q) v − q̇_d.
    pub error_rate: [f64; 3],
    /// S = λ e1 + H e2.
    pub surface: [f64; 3],
    /// The reaching gain used on each axis.
    pub c3: [f64; 3],
    /// Filtered virtual control α_f = [v, ω] (feedforward included).
    pub alpha_f: [f64; 2],
    /// Its derivative as the controller used it.
    pub alpha_f_rate: [f64; 2],
    /// Torque before saturation.
    pub torque_demand: [f64; 2],
    /// Whether either wheel torque was clipped this step.
    pub saturated: bool,
    /// The pose the law used: the estimate, or the measurement without an estimator.
    pub pose_estimate: [f64; 3],
    /// The body velocity [v, ω] the law used.
    pub velocity_estimate: [f64; 2],
    /// The estimated disturbance acceleration [m/s², rad/s²] (0 without an estimator).
    pub disturbance: [f64; 2],
    /// The mass (kg) and yaw inertia (kg·m²) the law used.
    pub mass_estimate: [f64; 2],
    /// Whether the traction limit scaled the command down this step.
    pub traction_limited: bool,
    /// Estimated slip speed of each wheel [right, left] (wheel surface minus ground), m/s (0 unless the
    /// estimator's `slip_gain` is on).
    pub wheel_slip: [f64; 2],
    /// The grip estimate μ̂ the traction bound used (0 without one).
    pub grip: f64,
}

/// The estimator's and the adaptation's memory.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Estimate {
    /// Summed odometry [forward travel, wheel yaw].
    odometry: [f64; 2],
    channels: [ChannelState; 2],
    pose: [f64; 3],
    drive: DriveState,
    /// The drive's mean torque over the period now running (the next prediction's input).
    mean_torque: [f64; 2],
    /// Adapted mass and inertia as multiples of the nominal ones.
    scale: [f64; 2],
    /// The adaptation's filters: of the odometry and of the drive's force and moment, then high passes.
    filter_travel: [StateVariableFilter; 2],
    filter_force: [StateVariableFilter; 2],
    highpass_force: [HighPass; 2],
    highpass_accel: [HighPass; 2],
    /// The least squares of the inverse mass and inertia.
    least_squares: [LeastSquares; 2],
    /// Whether the last step allowed the adaptation (no slip, the observer engaged).
    adapting: bool,
    /// The pose filter's velocity bias: how fast the odometry outruns the measured pose [x, y, θ] of C.
    slip: [f64; 3],
    /// Grip estimate of the traction bound.
    grip: f64,
    /// Whether a wheel slipped at the last step.
    slipping: bool,
    /// Point C dead-reckoned by the odometry alone (in the estimate's heading), [x, y, θ].
    odometry_pose: [f64; 3],
    /// Constant-velocity tracks of the odometry's pose less the measured one: their rates are how fast
    /// the wheels outrun the ground (a linear filter of the difference, so a robot's acceleration, which
    /// both share, does not show).
    tracks: [Track; 3],
    /// The IMU's estimated yaw-rate bias, rad/s.
    gyro_bias: f64,
    /// The last command: the drive holds it through the periods a late step missed.
    command: [f64; 2],
    /// Pose measurements the estimate has taken in, the first included (saturates).
    pose_samples: u32,
}

impl Estimate {
    /// How fast the odometry outruns the ground [x, y, θ] of C, taken out of the dead reckoning: the
    /// pose filter's bias, or while a wheel slips the tracks' own rate.
    #[inline(always)]
    fn slip_rate(&self) -> [f64; 3] {
        if self.slipping {
            [self.tracks[0].rate, self.tracks[1].rate, self.tracks[2].rate]
        } else {
            self.slip
        }
    }
}

/// The most control periods one late step may cover (a second at 1 kHz): a loop later than that has
/// lost the robot, and the caller should stop it rather than dead-reckon.
pub const MAX_LATE_PERIODS: u32 = 1000;

/// Per-robot memory of the controller: the filter and the last diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerState {
    /// The filter's output; `None` until the first step initialises it with α.
    filtered: Option<Filtered>,
    /// The estimator's state; `None` until the first step (or without an estimator).
    estimate: Option<Estimate>,
    pub diagnostics: Diagnostics,
    pub steps: u64,
}

/// What the filter holds. Without a reference acceleration it filters the whole virtual control α;
/// with one, the feedforward part H⁺q̇_d is differentiated exactly and only the feedback part is filtered.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Filtered {
    Whole(Vector2<f64>),
    FeedbackOnly(Vector2<f64>),
}

/// The validated configuration with its constant matrices precomputed; shared by the single and the
/// batched controller so that both run the very same step.
#[derive(Debug, Clone)]
pub struct Law {
    config: ControllerConfig,
    filter_gain: f64,
    /// (M̄⁻¹B̄)⁻¹ = B̄⁻¹M̄: with G = H M̄⁻¹B̄, the weighted left inverse is G⁺_W = B̄⁻¹M̄ H⁺_W.
    torque_map: Matrix2<f64>,
    mass_matrix_inverse: Matrix2<f64>,
    /// B̄⁻¹: body force and moment → wheel torques.
    input_inverse: Matrix2<f64>,
    channel_gains: [ChannelGain; 2],
    /// The yaw channel's gains on the steps that bring an IMU's yaw rate.
    rate_gain: RateChannelGain,
    /// The pose tracks' gains [position, heading].
    track_gains: [TrackGain; 2],
    drive: DriveModel,
    /// Share per period of the adaptation's high-pass filters.
    highpass_share: f64,
}

/// What the estimator hands the law besides the state: the model corrections and the grip estimate.
#[derive(Debug, Clone, Copy)]
struct Corrections {
    disturbance: [f64; 2],
    scale: [f64; 2],
    grip: f64,
}

impl Law {
    pub fn new(config: ControllerConfig) -> Result<Self, ParameterError> {
        config.validate()?;
        let robot = &config.robot;
        let mass_matrix_inverse = robot.mass_matrix().try_inverse().expect("positive mass and inertia");
        let torque_map = (mass_matrix_inverse * robot.input_matrix())
            .try_inverse()
            .expect("B̄ is invertible for positive r and L");
        let filter_gain = 1.0 - (-config.ts / config.filter_time).exp();
        let input_inverse = robot.input_matrix().try_inverse().expect("B̄ is invertible");
        let estimator = config.estimator.unwrap_or_default();
        let measurement = [estimator.odometry_noise, estimator.odometry_noise / robot.half_track];
        let channel_gains = std::array::from_fn(|i| {
            ChannelGain::steady_state(
                config.ts,
                measurement[i],
                estimator.accel_noise[i],
                estimator.disturbance_noise[i],
            )
        });
        let rate_gain = RateChannelGain::steady_state(
            config.ts,
            measurement[1],
            estimator.gyro_noise,
            estimator.accel_noise[1],
            estimator.gyro_disturbance_noise,
        );
        let drive = DriveModel::new(estimator.drive_delay, estimator.drive_lag, config.ts);
        // the contracts' pose noise, 0.5 mm and 0.5 mrad
        let track_gains = [
            TrackGain::steady_state(config.ts, 0.5e-3, estimator.pose_accel_noise),
            TrackGain::steady_state(config.ts, 0.5e-3, estimator.pose_accel_noise),
        ];
        let highpass_share = 1.0 - (-config.ts * config.adaptation.map_or(1.0, |a| a.highpass)).exp();
        Ok(Self {
            config,
            filter_gain,
            torque_map,
            mass_matrix_inverse,
            input_inverse,
            channel_gains,
            rate_gain,
            track_gains,
            drive,
            highpass_share,
        })
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// One control period; `yaw_rate` is an IMU's reading of ω (rad/s) where the robot has one;
    /// `periods`: control periods since the previous step, 1 on time, more when a late loop skipped some
    /// (the estimator dead-reckons the missed ones on the held command, and `velocity` is the mean over
    /// them all). Inputs are checked before anything changes: on error, `state` is untouched.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &self,
        state: &mut ControllerState,
        pose: [f64; 3],
        velocity: [f64; 2],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        yaw_rate: Option<f64>,
        periods: u32,
    ) -> Result<[f64; 2], ParameterError> {
        if !(1..=MAX_LATE_PERIODS).contains(&periods) {
            return Err(ParameterError::new(
                "periods",
                format!("must be an integer in [1, {MAX_LATE_PERIODS}], got {periods}"),
            ));
        }
        bounds::check("pose", &pose, &bounds::POSE)?;
        bounds::check("velocity", &velocity, &bounds::BODY_VELOCITY)?;
        bounds::check("ref_pose", &ref_pose, &bounds::POSE)?;
        bounds::check("ref_velocity", &ref_velocity, &bounds::POSE_RATE)?;
        if let Some(accel) = &ref_accel {
            bounds::check("ref_accel", accel, &bounds::POSE_ACCELERATION)?;
        }
        if let Some(rate) = yaw_rate {
            bounds::check_scalar("yaw_rate", rate, &bounds::YAW_RATE)?;
        }
        Ok(self.advance(
            state,
            pose,
            velocity,
            ref_pose,
            ref_velocity,
            ref_accel,
            yaw_rate,
            periods,
        ))
    }

    /// One step on checked inputs.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn advance(
        &self,
        state: &mut ControllerState,
        pose: [f64; 3],
        velocity: [f64; 2],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        yaw_rate: Option<f64>,
        periods: u32,
    ) -> [f64; 2] {
        let Some(estimator) = &self.config.estimator else {
            // without the estimator the law takes its measurements raw: an IMU's yaw rate is then ω
            let velocity = [velocity[0], yaw_rate.unwrap_or(velocity[1])];
            // without the estimator, the traction bound alone needs the corrected form of the law
            let corrections = self.config.traction.map(|t| Corrections {
                disturbance: [0.0; 2],
                scale: [1.0; 2],
                grip: t.mu,
            });
            let (torque, filtered, diagnostics, _) = self.compute(
                state.filtered,
                pose,
                velocity,
                ref_pose,
                ref_velocity,
                ref_accel,
                corrections,
            );
            state.filtered = Some(filtered);
            state.diagnostics = diagnostics;
            state.steps += 1;
            return torque;
        };
        // the estimate is advanced in place: it is the largest part of a robot's state, and a copy in and
        // out per step costs the batch about a tenth of its throughput at N = 10 000
        let first = state.estimate.is_none();
        let estimate = match &mut state.estimate {
            None => state.estimate.insert(Estimate {
                odometry: [0.0; 2],
                channels: std::array::from_fn(|i| ChannelState {
                    position: 0.0,
                    rate: if i == 1 {
                        yaw_rate.unwrap_or(velocity[1])
                    } else {
                        velocity[i]
                    },
                    disturbance: 0.0,
                }),
                pose,
                drive: DriveState::default(),
                mean_torque: [0.0; 2],
                scale: [1.0; 2],
                filter_travel: [StateVariableFilter::default(); 2],
                filter_force: [StateVariableFilter::default(); 2],
                highpass_force: [HighPass::default(); 2],
                highpass_accel: [HighPass::default(); 2],
                least_squares: [
                    LeastSquares::new(1.0 / self.config.robot.mass),
                    LeastSquares::new(1.0 / self.config.robot.inertia),
                ],
                adapting: false,
                slip: [0.0; 3],
                grip: self.config.traction.map_or(0.0, |t| t.mu),
                slipping: false,
                odometry_pose: pose,
                tracks: [Track::default(); 3],
                gyro_bias: 0.0,
                command: [0.0; 2],
                pose_samples: 1,
            }),
            Some(previous) => {
                // a late step: the periods it missed ran on the held command and the odometry's mean
                // velocity over them; only the last has a pose to correct with
                for _ in 1..periods {
                    self.dead_reckon(previous, velocity, yaw_rate);
                    previous.mean_torque = self.drive.advance(&mut previous.drive, previous.command);
                }
                self.estimate(previous, pose, velocity, yaw_rate);
                previous
            }
        };
        let slip_body = self.body_slip(estimate);
        let l = self.config.robot.half_track;
        // how fast the odometry outruns the measured pose, in the body frame [forward, yaw]
        let (sin, cos) = estimate.pose[2].sin_cos();
        let odometry_slip = [
            estimate.tracks[0].rate * cos + estimate.tracks[1].rate * sin,
            estimate.tracks[2].rate,
        ];
        let wheel_slip = [
            odometry_slip[0] + l * odometry_slip[1],
            odometry_slip[0] - l * odometry_slip[1],
        ];
        let slipping =
            estimator.slip_threshold > 0.0 && wheel_slip[0].abs().max(wheel_slip[1].abs()) > estimator.slip_threshold;
        // while a wheel slips its acceleration says nothing about the robot's, so the law does not cancel
        // the disturbance estimate (below); the estimate itself runs on, since the channel filter's gains
        // are those of all three states, and zeroing one of them each period makes the filter unstable
        if let Some(t) = &self.config.traction {
            let ts = self.config.ts;
            estimate.grip = if slipping && wheel_slip[0].abs().max(wheel_slip[1].abs()) > t.slip_speed {
                (estimate.grip * (1.0 - t.fall_rate * ts)).max(t.mu_min)
            } else {
                estimate.grip + t.recovery_rate * ts * (t.mu - estimate.grip)
            };
        }
        // the observer's estimate is cancelled in full once point C is within `engage_radius` of the
        // reference, not at all beyond twice that: a start far behind the reference spins the wheels, and
        // a spinning wheel's acceleration is not the robot's
        let engaged = if estimator.engage_radius > 0.0 {
            let e = state.diagnostics.tracking_error;
            let distance = (e[0] * e[0] + e[1] * e[1]).sqrt();
            (2.0 - distance / estimator.engage_radius).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let corrections = Corrections {
            disturbance: if estimator.compensate && !first && !slipping {
                [
                    engaged * estimate.channels[0].disturbance,
                    engaged * estimate.channels[1].disturbance,
                ]
            } else {
                [0.0; 2]
            },
            scale: estimate.scale,
            grip: estimate.grip,
        };
        // the body's velocity: the wheels' less the slip that the pose filter sees, or the pose's own
        // while a wheel slips
        let v_hat = if slipping {
            [
                estimate.channels[0].rate - odometry_slip[0],
                estimate.channels[1].rate - odometry_slip[1],
            ]
        } else {
            [
                estimate.channels[0].rate - slip_body[0],
                estimate.channels[1].rate - slip_body[1],
            ]
        };
        let (torque, filtered, mut diagnostics, _) = self.compute(
            state.filtered,
            estimate.pose,
            v_hat,
            ref_pose,
            ref_velocity,
            ref_accel,
            Some(corrections),
        );
        diagnostics.disturbance = [estimate.channels[0].disturbance, estimate.channels[1].disturbance];
        diagnostics.wheel_slip = wheel_slip;
        diagnostics.grip = estimate.grip;
        estimate.slipping = slipping;
        // the adaptation learns from the next period's measurement only where the wheels' acceleration is
        // the robot's: not while a wheel slips, and not until the observer is fully engaged (at the
        // start the wheels spin, which looks like a light robot)
        estimate.adapting = !slipping && engaged >= 1.0;
        estimate.mean_torque = self.drive.advance(&mut estimate.drive, torque);
        estimate.command = torque;
        state.filtered = Some(filtered);
        state.diagnostics = diagnostics;
        state.steps += 1;
        torque
    }

    /// The estimator's predict-and-correct over the period that just ended, with this step's measurements.
    #[inline(always)]
    fn estimate(&self, e: &mut Estimate, pose: [f64; 3], velocity: [f64; 2], yaw_rate: Option<f64>) {
        let cfg = &self.config;
        let ts = cfg.ts;
        // until the steady gain's memory has filled, the estimate is the mean of the dead-reckoned
        // measurements so far (gain 1/n): started from one measurement and the steady gain alone, the law
        // would act on that one sample's noise for about 1/gain periods
        e.pose_samples = e.pose_samples.saturating_add(1);
        let growing = 1.0 / f64::from(e.pose_samples);
        let gains = cfg
            .estimator
            .as_ref()
            .map_or([1.0; 3], |c| c.pose_gain.map(|g| g.max(growing)));
        let tau = e.mean_torque;
        let step = self.predict(e, velocity, yaw_rate);
        if let Some(adaptation) = &cfg.adaptation {
            self.adapt(e, adaptation, tau);
        }
        // the tracks of the odometry's difference from the measurement
        for (k, track) in e.tracks.iter_mut().enumerate() {
            let difference = e.odometry_pose[k] - pose[k];
            let difference = if k == 2 { wrap_angle(difference) } else { difference };
            track.advance(&self.track_gains[k / 2], ts, |predicted| difference - predicted);
        }
        let slip = e.slip_rate();
        let predicted: [f64; 3] = std::array::from_fn(|k| e.pose[k] + step[k] - slip[k] * ts);
        let innovation = [
            pose[0] - predicted[0],
            pose[1] - predicted[1],
            wrap_angle(pose[2] - predicted[2]),
        ];
        e.pose = std::array::from_fn(|k| predicted[k] + gains[k] * innovation[k]);
        if yaw_rate.is_some() {
            // a heading that falls behind the measurement means a gyro reading low
            e.gyro_bias -= GYRO_BIAS_GAIN * innovation[2] / ts;
        }
        let slip_gain = cfg.estimator.as_ref().map_or(0.0, |c| c.slip_gain);
        if slip_gain > 0.0 {
            for (slip, innovation) in e.slip.iter_mut().zip(innovation) {
                *slip -= slip_gain * innovation / ts;
            }
        }
    }

    /// A period the step did not see (a late loop skipped it): the prediction alone, as dead reckoning.
    #[inline(always)]
    fn dead_reckon(&self, e: &mut Estimate, velocity: [f64; 2], yaw_rate: Option<f64>) {
        let step = self.predict(e, velocity, yaw_rate);
        let (slip, ts) = (e.slip_rate(), self.config.ts);
        e.pose = std::array::from_fn(|k| e.pose[k] + step[k] - slip[k] * ts);
    }

    /// The estimator's prediction over one period: the odometry channels and the odometry's own pose
    /// advance; returns the pose's dead-reckoned step [x, y, θ] of C.
    #[inline(always)]
    fn predict(&self, e: &mut Estimate, velocity: [f64; 2], yaw_rate: Option<f64>) -> [f64; 3] {
        let cfg = &self.config;
        let robot = &cfg.robot;
        let ts = cfg.ts;
        // the nominal (adapted) model's acceleration under the drive's mean torque of the period
        let (mass, inertia) = (robot.mass * e.scale[0], robot.inertia * e.scale[1]);
        let (v, omega) = (e.channels[0].rate, e.channels[1].rate);
        let (r, l, d) = (robot.wheel_radius, robot.half_track, robot.com_offset);
        let tau = e.mean_torque;
        let friction = cfg.friction.force(&Vector2::new(v, omega));
        // the centrifugal and Coriolis terms are products of the estimates themselves: unbounded, they could
        // run away together (ω̇ grows with −v ω, v̇ with ω²) faster than the measurements pull them back, so
        // the prediction is held to the physical accelerations and the filter stays a stable linear one
        let accel = [
            (((tau[0] + tau[1]) / r - friction[0]) / mass + d * omega * omega)
                .clamp(-bounds::MAX_ACCELERATION, bounds::MAX_ACCELERATION),
            ((l * (tau[0] - tau[1]) / r - mass * d * omega * v - friction[1]) / inertia)
                .clamp(-bounds::MAX_YAW_ACCELERATION, bounds::MAX_YAW_ACCELERATION),
        ];
        let increment = [velocity[0] * ts, velocity[1] * ts];
        e.odometry[0] += increment[0];
        e.odometry[1] += increment[1];
        e.channels[0].advance(&self.channel_gains[0], ts, accel[0], e.odometry[0]);
        let fuse_rate = cfg.estimator.as_ref().is_some_and(|c| c.gyro_fuses_rate);
        match yaw_rate.filter(|_| fuse_rate) {
            None => e.channels[1].advance(&self.channel_gains[1], ts, accel[1], e.odometry[1]),
            Some(rate) => e.channels[1].advance_with_rate(&self.rate_gain, ts, accel[1], e.odometry[1], rate),
        }
        // the heading turns by what the gyro saw, less its estimated bias, where there is one: the wheels'
        // yaw is fooled by slip, the gyro is not
        let turn = yaw_rate.map_or(increment[1], |rate| (rate - e.gyro_bias) * ts);
        let mid = e.pose[2] + 0.5 * turn;
        let (sin, cos) = mid.sin_cos();
        let a = robot.offset;
        let step = [
            increment[0] * cos - a * turn * sin,
            increment[0] * sin + a * turn * cos,
            turn,
        ];
        let odometry_step = if yaw_rate.is_some() {
            let (sin, cos) = (e.pose[2] + 0.5 * increment[1]).sin_cos();
            [
                increment[0] * cos - a * increment[1] * sin,
                increment[0] * sin + a * increment[1] * cos,
                increment[1],
            ]
        } else {
            step
        };
        for (pose, step) in e.odometry_pose.iter_mut().zip(odometry_step) {
            *pose += step;
        }
        step
    }

    /// Least squares of the odometry's acceleration on the drive's force and moment (see
    /// [`AdaptationConfig`]); `tau` is the drive's mean torque over the period just measured.
    #[inline(always)]
    fn adapt(&self, e: &mut Estimate, adaptation: &AdaptationConfig, tau: [f64; 2]) {
        let robot = &self.config.robot;
        let (r, l) = (robot.wheel_radius, robot.half_track);
        let force = [(tau[0] + tau[1]) / r, l * (tau[0] - tau[1]) / r];
        let nominal = [robot.mass, robot.inertia];
        let ts = self.config.ts;
        let forget = 1.0 - ts / adaptation.memory;
        let (low, high) = adaptation.bounds;
        for i in 0..2 {
            let (_, accel) = e.filter_travel[i].advance(e.odometry[i], adaptation.bandwidth, ts);
            let (filtered, _) = e.filter_force[i].advance(force[i], adaptation.bandwidth, ts);
            let phi = e.highpass_force[i].apply(filtered, self.highpass_share);
            let y = e.highpass_accel[i].apply(accel, self.highpass_share);
            if e.adapting && phi.abs() > adaptation.excitation[i] {
                let fit = &mut e.least_squares[i];
                fit.update(phi, y, forget, 1.0 / (high * nominal[i]), 1.0 / (low * nominal[i]));
                e.scale[i] = 1.0 / (fit.theta * nominal[i]);
            }
        }
    }

    /// The estimated slip of the body frame [forward m/s, yaw rad/s]: the pose filter's velocity bias
    /// of point C turned into the body frame (C's forward speed is v, its yaw rate ω).
    #[inline(always)]
    fn body_slip(&self, e: &Estimate) -> [f64; 2] {
        if e.slip == [0.0; 3] {
            return [0.0; 2];
        }
        let (sin, cos) = e.pose[2].sin_cos();
        [e.slip[0] * cos + e.slip[1] * sin, e.slip[2]]
    }

    /// The law on a given state. Returns the torque, the filter's next state, the diagnostics and the
    /// desired body acceleration (before any disturbance is cancelled). Without `corrections` this is
    /// exactly the law of spec section 2 (its arithmetic untouched, so that contract v1's figures stay).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn compute(
        &self,
        filtered: Option<Filtered>,
        pose: [f64; 3],
        velocity: [f64; 2],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        corrections: Option<Corrections>,
    ) -> ([f64; 2], Filtered, Diagnostics, [f64; 2]) {
        let cfg = &self.config;
        let robot = &cfg.robot;
        let w = cfg.heading_weight;
        let theta = pose[2];
        let v = Vector2::from(velocity);
        let q_d_dot = Vector3::from(ref_velocity);
        let c1 = Vector3::from(cfg.c1);
        let lam = Vector3::from(cfg.lam);

        let mut e1 = Vector3::new(pose[0] - ref_pose[0], pose[1] - ref_pose[1], pose[2] - ref_pose[2]);
        e1[2] = wrap_angle(e1[2]);
        let h = robot.kinematics(theta);
        let h_pinv = robot.kinematics_left_inverse(theta, w);
        let e1_dot = h * v - q_d_dot;

        // Virtual control α = H⁺(q̇_d − c1 e1), through T α̇_f + α_f = α discretised exactly.
        let feedforward = h_pinv * q_d_dot;
        let feedback = -(h_pinv * c1.component_mul(&e1));
        let alpha = feedforward + feedback;
        let a = self.filter_gain;
        let t = cfg.filter_time;
        let (next, alpha_f, alpha_f_rate) = match ref_accel {
            None => {
                let previous = match filtered {
                    None => alpha,
                    Some(Filtered::Whole(f)) => f,
                    Some(Filtered::FeedbackOnly(f)) => f + feedforward,
                };
                let f = previous + a * (alpha - previous);
                (Filtered::Whole(f), f, (alpha - f) / t)
            }
            Some(accel) => {
                let previous = match filtered {
                    None => feedback,
                    Some(Filtered::FeedbackOnly(f)) => f,
                    Some(Filtered::Whole(f)) => f - feedforward,
                };
                let f = previous + a * (feedback - previous);
                let feedforward_rate =
                    robot.kinematics_left_inverse_rate(theta, v[1], w) * q_d_dot + h_pinv * Vector3::from(accel);
                (
                    Filtered::FeedbackOnly(f),
                    f + feedforward,
                    feedforward_rate + (feedback - f) / t,
                )
            }
        };

        let e2 = v - alpha_f;
        let surface = lam.component_mul(&e1) + h * e2;

        let mut c3 = Vector3::from(cfg.c3);
        if let Some(gains) = &cfg.fuzzy {
            for axis in 0..3 {
                c3[axis] = gains[axis].evaluate(e1[axis], e1_dot[axis]);
            }
        }
        let phi = cfg.boundary_layer;
        let switching = surface.map(|s| if phi > 0.0 { (s / phi).clamp(-1.0, 1.0) } else { sign(s) });

        // Gτ = Ṡ_target − λė1 − Ḣe2 + Hα̇_f + HM̄⁻¹(C̄v + F̂), with Ṡ_target = −c2 sgn(S) − c3 S.
        let reaching = -(Vector3::from(cfg.c2).component_mul(&switching)) - c3.component_mul(&surface);
        let drift = robot.coriolis(v[1]) * v + cfg.friction.force(&v);
        let mut traction_limited = false;
        let (torque_demand, desired, mass_estimate) = match corrections {
            None => {
                let demand = reaching - lam.component_mul(&e1_dot) - robot.kinematics_rate(theta, v[1]) * e2
                    + h * alpha_f_rate
                    + h * (self.mass_matrix_inverse * drift);
                (
                    self.torque_map * (h_pinv * demand),
                    Vector2::zeros(),
                    [robot.mass, robot.inertia],
                )
            }
            Some(c) => {
                // the same law as force = M̂ (v̇_desired − d̂) + Ĉ v + F̂, with v̇_desired = H⁺_W (Ṡ_target − …)
                let demand =
                    reaching - lam.component_mul(&e1_dot) - robot.kinematics_rate(theta, v[1]) * e2 + h * alpha_f_rate;
                let mut desired = h_pinv * demand;
                let (mass, inertia) = (robot.mass * c.scale[0], robot.inertia * c.scale[1]);
                if let Some(traction) = cfg.traction.as_ref().filter(|t| c.grip < t.mu) {
                    let k = inertia / (mass * robot.half_track);
                    (desired, traction_limited) = clip_to_grip(desired, k, traction.acceleration(c.grip));
                }
                let coriolis = mass * robot.com_offset * v[1];
                let force = Vector2::new(
                    mass * (desired[0] - c.disturbance[0]) - coriolis * v[1],
                    inertia * (desired[1] - c.disturbance[1]) + coriolis * v[0],
                ) + cfg.friction.force(&v);
                (self.input_inverse * force, desired, [mass, inertia])
            }
        };

        let limited = torque_demand;
        let limit = cfg.torque_limit;
        let torque = [limited[0].clamp(-limit, limit), limited[1].clamp(-limit, limit)];
        let saturated = torque[0] != limited[0] || torque[1] != limited[1];
        let diagnostics = Diagnostics {
            tracking_error: e1.into(),
            error_rate: e1_dot.into(),
            surface: surface.into(),
            c3: c3.into(),
            alpha_f: alpha_f.into(),
            alpha_f_rate: alpha_f_rate.into(),
            torque_demand: torque_demand.into(),
            saturated,
            pose_estimate: pose,
            velocity_estimate: velocity,
            disturbance: [0.0; 2],
            mass_estimate,
            traction_limited,
            wheel_slip: [0.0; 2],
            grip: corrections.map_or(0.0, |c| c.grip),
        };
        (torque, next, diagnostics, desired.into())
    }
}

/// Each wheel's share `v̇ ± k ω̇` of a desired body acceleration clipped to ±`bound` on its own (as a
/// torque limit clips each wheel); whether anything was clipped.
fn clip_to_grip(desired: Vector2<f64>, k: f64, bound: f64) -> (Vector2<f64>, bool) {
    let right = desired[0] + k * desired[1];
    let left = desired[0] - k * desired[1];
    let (r, l) = (right.clamp(-bound, bound), left.clamp(-bound, bound));
    if r == right && l == left {
        return (desired, false);
    }
    (Vector2::new(0.5 * (r + l), 0.5 * (r - l) / k), true)
}

fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// One robot's controller: the law plus its state.
#[derive(Debug, Clone)]
pub struct Controller {
    law: Law,
    state: ControllerState,
}

impl Controller {
    pub fn new(config: ControllerConfig) -> Result<Self, ParameterError> {
        Ok(Self {
            law: Law::new(config)?,
            state: ControllerState::default(),
        })
    }

    /// Wheel torques [τ_right, τ_left], N·m. See [`Law::step`].
    pub fn step(
        &mut self,
        pose: [f64; 3],
        velocity: [f64; 2],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
    ) -> Result<[f64; 2], ParameterError> {
        self.step_with(pose, velocity, ref_pose, ref_velocity, ref_accel, None, 1)
    }

    /// [`Controller::step`] with an IMU's yaw rate (rad/s) where there is one, fused by the estimator, and
    /// the control periods since the previous step (1 on time; see [`Law::step`]).
    #[allow(clippy::too_many_arguments)]
    pub fn step_with(
        &mut self,
        pose: [f64; 3],
        velocity: [f64; 2],
        ref_pose: [f64; 3],
        ref_velocity: [f64; 3],
        ref_accel: Option<[f64; 3]>,
        yaw_rate: Option<f64>,
        periods: u32,
    ) -> Result<[f64; 2], ParameterError> {
        self.law.step(
            &mut self.state,
            pose,
            velocity,
            ref_pose,
            ref_velocity,
            ref_accel,
            yaw_rate,
            periods,
        )
    }

    /// Forgets the filter, the estimator and the adaptation, as before the first step.
    pub fn reset(&mut self) {
        self.state = ControllerState::default();
    }

    pub fn state(&self) -> &ControllerState {
        &self.state
    }

    pub fn config(&self) -> &ControllerConfig {
        self.law.config()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix3, Matrix3x2};

    const START: [f64; 3] = [0.05, -0.05, 0.05];

    /// Drives the v2 controller along x at 0.5 m/s, measured exactly; at step 200 the loop is `late`
    /// periods late; returns how far the estimate then trails the measurement, m.
    fn estimate_lag_after_a_late_step(late: u32, periods: u32) -> f64 {
        let mut c = Controller::new(ControllerConfig::v2()).unwrap();
        let (v, ts) = (0.5, c.config().ts);
        let mut k = 0u32;
        for step in 0..201 {
            k += if step == 200 { late } else { 1 };
            let pose = [v * ts * k as f64, 0.0, 0.0];
            let p = if step == 200 { periods } else { 1 };
            c.step_with(pose, [v, 0.0], pose, [v, 0.0, 0.0], None, None, p).unwrap();
        }
        pose_estimate_x(&c) - v * ts * k as f64
    }

    fn pose_estimate_x(c: &Controller) -> f64 {
        c.state().estimate.as_ref().unwrap().pose[0]
    }

    #[test]
    fn a_late_step_dead_reckons_the_periods_it_missed() {
        // five periods late: told so, the estimate stays on the measurement; taken for one period, it
        // trails by the four periods' travel less what one correction pulls back (v·4·Ts = 1 mm)
        let told = estimate_lag_after_a_late_step(5, 5);
        let untold = estimate_lag_after_a_late_step(5, 1);
        assert!(told.abs() < 2e-5, "told: {told}");
        assert!(untold < -5e-4, "untold: {untold}");
        let c = Controller::new(ControllerConfig::v2()).unwrap();
        let mut state = ControllerState::default();
        for bad in [0, MAX_LATE_PERIODS + 1] {
            let err = c
                .law
                .step(&mut state, START, [0.0; 2], [0.0; 3], [0.0; 3], None, None, bad)
                .unwrap_err();
            assert_eq!(err.argument, "periods");
        }
        assert_eq!(state, ControllerState::default());
    }

    #[test]
    fn the_first_pose_measurements_are_averaged_not_trusted_one_by_one() {
        // at rest, the first measurement 1 mrad off in heading, the next nine exact: the estimate is their
        // mean (0.1 mrad), where the steady gain alone would still hold 0.98⁹ of the first (0.83 mrad)
        let mut c = Controller::new(ControllerConfig::v2()).unwrap();
        for step in 0..10 {
            let theta = if step == 0 { 1e-3 } else { 0.0 };
            c.step([0.0, 0.0, theta], [0.0; 2], [0.0; 3], [0.0; 3], None).unwrap();
        }
        let heading = c.state().estimate.as_ref().unwrap().pose[2];
        assert!((heading - 1e-4).abs() < 2e-5, "heading estimate {heading}");
        // once the steady gain's memory (1/0.02 periods) has filled, each measurement takes that gain
        for _ in 10..200 {
            c.step([0.0; 3], [0.0; 2], [0.0; 3], [0.0; 3], None).unwrap();
        }
        let before = c.state().estimate.as_ref().unwrap().pose[2];
        c.step([0.0, 0.0, 1e-3], [0.0; 2], [0.0; 3], [0.0; 3], None).unwrap();
        let after = c.state().estimate.as_ref().unwrap().pose[2];
        assert!(
            ((after - before) - 0.02 * (1e-3 - before)).abs() < 2e-6,
            "step {}",
            after - before
        );
    }

    #[test]
    fn torque_map_is_the_general_weighted_left_inverse_of_g() {
        let law = Law::new(ControllerConfig {
            heading_weight: 0.07,
            ..ControllerConfig::paper()
        })
        .unwrap();
        let robot = law.config().robot;
        let theta = 1.1;
        let h: Matrix3x2<f64> = robot.kinematics(theta);
        let g = h * robot.mass_matrix().try_inverse().unwrap() * robot.input_matrix();
        let w = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 0.07));
        let general = (g.transpose() * w * g).try_inverse().unwrap() * g.transpose() * w;
        let closed = law.torque_map * robot.kinematics_left_inverse(theta, 0.07);
        assert!((general - closed).norm() < 1e-9 * general.norm());
    }

    #[test]
    fn first_step_initialises_the_filter_with_alpha() {
        let mut c = Controller::new(ControllerConfig::default()).unwrap();
        c.step(START, [0.0, 0.0], [0.0; 3], [0.3, 0.1, 0.2], None).unwrap();
        let d = c.state().diagnostics;
        // α_f = α at the first step, so α̇_f = 0
        assert_eq!(d.alpha_f_rate, [0.0, 0.0]);
    }

    #[test]
    fn saturation_clips_and_is_reported() {
        let mut c = Controller::new(ControllerConfig {
            torque_limit: 0.5,
            ..ControllerConfig::default()
        })
        .unwrap();
        let tau = c.step([1.0, -1.0, 0.5], [0.0, 0.0], [0.0; 3], [0.0; 3], None).unwrap();
        assert!(tau.iter().all(|t| t.abs() <= 0.5));
        assert!(c.state().diagnostics.saturated);
        assert!(c.state().diagnostics.torque_demand.iter().any(|t| t.abs() > 0.5));
    }

    #[test]
    fn a_rejected_step_leaves_the_state_unchanged() {
        let mut c = Controller::new(ControllerConfig::default()).unwrap();
        c.step(START, [0.1, 0.0], [0.0; 3], [0.0; 3], None).unwrap();
        let before = *c.state();
        let err = c
            .step([f64::NAN, 0.0, 0.0], [0.1, 0.0], [0.0; 3], [0.0; 3], None)
            .unwrap_err();
        assert_eq!(err.argument, "pose[0]");
        assert_eq!(*c.state(), before);
    }

    #[test]
    fn fixed_gain_is_used_without_fuzzy() {
        let cfg = ControllerConfig {
            fuzzy: None,
            c3: [12.0, 13.0, 14.0],
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(cfg).unwrap();
        c.step(START, [0.0, 0.0], [0.0; 3], [0.0; 3], None).unwrap();
        assert_eq!(c.state().diagnostics.c3, [12.0, 13.0, 14.0]);
    }

    #[test]
    fn invalid_gains_name_the_axis() {
        let cfg = ControllerConfig {
            lam: [1.0, -2.0, 1.0],
            ..ControllerConfig::default()
        };
        assert_eq!(Controller::new(cfg).unwrap_err().argument, "lam[y]");
    }

    #[test]
    fn batch_matches_single_controllers() {
        let cfg = ControllerConfig::default();
        let mut batch = BatchController::new(3, cfg.clone()).unwrap();
        let mut singles: Vec<_> = (0..3).map(|_| Controller::new(cfg.clone()).unwrap()).collect();
        let mut out = [[0.0; 2]; 3];
        for k in 0..50 {
            let t = k as f64 * 0.01;
            let poses: Vec<[f64; 3]> = (0..3).map(|i| [0.01 * i as f64 + t, -0.02, 0.1 * t]).collect();
            let vels: Vec<[f64; 2]> = (0..3).map(|i| [0.1 * i as f64, 0.2]).collect();
            let refs = vec![[t, 0.0, 0.0]; 3];
            let ref_vels = vec![[1.0, 0.0, 0.0]; 3];
            batch.step(&poses, &vels, &refs, &ref_vels, None, &mut out).unwrap();
            for i in 0..3 {
                let tau = singles[i].step(poses[i], vels[i], refs[i], ref_vels[i], None).unwrap();
                assert_eq!(tau, out[i]);
            }
        }
    }

    #[test]
    fn switching_feedforward_mode_keeps_the_filter_output_continuous() {
        let mut c = Controller::new(ControllerConfig::tuned()).unwrap();
        let (pose, vel, reference, ref_vel) = ([0.02, -0.01, 0.1], [0.3, 0.2], [0.0, 0.0, 0.05], [0.3, 0.0, 0.1]);
        c.step(pose, vel, reference, ref_vel, None).unwrap();
        let before = c.state().diagnostics.alpha_f;
        c.step(pose, vel, reference, ref_vel, Some([0.0; 3])).unwrap();
        let after = c.state().diagnostics.alpha_f;
        // α is constant here and the filter sits on it, so neither representation may move α_f
        assert!((before[0] - after[0]).abs() < 1e-12 && (before[1] - after[1]).abs() < 1e-12);
        c.step(pose, vel, reference, ref_vel, None).unwrap();
        let back = c.state().diagnostics.alpha_f;
        assert!((back[0] - after[0]).abs() < 1e-12 && (back[1] - after[1]).abs() < 1e-12);
    }

    /// Closed loop on the exact nominal model, no saturation: the sliding law must drive the error down.
    #[test]
    fn tracks_a_straight_line_on_the_nominal_model() {
        let cfg = ControllerConfig {
            heading_weight: 0.01,
            torque_limit: 1e6,
            ..ControllerConfig::tuned()
        };
        let robot = cfg.robot;
        let mut c = Controller::new(cfg).unwrap();
        let (mut q, mut v) = (Vector3::new(0.05, -0.05, 0.05), Vector2::zeros());
        let speed = 0.5;
        let dt = 0.001;
        for k in 0..3000 {
            let t = k as f64 * dt;
            let tau = c
                .step(q.into(), v.into(), [speed * t, 0.0, 0.0], [speed, 0.0, 0.0], None)
                .unwrap();
            let accel = robot.acceleration(v, Vector2::from(tau), Vector2::zeros());
            q += robot.kinematics(q[2]) * v * dt;
            v += accel * dt;
        }
        let t = 3000.0 * dt;
        assert!((q[0] - speed * t).abs() < 2e-3 && q[1].abs() < 2e-3, "final pose {q:?}");
    }

    #[test]
    fn the_grip_clip_bounds_each_wheel_and_keeps_what_fits() {
        // v̇ = 4, ω̇ = 20, k = 0.2: wheels ask 8 and 0; the right one is clipped to 5, the left keeps 0
        let (clipped, limited) = clip_to_grip(Vector2::new(4.0, 20.0), 0.2, 5.0);
        assert!(limited);
        assert!(
            (clipped[0] - 2.5).abs() < 1e-15 && (clipped[1] - 12.5).abs() < 1e-12,
            "{clipped:?}"
        );
        let (same, limited) = clip_to_grip(Vector2::new(1.0, -3.0), 0.2, 5.0);
        assert!(!limited && same == Vector2::new(1.0, -3.0));
    }

    #[test]
    fn the_traction_bound_rests_at_the_design_grip() {
        // without slip the grip estimate stays at the design floor's, where the torque limit rules
        let mut c = Controller::new(ControllerConfig {
            traction: Some(TractionLimit::default()),
            ..ControllerConfig::v2()
        })
        .unwrap();
        c.step([0.3, -0.2, 0.4], [0.0, 0.0], [0.0; 3], [1.0, 0.5, 0.3], None)
            .unwrap();
        let d = c.state().diagnostics;
        assert!(!d.traction_limited && d.grip == TractionLimit::default().mu);
    }

    #[test]
    fn the_estimate_is_nearer_the_truth_than_the_measurement_in_the_v2_loop() {
        use crate::plant::{Plant, PlantParams};
        use crate::simulation::{ClosedLoop, Contract, CoreLaw, LoopConfig, MetricsConfig, ReferenceSample};
        let samples = 3001;
        let w = 2.0 * std::f64::consts::PI / 5.0;
        let lead = 0.05f64.asin();
        let times: Vec<f64> = (0..samples).map(|k| k as f64 * 1e-3).collect();
        let reference: Vec<ReferenceSample> = times
            .iter()
            .map(|&t| {
                let phi = w * t + std::f64::consts::FRAC_PI_2;
                let (s, c) = phi.sin_cos();
                ReferenceSample {
                    pose: [1.0 + c, 1.0 + s, phi + std::f64::consts::FRAC_PI_2 - lead],
                    velocity: [-w * s, w * c, w],
                    accel: [-w * w * c, -w * w * s, 0.0],
                }
            })
            .collect();
        let start = reference[0].pose;
        let plant = Plant::new(
            PlantParams::default(),
            &[[start[0] + 0.05, start[1] - 0.05, start[2] + 0.05]],
        )
        .unwrap();
        let config = LoopConfig {
            contract: Contract::V2,
            metrics: MetricsConfig {
                window: (0.0, 3.0),
                ..MetricsConfig::default()
            },
            ..LoopConfig::default()
        };
        let mut sim = ClosedLoop::new(config, vec![plant], reference, times).unwrap();
        let mut controller = BatchController::new(1, ControllerConfig::v2()).unwrap();
        // a deterministic stand-in for unit normal noise (uniform on ±√3, σ = 1)
        let mut seed = 12345u64;
        let mut noise = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 3f64.sqrt()
        };
        let (mut estimate_sq, mut measured_sq, mut speed_sq) = (0.0, 0.0, 0.0);
        for k in 0..samples {
            let n = [noise(), noise(), noise()];
            let truth = sim.plants()[0].pose_c(0);
            let true_speed = sim.plants()[0].states()[0][3];
            sim.run(&mut CoreLaw::new(&mut controller, true), &[n], None).unwrap();
            if k > 1000 {
                let d = controller.states()[0].diagnostics;
                estimate_sq += (d.pose_estimate[0] - truth[0]).powi(2) + (d.pose_estimate[1] - truth[1]).powi(2);
                measured_sq += (0.5e-3 * n[0]).powi(2) + (0.5e-3 * n[1]).powi(2);
                speed_sq += (d.velocity_estimate[0] - true_speed).powi(2);
            }
        }
        let count = (samples - 1001) as f64;
        assert!(estimate_sq < 0.1 * measured_sq, "{estimate_sq} vs {measured_sq}");
        // the encoders' differenced speed has ±31 mm/s of quantisation; the estimate far less
        assert!((speed_sq / count).sqrt() < 0.01, "{}", (speed_sq / count).sqrt());
    }
}
