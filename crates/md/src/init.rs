//! Initial states: random non-overlapping positions and initial velocities.
//!
//! Positions: below a moderate packing fraction (d = 2: η ≤ 0.35, d = 3:
//! η ≤ 0.25) random sequential addition (RSA, uniform positions with
//! rejection of overlaps; its jamming limit is η ≈ 0.547 in d = 2, 0.38 in
//! d = 3). Denser systems start from a simple-cubic lattice of the largest
//! spacing s that fits, filled at randomly chosen sites, each particle
//! displaced uniformly inside a ball of radius (s − σ)/2 (which keeps every
//! pair at distance ≥ σ). This reaches η = π/4 ≈ 0.785 (d = 2) and π/6 ≈ 0.52
//! (d = 3); lattice starts should be melted by running the dynamics for a few
//! collisions per particle before measuring.

use crate::container::Container;
use crate::error::MdError;
use granular_kinetics::error::check;
use granular_kinetics::sampling::{maxwellian, uniform_cube, unit_vector};
use granular_kinetics::vector::{norm2, sub, Vector};
use granular_kinetics::ParameterError;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// The initial velocity distribution.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InitialVelocities {
    /// Each component uniform in [−v0, v0] (the paper: v0 = 1, so T0 = m v0²/3 = 1/3).
    Uniform {
        /// Half-width v0 of the velocity cube.
        v0: f64,
    },
    /// Maxwellian at temperature `temperature`.
    Maxwell {
        /// Initial temperature T0.
        temperature: f64,
    },
}

impl InitialVelocities {
    /// Validates the parameter (finite, > 0).
    pub fn validate(&self) -> Result<(), ParameterError> {
        match *self {
            Self::Uniform { v0 } => check(
                "v0",
                v0,
                |x| (1e-50..=1e50).contains(&x),
                "in [1e-50, 1e50]",
            )
            .map(drop),
            Self::Maxwell { temperature } => check(
                "temperature",
                temperature,
                |x| (1e-100..=1e100).contains(&x),
                "in [1e-100, 1e100]",
            )
            .map(drop),
        }
    }
}

/// Draws `n` initial velocities (mass m = 1). In the periodic box the mean
/// velocity is subtracted, so the total momentum is zero (to rounding).
pub fn initial_velocities<const D: usize, G: Rng + ?Sized>(
    n: usize,
    init: InitialVelocities,
    zero_momentum: bool,
    rng: &mut G,
) -> Vec<Vector<D>> {
    let mut v: Vec<Vector<D>> = (0..n)
        .map(|_| match init {
            InitialVelocities::Uniform { v0 } => uniform_cube::<D, _>(v0, rng),
            InitialVelocities::Maxwell { temperature } => maxwellian::<D, _>(temperature, 1.0, rng),
        })
        .collect();
    if zero_momentum && n > 1 {
        let mut mean = [0.0; D];
        for x in &v {
            for k in 0..D {
                mean[k] += x[k];
            }
        }
        for m in mean.iter_mut() {
            *m /= n as f64;
        }
        for x in v.iter_mut() {
            *x = sub(x, &mean);
        }
    }
    v
}

/// Random non-overlapping positions of `n` particles of radius `a` in
/// `container` (module docs: RSA or displaced lattice).
pub fn random_positions<const D: usize, G: Rng + ?Sized>(
    n: usize,
    a: f64,
    container: &Container<D>,
    rng: &mut G,
) -> Result<Vec<Vector<D>>, MdError> {
    let eta = container.packing_fraction(n, a);
    let rsa_limit = if D == 2 { 0.35 } else { 0.25 };
    if eta <= rsa_limit {
        if let Some(p) = rsa(n, a, container, rng) {
            return Ok(p);
        }
    }
    lattice(n, a, container, rng)
}

fn min_image(d: f64, side: f64) -> f64 {
    d - side * (d / side).round()
}

