//! Quick throughput check: `cargo run --release -p granular-md --example throughput -- DIM N ETA R COLL`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dim: usize = a.get(1).map_or(2, |s| s.parse().unwrap());
    let n: usize = a.get(2).map_or(5000, |s| s.parse().unwrap());
    let eta: f64 = a.get(3).map_or(50.0 / 169.0, |s| s.parse().unwrap());
    let r: f64 = a.get(4).map_or(1.0, |s| s.parse().unwrap());
    let c: u64 = a.get(5).map_or(5_000_000, |s| s.parse().unwrap());
    let rep = if dim == 2 {
        granular_md::bench::throughput::<2>(n, eta, r, 5.0, c, 1)
    } else {
        granular_md::bench::throughput::<3>(n, eta, r, 5.0, c, 1)
    }
    .unwrap();
    println!("{rep:?}");
    let cnt = granular_md::bench::last_counters();
    println!("{cnt:?}");
}
