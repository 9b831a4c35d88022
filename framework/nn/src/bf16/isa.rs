//! Which instructions compute a network's products: chosen once from its [`Precision`], the CPU
//! and the environment variable [`ISA_ENV`].

use std::sync::Once;

use super::precision::Precision;

/// The environment variable that forces a product path: `f32`, `emulated`, `avx512bf16` or
/// `amx`. Unset (or empty): `avx512bf16` where the CPU has it, else `emulated`, for networks of
/// precision [`Precision::Bf16`]; networks of precision [`Precision::F32`] always run `f32`.
pub const ISA_ENV: &str = "RLRT_NN_ISA";

/// The values [`ISA_ENV`] accepts.
pub const ISA_VALUES: [&str; 4] = ["f32", "emulated", "avx512bf16", "amx"];

/// The instructions a layer's matrix products run on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Isa {
    /// f32 products on the `gemm` crate (the [`Precision::F32`] path).
    #[default]
    F32,
    /// bf16 products computed by the portable emulator of `VDPBF16PS` (any CPU; slower than
    /// f32).
    Emulated,
    /// bf16 products on `VDPBF16PS` / `VCVTNE2PS2BF16` (AVX512-BF16); the same bits as
    /// [`Isa::Emulated`].
    Avx512Bf16,
}

impl Isa {
    /// The name `RLRT_NN_ISA` uses for this path: `"f32"`, `"emulated"`, `"avx512bf16"`. What
    /// `rlrt bench nn`, `meta.json` and progress lines report.
    pub fn name(self) -> &'static str {
        match self {
            Isa::F32 => "f32",
            Isa::Emulated => "emulated",
            Isa::Avx512Bf16 => "avx512bf16",
        }
    }

    /// Whether the products take bf16 operands.
    pub fn is_bf16(self) -> bool {
        self != Isa::F32
    }
}

/// Whether this CPU has the AVX512-BF16 instructions (`VDPBF16PS`, `VCVTNE2PS2BF16`) and
/// AVX-512F, detected at run time.
pub fn has_avx512bf16() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512bf16")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Reads [`ISA_ENV`]: `None` when unset or empty, else the path it forces, or an error naming
/// the variable and the values it takes.
fn forced() -> anyhow::Result<Option<&'static str>> {
    match std::env::var(ISA_ENV) {
        Err(std::env::VarError::NotPresent) => Ok(None),
        Err(std::env::VarError::NotUnicode(v)) => anyhow::bail!(
            "{ISA_ENV}={v:?} is not valid; allowed values: {}",
            ISA_VALUES.join(", ")
        ),
        Ok(v) => parse(&v),
    }
}

/// The path a value of [`ISA_ENV`] names (`None` for an empty value).
fn parse(value: &str) -> anyhow::Result<Option<&'static str>> {
    let v = value.trim();
    if v.is_empty() {
        return Ok(None);
    }
    match ISA_VALUES.iter().find(|a| a.eq_ignore_ascii_case(v)) {
        Some(a) => Ok(Some(*a)),
        None => anyhow::bail!(
            "{ISA_ENV}={value:?} is not a known instruction set; allowed values: {}",
            ISA_VALUES.join(", ")
        ),
    }
}

static EMULATION_WARNING: Once = Once::new();

/// The path the products of a network of `precision` run on, from the CPU and [`ISA_ENV`]:
/// - [`Precision::F32`]: [`Isa::F32`] (the variable is still checked, so a misspelt value is
///   reported).
/// - [`Precision::Bf16`]: the forced path if `RLRT_NN_ISA` is set (`f32` computes the products
///   in f32 as if the precision were F32; `avx512bf16` on a CPU without it is an error; `amx`
///   is an error, AMX kernels are not built); else [`Isa::Avx512Bf16`] where
///   [`has_avx512bf16`], otherwise [`Isa::Emulated`], with one warning per process that bf16 is
///   emulated and slower than f32 on this CPU.
///
/// Deterministic for a given CPU and environment, so a caller can also use it to report which
/// path a run used (`isa_for(precision)?.name()`).
pub fn isa_for(precision: Precision) -> anyhow::Result<Isa> {
    let isa = path_for(precision)?;
    if isa == Isa::Emulated {
        EMULATION_WARNING.call_once(|| {
            tracing::warn!(
                "precision Bf16 runs on the bf16 emulator: this CPU has no AVX512-BF16 \
                 instructions (or {ISA_ENV}=emulated), so Bf16 is slower than F32 here; the \
                 results are the bits AVX512-BF16 hardware computes"
            )
        });
    }
    Ok(isa)
}

/// The path [`isa_for`] picks for `precision`, without its warning: for reporting which path a
/// run's `Bf16` networks take (e.g. in `meta.json`) where nothing runs in bf16 yet.
pub fn path_for(precision: Precision) -> anyhow::Result<Isa> {
    let forced = forced()?;
    if precision == Precision::F32 {
        return Ok(Isa::F32);
    }
    let isa = match forced {
        Some("f32") => Isa::F32,
        Some("emulated") => Isa::Emulated,
        Some("avx512bf16") => {
            anyhow::ensure!(
                has_avx512bf16(),
                "{ISA_ENV}=avx512bf16, but this CPU has no AVX512-BF16 instructions \
                 (avx512f and avx512bf16); use {ISA_ENV}=emulated or leave {ISA_ENV} unset"
            );
            Isa::Avx512Bf16
        }
        Some(other) => anyhow::bail!(
            "{ISA_ENV}={other}: AMX kernels are not part of this build; use avx512bf16, \
             emulated or f32"
        ),
        None if has_avx512bf16() => Isa::Avx512Bf16,
        None => Isa::Emulated,
    };
    Ok(isa)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_parse_case_insensitively_and_unknown_ones_name_the_variable() {
        assert_eq!(parse("").unwrap(), None);
        assert_eq!(parse(" emulated ").unwrap(), Some("emulated"));
        assert_eq!(parse("AVX512BF16").unwrap(), Some("avx512bf16"));
        let err = parse("avx2").unwrap_err().to_string();
        assert!(err.contains("RLRT_NN_ISA"), "{err}");
        for v in ISA_VALUES {
            assert!(err.contains(v), "{err}");
        }
    }

    #[test]
    fn names_are_the_variables_values() {
        for isa in [Isa::F32, Isa::Emulated, Isa::Avx512Bf16] {
            assert_eq!(parse(isa.name()).unwrap(), Some(isa.name()));
        }
        assert!(!Isa::F32.is_bf16() && Isa::Emulated.is_bf16());
    }
}
