//! `granular phase --quick` end to end: the JSON document, the CSV and the
//! figure, with the controls of the phase diagram — elastic gases are gases,
//! small boxes are gases, a large strongly inelastic system collapses — and
//! bad input refused with exit code 2 naming the flag.

mod common;
use common::{assert_rejected, run_json};

#[test]
fn phase_quick_with_controls() {
    let dir = tempfile::tempdir().unwrap();
    let p = |f: &str| dir.path().join(f).to_str().unwrap().to_string();
    let (csv, png) = (p("phase.csv"), p("phase.png"));
    let doc = run_json(&["phase", "--quick", "--csv", &csv, "--plot", &png]);
    assert_eq!(doc["command"], "phase");
    let points = doc["points"].as_array().unwrap();
    assert_eq!(points.len(), 4 * 4 * 2);
    for q in points {
        for k in [
            "restitution",
            "control",
            "particles",
            "box",
            "packing_fraction",
            "window",
        ] {
            assert!(q[k].as_f64().unwrap() > 0.0, "{k}");
        }
        let c = q["confidence"].as_f64().unwrap();
        assert!((0.5..=1.0).contains(&c));
        assert!(q["order"]["shear_energy"]["value"].is_number());
    }
    // control 1: every elastic point is a gas
    let elastic = doc["controls"]["elastic"].as_array().unwrap();
    assert_eq!(elastic.len(), 4 * 2);
    assert!(elastic.iter().all(|q| q["phase"] == "gas"));
    let at = |r: f64, x: f64, w: f64| -> &serde_json::Value {
        points
            .iter()
            .filter(|q| q["window"].as_f64() == Some(w))
            .min_by(|a, b| {
                let d = |q: &serde_json::Value| {
                    (q["restitution"].as_f64().unwrap() - r).abs()
                        + (q["control"].as_f64().unwrap() / x).ln().abs()
                };
                d(a).total_cmp(&d(b))
            })
            .unwrap()
    };
    // control 2: r = 0.5 at the largest X collapses by 100 collisions per
    // particle, not yet at 25
    assert_eq!(at(0.5, 12.0, 100.0)["phase"], "collapse");
    assert_ne!(at(0.5, 12.0, 25.0)["phase"], "collapse");
    // control 3: the smallest boxes (below the critical size) stay gases
    assert_eq!(at(0.98, 1.5, 100.0)["phase"], "gas");
    assert_eq!(at(0.5, 1.5, 100.0)["phase"], "gas");
    // the gas–cluster boundary is fitted in every window, with errors, and
    // compared with the paper's −2
    for b in doc["boundaries_by_window"].as_array().unwrap() {
        let gc = &b["gas_cluster"];
        let e = gc["exponent"]["value"].as_f64().unwrap();
        assert!(e < 0.0 && e > -6.0, "exponent {e}");
        assert!(gc["exponent"]["stderr"].as_f64().unwrap() > 0.0);
        assert_eq!(gc["paper_exponent"], -2.0);
    }
    assert_eq!(doc["boundaries"], doc["boundaries_by_window"][1]);
    assert!(doc["samples"]["collisions"].as_u64().unwrap() > 1_000_000);
    // the three `#` provenance lines, then the column names
    let table = std::fs::read_to_string(&csv).unwrap();
    let mut lines = table.lines();
    assert!(lines.next().unwrap().starts_with("# granular ") && table.contains("# parameters: {"));
    assert!(lines
        .find(|l| !l.starts_with('#'))
        .unwrap()
        .starts_with("restitution,one_minus_r,control"));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
}

