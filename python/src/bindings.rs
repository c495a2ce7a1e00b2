//! The functions of `granular._granular` (see the crate docs): each maps
//! its keyword arguments onto the library's spec of the study (its
//! defaults, its validation: [`TailSpec`], [`CoolSpec`], [`MdSpec`],
//! [`SweepOptions`]), runs it with the library's executor
//! ([`granular_studies::exec`], Python as its monitor: the progress
//! callback, `KeyboardInterrupt`, checkpoints) and returns the study's JSON
//! document as Python objects, its tables as numpy arrays (those of the
//! command's `--npz`, [`granular_studies::arrays`]).

use granular_studies::arrays::{self, Arrays, Column};
use granular_studies::cooling::{CoolJob, CoolSpec};
use granular_studies::exec::checkpoint::{self, FormatVersion};
use granular_studies::exec::group::Solo;
use granular_studies::exec::{drive, Checkpoints, ExecError, Job, Monitor};
use granular_studies::hcs::job::HcsFinished;
use granular_studies::hcs::{HcsJob, Precision, TailSpec};
use granular_studies::md::{MdJob, MdSpec};
use granular_studies::phase::report::SweepOptions;
use granular_studies::phase::sweep::{SweepCheckpoint, SweepJob};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt, PyList};
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// An error of a run as a Python exception: bad input is a `ValueError`
/// with the library's message (the one the command prints after `error: `).
fn py_err(e: ExecError) -> PyErr {
    if e.exit_code() == 2 {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// The longest sequence an input takes (an endless iterator is refused,
/// not consumed).
const MAX_ITEMS: usize = 100_000;

/// A wrong input named: `invalid NAME = REPR: WHY`, a `TypeError` for a
/// value of the wrong type, else a `ValueError`.
fn refused(
    type_error: bool,
    name: &str,
    v: &Bound<'_, PyAny>,
    why: impl std::fmt::Display,
) -> PyErr {
    let shown = v.repr().map_or_else(|_| "?".to_string(), |r| r.to_string());
    let msg = format!("invalid {name} = {shown}: {why}");
    if type_error {
        PyTypeError::new_err(msg)
    } else {
        PyValueError::new_err(msg)
    }
}

/// The input `name` (numbers, strings, lists, tuples, dicts, None) as
/// JSON. JSON has no NaN or infinity, so a non-finite number is refused
/// here (the study would otherwise read it as null, its default); so are
/// other types, and dict keys that are not strings.
fn to_json(name: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = v.extract::<bool>() {
        return Ok(Value::Bool(b));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(i.into());
    }
    if let Ok(u) = v.extract::<u64>() {
        return Ok(u.into());
    }
    if let Ok(x) = v.extract::<f64>() {
        return serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| refused(false, name, v, "must be a finite number"));
    }
    if v.is_instance_of::<PyInt>() {
        return Err(refused(false, name, v, "out of range"));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(Value::String(s));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut m = serde_json::Map::new();
        for (k, x) in d.iter() {
            let k = k
                .extract::<String>()
                .map_err(|_| refused(true, name, v, "its keys must be str"))?;
            let x = to_json(&format!("{name}[{k:?}]"), &x)?;
            m.insert(k, x);
        }
        return Ok(Value::Object(m));
    }
    if let Ok(items) = v.try_iter() {
        let mut out = Vec::new();
        for (n, x) in items.enumerate() {
            if n == MAX_ITEMS {
                return Err(refused(
                    false,
                    name,
                    v,
                    format!("more than {MAX_ITEMS} items"),
                ));
            }
            out.push(to_json(&format!("{name}[{n}]"), &x?)?);
        }
        return Ok(Value::Array(out));
    }
    Err(refused(
        true,
        name,
        v,
        "must be a number, str, bool, None, sequence or dict",
    ))
}

/// An argument of a function itself (not of a study's spec) as `T`: a value
/// of the wrong type (`TypeError`) or outside `T`'s range (`ValueError`,
/// e.g. a negative count) is refused naming the argument and `expected`.
fn arg<'py, T>(
    name: &str,
    v: Option<&Bound<'py, PyAny>>,
    expected: &str,
    extract: impl Fn(&Bound<'py, PyAny>) -> PyResult<T>,
) -> PyResult<Option<T>> {
    let Some(v) = v.filter(|v| !v.is_none()) else {
        return Ok(None);
    };
    extract(v).map(Some).map_err(|e| {
        let type_error = e.is_instance_of::<PyTypeError>(v.py());
        refused(type_error, name, v, format!("must be {expected}"))
    })
}

/// A checkpoint file given as `name`, its folder checked up front (as the
/// command checks `--checkpoint`).
fn checkpoint_file(name: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<PathBuf>> {
    let path = arg(name, v, "a str or os.PathLike", |v| v.extract::<PathBuf>())?;
    if let Some(p) = &path {
        granular_studies::files::check_writable(name, p).map_err(PyValueError::new_err)?;
    }
    Ok(path)
}

/// The run-control arguments every study takes: the checkpoint file and
/// the seconds between checkpoints.
fn run_args(
    checkpoint: Option<&Bound<'_, PyAny>>,
    every: Option<&Bound<'_, PyAny>>,
) -> PyResult<(Option<PathBuf>, Option<f64>)> {
    let path = checkpoint_file("checkpoint", checkpoint)?;
    let every = arg("checkpoint_every", every, "a number of seconds", |v| {
        v.extract::<f64>()
    })?;
    Ok((path, every))
}

/// The `threads` argument of `phase` and `resume` (the other studies take
/// it in their spec), in [1, 1024] or None (all cores).
fn threads_arg(threads: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let t = arg("threads", threads, "an int in [1, 1024] or None", |v| {
        v.extract::<usize>()
    })?;
    granular_studies::exec::resources::threads(t)
        .map_err(|e| py_err(granular_studies::StudyError::from(e).into()))
}

/// JSON as Python objects.
fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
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

/// The spec `base` (a study's defaults as JSON) with the keyword arguments
/// `kwargs` in place of its fields; a value the spec refuses is named (a
/// `TypeError` for a value of the wrong type, else a `ValueError`).
fn spec_of<T: DeserializeOwned>(mut base: Value, kwargs: &Bound<'_, PyDict>) -> PyResult<T> {
    let given: Vec<(String, Value)> = kwargs
        .iter()
        .map(|(k, v)| {
            let k = k.extract::<String>()?;
            let v = to_json(&k, &v)?;
            Ok((k, v))
        })
        .collect::<PyResult<_>>()?;
    let defaults = base.clone();
    for (k, v) in &given {
        base[k.as_str()] = v.clone();
    }
    serde_json::from_value(base).map_err(|whole| {
        // the first argument that the spec refuses on its own
        for (k, v) in &given {
            let mut one = defaults.clone();
            one[k.as_str()] = v.clone();
            if let Err(e) = serde_json::from_value::<T>(one) {
                let e = e.to_string();
                // serde's message of a value of the wrong type
                let wrong_type = e.starts_with("invalid type: ");
                let msg = if e.starts_with("invalid ") && e.contains(" = ") {
                    e
                } else {
                    format!("invalid {k} = {v}: {e}")
                };
                return if wrong_type {
                    PyTypeError::new_err(msg)
                } else {
                    PyValueError::new_err(msg)
                };
            }
        }
        PyValueError::new_err(whole.to_string())
    })
}

fn json<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).expect("serialisable")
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

/// Python as the executor's monitor: the progress callback, and between
/// steps the interpreter's signal handlers (Ctrl-C: `KeyboardInterrupt`).
/// A Python exception (the callback's or `KeyboardInterrupt`) stops the
/// run like an interrupt and is raised when it has stopped.
struct PythonMonitor {
    progress: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Monitor for PythonMonitor {
    fn progress(&mut self, fraction: f64) {
        if let Some(cb) = &self.progress {
            if let Err(e) = Python::attach(|py| cb.call1(py, (fraction,)).map(drop)) {
                self.error.get_or_insert(e);
            }
        }
    }
    fn interrupts(&mut self) -> usize {
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            self.error.get_or_insert(e);
        }
        usize::from(self.error.is_some())
    }
    fn resume_hint(&self, path: &Path) -> String {
        format!(
            "continue with granular.resume({:?})",
            path.display().to_string()
        )
    }
}

/// Runs `job` to completion with the GIL released, checkpointing to
/// `checkpoint` every `every` seconds (default 300) and on an interrupt.
fn run<J: Job + Send>(
    py: Python<'_>,
    job: &mut J,
    checkpoint: Option<PathBuf>,
    every: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<()> {
    let mut ck = Checkpoints::new(checkpoint, every).map_err(py_err)?;
    ck.on_interrupt = None;
    let mut monitor = PythonMonitor {
        progress,
        error: None,
    };
    let done = py.detach(|| drive(job, &ck, &mut monitor));
    match (done, monitor.error) {
        (Ok(()), None) => Ok(()),
        // the callback failed in the last step
        (Ok(()), Some(e)) => Err(e),
        (Err(ExecError::Interrupted(_)), Some(e)) => Err(e),
        (Err(e), _) => Err(py_err(e)),
    }
}

/// The result of a steady-state run: the document, φ, the local slopes
/// and the deep φ as arrays.
fn hcs_result<'py>(py: Python<'py>, f: &HcsFinished) -> PyResult<Bound<'py, PyAny>> {
    let doc = to_py(py, &f.document())?;
    let d = doc.cast::<PyDict>()?;
    let (mut phi, mut slope, mut deep) = (Arrays::default(), Arrays::default(), Arrays::default());
    let mut levels = None;
    for (name, col) in arrays::hcs(&f.result).columns {
        if name == "deep_levels" {
            levels = Some(col);
        } else if let Some(k) = name.strip_prefix("deep_") {
            deep.columns.push((k.to_string(), col));
        } else if let Some(k) = name.strip_prefix("local_slope_") {
            slope.columns.push((k.to_string(), col));
        } else if name == "local_slope" {
            slope.columns.push(("slope".into(), col));
        } else {
            phi.columns.push((name, col));
        }
    }
    d.set_item("phi", array_dict(py, phi)?)?;
    d.set_item("local_slope", array_dict(py, slope)?)?;
    if let Some(dd) = d.get_item("deep")?.filter(|x| !x.is_none()) {
        let dd = dd.cast::<PyDict>()?;
        dd.set_item("phi", array_dict(py, deep)?)?;
        if let (Some(Column::F64(z)), Some(l)) = (levels, dd.get_item("levels")?) {
            l.set_item("z", z.into_pyarray(py))?;
        }
    }
    Ok(doc)
}

