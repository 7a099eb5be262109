//! `dgesdd_` and `dgesvd_` through their C symbols: singular values against nalgebra,
//! `U·Σ·Vᵀ = A`, orthonormal factors, workspace queries and illegal arguments.

mod common;

use std::ffi::c_int;

use common::{Rng, SENTINEL, ch, dgesdd_, dgesvd_, int, max_diff, padded, unpad};
use nalgebra::DMatrix;

/// Which driver to call.
#[derive(Clone, Copy, Debug)]
enum Driver {
    Gesdd,
    Gesvd,
}

/// Output of one economy SVD call.
struct Out {
    info: c_int,
    s: Vec<f64>,
    u: DMatrix<f64>,
    vt: DMatrix<f64>,
}

/// clarabel's calling sequence: query (lwork = −1), resize, compute.
fn svd(driver: Driver, job: u8, a: &DMatrix<f64>, lda: usize, ldu: usize, ldvt: usize) -> Out {
    let (m, n) = a.shape();
    let mn = m.min(n);
    let mut abuf = padded(a, lda);
    let before = abuf.clone();
    let mut s = vec![SENTINEL; mn.max(1)];
    let mut u = vec![SENTINEL; ldu * mn.max(1)];
    let mut vt = vec![SENTINEL; ldvt * n.max(1)];
    let mut work = vec![1.0];
    let mut iwork = vec![0; 8 * mn.max(1)];
    let (jb, mi, ni, ldai, ldui, ldvti) = (ch(job), int(m), int(n), int(lda), int(ldu), int(ldvt));
    let mut lwork: c_int = -1;
    let mut info = 99;
    for pass in 0..2 {
        // SAFETY: buffers are sized for the dimensions passed; work as queried.
        unsafe {
            match driver {
                Driver::Gesdd => dgesdd_(
                    &jb,
                    &mi,
                    &ni,
                    abuf.as_mut_ptr(),
                    &ldai,
                    s.as_mut_ptr(),
                    u.as_mut_ptr(),
                    &ldui,
                    vt.as_mut_ptr(),
                    &ldvti,
                    work.as_mut_ptr(),
                    &lwork,
                    iwork.as_mut_ptr(),
                    &mut info,
                ),
                Driver::Gesvd => dgesvd_(
                    &jb,
                    &jb,
                    &mi,
                    &ni,
                    abuf.as_mut_ptr(),
                    &ldai,
                    s.as_mut_ptr(),
                    u.as_mut_ptr(),
                    &ldui,
                    vt.as_mut_ptr(),
                    &ldvti,
                    work.as_mut_ptr(),
                    &lwork,
                    &mut info,
                ),
            }
        }
        if info != 0 {
            break;
        }
        if pass == 0 {
            assert!(s.iter().all(|&x| x == SENTINEL), "a query computes nothing");
            assert!(work[0] >= 1.0);
            lwork = work[0] as c_int;
            work.resize(lwork as usize, 0.0);
        }
    }
    let same = abuf
        .iter()
        .zip(&before)
        .all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same, "A is only read");
    let vectors = info == 0 && job == b'S';
    Out {
        info,
        s: s[..mn].to_vec(),
        u: if vectors {
            unpad(&u, m, mn, ldu)
        } else {
            DMatrix::zeros(0, 0)
        },
        vt: if vectors {
            unpad(&vt, mn, n, ldvt)
        } else {
            DMatrix::zeros(0, 0)
        },
    }
}

#[test]
fn economy_svd_reconstructs_a() {
    let mut rng = Rng::new(30);
    for case in 0..160 {
        let driver = [Driver::Gesdd, Driver::Gesvd][case % 2];
        let (m, n) = (rng.range(1, 8), rng.range(1, 8));
        let mn = m.min(n);
        let (lda, ldu, ldvt) = (
            m + rng.range(0, 2),
            m + rng.range(0, 2),
            mn + rng.range(0, 2),
        );
        let mut a = rng.matrix(m, n);
        if case % 5 == 0 && n > 1 {
            // Rank-deficient: duplicate a column.
            let c0 = a.column(0).into_owned();
            a.set_column(n - 1, &c0);
        }
        let out = svd(driver, b'S', &a, lda, ldu, ldvt);
        assert_eq!(out.info, 0, "{driver:?} case {case}");
        assert!(
            out.s.windows(2).all(|p| p[0] >= p[1]),
            "descending: {:?}",
            out.s
        );
        assert!(out.s.iter().all(|&x| x >= 0.0));
        // Σσ² = ‖A‖²_F holds for every exact SVD.
        let sum_sq: f64 = out.s.iter().map(|x| x * x).sum();
        assert!(
            (sum_sq - a.norm_squared()).abs() < 1e-12,
            "{driver:?} case {case}"
        );
        // Cross-check against nalgebra where nalgebra's own result is self-consistent
        // (nalgebra 0.35's SVD is sometimes wrong, dimforge/nalgebra#1172).
        let reference = nalgebra::SVD::new(a.clone(), true, true);
        let recomposed = reference
            .clone()
            .recompose()
            .expect("u and v_t were computed");
        if max_diff(&recomposed, &a) < 1e-12 {
            for (x, y) in out.s.iter().zip(reference.singular_values.iter()) {
                assert!((x - y).abs() < 1e-12, "{driver:?} case {case}: {:?}", out.s);
            }
        }
        let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&out.s));
        assert!(
            max_diff(&(&out.u * sigma * &out.vt), &a) < 1e-12,
            "{driver:?} case {case}"
        );
        assert!(max_diff(&(out.u.transpose() * &out.u), &DMatrix::identity(mn, mn)) < 1e-12);
        assert!(max_diff(&(&out.vt * out.vt.transpose()), &DMatrix::identity(mn, mn)) < 1e-12);
    }
}

