//! The functions of `granular._granular` (see the crate docs). Each returns
//! a dict of floats, strings, dicts and numpy arrays that the Python layer
//! wraps; floats are the library's f64 values (NaN where a number does not
//! exist).

use granular_dsmc::{Clock, Init};
use granular_kinetics::{GasProperties, ParameterError};
use granular_md::MdError;
use granular_similarity::sonine::SonineMethod;
use granular_similarity::{Estimate, SimilarityError};
use granular_studies::arrays::{self, Arrays, Column};
use granular_studies::cooling::{CoolingRun, CoolingStudy, Model, Stop};
use granular_studies::deep::{DeepSpec, DeepTail, LevelChoice, PartnerChoice};
use granular_studies::hcs::{HcsDrive, HcsResult, HcsRun, HcsStudy, Precision};
use granular_studies::md_haff::{md_haff, MdHaffOptions};
use granular_studies::md_run::{MdContainer, MdInit, MdSpec, MdStudyRun, MdWall};
use granular_studies::pacing::{first_step, next_work};
use granular_studies::phase::report::{self, Preset, SweepOptions};
use granular_studies::phase::{Grid, RunResult};
use granular_studies::StudyError;
use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::time::Instant;

/// A study error as a Python exception: bad input is a `ValueError` with
/// the library's message (the one the command prints after `error: `).
fn py_err(e: StudyError) -> PyErr {
    let bad_input = match &e {
        StudyError::Parameter(_) => true,
        StudyError::Analysis(a) => matches!(
            a,
            SimilarityError::Parameter(_) | SimilarityError::InvalidInput(_)
        ),
        StudyError::Md(m) => matches!(m, MdError::Placement { .. }),
        // another part of a run split over MPI ranks failed (not in Python)
        StudyError::Part(_) => false,
    };
    if bad_input {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

fn param_err(e: ParameterError) -> PyErr {
    py_err(StudyError::Parameter(e))
}

/// A non-negative integer argument (a negative one is refused by name).
fn count(name: &'static str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| param_err(ParameterError::out_of_range(name, v, ">= 0")))
}

fn seed(v: i128) -> PyResult<u64> {
    u64::try_from(v)
        .map_err(|_| param_err(ParameterError::out_of_range("seed", v, "in [0, 2^64 - 1]")))
}

fn model(s: &str) -> PyResult<Model> {
    match s {
        "hard-sphere" => Ok(Model::HardSphere),
        "maxwell" => Ok(Model::Maxwell),
        other => Err(PyValueError::new_err(format!(
            "invalid model = {other:?}: must be \"hard-sphere\" or \"maxwell\""
        ))),
    }
}

fn clock(s: &str) -> PyResult<Clock> {
    match s {
        "mean" => Ok(Clock::Mean),
        "poisson" => Ok(Clock::Poisson),
        other => Err(PyValueError::new_err(format!(
            "invalid clock = {other:?}: must be \"mean\" or \"poisson\""
        ))),
    }
}

fn threads(v: Option<i64>) -> PyResult<usize> {
    match v {
        Some(k) => count("threads", k),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

/// Steps a run to completion: steps of about 0.2 s with the GIL released,
/// then the signal handlers (Ctrl-C raises `KeyboardInterrupt` here) and
/// the progress callback.
fn run_steps<T: Send>(
    py: Python<'_>,
    run: &mut T,
    mut work: f64,
    progress: Option<&Bound<'_, PyAny>>,
    step: impl Fn(&mut T, f64) -> Result<bool, StudyError> + Sync,
    fraction: impl Fn(&T) -> f64,
) -> PyResult<()> {
    loop {
        let t0 = Instant::now();
        let done = py.detach(|| step(run, work)).map_err(py_err)?;
        work = next_work(work, t0.elapsed().as_secs_f64());
        if let Some(cb) = progress {
            cb.call1((fraction(run),))?;
        }
        if done {
            return Ok(());
        }
        py.check_signals()?;
    }
}

fn est<'py>(py: Python<'py>, e: Estimate) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("value", e.value)?;
    d.set_item("stderr", e.stderr)?;
    Ok(d)
}

/// Named arrays as a dict of numpy arrays (float64 or uint64).
fn array_dict<'py>(py: Python<'py>, a: Arrays) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, col) in a.columns {
        match col {
            Column::F64(x) => d.set_item(name, x.into_pyarray(py))?,
            Column::U64(x) => d.set_item(name, x.into_pyarray(py))?,
        }
    }
    Ok(d)
}

