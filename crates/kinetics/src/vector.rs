//! Small fixed-size vector arithmetic over `[f64; D]`.
//!
//! One code path serves d = 2 and d = 3: every function is generic over the
//! const parameter `D` and compiles to straight-line code.

/// A velocity or position in `D` dimensions.
pub type Vector<const D: usize> = [f64; D];

/// Scalar product `a·b`.
#[inline(always)]
pub fn dot<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        s += a[k] * b[k];
    }
    s
}

/// Squared Euclidean norm `|a|²`.
#[inline(always)]
pub fn norm2<const D: usize>(a: &Vector<D>) -> f64 {
    dot(a, a)
}

/// Difference `a − b`.
#[inline(always)]
pub fn sub<const D: usize>(a: &Vector<D>, b: &Vector<D>) -> Vector<D> {
    let mut c = [0.0; D];
    for k in 0..D {
        c[k] = a[k] - b[k];
    }
    c
}

/// `a += s·b`.
#[inline(always)]
pub fn axpy<const D: usize>(a: &mut Vector<D>, s: f64, b: &Vector<D>) {
    for k in 0..D {
        a[k] += s * b[k];
    }
}

/// `s·a`.
#[inline(always)]
pub fn scale<const D: usize>(s: f64, a: &Vector<D>) -> Vector<D> {
    let mut c = *a;
    for x in c.iter_mut() {
        *x *= s;
    }
    c
}
