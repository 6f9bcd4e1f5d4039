//! `Robot`, `FuzzyGain`, `Controller` and `BatchController` for Python. Defaults come from the core's
//! `ControllerConfig::default()`, so there is one source of them.

use numpy::ndarray::Zip;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySequence};

use super::arrays::{is_scalar, matrix, per_axis, rows, vector};
use crate::controller::{
    self, ControllerConfig, Diagnostics, GainPreset, TractionLimit, DEFAULT_ERROR_RANGE, DEFAULT_RATE_RANGE,
    MAX_LATE_PERIODS,
};
use crate::error::ParameterError;
use crate::estimator::{AdaptationConfig, EstimatorConfig};
use crate::fuzzy::{self, RulePreset, RuleTable, PAPER_OUTPUTS, SETS};
use crate::model::RobotModel;

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Robot>()?;
    m.add_class::<FuzzyGain>()?;
    m.add_class::<Controller>()?;
    m.add_class::<BatchController>()?;
    Ok(())
}

/// The nominal robot model the controller believes (SI units).
#[pyclass(module = "afdsc", frozen, skip_from_py_object)]
pub struct Robot {
    model: RobotModel,
}

#[pymethods]
impl Robot {
    #[new]
    #[pyo3(signature = (mass=10.0, inertia=0.56, wheel_radius=0.06, half_track=0.3, offset=0.05, com_offset=0.05))]
    fn new(
        mass: f64,
        inertia: f64,
        wheel_radius: f64,
        half_track: f64,
        offset: f64,
        com_offset: f64,
    ) -> PyResult<Self> {
        Ok(Self {
            model: RobotModel::new(mass, inertia, wheel_radius, half_track, offset, com_offset)?,
        })
    }

    #[getter]
    fn mass(&self) -> f64 {
        self.model.mass
    }
    #[getter]
    fn inertia(&self) -> f64 {
        self.model.inertia
    }
    #[getter]
    fn wheel_radius(&self) -> f64 {
        self.model.wheel_radius
    }
    #[getter]
    fn half_track(&self) -> f64 {
        self.model.half_track
    }
    #[getter]
    fn offset(&self) -> f64 {
        self.model.offset
    }
    #[getter]
    fn com_offset(&self) -> f64 {
        self.model.com_offset
    }

    fn __repr__(&self) -> String {
        let m = &self.model;
        format!(
            "Robot(mass={}, inertia={}, wheel_radius={}, half_track={}, offset={}, com_offset={})",
            m.mass, m.inertia, m.wheel_radius, m.half_track, m.offset, m.com_offset
        )
    }
}

/// Zero-order Sugeno system giving the reaching gain c3 from an error and its rate.
#[pyclass(module = "afdsc", frozen, skip_from_py_object)]
pub struct FuzzyGain {
    gain: fuzzy::FuzzyGain,
    preset: Option<RulePreset>,
}

#[pymethods]
impl FuzzyGain {
    #[new]
    #[pyo3(signature = (preset=None, e_range=DEFAULT_ERROR_RANGE, de_range=DEFAULT_RATE_RANGE, outputs=None, table=None))]
    fn new(
        preset: Option<&str>,
        e_range: f64,
        de_range: f64,
        outputs: Option<&Bound<'_, PyAny>>,
        table: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let outputs = match outputs {
            None => PAPER_OUTPUTS,
            Some(o) => vector::<SETS>("outputs", o)?,
        };
        let (table, preset) = match (table, preset) {
            (Some(_), Some(_)) => {
                return Err(ParameterError::new("table", "give either a preset or a table, not both").into())
            }
            (Some(t), None) => (rule_table(t)?, None),
            (None, name) => {
                let preset = RulePreset::from_name(name.unwrap_or("paper"))?;
                (preset.table(), Some(preset))
            }
        };
        Ok(Self {
            gain: fuzzy::FuzzyGain::new(table, outputs, e_range, de_range)?,
            preset,
        })
    }