/// A serialisable value (the study's inputs) as Python objects.
fn to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_u64(), n.as_i64()) {
            (Some(u), _) => u.into_pyobject(py)?.into_any(),
            (None, Some(i)) => i.into_pyobject(py)?.into_any(),
            _ => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

fn parameters<'py>(py: Python<'py>, s: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(s).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    to_py(py, &v)
}

fn gas(dim: usize, density: f64, eta: f64, diameter: f64, mass: f64) -> PyResult<GasProperties> {
    GasProperties::from_inputs(dim, density, eta, diameter, mass).map_err(param_err)
}

/// The deep-tail options (`None`: direct sampling only).
fn deep_spec(d: Option<&Bound<'_, PyDict>>) -> PyResult<Option<DeepSpec>> {
    let Some(d) = d else { return Ok(None) };
    let mut s = DeepSpec::default();
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        match key.as_str() {
            "depth" => s.depth = v.extract()?,
            "tracers" => s.tracers = count("tracers", v.extract()?)?,
            "levels" => {
                s.levels = match v.extract::<String>() {
                    Ok(x) if x == "auto" => LevelChoice::Auto,
                    Ok(x) if x == "none" => LevelChoice::None,
                    Ok(x) => {
                        return Err(PyValueError::new_err(format!(
                            "invalid levels = {x:?}: must be \"auto\", \"none\" or a list of z"
                        )))
                    }
                    Err(_) => LevelChoice::Given(v.extract()?),
                }
            }
            "split" => s.split = v.extract()?,
            "partner_z" => {
                s.partner_z = match v.extract::<String>() {
                    Ok(x) if x == "auto" => PartnerChoice::Auto,
                    Ok(x) if x == "off" => PartnerChoice::Off,
                    Ok(x) => {
                        return Err(PyValueError::new_err(format!(
                            "invalid partner_z = {x:?}: must be \"auto\", \"off\" or a number"
                        )))
                    }
                    Err(_) => PartnerChoice::At(v.extract()?),
                }
            }
            "pilot" => s.pilot = v.extract()?,
            "warmup" => s.warmup = v.extract()?,
            "max_population" => s.max_population = v.extract()?,
            other => {
                return Err(PyValueError::new_err(format!(
                    "unknown deep option {other:?}: the options are depth, tracers, levels, split, partner_z, pilot, warmup, max_population"
                )))
            }
        }
    }
    Ok(Some(s))
}

/// The scaled HCS / white-noise study (`granular tail`) of the arguments.
#[pyfunction]
#[pyo3(signature = (*, dim, restitution, model, drive, precision, particles, replicas,
    collisions, warmup, snapshot_interval, blocks, bin_width, z_min, z_max, packing_fraction,
    density, diameter, mass, temperature, seed, threads, clock, xi0_squared, kick_interval,
    deep, progress))]
