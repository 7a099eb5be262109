//! Symmetric eigenvalue problem: `dsyevr_`.

use std::ffi::{c_char, c_int};

use crate::ffi::{
    Uplo, all_finite, dim, guard, input, leading, letter, load_symmetric, output, scalar, set_info,
    size_f64, span, to_c_int,
};

/// Which eigenvalues `dsyevr_` returns.
#[derive(Clone, Copy)]
enum Range {
    /// All of them (`'A'`).
    All,
    /// Those in the half-open interval `(vl, vu]` (`'V'`).
    Values(f64, f64),
    /// The `il`-th through `iu`-th smallest, 1-based (`'I'`).
    Indices(usize, usize),
}

/// Eigenvalues (ascending) and optionally eigenvectors of a real symmetric matrix whose
/// `uplo` triangle is stored in `A`.
///
/// Supported: `jobz` `'N'`/`'V'`; `range` `'A'`, `'V'` (`vl < λ ≤ vu`) and `'I'`
/// (`il..=iu`); `uplo` `'U'`/`'L'`. `abstol` is accepted and ignored (the crate's
/// cyclic Jacobi eigensolver always iterates to machine precision; nalgebra's is not
/// used). `A` is not modified.
/// Eigenvectors are orthonormal and stored as the columns of `Z`; `isuppz` receives each
/// vector's first and last non-zero row (1-based). The eigensolver runs on the full
/// `n × n` matrix even for `range = 'V'`/`'I'`.
///
/// Workspace: `lwork ≥ max(1, 26·n)`, `liwork ≥ max(1, 10·n)` as in LAPACK; if either
/// is `-1` this is a query that only writes those minima to `work[0]` and `iwork[0]`.
///
/// `info`: 0 on success, `-i` for an illegal `i`-th argument, `1` if the input contains
/// NaN/∞ or the iteration did not converge.
///
/// # Safety
/// Reference-LAPACK contract: scalar arguments point to readable values; `a` to an
/// `n × n` array (leading dimension `lda`); `w` to `n` writable values; `z` (when
/// `jobz = 'V'`) to an `ldz × m` array; `isuppz` (when `jobz = 'V'`) to `2·m` integers;
/// `work`/`iwork` to `lwork`/`liwork` (at least 1) elements; `m`, `info` to writable
/// integers. Outputs must not overlap each other or `a`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dsyevr_(
    jobz: *const c_char,
    range: *const c_char,
    uplo: *const c_char,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    vl: *const f64,
    vu: *const f64,
    il: *const c_int,
    iu: *const c_int,
    abstol: *const f64,
    m: *mut c_int,
    w: *mut f64,
    z: *mut f64,
    ldz: *const c_int,
    isuppz: *mut c_int,
    work: *mut f64,
    lwork: *const c_int,
    iwork: *mut c_int,
    liwork: *const c_int,
    info: *mut c_int,
) {
    let status = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (jobz, range, uplo, n, lda, ldz, lwork, liwork) = unsafe {
            (
                scalar(jobz),
                scalar(range),
                scalar(uplo),
                scalar(n),
                scalar(lda),
                scalar(ldz),
                scalar(lwork),
                scalar(liwork),
            )
        };
        let wantz = match letter(jobz) {
            Some(b'N') => false,
            Some(b'V') => true,
            _ => return Err(-1),
        };
        let range_letter = letter(range);
        if !matches!(range_letter, Some(b'A' | b'V' | b'I')) {
            return Err(-2);
        }
        let uplo = Uplo::parse(uplo).ok_or(-3)?;
        let n = dim(n).ok_or(-4)?;
        let lda = leading(lda, n).ok_or(-6)?;
        let range = match range_letter {
            Some(b'V') => {
                // SAFETY: `vl`, `vu` are referenced (readable) when range = 'V'.
                let (vl, vu) = unsafe { (scalar(vl), scalar(vu)) };
                let vl = vl.ok_or(-7)?;
                let vu = vu.ok_or(-8)?;
                if n > 0 && vu <= vl {
                    return Err(-8);
                }
                Range::Values(vl, vu)
            }
            Some(b'I') => {
                // SAFETY: `il`, `iu` are referenced (readable) when range = 'I'.
                let (il, iu) = unsafe { (scalar(il), scalar(iu)) };
                let il = dim(il).filter(|&il| il >= 1 && il <= n.max(1)).ok_or(-9)?;
                let iu = dim(iu)
                    .filter(|&iu| iu >= n.min(il) && iu <= n)
                    .ok_or(-10)?;
                Range::Indices(il, iu)
            }
            _ => Range::All,
        };
        let _ = abstol; // accepted, not needed (see the doc comment)
        let ldz = dim(ldz)
            .filter(|&l| l >= 1 && (!wantz || l >= n))
            .ok_or(-15)?;
        let lwmin = (26 * n).max(1);
        let liwmin = (10 * n).max(1);
        let lwork = lwork.ok_or(-18)?;
        let liwork = liwork.ok_or(-20)?;
        let query = lwork == -1 || liwork == -1;
        if !query && dim(Some(lwork)).is_none_or(|l| l < lwmin) {
            return Err(-18);
        }
        if !query && dim(Some(liwork)).is_none_or(|l| l < liwmin) {
            return Err(-20);
        }
        // SAFETY: `work` has at least one element (lwork = -1 or lwork ≥ 1).
        let work = unsafe { output(work, 1) }.ok_or(-17)?;
        work[0] = size_f64(lwmin);
        // SAFETY: `iwork` has at least one element (liwork = -1 or liwork ≥ 1).
        let iwork = unsafe { output(iwork, 1) }.ok_or(-19)?;
        iwork[0] = to_c_int(liwmin);
        if query {
            return Ok(());
        }
        // SAFETY: `m` points to a writable integer.
        let m = unsafe { output(m, 1) }.ok_or(-12)?;
        m[0] = 0;
        if n == 0 {
            return Ok(());
        }

        let a_len = span(n, n, lda).ok_or(-6)?;
        // SAFETY: A is an `n × n` array with leading dimension `lda` (only read here).
        let a = unsafe { input(a.cast_const(), a_len) }.ok_or(-5)?;
        let sym = load_symmetric(a, n, lda, uplo);
        if !all_finite(&sym) {
            return Err(1);
        }
        let (values, vectors) = crate::jacobi::symmetric_eigen(sym).ok_or(1)?;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
        let selected: Vec<usize> = match range {
            Range::All => order,
            Range::Values(lo, hi) => order
                .into_iter()
                .filter(|&i| values[i] > lo && values[i] <= hi)
                .collect(),
            Range::Indices(il, iu) => order[il - 1..iu].to_vec(),
        };
        let count = selected.len();

        // SAFETY: `w` has room for `n ≥ count` eigenvalues.
        let w = unsafe { output(w, count) }.ok_or(-13)?;
        for (slot, &i) in w.iter_mut().zip(&selected) {
            *slot = values[i];
        }
        if wantz && count > 0 {
            let z_len = span(n, count, ldz).ok_or(-15)?;
            // SAFETY: Z is an `n × count` array with leading dimension `ldz`.
            let z = unsafe { output(z, z_len) }.ok_or(-14)?;
            // SAFETY: ISUPPZ has room for `2·count` integers.
            let isuppz = unsafe { output(isuppz, 2 * count) }.ok_or(-16)?;
            for (col, &i) in selected.iter().enumerate() {
                let v = vectors.column(i);
                for row in 0..n {
                    z[row + col * ldz] = v[row];
                }
                let first = (0..n).find(|&r| v[r] != 0.0).unwrap_or(0);
                let last = (0..n).rev().find(|&r| v[r] != 0.0).unwrap_or(0);
                isuppz[2 * col] = to_c_int(first + 1);
                isuppz[2 * col + 1] = to_c_int(last + 1);
            }
        }
        m[0] = to_c_int(count);
        Ok(())
    });
    // SAFETY: `info` points to a writable integer (null is ignored).
    unsafe { set_info(info, status) };
}
