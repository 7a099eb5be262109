//! BLAS level-3 routines: `dgemm_`, `dsyrk_`, `dsyr2k_`.
//!
//! BLAS has no `info` argument: where reference BLAS would call `xerbla` (illegal
//! argument, null or misaligned array) these routines return without writing anything.

use std::ffi::{c_char, c_int};

use nalgebra::DMatrix;

use crate::ffi::{Trans, Uplo, dim, guard, input, leading, load, output, scalar, span};

/// Loads `op(X)` where `X` is stored as `rows × cols` (before `op`) at `data`/`ld`.
fn load_op(data: &[f64], rows: usize, cols: usize, ld: usize, t: Trans) -> DMatrix<f64> {
    let x = load(data, rows, cols, ld);
    match t {
        Trans::No => x,
        Trans::Yes => x.transpose(),
    }
}

/// `c ← alpha·g + beta·c` on the entries of the `rows × cols` array `c` selected by `keep`.
/// `beta = 0` overwrites without reading `c` (so NaN in `c` does not propagate), and
/// `alpha = 0` (signalled by `g = None`) only scales.
fn update(
    c: &mut [f64],
    rows: usize,
    cols: usize,
    ldc: usize,
    alpha: f64,
    g: Option<&DMatrix<f64>>,
    beta: f64,
    keep: impl Fn(usize, usize) -> bool,
) {
    for j in 0..cols {
        for i in 0..rows {
            if !keep(i, j) {
                continue;
            }
            let old = &mut c[i + j * ldc];
            let prod = g.map_or(0.0, |g| alpha * g[(i, j)]);
            *old = if beta == 0.0 {
                prod
            } else {
                prod + beta * *old
            };
        }
    }
}

/// General matrix product `C ← alpha·op(A)·op(B) + beta·C` (`C` is `m × n`,
/// `op(A)` is `m × k`, `op(B)` is `k × n`).
///
/// All `trans` values `'N'`, `'T'`, `'C'` (any case) are supported.
///
/// # Safety
/// Reference-BLAS contract: every scalar argument points to a readable value; `a`, `b`
/// and `c` point to column-major arrays of the sizes implied by the dimensions and
/// leading dimensions, and `c` does not overlap `a` or `b`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dgemm_(
    transa: *const c_char,
    transb: *const c_char,
    m: *const c_int,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    b: *const f64,
    ldb: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    let _ = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (ta, tb, m, n, k, alpha, lda, ldb, beta, ldc) = unsafe {
            (
                scalar(transa),
                scalar(transb),
                scalar(m),
                scalar(n),
                scalar(k),
                scalar(alpha),
                scalar(lda),
                scalar(ldb),
                scalar(beta),
                scalar(ldc),
            )
        };
        let ta = Trans::parse(ta).ok_or(1)?;
        let tb = Trans::parse(tb).ok_or(2)?;
        let m = dim(m).ok_or(3)?;
        let n = dim(n).ok_or(4)?;
        let k = dim(k).ok_or(5)?;
        let alpha = alpha.ok_or(6)?;
        let (a_rows, a_cols) = if ta == Trans::No { (m, k) } else { (k, m) };
        let (b_rows, b_cols) = if tb == Trans::No { (k, n) } else { (n, k) };
        let lda = leading(lda, a_rows).ok_or(8)?;
        let ldb = leading(ldb, b_rows).ok_or(10)?;
        let beta = beta.ok_or(11)?;
        let ldc = leading(ldc, m).ok_or(13)?;
        if m == 0 || n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
            return Ok(());
        }
        let c_len = span(m, n, ldc).ok_or(13)?;
        let product = if alpha != 0.0 && k > 0 {
            let a_len = span(a_rows, a_cols, lda).ok_or(8)?;
            let b_len = span(b_rows, b_cols, ldb).ok_or(10)?;
            // SAFETY: A is an `a_rows × a_cols` array with leading dimension `lda`.
            let a = unsafe { input(a, a_len) }.ok_or(7)?;
            // SAFETY: B is a `b_rows × b_cols` array with leading dimension `ldb`.
            let b = unsafe { input(b, b_len) }.ok_or(9)?;
            Some(load_op(a, a_rows, a_cols, lda, ta) * load_op(b, b_rows, b_cols, ldb, tb))
        } else {
            None
        };
        // SAFETY: C is an `m × n` array with leading dimension `ldc`, not overlapping A, B.
        let c = unsafe { output(c, c_len) }.ok_or(12)?;
        update(c, m, n, ldc, alpha, product.as_ref(), beta, |_, _| true);
        Ok(())
    });
}

