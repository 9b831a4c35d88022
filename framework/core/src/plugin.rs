//! The plugin declaration: what a plugin library exports and the host checks before any call.
//!
//! A plugin crate ends its `lib.rs` with `rlrt_core::export_plugin!(register);`. That exports one
//! `#[repr(C)]` static named `rlrt_plugin_<crate name>` holding a magic number, the declaration
//! layout version, the exact rustc, the framework version, the build profile and the ABI
//! fingerprint of the core it was built against, and the entry function. The host compares every
//! field with its own before it calls the entry function.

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

/// Exports the plugin declaration. Put `rlrt_core::export_plugin!(register);` at the end of a
/// plugin's `lib.rs`, where `fn register(r: &mut rlrt_core::Registrar)` registers its components.
#[macro_export]
macro_rules! export_plugin {
    ($register:path) => {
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
