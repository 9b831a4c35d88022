//! The plugin declaration: what a plugin library exports and the host checks before any call.
//!
//! A plugin crate ends its `lib.rs` with `rlrt_core::export_plugin!(register);`. That exports two
//! statics:
//!
//! - the *manifest*, plain bytes in the ELF section [`MANIFEST_SECTION`] (and the symbol
//!   `rlrt_manifest_<crate name>`): [`MANIFEST_MAGIC`], then the exact rustc, the framework
//!   version, the build profile, the ABI fingerprint of the core it was built against, the
//!   package name and version, each as a little-endian `u32` length and its bytes. The host reads
//!   it from the file before loading the library, so a library that is not an rlrt plugin, or one
//!   built from other sources, is refused before any of its code (initialisers included) runs;
//! - the *declaration*, a `#[repr(C)]` static named `rlrt_plugin_<crate name>` holding a magic
//!   number, the declaration layout version, the same facts as the manifest and the entry
//!   function. After loading, the host compares every field with its own again before it calls
//!   the entry function.

use crate::registry::Registrar;

/// First bytes of every declaration.
pub const MAGIC: [u8; 8] = *b"RLRTPLUG";
/// Version of the [`PluginDeclaration`] layout.
pub const DECLARATION_VERSION: u32 = 1;
/// The framework version plugins are built against.
pub const FRAMEWORK_VERSION: &str = env!("CARGO_PKG_VERSION");
/// `rustc -vV` (release, commit, host) of the compiler that built this core.
pub const RUSTC_VERSION: &str = env!("RLRT_RUSTC_VERSION");
/// Build profile, optimisation, panic strategy and target.
pub const BUILD_PROFILE: &str = env!("RLRT_BUILD_PROFILE");
/// Hash of the core's sources: differs whenever a shared type or trait may have changed.
pub const ABI_FINGERPRINT: &str = env!("RLRT_ABI_FINGERPRINT");

/// The ELF section holding a plugin's manifest.
pub const MANIFEST_SECTION: &str = ".rlrt_plugin";
/// First bytes of a manifest (manifest format version 1).
pub const MANIFEST_MAGIC: [u8; 8] = *b"RLRTMAN1";

/// The facts a plugin's manifest records, in the order they are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ManifestFields {
    /// [`RUSTC_VERSION`] of the plugin's build.
    pub rustc: &'static str,
    /// [`FRAMEWORK_VERSION`] of the plugin's build.
    pub framework_version: &'static str,
    /// [`BUILD_PROFILE`] of the plugin's build.
    pub profile: &'static str,
    /// [`ABI_FINGERPRINT`] of the plugin's build.
    pub abi_fingerprint: &'static str,
    /// The plugin's package name.
    pub name: &'static str,
    /// The plugin's package version.
    pub version: &'static str,
}

impl ManifestFields {
    /// The manifest of a plugin named `name` built against this core.
    pub const fn this_core(name: &'static str, version: &'static str) -> Self {
        ManifestFields {
            rustc: RUSTC_VERSION,
            framework_version: FRAMEWORK_VERSION,
            profile: BUILD_PROFILE,
            abi_fingerprint: ABI_FINGERPRINT,
            name,
            version,
        }
    }

    const fn fields(&self) -> [&'static str; 6] {
        [
            self.rustc,
            self.framework_version,
            self.profile,
            self.abi_fingerprint,
            self.name,
            self.version,
        ]
    }

    /// The manifest's size in bytes.
    pub const fn encoded_len(&self) -> usize {
        let fields = self.fields();
        let mut n = MANIFEST_MAGIC.len();
        let mut i = 0;
        while i < fields.len() {
            n += 4 + fields[i].len();
            i += 1;
        }
        n
    }

    /// The manifest's bytes; `N` must be [`ManifestFields::encoded_len`] (checked at compile time
    /// where the macro uses it).
    pub const fn encode<const N: usize>(&self) -> [u8; N] {
        assert!(N == self.encoded_len(), "manifest length");
        let mut out = [0u8; N];
        let mut at = 0;
        while at < MANIFEST_MAGIC.len() {
            out[at] = MANIFEST_MAGIC[at];
            at += 1;
        }
        let fields = self.fields();
        let mut i = 0;
        while i < fields.len() {
            let bytes = fields[i].as_bytes();
            let len = (bytes.len() as u32).to_le_bytes();
            let mut j = 0;
            while j < 4 {
                out[at] = len[j];
                at += 1;
                j += 1;
            }
            j = 0;
            while j < bytes.len() {
                out[at] = bytes[j];
                at += 1;
                j += 1;
            }
            i += 1;
        }
        out
    }
}

