//! The state estimator and model adaptation inside a controller step: what lets the law work on a
//! filtered state instead of the raw measurements, without any input beyond today's.
//!
//! **Odometry.** The measured body velocity `[v, ω]` of the contracts' sensors is wheel-encoder counts
//! differenced over Ts, so `v Ts` and `ω Ts` are exact increments of quantised wheel travel: summed, they
//! give the forward travel `p = r(φ_R + φ_L)/2` and the wheel yaw `ψ = r(φ_R − φ_L)/(2L)` to one tick
//! (6 µm, 21 µrad), whereas differencing them again gives speeds with 31 mm/s of quantisation noise. Each
//! of the two channels gets a steady-state Kalman filter on the summed position with state
//! `[position, rate, disturbance acceleration]`; its input is the acceleration the nominal model
//! predicts from the torque that the drive is applying. The controller knows its own drive: a command is
//! applied `delay` periods late through a first-order lag (contract v2: one period, 2 ms), and the filter
//! uses the lag's exact mean over each period. The gains come from the discrete Riccati equation at
//! construction (no matrix work per step). The disturbance state absorbs what the model gets wrong
//! (friction, a load, the wheels' inertia, torque disturbances); the law can cancel it
//! (`compensate`), which is a disturbance observer.
//!
//! **Pose.** A second-order complementary filter: the estimate is dead-reckoned by the odometry
//! increments (exact to a tick) less an estimated velocity bias, and pulled towards the measured pose by
//! `pose_gain` per period, which averages the pose noise over about `1/pose_gain` periods while the
//! odometry carries the motion. Until that many measurements have come in, the gain is 1/n for the n-th
//! (the mean of the dead-reckoned measurements so far): from the first measurement and the steady gain
//! alone the law acts on that one sample's noise for about 50 ms (in the room experiment's start, a turn
//! in place, up to 1.1 mrad of heading error). The bias learns from the same innovation (`slip_gain`):
//! it is how fast the wheels' odometry outruns the ground, i.e. the wheels' slip, which the encoders
//! cannot see. The law gets the wheels' velocity less that slip, and while a wheel slips the odometry
//! channels' disturbance estimate is held (a spinning wheel's acceleration is not the robot's).
//!
//! **Slip.** The encoders see the wheels, not the ground. Point C dead-reckoned by the odometry alone,
//! less the measured pose, is tracked by a constant-velocity filter per axis (about 30 rad/s): its rate is
//! how fast the wheels outrun the ground (the filter is linear and sees only the difference, so the
//! robot's own acceleration does not show). Beyond `slip_threshold` a wheel slips (an option, off by
//! default).
//!
//! The observer starts cancelling only once point C is near its reference (`engage_radius`): at the start
//! of the contracts' runs the robot stands still 5 cm off a reference moving at 1.26 m/s, the wheels spin,
//! and the acceleration the observer then sees is the spinning wheel's, not the robot's.
//!
//! **Adaptation.** Recursive least squares of the odometry's acceleration on the force and moment the
//! drive applied ([`AdaptationConfig`]), both seen through one state-variable filter and high-passed,
//! with a memory of about a second and a projection onto [0.2, 10] times the nominal values (2–100 kg
//! for the nominal 10 kg). It learns only while the observer is engaged and no wheel slips, and only from
//! periods whose filtered force rises above `excitation`. Measured under v2: on a straight line whose
//! speed surges 0.5 ± 0.3 m/s at 1 Hz it takes a 10 → 30 kg load step to within 10 % in 1.15 s with no
//! loss of tracking (`closed_loop_tests`); on the paper circle, at constant speed, the only excitation
//! is the loop's reaction to its own noise, which biases any closed-loop estimate (to 14.5 kg on paper-a,
//! to the 100 kg bound on paper-b50, where the unmeasured disturbance torque adds its own bias), so it is
//! off in preset v2, where the disturbance observer already carries the mass error.
//!
//! **IMU.** A step may bring an IMU's yaw rate: the heading is then dead-reckoned by the gyro less its
//! bias (learnt from the heading's innovation), which a slipping wheel cannot fool.