/// The scaled HCS / white-noise study (`granular tail`) of the keyword
/// arguments (`precision` first sets the sizes).
#[pyfunction]
#[pyo3(signature = (spec, *, precision=None, checkpoint=None, checkpoint_every=None, progress=None))]
fn estimate<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyDict>,
    precision: Option<Bound<'py, PyAny>>,
    checkpoint: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (checkpoint, checkpoint_every) = run_args(checkpoint.as_ref(), checkpoint_every.as_ref())?;
    let precision = arg("precision", precision.as_ref(), "a str", |v| {
        v.extract::<String>()
    })?;
    let mut base = json(&TailSpec::DEFAULT);
    if let Some(p) = precision {
        let sizes = p
            .parse::<Precision>()
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .sizes();
        base["particles"] = sizes.0.into();
        base["replicas"] = sizes.1.into();
        base["collisions"] = sizes.2.into();
    }
    let spec: TailSpec = spec_of(base, spec)?;
    let study = spec.study().map_err(|e| py_err(e.into()))?;
    let mut job = HcsJob::start(&study, Value::Null, Solo).map_err(py_err)?;
    run(py, &mut job, checkpoint, checkpoint_every, progress)?;
    let f = job.finish().map_err(py_err)?.expect("one process");
    hcs_result(py, &f)
}

