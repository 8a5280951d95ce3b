//! Runtime choice of the instruction set of the kernel's hot loops.
//!
//! The crate is built for generic x86-64 (SSE2: two doubles per vector) while the machines it
//! runs on have AVX2 (four doubles, three-operand forms, 16 vector registers of 256 bits).
//! The kernel's stages are written once, as `#[inline(always)]` code over small arrays, and
//! `multiversion!` compiles each a second time inside a function with AVX2 enabled, picked at
//! run time, so LLVM vectorises the same source wider. Each stage gets its own wrappers (not
//! one around the whole kernel): a stage then compiles the same whatever surrounds it.
//!
//! AVX-512 is left out: a throughput test on an AVX-512 machine gave only ~15 % more doubles
//! per second than AVX2 (1.6 vs 2.7 vector instructions per cycle), its auto-vectorised code
//! here came out worse.
//!
//! Why the results are unchanged bit for bit: every vectorised loop applies IEEE-754 double
//! operations (add, sub, mul, div, compare, min/max) lane by lane, each lane doing exactly the
//! operations of the scalar code in the same order. A wider vector only puts more independent
//! lanes in one instruction; no sum is reassociated (the loops over samples stay sequential)
//! and nothing is fused: AVX2 is enabled without `fma`, and rustc never contracts `a * b + c`
//! into a fused multiply-add unless the source calls `mul_add` (it does not). The tests in
//! `tests.rs` hold every output of the dispatched path to the generic one, and both to
//! fingerprints of the outputs before the dispatch existed.

use std::cell::Cell;
use std::sync::OnceLock;

/// Instruction set of the kernel's hot loops, from the narrowest.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdLevel {
    /// The build's baseline (SSE2 on x86-64; whatever the target has elsewhere).
    Generic,
    /// AVX2 (x86-64).
    Avx2,
}

/// The widest level this CPU supports, detected once; `RAILTWIN_NO_SIMD` set to anything but
/// `0` or empty pins the generic path for the whole process (to compare or to rule the dispatch
/// out when chasing a problem).
fn detected() -> SimdLevel {
    static LEVEL: OnceLock<SimdLevel> = OnceLock::new();
    *LEVEL.get_or_init(|| {
        if simd_disabled(std::env::var_os("RAILTWIN_NO_SIMD").as_deref()) {
            return SimdLevel::Generic;
        }
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") {
                return SimdLevel::Avx2;
            }
        }
        SimdLevel::Generic
    })
}

/// Whether a value of `RAILTWIN_NO_SIMD` asks for the generic path: set to anything but empty
/// or `0` (surrogate-core's dispatch reads the switch by the same rule).
pub(crate) fn simd_disabled(value: Option<&std::ffi::OsStr>) -> bool {
    value.is_some_and(|v| !v.is_empty() && v != "0")
}

thread_local! {
    /// A narrower level asked for by [`with_simd_level`] on this thread.
    static FORCED: Cell<Option<SimdLevel>> = const { Cell::new(None) };
}

/// The level the kernel uses on this thread: the detected one, or the one of an enclosing
/// [`with_simd_level`] (never wider than the CPU supports).
pub fn simd_level() -> SimdLevel {
    let cpu = detected();
    FORCED.with(|f| f.get()).map_or(cpu, |l| l.min(cpu))
}

/// Runs `f` with the kernel pinned to `level` on this thread (clipped to what the CPU
/// supports), e.g. `SimdLevel::Generic` to time or test the generic path beside the
/// dispatched one. Other threads are not affected.
pub fn with_simd_level<R>(level: SimdLevel, f: impl FnOnce() -> R) -> R {
    struct Restore(Option<SimdLevel>);
    impl Drop for Restore {
        fn drop(&mut self) {
            FORCED.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(FORCED.with(|c| c.replace(Some(level))));
    f()
}

/// Defines `fn $name(level, args) -> R`, which runs `$body(level, args)` compiled for `level`:
/// for AVX2 inside a `#[target_feature]` wrapper, into which the `#[inline(always)]` body (and
/// every `#[inline(always)]` function it calls) is inlined, so the same source is compiled
/// twice, once per instruction set. Inside the body, `level` is a constant of the wrapper
/// (branches on it fold away).
macro_rules! multiversion {
    ($(#[$attr:meta])* $vis:vis fn $name:ident$(<$($g:ident: $b:path),*>)?($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty = $body:path;) => {
        $(#[$attr])*
        #[allow(unsafe_code)] // calls of the `#[target_feature]` wrappers, see SAFETY below
        // not inlined: each stage is compiled on its own, whatever surrounds its call
        #[inline(never)]
        $vis fn $name$(<$($g: $b),*>)?(level: $crate::post::SimdLevel, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            unsafe fn avx2$(<$($g: $b),*>)?($($arg: $ty),*) -> $ret {
                $body($crate::post::SimdLevel::Avx2, $($arg),*)
            }
            match level {
                // SAFETY: `level` comes from `simd_level`, which never exceeds what
                // `is_x86_feature_detected!` found on this CPU: it has AVX2.
                #[cfg(target_arch = "x86_64")]
                $crate::post::SimdLevel::Avx2 => unsafe { avx2($($arg),*) },
                _ => $body($crate::post::SimdLevel::Generic, $($arg),*),
            }
        }
    };
}
pub(super) use multiversion;

#[cfg(test)]
mod switch_tests {
    use super::simd_disabled;
    use std::ffi::OsStr;

    #[test]
    fn the_switch_is_off_unless_set_to_something_but_0() {
        assert!(!simd_disabled(None));
        assert!(!simd_disabled(Some(OsStr::new(""))));
        assert!(!simd_disabled(Some(OsStr::new("0"))));
        for on in ["1", "yes", "true", "00"] {
            assert!(simd_disabled(Some(OsStr::new(on))), "{on}");
        }
    }
}