#[allow(clippy::too_many_arguments)]
fn estimate<'py>(
    py: Python<'py>,
    dim: i64,
    restitution: f64,
    model: &str,
    drive: &str,
    precision: &str,
    particles: Option<i64>,
    replicas: Option<i64>,
    collisions: Option<f64>,
    warmup: f64,
    snapshot_interval: f64,
    blocks: i64,
    bin_width: f64,
    z_min: Option<f64>,
    z_max: Option<f64>,
    packing_fraction: f64,
    density: f64,
    diameter: f64,
    mass: f64,
    temperature: f64,
    seed: i128,
    threads: Option<i64>,
    clock: &str,
    xi0_squared: Option<f64>,
    kick_interval: f64,
    deep: Option<Bound<'py, PyDict>>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dim = count("dim", dim)?;
    let drive = match drive {
        "scaled" | "none" => {
            if xi0_squared.is_some() {
                return Err(PyValueError::new_err(
                    "xi0_squared needs drive=\"white-noise\"",
                ));
            }
            HcsDrive::Scaled
        }
        "white-noise" => HcsDrive::WhiteNoise {
            xi0_sq: xi0_squared,
            kick_interval,
        },
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid drive = {other:?}: must be \"scaled\" or \"white-noise\""
            )))
        }
    };
    let sizes = match precision {
        "quick" => Precision::Quick,
        "standard" => Precision::Standard,
        "deep" => Precision::Deep,
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid precision = {other:?}: must be \"quick\", \"standard\" or \"deep\" (or give particles, replicas, collisions)"
            )))
        }
    }
    .sizes();
    let gas = gas(dim, density, packing_fraction, diameter, mass)?;
    let mut s = HcsStudy::new(dim, restitution, self::model(model)?, drive).map_err(py_err)?;
    s.gas = gas;
    s.temperature = temperature;
    s.particles = particles.map_or(Ok(sizes.0), |n| count("particles", n))?;
    s.replicas = replicas.map_or(Ok(sizes.1), |n| count("replicas", n))?;
    s.collisions = collisions.unwrap_or(sizes.2);
    s.threads = self::threads(threads)?;
    s.warmup = warmup;
    s.snapshot_interval = snapshot_interval;
    s.blocks_per_replica = count("blocks", blocks)?;
    s.bins = HcsStudy::tail_bins(bin_width, s.model).map_err(param_err)?;
    s.z_min = z_min;
    s.z_max = z_max;
    s.clock = self::clock(clock)?;
    s.seed = self::seed(seed)?;
    s.deep = deep_spec(deep.as_ref())?;
    s.validate().map_err(param_err)?;
    let mut run = HcsRun::new(&s).map_err(py_err)?;
    run_steps(
        py,
        &mut run,
        first_step(s.particles * s.replicas),
        progress.as_ref(),
        |r, w| r.advance(w),
        |r| r.fraction_done(),
    )?;
    let res = run.finish().map_err(py_err)?;
    hcs_dict(py, &s, res)
}

