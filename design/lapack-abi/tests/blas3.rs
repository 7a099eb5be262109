//! `dgemm_`, `dsyrk_`, `dsyr2k_` against naive loops, through their C symbols.

mod common;

use common::{
    Rng, SENTINEL, assert_padding_intact, ch, dgemm_, dsyr2k_, dsyrk_, int, max_diff, padded, unpad,
};
use nalgebra::DMatrix;

/// Naive `op(X)` for a stored matrix.
fn op(x: &DMatrix<f64>, t: u8) -> DMatrix<f64> {
    if t.eq_ignore_ascii_case(&b'N') {
        x.clone()
    } else {
        x.transpose()
    }
}

/// Naive triple loop `x·y`.
fn naive_mul(x: &DMatrix<f64>, y: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = DMatrix::zeros(x.nrows(), y.ncols());
    for i in 0..x.nrows() {
        for j in 0..y.ncols() {
            let mut acc = 0.0;
            for p in 0..x.ncols() {
                acc += x[(i, p)] * y[(p, j)];
            }
            out[(i, j)] = acc;
        }
    }
    out
}

/// Calls `dgemm_` on padded buffers and returns C's buffer.
#[allow(clippy::too_many_arguments)]
fn call_gemm(
    ta: u8,
    tb: u8,
    m: usize,
    n: usize,
    k: usize,
    alpha: f64,
    a: &[f64],
    lda: usize,
    b: &[f64],
    ldb: usize,
    beta: f64,
    c: &mut [f64],
    ldc: usize,
) {
    let (ta, tb) = (ch(ta), ch(tb));
    let (m, n, k, lda, ldb, ldc) = (int(m), int(n), int(k), int(lda), int(ldb), int(ldc));
    // SAFETY: every buffer is sized for the dimensions passed.
    unsafe {
        dgemm_(
            &ta,
            &tb,
            &m,
            &n,
            &k,
            &alpha,
            a.as_ptr(),
            &lda,
            b.as_ptr(),
            &ldb,
            &beta,
            c.as_mut_ptr(),
            &ldc,
        );
    }
}

#[test]
fn dgemm_matches_triple_loop_for_all_transposes_and_paddings() {
    let mut rng = Rng::new(1);
    let letters = [b'N', b'T', b'C', b'n', b't'];
    for case in 0..400 {
        let (m, n, k) = (rng.range(0, 6), rng.range(0, 6), rng.range(0, 6));
        let ta = letters[case % letters.len()];
        let tb = letters[(case / letters.len()) % letters.len()];
        let (ar, ac) = if ta.eq_ignore_ascii_case(&b'N') {
            (m, k)
        } else {
            (k, m)
        };
        let (br, bc) = if tb.eq_ignore_ascii_case(&b'N') {
            (k, n)
        } else {
            (n, k)
        };
        let a = rng.matrix(ar, ac);
        let b = rng.matrix(br, bc);
        let c0 = rng.matrix(m, n);
        let lda = ar.max(1) + rng.range(0, 2);
        let ldb = br.max(1) + rng.range(0, 2);
        let ldc = m.max(1) + rng.range(0, 2);
        let alpha = [1.0, -0.5, 2.0, 0.0][case % 4];
        let beta = [0.0, 1.0, -1.5, 0.25][(case / 4) % 4];
        let (abuf, bbuf) = (padded(&a, lda), padded(&b, ldb));
        let mut cbuf = padded(&c0, ldc);
        call_gemm(
            ta, tb, m, n, k, alpha, &abuf, lda, &bbuf, ldb, beta, &mut cbuf, ldc,
        );
        let expect = naive_mul(&op(&a, ta), &op(&b, tb)) * alpha + &c0 * beta;
        let got = unpad(&cbuf, m, n, ldc);
        assert!(
            max_diff(&got, &expect) < 1e-13,
            "case {case}: {got} vs {expect}"
        );
        assert_padding_intact(&cbuf, m, ldc);
    }
}