use crate::error::{require_non_negative, require_positive, ParameterError};

/// The longest command delay the estimator's drive model holds, periods.
pub const MAX_DRIVE_DELAY: usize = 4;

/// What the estimator knows and how much it trusts each source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorConfig {
    /// Periods between a command and the start of its effect (the controller's model of its drive).
    pub drive_delay: usize,
    /// Time constant of the drive's first-order lag, s.
    pub drive_lag: f64,
    /// σ the filter assumes for the summed forward travel, m (the wheel yaw's is this over L). The
    /// encoders' quantisation alone is r·2π/ticks/√24 = 6.4 µm at 12000 ticks; assuming more lowers the
    /// velocity estimate's bandwidth (about 1 kHz at the quantisation, a few hundred rad/s at 3×), which
    /// the chattering bound needs.
    pub odometry_noise: f64,
    /// Spectral density of the white acceleration the filter allows, [forward m/s², yaw rad/s²] per √Hz.
    pub accel_noise: [f64; 2],
    /// Spectral density of the disturbance acceleration's random walk, [m/s³, rad/s³] per √Hz.
    pub disturbance_noise: [f64; 2],
    /// Share of the pose innovation taken per period, [x, y, θ] (0 < g ≤ 1; 1 is the raw measurement).
    pub pose_gain: [f64; 3],
    /// Share of the pose innovation per period that the odometry's velocity bias (the wheels' slip)
    /// learns; 0 (the default) takes the odometry as slip-free. About `pose_gain²/4` damps the pair
    /// critically. Measured under v2 even 1e-5 costs millimetres on the dry floor (the bias learns the
    /// contact's small steady creep and the tracking transients), so it is off.
    pub slip_gain: f64,
    /// A wheel counts as slipping when the odometry outruns the measured pose by more than this (m/s of
    /// wheel surface); then the law takes the odometry's velocity less that slip, the dead reckoning takes
    /// the slip out and the disturbance estimate is dropped. 0 (the default) never detects slip: measured
    /// under v2, detection alone lets the law push a spinning wheel harder (it sees the slow body rather
    /// than the fast wheel), so it needs the traction bound, which is not ready (see `TractionLimit`).
    pub slip_threshold: f64,
    /// Spectral density of the white acceleration the pose-velocity filter allows, m/s² per √Hz (sets
    /// its bandwidth: 0.03 gives about 30 rad/s and 5 mm/s of noise from 0.5 mm of pose noise).
    pub pose_accel_noise: f64,
    /// σ of an IMU's yaw-rate reading, rad/s per sample (the simulator's gyro: 2 mrad/s of white noise
    /// on a bias of about 1 mrad/s). On the steps given a yaw rate the heading is dead-reckoned by the
    /// gyro less its bias (learnt from the heading's innovation), which a slipping wheel cannot fool, and
    /// with `gyro_fuses_rate` the yaw channel fuses the rate with the wheel yaw.
    pub gyro_noise: f64,
    /// Whether the gyro's rate also goes into the yaw channel (the ω the law feeds back). Off: measured
    /// under v2 it diverges paper-a from the start, whatever the yaw observer's speed (walk densities
    /// 0.006–0.6): at the start the wheels spin, the gyro shows the body's slow turn, and the law pushes the
    /// spinning wheels harder; fed the wheels' own yaw rate, the law backs off a spinning wheel by
    /// itself. The heading's dead reckoning uses the gyro either way.
    pub gyro_fuses_rate: bool,
    /// Spectral density of the yaw disturbance's random walk on the steps with a gyro, rad/s³ per √Hz:
    /// with the gyro's rate the disturbance would otherwise be learnt within a few periods, and a yaw
    /// observer that fast, behind the drive's delay, fights the loop's own response.
    pub gyro_disturbance_noise: f64,
    /// Whether the law cancels the estimated disturbance acceleration.
    pub compensate: bool,
    /// The cancellation is full within this distance of point C from its reference (m) and fades out
    /// to none at twice it; 0 cancels always.
    pub engage_radius: f64,
}