fn hcs_dict<'py>(py: Python<'py>, s: &HcsStudy, r: HcsResult) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("parameters", parameters(py, s)?)?;
    let n = PyDict::new(py);
    n.set_item("collisions", r.samples.collisions)?;
    n.set_item("collisions_per_particle", r.samples.collisions_per_particle)?;
    n.set_item("snapshots", r.samples.snapshots)?;
    n.set_item("z_values", r.samples.samples)?;
    n.set_item("blocks", r.samples.blocks)?;
    n.set_item("candidates", r.samples.candidates)?;
    d.set_item("samples", n)?;
    for (k, e) in [
        ("a2", r.a2),
        ("a3", r.a3),
        ("a2_moments", r.a2_moments),
        ("haff_a", r.haff_a),
        ("haff_a_reduced", r.haff_a_reduced),
        ("zeta_over_omega", r.zeta_over_omega),
        ("omega_over_sqrt_t", r.cooling.omega_over_sqrt_t),
        ("temperature", r.temperature),
        ("zeta_t", r.zeta_t),
        ("injection", r.injection),
    ] {
        d.set_item(k, est(py, e)?)?;
    }
    let sm = PyDict::new(py);
    match r.sonine.method {
        SonineMethod::Moments => sm.set_item("kind", "moments")?,
        SonineMethod::HillTail { z_cut } => {
            sm.set_item("kind", "hill-tail")?;
            sm.set_item("z_cut", z_cut)?;
        }
    }
    d.set_item("sonine_method", sm)?;
    d.set_item("xi0_squared", r.xi0_sq)?;
    let all = arrays::hcs(&r);
    let mut phi = Arrays::default();
    let mut slope = Arrays::default();
    for (name, col) in all.columns {
        if let Some(k) = name.strip_prefix("local_slope_") {
            slope.columns.push((k.to_string(), col));
        } else if name == "local_slope" {
            slope.columns.push(("slope".into(), col));
        } else if !name.starts_with("deep_") {
            phi.columns.push((name, col));
        }
    }
    d.set_item("phi", array_dict(py, phi)?)?;
    d.set_item("local_slope", array_dict(py, slope)?)?;
    match &r.tail {
        Some(t) => {
            let x = PyDict::new(py);
            x.set_item("kind", &t.kind)?;
            x.set_item("z_min", t.fit.z_min)?;
            x.set_item("z_max", t.fit.z_max)?;
            x.set_item("points", t.fit.points)?;
            x.set_item("chi2_per_dof", t.fit.chi2_per_dof)?;
            x.set_item("intercept", est(py, t.fit.intercept)?)?;
            x.set_item("slope", est(py, t.slope)?)?;
            x.set_item("exponent", est(py, t.exponent)?)?;
            x.set_item("slope_3_2", est(py, t.slope_3_2)?)?;
            d.set_item("tail", x)?;
        }
        None => d.set_item("tail", py.None())?,
    }
    d.set_item("tail_error", &r.tail_error)?;
    d.set_item("depth", depth(py, r.depth)?)?;
    match &r.asymptote {
        Some(_) => d.set_item(
            "asymptote",
            to_py(py, &granular_studies::json::tail_asymptote(&r))?,
        )?,
        None => d.set_item("asymptote", py.None())?,
    }
    d.set_item("asymptote_error", &r.asymptote_error)?;
    match &r.deep {
        Some(t) => d.set_item("deep", deep_dict(py, t)?)?,
        None => d.set_item("deep", py.None())?,
    }
    let t = &r.theory;
    let th = PyDict::new(py);
    for (k, v) in [
        ("a2_vne", t.a2_vne),
        ("a2_alt", t.a2_alt),
        ("a2", t.a2),
        ("a3", t.a3),
        ("haff_a", t.haff_a),
        ("haff_a_vne", t.haff_a_vne),
        ("zeta_over_omega", t.zeta_over_omega),
        ("tail_slope", t.tail_slope),
        ("tail_slope_stderr", t.tail_slope_stderr),
        ("tail_prefactor_exponent", t.tail_prefactor_exponent),
        ("tail_slope_first_order", t.tail_slope_first_order),
        ("tail_exponent", t.tail_exponent),
        ("temperature", t.temperature),
    ] {
        th.set_item(k, v)?;
    }
    th.set_item("mu2_measured", est(py, t.mu2_measured)?)?;
    d.set_item("theory", th)?;
    d.set_item("sampling_seconds", r.sampling_seconds)?;
    Ok(d)
}

/// `{"max_rel_error": 0.1, "z", "phi"}` (NaN: no bin resolved to 10 %).
fn depth<'py>(py: Python<'py>, at: Option<(f64, f64)>) -> PyResult<Bound<'py, PyDict>> {
    let (z, phi) = at.unwrap_or((f64::NAN, f64::NAN));
    let x = PyDict::new(py);
    x.set_item("max_rel_error", 0.1)?;
    x.set_item("z", z)?;
    x.set_item("phi", phi)?;
    Ok(x)
}

fn chi2<'py>(
    py: Python<'py>,
    t: Option<&granular_similarity::Chi2Test>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(match t {
        Some(t) => {
            let x = PyDict::new(py);
            x.set_item("chi2", t.chi2)?;
            x.set_item("dof", t.dof)?;
            x.set_item("p_value", t.p_value)?;
            x.into_any()
        }
        None => py.None().into_bound(py),
    })
}

