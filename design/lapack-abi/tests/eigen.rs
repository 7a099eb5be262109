//! `dsyevr_` through its C symbol: eigenpairs `A·v = λ·v`, ascending order,
//! orthonormality, ranges, workspace queries and illegal arguments.

mod common;

use std::ffi::c_int;

use common::{Rng, SENTINEL, ch, dsyevr_, int, max_diff, padded, symmetric, unpad};
use nalgebra::DMatrix;

/// Result of one `dsyevr_` call.
struct Eig {
    info: c_int,
    m: usize,
    w: Vec<f64>,
    z: DMatrix<f64>,
    isuppz: Vec<c_int>,
}

/// Runs the clarabel calling sequence: a workspace query, then the real call with the
/// sizes it returned. `a` holds only the `uplo` triangle (the rest is [`SENTINEL`]).
#[allow(clippy::too_many_arguments)]
fn syevr(
    jobz: u8,
    range: u8,
    uplo: u8,
    a: &DMatrix<f64>,
    lda: usize,
    (vl, vu): (f64, f64),
    (il, iu): (usize, usize),
) -> Eig {
    let n = a.nrows();
    let t = DMatrix::from_fn(n, n, |i, j| {
        let named = if uplo == b'U' { i <= j } else { i >= j };
        if named { a[(i, j)] } else { SENTINEL }
    });
    let mut abuf = padded(&t, lda);
    let before = abuf.clone();
    let (jz, rg, ul) = (ch(jobz), ch(range), ch(uplo));
    let (ni, ldai, ili, iui, abstol) = (int(n), int(lda), int(il), int(iu), -1.0);
    let ldz = n.max(1);
    let ldzi = int(ldz);
    let mut w = vec![SENTINEL; n];
    // clarabel passes a 1-element placeholder Z when no vectors are wanted.
    let mut z = vec![SENTINEL; if jobz == b'V' { ldz * n.max(1) } else { 1 }];
    let mut isuppz = vec![0; 2 * n.max(1)];
    let mut work = vec![0.0; 1];
    let mut iwork = vec![0; 1];
    let (mut m, mut info) = (-7, 99);
    let (mut lwork, mut liwork) = (-1, -1);
    for pass in 0..2 {
        // SAFETY: every buffer is sized for the arguments passed (work/iwork as queried).
        unsafe {
            dsyevr_(
                &jz,
                &rg,
                &ul,
                &ni,
                abuf.as_mut_ptr(),
                &ldai,
                &vl,
                &vu,
                &ili,
                &iui,
                &abstol,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &ldzi,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut info,
            );
        }
        if info != 0 {
            break;
        }
        if pass == 0 {
            // A query computes nothing.
            assert_eq!(m, -7);
            assert!(w.iter().all(|&x| x == SENTINEL));
            assert!(work[0] >= (26 * n).max(1) as f64);
            assert!(iwork[0] >= int((10 * n).max(1)));
            lwork = work[0] as c_int;
            liwork = iwork[0];
            work.resize(lwork as usize, 0.0);
            iwork.resize(liwork as usize, 0);
        }
    }
    let same = abuf
        .iter()
        .zip(&before)
        .all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same, "A is only read");
    let m = usize::try_from(m).unwrap_or(0);
    let z = if jobz == b'V' {
        unpad(&z, n, m, ldz)
    } else {
        DMatrix::zeros(0, 0)
    };
    Eig {
        info,
        m,
        w: w[..m.min(n)].to_vec(),
        z,
        isuppz,
    }
}

#[test]
fn dsyevr_eigenpairs_are_ascending_and_orthonormal() {
    let mut rng = Rng::new(20);
    for case in 0..100 {
        let n = rng.range(1, 9);
        let uplo = [b'U', b'L'][case % 2];
        let lda = n + rng.range(0, 2);
        let a = symmetric(&mut rng, n);
        let e = syevr(b'V', b'A', uplo, &a, lda, (0.0, 0.0), (0, 0));
        assert_eq!(e.info, 0);
        assert_eq!(e.m, n);
        assert!(e.w.windows(2).all(|p| p[0] <= p[1]), "ascending: {:?}", e.w);
        for (col, &lambda) in e.w.iter().enumerate() {
            let v = e.z.column(col);
            assert!(
                (&a * v - v * lambda).norm() < 1e-12,
                "case {case} pair {col}"
            );
            let (first, last) = (e.isuppz[2 * col], e.isuppz[2 * col + 1]);
            assert!(1 <= first && first <= last && last <= int(n));
        }
        let ztz = e.z.transpose() * &e.z;
        assert!(max_diff(&ztz, &DMatrix::identity(n, n)) < 1e-12);
        // Values only: same spectrum, Z untouched.
        let v = syevr(b'N', b'A', uplo, &a, lda, (0.0, 0.0), (0, 0));
        assert_eq!(v.info, 0);
        assert!(v.w.iter().zip(&e.w).all(|(x, y)| (x - y).abs() < 1e-12));
        // Cross-check against nalgebra's SymmetricEigen.
        let mut reference: Vec<f64> = nalgebra::SymmetricEigen::new(a.clone())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        reference.sort_by(f64::total_cmp);
        assert!(
            reference
                .iter()
                .zip(&e.w)
                .all(|(x, y)| (x - y).abs() < 1e-12)
        );
        // Trace check against a direct computation.
        assert!((e.w.iter().sum::<f64>() - a.trace()).abs() < 1e-12);
    }
}

