//! Target ISA construction and the feature set that lowering consults.
//!
//! The ISA is always built from the host with `cranelift_native`, because without the detected
//! x86 flags Cranelift silently lowers `floor`/`ceil`/`trunc`/`nearest` and `fma` to libm
//! libcalls, which are slow and, in a Rust binary that does not link libm, make
//! `JITModule::finalize_definitions` panic. [`Features`] records what was detected so that the
//! emitters in [`crate::width`] can pick an inline sequence instead of ever producing a libcall.
//!
//! Settings chosen here and why:
//! - `opt_level`: `speed` by default; `none` for a fast-compile preview tier
//!   ([`CodegenOptions::fast_compile`]). `speed_and_size` behaves like `speed` in 0.135.
//! - `enable_verifier`: on in debug builds and tests (`cfg!(debug_assertions)`), off in release,
//!   where it costs a large share of compile time (crate README) for no benefit once the emitters
//!   are tested.
//! - `is_pic`: false for the JIT (`cranelift-jit` panics on a PIC ISA), true for AOT objects that
//!   are linked into a shared library (non-PIC code there needs text relocations).
//! - `regalloc_algorithm`: backtracking by default; `single_pass` in the fast-compile tier.

use std::fmt;

use cranelift_codegen::isa::{self, OwnedTargetIsa, TargetIsa};
use cranelift_codegen::settings::{self, Configurable};
use target_lexicon::Architecture;

use crate::error::{CodegenError, Result};

/// Cranelift's `opt_level` setting, restricted to the two values that differ in 0.135.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum OptLevel {
    /// No mid-end optimisation: the fast-compile tier.
    None,
    /// The e-graph mid-end (GVN, LICM, constant folding).
    #[default]
    Speed,
}

impl OptLevel {
    fn setting(self) -> &'static str {
        match self {
            OptLevel::None => "none",
            OptLevel::Speed => "speed",
        }
    }
}

/// Cranelift's register allocator choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum RegallocAlgorithm {
    /// regalloc2's backtracking allocator: slower to run, much better code.
    #[default]
    Backtracking,
    /// The single-pass allocator: faster compilation, much slower code (crate README).
    SinglePass,
}

impl RegallocAlgorithm {
    fn setting(self) -> &'static str {
        match self {
            RegallocAlgorithm::Backtracking => "backtracking",
            RegallocAlgorithm::SinglePass => "single_pass",
        }
    }
}

/// What the produced code is for; decides `is_pic`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Purpose {
    /// In-process JIT through `cranelift-jit` (`is_pic = false`, which that crate requires).
    Jit,
    /// Relocatable objects for a shared library (`is_pic = true`, calls through the GOT).
    Aot,
}

/// Compilation settings independent of the host.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CodegenOptions {
    /// Mid-end optimisation level.
    pub opt_level: OptLevel,
    /// Register allocator.
    pub regalloc: RegallocAlgorithm,
    /// Run the CLIF verifier before compiling each function.
    pub verifier: bool,
}

impl Default for CodegenOptions {
    /// `speed`, backtracking, verifier on exactly in debug builds.
    fn default() -> Self {
        CodegenOptions {
            opt_level: OptLevel::Speed,
            regalloc: RegallocAlgorithm::Backtracking,
            verifier: cfg!(debug_assertions),
        }
    }
}

impl CodegenOptions {
    /// The fast-compile (preview) tier: `opt_level = none` and the single-pass allocator, several
    /// times cheaper code generation than the default (crate README).
    pub fn fast_compile() -> Self {
        CodegenOptions {
            opt_level: OptLevel::None,
            regalloc: RegallocAlgorithm::SinglePass,
            ..Self::default()
        }
    }
}