fn deep_dict<'py>(py: Python<'py>, t: &DeepTail) -> PyResult<Bound<'py, PyDict>> {
    let x = PyDict::new(py);
    x.set_item("phi", array_dict(py, arrays::phi_table(&t.phi))?)?;
    x.set_item("depth", depth(py, t.depth)?)?;
    x.set_item("z_max_resolved", t.z_max_resolved)?;
    x.set_item("levels", t.levels.z().to_vec().into_pyarray(py))?;
    x.set_item("partner_z", t.partner_z)?;
    x.set_item("warmup", t.warmup)?;
    x.set_item("tracers", parameters(py, &t.tracers)?)?;
    x.set_item("stationary", t.stationarity.stationary)?;
    let st = PyDict::new(py);
    st.set_item("stationary", t.stationarity.stationary)?;
    st.set_item("test", chi2(py, t.stationarity.test.as_ref())?)?;
    st.set_item("z_from", t.stationarity.z_from)?;
    x.set_item("stationarity", st)?;
    x.set_item("overlap", chi2(py, t.overlap.as_ref())?)?;
    x.set_item("max_replica_share", t.max_replica_share)?;
    x.set_item("short_blocks", t.short_blocks)?;
    Ok(x)
}

/// A free-cooling run with the Haff fit (`granular cool`).
#[pyfunction]
#[pyo3(signature = (*, dim, restitution, model, particles, replicas, init, v0, temperature,
    t_end, collisions, samples, fit_start, fit_end, packing_fraction, density, diameter, mass,
    seed, threads, clock, progress))]
#[allow(clippy::too_many_arguments)]
fn cool<'py>(
    py: Python<'py>,
    dim: i64,
    restitution: f64,
    model: &str,
    particles: i64,
    replicas: i64,
    init: &str,
    v0: f64,
    temperature: f64,
    t_end: Option<f64>,
    collisions: Option<f64>,
    samples: i64,
    fit_start: Option<f64>,
    fit_end: Option<f64>,
    packing_fraction: f64,
    density: f64,
    diameter: f64,
    mass: f64,
    seed: i128,
    threads: Option<i64>,
    clock: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dim = count("dim", dim)?;
    let init = match init {
        "maxwell" => Init::Maxwell { temperature },
        "uniform" => Init::Uniform { v0 },
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid init = {other:?}: must be \"maxwell\" or \"uniform\""
            )))
        }
    };
    if t_end.is_some() && collisions.is_some() {
        return Err(PyValueError::new_err("give t_end or collisions, not both"));
    }
    let s = CoolingStudy {
        gas: gas(dim, density, packing_fraction, diameter, mass)?,
        restitution,
        model: self::model(model)?,
        init,
        particles: count("particles", particles)?,
        replicas: count("replicas", replicas)?,
        threads: self::threads(threads)?,
        stop: match t_end {
            Some(t) => Stop::Time(t),
            None => Stop::CollisionsPerParticle(collisions.unwrap_or(50.0)),
        },
        samples: count("samples", samples)?,
        fit_start,
        fit_end,
        clock: self::clock(clock)?,
        seed: self::seed(seed)?,
    };
    s.validate().map_err(param_err)?;
    let mut run = CoolingRun::new(&s).map_err(py_err)?;
    run_steps(
        py,
        &mut run,
        first_step(s.particles * s.replicas),
        progress.as_ref(),
        |r, w| r.advance(w),
        |r| r.fraction_done(),
    )?;
    let trace = run.trace();
    let d = PyDict::new(py);
    d.set_item("parameters", parameters(py, &s)?)?;
    d.set_item(
        "trace",
        array_dict(py, arrays::cooling_trace(&trace.trace))?,
    )?;
    let n = PyDict::new(py);
    n.set_item("collisions", trace.collisions)?;
    n.set_item("candidates", trace.candidates)?;
    d.set_item("samples", n)?;
    match run.finish() {
        Ok(r) => {
            let f = PyDict::new(py);
            f.set_item("haff_a", est(py, r.fit.a)?)?;
            f.set_item("t0_temperature", est(py, r.fit.t0)?)?;
            f.set_item("cooling_rate", est(py, r.fit.cooling_rate)?)?;
            f.set_item("t_min", r.fit.t_min)?;
            f.set_item("t_max", r.fit.t_max)?;
            f.set_item("error_kind", r.fit.error_kind.as_str())?;
            f.set_item("a2_window", est(py, r.fit.a2_window)?)?;
            f.set_item("a3_window", est(py, r.fit.a3_window)?)?;
            d.set_item("fit", f)?;
            d.set_item("fit_error", py.None())?;
            let th = PyDict::new(py);
            th.set_item("haff_a", r.theory.haff_a)?;
            th.set_item("haff_a_vne", r.theory.haff_a_vne)?;
            th.set_item("a2", r.theory.a2)?;
            th.set_item("cooling_rate", r.theory.cooling_rate)?;
            d.set_item("theory", th)?;
        }
        Err(e) => {
            d.set_item("fit", py.None())?;
            d.set_item("fit_error", e.to_string())?;
            d.set_item("theory", py.None())?;
        }
    }
    Ok(d)
}

