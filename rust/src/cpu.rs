//! Run-time CPU-feature dispatch, in one place. The wheel is built for
//! baseline x86-64, so each hot loop also has copies compiled for wider
//! instruction sets and picks one at run time (not compile-time target
//! features, which would give the portable wheel its baseline code even on
//! AVX-512 machines). This module names the sets the crate compiles for
//! ([`Level`]), detects them ([`has`]; std caches the detection) and
//! compiles a function for one of them ([`simd_copy!`]). The copies give
//! the same bits as the baseline unless a function asks for fused
//! multiply-adds itself (Rust never fuses a multiply and an add on its own).

/// An instruction set the crate compiles copies for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// AVX2 (256-bit vectors).
    Avx2,
    /// AVX2 and FMA.
    Avx2Fma,
    /// AVX-512 F, VL and DQ with AVX2 and FMA (two 512-bit vectors of the
    /// robots' lanes).
    Avx512,
}

/// Does this CPU run code compiled for `level`?
#[inline]
pub fn has(level: Level) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as x86;
        match level {
            Level::Avx2 => x86!("avx2"),
            Level::Avx2Fma => x86!("avx2") && x86!("fma"),
            Level::Avx512 => {
                x86!("avx512f")
                    && x86!("avx512vl")
                    && x86!("avx512dq")
                    && x86!("avx2")
                    && x86!("fma")
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = level;
        false
    }
}

/// A function (or method) compiled for one [`Level`]: `avx2`, `avx2_fma`
/// or `avx512`, then `:` and the item (x86-64 only; call it where
/// [`has`] says the CPU runs that level).
macro_rules! simd_copy {
    (avx2: $($item:tt)*) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        $($item)*
    };
    (avx2_fma: $($item:tt)*) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2,fma")]
        $($item)*
    };
    (avx512: $($item:tt)*) => {
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
        $($item)*
    };
}
pub(crate) use simd_copy;
