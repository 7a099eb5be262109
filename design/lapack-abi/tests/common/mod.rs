//! Shared helpers for the `lapack-abi` integration tests: the Fortran symbols declared
//! exactly as `blas-sys`/`lapack-sys` declare them (so every call goes through the C ABI
//! the way clarabel's calls do), a deterministic random source and small matrix helpers.
#![allow(dead_code)]

use std::ffi::{c_char, c_int};

use nalgebra::DMatrix;

// Link the implementation into this test binary.
use lapack_abi as _;

unsafe extern "C" {
    pub fn dgemm_(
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
    );
    pub fn dsyrk_(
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
    );
    pub fn dsyr2k_(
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
    );
    pub fn dpotrf_(
        uplo: *const c_char,
        n: *const c_int,
        a: *mut f64,
        lda: *const c_int,
        info: *mut c_int,
    );
    pub fn dpotrs_(
        uplo: *const c_char,
        n: *const c_int,
        nrhs: *const c_int,
        a: *const f64,
        lda: *const c_int,
        b: *mut f64,
        ldb: *const c_int,
        info: *mut c_int,
    );
    pub fn dsyevr_(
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
    );
    pub fn dgesdd_(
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
    );
    pub fn dgesvd_(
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
    );
}

/// A Fortran `CHARACTER*1` argument, as the `lapack`/`blas` crates build it.
pub fn ch(c: u8) -> c_char {
    c as c_char
}

/// A Fortran integer argument.
pub fn int(v: usize) -> c_int {
    c_int::try_from(v).expect("test dimension fits c_int")
}

/// Value used to fill entries a routine must not write.
pub const SENTINEL: f64 = -12345.678;

/// Deterministic xorshift64* generator (no external dependency needed).
pub struct Rng(u64);

impl Rng {
    /// A generator with a fixed seed.
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Next raw 64-bit value.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[-1, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// Uniform integer in `lo..=hi`.
    pub fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    /// Random `rows × cols` matrix with entries in `[-1, 1)`.
    pub fn matrix(&mut self, rows: usize, cols: usize) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| self.unit())
    }
}

/// A column-major buffer holding `m` with leading dimension `ld ≥ rows`; padding rows
/// hold [`SENTINEL`].
pub fn padded(m: &DMatrix<f64>, ld: usize) -> Vec<f64> {
    let mut buf = vec![SENTINEL; ld * m.ncols().max(1)];
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            buf[i + j * ld] = m[(i, j)];
        }
    }
    buf
}

/// Reads `rows × cols` back from a padded buffer.
pub fn unpad(buf: &[f64], rows: usize, cols: usize, ld: usize) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| buf[i + j * ld])
}

/// Asserts every padding entry (rows `rows..ld`) still holds [`SENTINEL`].
pub fn assert_padding_intact(buf: &[f64], rows: usize, ld: usize) {
    for (idx, &x) in buf.iter().enumerate() {
        if idx % ld >= rows {
            assert_eq!(x, SENTINEL, "padding entry {idx} was written");
        }
    }
}

/// Maximum absolute entry of `a − b`.
pub fn max_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).abs().max()
}

/// A random symmetric positive definite `n × n` matrix.
pub fn spd(rng: &mut Rng, n: usize) -> DMatrix<f64> {
    let b = rng.matrix(n, n);
    &b * b.transpose() + DMatrix::identity(n, n) * (n as f64)
}

/// A random symmetric `n × n` matrix.
pub fn symmetric(rng: &mut Rng, n: usize) -> DMatrix<f64> {
    let b = rng.matrix(n, n);
    (&b + b.transpose()) * 0.5
}
