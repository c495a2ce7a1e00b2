//! Mutated checkpoints against the decoders and restore checks (issue 24,
//! item 1). Real checkpoints of every command are made at test time — a
//! `cool` run (disks, and spheres of the Maxwell model), a `tail` run, a
//! deep `tail --deep` run caught in its bulk warm-up, tracer pilots, tracer
//! warm-up and sampling, `md` runs (disks and spheres in a box, disks in a
//! circle with a thermal wall) and a `phase` sweep — by stepping the
//! library's jobs with fixed plans (the same files on every run) and saving
//! them as the command does. Each case mutates one — bit flips, bytes set,
//! the numbers of the payload (counts, lengths, indices, random-stream
//! words) set to edge values, arrays shortened, emptied or lengthened,
//! sections swapped, duplicated, dropped or taken from another command's
//! checkpoint, truncation at every length class, another command or an
//! older format version in the header, garbage — and recomputes the length
//! and checksum of the header (found in the file as the header's members
//! equal to the payload's length and CRC-32: nothing here knows the format
//! number or the layout of a section), so that the mutation reaches the
//! decoder and the checks behind it. The case goes through what
//! `granular resume` does in-process ([`granular_cli::resume::restore`]) and,
//! if the run is restored, steps it for a short time budget and takes its
//! document (or the completed run's). Every case must end in
//!
//! - a refusal with exit code 2 whose message says it is the checkpoint, or
//! - a restored run that steps without error (or stops with exit code 2
//!   or 3) and gives a JSON document,
//!
//! never a panic, a hang (a per-case timeout), an abort or a huge
//! allocation: the test's allocator refuses any single allocation above
//! 256 MiB and more than 2 GiB live (an abort that names the case), and
//! the growth of the live memory over a case is checked against the file's
//! length. A few mutated checkpoints of each command also go through the
//! `granular` binary, under a 4 GiB address-space limit and a timeout.
//!
//! `cargo test --release --test fuzz_checkpoint` runs 3000 cases; the long
//! run, `cargo test --release --test fuzz_checkpoint -- --ignored`, runs
//! 100 000 (`GRANULAR_FUZZ_CASES=N` for another number, `GRANULAR_FUZZ_SEED`
//! for another seed); both print the outcomes per checkpoint.

mod common;

use granular::studies::exec::group::Solo;
use granular::studies::exec::{ExecError, Job};
use granular_cli::common::OutputArgs;
use granular_cli::driver::RunOutputs;
use granular_cli::resume::{restore, Restored, ResumeArgs};
use rand::RngExt;
use rand_xoshiro::rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{json, Value};
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Mutex, OnceLock};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_granular");

// ---------------------------------------------------------------------------
// The allocator: live bytes counted, huge requests refused with the case named

/// No single allocation above this (a length read from a file and
/// allocated as is would be one).
const SINGLE_CAP: usize = 256 << 20;
/// No more live memory than this in the whole test process.
const LIVE_CAP: usize = 2 << 30;

struct Capped;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
/// The case being run (for the message of a refused allocation).
static CASE: AtomicUsize = AtomicUsize::new(usize::MAX);
/// The memory estimate of the run the current case restored (bytes; 0 if
/// none): what the run may hold, checked against the machine on restore.
static ESTIMATE: AtomicUsize = AtomicUsize::new(0);

impl Capped {
    fn refuse(size: usize) -> *mut u8 {
        use std::io::Write as _;
        let mut buf = [0u8; 160];
        let mut w = &mut buf[..];
        let _ = write!(
            w,
            "\nfuzz_checkpoint: allocation of {size} bytes refused (live {} bytes) in case {}\n",
            LIVE.load(Ordering::Relaxed),
            CASE.load(Ordering::Relaxed) as isize
        );
        let n = 160 - w.len();
        let _ = std::io::stderr().write_all(&buf[..n]);
        std::ptr::null_mut()
    }
    fn count(size: usize) -> bool {
        let live = LIVE.fetch_add(size, Ordering::Relaxed) + size;
        if size > SINGLE_CAP || live > LIVE_CAP {
            LIVE.fetch_sub(size, Ordering::Relaxed);
            return false;
        }
        PEAK.fetch_max(live, Ordering::Relaxed);
        true
    }
}

// SAFETY: every method forwards to `System` with the same layout (or
// returns null, which the caller must handle); only the counters are ours.
unsafe impl GlobalAlloc for Capped {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if !Self::count(l.size()) {
            return Self::refuse(l.size());
        }
        // SAFETY: the caller's layout, as `GlobalAlloc::alloc` requires.
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        if !Self::count(l.size()) {
            return Self::refuse(l.size());
        }
        // SAFETY: as in `alloc`.
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        // SAFETY: `p` was allocated by `System` with `l` (see `alloc`).
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        if new > l.size() && !Self::count(new - l.size()) {
            return Self::refuse(new);
        }
        // SAFETY: `p` was allocated by `System` with `l`.
        let q = unsafe { System.realloc(p, l, new) };
        if q.is_null() {
            if new > l.size() {
                LIVE.fetch_sub(new - l.size(), Ordering::Relaxed);
            }
        } else if new < l.size() {
            LIVE.fetch_sub(l.size() - new, Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Capped = Capped;

// ---------------------------------------------------------------------------
// The checkpoints: real runs of every command, stepped with fixed plans

/// A checkpoint made for the fuzz: its name, header and payload.
#[derive(Clone)]
struct Seed {
    name: String,
    header: serde_json::Map<String, Value>,
    payload: Vec<u8>,
    /// The payload as a JSON tree (for the mutations that know JSON).
    tree: Value,
    /// The header's members that hold the payload's length and CRC-32.
    length_key: String,
    crc_key: String,
    /// The bytes of the payload's sections in [`KNOWN`] (byte mutations
    /// leave them alone).
    known: Vec<std::ops::Range<usize>>,
}

/// Scratch folder of the whole test binary (cases write their files there;
/// a mutated checkpoint that names an output writes there too: the cases run
/// with it as the current folder).
fn scratch() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        // in the target folder (kept after the run, for the files of the
        // defects found), anew on every run
        let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz_checkpoint");
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        std::env::set_current_dir(&d).unwrap();
        d
    })
}

/// Keeps the file of a defect for its reproduction (`granular resume FILE`);
/// returns its path.
fn keep(bytes: &[u8], k: usize) -> PathBuf {
    let dir = scratch().join("defects");
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("case-{k}.ck"));
    std::fs::write(&p, bytes).unwrap();
    p
}

/// The outputs a command stores in its checkpoints (files in `dir`).
fn outputs(dir: &Path, name: &str) -> Value {
    let o = RunOutputs {
        json: Some(dir.join(format!("{name}.json"))),
        csv: Some(dir.join(format!("{name}.csv"))),
        quiet: true,
        checkpoint: Some(dir.join(format!("{name}.ck"))),
        checkpoint_every: 300.0,
        ..Default::default()
    };
    serde_json::to_value(o).unwrap()
}

