//! A sweep in progress as the executor ([`crate::exec`]) drives it: each
//! step runs the next batch of this process's runs in parallel (largest
//! first); any point between batches is exact (the checkpoint holds the
//! finished runs; the rest are rerun from their seeds, bit-identically).
//! An interrupt cuts the runs of the batch in progress short (they ask for
//! it every [`crate::phase::CANCEL_EVENTS`] events, given the front end's
//! probe by [`crate::exec::Job::watch_interrupts`]): they are rerun from
//! their start after a resume.
//!
//! In an MPI job the runs are assigned to the ranks by cost
//! ([`crate::parts::balanced`]), and rank 0 gathers the finished ones for
//! checkpoints and documents: every run is a function of its own seed and
//! the document lists them in job order, so it is the single-process one
//! whatever the number of ranks.

use super::report::{self, Preset, SweepOptions};
use super::{Grid, RunResult, RunSpec};
use crate::arrays::Arrays;
use crate::catalog::{self, CatalogError, Finish, Inputs, Output, Run, Study, Table};
use crate::exec::checkpoint::{self, FormatVersion, Read};
use crate::exec::group::{self, Channel, Group, Solo};
use crate::exec::{resources, with_traffic, ExecError, Job};
use crate::StudyError;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;
use std::time::Instant;

/// The payload of a `phase` checkpoint: the options, the front end's data,
/// the grid and every finished run (an MPI job gathers the finished runs
/// of every rank into it, so it resumes with any number of ranks).
#[derive(Serialize, Deserialize)]
pub struct SweepCheckpoint {
    /// The options (their preset and bootstrap make the document).
    pub options: SweepOptions,
    /// The front end's data (the command's outputs; `null` from Python).
    #[serde(default)]
    pub outputs: Value,
    /// The grid.
    pub grid: Grid,
    /// The finished runs by job index.
    pub done: Vec<(usize, RunResult)>,
    /// Wall-clock seconds of the earlier segments.
    pub wall_seconds: f64,
}

/// The payload of a format-1 `phase` checkpoint: the command's flags.
#[derive(Deserialize)]
struct LegacyCheckpoint {
    args: Value,
    grid: Grid,
    every: f64,
    done: Vec<(usize, RunResult)>,
    wall_seconds: f64,
}

impl SweepCheckpoint {
    /// Decodes the payload of a `phase` checkpoint read from `path`. A
    /// format-1 payload held the command's flags: its options are read
    /// from them, and its outputs are the flags with the checkpoint period
    /// (`{"flags": …, "every": …}`), for the command to find its files in.
    pub fn decode(path: &Path, format: FormatVersion, body: &[u8]) -> Result<Self, ExecError> {
        match format {
            FormatVersion::V2 => checkpoint::decode(path, body),
            FormatVersion::V1 => {
                let old: LegacyCheckpoint = checkpoint::decode(path, body)?;
                let a = &old.args;
                let pair = |k: &str| -> Option<[f64; 2]> {
                    let v = a[k].as_array()?;
                    Some([v.first()?.as_f64()?, v.get(1)?.as_f64()?])
                };
                let points = a["points"].as_array().and_then(|v| match v.as_slice() {
                    [k] => Some([k.as_u64()? as usize; 2]),
                    [r, x] => Some([r.as_u64()? as usize, x.as_u64()? as usize]),
                    _ => None,
                });
                let options = SweepOptions {
                    preset: if a["full"] == true {
                        Preset::Full
                    } else {
                        Preset::Quick
                    },
                    dim: a["dim"].as_u64().map(|d| d as usize),
                    restitution_range: pair("restitution_range"),
                    control_range: pair("control_range"),
                    points,
                    replicas: a["replicas"].as_u64().map(|k| k as usize),
                    windows: a["windows"]
                        .as_array()
                        .map(|w| w.iter().filter_map(Value::as_f64).collect()),
                    collisions: a["collisions"].as_f64(),
                    packing_fraction: a["packing_fraction"].as_f64(),
                    tc: a["tc"].as_f64().unwrap_or(SweepOptions::DEFAULT.tc),
                    bootstrap: a["bootstrap"]
                        .as_u64()
                        .map_or(SweepOptions::DEFAULT.bootstrap, |b| b as usize),
                    elastic_controls: a["no_controls"] != true,
                    seed: a["seed"].as_u64().unwrap_or(old.grid.seed),
                    adaptive_rounds: None,
                    adaptive_windows: None,
                    adaptive_replicas: None,
                };
                Ok(Self {
                    options,
                    outputs: serde_json::json!({ "flags": old.args, "every": old.every }),
                    grid: old.grid,
                    done: old.done,
                    wall_seconds: old.wall_seconds,
                })
            }
        }
    }
}

