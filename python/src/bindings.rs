//! The functions of `granular._granular` (see the crate docs): `run` maps
//! a study's keyword arguments onto the library's inputs of the study found
//! by name in [`granular_studies::catalog`] (its defaults and validation
//! are the study's spec: `TailSpec`, `CoolSpec`, `MdSpec`, `SweepOptions`),
//! drives it with the library's executor ([`granular_studies::exec`],
//! Python as its monitor: the progress callback, `KeyboardInterrupt`,
//! checkpoints) and returns the study's JSON document as Python objects
//! with its tables as numpy arrays (those of the command's `--npz`,
//! [`granular_studies::arrays`]); `resume` does the same for a checkpoint
//! of any study, `defaults` lists a study's defaults. Nothing here knows a
//! study by type: a new study in the catalog needs no change here.

use granular_studies::arrays::{Arrays, Column};
use granular_studies::catalog::{self, CatalogError, Run};
use granular_studies::exec::{Checkpoints, ExecError, Monitor};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyInt, PyList};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, LazyLock};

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

/// The keyword arguments of a study as the catalog's inputs (in order).
fn inputs(kwargs: &Bound<'_, PyDict>) -> PyResult<Vec<(String, Value)>> {
    kwargs
        .iter()
        .map(|(k, v)| {
            let k = k.extract::<String>()?;
            let v = to_json(&k, &v)?;
            Ok((k, v))
        })
        .collect()
}

/// A study that could not start as a Python exception.
fn catalog_err(e: CatalogError) -> PyErr {
    match e {
        CatalogError::WrongType(m) => PyTypeError::new_err(m),
        CatalogError::Exec(e) => py_err(e),
    }
}

/// Named arrays into the dict `d` as numpy arrays (float64 or uint64).
fn fill(py: Python<'_>, d: &Bound<'_, PyDict>, a: Arrays) -> PyResult<()> {
    for (name, col) in a.columns {
        match col {
            Column::F64(x) => d.set_item(name, x.into_pyarray(py))?,
            Column::U64(x) => d.set_item(name, x.into_pyarray(py))?,
        }
    }
    Ok(())
}

/// Set by SIGINT while a run is driven ([`SigintWatch`]); readable from
/// any thread, unlike the interpreter's own flag.
static SIGINT_SEEN: LazyLock<Arc<AtomicBool>> = LazyLock::new(|| Arc::new(AtomicBool::new(false)));

/// The interrupt probe handed to a job whose steps are long (`phase`: a
/// batch of whole MD runs on the worker threads, minutes to hours): 1 once
/// SIGINT was seen during this run.
fn sigint_probe() -> usize {
    usize::from(SIGINT_SEEN.load(Ordering::SeqCst))
}

/// A SIGINT hook for the time of one run, in front of the interpreter's
/// handler: it sets [`SIGINT_SEEN`] and the chained handler then trips
/// Python's own flag as before, so `KeyboardInterrupt` is raised as usual.
/// Python runs its handlers on the main thread only, between bytecodes; a
/// step that runs on worker threads never gives it the chance, and a
/// `phase` batch went on for its whole length after a Ctrl-C. Installed
/// only while SIGINT has Python's default handler (a handler of the
/// user's own, `SIG_IGN` or `SIG_DFL` are left alone and the job is
/// interrupted between steps, as before).
struct SigintWatch(Option<signal_hook::SigId>);

impl SigintWatch {
    fn install(py: Python<'_>) -> Self {
        SIGINT_SEEN.store(false, Ordering::SeqCst);
        let default = || -> PyResult<bool> {
            let signal = py.import("signal")?;
            let current = signal.call_method1("getsignal", (signal.getattr("SIGINT")?,))?;
            Ok(current.is(&signal.getattr("default_int_handler")?))
        };
        if !default().unwrap_or(false) {
            return Self(None);
        }
        Self(
            signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&SIGINT_SEEN)).ok(),
        )
    }

    fn probe(&self) -> Option<fn() -> usize> {
        self.0.map(|_| sigint_probe as fn() -> usize)
    }
}