/// `base` with the members of `with` in place.
fn merged<T: serde::Serialize + serde::de::DeserializeOwned>(base: &T, with: Value) -> T {
    let mut v = serde_json::to_value(base).unwrap();
    for (k, x) in with.as_object().unwrap() {
        v[k.as_str()] = x.clone();
    }
    serde_json::from_value(v).unwrap()
}

/// Steps `job` with steps of `work` collisions per particle (or the MD's
/// unit), saving a checkpoint after each of the steps in `at` (at the next
/// exact point); returns the files written.
fn stepped<J: Job>(job: &mut J, work: f64, at: &[usize], dir: &Path, name: &str) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut want = at.iter().copied().peekable();
    let mut k = 0;
    while let Some(&next) = want.peek() {
        let done = job.step(job.plan(work)).unwrap();
        k += 1;
        if k >= next && job.at_exact_point() {
            let p = dir.join(format!("{name}-{}.ck", files.len()));
            job.save(&p).unwrap();
            files.push(p);
            want.next();
        }
        if done {
            break;
        }
    }
    assert!(!files.is_empty(), "{name}: no checkpoint written");
    files
}

/// The checkpoints of every command (made once per test binary).
fn seeds() -> &'static [Seed] {
    static SEEDS: OnceLock<Vec<Seed>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        use granular::studies::cooling::{CoolJob, CoolSpec};
        use granular::studies::hcs::{HcsJob, TailSpec};
        use granular::studies::md::{MdJob, MdSpec};
        use granular::studies::phase::report::SweepOptions;
        use granular::studies::phase::sweep::SweepJob;
        let dir = scratch().join("seeds");
        std::fs::create_dir_all(&dir).unwrap();
        let mut files: Vec<(String, PathBuf)> = Vec::new();
        let mut add = |name: &str, fs: Vec<PathBuf>| {
            files.extend(fs.into_iter().map(|f| (name.to_string(), f)));
        };
        let cool = |name: &str, with: Value| {
            let spec = merged(&CoolSpec::DEFAULT, with);
            let study = spec.study().unwrap();
            let mut job = CoolJob::start(&study, outputs(&dir, name), Solo).unwrap();
            stepped(&mut job, 0.5, &[2], &dir, name)
        };
        add(
            "cool",
            cool(
                "cool",
                json!({"particles": 300, "replicas": 2, "collisions": 5.0, "samples": 6,
                       "threads": 1, "seed": 1}),
            ),
        );
        add(
            "cool-maxwell-3d",
            cool(
                "cool-maxwell-3d",
                json!({"dim": 3, "model": "maxwell", "particles": 200, "replicas": 3,
                       "t_end": 2.0, "samples": 5, "threads": 1, "seed": 2}),
            ),
        );
        let tail = |name: &str, with: Value, work: f64, at: &[usize]| {
            let spec = merged(&TailSpec::DEFAULT, with);
            let study = spec.study().unwrap();
            let mut job = HcsJob::start(&study, outputs(&dir, name), Solo).unwrap();
            stepped(&mut job, work, at, &dir, name)
        };
        add(
            "tail",
            tail(
                "tail",
                json!({"particles": 300, "replicas": 2, "collisions": 16.0, "warmup": 2.0,
                       "snapshot_interval": 0.5, "blocks": 4, "threads": 1, "seed": 3}),
                1.0,
                &[6],
            ),
        );
        // the deep sampler in its phases: bulk warm-up, pilots, tracer
        // warm-up, sampling
        add(
            "tail-deep",
            tail(
                "tail-deep",
                json!({"particles": 300, "replicas": 2, "collisions": 40.0, "warmup": 2.0,
                       "blocks": 4, "threads": 1, "seed": 4,
                       "deep": {"depth": 1e-4, "tracers": 12, "pilot": 5.0, "warmup": 5.0}}),
                1.0,
                &[1, 4, 8, 14, 30],
            ),
        );
        let md = |name: &str, with: Value, at: &[usize]| {
            let spec = merged(&MdSpec::DEFAULT, with);
            let o = outputs(&dir, name);
            if spec.dim == 2 {
                let mut job = MdJob::<2>::start(&spec, o).unwrap();
                stepped(&mut job, 1.0, at, &dir, name)
            } else {
                let mut job = MdJob::<3>::start(&spec, o).unwrap();
                stepped(&mut job, 1.0, at, &dir, name)
            }
        };
        add(
            "md-box",
            md(
                "md-box",
                json!({"particles": 60, "container": "box", "collisions": 30.0, "seed": 5}),
                &[3],
            ),
        );
        add(
            "md-box-3d",
            md(
                "md-box-3d",
                json!({"dim": 3, "particles": 60, "container": "box", "collisions": 30.0,
                       "seed": 6}),
                &[3],
            ),
        );
        add(
            "md-circle-thermal",
            md(
                "md-circle-thermal",
                json!({"particles": 80, "container_radius": 15.0, "wall": "thermal",
                       "restitution": 0.95, "t_end": 40.0, "snapshot_window": 5.0,
                       "seed": 7}),
                &[3],
            ),
        );
        {
            let options = merged(
                &SweepOptions::DEFAULT,
                json!({"points": [2, 1], "replicas": 1, "control_range": [2.0, 4.0],
                       "windows": [5.0, 20.0], "bootstrap": 20, "elastic_controls": false,
                       "seed": 8}),
            );
            let grid = options.grid().unwrap();
            let mut job = SweepJob::start(options, grid, outputs(&dir, "phase"), 1, Solo).unwrap();
            add("phase", stepped(&mut job, 1.0, &[1], &dir, "phase"));
        }
        files
            .into_iter()
            .enumerate()
            .map(|(k, (name, f))| seed_of(&format!("{name}#{k}"), &std::fs::read(f).unwrap()))
            .collect()
    })
}

/// A checkpoint file taken apart: the header line (a JSON object) and the
/// payload after it.
fn seed_of(name: &str, bytes: &[u8]) -> Seed {
    let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
    let header: serde_json::Map<String, Value> = serde_json::from_slice(&bytes[..nl]).unwrap();
    let payload = bytes[nl + 1..].to_vec();
    let key_of = |x: u64| {
        header
            .iter()
            .find(|(_, v)| v.as_u64() == Some(x))
            .map(|(k, _)| k.clone())
            .unwrap_or_else(|| panic!("{name}: no header member equal to {x}"))
    };
    let length_key = key_of(payload.len() as u64);
    let crc_key = key_of(crc32fast::hash(&payload) as u64);
    let tree: Value = serde_json::from_slice(&payload).unwrap();
    assert_eq!(
        serde_json::to_vec(&tree).unwrap(),
        payload,
        "{name}: the payload does not round-trip through a JSON tree"
    );
    let known = known_ranges(&payload);
    Seed {
        name: name.to_string(),
        header,
        payload,
        tree,
        length_key,
        crc_key,
        known,
    }
}