fn rsa<const D: usize, G: Rng + ?Sized>(
    n: usize,
    a: f64,
    container: &Container<D>,
    rng: &mut G,
) -> Option<Vec<Vector<D>>> {
    let sigma = 2.0 * a;
    let (origin, extent, side) = match *container {
        Container::PeriodicBox { side } => (0.0, side, Some(side)),
        Container::Sphere { radius } => (-radius, 2.0 * radius, None),
    };
    // cells at least σ wide (the 3^d neighbourhood then holds every
    // overlap) and at most ≈ 4 per particle: a dilute container must not
    // allocate a grid of its volume (10⁻⁹ packing gave 10¹¹ cells)
    let per_side = (4.0 * n.max(1) as f64).powf(1.0 / D as f64).ceil();
    let nc = ((extent / sigma).floor().min(per_side) as usize).max(1);
    let use_grid = nc >= 3;
    let w = extent / nc as f64;
    let ncell = if use_grid { nc.pow(D as u32) } else { 1 };
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); ncell];
    let mut pos: Vec<Vector<D>> = Vec::with_capacity(n);
    let cell_of = |x: &Vector<D>| -> [usize; D] {
        let mut c = [0usize; D];
        for k in 0..D {
            c[k] = (((x[k] - origin) / w).floor().max(0.0) as usize).min(nc - 1);
        }
        c
    };
    let lin = |c: &[usize; D]| c.iter().fold(0usize, |acc, &ck| acc * nc + ck);
    let overlaps = |x: &Vector<D>, pos: &Vec<Vector<D>>, cells: &Vec<Vec<u32>>| -> bool {
        let dist2 = |y: &Vector<D>| {
            let mut d = sub(x, y);
            if let Some(l) = side {
                for dk in d.iter_mut() {
                    *dk = min_image(*dk, l);
                }
            }
            norm2(&d)
        };
        if !use_grid {
            return pos.iter().any(|y| dist2(y) < sigma * sigma);
        }
        let c = cell_of(x);
        for o in 0..3usize.pow(D as u32) {
            let mut cc = [0usize; D];
            let mut code = o;
            let mut ok = true;
            for k in (0..D).rev() {
                let off = (code % 3) as isize - 1;
                code /= 3;
                let mut ck = c[k] as isize + off;
                if side.is_some() {
                    ck = ck.rem_euclid(nc as isize);
                } else if ck < 0 || ck >= nc as isize {
                    ok = false;
                }
                cc[k] = ck as usize;
            }
            if ok
                && cells[lin(&cc)]
                    .iter()
                    .any(|&j| dist2(&pos[j as usize]) < sigma * sigma)
            {
                return true;
            }
        }
        false
    };
    let max_attempts = 1000 * n as u64 + 10_000;
    let mut attempts = 0u64;
    while pos.len() < n {
        attempts += 1;
        if attempts > max_attempts {
            return None;
        }
        let x = match *container {
            Container::PeriodicBox { side } => {
                let mut x = [0.0; D];
                for xk in x.iter_mut() {
                    *xk = side * rng.random::<f64>();
                }
                x
            }
            Container::Sphere { radius } => {
                let rw = radius - a;
                loop {
                    let u = uniform_cube::<D, _>(rw, rng);
                    if norm2(&u) <= rw * rw {
                        break u;
                    }
                }
            }
        };
        if !overlaps(&x, &pos, &cells) {
            let id = if use_grid { lin(&cell_of(&x)) } else { 0 };
            cells[id].push(pos.len() as u32);
            pos.push(x);
        }
    }
    Some(pos)
}

/// Sites of the simple-cubic lattice of spacing `s` inside the ball of radius `rmax`.
fn ball_sites<const D: usize>(s: f64, rmax: f64) -> Vec<Vector<D>> {
    let m = (rmax / s).floor() as i64;
    let side = (2 * m + 1) as usize;
    let mut out = Vec::new();
    for code in 0..side.pow(D as u32) {
        let mut x = [0.0; D];
        let mut c = code;
        for xk in x.iter_mut() {
            *xk = s * ((c % side) as i64 - m) as f64;
            c /= side;
        }
        if norm2(&x) <= rmax * rmax {
            out.push(x);
        }
    }
    out
}

fn lattice<const D: usize, G: Rng + ?Sized>(
    n: usize,
    a: f64,
    container: &Container<D>,
    rng: &mut G,
) -> Result<Vec<Vector<D>>, MdError> {
    let sigma = 2.0 * a;
    let fail = |reason: String| MdError::Placement {
        particles: n,
        reason,
    };
    let (s, mut sites): (f64, Vec<Vector<D>>) = match *container {
        Container::PeriodicBox { side } => {
            let mut k = (n as f64).powf(1.0 / D as f64).round() as usize;
            while k.pow(D as u32) < n {
                k += 1;
            }
            let s = side / k as f64;
            let mut sites = Vec::with_capacity(k.pow(D as u32));
            for code in 0..k.pow(D as u32) {
                let mut x = [0.0; D];
                let mut c = code;
                for xk in x.iter_mut() {
                    *xk = s * ((c % k) as f64 + 0.5);
                    c /= k;
                }
                sites.push(x);
            }
            (s, sites)
        }
        Container::Sphere { radius } => {
            let rw = radius - a;
            let count = |s: f64| ball_sites::<D>(s, rw - 0.5 * (s - sigma)).len();
            if count(sigma) < n {
                return Err(fail(format!(
                    "too dense for a lattice start in the container of radius {radius}"
                )));
            }
            let (mut lo, mut hi) = (sigma, 2.0 * radius + sigma);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if count(mid) >= n {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            (lo, ball_sites::<D>(lo, rw - 0.5 * (lo - sigma)))
        }
    };
    if s < sigma * (1.0 + 1e-12) || sites.len() < n {
        return Err(fail(format!(
            "packing fraction {:.4} too high for a lattice start (spacing {s:.4} < σ = {sigma})",
            container.packing_fraction(n, a)
        )));
    }
    // Partial Fisher–Yates: the first n sites are a uniform random subset in random order.
    for i in 0..n {
        let j = i + (rng.random::<f64>() * (sites.len() - i) as f64) as usize;
        let last = sites.len() - 1;
        sites.swap(i, j.min(last));
    }
    sites.truncate(n);
    let delta = 0.5 * (s - sigma) * (1.0 - 1e-9);
    for x in sites.iter_mut() {
        let u: f64 = rng.random();
        let rad = delta * u.powf(1.0 / D as f64);
        let e = unit_vector::<D, _>(rng);
        for k in 0..D {
            x[k] += rad * e[k];
        }
        if let Container::PeriodicBox { side } = *container {
            for xk in x.iter_mut() {
                *xk = xk.rem_euclid(side);
                if *xk >= side {
                    *xk = 0.0;
                }
            }
        }
    }
    Ok(sites)
}
