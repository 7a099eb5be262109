//! Pointer handling and argument decoding shared by the exported routines.
//!
//! Everything that touches a raw pointer lives here as a small `unsafe fn` whose contract
//! is the Fortran calling convention; null or misaligned pointers are detected and
//! reported instead of dereferenced.

use std::ffi::{c_char, c_int};
use std::panic::{AssertUnwindSafe, catch_unwind};

use nalgebra::DMatrix;

use crate::INTERNAL_ERROR;

/// Reads a scalar argument passed by reference; `None` for a null or misaligned pointer.
///
/// # Safety
/// A non-null, aligned `p` must be valid for reading one `T`.
pub(crate) unsafe fn scalar<T: Copy>(p: *const T) -> Option<T> {
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: non-null and aligned (checked above); readable by the caller's contract.
    Some(unsafe { p.read() })
}

/// Views `len` elements at `p` as a shared slice; `None` for a null or misaligned pointer
/// when `len > 0`. A zero length never dereferences `p`.
///
/// # Safety
/// When `len > 0`, `p` must be valid for reading `len` elements, not mutated for `'a`.
pub(crate) unsafe fn input<'a, T>(p: *const T, len: usize) -> Option<&'a [T]> {
    if len == 0 {
        return Some(&[]);
    }
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: non-null, aligned, `len` readable elements by the caller's contract.
    Some(unsafe { std::slice::from_raw_parts(p, len) })
}

/// Views `len` elements at `p` as a mutable slice; `None` for a null or misaligned
/// pointer when `len > 0`.
///
/// # Safety
/// When `len > 0`, `p` must be valid for reading and writing `len` elements, with no
/// other live reference to them for `'a` (Fortran's no-aliasing rule for outputs).
pub(crate) unsafe fn output<'a, T>(p: *mut T, len: usize) -> Option<&'a mut [T]> {
    if len == 0 {
        return Some(&mut []);
    }
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: non-null, aligned, `len` writable unaliased elements by the caller's contract.
    Some(unsafe { std::slice::from_raw_parts_mut(p, len) })
}

/// Writes `value` to the `info` output, ignoring a null or misaligned pointer.
///
/// # Safety
/// A non-null, aligned `info` must be valid for writing one `c_int`.
pub(crate) unsafe fn set_info(info: *mut c_int, value: c_int) {
    if !info.is_null() && info.is_aligned() {
        // SAFETY: non-null and aligned (checked above); writable by the caller's contract.
        unsafe { info.write(value) };
    }
}

/// Runs `f`, mapping a caught panic to [`INTERNAL_ERROR`], so that no unwind ever
/// reaches the `extern "C"` boundary (which would abort the process).
pub(crate) fn guard(f: impl FnOnce() -> Result<(), c_int>) -> c_int {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => 0,
        Ok(Err(code)) => code,
        Err(_) => INTERNAL_ERROR,
    }
}

/// Upper-cases a Fortran `CHARACTER*1` argument.
pub(crate) fn letter(c: Option<c_char>) -> Option<u8> {
    // `c_char` is `i8` or `u8` depending on the target; reinterpret the byte.
    c.map(|c| (c as u8).to_ascii_uppercase())
}

/// Whether a matrix operand is used as is (`'N'`) or transposed (`'T'`/`'C'`, equal for
/// real data).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Trans {
    /// `op(X) = X`.
    No,
    /// `op(X) = Xᵀ`.
    Yes,
}

impl Trans {
    /// Decodes `'N'`, `'T'` or `'C'` (any case).
    pub(crate) fn parse(c: Option<c_char>) -> Option<Self> {
        match letter(c)? {
            b'N' => Some(Self::No),
            b'T' | b'C' => Some(Self::Yes),
            _ => None,
        }
    }
}

/// Which triangle of a symmetric or triangular matrix is referenced.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Uplo {
    /// The upper triangle, diagonal included.
    Upper,
    /// The lower triangle, diagonal included.
    Lower,
}

impl Uplo {
    /// Decodes `'U'` or `'L'` (any case).
    pub(crate) fn parse(c: Option<c_char>) -> Option<Self> {
        match letter(c)? {
            b'U' => Some(Self::Upper),
            b'L' => Some(Self::Lower),
            _ => None,
        }
    }

    /// Whether entry `(i, j)` lies in this triangle (the diagonal belongs to both).
    pub(crate) fn contains(self, i: usize, j: usize) -> bool {
        match self {
            Self::Upper => i <= j,
            Self::Lower => i >= j,
        }
    }
}

/// A non-negative dimension argument.
pub(crate) fn dim(v: Option<c_int>) -> Option<usize> {
    usize::try_from(v?).ok()
}

/// A leading-dimension argument that must be at least `max(1, rows)`.
pub(crate) fn leading(v: Option<c_int>, rows: usize) -> Option<usize> {
    dim(v).filter(|&ld| ld >= rows.max(1))
}

/// Number of elements spanned by a `rows × cols` column-major array with leading
/// dimension `ld` (0 for an empty matrix); `None` on overflow.
pub(crate) fn span(rows: usize, cols: usize, ld: usize) -> Option<usize> {
    if rows == 0 || cols == 0 {
        return Some(0);
    }
    ld.checked_mul(cols - 1)?.checked_add(rows)
}

/// Copies a strided column-major array into an owned matrix.
pub(crate) fn load(data: &[f64], rows: usize, cols: usize, ld: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| data[i + j * ld])
}

/// Copies an owned matrix into a strided column-major array.
pub(crate) fn store(m: &DMatrix<f64>, data: &mut [f64], ld: usize) {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            data[i + j * ld] = m[(i, j)];
        }
    }
}

/// Reads the symmetric matrix whose `uplo` triangle is stored in `data`.
pub(crate) fn load_symmetric(data: &[f64], n: usize, ld: usize, uplo: Uplo) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| {
        let (r, c) = if uplo.contains(i, j) { (i, j) } else { (j, i) };
        data[r + c * ld]
    })
}

/// Whether every entry is finite (the iterative decompositions are only meaningful, and
/// only guaranteed to terminate early, on finite data).
pub(crate) fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|x| x.is_finite())
}

/// Converts a workspace size to the `f64` LAPACK stores in `work[0]`.
pub(crate) fn size_f64(n: usize) -> f64 {
    n as f64
}

/// Converts a size to a Fortran integer, saturating (only used for workspace reports and
/// counts bounded by validated `c_int` dimensions).
pub(crate) fn to_c_int(n: usize) -> c_int {
    c_int::try_from(n).unwrap_or(c_int::MAX)
}