/// The byte ranges of the values of the members of `payload` named as the
/// last key of a [`KNOWN`] section.
fn known_ranges(payload: &[u8]) -> Vec<std::ops::Range<usize>> {
    let mut v = Vec::new();
    for (path, _) in KNOWN {
        let key = format!("\"{}\":", path.rsplit('.').next().unwrap());
        // (".majorant": the member named majorant)
        let key = key.as_bytes();
        let mut i = 0;
        while let Some(k) = payload[i..].windows(key.len()).position(|w| w == key) {
            let start = i + k + key.len();
            let mut de =
                serde_json::Deserializer::from_slice(&payload[start..]).into_iter::<Value>();
            let _ = de.next();
            let end = start + de.byte_offset();
            v.push(start..end);
            i = end.max(start + 1);
        }
    }
    v
}

impl Seed {
    /// A random byte position of the payload outside the [`KNOWN`] sections.
    fn position(&self, rng: &mut Xoshiro256PlusPlus) -> usize {
        loop {
            let i = rng.random_range(0..self.payload.len());
            if !self.known.iter().any(|r| r.contains(&i)) {
                return i;
            }
        }
    }
}

impl Seed {
    /// The file of `header` and `payload`, its length and checksum recomputed.
    fn sealed(&self, header: &serde_json::Map<String, Value>, payload: &[u8]) -> Vec<u8> {
        let mut h = header.clone();
        h.insert(self.length_key.clone(), payload.len().into());
        h.insert(self.crc_key.clone(), crc32fast::hash(payload).into());
        let mut bytes = serde_json::to_vec(&h).unwrap();
        bytes.push(b'\n');
        bytes.extend_from_slice(payload);
        bytes
    }
    fn command(&self) -> &str {
        self.header
            .values()
            .filter_map(Value::as_str)
            .find(|s| ["cool", "tail", "md", "phase"].contains(s))
            .unwrap()
    }
}

// ---------------------------------------------------------------------------
// The mutations

/// Lengths to cut a payload of `n` bytes at: every power of two and its
/// neighbours below `n`, the half and the last bytes.
fn length_classes(n: usize) -> Vec<usize> {
    let mut v: Vec<usize> = vec![0, 1, 2, 3, n / 2, n.saturating_sub(2), n.saturating_sub(1)];
    let mut p = 4;
    while p < n {
        v.extend([p - 1, p, p + 1]);
        p *= 2;
    }
    v.retain(|&k| k < n);
    v.sort_unstable();
    v.dedup();
    v
}

/// Numbers a count, length, index or stream word is set to.
const EDGES: [&str; 22] = [
    "0",
    "1",
    "-1",
    "2",
    "3",
    "7",
    "0.5",
    "-0.0",
    "1e-320",
    "1e308",
    "-1e308",
    "65536",
    "4294967295",
    "4294967296",
    "2147483648",
    "9007199254740993",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775808",
    "1e19",
    "1e999",
    "123456789012",
];