impl Default for EstimatorConfig {
    /// Contract v2's drive; filter weights chosen under v2 with `examples/v2_design.rs`: the forward
    /// disturbance pole near 50 rad/s, the yaw one near 1 rad/s (a faster yaw observer costs heading on
    /// the 50 kg case).
    fn default() -> Self {
        Self {
            drive_delay: 1,
            drive_lag: 0.002,
            // about 6× the quantisation of 12000-tick encoders on r = 0.06 m wheels. Measured under v2
            // (seeds 0–9): 1.92e-5 (3×) chattered 0.42 N·m per period in the room experiment against 0.25
            // here, and 0.225 / 0.276 on paper-a / paper-b50 against 0.157 / 0.188, errors unchanged; the
            // loop loses paper-a between 8e-5 (holds) and 1e-4 (diverges), so this keeps a 2× margin.
            odometry_noise: 4e-5,
            accel_noise: [2.0, 6.0],
            disturbance_noise: [100.0, 6.0],
            pose_gain: [0.02, 0.02, 0.02],
            slip_gain: 0.0,
            slip_threshold: 0.0,
            pose_accel_noise: 0.03,
            gyro_noise: 0.002,
            gyro_fuses_rate: false,
            gyro_disturbance_noise: 0.06,
            compensate: true,
            engage_radius: 0.01,
        }
    }
}

impl EstimatorConfig {
    pub fn validate(&self) -> Result<(), ParameterError> {
        if self.drive_delay > MAX_DRIVE_DELAY {
            return Err(ParameterError::new(
                "drive_delay",
                format!("must be at most {MAX_DRIVE_DELAY} periods, got {}", self.drive_delay),
            ));
        }
        require_non_negative("drive_lag", self.drive_lag)?;
        require_positive("odometry_noise", self.odometry_noise)?;
        for (name, values) in [
            ("accel_noise", self.accel_noise),
            ("disturbance_noise", self.disturbance_noise),
        ] {
            for (axis, v) in ["v", "omega"].iter().zip(values) {
                require_positive(&format!("{name}[{axis}]"), v)?;
            }
        }
        require_non_negative("slip_gain", self.slip_gain)?;
        require_non_negative("engage_radius", self.engage_radius)?;
        require_non_negative("slip_threshold", self.slip_threshold)?;
        require_positive("pose_accel_noise", self.pose_accel_noise)?;
        require_positive("gyro_noise", self.gyro_noise)?;
        require_positive("gyro_disturbance_noise", self.gyro_disturbance_noise)?;
        if self.slip_gain > 0.25 {
            return Err(ParameterError::new(
                "slip_gain",
                format!("must be <= 0.25, got {}", self.slip_gain),
            ));
        }
        for (axis, g) in ["x", "y", "theta"].iter().zip(self.pose_gain) {
            require_positive(&format!("pose_gain[{axis}]"), g)?;
            if g > 1.0 {
                return Err(ParameterError::new(
                    format!("pose_gain[{axis}]"),
                    format!("must be <= 1, got {g}"),
                ));
            }
        }
        Ok(())
    }
}

/// How the nominal mass and yaw inertia are adapted: recursive least squares of the odometry's measured
/// acceleration on the force (and moment) the drive applied, `a = F / m`, both seen through one
/// state-variable filter (so the acceleration needs no differentiation and owes nothing to the model
/// being adapted) and high-passed, so that what the model does not hold (friction, a load's constant
/// pull, the centrifugal term on a circle) drops out. The regressor is the drive's own output (its mean
/// torque over the period, through the modelled delay and lag), not the law's desire, so the estimate
/// does not chase the law's reaction to noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptationConfig {
    /// Memory of the least squares (forgetting time constant), s: a load step is taken up within about
    /// this, given excitation.
    pub memory: f64,
    /// Smallest high-passed force (N) and moment (N·m) that updates the estimate: below it the drive's
    /// excitation does not rise above the acceleration estimate's noise.
    pub excitation: [f64; 2],
    /// Corner of the high-pass filter on the force and the acceleration, rad/s.
    pub highpass: f64,
    /// Corner ω of the state-variable filter ω²/(s + ω)² through which both are seen, rad/s.
    pub bandwidth: f64,
    /// The estimate stays within these multiples of the nominal value (a projection: with the nominal
    /// 10 kg, [2, 100] kg).
    pub bounds: (f64, f64),
}

