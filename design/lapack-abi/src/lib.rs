//! The eight Fortran-ABI f64 BLAS/LAPACK routines that clarabel 0.11's SDP path calls,
//! implemented in Rust on top of nalgebra (storage, products, triangular solves) plus
//! Jacobi eigen/SVD kernels (nalgebra 0.35's SVD is unreliable, see `jacobi`).
//!
//! clarabel reaches dense linear algebra through the `blas`/`lapack` FFI crates, which
//! declare `dgemm_`, `dpotrf_`, … as `extern "C"` symbols with Fortran conventions: every
//! argument is passed by pointer, matrices are column-major with an explicit leading
//! dimension, characters are single `c_char`s and there are *no* hidden string-length
//! arguments (the `blas-sys`/`lapack-sys` declarations omit them). With clarabel's
//! `blas-src`/`lapack-src` features those symbols are left unresolved; this crate
//! resolves them. It must be linked into every binary that solves an SDP, e.g. with
//! `use lapack_abi as _;`.
//!
//! Exported symbols:
//! - BLAS level 3 ([`blas`]): [`dgemm_`], [`dsyrk_`], [`dsyr2k_`];
//! - Cholesky ([`cholesky`]): [`dpotrf_`], [`dpotrs_`];
//! - symmetric eigenproblem ([`eigen`]): [`dsyevr_`];
//! - singular value decomposition ([`svd`]): [`dgesdd_`], [`dgesvd_`].
//!
//! Illegal or unsupported arguments never panic: LAPACK routines report them as
//! `info = -i` (i = 1-based position of the first offending argument, as reference LAPACK
//! does), BLAS routines (which have no `info`) return without touching their output.
//! A panic inside nalgebra is caught and reported as `info =` [`INTERNAL_ERROR`].

#![deny(unsafe_op_in_unsafe_fn)]
// The Fortran signatures are fixed by the ABI.
#![allow(clippy::too_many_arguments)]

pub mod blas;
pub mod cholesky;
pub mod eigen;
mod ffi;
mod jacobi;
pub mod svd;

pub use blas::{dgemm_, dsyr2k_, dsyrk_};
pub use cholesky::{dpotrf_, dpotrs_};
pub use eigen::dsyevr_;
pub use svd::{dgesdd_, dgesvd_};

/// `info` value reported when the implementation itself failed unexpectedly (a caught
/// panic). Distinct from every documented LAPACK `info` code.
pub const INTERNAL_ERROR: std::ffi::c_int = std::ffi::c_int::MAX;
