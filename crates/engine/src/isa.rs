//! The instruction set that the step's hot loops run in, chosen at run time.
//!
//! The engine is compiled for baseline x86-64 (SSE2), which every x86-64 machine runs. The loops
//! that carry most of a disc step, the contact loop above all, are compiled a second time for
//! AVX2: its three-operand VEX encoding drops the register copies that SSE2's two-operand
//! instructions need, and a step runs that copy when the CPU has AVX2. Both copies are the
//! same IEEE-754 operations in the same order (Rust never fuses a multiply and an add, nor
//! reorders floating-point sums, unless asked), so they give bitwise the same trajectory.

/// Which compiled copy of the hot loops a world's step runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InstructionSet {
    /// Baseline x86-64 (SSE2), or the target's own baseline elsewhere.
    Baseline,
    /// x86-64 with AVX2.
    Avx2,
}

impl InstructionSet {
    /// The best set this CPU runs.
    pub fn best() -> Self {
        if Self::Avx2.is_available() {
            Self::Avx2
        } else {
            Self::Baseline
        }
    }

    /// Whether this CPU runs code compiled for the set.
    pub fn is_available(self) -> bool {
        match self {
            Self::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            Self::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            Self::Avx2 => false,
        }
    }

    /// The set's name, as `--isa` and the bench report spell it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Avx2 => "avx2",
        }
    }
}

impl Default for InstructionSet {
    fn default() -> Self {
        Self::best()
    }
}

/// An instruction set name other than `baseline` and `avx2`.
#[derive(Debug, thiserror::Error)]
#[error("unknown instruction set `{0}`: use baseline or avx2")]
pub struct UnknownInstructionSet(pub String);

impl std::str::FromStr for InstructionSet {
    type Err = UnknownInstructionSet;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "baseline" => Ok(Self::Baseline),
            "avx2" => Ok(Self::Avx2),
            _ => Err(UnknownInstructionSet(s.to_string())),
        }
    }
}

/// Define `fn $name(isa, args…)`, which runs the function body given in the copy compiled for
/// `isa`: the body as the crate is compiled, or inlined into a function compiled with AVX2
/// enabled. One generic parameter with one trait bound may be given.
macro_rules! multiversion {
    (
        $(#[$meta:meta])*
        fn $name:ident $(<$g:ident: $bound:ident>)? ($($arg:ident: $ty:ty),* $(,)?) $body:block
    ) => {
        $(#[$meta])*
        fn $name $(<$g: $bound>)? (isa: $crate::isa::InstructionSet, $($arg: $ty),*) {
            #[inline(always)]
            fn body $(<$g: $bound>)? ($($arg: $ty),*) $body

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx2")]
            fn avx2 $(<$g: $bound>)? ($($arg: $ty),*) {
                body($($arg),*)
            }

            #[cfg(target_arch = "x86_64")]
            if isa == $crate::isa::InstructionSet::Avx2 {
                // SAFETY: a world selects Avx2 only where `InstructionSet::is_available` found
                // it on this CPU.
                return unsafe { avx2($($arg),*) };
            }
            let _ = isa;
            body($($arg),*)
        }
    };
}
pub(crate) use multiversion;
