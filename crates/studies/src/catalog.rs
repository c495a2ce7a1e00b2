//! The studies behind one interface, for a front end that knows them by
//! name only (the Python package): a study's defaults, a run started from
//! named inputs (JSON values over the study's defaults, validated by its
//! spec), a run resumed from its checkpoint, and its result as one JSON
//! document with numeric tables placed in it.
//!
//! A study joins by adding its [`Study`] to [`STUDIES`]; a front end that
//! goes through this module needs no change (see docs/ARCHITECTURE.md, "to
//! add a study").

use crate::arrays::Arrays;
use crate::exec::checkpoint::{self, Read};
use crate::exec::group::Solo;
use crate::exec::replicas::{ReplicaJob, ReplicaRun};
use crate::exec::{drive, Checkpoints, ExecError, Job, Monitor};
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;
use std::path::Path;

/// Named inputs in the order given: (name, value as JSON).
pub type Inputs = [(String, Value)];

/// A run of a study, as [`Study::start`] and [`Study::resume`] give it.
pub type BoxedRun = Box<dyn Run>;

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum CatalogError {
    /// An input of the wrong type (Python's `TypeError`), the message
    /// naming it: `invalid NAME = VALUE: …`.
    #[error("{0}")]
    WrongType(String),
    /// Anything else: a value out of range (exit code 2), a failed start.
    #[error(transparent)]
    Exec(#[from] ExecError),
}

/// A study as a front end sees it.
#[derive(Debug)]
pub struct Study {
    /// The command name: the checkpoint's header, the key of [`find`].
    pub name: &'static str,
    /// Other names [`find`] accepts (a front end's own name of the study).
    pub aliases: &'static [&'static str],
    /// The defaults of the inputs (the spec's defaults as JSON).
    pub defaults: fn() -> Value,
    /// Starts a run of the inputs over the defaults.
    pub start: fn(&Inputs) -> Result<BoxedRun, CatalogError>,
    /// Resumes the run of a checkpoint read from `path` with `threads`.
    pub resume: fn(&Path, &Read, usize) -> Result<BoxedRun, ExecError>,
}

/// Every study that [`find`] and [`resume`] know.
pub static STUDIES: &[&Study] = &[
    &crate::hcs::job::STUDY,
    &crate::cooling::job::STUDY,
    &crate::md::job::STUDY,
    &crate::phase::sweep::STUDY,
];

/// The study called `name` (or one of its aliases); bad input otherwise,
/// naming the known ones.
pub fn find(name: &str) -> Result<&'static Study, ExecError> {
    STUDIES
        .iter()
        .copied()
        .find(|s| s.name == name || s.aliases.contains(&name))
        .ok_or_else(|| {
            let known: Vec<String> = STUDIES
                .iter()
                .map(|s| format!("{:?}", s.aliases.first().unwrap_or(&s.name)))
                .collect();
            let (last, rest) = known.split_last().expect("studies");
            ExecError::Refused(format!(
                "invalid study = {name:?}: must be {} or {last}",
                rest.join(", ")
            ))
        })
}

/// The run of the checkpoint `path` (any study's), driven with `threads`
/// where the study takes them: the study's name and the run.
pub fn resume(path: &Path, threads: usize) -> Result<(&'static str, Box<dyn Run>), ExecError> {
    let read = checkpoint::read(path)?;
    let study = STUDIES
        .iter()
        .find(|s| s.name == read.command)
        .ok_or_else(|| {
            ExecError::Refused(format!(
                "checkpoint {} is of command `{}`, which cannot be resumed by this build",
                path.display(),
                read.command
            ))
        })?;
    Ok((study.name, (study.resume)(path, &read, threads)?))
}

/// A run of any study: driven by the executor, then its [`Output`].
pub trait Run: Send {
    /// Drives the run to completion ([`drive`]).
    fn drive(
        &mut self,
        checkpoints: &Checkpoints,
        monitor: &mut dyn Monitor,
    ) -> Result<(), ExecError>;
    /// The result of the completed run.
    fn finish(self: Box<Self>) -> Result<Output, ExecError>;
}

/// A study's result: its JSON document (the command's `--json`) and its
/// tables (the command's `--npz` arrays) placed in the document.
#[derive(Debug, Clone, PartialEq)]
pub struct Output {
    /// The document.
    pub document: Value,
    /// The tables, in order.
    pub tables: Vec<Table>,
}