    /// c3 for error `e` and error rate `de`: floats give a float, arrays broadcast to an array.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        e: &Bound<'py, PyAny>,
        de: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        if is_scalar(e) && is_scalar(de) {
            let value = self.gain.evaluate(e.extract()?, de.extract()?);
            return Ok(value.into_pyobject(py)?.into_any());
        }
        let numpy = py.import("numpy")?;
        let as_float = |name: &str, x: &Bound<'py, PyAny>| -> PyResult<Bound<'py, PyAny>> {
            numpy
                .call_method1("asarray", (x, "float64"))
                .map_err(|_| ParameterError::new(name, "expected numbers or a numeric array").into())
        };
        let pair = numpy
            .call_method1("broadcast_arrays", (as_float("e", e)?, as_float("de", de)?))
            .map_err(|err| ParameterError::new("de", format!("cannot broadcast with e: {err}")))?;
        let e_array = pair.get_item(0)?.cast_into::<PyArrayDyn<f64>>()?;
        let de_array = pair.get_item(1)?.cast_into::<PyArrayDyn<f64>>()?;
        let e_view: PyReadonlyArrayDyn<f64> = e_array.readonly();
        let de_view: PyReadonlyArrayDyn<f64> = de_array.readonly();
        let out = Zip::from(e_view.as_array())
            .and(de_view.as_array())
            .map_collect(|&x, &dx| self.gain.evaluate(x, dx));
        Ok(out.into_pyarray(py).into_any())
    }

    /// The rule table: output indices (0 = VS … 4 = VB), rows ė NB…PB, columns e NB…PB.
    #[getter]
    fn table<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<i64>> {
        let rows: Vec<Vec<i64>> = self
            .gain
            .table()
            .iter()
            .map(|r| r.iter().map(|&i| i as i64).collect())
            .collect();
        PyArray2::from_vec2(py, &rows).expect("5x5 table")
    }
    #[getter]
    fn outputs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.gain.outputs())
    }
    #[getter]
    fn e_range(&self) -> f64 {
        self.gain.error_range()
    }
    #[getter]
    fn de_range(&self) -> f64 {
        self.gain.rate_range()
    }
    /// The preset's name, or None for a custom table.
    #[getter]
    fn preset(&self) -> Option<&'static str> {
        self.preset.map(|p| match p {
            RulePreset::Paper => RulePreset::NAMES[0],
            RulePreset::PaperBracketed => RulePreset::NAMES[1],
        })
    }

    fn __repr__(&self) -> String {
        match self.preset() {
            Some(name) => format!(
                "FuzzyGain(preset={name:?}, e_range={}, de_range={})",
                self.e_range(),
                self.de_range()
            ),
            None => format!(
                "FuzzyGain(table=<custom>, e_range={}, de_range={})",
                self.e_range(),
                self.de_range()
            ),
        }
    }
}

/// `periods` of `Controller.step` as the core's type (its range is the core's to check).
fn late_periods(periods: i64) -> Result<u32, ParameterError> {
    u32::try_from(periods).map_err(|_| {
        ParameterError::new(
            "periods",
            format!("must be an integer in [1, {MAX_LATE_PERIODS}], got {periods}"),
        )
    })
}

fn rule_table(value: &Bound<'_, PyAny>) -> PyResult<RuleTable> {
    let rows: Vec<Vec<i64>> = value
        .extract()
        .map_err(|_| ParameterError::new("table", "expected a 5x5 array of integer output indices"))?;
    if rows.len() != SETS || rows.iter().any(|r| r.len() != SETS) {
        return Err(ParameterError::new("table", "expected a 5x5 array of integer output indices").into());
    }
    let mut table = [[0usize; SETS]; SETS];
    for (i, row) in rows.iter().enumerate() {
        for (j, &index) in row.iter().enumerate() {
            table[i][j] = usize::try_from(index)
                .map_err(|_| ParameterError::new("table", format!("entry [{i}][{j}] = {index} is negative")))?;
        }
    }
    Ok(table)
}