/// An event-driven MD cooling run (`granular md`).
#[pyfunction]
#[pyo3(signature = (*, dim, container, wall, wall_temperature, particles, packing_fraction,
    container_radius, radius, restitution, tc, init, temperature, t_end, collisions, samples,
    fit_transient, departure_threshold, snapshot_window, top_fraction, collapse_threshold, seed,
    progress))]
#[allow(clippy::too_many_arguments)]
fn md<'py>(
    py: Python<'py>,
    dim: i64,
    container: &str,
    wall: &str,
    wall_temperature: f64,
    particles: i64,
    packing_fraction: Option<f64>,
    container_radius: Option<f64>,
    radius: f64,
    restitution: f64,
    tc: f64,
    init: &str,
    temperature: f64,
    t_end: Option<f64>,
    collisions: Option<f64>,
    samples: Option<i64>,
    fit_transient: f64,
    departure_threshold: f64,
    snapshot_window: f64,
    top_fraction: f64,
    collapse_threshold: f64,
    seed: i128,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let choice = |what: &str, v: &str, allowed: &str| {
        PyValueError::new_err(format!("invalid {what} = {v:?}: must be {allowed}"))
    };
    let spec = MdSpec {
        dim: count("dim", dim)?,
        container: match container {
            "box" => MdContainer::Box,
            "circle" => MdContainer::Circle,
            v => return Err(choice("container", v, "\"box\" or \"circle\"")),
        },
        wall: match wall {
            "elastic" => MdWall::Elastic,
            "thermal" => MdWall::Thermal,
            v => return Err(choice("wall", v, "\"elastic\" or \"thermal\"")),
        },
        wall_temperature,
        particles: count("particles", particles)?,
        packing_fraction,
        container_radius,
        radius,
        restitution,
        tc,
        init: match init {
            "uniform" => MdInit::Uniform,
            "maxwell" => MdInit::Maxwell,
            v => return Err(choice("init", v, "\"uniform\" or \"maxwell\"")),
        },
        temperature,
        t_end,
        collisions,
        samples: samples.map(|k| count("samples", k)).transpose()?,
        fit_transient,
        departure_threshold,
        snapshot_window,
        top_fraction,
        collapse_threshold,
        seed: self::seed(seed)?,
        ..MdSpec::default()
    };
    spec.validate().map_err(param_err)?;
    match spec.dim {
        2 => md_dim::<2>(py, &spec, progress.as_ref()),
        _ => md_dim::<3>(py, &spec, progress.as_ref()),
    }
}