/// The ISA features that change how lowering must emit code.
///
/// On x86_64 these are read back from the finished ISA (so an ISA built without native flag
/// detection reports the SSE2 baseline); other architectures Cranelift supports have rounding and
/// fused multiply-add in their base instruction sets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Features {
    /// The target architecture.
    pub arch: Architecture,
    /// x86 SSE4.1: `roundss`/`roundps` for floor, ceil, trunc, nearest.
    pub has_sse41: bool,
    /// x86 FMA3.
    pub has_fma: bool,
    /// x86 AVX (VEX encodings).
    pub has_avx: bool,
    /// x86 AVX2.
    pub has_avx2: bool,
}

impl Features {
    /// Reads the feature flags of a finished ISA.
    pub fn of_isa(isa: &dyn TargetIsa) -> Self {
        let arch = isa.triple().architecture;
        let flags = isa.isa_flags();
        let flag = |name: &str| {
            flags
                .iter()
                .any(|v| v.name == name && v.as_bool() == Some(true))
        };
        Features {
            arch,
            has_sse41: flag("has_sse41"),
            has_fma: flag("has_fma"),
            has_avx: flag("has_avx"),
            has_avx2: flag("has_avx2"),
        }
    }

    fn is_x86(&self) -> bool {
        matches!(self.arch, Architecture::X86_64 | Architecture::X86_32(_))
    }

    /// Whether `floor`/`ceil`/`trunc`/`nearest` lower to instructions rather than libcalls.
    pub fn native_rounding(&self) -> bool {
        !self.is_x86() || self.has_sse41
    }

    /// Whether `fma` lowers to an instruction rather than per-lane `fmaf` libcalls.
    ///
    /// On x86 this needs AVX as well as FMA: Cranelift only emits `vfmadd*` with VEX encodings,
    /// and the `x86-64-v3` preset, which sets `has_fma` but not `has_avx`, still gets libcalls.
    pub fn native_fma(&self) -> bool {
        !self.is_x86() || (self.has_fma && self.has_avx)
    }
}

impl fmt::Display for Features {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} sse41={} fma={} avx={} avx2={}",
            self.arch, self.has_sse41, self.has_fma, self.has_avx, self.has_avx2
        )
    }
}

/// A finished target ISA together with what it was built for.
#[derive(Clone)]
pub struct Target {
    isa: OwnedTargetIsa,
    features: Features,
    purpose: Purpose,
    options: CodegenOptions,
}

impl fmt::Debug for Target {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Target")
            .field("triple", &self.isa.triple().to_string())
            .field("features", &self.features)
            .field("purpose", &self.purpose)
            .field("options", &self.options)
            .finish()
    }
}

impl Target {
    /// The host ISA with all detected features.
    pub fn host(purpose: Purpose, options: &CodegenOptions) -> Result<Self> {
        let builder = cranelift_native::builder()
            .map_err(|e| CodegenError::UnsupportedHost(e.to_string()))?;
        Self::from_isa_builder(builder, purpose, options)
    }

    /// The host ISA for the in-process JIT.
    pub fn host_jit(options: &CodegenOptions) -> Result<Self> {
        Self::host(Purpose::Jit, options)
    }

    /// The host ISA for AOT objects.
    pub fn host_aot(options: &CodegenOptions) -> Result<Self> {
        Self::host(Purpose::Aot, options)
    }

    /// The host architecture at its baseline (SSE2 only on x86_64), without feature detection.
    ///
    /// Used to exercise the fallback paths, and for objects that must run on any CPU of the
    /// architecture.
    pub fn host_baseline(purpose: Purpose, options: &CodegenOptions) -> Result<Self> {
        let builder = cranelift_native::builder_with_options(false)
            .map_err(|e| CodegenError::UnsupportedHost(e.to_string()))?;
        Self::from_isa_builder(builder, purpose, options)
    }