/// A free-cooling run with the Haff fit (`granular cool`).
#[pyfunction]
#[pyo3(signature = (spec, *, checkpoint=None, checkpoint_every=None, progress=None))]
fn cool<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyDict>,
    checkpoint: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (checkpoint, checkpoint_every) = run_args(checkpoint.as_ref(), checkpoint_every.as_ref())?;
    let spec: CoolSpec = spec_of(json(&CoolSpec::DEFAULT), spec)?;
    let study = spec.study().map_err(|e| py_err(e.into()))?;
    let mut job = CoolJob::start(&study, Value::Null, Solo).map_err(py_err)?;
    run(py, &mut job, checkpoint, checkpoint_every, progress)?;
    cool_result(py, job)
}

fn cool_result<'py>(py: Python<'py>, job: CoolJob<Solo>) -> PyResult<Bound<'py, PyAny>> {
    let f = job.finish().map_err(py_err)?.expect("one process");
    let doc = to_py(py, &f.document())?;
    doc.set_item(
        "trace",
        array_dict(py, arrays::cooling_trace(&f.trace.trace))?,
    )?;
    Ok(doc)
}

/// An event-driven MD cooling run (`granular md`).
#[pyfunction]
#[pyo3(signature = (spec, *, checkpoint=None, checkpoint_every=None, progress=None))]
fn md<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyDict>,
    checkpoint: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (checkpoint, checkpoint_every) = run_args(checkpoint.as_ref(), checkpoint_every.as_ref())?;
    let spec: MdSpec = spec_of(json(&MdSpec::DEFAULT), spec)?;
    fn go<'py, const D: usize>(
        py: Python<'py>,
        spec: &MdSpec,
        checkpoint: Option<PathBuf>,
        every: Option<f64>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let mut job = MdJob::<D>::start(spec, Value::Null).map_err(py_err)?;
        run(py, &mut job, checkpoint, every, progress)?;
        md_result(py, &job)
    }
    match spec.dim {
        2 => go::<2>(py, &spec, checkpoint, checkpoint_every, progress),
        _ => go::<3>(py, &spec, checkpoint, checkpoint_every, progress),
    }
}

