//! The extension module `granular._granular` of the Python package
//! `granular` (python/granular/ wraps it in result classes; their
//! docstrings and annotations are the Python documentation).
//!
//! It wraps the library, not the command: any study of
//! [`granular_studies::catalog`] by name (`estimate` is
//! [`granular_studies::hcs`], `cool` [`granular_studies::cooling`], `md`
//! [`granular_studies::md`], `phase` [`granular_studies::phase`]), with the
//! inputs validated by the library's specs (bad input:
//! `ValueError` with the message the command prints), run by the library's
//! executor ([`granular_studies::exec`]) with Python as its monitor: steps
//! of about 0.2 s with the GIL released; between steps the interpreter's
//! signal handlers run (Ctrl-C: `KeyboardInterrupt`), the optional
//! progress callback is called and checkpoints are written. Arrays are those of
//! [`granular_studies::arrays`] (the `--npz` files of the command), as numpy
//! arrays; the numbers are the library's f64 values, bit for bit.
//!
//! Without the `python` feature the crate is empty (the workspace builds
//! without Python).

#[cfg(feature = "python")]
mod bindings;