/// The paths (indices into the JSON tree) of every node, with a flag for
/// numbers, arrays and objects.
fn nodes(v: &Value, path: &mut Vec<PathStep>, out: &mut Vec<(Vec<PathStep>, Kind)>) {
    let kind = match v {
        Value::Number(_) => Kind::Number,
        Value::Array(_) => Kind::Array,
        Value::Object(_) => Kind::Object,
        _ => Kind::Other,
    };
    out.push((path.clone(), kind));
    match v {
        Value::Array(a) => {
            // long arrays (velocities, positions): a few of their elements
            let n = a.len();
            let pick: Vec<usize> = if n <= 8 {
                (0..n).collect()
            } else {
                vec![0, 1, n / 2, n - 2, n - 1]
            };
            for i in pick {
                path.push(PathStep::Index(i));
                nodes(&a[i], path, out);
                path.pop();
            }
        }
        Value::Object(m) => {
            for (k, x) in m {
                path.push(PathStep::Key(k.clone()));
                nodes(x, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug, PartialEq)]
enum PathStep {
    Key(String),
    Index(usize),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Number,
    Array,
    Object,
    Other,
}

fn at<'a>(v: &'a mut Value, path: &[PathStep]) -> &'a mut Value {
    path.iter().fold(v, |v, s| match s {
        PathStep::Key(k) => &mut v[k.as_str()],
        PathStep::Index(i) => &mut v[*i],
    })
}

fn show(path: &[PathStep]) -> String {
    let mut s = String::new();
    for p in path {
        match p {
            PathStep::Key(k) => s += &format!(".{k}"),
            PathStep::Index(i) => s += &format!("[{i}]"),
        }
    }
    if s.is_empty() {
        s.push('.');
    }
    s
}

/// The node index of every seed's tree (computed once).
/// The nodes of a tree: their paths and kinds.
type Index = &'static [(Vec<PathStep>, Kind)];

fn index_of(seed: &Seed) -> Index {
    static INDEX: OnceLock<Mutex<BTreeMap<String, Index>>> = OnceLock::new();
    let mut m = INDEX
        .get_or_init(|| Mutex::new(BTreeMap::new()))
        .lock()
        .unwrap();
    m.entry(seed.name.clone()).or_insert_with(|| {
        let mut out = Vec::new();
        nodes(&seed.tree, &mut Vec::new(), &mut out);
        out.retain(|(p, _)| {
            let p = show(p);
            !KNOWN.iter().any(|(k, _)| p.contains(k))
        });
        Box::leak(out.into_boxed_slice())
    })
}

/// Sections whose mutations are known to find a defect that is not fixed
/// here (the JSON-aware and the byte mutations leave them alone): the
/// place and why. None now: the DSMC bounds that were here (the majorant,
/// the tracers' speed bound and reservoir) are checked on restore
/// ([`loose_or_violated_bounds_are_refused`]), and a `cool` run's far stop
/// (`.stop`, a valid input: `--t-end 4.3e9` of the Maxwell model made one
/// step of hours) is run in steps bounded in collisions.
const KNOWN: &[(&str, &str)] = &[];

/// A random JSON-aware mutation of `tree` (`others`: the other seeds, for
/// sections taken from another command); its description.
fn mutate_tree(
    rng: &mut Xoshiro256PlusPlus,
    seed: &Seed,
    tree: &mut Value,
    others: &[Seed],
) -> String {
    let index = index_of(seed);
    let pick = |rng: &mut Xoshiro256PlusPlus, kind: Option<Kind>| {
        let of: Vec<&(Vec<PathStep>, Kind)> = index
            .iter()
            .filter(|(_, k)| kind.is_none_or(|x| x == *k))
            .collect();
        of[rng.random_range(0..of.len())].0.clone()
    };
    match rng.random_range(0..9) {
        // a count, length, index or stream word set to an edge value
        0 | 1 => {
            let p = pick(rng, Some(Kind::Number));
            let e = EDGES[rng.random_range(0..EDGES.len())];
            // 1e999 is not JSON's: a raw edit of the text
            *at(tree, &p) = serde_json::from_str(e).unwrap_or(Value::String(e.into()));
            format!("number {} = {e}", show(&p))
        }
        // a number scaled or shifted
        2 => {
            let p = pick(rng, Some(Kind::Number));
            let v = at(tree, &p);
            let x = v.as_f64().unwrap_or(0.0);
            let (what, y) = match rng.random_range(0..4) {
                0 => ("+1", x + 1.0),
                1 => ("-1", x - 1.0),
                2 => ("×10", x * 10.0),
                _ => ("×-1", -x),
            };
            *v = if v.is_u64() && y >= 0.0 && y.fract() == 0.0 && y < 1.8e19 {
                (y as u64).into()
            } else if v.is_i64() && y.fract() == 0.0 && y.abs() < 9e18 {
                (y as i64).into()
            } else {
                json!(y)
            };
            format!("number {} {what}", show(&p))
        }
        // an array shortened, emptied, lengthened or with an element doubled
        3 => {
            let p = pick(rng, Some(Kind::Array));
            let Value::Array(a) = at(tree, &p) else {
                unreachable!()
            };
            let what = match rng.random_range(0..5) {
                0 => {
                    a.pop();
                    "last element dropped"
                }
                1 if !a.is_empty() => {
                    a.remove(0);
                    "first element dropped"
                }
                2 => {
                    a.clear();
                    "emptied"
                }
                3 if !a.is_empty() => {
                    let x = a[a.len() - 1].clone();
                    a.push(x);
                    "last element doubled"
                }
                _ => {
                    let copy = a.clone();
                    a.extend(copy);
                    "doubled"
                }
            };
            format!("array {} {what}", show(&p))
        }
        // a node replaced by a value of another kind
        4 => {
            let p = pick(rng, None);
            let vals = [
                json!(null),
                json!(true),
                json!(""),
                json!("cool"),
                json!([]),
                json!({}),
                json!([0]),
                json!(-1),
            ];
            let v = vals[rng.random_range(0..vals.len())].clone();
            let s = v.to_string();
            *at(tree, &p) = v;
            format!("node {} = {s}", show(&p))
        }
        // two sections swapped, or one over another (duplicated)
        5 | 6 => {
            let (a, b) = (pick(rng, None), pick(rng, None));
            if a.starts_with(&b) || b.starts_with(&a) {
                return "nothing (nested sections)".into();
            }
            let (va, vb) = (at(tree, &a).clone(), at(tree, &b).clone());
            if rng.random_bool(0.5) {
                *at(tree, &a) = vb;
                *at(tree, &b) = va;
                format!("sections {} and {} swapped", show(&a), show(&b))
            } else {
                *at(tree, &b) = va;
                format!("section {} copied over {}", show(&a), show(&b))
            }
        }
        // a member dropped, or one added
        7 => {
            let p = pick(rng, Some(Kind::Object));
            let Value::Object(m) = at(tree, &p) else {
                unreachable!()
            };
            if m.is_empty() || rng.random_bool(0.3) {
                m.insert("fuzz".into(), json!(1));
                format!("member {}.fuzz added", show(&p))
            } else {
                let k = m.keys().nth(rng.random_range(0..m.len())).unwrap().clone();
                m.remove(&k);
                format!("member {}.{k} dropped", show(&p))
            }
        }
        // a section of another command's checkpoint in place of this one's
        _ => {
            let other = &others[rng.random_range(0..others.len())];
            let oi = index_of(other);
            let (op, _) = &oi[rng.random_range(0..oi.len())];
            let mut ot = other.tree.clone();
            let v = at(&mut ot, op).clone();
            // the same place if this tree has it, else a random one
            let p = if index.iter().any(|(q, _)| q == op) {
                op.clone()
            } else {
                pick(rng, None)
            };
            *at(tree, &p) = v;
            format!("{} of {} at {}", show(op), other.name, show(&p))
        }
    }
}

/// A random mutation of `seed`: the file's bytes and a description.
fn mutate(rng: &mut Xoshiro256PlusPlus, seed: &Seed, others: &[Seed]) -> (Vec<u8>, String) {
    let h = &seed.header;
    let p = &seed.payload;
    match rng.random_range(0..20) {
        // JSON-aware mutations of the payload (the most likely to reach the
        // restore checks)
        0..=8 => {
            let mut tree = seed.tree.clone();
            let what = mutate_tree(rng, seed, &mut tree, others);
            // a raw edit: 1e999 (not JSON's) written as a number
            let mut body = serde_json::to_vec(&tree).unwrap();
            if what.ends_with("= 1e999") {
                body = String::from_utf8(body)
                    .unwrap()
                    .replacen("\"1e999\"", "1e999", 1)
                    .into_bytes();
            }
            (seed.sealed(h, &body), what)
        }
        // bit flips
        9 | 10 => {
            let mut b = p.clone();
            let k = rng.random_range(1..=4);
            let mut at = Vec::new();
            for _ in 0..k {
                let i = seed.position(rng);
                let bit = rng.random_range(0..8);
                b[i] ^= 1 << bit;
                at.push(format!("{i}.{bit}"));
            }
            (
                seed.sealed(h, &b),
                format!("bits flipped at {}", at.join(" ")),
            )
        }
        // bytes set to structural characters, digits or anything
        11 => {
            let mut b = p.clone();
            let i = seed.position(rng);
            let set = b"{}[],:\"-+.eE0123456789 \\\x00\xff";
            let x = if rng.random_bool(0.7) {
                set[rng.random_range(0..set.len())]
            } else {
                rng.random()
            };
            b[i] = x;
            (seed.sealed(h, &b), format!("byte {i} = {x:#04x}"))
        }
        // a digit run (a count, a length, an index) replaced by an edge value
        12 => {
            let runs: Vec<(usize, usize)> = digit_runs(p)
                .into_iter()
                .filter(|(s, _)| !seed.known.iter().any(|r| r.contains(s)))
                .collect();
            let (s, e) = runs[rng.random_range(0..runs.len())];
            let edge = EDGES[rng.random_range(0..EDGES.len())];
            let mut b = p[..s].to_vec();
            b.extend_from_slice(edge.as_bytes());
            b.extend_from_slice(&p[e..]);
            (seed.sealed(h, &b), format!("digits at {s}..{e} = {edge}"))
        }
        // truncation at a length class, resealed (reaches the decoder)
        13 => {
            let cl = length_classes(p.len());
            let n = cl[rng.random_range(0..cl.len())];
            (
                seed.sealed(h, &p[..n]),
                format!("payload cut to {n} bytes, resealed"),
            )
        }
        // the file truncated at a length class (not resealed)
        14 => {
            let whole = seed.sealed(h, p);
            let cl = length_classes(whole.len());
            let n = cl[rng.random_range(0..cl.len())];
            (whole[..n].to_vec(), format!("file cut to {n} bytes"))
        }
        // another command's header on this payload
        15 => {
            let mut h = h.clone();
            let cmds = ["cool", "tail", "md", "phase", "validate", ""];
            let c = cmds[rng.random_range(0..cmds.len())];
            let key = h
                .iter()
                .find(|(_, v)| v.as_str() == Some(seed.command()))
                .map(|(k, _)| k.clone())
                .unwrap();
            h.insert(key.clone(), c.into());
            (seed.sealed(&h, p), format!("header {key} = {c:?}"))
        }
        // another command's payload under this header
        16 => {
            let other = &others[rng.random_range(0..others.len())];
            (
                seed.sealed(h, &other.payload),
                format!("payload of {}", other.name),
            )
        }
        // an older (or unknown) format version; another build's version
        17 => {
            let mut h = h.clone();
            let (key, now) = h
                .iter()
                .find(|(k, v)| v.is_u64() && k.contains("format"))
                .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
                .unwrap();
            let choices = [
                json!(now.saturating_sub(1)),
                json!(now.saturating_sub(2)),
                json!(0),
                json!(now + 1),
                json!(now.to_string()),
                json!(null),
            ];
            let v = choices[rng.random_range(0..choices.len())].clone();
            let what = format!("header {key} = {v} (written {now})");
            if rng.random_bool(0.2) {
                let vk = h
                    .iter()
                    .find(|(_, v)| v.as_str() == Some(env!("CARGO_PKG_VERSION")))
                    .map(|(k, _)| k.clone())
                    .unwrap();
                h.insert(vk.clone(), "0.0.1".into());
                return (seed.sealed(&h, p), format!("header {vk} = 0.0.1"));
            }
            h.insert(key, v);
            (seed.sealed(&h, p), what)
        }
        // garbage payload (sealed) or garbage file
        18 => {
            let n = rng.random_range(0..4096);
            let b: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            if rng.random_bool(0.5) {
                (seed.sealed(h, &b), format!("{n} random bytes, sealed"))
            } else {
                (b, format!("{n} random bytes as the file"))
            }
        }
        // a payload length one off (checksum of the real payload)
        _ => {
            let mut hh = h.clone();
            let n = p.len() as i64 + if rng.random_bool(0.5) { 1 } else { -1 };
            hh.insert(seed.crc_key.clone(), crc32fast::hash(p).into());
            hh.insert(seed.length_key.clone(), n.into());
            let mut bytes = serde_json::to_vec(&hh).unwrap();
            bytes.push(b'\n');
            bytes.extend_from_slice(p);
            (bytes, format!("header {} = {n}", seed.length_key))
        }
    }
}

/// The runs of ASCII digits of `p` (start, end).
fn digit_runs(p: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < p.len() {
        if p[i].is_ascii_digit() {
            let s = i;
            while i < p.len() && p[i].is_ascii_digit() {
                i += 1;
            }
            v.push((s, i));
        } else {
            i += 1;
        }
    }
    v
}

// ---------------------------------------------------------------------------
// One case: what `granular resume` does, in-process

/// How a case ended.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    /// Refused with exit code 2 (its message).
    Refused(String),
    /// Restored and stepped: completed or still running when the budget
    /// was spent, or stopped by the run with exit code 2 or 3.
    Ran(&'static str),
    /// A defect: a panic, another exit code, a refusal that does not say
    /// it is the checkpoint, no document.
    Defect(String),
}

/// Runs a restored job for `budget` and takes its document (its memory
/// estimate in [`ESTIMATE`]).
fn run_restored(mut r: Restored<'_>, budget: Duration) -> Result<(bool, Value), ExecError> {
    ESTIMATE.store(r.memory_estimate() as usize, Ordering::Relaxed);
    let done = r.step_for(budget)?;
    Ok((done, r.document(done)?))
}

/// The case `bytes` (a checkpoint file) as `granular resume` takes it.
fn case(bytes: &[u8], k: usize, budget: Duration) -> Outcome {
    let dir = scratch().join("cases");
    std::fs::create_dir_all(&dir).unwrap();
    // a file of its own (the tests run in parallel), removed after the case
    static FILES: AtomicUsize = AtomicUsize::new(0);
    let file = dir.join(format!(
        "case-{k}-{}.ck",
        FILES.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&file, bytes).unwrap();
    let args = ResumeArgs {
        file: file.clone(),
        threads: Some(1),
        outputs: OutputArgs {
            json: Some(file.with_extension("json")),
            csv: Some(file.with_extension("csv")),
            npz: None,
            quiet: true,
        },
        checkpoint: Some(file.with_extension("later")),
        checkpoint_every: None,
    };
    let ran = std::panic::catch_unwind(|| match restore(&args, granular_cli::RESUMABLE, &Solo) {
        Err(e) => {
            let code = granular_cli::error::exit_code(&e);
            let msg = format!("{e:#}");
            if code != 2 {
                Outcome::Defect(format!("refused with exit code {code}: {msg}"))
            } else if !msg.contains("checkpoint") {
                Outcome::Defect(format!("refused without naming the checkpoint: {msg}"))
            } else {
                Outcome::Refused(msg)
            }
        }
        Ok((job, _outputs)) => match run_restored(job, budget) {
            Ok((done, doc)) if doc.is_object() && serde_json::to_vec(&doc).is_ok() => {
                Outcome::Ran(if done { "completed" } else { "ran (budget)" })
            }
            Ok((_, doc)) => Outcome::Defect(format!("document {doc}")),
            Err(e) if matches!(e.exit_code(), 2 | 3) => Outcome::Ran("stopped (exit 2/3)"),
            Err(e) => Outcome::Defect(format!(
                "restored, then failed with exit code {}: {}",
                e.exit_code(),
                e.full_message()
            )),
        },
    });
    let _ = std::fs::remove_file(&file);
    ran.unwrap_or_else(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default();
        Outcome::Defect(format!("panic: {msg}"))
    })
}

/// The short class of a refusal's message (for the table).
fn class(msg: &str) -> String {
    let tail = msg.rsplit("refused: ").next().unwrap_or(msg);
    let words: Vec<&str> = tail
        .split(|c: char| !c.is_alphabetic() && c != '-')
        .filter(|w| !w.is_empty())
        .take(3)
        .collect();
    words.join(" ")
}

/// The thread that runs the cases: its panics are outcomes, not reported.
const CASE_THREAD: &str = "fuzz-case";

/// Leaves the default panic message off on the case thread.
fn quiet_case_panics() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if std::thread::current().name() != Some(CASE_THREAD) {
                hook(info)
            }
        }));
    });
}