fn md_result<'py, const D: usize>(py: Python<'py>, job: &MdJob<D>) -> PyResult<Bound<'py, PyAny>> {
    let doc = to_py(py, &job.document())?;
    let run = job.run();
    doc.set_item("trace", array_dict(py, arrays::md_trace(run.trace()))?)?;
    let sim = run.sim();
    let state = arrays::md_state(
        &sim.positions(),
        &sim.velocities(),
        sim.particle_collisions(),
        run.concentration().1,
    );
    doc.set_item("state", array_dict(py, state)?)?;
    Ok(doc)
}

/// A phase-diagram sweep (`granular phase`): the runs in batches of two
/// per thread with the GIL released, the document plus a table of the
/// points as arrays.
#[pyfunction]
#[pyo3(signature = (spec, *, threads=None, checkpoint=None, checkpoint_every=None, progress=None))]
fn phase<'py>(
    py: Python<'py>,
    spec: &Bound<'py, PyDict>,
    threads: Option<Bound<'py, PyAny>>,
    checkpoint: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let (checkpoint, checkpoint_every) = run_args(checkpoint.as_ref(), checkpoint_every.as_ref())?;
    let n = threads_arg(threads.as_ref())?;
    let options: SweepOptions = spec_of(json(&SweepOptions::DEFAULT), spec)?;
    let grid = options.grid().map_err(|e| py_err(e.into()))?;
    let mut job = SweepJob::start(options, grid, Value::Null, n, Solo).map_err(py_err)?;
    run(py, &mut job, checkpoint, checkpoint_every, progress)?;
    phase_result(py, job)
}

fn phase_result<'py>(py: Python<'py>, job: SweepJob<Solo>) -> PyResult<Bound<'py, PyAny>> {
    let f = job.finish().map_err(py_err)?.expect("one process");
    let doc = f.document();
    let d = to_py(py, &doc)?;
    // the points (inelastic, then the elastic controls) as columns
    let rows: Vec<&Value> = doc["points"]
        .as_array()
        .into_iter()
        .flatten()
        .chain(doc["controls"]["elastic"].as_array().into_iter().flatten())
        .collect();
    let col = |k: &str| {
        rows.iter()
            .map(|p| p[k].as_f64().unwrap_or(f64::NAN))
            .collect::<Vec<f64>>()
            .into_pyarray(py)
    };
    let table = PyDict::new(py);
    for k in [
        "restitution",
        "one_minus_r",
        "control",
        "window",
        "confidence",
    ] {
        table.set_item(k, col(k))?;
    }
    table.set_item(
        "phase",
        PyList::new(py, rows.iter().map(|p| p["phase"].as_str().unwrap_or("")))?,
    )?;
    d.set_item("table", table)?;
    Ok(d)
}