fn md_dim<'py, const D: usize>(
    py: Python<'py>,
    spec: &MdSpec,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let mut run = MdStudyRun::<D>::new(spec).map_err(py_err)?;
    run_steps(
        py,
        &mut run,
        first_step(spec.particles),
        progress,
        |r, w| r.advance(w),
        |r| r.fraction_done(),
    )?;
    let sim = &run.sim;
    let d = PyDict::new(py);
    d.set_item("parameters", parameters(py, spec)?)?;
    d.set_item("dim", D)?;
    d.set_item("time", sim.time())?;
    d.set_item("temperature", sim.temperature())?;
    d.set_item("collisions", sim.counters().collisions)?;
    d.set_item("events", sim.counters().events)?;
    d.set_item("collisions_per_particle", sim.collisions_per_particle())?;
    let cfg = sim.config();
    d.set_item(
        "packing_fraction",
        cfg.container.packing_fraction(cfg.particles, cfg.radius),
    )?;
    d.set_item("trace", array_dict(py, arrays::md_trace(&run.trace))?)?;
    let window = run.window.window_counts();
    d.set_item(
        "window_collisions_per_particle",
        window.as_ref().map_or(0.0, |w| w.1),
    )?;
    let share = window.as_ref().map_or(f64::NAN, |(c, _)| {
        granular_md::observe::collision_concentration(c, spec.top_fraction)
    });
    d.set_item("collision_concentration", share)?;
    let state = arrays::md_state(
        &sim.positions(),
        &sim.velocities(),
        sim.particle_collisions(),
        window.map(|w| w.0),
    );
    d.set_item("state", array_dict(py, state)?)?;
    let outcome = run.outcome();
    d.set_item("capped", outcome.capped)?;
    d.set_item("collapse", outcome.collapse.map(|e| e.to_string()))?;
    let fit = if spec.wall == MdWall::Thermal {
        Err("thermal wall: driven, Haff's law does not apply".to_string())
    } else {
        md_haff(
            &run.trace,
            &MdHaffOptions {
                transient: spec.fit_transient,
                threshold: spec.departure_threshold,
                ..MdHaffOptions::default()
            },
        )
        .map_err(|e| e.to_string())
    };
    match fit {
        Ok(r) => {
            let h = &r.homogeneous;
            let f = PyDict::new(py);
            f.set_item("regime", h.regime.as_str())?;
            f.set_item("haff_a", est(py, h.fit.a)?)?;
            f.set_item("haff_a_total", est(py, h.a_total())?)?;
            f.set_item("window_systematic", h.window_systematic)?;
            f.set_item("t0", est(py, h.fit.t0)?)?;
            f.set_item("t_min", h.fit.t_min)?;
            f.set_item("t_max", h.fit.t_max)?;
            f.set_item("points", h.fit.points)?;
            f.set_item("departure_time", h.departure_time)?;
            f.set_item("departure_collisions_per_particle", r.departure_collisions)?;
            f.set_item("window_limited", h.window_limited)?;
            f.set_item("noise_rms", h.noise_rms)?;
            f.set_item("omega_over_sqrt_t", r.omega_over_sqrt_t)?;
            f.set_item(
                "haff_a_md_collision_frequency",
                r.chaos_a(D, spec.restitution),
            )?;
            d.set_item("fit", f)?;
            d.set_item("fit_error", py.None())?;
        }
        Err(e) => {
            d.set_item("fit", py.None())?;
            d.set_item("fit_error", e)?;
        }
    }
    Ok(d)
}

/// A phase-diagram sweep (`granular phase`): the runs in batches of two
/// per thread with the GIL released (Ctrl-C between batches), the
/// document of the command (its JSON as Python objects) plus a table of
/// the points as arrays.
#[pyfunction]
#[pyo3(signature = (*, preset, dim, restitution_range, control_range, points, replicas, windows,
    collisions, packing_fraction, tc, bootstrap, elastic_controls, seed, threads, progress))]
