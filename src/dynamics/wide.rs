//! Hot loops compiled twice: once for the baseline x86-64 instruction set (SSE2), once with
//! AVX2, picked at run time by what the CPU reports (detected once, then a cached flag).
//!
//! The AVX2 copy does the same IEEE-754 operations in the same order: Rust never contracts
//! `a * b + c` into a fused multiply-add on its own, and the wider registers only change
//! which instructions carry the operations (three-operand forms, no register copies). Both
//! copies therefore give the same bits, which the tree's unit tests check function by
//! function and `tests/allocation/simd_copies.rs` checks on whole runs; other architectures build the
//! baseline copy alone. `COBOT_TRACK_NO_AVX2` set to anything but empty or `0` (read once)
//! makes an x86-64 CPU with AVX2 run the baseline copies too.
//!
//! The body of a [`multiversion!`] function names its vector type `L` (a [`Lanes`]): the
//! baseline copy is compiled with `L = `[`Scalar`] (four `f64`s, which the compiler
//! vectorises as it can), the AVX2 copy with `L = `[`Avx2`] (one 256-bit register, each
//! operation one instruction). Both do, lane by lane, the same IEEE additions, subtractions
//! and multiplications; the shuffles only move values.

/// Whether the AVX2 copies run: the CPU has AVX2 and `COBOT_TRACK_NO_AVX2` is unset, empty
/// or `0`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub(crate) fn avx2() -> bool {
    use std::sync::atomic::{AtomicU8, Ordering};
    // 0: not yet known, 1: baseline, 2: AVX2.
    static CHOICE: AtomicU8 = AtomicU8::new(0);
    match CHOICE.load(Ordering::Relaxed) {
        0 => {
            let off =
                std::env::var_os("COBOT_TRACK_NO_AVX2").is_some_and(|v| !v.is_empty() && v != "0");
            let wide = !off && std::is_x86_feature_detected!("avx2");
            CHOICE.store(if wide { 2 } else { 1 }, Ordering::Relaxed);
            wide
        }
        c => c == 2,
    }
}

/// Defines `fn $name(args) -> ret` that runs `body` compiled with AVX2 (and `L = Avx2`) when
/// the CPU has it, and `fn $baseline(args) -> ret`, the same body for the baseline
/// instruction set with `L = Scalar` (the fallback, and the reference the tests compare the
/// AVX2 copy with).
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident / $baseline:ident ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?
        $body:block
    ) => {
        $(#[$meta])*
        #[inline(always)]
        $vis fn $baseline($($arg: $ty),*) $(-> $ret)? {
            #[allow(dead_code)]
            type L = $crate::dynamics::wide::Scalar;
            $body
        }

        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn wide($($arg: $ty),*) $(-> $ret)? {
                    #[allow(dead_code)]
                    type L = $crate::dynamics::wide::Avx2;
                    $body
                }
                if $crate::dynamics::wide::avx2() {
                    // SAFETY: the CPU has reported AVX2, the only feature `wide` enables.
                    return unsafe { wide($($arg),*) };
                }
            }
            $baseline($($arg),*)
        }
    };
}

pub(crate) use multiversion;

/// A 3-vector in four `f64` lanes whose fourth lane is zero, as the per-step recursions of
/// the tree use it (`crate::dynamics::tree`). Every arithmetic operation is lane-wise.
pub(crate) trait Lanes: Copy {
    /// From memory.
    fn ld(v: &[f64; 4]) -> Self;
    /// To memory.
    fn st(self) -> [f64; 4];
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    fn zero() -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn mul(self, o: Self) -> Self;
    /// `(y, z, x, w)` of `(x, y, z, w)`.
    fn yzx(self) -> Self;
    /// Lane 0, 1 or 2 in every lane.
    fn lane0(self) -> Self;
    fn lane1(self) -> Self;
    fn lane2(self) -> Self;
    /// `v[k]` in every lane, read from memory.
    fn bmem(v: &[f64; 4], k: usize) -> Self;
    /// `a0 b0 + a1 b1 + a2 b2`, summed left to right.
    fn dot(self, o: Self) -> f64;
    /// The rows of the 3 x 3 matrix with columns `c` (fourth lanes zero).
    fn transpose(c: [Self; 3]) -> [Self; 3];
}

/// [`Lanes`] as four `f64`s: the baseline copy's.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scalar([f64; 4]);

