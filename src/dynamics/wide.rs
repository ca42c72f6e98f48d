//! Hot loops compiled twice: once for the baseline x86-64 instruction set (SSE2), once with
//! AVX2, picked at run time by what the CPU reports (detected once, then a cached flag).
//!
//! The AVX2 copy does the same IEEE-754 operations in the same order: Rust never contracts
//! `a * b + c` into a fused multiply-add on its own, and the wider registers only change
//! which instructions carry the operations (three-operand forms, no register copies). Both
//! copies therefore give the same bits, which the tree's unit tests check function by
//! function and `tests/simd_copies.rs` checks on whole runs; other architectures build the
//! baseline copy alone. `COBOT_TRACK_NO_AVX2` set to anything but empty or `0` (read once)
//! makes an x86-64 CPU with AVX2 run the baseline copies too.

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

/// Defines `fn $name(args) -> ret` that runs `body` compiled with AVX2 when the CPU has it,
/// and `fn $baseline(args) -> ret`, the same body for the baseline instruction set (the
/// fallback, and the reference the tests compare the AVX2 copy with).
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        $vis:vis fn $name:ident / $baseline:ident ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?
        $body:block
    ) => {
        $(#[$meta])*
        #[inline(always)]
        $vis fn $baseline($($arg: $ty),*) $(-> $ret)? $body

        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn wide($($arg: $ty),*) $(-> $ret)? {
                    $baseline($($arg),*)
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