/// What `fuzzy=` was given as: left out (the default), `None` (fixed c3, i.e. DSC), or gains.
enum FuzzyArg {
    Default,
    Off,
    Gains(Box<[fuzzy::FuzzyGain; 3]>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for FuzzyArg {
    type Error = PyErr;

    fn extract(value: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if value.is_none() {
            return Ok(Self::Off);
        }
        if let Ok(gain) = value.cast::<FuzzyGain>() {
            let g = gain.get().gain.clone();
            return Ok(Self::Gains(Box::new([g.clone(), g.clone(), g])));
        }
        // a mapping of FuzzyGain's keyword arguments, so that gains stored as JSON go straight in
        if let Ok(options) = value.cast::<PyDict>() {
            let made = value.py().get_type::<FuzzyGain>().call((), Some(&options))?;
            let g = made.cast::<FuzzyGain>()?.get().gain.clone();
            return Ok(Self::Gains(Box::new([g.clone(), g.clone(), g])));
        }
        let invalid = || {
            ParameterError::new(
                "fuzzy",
                "expected a FuzzyGain, a dict of FuzzyGain's arguments, 3 FuzzyGains (x, y, theta) or None",
            )
        };
        let seq = value.cast::<PySequence>().map_err(|_| invalid())?;
        if seq.len()? != 3 {
            return Err(invalid().into());
        }
        let item = |i: usize| -> PyResult<fuzzy::FuzzyGain> {
            Ok(seq
                .get_item(i)?
                .cast::<FuzzyGain>()
                .map_err(|_| invalid())?
                .get()
                .gain
                .clone())
        };
        Ok(Self::Gains(Box::new([item(0)?, item(1)?, item(2)?])))
    }
}

/// What `estimator=`, `adaptation=` or `traction=` was given as: left out (the preset's), `None` or
/// `False` (off), `True` (on with the defaults), or a dict of options over the preset's (or the defaults).
enum SectionArg {
    Default,
    Off,
    On(Option<Py<PyDict>>),
}

impl<'a, 'py> FromPyObject<'a, 'py> for SectionArg {
    type Error = PyErr;

    fn extract(value: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if value.is_none() {
            return Ok(Self::Off);
        }
        if let Ok(flag) = value.extract::<bool>() {
            return Ok(if flag { Self::On(None) } else { Self::Off });
        }
        if let Ok(options) = value.cast::<PyDict>() {
            return Ok(Self::On(Some(options.to_owned().unbind())));
        }
        Err(ParameterError::new("options", "expected None, a bool or a dict of options").into())
    }
}

/// Applies a dict of options: each key must be one `apply` knows; `section` names the keyword in errors.
fn options(
    py: Python<'_>,
    section: &str,
    dict: &Option<Py<PyDict>>,
    mut apply: impl FnMut(&str, &Bound<'_, PyAny>) -> PyResult<bool>,
) -> PyResult<()> {
    let Some(dict) = dict else { return Ok(()) };
    for (key, value) in dict.bind(py).iter() {
        let key: String = key.extract()?;
        let known = apply(&key, &value).map_err(|_| {
            ParameterError::new(format!("{section}[{key:?}]"), "has a value of the wrong type or shape")
        })?;
        if !known {
            return Err(ParameterError::new(section, format!("unknown option {key:?}")).into());
        }
    }
    Ok(())
}

fn estimator_options(py: Python<'_>, base: EstimatorConfig, dict: &Option<Py<PyDict>>) -> PyResult<EstimatorConfig> {
    let mut c = base;
    options(py, "estimator", dict, |key, value| {
        match key {
            "drive_delay" => c.drive_delay = value.extract()?,
            "drive_lag" => c.drive_lag = value.extract()?,
            "odometry_noise" => c.odometry_noise = value.extract()?,
            "accel_noise" => c.accel_noise = vector::<2>("accel_noise", value)?,
            "disturbance_noise" => c.disturbance_noise = vector::<2>("disturbance_noise", value)?,
            "pose_gain" => c.pose_gain = per_axis("pose_gain", value)?,
            "compensate" => c.compensate = value.extract()?,
            "slip_gain" => c.slip_gain = value.extract()?,
            "engage_radius" => c.engage_radius = value.extract()?,
            "slip_threshold" => c.slip_threshold = value.extract()?,
            "pose_accel_noise" => c.pose_accel_noise = value.extract()?,
            "gyro_noise" => c.gyro_noise = value.extract()?,
            "gyro_disturbance_noise" => c.gyro_disturbance_noise = value.extract()?,
            "gyro_fuses_rate" => c.gyro_fuses_rate = value.extract()?,
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    Ok(c)
}

fn adaptation_options(py: Python<'_>, base: AdaptationConfig, dict: &Option<Py<PyDict>>) -> PyResult<AdaptationConfig> {
    let mut c = base;
    options(py, "adaptation", dict, |key, value| {
        match key {
            "memory" => c.memory = value.extract()?,
            "excitation" => c.excitation = vector::<2>("excitation", value)?,
            "highpass" => c.highpass = value.extract()?,
            "bandwidth" => c.bandwidth = value.extract()?,
            "bounds" => c.bounds = value.extract()?,
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    Ok(c)
}

fn traction_options(py: Python<'_>, base: TractionLimit, dict: &Option<Py<PyDict>>) -> PyResult<TractionLimit> {
    let mut c = base;
    options(py, "traction", dict, |key, value| {
        match key {
            "mu" => c.mu = value.extract()?,
            "utilisation" => c.utilisation = value.extract()?,
            "load_fraction" => c.load_fraction = value.extract()?,
            "gravity" => c.gravity = value.extract()?,
            "slip_speed" => c.slip_speed = value.extract()?,
            "fall_rate" => c.fall_rate = value.extract()?,
            "recovery_rate" => c.recovery_rate = value.extract()?,
            "mu_min" => c.mu_min = value.extract()?,
            _ => return Ok(false),
        }
        Ok(true)
    })?;
    Ok(c)
}

/// Read-only view of a configuration, shared by both controller classes.
fn config_dict<'py>(py: Python<'py>, config: &ControllerConfig) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("ts", config.ts)?;
    d.set_item("c1", config.c1.to_vec())?;
    d.set_item("lam", config.lam.to_vec())?;
    d.set_item("c2", config.c2.to_vec())?;
    d.set_item("c3", config.c3.to_vec())?;
    d.set_item("filter_time", config.filter_time)?;
    d.set_item("fuzzy", config.fuzzy.is_some())?;
    d.set_item("torque_limit", config.torque_limit)?;
    d.set_item("boundary_layer", config.boundary_layer)?;
    d.set_item("heading_weight", config.heading_weight)?;
    d.set_item("friction_viscous", config.friction.viscous.to_vec())?;
    d.set_item("friction_coulomb", config.friction.coulomb.to_vec())?;
    match &config.estimator {
        None => d.set_item("estimator", py.None())?,
        Some(e) => {
            let section = PyDict::new(py);
            section.set_item("drive_delay", e.drive_delay)?;
            section.set_item("drive_lag", e.drive_lag)?;
            section.set_item("odometry_noise", e.odometry_noise)?;
            section.set_item("accel_noise", e.accel_noise.to_vec())?;
            section.set_item("disturbance_noise", e.disturbance_noise.to_vec())?;
            section.set_item("pose_gain", e.pose_gain.to_vec())?;
            section.set_item("compensate", e.compensate)?;
            section.set_item("slip_gain", e.slip_gain)?;
            section.set_item("engage_radius", e.engage_radius)?;
            section.set_item("slip_threshold", e.slip_threshold)?;
            section.set_item("pose_accel_noise", e.pose_accel_noise)?;
            section.set_item("gyro_noise", e.gyro_noise)?;
            section.set_item("gyro_disturbance_noise", e.gyro_disturbance_noise)?;
            section.set_item("gyro_fuses_rate", e.gyro_fuses_rate)?;
            d.set_item("estimator", section)?;
        }
    }
    match &config.adaptation {
        None => d.set_item("adaptation", py.None())?,
        Some(a) => {
            let section = PyDict::new(py);
            section.set_item("memory", a.memory)?;
            section.set_item("excitation", a.excitation.to_vec())?;
            section.set_item("highpass", a.highpass)?;
            section.set_item("bandwidth", a.bandwidth)?;
            section.set_item("bounds", a.bounds)?;
            d.set_item("adaptation", section)?;
        }
    }
    match &config.traction {
        None => d.set_item("traction", py.None())?,
        Some(t) => {
            let section = PyDict::new(py);
            section.set_item("mu", t.mu)?;
            section.set_item("utilisation", t.utilisation)?;
            section.set_item("load_fraction", t.load_fraction)?;
            section.set_item("gravity", t.gravity)?;
            section.set_item("slip_speed", t.slip_speed)?;
            section.set_item("fall_rate", t.fall_rate)?;
            section.set_item("recovery_rate", t.recovery_rate)?;
            section.set_item("mu_min", t.mu_min)?;
            d.set_item("traction", section)?;
        }
    }
    Ok(d)
}

/// The AFDSC controller of one robot (spec section 2). `fuzzy=None` gives fixed-gain DSC.
#[pyclass(module = "afdsc", skip_from_py_object)]
pub struct Controller {
    inner: controller::Controller,
}

#[pymethods]
impl Controller {
    #[new]
    #[pyo3(signature = (*, preset=None, robot=None, ts=None, c1=None, lam=None, c2=None, filter_time=None, fuzzy=FuzzyArg::Default,
        c3=None, torque_limit=None, boundary_layer=None, heading_weight=None, friction_viscous=None, friction_coulomb=None,
        estimator=SectionArg::Default, adaptation=SectionArg::Default, traction=SectionArg::Default))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        preset: Option<&str>,
        robot: Option<PyRef<'_, Robot>>,
        ts: Option<f64>,
        c1: Option<&Bound<'_, PyAny>>,
        lam: Option<&Bound<'_, PyAny>>,
        c2: Option<&Bound<'_, PyAny>>,
        filter_time: Option<f64>,
        fuzzy: FuzzyArg,
        c3: Option<&Bound<'_, PyAny>>,
        torque_limit: Option<f64>,
        boundary_layer: Option<f64>,
        heading_weight: Option<f64>,
        friction_viscous: Option<&Bound<'_, PyAny>>,
        friction_coulomb: Option<&Bound<'_, PyAny>>,
        estimator: SectionArg,
        adaptation: SectionArg,
        traction: SectionArg,
    ) -> PyResult<Self> {
        // what is not given keeps the preset's value (the core's default unless a preset is named)
        let mut config = match preset {
            None => ControllerConfig::default(),
            Some(name) => GainPreset::from_name(name)?.config(),
        };
        if let Some(robot) = robot {
            config.robot = robot.model;
        }
        config.ts = ts.unwrap_or(config.ts);
        for (name, given, slot) in [
            ("c1", c1, &mut config.c1),
            ("lam", lam, &mut config.lam),
            ("c2", c2, &mut config.c2),
            ("c3", c3, &mut config.c3),
        ] {
            if let Some(value) = given {
                *slot = per_axis(name, value)?;
            }
        }
        config.filter_time = filter_time.unwrap_or(config.filter_time);
        match fuzzy {
            FuzzyArg::Default => {}
            FuzzyArg::Off => config.fuzzy = None,
            FuzzyArg::Gains(gains) => config.fuzzy = Some(*gains),
        }
        config.torque_limit = torque_limit.unwrap_or(config.torque_limit);
        config.boundary_layer = boundary_layer.unwrap_or(config.boundary_layer);
        config.heading_weight = heading_weight.unwrap_or(config.heading_weight);
        let mut friction = config.friction;
        if let Some(value) = friction_viscous {
            friction.viscous = vector::<2>("friction_viscous", value)?;
        }
        if let Some(value) = friction_coulomb {
            friction.coulomb = vector::<2>("friction_coulomb", value)?;
        }
        config.friction = friction;
        match estimator {
            SectionArg::Default => {}
            SectionArg::Off => config.estimator = None,
            SectionArg::On(dict) => {
                config.estimator = Some(estimator_options(py, config.estimator.unwrap_or_default(), &dict)?)
            }
        }
        match adaptation {
            SectionArg::Default => {}
            SectionArg::Off => config.adaptation = None,
            SectionArg::On(dict) => {
                config.adaptation = Some(adaptation_options(py, config.adaptation.unwrap_or_default(), &dict)?)
            }
        }
        match traction {
            SectionArg::Default => {}
            SectionArg::Off => config.traction = None,
            SectionArg::On(dict) => {
                config.traction = Some(traction_options(py, config.traction.unwrap_or_default(), &dict)?)
            }
        }
        Ok(Self {
            inner: controller::Controller::new(config)?,
        })
    }

    /// Wheel torques `[τ_right, τ_left]` (N·m) for one control period; `yaw_rate` is an IMU's reading of
    /// ω (rad/s) where the robot has one, fused by the estimator; `periods`: control periods since the
    /// previous step (more than 1 after a late loop skipped some).
    #[pyo3(signature = (pose, velocity, ref_pose, ref_velocity, ref_accel=None, *, yaw_rate=None, periods=1))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        pose: &Bound<'py, PyAny>,
        velocity: &Bound<'py, PyAny>,
        ref_pose: &Bound<'py, PyAny>,
        ref_velocity: &Bound<'py, PyAny>,
        ref_accel: Option<&Bound<'py, PyAny>>,
        yaw_rate: Option<f64>,
        periods: i64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ref_accel = ref_accel.map(|a| vector::<3>("ref_accel", a)).transpose()?;
        let torque = self.inner.step_with(
            vector::<3>("pose", pose)?,
            vector::<2>("velocity", velocity)?,
            vector::<3>("ref_pose", ref_pose)?,
            vector::<3>("ref_velocity", ref_velocity)?,
            ref_accel,
            yaw_rate,
            late_periods(periods)?,
        )?;
        Ok(PyArray1::from_slice(py, &torque))
    }

    /// Forgets the filter state, as before the first step.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// What the last step computed: `e1`, `e1_dot`, `S`, `c3`, `alpha_f`, `alpha_f_dot`, `torque_demand`,
    /// `saturated`; with the estimator or the traction bound on also the state the law used
    /// (`pose_estimate`, `velocity_estimate`), the estimated `disturbance` acceleration, `mass_estimate`
    /// (kg, kg·m²), `wheel_slip` (m/s), `traction_limited` and the grip estimate `grip`.
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = &self.inner.state().diagnostics;
        let out = PyDict::new(py);
        let keys = diagnostic_keys(self.inner.config());
        for (key, values) in diagnostic_vectors(d).into_iter().take(keys) {
            out.set_item(key, PyArray1::from_slice(py, values))?;
        }
        out.set_item("saturated", d.saturated)?;
        if keys > LAW_DIAGNOSTICS {
            out.set_item("traction_limited", d.traction_limited)?;
            out.set_item("grip", d.grip)?;
        }
        Ok(out)
    }

    /// Steps taken since construction or the last reset.
    #[getter]
    fn steps(&self) -> u64 {
        self.inner.state().steps
    }

    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.inner.config())
    }