#[test]
fn values_only_job() {
    let a = DMatrix::from_row_slice(2, 3, &[3.0, 0.0, 0.0, 0.0, 0.0, -4.0]);
    for driver in [Driver::Gesdd, Driver::Gesvd] {
        let out = svd(driver, b'N', &a, 2, 1, 1);
        assert_eq!(out.info, 0);
        assert_eq!(out.s, vec![4.0, 3.0]);
    }
}

#[test]
fn svd_illegal_and_unsupported_arguments() {
    let a = DMatrix::identity(3, 3);
    // Full ('A') and overwrite ('O') jobs are not supported: info = −1.
    for job in [b'A', b'O', b'X'] {
        assert_eq!(svd(Driver::Gesdd, job, &a, 3, 3, 3).info, -1);
        assert_eq!(svd(Driver::Gesvd, job, &a, 3, 3, 3).info, -1);
    }
    assert_eq!(svd(Driver::Gesdd, b'S', &a, 3, 2, 3).info, -8);
    assert_eq!(svd(Driver::Gesdd, b'S', &a, 3, 3, 2).info, -10);
    assert_eq!(svd(Driver::Gesvd, b'S', &a, 3, 2, 3).info, -9);
    assert_eq!(svd(Driver::Gesvd, b'S', &a, 3, 3, 2).info, -11);
    let nan = DMatrix::from_element(2, 2, f64::NAN);
    assert_eq!(svd(Driver::Gesdd, b'S', &nan, 2, 2, 2).info, 1);

    // lda < m and lwork = 0.
    let mut abuf = vec![1.0; 9];
    let (mut s, mut u, mut vt, mut work) =
        (vec![0.0; 3], vec![0.0; 9], vec![0.0; 9], vec![0.0; 100]);
    let mut iwork = vec![0; 24];
    let (jb, three, two, mut info) = (ch(b'S'), 3, 2, 0);
    for (lda, lwork, expect) in [(two, 100, -5), (three, 0, -12)] {
        // SAFETY: buffers hold a 3×3 problem.
        unsafe {
            dgesdd_(
                &jb,
                &three,
                &three,
                abuf.as_mut_ptr(),
                &lda,
                s.as_mut_ptr(),
                u.as_mut_ptr(),
                &three,
                vt.as_mut_ptr(),
                &three,
                work.as_mut_ptr(),
                &lwork,
                iwork.as_mut_ptr(),
                &mut info,
            );
        }
        assert_eq!(info, expect);
    }
    for (lda, lwork, expect) in [(two, 100, -6), (three, 0, -13)] {
        // SAFETY: buffers hold a 3×3 problem.
        unsafe {
            dgesvd_(
                &jb,
                &jb,
                &three,
                &three,
                abuf.as_mut_ptr(),
                &lda,
                s.as_mut_ptr(),
                u.as_mut_ptr(),
                &three,
                vt.as_mut_ptr(),
                &three,
                work.as_mut_ptr(),
                &lwork,
                &mut info,
            );
        }
        assert_eq!(info, expect);
    }
    assert_eq!(s, vec![0.0; 3], "rejected calls must not write");
}

#[test]
fn matrices_that_nalgebra_0_35_gets_wrong() {
    // All-ones 3×5 = 1·1ᵀ: σ = (√15, 0, 0). nalgebra's SVD(true, true) returns 4.54.
    let ones = DMatrix::from_element(3, 5, 1.0);
    // [[1,2,2],[2,-1,-1],[2,1,-1]]: Σσ² = ‖A‖²_F = 21.
    let int = DMatrix::from_row_slice(3, 3, &[1.0, 2.0, 2.0, 2.0, -1.0, -1.0, 2.0, 1.0, -1.0]);
    for driver in [Driver::Gesdd, Driver::Gesvd] {
        let out = svd(driver, b'S', &ones, 3, 3, 3);
        assert_eq!(out.info, 0);
        assert!((out.s[0] - 15f64.sqrt()).abs() < 1e-14, "{:?}", out.s);
        assert!(out.s[1].abs() < 1e-14 && out.s[2].abs() < 1e-14);
        let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&out.s));
        assert!(max_diff(&(&out.u * sigma * &out.vt), &ones) < 1e-14);
        assert!(max_diff(&(out.u.transpose() * &out.u), &DMatrix::identity(3, 3)) < 1e-14);

        let out = svd(driver, b'S', &int, 3, 3, 3);
        assert_eq!(out.info, 0);
        let sum_sq: f64 = out.s.iter().map(|x| x * x).sum();
        assert!((sum_sq - 21.0).abs() < 1e-12);
        let sigma = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&out.s));
        assert!(max_diff(&(&out.u * sigma * &out.vt), &int) < 1e-14);
    }
}