/// A manifest read back from a file's bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Manifest {
    /// The compiler.
    pub rustc: String,
    /// The framework version.
    pub framework_version: String,
    /// The build profile.
    pub profile: String,
    /// The ABI fingerprint.
    pub abi_fingerprint: String,
    /// The package name.
    pub name: String,
    /// The package version.
    pub version: String,
}

impl Manifest {
    /// Parses the bytes of a manifest section; `Err` says what is wrong with them.
    pub fn parse(bytes: &[u8]) -> Result<Manifest, String> {
        let rest = bytes
            .strip_prefix(&MANIFEST_MAGIC)
            .ok_or("the section does not start with the rlrt manifest magic number")?;
        let mut rest = rest;
        let mut fields = Vec::with_capacity(6);
        for _ in 0..6 {
            let (len, tail) = rest
                .split_first_chunk::<4>()
                .ok_or("the manifest is cut short")?;
            let len = u32::from_le_bytes(*len) as usize;
            let (text, tail) = tail
                .split_at_checked(len)
                .ok_or("the manifest is cut short")?;
            fields.push(
                std::str::from_utf8(text)
                    .map_err(|_| "a manifest field is not UTF-8")?
                    .to_string(),
            );
            rest = tail;
        }
        // Sections are padded to their alignment: only zero bytes may follow.
        if rest.iter().any(|&b| b != 0) {
            return Err("the manifest has trailing bytes".into());
        }
        let mut f = fields.into_iter();
        let mut next = || f.next().unwrap_or_default();
        Ok(Manifest {
            rustc: next(),
            framework_version: next(),
            profile: next(),
            abi_fingerprint: next(),
            name: next(),
            version: next(),
        })
    }

    /// The fields that differ from this core's: `(what, plugin's value, host's value)`.
    pub fn differences(&self) -> Vec<(&'static str, String, &'static str)> {
        [
            ("rustc", &self.rustc, RUSTC_VERSION),
            (
                "framework version",
                &self.framework_version,
                FRAMEWORK_VERSION,
            ),
            ("build profile", &self.profile, BUILD_PROFILE),
            (
                "framework ABI fingerprint",
                &self.abi_fingerprint,
                ABI_FINGERPRINT,
            ),
        ]
        .into_iter()
        .filter(|(_, theirs, ours)| theirs.as_str() != *ours)
        .map(|(what, theirs, ours)| (what, theirs.clone(), ours))
        .collect()
    }
}

/// The symbol name of the manifest of the library crate `crate_name` (`rlrt_manifest_<name>`).
pub fn manifest_symbol(crate_name: &str) -> String {
    format!("rlrt_manifest_{}", crate_name.replace('-', "_"))
}

/// A `&'static str` with a C layout.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct StaticStr {
    ptr: *const u8,
    len: usize,
}