/// Symmetric rank-k update of one triangle (diagonal included):
/// `C ← alpha·A·Aᵀ + beta·C` (`trans = 'N'`, `A` is `n × k`) or
/// `C ← alpha·Aᵀ·A + beta·C` (`trans = 'T'`/`'C'`, `A` is `k × n`).
/// The other triangle of `C` is neither read nor written.
///
/// # Safety
/// Reference-BLAS contract, as for [`dgemm_`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dsyrk_(
    uplo: *const c_char,
    trans: *const c_char,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    let _ = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (uplo, trans, n, k, alpha, lda, beta, ldc) = unsafe {
            (
                scalar(uplo),
                scalar(trans),
                scalar(n),
                scalar(k),
                scalar(alpha),
                scalar(lda),
                scalar(beta),
                scalar(ldc),
            )
        };
        let uplo = Uplo::parse(uplo).ok_or(1)?;
        let trans = Trans::parse(trans).ok_or(2)?;
        let n = dim(n).ok_or(3)?;
        let k = dim(k).ok_or(4)?;
        let alpha = alpha.ok_or(5)?;
        let (a_rows, a_cols) = if trans == Trans::No { (n, k) } else { (k, n) };
        let lda = leading(lda, a_rows).ok_or(7)?;
        let beta = beta.ok_or(8)?;
        let ldc = leading(ldc, n).ok_or(10)?;
        if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
            return Ok(());
        }
        let c_len = span(n, n, ldc).ok_or(10)?;
        let gram = if alpha != 0.0 && k > 0 {
            let a_len = span(a_rows, a_cols, lda).ok_or(7)?;
            // SAFETY: A is an `a_rows × a_cols` array with leading dimension `lda`.
            let a = unsafe { input(a, a_len) }.ok_or(6)?;
            let opa = load_op(a, a_rows, a_cols, lda, trans); // n × k
            Some(&opa * opa.transpose())
        } else {
            None
        };
        // SAFETY: C is an `n × n` array with leading dimension `ldc`, not overlapping A.
        let c = unsafe { output(c, c_len) }.ok_or(9)?;
        update(c, n, n, ldc, alpha, gram.as_ref(), beta, |i, j| {
            uplo.contains(i, j)
        });
        Ok(())
    });
}

/// Symmetric rank-2k update of one triangle (diagonal included):
/// `C ← alpha·(A·Bᵀ + B·Aᵀ) + beta·C` (`trans = 'N'`, `A`, `B` are `n × k`) or
/// `C ← alpha·(Aᵀ·B + Bᵀ·A) + beta·C` (`trans = 'T'`/`'C'`, `A`, `B` are `k × n`).
/// The other triangle of `C` is neither read nor written.
///
/// # Safety
/// Reference-BLAS contract, as for [`dgemm_`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dsyr2k_(
    uplo: *const c_char,
    trans: *const c_char,
    n: *const c_int,
    k: *const c_int,
    alpha: *const f64,
    a: *const f64,
    lda: *const c_int,
    b: *const f64,
    ldb: *const c_int,
    beta: *const f64,
    c: *mut f64,
    ldc: *const c_int,
) {
    let _ = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (uplo, trans, n, k, alpha, lda, ldb, beta, ldc) = unsafe {
            (
                scalar(uplo),
                scalar(trans),
                scalar(n),
                scalar(k),
                scalar(alpha),
                scalar(lda),
                scalar(ldb),
                scalar(beta),
                scalar(ldc),
            )
        };
        let uplo = Uplo::parse(uplo).ok_or(1)?;
        let trans = Trans::parse(trans).ok_or(2)?;
        let n = dim(n).ok_or(3)?;
        let k = dim(k).ok_or(4)?;
        let alpha = alpha.ok_or(5)?;
        let (rows, cols) = if trans == Trans::No { (n, k) } else { (k, n) };
        let lda = leading(lda, rows).ok_or(7)?;
        let ldb = leading(ldb, rows).ok_or(9)?;
        let beta = beta.ok_or(10)?;
        let ldc = leading(ldc, n).ok_or(12)?;
        if n == 0 || ((alpha == 0.0 || k == 0) && beta == 1.0) {
            return Ok(());
        }
        let c_len = span(n, n, ldc).ok_or(12)?;
        let sum = if alpha != 0.0 && k > 0 {
            let a_len = span(rows, cols, lda).ok_or(7)?;
            let b_len = span(rows, cols, ldb).ok_or(9)?;
            // SAFETY: A is a `rows × cols` array with leading dimension `lda`.
            let a = unsafe { input(a, a_len) }.ok_or(6)?;
            // SAFETY: B is a `rows × cols` array with leading dimension `ldb`.
            let b = unsafe { input(b, b_len) }.ok_or(8)?;
            let opa = load_op(a, rows, cols, lda, trans); // n × k
            let opb = load_op(b, rows, cols, ldb, trans); // n × k
            let abt = &opa * opb.transpose();
            Some(&abt + abt.transpose())
        } else {
            None
        };
        // SAFETY: C is an `n × n` array with leading dimension `ldc`, not overlapping A, B.
        let c = unsafe { output(c, c_len) }.ok_or(11)?;
        update(c, n, n, ldc, alpha, sum.as_ref(), beta, |i, j| {
            uplo.contains(i, j)
        });
        Ok(())
    });
}