#[allow(clippy::too_many_arguments)]
fn phase<'py>(
    py: Python<'py>,
    preset: &str,
    dim: Option<i64>,
    restitution_range: Option<(f64, f64)>,
    control_range: Option<(f64, f64)>,
    points: Option<(i64, i64)>,
    replicas: Option<i64>,
    windows: Option<Vec<f64>>,
    collisions: Option<f64>,
    packing_fraction: Option<f64>,
    tc: f64,
    bootstrap: i64,
    elastic_controls: bool,
    seed: i128,
    threads: Option<i64>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let start = Instant::now();
    let options = SweepOptions {
        preset: match preset {
            "quick" => Preset::Quick,
            "full" => Preset::Full,
            v => {
                return Err(PyValueError::new_err(format!(
                    "invalid preset = {v:?}: must be \"quick\" or \"full\""
                )))
            }
        },
        dim: dim.map(|d| count("dim", d)).transpose()?,
        restitution_range: restitution_range.map(|(a, b)| [a, b]),
        control_range: control_range.map(|(a, b)| [a, b]),
        points: points
            .map(|(a, b)| Ok::<_, PyErr>([count("points", a)?, count("points", b)?]))
            .transpose()?,
        replicas: replicas.map(|k| count("replicas", k)).transpose()?,
        windows,
        collisions,
        packing_fraction,
        tc,
        bootstrap: count("bootstrap", bootstrap)?,
        elastic_controls,
        seed: self::seed(seed)?,
    };
    let grid = options.grid().map_err(py_err)?;
    let nthreads = self::threads(threads)?;
    if nthreads == 0 {
        return Err(param_err(ParameterError::out_of_range(
            "threads", 0, ">= 1",
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(nthreads)
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("thread pool: {e}")))?;
    let jobs = grid.jobs();
    let total: f64 = jobs.iter().map(Grid::cost).sum();
    let mut done = 0.0;
    let mut results: Vec<Option<RunResult>> = vec![None; jobs.len()];
    for batch in report::by_decreasing_cost(&jobs).chunks(2 * nthreads) {
        let out = py.detach(|| pool.install(|| report::run_batch(&jobs, batch)));
        for (i, r) in out {
            results[i] = Some(r.map_err(py_err)?);
            done += Grid::cost(&jobs[i]);
        }
        if let Some(cb) = &progress {
            cb.call1((done / total.max(1.0),))?;
        }
        py.check_signals()?;
    }
    let results: Vec<RunResult> = results.into_iter().flatten().collect();
    let wall = start.elapsed().as_secs_f64();
    let doc = report::document(options.preset, &grid, options.bootstrap, &results, wall);
    let d = to_py(py, &doc)?.cast_into::<PyDict>()?;
    // the points (inelastic, then the elastic controls) as columns
    let rows: Vec<&serde_json::Value> = doc["points"]
        .as_array()
        .into_iter()
        .flatten()
        .chain(doc["controls"]["elastic"].as_array().into_iter().flatten())
        .collect();
    let col = |f: &dyn Fn(&serde_json::Value) -> f64| {
        rows.iter()
            .map(|p| f(p))
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    let x = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let table = PyDict::new(py);
    table.set_item("restitution", col(&|p| x(&p["restitution"])))?;
    table.set_item("one_minus_r", col(&|p| x(&p["one_minus_r"])))?;
    table.set_item("control", col(&|p| x(&p["control"])))?;
    table.set_item("window", col(&|p| x(&p["window"])))?;
    table.set_item("confidence", col(&|p| x(&p["confidence"])))?;
    table.set_item(
        "phase",
        PyList::new(py, rows.iter().map(|p| p["phase"].as_str().unwrap_or("")))?,
    )?;
    d.set_item("table", table)?;
    Ok(d)
}

/// The extension module.
#[pymodule]
fn _granular(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(cool, m)?)?;
    m.add_function(wrap_pyfunction!(md, m)?)?;
    m.add_function(wrap_pyfunction!(phase, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