impl StaticStr {
    /// Wraps a static string.
    pub const fn new(s: &'static str) -> Self {
        StaticStr {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// The string.
    ///
    /// # Safety
    /// The declaration must come from a library that is still loaded (plugins never unload).
    pub unsafe fn as_str(&self) -> &'static str {
        std::str::from_utf8(std::slice::from_raw_parts(self.ptr, self.len))
            .unwrap_or("<invalid utf-8>")
    }
}

/// The entry function: registers the plugin's components.
pub type RegisterFn = fn(&mut Registrar<'_>) -> Result<(), String>;

/// What every plugin exports.
#[repr(C)]
pub struct PluginDeclaration {
    /// [`MAGIC`].
    pub magic: [u8; 8],
    /// [`DECLARATION_VERSION`].
    pub declaration_version: u32,
    /// `size_of::<PluginDeclaration>()` on the plugin's side.
    pub declaration_size: u32,
    /// [`RUSTC_VERSION`] of the plugin's build.
    pub rustc: StaticStr,
    /// [`FRAMEWORK_VERSION`] of the plugin's build.
    pub framework_version: StaticStr,
    /// [`BUILD_PROFILE`] of the plugin's build.
    pub profile: StaticStr,
    /// [`ABI_FINGERPRINT`] of the plugin's build.
    pub abi_fingerprint: StaticStr,
    /// The plugin's package name.
    pub name: StaticStr,
    /// The plugin's package version.
    pub version: StaticStr,
    /// The entry function (only called after every check passed).
    pub register: RegisterFn,
}

// SAFETY: the declaration only holds pointers to static data and a function pointer.
unsafe impl Sync for PluginDeclaration {}

impl PluginDeclaration {
    /// The declaration of a plugin named `name` built against this core.
    pub const fn new(name: &'static str, version: &'static str, register: RegisterFn) -> Self {
        PluginDeclaration {
            magic: MAGIC,
            declaration_version: DECLARATION_VERSION,
            declaration_size: std::mem::size_of::<PluginDeclaration>() as u32,
            rustc: StaticStr::new(RUSTC_VERSION),
            framework_version: StaticStr::new(FRAMEWORK_VERSION),
            profile: StaticStr::new(BUILD_PROFILE),
            abi_fingerprint: StaticStr::new(ABI_FINGERPRINT),
            name: StaticStr::new(name),
            version: StaticStr::new(version),
            register,
        }
    }
}

/// The symbol name of the declaration of the library crate `crate_name` (`rlrt_plugin_<name>`).
pub fn declaration_symbol(crate_name: &str) -> String {
    format!("rlrt_plugin_{}", crate_name.replace('-', "_"))
}

/// Runs a plugin's register function inside the plugin: installs the host's tracing dispatcher
/// (so the plugin's events reach the host's subscriber) and turns a panic into an error.
pub fn run_register(
    registrar: &mut Registrar<'_>,
    register: fn(&mut Registrar<'_>),
) -> Result<(), String> {
    let _ = tracing::dispatcher::set_global_default(registrar.dispatch().clone());
    tracing::callsite::rebuild_interest_cache();
    // A panic in this plugin comes back to the host as an error (see `guard`); report where it
    // happened through the host's log instead of printing a backtrace.
    std::panic::set_hook(Box::new(|info| {
        tracing::error!(target: "rlrt::plugin", "panic in plugin code: {info}");
    }));
    let plugin = registrar.plugin().to_string();
    crate::guard::catch(&plugin, "register", || {
        register(registrar);
        Ok(())
    })
    .map_err(|e| e.to_string())
}

/// Exports a plugin manifest (see the module documentation) made of `fields`, a
/// [`ManifestFields`] constant expression. [`export_plugin!`] uses it; a plugin only calls it
/// itself to write a manifest by hand.
#[macro_export]
macro_rules! export_manifest {
    ($fields:expr) => {
        #[doc(hidden)]
        #[used]
        #[link_section = ".rlrt_plugin"]
        #[export_name = concat!("rlrt_manifest_", env!("CARGO_CRATE_NAME"))]
        pub static RLRT_PLUGIN_MANIFEST: [u8; { $fields.encoded_len() }] = $fields.encode();
    };
}

/// Exports the plugin manifest and declaration. Put `rlrt_core::export_plugin!(register);` at the
/// end of a plugin's `lib.rs`, where `fn register(r: &mut rlrt_core::Registrar)` registers its
/// components.
#[macro_export]
macro_rules! export_plugin {
    ($register:path) => {
        $crate::export_manifest!($crate::plugin::ManifestFields::this_core(
            env!("CARGO_PKG_NAME"),
            env!("CARGO_PKG_VERSION")
        ));
        #[doc(hidden)]
        #[export_name = concat!("rlrt_plugin_", env!("CARGO_CRATE_NAME"))]
        pub static RLRT_PLUGIN_DECLARATION: $crate::plugin::PluginDeclaration = {
            fn entry(registrar: &mut $crate::Registrar<'_>) -> ::std::result::Result<(), String> {
                $crate::plugin::run_register(registrar, $register)
            }
            $crate::plugin::PluginDeclaration::new(
                env!("CARGO_PKG_NAME"),
                env!("CARGO_PKG_VERSION"),
                entry,
            )
        };
    };
}