/// What every rank of a resumed job learns from rank 0's checkpoint: all
/// but the finished runs themselves (which stay on rank 0), and which runs
/// those are.
#[derive(Serialize, Deserialize)]
struct ResumeSetup {
    options: SweepOptions,
    outputs: Value,
    grid: Grid,
    done: Vec<usize>,
    wall_seconds: f64,
}

/// A run's cost in whole units (for the all-reduce of the progress).
fn cost_units(spec: &RunSpec) -> u64 {
    Grid::cost(spec).round().max(1.0) as u64
}

/// A sweep in progress (see the module docs).
pub struct SweepJob<G: Group> {
    options: SweepOptions,
    outputs: Value,
    grid: Grid,
    jobs: Vec<RunSpec>,
    /// This rank's jobs (all of them for one process) by decreasing cost.
    mine: Vec<usize>,
    /// The finished runs this rank holds (rank 0: also those of the
    /// checkpoint it resumed from).
    results: Vec<Option<RunResult>>,
    /// The cost of the runs finished by all ranks.
    done_cost: f64,
    pool: rayon::ThreadPool,
    batch: usize,
    wall_before: f64,
    start: Instant,
    group: G,
    /// This process's interrupt count ([`Job::watch_interrupts`]).
    interrupts: Option<fn() -> usize>,
}

/// A completed sweep (rank 0).
pub struct SweepFinished {
    /// The options.
    pub options: SweepOptions,
    /// The grid.
    pub grid: Grid,
    /// Every run, in job order.
    pub results: Vec<RunResult>,
    /// Wall-clock seconds (all segments).
    pub wall: f64,
    /// The traffic between the ranks (None for one process).
    pub traffic: Option<Value>,
}

impl SweepFinished {
    /// The JSON document ([`report::document`], with the traffic of an MPI
    /// job).
    pub fn document(&self) -> Value {
        let doc = report::document(
            self.options.preset,
            &self.grid,
            self.options.bootstrap,
            &self.results,
            self.wall,
        );
        with_traffic(doc, self.traffic.clone())
    }
}

impl<G: Group> SweepJob<G> {
    /// Starts the sweep of `options` (its grid made by rank 0 and shared)
    /// on `threads` threads per rank; `outputs`: the front end's data.
    pub fn start(
        options: SweepOptions,
        grid: Grid,
        outputs: Value,
        threads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        Self::new(options, outputs, grid, &[], Vec::new(), 0.0, threads, group)
    }

    /// Resumes a sweep from its checkpoint read by rank 0 (`read`, None on
    /// the other ranks) with `threads` threads per rank and any number of
    /// ranks: the runs left are assigned anew.
    pub fn resume(
        read: Option<Result<SweepCheckpoint, ExecError>>,
        threads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        let mut held = Vec::new();
        let setup = read.map(|r| -> Result<ResumeSetup, ExecError> {
            let cp = r?;
            cp.grid.validate()?;
            let done = cp.done.iter().map(|(i, _)| *i).collect();
            held = cp.done;
            Ok(ResumeSetup {
                options: cp.options,
                outputs: cp.outputs,
                grid: cp.grid,
                done,
                wall_seconds: cp.wall_seconds,
            })
        });
        // (on the checkpoint channel: what a resume shares of its checkpoint)
        let s: ResumeSetup = group::share(&group, setup, Channel::Checkpoints)?;
        Self::new(
            s.options,
            s.outputs,
            s.grid,
            &s.done,
            held,
            s.wall_seconds,
            threads,
            group,
        )
    }