    #[getter]
    fn robot(&self) -> Robot {
        Robot {
            model: self.inner.config().robot,
        }
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!(
            "Controller(ts={}, c1={:?}, lam={:?}, c2={:?}, fuzzy={}, heading_weight={}, torque_limit={})",
            c.ts,
            c.c1,
            c.lam,
            c.c2,
            if c.fuzzy.is_some() { "on" } else { "off" },
            c.heading_weight,
            c.torque_limit
        )
    }
}

/// The law's own diagnostics come first in [`diagnostic_vectors`]; the estimates follow.
const LAW_DIAGNOSTICS: usize = 7;

/// How many of [`diagnostic_vectors`] a configuration reports: the estimates (and `traction_limited`) only
/// when the estimator, the adaptation or the traction bound is on, so that the paper's law reports what it
/// always did.
fn diagnostic_keys(config: &ControllerConfig) -> usize {
    if config.estimator.is_some() || config.traction.is_some() {
        12
    } else {
        LAW_DIAGNOSTICS
    }
}

fn diagnostic_vectors(d: &Diagnostics) -> [(&'static str, &[f64]); 12] {
    [
        ("e1", &d.tracking_error),
        ("e1_dot", &d.error_rate),
        ("S", &d.surface),
        ("c3", &d.c3),
        ("alpha_f", &d.alpha_f),
        ("alpha_f_dot", &d.alpha_f_rate),
        ("torque_demand", &d.torque_demand),
        ("pose_estimate", &d.pose_estimate),
        ("velocity_estimate", &d.velocity_estimate),
        ("disturbance", &d.disturbance),
        ("mass_estimate", &d.mass_estimate),
        ("wheel_slip", &d.wheel_slip),
    ]
}

/// N independent AFDSC controllers with one configuration, stepped in one call with the GIL released.
#[pyclass(module = "afdsc", skip_from_py_object)]
pub struct BatchController {
    pub(super) inner: controller::BatchController,
}

#[pymethods]
impl BatchController {
    /// `n` robots; the keywords are exactly `Controller`'s, which validates them.
    #[new]
    #[pyo3(signature = (n, **options), text_signature = "(n, *, preset=None, robot=None, ts=None, c1=None, lam=None, \
        c2=None, filter_time=None, fuzzy=..., c3=None, torque_limit=None, boundary_layer=None, heading_weight=None, \
        friction_viscous=None, friction_coulomb=None, estimator=..., adaptation=..., traction=...)")]
    fn new(py: Python<'_>, n: usize, options: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        // Controller validates the keywords; a misspelt one must name the class the user called
        let template = py.get_type::<Controller>().call((), options).map_err(|error| {
            if error.is_instance_of::<PyTypeError>(py) {
                PyTypeError::new_err(
                    error
                        .value(py)
                        .to_string()
                        .replace("Controller.__new__()", "BatchController()"),
                )
            } else {
                error
            }
        })?;
        let config = template.cast::<Controller>()?.borrow().inner.config().clone();
        Ok(Self {
            inner: controller::BatchController::new(n, config)?,
        })
    }

    /// Wheel torques, shape (N, 2), for poses (N, 3), velocities (N, 2), ref_poses (N, 3), ref_velocities (N, 3)
    /// and optionally ref_accels (N, 3) and the IMUs' yaw_rates (N,).
    #[pyo3(signature = (poses, velocities, ref_poses, ref_velocities, ref_accels=None, *, yaw_rates=None))]
    #[allow(clippy::too_many_arguments)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        poses: &Bound<'py, PyAny>,
        velocities: &Bound<'py, PyAny>,
        ref_poses: &Bound<'py, PyAny>,
        ref_velocities: &Bound<'py, PyAny>,
        ref_accels: Option<&Bound<'py, PyAny>>,
        yaw_rates: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.inner.len();
        let poses = matrix("poses", poses, n, 3)?;
        let velocities = matrix("velocities", velocities, n, 2)?;
        let ref_poses = matrix("ref_poses", ref_poses, n, 3)?;
        let ref_velocities = matrix("ref_velocities", ref_velocities, n, 3)?;
        let ref_accels = ref_accels.map(|a| matrix("ref_accels", a, n, 3)).transpose()?;
        let yaw_rates: Option<Vec<f64>> = yaw_rates
            .map(|r| {
                r.extract::<Vec<f64>>()
                    .map_err(|_| ParameterError::new("yaw_rates", format!("expected {n} numbers")))
            })
            .transpose()?;
        let out = PyArray2::<f64>::zeros(py, [n, 2], false);
        {
            let mut writable = out.readwrite();
            let torques = writable
                .as_slice_mut()
                .expect("a new array is contiguous")
                .as_chunks_mut::<2>()
                .0;
            let inner = &mut self.inner;
            let (p, v, rp, rv) = (
                rows::<3>(&poses),
                rows::<2>(&velocities),
                rows::<3>(&ref_poses),
                rows::<3>(&ref_velocities),
            );
            let ra = ref_accels.as_ref().map(rows::<3>);
            let rates = yaw_rates.as_deref();
            py.detach(|| inner.step_imu(p, v, rp, rv, ra, rates, torques))?;
        }
        Ok(out)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// The last step's diagnostics of every robot: the keys of `Controller.diagnostics`, each an (N, k) array,
    /// and `saturated` an (N,) bool array.
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let states = self.inner.states();
        let n = states.len();
        let out = PyDict::new(py);
        let count = diagnostic_keys(self.inner.config());
        let keys = diagnostic_vectors(&Diagnostics::default()).map(|(k, v)| (k, v.len()));
        for (index, (key, width)) in keys.iter().enumerate().take(count) {
            let mut flat = Vec::with_capacity(n * width);
            for s in states {
                flat.extend_from_slice(diagnostic_vectors(&s.diagnostics)[index].1);
            }
            let array = numpy::ndarray::Array2::from_shape_vec((n, *width), flat).expect("n x width");
            out.set_item(*key, array.into_pyarray(py))?;
        }
        let saturated: Vec<bool> = states.iter().map(|s| s.diagnostics.saturated).collect();
        out.set_item("saturated", PyArray1::from_vec(py, saturated))?;
        if count > LAW_DIAGNOSTICS {
            let limited: Vec<bool> = states.iter().map(|s| s.diagnostics.traction_limited).collect();
            out.set_item("traction_limited", PyArray1::from_vec(py, limited))?;
        }
        Ok(out)
    }

    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        config_dict(py, self.inner.config())
    }

    fn __repr__(&self) -> String {
        format!("BatchController(n={})", self.inner.len())
    }
}