impl Default for AdaptationConfig {
    fn default() -> Self {
        Self {
            memory: 1.0,
            excitation: [5.0, 0.5],
            highpass: 3.0,
            bandwidth: 20.0,
            bounds: (0.2, 10.0),
        }
    }
}

impl AdaptationConfig {
    pub fn validate(&self) -> Result<(), ParameterError> {
        require_positive("adaptation_memory", self.memory)?;
        require_non_negative("adaptation_excitation[mass]", self.excitation[0])?;
        require_non_negative("adaptation_excitation[inertia]", self.excitation[1])?;
        require_positive("adaptation_highpass", self.highpass)?;
        require_positive("adaptation_bandwidth", self.bandwidth)?;
        require_positive("adaptation_bounds[0]", self.bounds.0)?;
        if !(self.bounds.1.is_finite()
            && self.bounds.1 >= self.bounds.0
            && self.bounds.0 <= 1.0
            && self.bounds.1 >= 1.0)
        {
            return Err(ParameterError::new(
                "adaptation_bounds",
                format!("need lower <= 1 <= upper, got {:?}", self.bounds),
            ));
        }
        Ok(())
    }
}

/// A second-order state-variable filter `ω² / (s + ω)²`: applied to the odometry's summed travel it gives
/// that travel's acceleration seen through the filter, with no differentiation of the quantised counts
/// and nothing of the channel filter's model in it; applied to the drive's force it gives the regressor
/// the same filter sees.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateVariableFilter {
    pub value: f64,
    pub rate: f64,
}

impl StateVariableFilter {
    /// Advances by `ts` with input `x`; returns (filtered input, its second derivative) before the step.
    #[inline(always)]
    pub fn advance(&mut self, x: f64, omega: f64, ts: f64) -> (f64, f64) {
        let accel = omega * omega * (x - self.value) - 2.0 * omega * self.rate;
        let out = (self.value, accel);
        self.rate += ts * accel;
        self.value += ts * self.rate;
        out
    }
}

/// One scalar recursive least squares `y = φ θ` with forgetting: θ the inverse mass (or inertia).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeastSquares {
    pub theta: f64,
    pub covariance: f64,
}

impl LeastSquares {
    pub fn new(theta: f64) -> Self {
        Self { theta, covariance: 1.0 }
    }

    /// One update with forgetting factor `forget` (< 1); θ is then projected onto `[low, high]`.
    #[inline(always)]
    pub fn update(&mut self, phi: f64, y: f64, forget: f64, low: f64, high: f64) {
        let p = self.covariance;
        let gain = p * phi / (forget + phi * phi * p);
        self.theta = (self.theta + gain * (y - phi * self.theta)).clamp(low, high);
        self.covariance = ((p - gain * phi * p) / forget).min(1.0);
    }
}

/// Steady-state Kalman gain of one odometry channel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelGain {
    pub gain: [f64; 3],
}

/// The Kalman prediction of one channel's covariance over a period, `F P Fᵀ + Q`, for state [p, ṗ, d]:
/// white acceleration (`qa`, density² / Ts) enters through [Ts²/2, Ts, 0], the disturbance's random walk
/// (`qd`, density² · Ts) through [0, 0, 1].
fn predict_covariance(p: &[[f64; 3]; 3], ts: f64, qa: f64, qd: f64) -> [[f64; 3]; 3] {
    let f = [[1.0, ts, 0.5 * ts * ts], [0.0, 1.0, ts], [0.0, 0.0, 1.0]];
    let g = [0.5 * ts * ts, ts, 0.0];
    let mut fp = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            fp[i][j] = (0..3).map(|k| f[i][k] * p[k][j]).sum();
        }
    }
    let mut next = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            next[i][j] = (0..3).map(|k| fp[i][k] * f[j][k]).sum::<f64>() + qa * g[i] * g[j];
        }
    }
    next[2][2] += qd;
    next
}