impl Drop for SigintWatch {
    fn drop(&mut self) {
        if let Some(id) = self.0.take() {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Python as the executor's monitor: the progress callback, and between
/// steps the interpreter's signal handlers (Ctrl-C: `KeyboardInterrupt`).
/// A Python exception (the callback's or `KeyboardInterrupt`) stops the
/// run like an interrupt and is raised when it has stopped. During a step,
/// a job may watch [`SIGINT_SEEN`] through `probe`.
struct PythonMonitor {
    progress: Option<Py<PyAny>>,
    error: Option<PyErr>,
    probe: Option<fn() -> usize>,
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
        // a job that saw the probe cut its step short must see the same
        // interrupt here, or it would start the step again
        if self.error.is_none() && self.probe.is_some_and(|p| p() > 0) {
            self.error = Some(PyKeyboardInterrupt::new_err(""));
        }
        usize::from(self.error.is_some())
    }
    fn interrupt_probe(&self) -> Option<fn() -> usize> {
        self.probe
    }
    fn resume_hint(&self, path: &Path) -> String {
        format!(
            "continue with granular.resume({:?})",
            path.display().to_string()
        )
    }
}

/// Drives `run` to completion with the GIL released, checkpointing to
/// `checkpoint` every `every` seconds (default 300) and on an interrupt;
/// returns its result as Python objects: the document, its tables placed
/// in it as numpy arrays (those of the command's `--npz`) and lists of str.
fn drive<'py>(
    py: Python<'py>,
    mut run: Box<dyn Run>,
    checkpoint: Option<PathBuf>,
    every: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut ck = Checkpoints::new(checkpoint, every).map_err(py_err)?;
    ck.on_interrupt = None;
    let watch = SigintWatch::install(py);
    let mut monitor = PythonMonitor {
        progress,
        error: None,
        probe: watch.probe(),
    };
    let done = py.detach(|| run.drive(&ck, &mut monitor));
    drop(watch);
    match (done, monitor.error) {
        (Ok(()), None) => {}
        // the callback failed in the last step
        (Ok(()), Some(e)) => return Err(e),
        (Err(ExecError::Interrupted(_)), Some(e)) => return Err(e),
        (Err(e), _) => return Err(py_err(e)),
    }
    let out = run.finish().map_err(py_err)?;
    let doc = to_py(py, &out.document)?;
    for t in out.tables {
        let (last, parents) = t.at.split_last().expect("a table has a place");
        let mut at = doc.cast::<PyDict>()?.clone();
        for k in parents {
            at = at
                .get_item(k)?
                .ok_or_else(|| PyRuntimeError::new_err(format!("no field {k} for a table")))?
                .cast_into::<PyDict>()?;
        }
        let joined = if t.merge {
            at.get_item(last)?
                .and_then(|x| x.cast_into::<PyDict>().ok())
        } else {
            None
        };
        let table = joined.unwrap_or_else(|| PyDict::new(py));
        fill(py, &table, t.columns)?;
        for (name, words) in t.labels {
            table.set_item(name, PyList::new(py, words)?)?;
        }
        at.set_item(last, table)?;
    }
    Ok(doc)
}

/// Runs the study `study` (its name or alias in the library's catalog:
/// `"estimate"`, `"cool"`, `"md"`, `"phase"`) of the keyword arguments
/// `spec` over its defaults.
#[pyfunction]
#[pyo3(signature = (study, spec, *, checkpoint=None, checkpoint_every=None, progress=None))]
fn run<'py>(
    py: Python<'py>,
    study: &str,
    spec: &Bound<'py, PyDict>,
    checkpoint: Option<Bound<'py, PyAny>>,
    checkpoint_every: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let study = catalog::find(study).map_err(py_err)?;
    let (checkpoint, checkpoint_every) = run_args(checkpoint.as_ref(), checkpoint_every.as_ref())?;
    let run = (study.start)(&inputs(spec)?).map_err(catalog_err)?;
    drive(py, run, checkpoint, checkpoint_every, progress)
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
    let (command, run) = catalog::resume(&path, threads).map_err(py_err)?;
    let result = drive(py, run, Some(path), checkpoint_every, progress)?;
    Ok((command.to_string(), result))
}

/// The defaults of a study's inputs (`"estimate"`, `"cool"`, `"md"`,
/// `"phase"`): the library's, which the command's flags show too.
#[pyfunction]
fn defaults<'py>(py: Python<'py>, study: Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let study = arg("study", Some(&study), "a str", |v| v.extract::<String>())?.unwrap_or_default();
    let study = catalog::find(&study).map_err(py_err)?;
    to_py(py, &(study.defaults)())
}

/// The extension module.
#[pymodule]
fn _granular(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(defaults, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