impl Lanes for Scalar {
    #[inline(always)]
    fn ld(v: &[f64; 4]) -> Self {
        Scalar(*v)
    }
    #[inline(always)]
    fn st(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Scalar([x; 4])
    }
    #[inline(always)]
    fn zero() -> Self {
        Scalar([0.0; 4])
    }
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Scalar([a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]])
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Scalar([a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]])
    }
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self.0, o.0);
        Scalar([a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]])
    }
    #[inline(always)]
    fn yzx(self) -> Self {
        let a = self.0;
        Scalar([a[1], a[2], a[0], a[3]])
    }
    #[inline(always)]
    fn lane0(self) -> Self {
        Scalar([self.0[0]; 4])
    }
    #[inline(always)]
    fn lane1(self) -> Self {
        Scalar([self.0[1]; 4])
    }
    #[inline(always)]
    fn lane2(self) -> Self {
        Scalar([self.0[2]; 4])
    }
    #[inline(always)]
    fn bmem(v: &[f64; 4], k: usize) -> Self {
        Scalar([v[k]; 4])
    }
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        let (a, b) = (self.0, o.0);
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    #[inline(always)]
    fn transpose(c: [Self; 3]) -> [Self; 3] {
        let row = |i: usize| Scalar([c[0].0[i], c[1].0[i], c[2].0[i], 0.0]);
        [row(0), row(1), row(2)]
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx2_lanes::Avx2;

#[cfg(target_arch = "x86_64")]
mod avx2_lanes {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// [`Lanes`] in one 256-bit register: the AVX2 copy's. Only [`multiversion!`]'s AVX2
    /// copies name it, and they run only after the CPU reported AVX2: that is the safety
    /// argument of every `unsafe` block below (each wraps an AVX or AVX2 intrinsic and
    /// nothing else).
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Avx2(__m256d);

    impl Lanes for Avx2 {
        #[inline(always)]
        fn ld(v: &[f64; 4]) -> Self {
            // SAFETY: see the type; `v` is four readable f64s.
            unsafe { Avx2(_mm256_loadu_pd(v.as_ptr())) }
        }
        #[inline(always)]
        fn st(self) -> [f64; 4] {
            let mut out = [0.0; 4];
            // SAFETY: see the type; `out` is four writable f64s.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
        #[inline(always)]
        fn splat(x: f64) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_set1_pd(x)) }
        }
        #[inline(always)]
        fn zero() -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_setzero_pd()) }
        }
        #[inline(always)]
        fn add(self, o: Self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_add_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn sub(self, o: Self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_sub_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn mul(self, o: Self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_mul_pd(self.0, o.0)) }
        }
        #[inline(always)]
        fn yzx(self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_permute4x64_pd::<0b11_00_10_01>(self.0)) }
        }
        #[inline(always)]
        fn lane0(self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_permute4x64_pd::<0b00_00_00_00>(self.0)) }
        }
        #[inline(always)]
        fn lane1(self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_permute4x64_pd::<0b01_01_01_01>(self.0)) }
        }
        #[inline(always)]
        fn lane2(self) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_permute4x64_pd::<0b10_10_10_10>(self.0)) }
        }
        #[inline(always)]
        fn bmem(v: &[f64; 4], k: usize) -> Self {
            // SAFETY: see the type.
            unsafe { Avx2(_mm256_broadcast_sd(&v[k])) }
        }
        #[inline(always)]
        fn dot(self, o: Self) -> f64 {
            // SAFETY: see the type.
            unsafe {
                let p = _mm256_mul_pd(self.0, o.0);
                let lo = _mm256_castpd256_pd128(p);
                let p01 = _mm_add_sd(lo, _mm_unpackhi_pd(lo, lo));
                _mm_cvtsd_f64(_mm_add_sd(p01, _mm256_extractf128_pd::<1>(p)))
            }
        }
        #[inline(always)]
        fn transpose(c: [Self; 3]) -> [Self; 3] {
            // SAFETY: see the type.
            unsafe {
                let z = _mm256_setzero_pd();
                let t0 = _mm256_unpacklo_pd(c[0].0, c[1].0); // c00 c10 c02 c12
                let t1 = _mm256_unpackhi_pd(c[0].0, c[1].0); // c01 c11 0 0
                let t2 = _mm256_unpacklo_pd(c[2].0, z); // c20 0 c22 0
                let t3 = _mm256_unpackhi_pd(c[2].0, z); // c21 0 0 0
                [
                    Avx2(_mm256_permute2f128_pd::<0x20>(t0, t2)),
                    Avx2(_mm256_permute2f128_pd::<0x20>(t1, t3)),
                    Avx2(_mm256_permute2f128_pd::<0x31>(t0, t2)),
                ]
            }
        }
    }
}