impl ChannelGain {
    /// The steady-state gain for state [p, ṗ, d] with p measured (σ `measurement`), white acceleration
    /// of density `accel` and a disturbance random walk of density `walk`, period `ts`: the discrete
    /// Riccati equation iterated to its fixed point.
    pub fn steady_state(ts: f64, measurement: f64, accel: f64, walk: f64) -> Self {
        let qa = accel * accel / ts;
        let qd = walk * walk * ts;
        let r = measurement * measurement;
        let mut p = [[0.0; 3]; 3];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        let mut gain = [0.0; 3];
        for _ in 0..200_000 {
            let next = predict_covariance(&p, ts, qa, qd);
            // update with p measured
            let s = next[0][0] + r;
            let k = [next[0][0] / s, next[1][0] / s, next[2][0] / s];
            let mut updated = next;
            for i in 0..3 {
                for j in 0..3 {
                    updated[i][j] = next[i][j] - k[i] * next[0][j];
                }
            }
            let change = (0..3).map(|i| (k[i] - gain[i]).abs()).fold(0.0, f64::max);
            gain = k;
            p = updated;
            if change < 1e-15 {
                break;
            }
        }
        Self { gain }
    }
}

/// Steady-state Kalman gain of one odometry channel that also measures its rate (an IMU's yaw rate):
/// `gain[i] = [from the position innovation, from the rate innovation]` for state [p, ṗ, d].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateChannelGain {
    pub gain: [[f64; 2]; 3],
}

impl RateChannelGain {
    /// As [`ChannelGain::steady_state`], with the rate measured too (σ `rate_noise`).
    pub fn steady_state(ts: f64, measurement: f64, rate_noise: f64, accel: f64, walk: f64) -> Self {
        let (qa, qd) = (accel * accel / ts, walk * walk * ts);
        let r = [measurement * measurement, rate_noise * rate_noise];
        let mut p = [[0.0; 3]; 3];
        for (i, row) in p.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        let mut gain = [[0.0; 2]; 3];
        for _ in 0..200_000 {
            let next = predict_covariance(&p, ts, qa, qd);
            // S = H P Hᵀ + R with H selecting [p, ṗ]; K = P Hᵀ S⁻¹
            let s = [[next[0][0] + r[0], next[0][1]], [next[1][0], next[1][1] + r[1]]];
            let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            let inverse = [[s[1][1] / det, -s[0][1] / det], [-s[1][0] / det, s[0][0] / det]];
            let mut k = [[0.0; 2]; 3];
            for (i, row) in k.iter_mut().enumerate() {
                for (j, value) in row.iter_mut().enumerate() {
                    *value = next[i][0] * inverse[0][j] + next[i][1] * inverse[1][j];
                }
            }
            let mut updated = next;
            for i in 0..3 {
                for j in 0..3 {
                    updated[i][j] = next[i][j] - k[i][0] * next[0][j] - k[i][1] * next[1][j];
                }
            }
            let change = (0..3)
                .flat_map(|i| (0..2).map(move |j| (i, j)))
                .map(|(i, j)| (k[i][j] - gain[i][j]).abs())
                .fold(0.0, f64::max);
            gain = k;
            p = updated;
            if change < 1e-15 {
                break;
            }
        }
        Self { gain }
    }
}

/// Steady-state Kalman gain of a constant-velocity filter on one measured coordinate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackGain {
    pub gain: [f64; 2],
}