/// Columns to place in a document at a path of keys.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The keys from the document's root; all but the last name objects
    /// that exist.
    pub at: Vec<&'static str>,
    /// Numeric columns (numpy arrays in Python).
    pub columns: Arrays,
    /// Text columns (lists of str), after the numeric ones.
    pub labels: Vec<(String, Vec<String>)>,
    /// True: the columns join the object already at `at`; false: they
    /// replace whatever is there.
    pub merge: bool,
}

impl Table {
    /// Numeric columns replacing the value at `at`.
    pub fn at(at: &[&'static str], columns: Arrays) -> Self {
        Table {
            at: at.to_vec(),
            columns,
            labels: Vec::new(),
            merge: false,
        }
    }
}

/// A job whose completed run gives an [`Output`]: every such job is a
/// [`Run`].
pub trait Finish: Job + Send {
    /// The result of the completed run.
    fn output(self) -> Result<Output, ExecError>;
}

impl<J: Finish> Run for J {
    fn drive(
        &mut self,
        checkpoints: &Checkpoints,
        monitor: &mut dyn Monitor,
    ) -> Result<(), ExecError> {
        drive(self, checkpoints, monitor)
    }
    fn finish(self: Box<Self>) -> Result<Output, ExecError> {
        (*self).output()
    }
}

/// The result of a completed replica run (rank 0's, one process).
pub trait IntoOutput {
    /// Document and tables.
    fn into_output(self) -> Output;
}

impl<R> Finish for ReplicaJob<R, Solo>
where
    R: ReplicaRun + Send,
    R::Finished: IntoOutput,
{
    fn output(self) -> Result<Output, ExecError> {
        let done = ReplicaJob::finish(self)?;
        Ok(done.expect("one process finishes").into_output())
    }
}

/// `v` as JSON (a spec's defaults).
pub fn json<T: Serialize>(v: &T) -> Value {
    serde_json::to_value(v).expect("a spec serialises")
}

/// Removes the input `name` from `inputs` and returns its value (None when
/// not given or null).
pub fn take(inputs: &Inputs, name: &str) -> (Vec<(String, Value)>, Option<Value>) {
    let mut found = None;
    let rest = inputs
        .iter()
        .filter(|(k, v)| {
            if k == name {
                found = (!v.is_null()).then(|| v.clone());
                false
            } else {
                true
            }
        })
        .cloned()
        .collect();
    (rest, found)
}

/// The spec `T` of `base` (a study's defaults as JSON) with `inputs` in
/// place of its fields; the first input that the spec refuses on its own is
/// named (`WrongType` for a value of the wrong type).
pub fn spec_of<T: DeserializeOwned>(mut base: Value, inputs: &Inputs) -> Result<T, CatalogError> {
    let defaults = base.clone();
    for (k, v) in inputs {
        base[k.as_str()] = v.clone();
    }
    serde_json::from_value(base).map_err(|whole| {
        for (k, v) in inputs {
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
                    CatalogError::WrongType(msg)
                } else {
                    ExecError::Refused(msg).into()
                };
            }
        }
        ExecError::Refused(whole.to_string()).into()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_study_is_found_by_name_and_alias_and_unknown_names_are_refused() {
        for s in STUDIES {
            assert_eq!(find(s.name).unwrap().name, s.name);
            for a in s.aliases {
                assert_eq!(find(a).unwrap().name, s.name);
            }
            assert!((s.defaults)().is_object(), "{}", s.name);
        }
        let e = find("nope").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(
            e.to_string(),
            "invalid study = \"nope\": must be \"estimate\", \"cool\", \"md\" or \"phase\""
        );
    }

    #[test]
    fn inputs_are_validated_by_the_spec_and_the_wrong_one_is_named() {
        let tail = find("tail").unwrap();
        let bad = [("restitution".to_string(), Value::from(1.5))];
        match (tail.start)(&bad) {
            Err(CatalogError::Exec(e)) => {
                assert_eq!(e.exit_code(), 2);
                assert!(e.to_string().contains("restitution"), "{e}");
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("restitution 1.5 accepted"),
        }
        let wrong = [("particles".to_string(), Value::from("many"))];
        match (tail.start)(&wrong) {
            Err(CatalogError::WrongType(m)) => assert!(m.contains("particles"), "{m}"),
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("particles \"many\" accepted"),
        }
    }

    #[test]
    fn take_removes_the_named_input() {
        let inputs = [
            ("a".to_string(), Value::from(1)),
            ("b".to_string(), Value::Null),
        ];
        let (rest, a) = take(&inputs, "a");
        assert_eq!(a, Some(Value::from(1)));
        assert_eq!(rest, vec![("b".to_string(), Value::Null)]);
        assert_eq!(take(&inputs, "b").1, None);
    }
}