/// The standard preset's adaptive rounds end to end on a small range (a
/// 3 × 3 grid to 40 collisions per particle, X ≤ 6, 1 thread and 2): the
/// placed points follow the grid's runs with their replicas, lie inside
/// the grid's ranges and straddle the boundary (both phases among the
/// runs of every round), every fitted exponent has a total error with its
/// systematic parts, no run stalls, and the document does not depend on
/// the number of threads. Rejects a sweep that skips the rounds, places
/// outside its range, or whose placement depends on the order the runs
/// finish in.
#[test]
fn phase_standard_adaptive_rounds() {
    let args = |threads: &'static str| {
        vec![
            "phase",
            "--points",
            "3",
            "--collisions",
            "40",
            "--control-range",
            "1.5,6",
            "--bootstrap",
            "40",
            "--seed",
            "4",
            "--no-controls",
            "--threads",
            threads,
        ]
    };
    let doc = run_json(&args("1"));
    let g = &doc["parameters"]["grid"];
    assert_eq!(doc["parameters"]["preset"], "standard");
    let placed = g["placed"].as_array().unwrap();
    assert_eq!(placed.len(), 2, "two rounds");
    let reps = g["adaptive"]["replicas"].as_u64().unwrap() as usize;
    let n_placed: usize = placed.iter().map(|r| r.as_array().unwrap().len()).sum();
    assert!(n_placed >= 10, "{n_placed} points placed");
    let runs = doc["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 3 * 3 + n_placed * reps);
    for p in placed.iter().flat_map(|r| r.as_array().unwrap()) {
        let (r, x) = (
            p["restitution"].as_f64().unwrap(),
            p["control"].as_f64().unwrap(),
        );
        assert!((0.2 - 1e-9..=0.995 + 1e-9).contains(&r), "r = {r}");
        assert!((1.5 - 1e-9..=6.0 + 1e-9).contains(&x), "X = {x}");
    }
    // the placed runs (after the grid's 9) see both sides of a boundary
    let last: Vec<&str> = runs[9..]
        .iter()
        .map(|r| r["windows"][2]["phase"].as_str().unwrap())
        .collect();
    assert!(
        last.contains(&"gas") && last.iter().any(|p| *p != "gas"),
        "{last:?}"
    );
    for b in doc["boundaries_by_window"].as_array().unwrap() {
        for key in ["gas_cluster", "cluster_collapse"] {
            let x = &b[key];
            if x.is_null() {
                continue;
            }
            let stat = x["exponent"]["stderr"].as_f64().unwrap();
            let sys = x["exponent_systematic"]["total"].as_f64().unwrap();
            let total = x["exponent_total_error"].as_f64().unwrap();
            assert!((total - stat.hypot(sys)).abs() < 1e-9 * total.max(1.0));
            assert!(x["precise"].is_boolean());
        }
        assert_eq!(b["stalled_excluded"], 0);
    }
    assert_eq!(doc["stalled"]["runs"], 0);
    assert!(doc["long_time"]["gas_cluster"]["converged"].is_boolean());
    let mut two = run_json(&args("2"));
    let mut one = doc.clone();
    for d in [&mut one, &mut two] {
        d.as_object_mut().unwrap().remove("timing");
    }
    assert_eq!(one, two, "the document depends on --threads");
}

#[test]
fn phase_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no/such/dir/p.json");
    let cases: &[(&[&str], &str)] = &[
        (&["--restitution-range", "0.9,0.5"], "restitution-range"),
        (&["--restitution-range", "0.5,1.0"], "restitution-range"),
        (&["--control-range", "0,5"], "control-range"),
        (&["--points", "0"], "points"),
        (&["--windows", "10,5"], "windows"),
        (&["--replicas", "0"], "replicas"),
        (&["--bootstrap", "5"], "bootstrap"),
        (&["--packing-fraction", "0.9"], "packing-fraction"),
        (&["--tc", "-1"], "tc"),
        (&["--plot", "p.gif"], "plot"),
        (&["--json", missing.to_str().unwrap()], "json"),
        (&["--quick", "--full"], "full"),
        (&["--adaptive-rounds", "9"], "adaptive-rounds"),
        (&["--adaptive-windows", "123"], "adaptive window"),
        (&["--exponent-plot", "p.gif"], "exponent-plot"),
    ];
    assert_rejected(&["phase"], cases);
}