impl TrackGain {
    /// For white acceleration of density `accel` and a measurement of σ `measurement`, period `ts`.
    pub fn steady_state(ts: f64, measurement: f64, accel: f64) -> Self {
        let q = accel * accel / ts;
        let g = [0.5 * ts * ts, ts];
        let r = measurement * measurement;
        let mut p = [[1.0, 0.0], [0.0, 1.0]];
        let mut gain = [0.0; 2];
        for _ in 0..200_000 {
            // P = F P Fᵀ + Q with F = [[1, ts], [0, 1]]
            let p00 = p[0][0] + ts * (p[1][0] + p[0][1]) + ts * ts * p[1][1] + q * g[0] * g[0];
            let p01 = p[0][1] + ts * p[1][1] + q * g[0] * g[1];
            let p11 = p[1][1] + q * g[1] * g[1];
            let k = [p00 / (p00 + r), p01 / (p00 + r)];
            p = [
                [p00 - k[0] * p00, p01 - k[0] * p01],
                [p01 - k[1] * p00, p11 - k[1] * p01],
            ];
            let change = (k[0] - gain[0]).abs().max((k[1] - gain[1]).abs());
            gain = k;
            if change < 1e-15 {
                break;
            }
        }
        Self { gain }
    }
}

/// One coordinate's constant-velocity track: position and rate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Track {
    pub position: f64,
    pub rate: f64,
}

impl Track {
    /// Predict over one period, then correct with the innovation `measured − predicted` that
    /// `innovation` computes from the predicted position (so that a heading can be wrapped).
    #[inline(always)]
    pub fn advance(&mut self, gain: &TrackGain, ts: f64, innovation: impl Fn(f64) -> f64) {
        let predicted = self.position + ts * self.rate;
        let e = innovation(predicted);
        self.position = predicted + gain.gain[0] * e;
        self.rate += gain.gain[1] * e;
    }
}

/// One channel's filter state: position, rate, disturbance acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelState {
    pub position: f64,
    pub rate: f64,
    pub disturbance: f64,
}

impl ChannelState {
    /// Predict over one period with known mean acceleration `accel`, then correct with `measured`.
    #[inline(always)]
    pub fn advance(&mut self, gain: &ChannelGain, ts: f64, accel: f64, measured: f64) {
        let a = accel + self.disturbance;
        let position = self.position + ts * self.rate + 0.5 * ts * ts * a;
        let rate = self.rate + ts * a;
        let innovation = measured - position;
        self.position = position + gain.gain[0] * innovation;
        self.rate = rate + gain.gain[1] * innovation;
        self.disturbance += gain.gain[2] * innovation;
    }
}

impl ChannelState {
    /// [`ChannelState::advance`] with the rate measured as well (`measured_rate`).
    #[inline(always)]
    pub fn advance_with_rate(
        &mut self,
        gain: &RateChannelGain,
        ts: f64,
        accel: f64,
        measured: f64,
        measured_rate: f64,
    ) {
        let a = accel + self.disturbance;
        let position = self.position + ts * self.rate + 0.5 * ts * ts * a;
        let rate = self.rate + ts * a;
        let (e, de) = (measured - position, measured_rate - rate);
        let k = &gain.gain;
        self.position = position + k[0][0] * e + k[0][1] * de;
        self.rate = rate + k[1][0] * e + k[1][1] * de;
        self.disturbance += k[2][0] * e + k[2][1] * de;
    }
}

/// The controller's model of its drive: commands queued `delay` periods, then the exact lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveModel {
    delay: usize,
    /// e^{−Ts/T}, and the mean of 1 − e^{−t/T} over a period's... as the share of (u − τ₀) reached on average.
    decay: f64,
    mean_share: f64,
}

impl DriveModel {
    pub fn new(delay: usize, lag: f64, ts: f64) -> Self {
        let (decay, mean_share) = if lag > 0.0 {
            let decay = (-ts / lag).exp();
            (decay, 1.0 - lag / ts * (1.0 - decay))
        } else {
            (0.0, 1.0)
        };
        Self {
            delay,
            decay,
            mean_share,
        }
    }