/// Runs `n` random cases from `seed_value` through a worker thread (each
/// with a timeout); panics with the cases that are defects.
fn fuzz(n: usize, seed_value: u64) {
    let seeds = seeds();
    quiet_case_panics();
    let start = Instant::now();
    let budget = Duration::from_millis(100);
    let limit = Duration::from_secs(env_or("GRANULAR_FUZZ_TIMEOUT", 60));
    let mut hangs = 0;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed_value);
    let mut table: BTreeMap<(String, String), usize> = BTreeMap::new();
    let mut defects: Vec<String> = Vec::new();
    let mut bytes_fuzzed = 0usize;
    let mut max_growth = (0usize, 0usize);
    let mut slowest = (Duration::ZERO, String::new());
    let mut tried = 0;
    for k in 0..n {
        tried = k + 1;
        let s = &seeds[k % seeds.len()];
        let others: Vec<Seed> = seeds
            .iter()
            .filter(|o| o.command() != s.command())
            .cloned()
            .collect();
        let (bytes, what) = mutate(&mut rng, s, &others);
        bytes_fuzzed += bytes.len();
        let len = bytes.len();
        let t0 = Instant::now();
        // each case on a thread of its own: one that hangs is left behind
        let (tx, rx) = mpsc::channel::<(Outcome, usize, usize)>();
        let b = bytes.clone();
        std::thread::Builder::new()
            .name(CASE_THREAD.into())
            .spawn(move || {
                CASE.store(k, Ordering::Relaxed);
                ESTIMATE.store(0, Ordering::Relaxed);
                let base = LIVE.load(Ordering::Relaxed);
                PEAK.store(base, Ordering::Relaxed);
                let out = case(&b, k, budget);
                let grew = PEAK.load(Ordering::Relaxed).saturating_sub(base);
                let _ = tx.send((out, grew, ESTIMATE.load(Ordering::Relaxed)));
            })
            .unwrap();
        let Ok((out, grew, estimate)) = rx.recv_timeout(limit) else {
            defects.push(format!(
                "case {k} ({}: {what}) did not end within {limit:?} [{}]",
                s.name,
                keep(&bytes, k).display()
            ));
            hangs += 1;
            if hangs == 3 {
                break;
            }
            continue;
        };
        let took = t0.elapsed();
        if took > slowest.0 {
            slowest = (took, format!("case {k} ({}: {what})", s.name));
        }
        // the decoders hold a few copies of the file's tree at most; a run
        // restored holds its state (bounded by the file too) and what its
        // steps and documents allocate, within its memory estimate (a
        // `cool` run's samples: as many as its study asks for, not bounded
        // by the file — 65 536 samples held 72 MB for a file of 50 KB)
        if grew > max_growth.0 {
            max_growth = (grew, len);
        }
        if grew > 64 * len + (64 << 20) + estimate {
            defects.push(format!(
                "case {k} ({}: {what}): the live memory grew by {grew} bytes for a file of {len}",
                s.name
            ));
        }
        let key = s.name.split('#').next().unwrap().to_string();
        let cell = match &out {
            Outcome::Refused(m) => format!("refused: {}", class(m)),
            Outcome::Ran(how) => format!("accepted: {how}"),
            Outcome::Defect(d) => {
                defects.push(format!(
                    "case {k} ({}: {what}): {d} [{}]",
                    s.name,
                    keep(&bytes, k).display()
                ));
                "DEFECT".into()
            }
        };
        *table.entry((key, cell)).or_default() += 1;
    }
    let mut last = String::new();
    for ((seed, cell), count) in &table {
        if *seed != last {
            println!("{seed}:");
            last = seed.clone();
        }
        println!("  {count:6}  {cell}");
    }
    println!(
        "{tried} of {n} cases (seed {seed_value}; stopped at a third hang if fewer) over {} checkpoints in {:.1} s, {bytes_fuzzed} bytes of checkpoint fuzzed; \
         largest growth of the live memory {} bytes (file of {} bytes); slowest {:.2} s: {}",
        seeds.len(),
        start.elapsed().as_secs_f64(),
        max_growth.0,
        max_growth.1,
        slowest.0.as_secs_f64(),
        slowest.1
    );
    assert!(
        defects.is_empty(),
        "{} defects:\n{}",
        defects.len(),
        defects.join("\n")
    );
}

fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

#[test]
fn mutated_checkpoints_are_refused_or_resume() {
    fuzz(3000, env_or("GRANULAR_FUZZ_SEED", 24));
}

#[test]
#[ignore = "long: 100 000 cases (GRANULAR_FUZZ_CASES=N for another number)"]
fn mutated_checkpoints_long() {
    fuzz(
        env_or("GRANULAR_FUZZ_CASES", 100_000) as usize,
        env_or("GRANULAR_FUZZ_SEED", 24),
    );
}

/// Every truncation of every checkpoint at every length class, resealed and
/// not, is refused (exit code 2, naming the checkpoint).
#[test]
fn every_truncation_is_refused() {
    let mut n = 0;
    for s in seeds() {
        let whole = s.sealed(&s.header, &s.payload);
        for (cut, bytes) in length_classes(s.payload.len())
            .into_iter()
            .map(|k| {
                (
                    format!("payload at {k}, resealed"),
                    s.sealed(&s.header, &s.payload[..k]),
                )
            })
            .chain(
                length_classes(whole.len())
                    .into_iter()
                    .map(|k| (format!("file at {k}"), whole[..k].to_vec())),
            )
        {
            n += 1;
            match case(&bytes, n, Duration::from_millis(100)) {
                Outcome::Refused(_) => {}
                other => panic!("{}: {cut}: {other:?}", s.name),
            }
        }
    }
    println!("{n} truncations refused");
}

/// Each checkpoint whole resumes; each with another command's header, or
/// under an older format version, is refused.
#[test]
fn another_command_or_an_older_format_is_refused() {
    for (k, s) in seeds().iter().enumerate() {
        let good = s.sealed(&s.header, &s.payload);
        assert!(
            matches!(case(&good, k, Duration::from_millis(300)), Outcome::Ran(_)),
            "{}: the checkpoint itself does not resume",
            s.name
        );
        let key = |pred: &dyn Fn(&str, &Value) -> bool| {
            s.header
                .iter()
                .find(|(k, v)| pred(k, v))
                .map(|(k, _)| k.clone())
                .unwrap()
        };
        let ck = key(&|_, v| v.as_str() == Some(s.command()));
        for other in ["cool", "tail", "md", "phase"] {
            if other == s.command() {
                continue;
            }
            let mut h = s.header.clone();
            h.insert(ck.clone(), other.into());
            let out = case(&s.sealed(&h, &s.payload), k, Duration::from_millis(100));
            assert!(
                matches!(out, Outcome::Refused(_)),
                "{} as {other}: {out:?}",
                s.name
            );
        }
        let fk = key(&|k, v| v.is_u64() && k.contains("format"));
        let now = s.header[&fk].as_u64().unwrap();
        // an older format: refused, or read as that format where its
        // payload is the same (then the run resumes)
        for older in 0..now {
            let mut h = s.header.clone();
            h.insert(fk.clone(), older.into());
            let out = case(&s.sealed(&h, &s.payload), k, Duration::from_millis(100));
            assert!(
                !matches!(out, Outcome::Defect(_)),
                "{} at format {older}: {out:?}",
                s.name
            );
        }
    }
}