#[test]
fn dsyevr_known_spectrum() {
    // clarabel's eigen unit test matrix: eigenvalues −1, −1, 8, 9.
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            3.0, 2.0, 4.0, 0.0, //
            2.0, 0.0, 2.0, 0.0, //
            4.0, 2.0, 3.0, 0.0, //
            0.0, 0.0, 0.0, 9.0,
        ],
    );
    let e = syevr(b'N', b'A', b'U', &a, 4, (0.0, 0.0), (0, 0));
    assert_eq!(e.info, 0);
    for (x, y) in e.w.iter().zip([-1.0, -1.0, 8.0, 9.0]) {
        assert!((x - y).abs() < 1e-12, "{:?}", e.w);
    }
}

#[test]
fn dsyevr_value_and_index_ranges() {
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![3.0, -2.0, 1.0, 5.0]));
    let e = syevr(b'V', b'V', b'L', &a, 4, (0.0, 3.0), (0, 0));
    assert_eq!((e.info, e.m), (0, 2));
    assert_eq!(e.w, vec![1.0, 3.0]);
    let e = syevr(b'N', b'I', b'U', &a, 4, (0.0, 0.0), (2, 4));
    assert_eq!((e.info, e.m), (0, 3));
    assert_eq!(e.w, vec![1.0, 3.0, 5.0]);
}

#[test]
fn dsyevr_illegal_arguments_report_negative_info() {
    let a = DMatrix::identity(3, 3);
    assert_eq!(syevr(b'X', b'A', b'U', &a, 3, (0.0, 0.0), (0, 0)).info, -1);
    assert_eq!(syevr(b'N', b'X', b'U', &a, 3, (0.0, 0.0), (0, 0)).info, -2);
    assert_eq!(syevr(b'N', b'A', b'X', &a, 3, (0.0, 0.0), (0, 0)).info, -3);
    assert_eq!(syevr(b'N', b'V', b'U', &a, 3, (1.0, 1.0), (0, 0)).info, -8);
    assert_eq!(syevr(b'N', b'I', b'U', &a, 3, (0.0, 0.0), (0, 2)).info, -9);
    assert_eq!(syevr(b'N', b'I', b'U', &a, 3, (0.0, 0.0), (2, 4)).info, -10);

    // Too small a workspace (no query first).
    let mut abuf = vec![1.0, 0.0, 0.0, 1.0];
    let (mut w, mut z, mut isuppz) = (vec![0.0; 2], vec![0.0; 4], vec![0; 4]);
    let (mut work, mut iwork) = (vec![0.0; 52], vec![0; 20]);
    let (jz, rg, ul, n, abstol, zero) = (ch(b'V'), ch(b'A'), ch(b'U'), 2, -1.0, 0.0);
    let (mut m, mut info) = (0, 0);
    for (lwork, liwork, expect) in [(51, 20, -18), (52, 19, -20), (52, 20, 0)] {
        // SAFETY: all buffers are large enough for n = 2.
        unsafe {
            dsyevr_(
                &jz,
                &rg,
                &ul,
                &n,
                abuf.as_mut_ptr(),
                &n,
                &zero,
                &zero,
                &0,
                &0,
                &abstol,
                &mut m,
                w.as_mut_ptr(),
                z.as_mut_ptr(),
                &n,
                isuppz.as_mut_ptr(),
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &liwork,
                &mut info,
            );
        }
        assert_eq!(info, expect);
    }
    assert_eq!(w, vec![1.0, 1.0]);
}

#[test]
fn dsyevr_rejects_nan_without_panicking() {
    let a = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, f64::NAN, 1.0]);
    assert_eq!(syevr(b'V', b'A', b'U', &a, 2, (0.0, 0.0), (0, 0)).info, 1);
}

#[test]
fn dsyevr_badly_scaled_matrix() {
    // The 4×4 matrix of dimforge/nalgebra#1109 (entries spanning 1 to 1.8e6).
    let a = DMatrix::from_row_slice(
        4,
        4,
        &[
            -19884.07, -10.07188, 11.277279, -188560.63, //
            -10.07188, 12.518197, 1.3770627, -102.97504, //
            11.277279, 1.3770627, 14.587362, 113.26099, //
            -188560.63, -102.97504, 113.26099, -1788112.3,
        ],
    );
    for uplo in [b'U', b'L'] {
        let e = syevr(b'V', b'A', uplo, &a, 4, (0.0, 0.0), (0, 0));
        assert_eq!(e.info, 0);
        let lambda = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&e.w));
        let recomposed = &e.z * lambda * e.z.transpose();
        assert!(max_diff(&recomposed, &a) < 1e-14 * a.norm());
        assert!(e.w.windows(2).all(|p| p[0] <= p[1]));
    }
}
