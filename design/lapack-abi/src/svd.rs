//! Singular value decomposition: `dgesdd_`, `dgesvd_`.
//!
//! Both are computed by the crate's one-sided Jacobi SVD (not nalgebra's `SVD`, which
//! returns wrong singular values for some inputs in 0.35, dimforge/nalgebra#1172) and
//! share one core; they differ only in their argument lists. Supported jobs: economy size (`'S'`: the first
//! `min(m, n)` columns of `U` / rows of `Vᵀ`) and none (`'N'`); the full (`'A'`) and
//! overwrite (`'O'`) variants are rejected with `info < 0`. Singular values come out in
//! descending order. `A` is not modified (LAPACK merely allows destroying it).
//!
//! Workspace: a query (`lwork = -1`) writes LAPACK's documented minimum `lwork` to
//! `work[0]`; any `lwork ≥ 1` is then accepted, since no workspace is used (LAPACK's own
//! path-dependent minima can be smaller than the documented ones).

use std::ffi::{c_char, c_int};

use crate::ffi::{
    all_finite, dim, guard, input, leading, letter, load, output, scalar, set_info, size_f64, span,
};

/// Which singular vectors a job letter requests.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Job {
    /// Economy-size vectors (`'S'`).
    Some,
    /// No vectors (`'N'`).
    None,
}

impl Job {
    /// Decodes `'S'` or `'N'` (any case); `'A'`, `'O'` and anything else are rejected.
    fn parse(c: Option<c_char>) -> Option<Self> {
        match letter(c)? {
            b'S' => Some(Self::Some),
            b'N' => Some(Self::None),
            _ => None,
        }
    }
}

/// Validated arguments of one SVD call (positions are the routine's own, for `info`).
struct SvdCall {
    m: usize,
    n: usize,
    lda: usize,
    ldu: usize,
    ldvt: usize,
    job_u: Job,
    job_vt: Job,
    lwork: c_int,
    /// The documented minimum workspace, reported by a query.
    lwork_doc: usize,
    /// Argument positions: a, s, u, vt, work.
    pos: [c_int; 5],
}

/// Runs the decomposition described by `call` on the raw buffers.
///
/// # Safety
/// `a` must point to an `m × n` array (leading dimension `lda`); `s` to `min(m, n)`
/// writable values; `u` (when `job_u` is `'S'`) to an `ldu × min(m, n)` array; `vt`
/// (when `job_vt` is `'S'`) to an `ldvt × n` array; `work` to at least one element.
/// Outputs must not overlap each other or `a`.
unsafe fn run(
    call: &SvdCall,
    a: *const f64,
    s: *mut f64,
    u: *mut f64,
    vt: *mut f64,
    work: *mut f64,
) -> Result<(), c_int> {
    let [pa, ps, pu, pvt, pwork] = call.pos;
    let query = call.lwork == -1;
    if !query && call.lwork < 1 {
        return Err(-pwork - 1);
    }
    // SAFETY: `work` has at least one element (lwork = -1 or lwork ≥ 1).
    let work = unsafe { output(work, 1) }.ok_or(-pwork)?;
    work[0] = size_f64(call.lwork_doc);
    let (m, n) = (call.m, call.n);
    if query || m == 0 || n == 0 {
        return Ok(());
    }
    let mn = m.min(n);
    let a_len = span(m, n, call.lda).ok_or(-pa - 1)?;
    // SAFETY: A is an `m × n` array with leading dimension `lda` (only read here).
    let a = unsafe { input(a, a_len) }.ok_or(-pa)?;
    let mat = load(a, m, n, call.lda);
    if !all_finite(&mat) {
        return Err(1);
    }
    let (sigma, uu, v_t) = crate::jacobi::svd(&mat).ok_or(1)?;
    // SAFETY: S has room for `min(m, n)` values.
    let s = unsafe { output(s, mn) }.ok_or(-ps)?;
    s.copy_from_slice(&sigma);
    if call.job_u == Job::Some {
        let len = span(m, mn, call.ldu).ok_or(-pu - 1)?;
        // SAFETY: U is an `m × min(m, n)` array with leading dimension `ldu`.
        let u = unsafe { output(u, len) }.ok_or(-pu)?;
        crate::ffi::store(&uu, u, call.ldu);
    }
    if call.job_vt == Job::Some {
        let len = span(mn, n, call.ldvt).ok_or(-pvt - 1)?;
        // SAFETY: VT is a `min(m, n) × n` array with leading dimension `ldvt`.
        let vt = unsafe { output(vt, len) }.ok_or(-pvt)?;
        crate::ffi::store(&v_t, vt, call.ldvt);
    }
    Ok(())
}