#[test]
fn dgemm_beta_zero_does_not_read_c_and_clarabel_layout_works() {
    // clarabel's own unit test data: C = A·B + C with A 2×3, B 3×4.
    let a = [1.0, 4.0, 2.0, 5.0, 3.0, 6.0];
    let b = [
        1.0, 5.0, 9.0, 2.0, 6.0, 10.0, 3.0, 7.0, 11.0, 4.0, 8.0, 12.0,
    ];
    let mut c = [2.0, 7.0, 6.0, 2.0, 0.0, 7.0, 4.0, 2.0];
    call_gemm(b'N', b'N', 2, 4, 3, 1.0, &a, 2, &b, 3, 1.0, &mut c, 2);
    assert_eq!(c, [40.0, 90.0, 50.0, 100.0, 50.0, 120.0, 60.0, 130.0]);
    // Transposed: C (4×2) = Bᵀ·Aᵀ.
    let mut c = [f64::NAN; 8];
    call_gemm(b'T', b'T', 4, 2, 3, 1.0, &b, 3, &a, 2, 0.0, &mut c, 4);
    assert_eq!(c, [38.0, 44.0, 50.0, 56.0, 83.0, 98.0, 113.0, 128.0]);
}

#[test]
fn dgemm_alpha_zero_does_not_touch_a_or_b() {
    let mut c = [1.0, 2.0, 3.0, 4.0];
    let (m, n, k, ld) = (int(2), int(2), int(2), int(2));
    let (t, alpha, beta) = (ch(b'N'), 0.0, 3.0);
    // SAFETY: A and B are null, which is fine because alpha = 0 means they are not
    // referenced; C is a 2×2 buffer.
    unsafe {
        dgemm_(
            &t,
            &t,
            &m,
            &n,
            &k,
            &alpha,
            std::ptr::null(),
            &ld,
            std::ptr::null(),
            &ld,
            &beta,
            c.as_mut_ptr(),
            &ld,
        );
    }
    assert_eq!(c, [3.0, 6.0, 9.0, 12.0]);
}

#[test]
fn dgemm_illegal_arguments_leave_c_untouched() {
    let a = [1.0; 4];
    let b = [1.0; 4];
    for (ta, lda, ldc) in [(b'X', 2, 2), (b'N', 1, 2), (b'N', 2, 1)] {
        let mut c = [SENTINEL; 4];
        call_gemm(ta, b'N', 2, 2, 2, 1.0, &a, lda, &b, 2, 0.0, &mut c, ldc);
        assert_eq!(c, [SENTINEL; 4]);
    }
    // Negative dimension.
    let mut c = [SENTINEL; 4];
    let (t, m, two, one, zero) = (ch(b'N'), -1, 2, 1.0, 0.0);
    // SAFETY: buffers are 2×2; the routine must reject m = -1 before reading them.
    unsafe {
        dgemm_(
            &t,
            &t,
            &m,
            &two,
            &two,
            &one,
            a.as_ptr(),
            &two,
            b.as_ptr(),
            &two,
            &zero,
            c.as_mut_ptr(),
            &two,
        );
    }
    assert_eq!(c, [SENTINEL; 4]);
}

/// Checks one triangle against `expect`, and that the other strict triangle and the
/// padding still hold [`SENTINEL`].
fn check_triangle(cbuf: &[f64], n: usize, ldc: usize, uplo: u8, expect: &DMatrix<f64>) {
    for j in 0..n {
        for i in 0..n {
            let in_named = if uplo.eq_ignore_ascii_case(&b'U') {
                i <= j
            } else {
                i >= j
            };
            let got = cbuf[i + j * ldc];
            if in_named {
                assert!((got - expect[(i, j)]).abs() < 1e-13, "({i},{j}): {got}");
            } else {
                assert_eq!(
                    got, SENTINEL,
                    "({i},{j}) outside the {} triangle",
                    uplo as char
                );
            }
        }
    }
    assert_padding_intact(cbuf, n, ldc);
}