    /// Pushes this period's command; returns the drive's mean torque over the coming period and
    /// advances its output to the period's end.
    #[inline(always)]
    pub fn advance(&self, state: &mut DriveState, command: [f64; 2]) -> [f64; 2] {
        let input = if self.delay == 0 {
            command
        } else {
            let oldest = state.queue[0];
            for j in 0..self.delay - 1 {
                state.queue[j] = state.queue[j + 1];
            }
            state.queue[self.delay - 1] = command;
            oldest
        };
        let start = state.output;
        let mean = std::array::from_fn(|w| start[w] + self.mean_share * (input[w] - start[w]));
        state.output = std::array::from_fn(|w| input[w] + self.decay * (start[w] - input[w]));
        mean
    }
}

/// The drive model's memory: queued commands (oldest first) and the lag's output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveState {
    pub queue: [[f64; 2]; MAX_DRIVE_DELAY],
    pub output: [f64; 2],
}

/// A first-order high-pass filter's memory (the low-passed input it subtracts).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HighPass {
    pub slow: f64,
}

impl HighPass {
    #[inline(always)]
    pub fn apply(&mut self, x: f64, share: f64) -> f64 {
        self.slow += share * (x - self.slow);
        x - self.slow
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_drive_model_is_the_plants_lag_in_the_mean() {
        // a step from rest: the output after k periods is u(1 − e^{−kTs/T}); the mean over the first
        // period is u(1 − T/Ts (1 − e^{−Ts/T}))
        let (ts, lag) = (1e-3, 2e-3);
        let model = DriveModel::new(1, lag, ts);
        let mut state = DriveState::default();
        assert_eq!(model.advance(&mut state, [4.0, -2.0]), [0.0, 0.0]);
        let mean = model.advance(&mut state, [4.0, -2.0]);
        let expected = 4.0 * (1.0 - lag / ts * (1.0 - (-ts / lag).exp()));
        assert!((mean[0] - expected).abs() < 1e-14 && (mean[1] + expected / 2.0).abs() < 1e-14);
        assert!((state.output[0] - 4.0 * (1.0 - (-0.5f64).exp())).abs() < 1e-14);
    }

    #[test]
    fn a_measured_rate_lowers_the_rate_estimates_noise() {
        // a yaw channel at rest: wheel yaw quantised to 21 µrad, a gyro with 2 mrad/s of white noise
        let ts = 1e-3;
        let (plain, fused) = (
            ChannelGain::steady_state(ts, 6.4e-5, 6.0, 6.0),
            RateChannelGain::steady_state(ts, 6.4e-5, 2e-3, 6.0, 6.0),
        );
        let (mut a, mut b) = (ChannelState::default(), ChannelState::default());
        let mut seed = 7u64;
        let mut uniform = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let (mut sq_a, mut sq_b) = (0.0, 0.0);
        for k in 0..20_000 {
            // a slow sinusoidal turn, measured through a tick of 21 µrad and a noisy gyro
            let t = k as f64 * ts;
            let (angle, rate) = (0.3 * (2.0 * t).sin(), 0.6 * (2.0 * t).cos());
            let measured = (angle / 2.1e-5).floor() * 2.1e-5;
            a.advance(&plain, ts, 0.0, measured);
            b.advance_with_rate(&fused, ts, 0.0, measured, rate + 2e-3 * 3f64.sqrt() * 2.0 * uniform());
            if k > 2000 {
                sq_a += (a.rate - rate).powi(2);
                sq_b += (b.rate - rate).powi(2);
            }
        }
        assert!(sq_b < 0.5 * sq_a, "fused {sq_b} vs wheel yaw alone {sq_a}");
    }

    #[test]
    fn the_channel_filter_tracks_a_ramp_and_learns_a_constant_disturbance() {
        let ts = 1e-3;
        let gain = ChannelGain::steady_state(ts, 6e-6, 2.0, 300.0);
        let mut state = ChannelState::default();
        // true motion: constant acceleration 0.7 m/s² that the model does not know
        for k in 1..=3000 {
            let t = k as f64 * ts;
            state.advance(&gain, ts, 0.0, 0.35 * t * t);
        }
        assert!((state.rate - 0.7 * 3.0).abs() < 1e-6, "{state:?}");
        assert!((state.disturbance - 0.7).abs() < 1e-6, "{state:?}");
    }
}