    /// Finishes an ISA builder prepared by the caller (for example with a preset such as
    /// `haswell` enabled) with this crate's shared settings.
    pub fn from_isa_builder(
        builder: isa::Builder,
        purpose: Purpose,
        options: &CodegenOptions,
    ) -> Result<Self> {
        let mut flags = settings::builder();
        let mut set = |name: &str, value: &str| {
            flags.set(name, value).map_err(|e| CodegenError::Setting {
                name: name.to_owned(),
                value: value.to_owned(),
                reason: e.to_string(),
            })
        };
        set("opt_level", options.opt_level.setting())?;
        set("regalloc_algorithm", options.regalloc.setting())?;
        set(
            "enable_verifier",
            if options.verifier { "true" } else { "false" },
        )?;
        set(
            "is_pic",
            if purpose == Purpose::Aot {
                "true"
            } else {
                "false"
            },
        )?;
        if purpose == Purpose::Jit {
            // `cranelift-jit` registers no unwind tables and `Jit::define_function` keeps only the code,
            // so unwind information would be computed and thrown away. Nothing unwinds through shader
            // frames: runtime calls are `extern "C"` and abort rather than unwind on a panic.
            set("unwind_info", "false")?;
        }
        let isa = builder
            .finish(settings::Flags::new(flags))
            .map_err(|e| CodegenError::UnsupportedHost(e.to_string()))?;
        let features = Features::of_isa(&*isa);
        Ok(Target {
            isa,
            features,
            purpose,
            options: *options,
        })
    }

    /// The ISA.
    pub fn isa(&self) -> &dyn TargetIsa {
        &*self.isa
    }

    /// A shared handle to the ISA (what `JITBuilder::with_isa` and `ObjectBuilder::new` take).
    pub fn owned_isa(&self) -> OwnedTargetIsa {
        self.isa.clone()
    }

    /// The features lowering must respect.
    pub fn features(&self) -> Features {
        self.features
    }

    /// What the target was built for.
    pub fn purpose(&self) -> Purpose {
        self.purpose
    }

    /// The options the target was built with.
    pub fn options(&self) -> &CodegenOptions {
        &self.options
    }

    /// Whether the ISA produces position-independent code.
    pub fn is_pic(&self) -> bool {
        self.isa.flags().is_pic()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jit_target_is_not_pic_and_aot_is() {
        let o = CodegenOptions::default();
        assert!(!Target::host_jit(&o).unwrap().is_pic());
        assert!(Target::host_aot(&o).unwrap().is_pic());
    }

    #[test]
    fn options_reach_the_flags() {
        let t = Target::host_jit(&CodegenOptions::fast_compile()).unwrap();
        let f = t.isa().flags();
        assert_eq!(f.opt_level(), settings::OptLevel::None);
        assert_eq!(f.enable_verifier(), cfg!(debug_assertions));
        assert_eq!(
            f.regalloc_algorithm(),
            settings::RegallocAlgorithm::SinglePass
        );
        let t = Target::host_jit(&CodegenOptions {
            verifier: false,
            ..CodegenOptions::default()
        })
        .unwrap();
        assert_eq!(t.isa().flags().opt_level(), settings::OptLevel::Speed);
        assert!(!t.isa().flags().enable_verifier());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn features_match_the_cpu_and_the_baseline_has_none() {
        let o = CodegenOptions::default();
        let host = Target::host_jit(&o).unwrap().features();
        assert_eq!(
            host.has_sse41,
            std::arch::is_x86_feature_detected!("sse4.1")
        );
        assert_eq!(host.has_fma, std::arch::is_x86_feature_detected!("fma"));
        assert_eq!(host.has_avx, std::arch::is_x86_feature_detected!("avx"));
        let base = Target::host_baseline(Purpose::Jit, &o).unwrap().features();
        assert!(!base.has_sse41 && !base.has_fma && !base.has_avx);
        assert!(!base.native_rounding() && !base.native_fma());
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fma_without_avx_is_not_native() {
        // The x86-64-v3 preset quirk documented in the Cranelift notes.
        let mut b = cranelift_native::builder_with_options(false).unwrap();
        b.enable("x86-64-v3").unwrap();
        let f = Target::from_isa_builder(b, Purpose::Jit, &CodegenOptions::default())
            .unwrap()
            .features();
        assert!(f.has_fma && f.has_sse41);
        if !f.has_avx {
            assert!(!f.native_fma());
        }
        assert!(f.native_rounding());
    }
}