// ---------------------------------------------------------------------------
// A handful through the binary: the same outcomes end to end

/// `granular resume FILE` under a 4 GiB address-space limit, killed after
/// `limit`: its exit code (None: killed) and stderr.
fn resume_cli(file: &Path, json: &Path, limit: Duration) -> (Option<i32>, String) {
    let child = Command::new("sh")
        .args([
            "-c",
            "ulimit -v 4194304; exec \"$0\" resume \"$1\" --quiet --threads 1 --json \"$2\" --checkpoint \"$3\"",
            BIN,
        ])
        .arg(file)
        .arg(json)
        .arg(file.with_extension("later"))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    common::wait_at_most(child, limit).unwrap_or((None, String::new()))
}

#[test]
fn mutated_checkpoints_through_the_binary() {
    let dir = scratch().join("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2424);
    let seeds = seeds();
    let mut tally: BTreeMap<&str, usize> = BTreeMap::new();
    for (k, s) in seeds.iter().enumerate() {
        let others: Vec<Seed> = seeds
            .iter()
            .filter(|o| o.command() != s.command())
            .cloned()
            .collect();
        // the checkpoint itself, then mutated ones
        for m in 0..4 {
            let (bytes, what) = if m == 0 {
                (s.sealed(&s.header, &s.payload), "none".to_string())
            } else {
                mutate(&mut rng, s, &others)
            };
            let file = dir.join(format!("{k}-{m}.ck"));
            let json = dir.join(format!("{k}-{m}.json"));
            std::fs::write(&file, &bytes).unwrap();
            let (code, err) = resume_cli(&file, &json, Duration::from_secs(60));
            let label = format!("{} ({what})", s.name);
            assert!(!err.contains("panicked"), "{label}: {err}");
            match code {
                Some(0) => {
                    let doc: Value =
                        serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
                    assert!(doc.is_object(), "{label}");
                    *tally.entry("resumed").or_default() += 1;
                }
                Some(2) => {
                    assert!(err.contains("checkpoint"), "{label}: {err}");
                    *tally.entry("refused").or_default() += 1;
                }
                Some(3) => *tally.entry("analysis failed").or_default() += 1,
                None => *tally.entry("still running after 60 s").or_default() += 1,
                Some(c) => panic!("{label}: exit code {c}: {err}"),
            }
            if m == 0 {
                assert_eq!(code, Some(0), "{label}: {err}");
            }
        }
    }
    println!("through the binary: {tally:?}");
}

/// The first object of `v` (depth first) that holds `key`.
fn holder<'a>(v: &'a mut Value, key: &str) -> Option<&'a mut Value> {
    if v.get(key).is_some() {
        return Some(v);
    }
    match v {
        Value::Object(m) => m.values_mut().find_map(|x| holder(x, key)),
        Value::Array(a) => a.iter_mut().find_map(|x| holder(x, key)),
        _ => None,
    }
}

/// The bounds the DSMC restore checks against the restored velocities
/// (formerly in [`KNOWN`]: a loose bound stalled the run for ever — a
/// majorant b1 of 1.8·10¹⁹, a tracer speed bound of 10³⁰⁸, a reservoir
/// weight of 2³² — and a violated one would have biased it silently):
/// each edit of a real checkpoint (checksum recomputed) is refused with
/// exit code 2, the message naming the field and the file.
#[test]
fn loose_or_violated_bounds_are_refused() {
    type Edit = fn(&mut Value);
    let cases: &[(&str, &str, &str, Edit)] = &[
        // b1 far above the velocities' speeds (a stall)
        ("tail", "majorant", "majorant.b1", |m| {
            m["b1"] = json!(1.8e19);
            m["b1_sq"] = json!(3.24e38);
        }),
        // b1 not the square root of its square (the bound used would be too small)
        ("tail", "majorant", "majorant.b1", |m| {
            m["b1"] = json!(m["b1"].as_f64().unwrap() / 2.0)
        }),
        // both bounds halved, consistently: below the largest speeds (a bias)
        ("tail", "majorant", "majorant.b1", |m| {
            for k in ["b1", "b2"] {
                m[k] = json!(m[k].as_f64().unwrap() / 2.0);
                let sq = format!("{k}_sq");
                m[&sq] = json!(m[&sq].as_f64().unwrap() / 4.0);
            }
        }),
        ("tail", "majorant", "majorant.b2", |m| {
            m["b2"] = json!(m["b1"].as_f64().unwrap() * 2.0);
            m["b2_sq"] = json!(m["b1_sq"].as_f64().unwrap() * 4.0);
        }),
        // the tracers' speed bound far above any speed (a stall)
        ("tail-deep", "reservoir", "speed_bound", |t| {
            t["speed_bound"] = json!(1e308)
        }),
        // the thermal bound below the bath's v_th² (a bias)
        ("tail-deep", "reservoir", "vth2_bound", |t| {
            t["vth2_bound"] = json!(t["vth2_bound"].as_f64().unwrap() / 4.0)
        }),
        // and far above it (a stall)
        ("tail-deep", "reservoir", "vth2_bound", |t| {
            t["vth2_bound"] = json!(1e300)
        }),
        // a reservoir weight of 2³² (Σ w_s > W: a stall)
        ("tail-deep", "reservoir", "reservoir", |t| {
            t["reservoir"][0][1] = json!(4294967296.0)
        }),
        // a reservoir speed far beyond the deepest level (a stall)
        ("tail-deep", "reservoir", "reservoir", |t| {
            t["reservoir"][0][0] = json!(1e19)
        }),
        // its total not the roots' weight (a bias)
        ("tail-deep", "reservoir", "reservoir_total", |t| {
            t["reservoir_total"] = json!(1e300)
        }),
    ];
    for (prefix, key, word, edit) in cases {
        let s = seeds()
            .iter()
            .find(|s| {
                s.name.starts_with(&format!("{prefix}#"))
                    && holder(&mut s.tree.clone(), key)
                        .is_some_and(|h| h[key].as_array().is_none_or(|a| !a.is_empty()))
            })
            .unwrap_or_else(|| panic!("no {prefix} checkpoint with a non-empty {key}"));
        let mut tree = s.tree.clone();
        let h = holder(&mut tree, if *key == "majorant" { "b1" } else { key }).unwrap();
        edit(h);
        let bytes = s.sealed(&s.header, &serde_json::to_vec(&tree).unwrap());
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(case(&bytes, 0, Duration::from_millis(100)));
        });
        let out = rx
            .recv_timeout(Duration::from_secs(20))
            .unwrap_or_else(|_| panic!("{} ({word}): did not end within 20 s", s.name));
        match out {
            Outcome::Refused(m) => {
                assert!(m.contains(word), "{}: {m:?} lacks {word:?}", s.name);
                assert!(
                    m.contains("cases/case-0-"),
                    "{}: {m:?} does not name the file",
                    s.name
                );
            }
            other => panic!("{} ({word}): {other:?}", s.name),
        }
    }
}

