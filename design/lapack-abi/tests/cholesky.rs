//! `dpotrf_` and `dpotrs_` through their C symbols: L·Lᵀ = A, untouched opposite
//! triangle, solves, failure index and illegal arguments.

mod common;

use std::ffi::c_int;

use common::{
    Rng, SENTINEL, assert_padding_intact, ch, dpotrf_, dpotrs_, int, max_diff, padded, spd, unpad,
};
use nalgebra::DMatrix;

/// Buffer with `a`'s `uplo` triangle (diagonal included) and [`SENTINEL`] elsewhere.
fn triangle_only(a: &DMatrix<f64>, uplo: u8, ld: usize) -> Vec<f64> {
    let n = a.nrows();
    let t = DMatrix::from_fn(n, n, |i, j| {
        let named = if uplo == b'U' { i <= j } else { i >= j };
        if named { a[(i, j)] } else { SENTINEL }
    });
    padded(&t, ld)
}

/// Calls `dpotrf_` and returns `info`.
fn potrf(uplo: u8, n: usize, a: &mut [f64], lda: usize) -> c_int {
    let (u, n, lda, mut info) = (ch(uplo), int(n), int(lda), 99);
    // SAFETY: `a` holds an n×n matrix with leading dimension lda.
    unsafe { dpotrf_(&u, &n, a.as_mut_ptr(), &lda, &mut info) };
    info
}

/// Calls `dpotrs_` and returns `info`.
fn potrs(
    uplo: u8,
    n: usize,
    nrhs: usize,
    a: &[f64],
    lda: usize,
    b: &mut [f64],
    ldb: usize,
) -> c_int {
    let (u, n, nrhs, lda, ldb, mut info) = (ch(uplo), int(n), int(nrhs), int(lda), int(ldb), 99);
    // SAFETY: `a` is n×n (lda), `b` is n×nrhs (ldb).
    unsafe {
        dpotrs_(
            &u,
            &n,
            &nrhs,
            a.as_ptr(),
            &lda,
            b.as_mut_ptr(),
            &ldb,
            &mut info,
        )
    };
    info
}

#[test]
fn dpotrf_factor_reproduces_a_and_leaves_other_triangle() {
    let mut rng = Rng::new(10);
    for case in 0..120 {
        let n = rng.range(1, 9);
        let uplo = [b'L', b'U'][case % 2];
        let lda = n + rng.range(0, 2);
        let a = spd(&mut rng, n);
        let mut buf = triangle_only(&a, uplo, lda);
        assert_eq!(potrf(uplo, n, &mut buf, lda), 0);
        // Other strict triangle and padding untouched.
        for j in 0..n {
            for i in 0..n {
                let named = if uplo == b'U' { i <= j } else { i >= j };
                if !named {
                    assert_eq!(buf[i + j * lda], SENTINEL);
                }
            }
        }
        assert_padding_intact(&buf, n, lda);
        let f = unpad(&buf, n, n, lda);
        let l = if uplo == b'L' {
            f.lower_triangle()
        } else {
            f.upper_triangle().transpose()
        };
        assert!((0..n).all(|i| l[(i, i)] > 0.0));
        assert!(
            max_diff(&(&l * l.transpose()), &a) < 1e-12 * a.norm(),
            "case {case}"
        );
    }
}

#[test]
fn dpotrs_solves_multiple_right_hand_sides() {
    let mut rng = Rng::new(11);
    for case in 0..80 {
        let n = rng.range(1, 8);
        let nrhs = rng.range(1, 4);
        let uplo = [b'L', b'U'][case % 2];
        let (lda, ldb) = (n + rng.range(0, 2), n + rng.range(0, 2));
        let a = spd(&mut rng, n);
        let x = rng.matrix(n, nrhs);
        let b = &a * &x;
        let mut abuf = triangle_only(&a, uplo, lda);
        assert_eq!(potrf(uplo, n, &mut abuf, lda), 0);
        let mut bbuf = padded(&b, ldb);
        assert_eq!(potrs(uplo, n, nrhs, &abuf, lda, &mut bbuf, ldb), 0);
        assert!(
            max_diff(&unpad(&bbuf, n, nrhs, ldb), &x) < 1e-10,
            "case {case}"
        );
        assert_padding_intact(&bbuf, n, ldb);
    }
}

#[test]
fn dpotrf_reports_first_non_positive_minor() {
    // Leading minors of order 1, 2 are positive; order 3 is not.
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            4.0, 2.0, 0.0, 0.0, //
            2.0, 5.0, 0.0, 0.0, //
            0.0, 0.0, -1.0, 0.0, //
            0.0, 0.0, 0.0, 3.0,
        ],
    );
    for uplo in [b'L', b'U'] {
        let mut buf = triangle_only(&a, uplo, 4);
        assert_eq!(potrf(uplo, 4, &mut buf, 4), 3);
    }
    let mut nan = [f64::NAN];
    assert_eq!(potrf(b'L', 1, &mut nan, 1), 1);
}

#[test]
fn cholesky_illegal_arguments_report_negative_info() {
    let mut a = [4.0, 0.0, 0.0, 4.0];
    assert_eq!(potrf(b'X', 2, &mut a, 2), -1);
    assert_eq!(potrf(b'L', 2, &mut a, 1), -4);
    assert_eq!(a, [4.0, 0.0, 0.0, 4.0], "rejected calls must not write");
    let (u, n, lda, mut info) = (ch(b'L'), -1, 1, 0);
    // SAFETY: n = -1 is rejected before A is touched.
    unsafe { dpotrf_(&u, &n, a.as_mut_ptr(), &lda, &mut info) };
    assert_eq!(info, -2);
    // SAFETY: a null A with n = 2 must be reported, not dereferenced.
    unsafe { dpotrf_(&u, &2, std::ptr::null_mut(), &2, &mut info) };
    assert_eq!(info, -3);
    assert_eq!(potrf(b'L', 0, &mut [], 1), 0);

    let mut b = [1.0, 1.0];
    assert_eq!(potrs(b'Q', 2, 1, &a, 2, &mut b, 2), -1);
    assert_eq!(potrs(b'L', 2, 1, &a, 1, &mut b, 2), -5);
    assert_eq!(potrs(b'L', 2, 1, &a, 2, &mut b, 1), -7);
    assert_eq!(b, [1.0, 1.0]);
}