#[test]
fn dsyrk_updates_only_the_named_triangle() {
    let mut rng = Rng::new(2);
    for case in 0..200 {
        let (n, k) = (rng.range(0, 6), rng.range(0, 6));
        let uplo = [b'U', b'L', b'u', b'l'][case % 4];
        let trans = [b'N', b'T', b'C'][(case / 4) % 3];
        let (ar, ac) = if trans == b'N' { (n, k) } else { (k, n) };
        let a = rng.matrix(ar, ac);
        let lda = ar.max(1) + rng.range(0, 2);
        let ldc = n.max(1) + rng.range(0, 2);
        let (alpha, beta) = ([1.0, 2.0, -0.5][case % 3], [0.0, 1.0, 0.5][(case / 3) % 3]);
        // C starts symmetric-in-one-triangle: named triangle random, the rest sentinel.
        let c0 = DMatrix::from_fn(n, n, |i, j| {
            let named = if uplo.eq_ignore_ascii_case(&b'U') {
                i <= j
            } else {
                i >= j
            };
            if named { rng.unit() } else { SENTINEL }
        });
        let abuf = padded(&a, lda);
        let mut cbuf = padded(&c0, ldc);
        let (u, t, ni, ki, ldai, ldci) = (ch(uplo), ch(trans), int(n), int(k), int(lda), int(ldc));
        // SAFETY: buffers are sized for the dimensions passed.
        unsafe {
            dsyrk_(
                &u,
                &t,
                &ni,
                &ki,
                &alpha,
                abuf.as_ptr(),
                &ldai,
                &beta,
                cbuf.as_mut_ptr(),
                &ldci,
            );
        }
        let opa = op(&a, trans.to_ascii_uppercase()); // n × k
        let expect = naive_mul(&opa, &opa.transpose()) * alpha + &c0 * beta;
        check_triangle(&cbuf, n, ldc, uplo, &expect);
    }
}

#[test]
fn dsyr2k_updates_only_the_named_triangle() {
    let mut rng = Rng::new(3);
    for case in 0..200 {
        let (n, k) = (rng.range(0, 6), rng.range(0, 6));
        let uplo = [b'U', b'L'][case % 2];
        let trans = [b'N', b'T', b't'][(case / 2) % 3];
        let (r, c) = if trans == b'N' { (n, k) } else { (k, n) };
        let a = rng.matrix(r, c);
        let b = rng.matrix(r, c);
        let lda = r.max(1) + rng.range(0, 2);
        let ldb = r.max(1) + rng.range(0, 2);
        let ldc = n.max(1) + rng.range(0, 2);
        let (alpha, beta) = ([2.0, 1.0, -1.0][case % 3], [1.0, 0.0, 3.0][(case / 3) % 3]);
        let c0 = DMatrix::from_fn(n, n, |i, j| {
            let named = if uplo == b'U' { i <= j } else { i >= j };
            if named { rng.unit() } else { SENTINEL }
        });
        let (abuf, bbuf) = (padded(&a, lda), padded(&b, ldb));
        let mut cbuf = padded(&c0, ldc);
        let (u, t, ni, ki) = (ch(uplo), ch(trans), int(n), int(k));
        let (ldai, ldbi, ldci) = (int(lda), int(ldb), int(ldc));
        // SAFETY: buffers are sized for the dimensions passed.
        unsafe {
            dsyr2k_(
                &u,
                &t,
                &ni,
                &ki,
                &alpha,
                abuf.as_ptr(),
                &ldai,
                bbuf.as_ptr(),
                &ldbi,
                &beta,
                cbuf.as_mut_ptr(),
                &ldci,
            );
        }
        let (opa, opb) = (
            op(&a, trans.to_ascii_uppercase()),
            op(&b, trans.to_ascii_uppercase()),
        );
        let sum = naive_mul(&opa, &opb.transpose()) + naive_mul(&opb, &opa.transpose());
        let expect = sum * alpha + &c0 * beta;
        check_triangle(&cbuf, n, ldc, uplo, &expect);
    }
}

#[test]
fn dsyr2k_clarabel_unit_case() {
    // clarabel's syr2k unit test: C = 2(ABᵀ + BAᵀ) + I, upper triangle only.
    let a = [1.0, -4.0, 2.0, -5.0, 3.0, 6.0]; // 3×2 column-major
    let b = [4.0, 2.0, -3.0, 5.0, -2.0, -2.0];
    let mut c = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let (u, t, n, k, alpha, beta) = (ch(b'U'), ch(b'N'), 3, 2, 2.0, 1.0);
    // SAFETY: buffers are 3×2, 3×2 and 3×3 with leading dimension 3.
    unsafe {
        dsyr2k_(
            &u,
            &t,
            &n,
            &k,
            &alpha,
            a.as_ptr(),
            &n,
            b.as_ptr(),
            &n,
            &beta,
            c.as_mut_ptr(),
            &n,
        );
    }
    assert_eq!(c, [-83.0, 0.0, 0.0, 22.0, -55.0, 0.0, 90.0, -4.0, -71.0]);
}