/// Singular value decomposition `A = U·Σ·Vᵀ` (LAPACK's divide-and-conquer driver
/// interface), for `jobz = 'S'` (economy `U` and `Vᵀ`) or `'N'` (values only).
///
/// `iwork` (LAPACK: `8·min(m, n)` integers) is not used. `info`: 0 on success, `-i` for
/// an illegal or unsupported `i`-th argument, `1` on NaN/∞ input or non-convergence.
///
/// # Safety
/// Reference-LAPACK contract: scalar arguments point to readable values, `a` to an
/// `m × n` array (leading dimension `lda`), `s` to `min(m, n)` values, `u`/`vt` (for
/// `'S'`) to `ldu × min(m, n)` / `ldvt × n` arrays, `work` to `max(1, lwork)` values,
/// `info` to a writable integer; outputs do not overlap.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dgesdd_(
    jobz: *const c_char,
    m: *const c_int,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    s: *mut f64,
    u: *mut f64,
    ldu: *const c_int,
    vt: *mut f64,
    ldvt: *const c_int,
    work: *mut f64,
    lwork: *const c_int,
    iwork: *mut c_int,
    info: *mut c_int,
) {
    let _ = iwork; // not needed
    let status = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (jobz, m, n, lda, ldu, ldvt, lwork) = unsafe {
            (
                scalar(jobz),
                scalar(m),
                scalar(n),
                scalar(lda),
                scalar(ldu),
                scalar(ldvt),
                scalar(lwork),
            )
        };
        let job = Job::parse(jobz).ok_or(-1)?;
        let m = dim(m).ok_or(-2)?;
        let n = dim(n).ok_or(-3)?;
        let lda = leading(lda, m).ok_or(-5)?;
        let mn = m.min(n);
        let vec_rows = |j: Job, rows: usize| if j == Job::Some { rows } else { 0 };
        let ldu = leading(ldu, vec_rows(job, m)).ok_or(-8)?;
        let ldvt = leading(ldvt, vec_rows(job, mn)).ok_or(-10)?;
        let lwork = lwork.ok_or(-12)?;
        let mx = m.max(n);
        let lwork_doc = if mn == 0 {
            1
        } else if job == Job::None {
            3 * mn + mx.max(7 * mn)
        } else {
            4 * mn * mn + 7 * mn
        };
        let call = SvdCall {
            m,
            n,
            lda,
            ldu,
            ldvt,
            job_u: job,
            job_vt: job,
            lwork,
            lwork_doc,
            pos: [4, 6, 7, 9, 11],
        };
        // SAFETY: the buffers are the caller's, sized as documented above.
        unsafe { run(&call, a.cast_const(), s, u, vt, work) }
    });
    // SAFETY: `info` points to a writable integer (null is ignored).
    unsafe { set_info(info, status) };
}

/// Singular value decomposition `A = U·Σ·Vᵀ` (LAPACK's QR-iteration driver interface),
/// with `jobu`, `jobvt` each `'S'` (economy vectors) or `'N'` (none).
///
/// `info`: 0 on success, `-i` for an illegal or unsupported `i`-th argument, `1` on
/// NaN/∞ input or non-convergence.
///
/// # Safety
/// As for [`dgesdd_`].
#[unsafe(no_mangle)]
pub unsafe extern "C" fn dgesvd_(
    jobu: *const c_char,
    jobvt: *const c_char,
    m: *const c_int,
    n: *const c_int,
    a: *mut f64,
    lda: *const c_int,
    s: *mut f64,
    u: *mut f64,
    ldu: *const c_int,
    vt: *mut f64,
    ldvt: *const c_int,
    work: *mut f64,
    lwork: *const c_int,
    info: *mut c_int,
) {
    let status = guard(|| {
        // SAFETY: Fortran ABI: each scalar argument points to one readable value
        // (null and misaligned pointers are rejected by `scalar`).
        let (jobu, jobvt, m, n, lda, ldu, ldvt, lwork) = unsafe {
            (
                scalar(jobu),
                scalar(jobvt),
                scalar(m),
                scalar(n),
                scalar(lda),
                scalar(ldu),
                scalar(ldvt),
                scalar(lwork),
            )
        };
        let job_u = Job::parse(jobu).ok_or(-1)?;
        let job_vt = Job::parse(jobvt).ok_or(-2)?;
        let m = dim(m).ok_or(-3)?;
        let n = dim(n).ok_or(-4)?;
        let lda = leading(lda, m).ok_or(-6)?;
        let mn = m.min(n);
        let vec_rows = |j: Job, rows: usize| if j == Job::Some { rows } else { 0 };
        let ldu = leading(ldu, vec_rows(job_u, m)).ok_or(-9)?;
        let ldvt = leading(ldvt, vec_rows(job_vt, mn)).ok_or(-11)?;
        let lwork = lwork.ok_or(-13)?;
        let lwork_doc = (3 * mn + m.max(n)).max(5 * mn).max(1);
        let call = SvdCall {
            m,
            n,
            lda,
            ldu,
            ldvt,
            job_u,
            job_vt,
            lwork,
            lwork_doc,
            pos: [5, 7, 8, 10, 12],
        };
        // SAFETY: the buffers are the caller's, sized as documented above.
        unsafe { run(&call, a.cast_const(), s, u, vt, work) }
    });
    // SAFETY: `info` points to a writable integer (null is ignored).
    unsafe { set_info(info, status) };
}