/// Continues the run of a checkpoint (the command's or Python's), writing
/// later checkpoints to the same file; returns its command and result.
#[pyfunction]
#[pyo3(signature = (path, *, threads=None, checkpoint_every=None, progress=None))]
fn resume<'py>(
    py: Python<'py>,
    path: Bound<'py, PyAny>,
    threads: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<(String, Bound<'py, PyAny>)> {
    let path = checkpoint_file("path", Some(&path))?
        .ok_or_else(|| PyTypeError::new_err("invalid path = None: must be a str or os.PathLike"))?;
    let (_, checkpoint_every) = run_args(None, checkpoint_every.as_ref())?;
    let threads = threads_arg(threads.as_ref())?;
    let read = checkpoint::read(&path).map_err(py_err)?;
    let ck = Some(path.clone());
    let body = read.payload.as_slice();
    let result = match read.command.as_str() {
        "tail" => {
            let cp = checkpoint::decode(&path, body);
            let mut job = HcsJob::resume(Some(cp), threads, Solo).map_err(py_err)?;
            run(py, &mut job, ck, checkpoint_every, progress)?;
            let f = job.finish().map_err(py_err)?.expect("one process");
            hcs_result(py, &f)?
        }
        "cool" => {
            let cp = checkpoint::decode(&path, body);
            let mut job = CoolJob::resume(Some(cp), threads, Solo).map_err(py_err)?;
            run(py, &mut job, ck, checkpoint_every, progress)?;
            cool_result(py, job)?
        }
        "phase" => {
            let cp = SweepCheckpoint::decode(&path, read.format, body);
            let mut job = SweepJob::resume(Some(cp), threads, Solo).map_err(py_err)?;
            run(py, &mut job, ck, checkpoint_every, progress)?;
            phase_result(py, job)?
        }
        "md" => {
            fn go<'py, const D: usize>(
                py: Python<'py>,
                path: &Path,
                format: FormatVersion,
                body: &[u8],
                every: Option<f64>,
                progress: Option<Py<PyAny>>,
            ) -> PyResult<Bound<'py, PyAny>> {
                let mut job = MdJob::<D>::resume(path, format, body).map_err(py_err)?;
                run(py, &mut job, Some(path.to_path_buf()), every, progress)?;
                md_result(py, &job)
            }
            match granular_studies::md::run::payload_dim(&path, body).map_err(py_err)? {
                2 => go::<2>(py, &path, read.format, body, checkpoint_every, progress)?,
                3 => go::<3>(py, &path, read.format, body, checkpoint_every, progress)?,
                d => {
                    return Err(PyValueError::new_err(format!(
                        "checkpoint {} refused: dimension {d} is not 2 or 3",
                        path.display()
                    )))
                }
            }
        }
        other => {
            return Err(PyValueError::new_err(format!(
                "checkpoint {} is of command `{other}`, which cannot be resumed by this build",
                path.display()
            )))
        }
    };
    Ok((read.command, result))
}

/// The defaults of a study's inputs (`"estimate"`, `"cool"`, `"md"`,
/// `"phase"`): the library's, which the command's flags show too.
#[pyfunction]
fn defaults<'py>(py: Python<'py>, study: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let study = arg("study", Some(&study), "a str", |v| v.extract::<String>())?.unwrap_or_default();
    let v = match study.as_str() {
        "estimate" | "tail" => json(&TailSpec::DEFAULT),
        "cool" => json(&CoolSpec::DEFAULT),
        "md" => json(&MdSpec::DEFAULT),
        "phase" => json(&SweepOptions::DEFAULT),
        other => {
            return Err(PyValueError::new_err(format!(
                "invalid study = {other:?}: must be \"estimate\", \"cool\", \"md\" or \"phase\""
            )))
        }
    };
    to_py(py, &v)
}

/// The extension module.
#[pymodule]
fn _granular(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(cool, m)?)?;
    m.add_function(wrap_pyfunction!(md, m)?)?;
    m.add_function(wrap_pyfunction!(phase, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
