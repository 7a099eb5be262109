//! Cholesky factorisation and solve: `dpotrf_`, `dpotrs_`.

use std::ffi::{c_char, c_int};

use nalgebra::DMatrix;

use crate::ffi::{Uplo, dim, guard, input, leading, load, output, scalar, set_info, span, store};

/// The lower-triangular matrix read from the `uplo` triangle of `a`, transposing an upper
/// triangle (so a factor `U` stored by [`dpotrf_`] becomes `L = Uᵀ`, with `A = L·Lᵀ`).
fn load_factor(a: &[f64], n: usize, lda: usize, uplo: Uplo) -> DMatrix<f64> {
    DMatrix::from_fn(n, n, |i, j| match (i >= j, uplo) {
        (false, _) => 0.0,
        (true, Uplo::Lower) => a[i + j * lda],
        (true, Uplo::Upper) => a[j + i * lda],
    })
}

/// Column-by-column Cholesky of the symmetric matrix whose `uplo` triangle is stored in
/// `a`, written back into that same triangle (`L` for `'L'`, `U = Lᵀ` for `'U'`). The
/// other triangle is never touched. Returns LAPACK's positive `info` (order of the first
/// leading minor that is not positive definite); columns before it are written.
fn factor_in_place(a: &mut [f64], n: usize, lda: usize, uplo: Uplo) -> Result<(), c_int> {
    // Work on the lower form: l[(i, j)] for i ≥ j.
    let mut l = load_factor(a, n, lda, uplo);
    let mut failed = None;
    for j in 0..n {
        let head = l.view((j, 0), (1, j)).norm_squared();
        let d = l[(j, j)] - head;
        // Not positive, or NaN.
        if d.is_nan() || d <= 0.0 {
            failed = Some(j);
            break;
        }
        let djj = d.sqrt();
        l[(j, j)] = djj;
        for i in j + 1..n {
            let dot = l.view((i, 0), (1, j)).dot(&l.view((j, 0), (1, j)));
            l[(i, j)] = (l[(i, j)] - dot) / djj;
        }
    }
    let done = failed.unwrap_or(n);
    for j in 0..done {
        for i in j..n {
            match uplo {
                Uplo::Lower => a[i + j * lda] = l[(i, j)],
                Uplo::Upper => a[j + i * lda] = l[(i, j)],
            }
        }
    }
    match failed {
        None => Ok(()),
        Some(j) => Err(crate::ffi::to_c_int(j + 1)),
    }
}

/// Cholesky factorisation of a symmetric positive definite matrix:
/// `A = L·Lᵀ` (`uplo = 'L'`) or `A = Uᵀ·U` (`uplo = 'U'`), computed in place in the named
/// triangle; the opposite strict triangle is left untouched.
///
/// `info`: 0 on success, `-i` for an illegal `i`-th argument, `i > 0` if the leading
/// minor of order `i` is not positive definite.
///
/// # Safety
/// Reference-LAPACK contract: scalar arguments point to readable values, `a` to an
/// `n × n` column-major array with leading dimension `lda`, `info` to a writable integer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dpotrf_(
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    info: *mut c_int,
) {
    let status = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (uplo, n, lda) = unsafe { (scalar(uplo), scalar(n), scalar(lda)) };
        let uplo = Uplo::parse(uplo).ok_or(-1)?;
        let n = dim(n).ok_or(-2)?;
        let lda = leading(lda, n).ok_or(-4)?;
        if n == 0 {
            return Ok(());
        }
        let len = span(n, n, lda).ok_or(-4)?;
        // SAFETY: A is an `n × n` array with leading dimension `lda`.
        let a = unsafe { output(a, len) }.ok_or(-3)?;
        factor_in_place(a, n, lda, uplo)
    });
    // SAFETY: `info` points to a writable integer (null is ignored).
    unsafe { set_info(info, status) };
}

/// Solves `A·X = B` with the Cholesky factor computed by [`dpotrf_`] (same `uplo`),
/// overwriting the `n × nrhs` right-hand side `B` with `X`. Only the factor's triangle is
/// read.
///
/// `info`: 0 on success, `-i` for an illegal `i`-th argument. A factor with a zero on
/// its diagonal (never produced by a successful [`dpotrf_`]) yields NaN in `B`.
///
/// # Safety
/// Reference-LAPACK contract: scalar arguments point to readable values, `a` to an
/// `n × n` array (leading dimension `lda`), `b` to a distinct `n × nrhs` array
/// (leading dimension `ldb`), `info` to a writable integer.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dpotrs_(
    uplo: *const c_char,
    n: *const c_int,
    nrhs: *const c_int,
    a: *const f64,
    lda: *const c_int,
    b: *mut f64,
    ldb: *const c_int,
    info: *mut c_int,
) {
    let status = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (uplo, n, nrhs, lda, ldb) = unsafe {
            (
                scalar(uplo),
                scalar(n),
                scalar(nrhs),
                scalar(lda),
                scalar(ldb),
            )
        };
        let uplo = Uplo::parse(uplo).ok_or(-1)?;
        let n = dim(n).ok_or(-2)?;
        let nrhs = dim(nrhs).ok_or(-3)?;
        let lda = leading(lda, n).ok_or(-5)?;
        let ldb = leading(ldb, n).ok_or(-7)?;
        if n == 0 || nrhs == 0 {
            return Ok(());
        }
        let a_len = span(n, n, lda).ok_or(-5)?;
        let b_len = span(n, nrhs, ldb).ok_or(-7)?;
        // SAFETY: A is an `n × n` array with leading dimension `lda`.
        let a = unsafe { input(a, a_len) }.ok_or(-4)?;
        let l = load_factor(a, n, lda, uplo);
        // SAFETY: B is an `n × nrhs` array with leading dimension `ldb`, distinct from A.
        let b = unsafe { output(b, b_len) }.ok_or(-6)?;
        let mut x = load(b, n, nrhs, ldb);
        let solved =
            l.solve_lower_triangular_mut(&mut x) && l.tr_solve_lower_triangular_mut(&mut x);
        if !solved {
            x.fill(f64::NAN);
        }
        store(&x, b, ldb);
        Ok(())
    });
    // SAFETY: `info` points to a writable integer (null is ignored).
    unsafe { set_info(info, status) };
}