    /// The sweep of `grid` with the runs `done` finished (their indices;
    /// `held`: the finished runs this rank holds, rank 0's checkpoint).
    #[allow(clippy::too_many_arguments)]
    fn new(
        options: SweepOptions,
        outputs: Value,
        grid: Grid,
        done: &[usize],
        held: Vec<(usize, RunResult)>,
        wall_before: f64,
        nthreads: usize,
        group: G,
    ) -> Result<Self, ExecError> {
        let local = Self::assemble(grid, done, held, nthreads, &group);
        let (jobs, mine, results, done_cost, pool, grid) = group::agree(&group, local)?;
        Ok(Self {
            options,
            outputs,
            grid,
            jobs,
            mine,
            results,
            done_cost,
            pool,
            batch: 2 * nthreads,
            wall_before,
            start: Instant::now(),
            group,
            interrupts: None,
        })
    }

    #[allow(clippy::type_complexity)]
    fn assemble(
        grid: Grid,
        done: &[usize],
        held: Vec<(usize, RunResult)>,
        nthreads: usize,
        group: &G,
    ) -> Result<
        (
            Vec<RunSpec>,
            Vec<usize>,
            Vec<Option<RunResult>>,
            f64,
            rayon::ThreadPool,
            Grid,
        ),
        ExecError,
    > {
        let refused = || {
            ExecError::Refused("checkpoint refused: its finished runs do not match its grid".into())
        };
        let jobs = grid.jobs();
        let mut finished = vec![false; jobs.len()];
        for &i in done {
            if i >= jobs.len() {
                return Err(refused());
            }
            finished[i] = true;
        }
        let mut results: Vec<Option<RunResult>> = vec![None; jobs.len()];
        for (i, r) in held {
            // (a finished run holds one result per window of its spec)
            let windows = r.windows.iter().map(|w| w.window);
            if i >= jobs.len()
                || r.spec != jobs[i]
                || !finished[i]
                || !windows.eq(r.spec.windows.iter().copied())
            {
                return Err(refused());
            }
            results[i] = Some(r);
        }
        // the runs left, by decreasing cost, assigned to the ranks by cost
        let left: Vec<usize> = report::by_decreasing_cost(&jobs)
            .into_iter()
            .filter(|&i| !finished[i])
            .collect();
        let costs: Vec<f64> = left.iter().map(|&i| cost_units(&jobs[i]) as f64).collect();
        let part = crate::parts::balanced(&costs, group.size());
        let mine: Vec<usize> = left
            .iter()
            .zip(&part)
            .filter(|(_, &p)| p == group.rank())
            .map(|(&i, _)| i)
            .collect();
        let done_cost = (0..jobs.len())
            .filter(|&i| finished[i])
            .map(|i| cost_units(&jobs[i]) as f64)
            .sum();
        // the memory of the runs in flight at once: this rank's largest
        // (particles and cells)
        let mut sizes = mine
            .iter()
            .map(|&i| super::run_bytes(&jobs[i]))
            .collect::<Result<Vec<f64>, _>>()?;
        sizes.sort_by(|a, b| b.total_cmp(a));
        let peak: f64 = sizes.iter().take(nthreads).sum();
        crate::exec::resources::check_memory(
            peak,
            "lower --control-range or --threads, or raise --packing-fraction",
        )?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(nthreads)
            .build()
            .map_err(|e| ExecError::Failed(format!("thread pool: {e}")))?;
        Ok((jobs, mine, results, done_cost, pool, grid))
    }

    /// Every run finished: rank 0 places the points of the next adaptive
    /// round from all finished runs ([`Grid::next_round`]), every rank
    /// takes the grid with them and its share of their runs (by cost). The
    /// finished runs stay where they are.
    fn next_round(&mut self) -> Result<(), ExecError> {
        let done = self.gathered(Channel::Results)?;
        let grid = done.map(|d| {
            let results: Vec<RunResult> = d.into_iter().map(|(_, r)| r).collect();
            let mut g = self.grid.clone();
            let points = g.next_round(&results);
            g.placed.push(points);
            Ok(g)
        });
        let grid: Grid = group::share(&self.group, grid, Channel::Control)?;
        let before = self.jobs.len();
        self.jobs = grid.jobs();
        self.grid = grid;
        self.results.resize(self.jobs.len(), None);
        let left: Vec<usize> = report::by_decreasing_cost(&self.jobs)
            .into_iter()
            .filter(|&i| i >= before)
            .collect();
        let costs: Vec<f64> = left
            .iter()
            .map(|&i| cost_units(&self.jobs[i]) as f64)
            .collect();
        let part = crate::parts::balanced(&costs, self.group.size());
        self.mine = left
            .iter()
            .zip(&part)
            .filter(|(_, &p)| p == self.group.rank())
            .map(|(&i, _)| i)
            .collect();
        Ok(())
    }