/// The defects the fuzz found, each a mutated checkpoint (checksum
/// recomputed) that hung, panicked or failed with exit code 1 or an error
/// that did not name the file before its fix; now each is refused with
/// exit code 2, its message naming the checkpoint file.
#[test]
fn found_defects_are_refused() {
    type Edit = fn(&mut Value);
    let cases: &[(&str, &str, &str, Edit)] = &[
        // a checkpoint spacing of 0: the MD runner observed the same point for ever
        ("md-box-3d", "run plan", "/runner/chk_step", |t| {
            t["runner"]["chk_step"] = json!(0)
        }),
        // a maximum of 0 blocks: the pilot histogram merged for ever
        ("tail-deep", "max", "/run/accs/0/pilot/max_blocks", |t| {
            t["run"]["accs"][0]["pilot"]["max_blocks"] = json!(0)
        }),
        // a diameter not the gas's density and packing fraction: one
        // sample interval of hundreds of thousands of collisions per particle
        ("cool-maxwell-3d", "gas", "/run/study/gas", |t| {
            t["run"]["study"]["gas"]["diameter"] = json!(524.57)
        }),
        // a finished run without its windows: an index out of bounds
        ("phase", "finished runs", "/done/0/1/windows", |t| {
            t["done"][0][1]["windows"] = json!([])
        }),
        // a weighted block without its weights: an index out of bounds
        (
            "tail-deep",
            "weights",
            "/run/accs/0/deep/halves/0/current/weights",
            |t| {
                let acc = &mut t["run"]["accs"][0];
                let h = if acc["deep"].is_null() {
                    &mut acc["pilot"]
                } else {
                    &mut acc["deep"]["halves"][0]
                };
                h["current"]["weights"] = json!([]);
                h["current"]["counts"] = json!([1]);
            },
        ),
        // accumulators of another dimension or particle number: exit code 1 at the end
        ("tail", "dimension", "/run/accs/1/hist/dim", |t| {
            t["run"]["accs"][1]["hist"]["dim"] = json!(2)
        }),
        (
            "tail",
            "cooling accumulator",
            "/run/accs/0/cool/particles",
            |t| t["run"]["accs"][0]["cool"]["particles"] = json!(301),
        ),
        // a count of snapshots taken past the study's (an overflow in the
        // checked build)
        ("tail", "snapshots", "/run/accs/0/sampled", |t| {
            t["run"]["accs"][0]["sampled"] = json!(u64::MAX)
        }),
        // a radial profile of 65 536 shells: 258 MB held after a quarter
        // of a second (every sample keeps 16 bytes per shell)
        (
            "md-circle-thermal",
            "radial profile",
            "/profile/bins",
            |t| t["profile"]["bins"] = json!(65536),
        ),
        // found by the long run (10⁵ cases), each a hang: an engine's
        // time of −2⁶³ (the Maxwell chain ran for ever towards its first
        // point), its mean clock's pending units at −10³⁰⁸ (the time ran
        // backwards), a sampling start of 2³¹ collisions per particle
        (
            "cool-maxwell-3d",
            "clocks.time",
            "/run/states/d3/1/0/clocks/time",
            |t| t["run"]["states"]["d3"][1][0]["clocks"]["time"] = json!(i64::MIN),
        ),
        (
            "cool-maxwell-3d",
            "clocks.pending",
            "/run/states/d3/2/0/clocks/pending",
            |t| t["run"]["states"]["d3"][2][0]["clocks"]["pending"] = json!(-1e308),
        ),
        ("tail", "sampling_start", "/run/sampling_start", |t| {
            t["run"]["sampling_start"] = json!(2147483648.0)
        }),
        // found by the long run of this build (10⁵ cases): a deep tail's
        // first sample of the sampling dropped (exit code 1 at the end: "no
        // snapshots were taken"), a deep pilot's study without its deep
        // spec (a panic when the pilot ended)
        (
            "tail-deep",
            "first and last samples",
            "/run/accs/1/first/collisions",
            |t| {
                t["run"]["accs"][1].as_object_mut().unwrap().remove("first");
            },
        ),
        ("tail-deep", "without deep", "/run/deep/phase_start", |t| {
            t["run"]["study"]["deep"] = Value::Null
        }),
        // found by the short run under overflow checks (`scripts/test
        // checked`): a counter set to 2⁶⁴ − 1 that the next event or merge
        // added to (a silent wrap in a release build) — an MD particle's
        // trajectory changes and collisions, a deep pilot's bin count
        ("md-box-3d", "trajectory-change", "/sim/changes/0", |t| {
            t["sim"]["changes"][0] = json!(u64::MAX)
        }),
        ("md-box", "twice the", "/sim/collisions/1", |t| {
            t["sim"]["collisions"][1] = json!(u64::MAX)
        }),
        (
            "tail-deep",
            "bin counts",
            "/run/accs/0/pilot/blocks/0/counts/0",
            |t| t["run"]["accs"][0]["pilot"]["blocks"][0]["counts"][0] = json!(u64::MAX),
        ),
        // a parameter out of range: refused without naming the checkpoint
        ("tail", "warmup", "/run/study/warmup", |t| {
            t["run"]["study"]["warmup"] = json!(-2.0)
        }),
    ];
    for (prefix, word, at, edit) in cases {
        let s = seeds()
            .iter()
            .find(|s| s.name.starts_with(&format!("{prefix}#")) && s.tree.pointer(at).is_some())
            .unwrap_or_else(|| panic!("no {prefix} checkpoint with {at}"));
        let mut tree = s.tree.clone();
        edit(&mut tree);
        let bytes = s.sealed(&s.header, &serde_json::to_vec(&tree).unwrap());
        match case(&bytes, 0, Duration::from_millis(100)) {
            Outcome::Refused(m) => {
                assert!(m.contains(word), "{prefix}: {m:?} lacks {word:?}");
                assert!(
                    m.contains("cases/case-0-"),
                    "{prefix}: {m:?} does not name the file"
                );
            }
            other => panic!("{prefix} ({word}): {other:?}"),
        }
    }
}