    /// The options.
    pub fn options(&self) -> &SweepOptions {
        &self.options
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The front end's data.
    pub fn outputs(&self) -> &Value {
        &self.outputs
    }

    fn wall_seconds(&self) -> f64 {
        self.wall_before + self.start.elapsed().as_secs_f64()
    }

    fn total_cost(&self) -> f64 {
        self.jobs.iter().map(|j| cost_units(j) as f64).sum()
    }

    /// The finished runs of all ranks, in job order, on rank 0 (None on
    /// the others; collective).
    fn gathered(&self, ch: Channel) -> Result<Option<Vec<(usize, RunResult)>>, ExecError> {
        let held: Vec<(usize, RunResult)> = self
            .results
            .iter()
            .enumerate()
            .filter_map(|(i, r)| r.clone().map(|r| (i, r)))
            .collect();
        group::gather_join(
            &self.group,
            held,
            |parts| {
                let mut all: Vec<(usize, RunResult)> = parts.into_iter().flatten().collect();
                all.sort_by_key(|(i, _)| *i);
                Ok(all)
            },
            ch,
        )
    }

    /// The document of the finished `results` (in job order).
    fn document_of(&self, results: &[RunResult]) -> Value {
        report::document(
            self.options.preset,
            &self.grid,
            self.options.bootstrap,
            results,
            self.wall_seconds(),
        )
    }

    /// The completed sweep on rank 0 (None on the other ranks; collective).
    pub fn finish(self) -> Result<Option<SweepFinished>, ExecError> {
        let done = self.gathered(Channel::Results)?;
        let traffic = group::traffic(&self.group);
        let wall = self.wall_seconds();
        Ok(done.map(|done| SweepFinished {
            options: self.options.clone(),
            grid: self.grid.clone(),
            results: done.into_iter().map(|(_, r)| r).collect(),
            wall,
            traffic,
        }))
    }
}

impl<G: Group> Job for SweepJob<G> {
    const COMMAND: &'static str = "phase";
    type Plan = f64;
    fn plan(&self, work: f64) -> f64 {
        work
    }
    fn step(&mut self, _work: f64) -> Result<bool, ExecError> {
        let next: Vec<usize> = self
            .mine
            .iter()
            .copied()
            .filter(|&i| self.results[i].is_none())
            .take(self.batch)
            .collect();
        let jobs = &self.jobs;
        // an interrupt cuts the batch's runs short (they run again, from
        // their start, after a resume): the executor acts on it at once
        let probe = self.interrupts;
        let cancel = move || probe.is_some_and(|p| p() > 0);
        let out = self
            .pool
            .install(|| report::run_batch(jobs, &next, &cancel));
        let mut failed = None;
        let mut finished = 0;
        for (i, r) in out {
            match r {
                Ok(Some(r)) => {
                    finished += cost_units(&jobs[i]);
                    self.results[i] = Some(r);
                }
                Ok(None) => {}
                Err(e) => failed = failed.or(Some(e)),
            }
        }
        // every rank takes part, failed or not (the ranks then agree on
        // the failure): the runs left anywhere, and the progress
        let left = self
            .mine
            .iter()
            .filter(|&&i| self.results[i].is_none())
            .count() as u64;
        let all = self.group.sum_u64(&[left, finished], Channel::Control);
        self.done_cost += all[1] as f64;
        match failed {
            Some(e) => Err(e.into()),
            None if all[0] == 0 && self.grid.rounds_left() => {
                self.next_round()?;
                Ok(false)
            }
            None => Ok(all[0] == 0),
        }
    }
    fn initial_work(&self) -> f64 {
        1.0
    }
    fn watch_interrupts(&mut self, probe: fn() -> usize) {
        self.interrupts = Some(probe);
    }
    fn fraction_done(&self) -> f64 {
        self.done_cost / self.total_cost().max(1.0)
    }
    fn save(&self, path: &Path) -> Result<(), ExecError> {
        let written = self.gathered(Channel::Checkpoints)?.map_or(Ok(()), |done| {
            let payload = SweepCheckpoint {
                options: self.options.clone(),
                outputs: self.outputs.clone(),
                grid: self.grid.clone(),
                done,
                wall_seconds: self.wall_seconds(),
            };
            checkpoint::write(path, "phase", &payload)
        });
        group::agree(&self.group, written)
    }
    fn document(&self) -> Result<Value, ExecError> {
        let done = self.gathered(Channel::Results)?;
        let traffic = group::traffic(&self.group);
        Ok(done.map_or(Value::Null, |done| {
            let results: Vec<RunResult> = done.into_iter().map(|(_, r)| r).collect();
            with_traffic(self.document_of(&results), traffic)
        }))
    }
    fn group(&self) -> &dyn Group {
        &self.group
    }
}

/// `granular phase` / Python's `phase` in the [`catalog`]: the inputs of
/// [`SweepOptions`] plus `threads` (threads of the sweep, in [1, 1024];
/// default all cores).
pub static STUDY: Study = Study {
    name: "phase",
    aliases: &[],
    defaults: phase_defaults,
    start: start_phase,
    resume: resume_phase,
};

fn phase_defaults() -> Value {
    catalog::json(&SweepOptions::DEFAULT)
}

fn start_phase(inputs: &Inputs) -> Result<Box<dyn Run>, CatalogError> {
    let (inputs, threads) = catalog::take(inputs, "threads");
    let why = "must be an int in [1, 1024] or None";
    let threads = match threads {
        None => None,
        Some(Value::Number(n)) if n.as_u64().is_some() => n.as_u64().map(|k| k as usize),
        Some(Value::Number(n)) if n.as_i64().is_some() => {
            return Err(ExecError::Refused(format!("invalid threads = {n}: {why}")).into())
        }
        Some(v) => {
            return Err(CatalogError::WrongType(format!(
                "invalid threads = {v}: {why}"
            )))
        }
    };
    let threads = resources::threads(threads).map_err(|e| ExecError::from(StudyError::from(e)))?;
    let options: SweepOptions = catalog::spec_of(phase_defaults(), &inputs)?;
    let grid = options.grid().map_err(ExecError::from)?;
    Ok(Box::new(SweepJob::start(
        options,
        grid,
        Value::Null,
        threads,
        Solo,
    )?))
}

fn resume_phase(path: &Path, read: &Read, threads: usize) -> Result<Box<dyn Run>, ExecError> {
    let cp = SweepCheckpoint::decode(path, read.format, &read.payload);
    Ok(Box::new(SweepJob::resume(Some(cp), threads, Solo)?))
}

impl Finish for SweepJob<Solo> {
    /// The document with the points (the inelastic ones, then the elastic
    /// controls) as a table (`table`: `restitution`, `one_minus_r`,
    /// `control`, `window`, `confidence`, NaN where missing, and `phase`).
    fn output(self) -> Result<Output, ExecError> {
        let done = SweepJob::finish(self)?.expect("one process finishes");
        let document = done.document();
        let rows: Vec<&Value> = document["points"]
            .as_array()
            .into_iter()
            .flatten()
            .chain(
                document["controls"]["elastic"]
                    .as_array()
                    .into_iter()
                    .flatten(),
            )
            .collect();
        let mut columns = Arrays::default();
        for k in [
            "restitution",
            "one_minus_r",
            "control",
            "window",
            "confidence",
        ] {
            columns.f64(
                k,
                rows.iter()
                    .map(|p| p[k].as_f64().unwrap_or(f64::NAN))
                    .collect(),
            );
        }
        let phases = rows
            .iter()
            .map(|p| p["phase"].as_str().unwrap_or("").to_string())
            .collect();
        let table = Table {
            labels: vec![("phase".into(), phases)],
            ..Table::at(&["table"], columns)
        };
        Ok(Output {
            document,
            tables: vec![table],
        })
    }
}
