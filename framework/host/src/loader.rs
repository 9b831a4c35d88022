//! Finding, checking and loading plugin libraries.
//!
//! A plugin is a `cdylib` with an rlrt manifest in its ELF section `.rlrt_plugin` and a
//! [`PluginDeclaration`] exported as `rlrt_plugin_<crate name>` (both written by
//! `export_plugin!`, see [`rlrt_core::plugin`]). Before the library is loaded, the file itself
//! is checked ([`inspect`]): a well-formed ELF shared library for this machine whose every
//! segment and section lies inside the file (a truncated copy would crash the process when
//! mapped), with a manifest that matches this host and the declaration symbol. Only then is it
//! loaded, so a foreign library, a truncated one or one built from other sources runs none of its
//! code. After loading, every field of the declaration is compared with the host's own again
//! before the entry function is called; libraries are never unloaded (vtables and strings point
//! into them).

use object::{Object, ObjectSection, ObjectSegment, ObjectSymbol};
use rlrt_core::plugin::{self, Manifest, PluginDeclaration, DECLARATION_VERSION, MAGIC};
use rlrt_core::{Registrar, Registry};
use std::path::{Path, PathBuf};

/// Why a plugin could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum PluginError {
    /// No file for the name on the search path.
    #[error("plugin `{name}` not found: looked for {candidates} in {dirs}\n  fix: build it (`cargo build --release` builds every plugin of the workspace), point RLRT_PLUGIN_PATH at the directory holding it, or add that directory to the scenario's `plugin_paths`{hint}")]
    NotFound {
        /// The requested name.
        name: String,
        /// File names tried.
        candidates: String,
        /// Directories searched.
        dirs: String,
        /// A suggestion.
        hint: String,
    },
    /// dlopen failed.
    #[error("cannot load plugin {}: {reason}", file.display())]
    Open {
        /// The file.
        file: PathBuf,
        /// The loader's explanation.
        reason: String,
    },
    /// The file is not a well-formed shared library for this machine (e.g. a truncated copy).
    #[error("{} is not a usable library: {reason}\n  fix: rebuild it (`cargo build --release` in the workspace) or remove it; a truncated library is what an interrupted copy or a full disk leaves", file.display())]
    Malformed {
        /// The file.
        file: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The library has no manifest or no declaration.
    #[error("{} is not an rlrt plugin: it has no {missing}; it was refused before any of its code ran\n  fix: end the plugin's lib.rs with `rlrt_core::export_plugin!(register);` (the names are derived from the library's crate name, so a renamed file is not found)", file.display())]
    NotAPlugin {
        /// The file.
        file: PathBuf,
        /// What is missing (the manifest section or the declaration symbol).
        missing: String,
    },
    /// The declaration does not match this host.
    #[error("plugin {} does not match this rlrt: {what}\n  fix: {fix}", file.display())]
    Mismatch {
        /// The file.
        file: PathBuf,
        /// What differs.
        what: String,
        /// How to rebuild.
        fix: String,
    },
    /// The entry function failed.
    #[error("plugin {} failed to register its components: {message}", file.display())]
    Register {
        /// The file.
        file: PathBuf,
        /// Its error.
        message: String,
    },
}

/// A plugin that loaded and registered.
#[derive(Debug, Clone)]
pub struct LoadedPlugin {
    /// The name it was requested by.
    pub name: String,
    /// Its package name.
    pub package: String,
    /// Its package version.
    pub version: String,
    /// The library file.
    pub file: PathBuf,
}

/// The directories searched, in order: `extra` (the scenario's `plugin_paths`), each entry of
/// `RLRT_PLUGIN_PATH`, the directory of the running executable, and its `deps/` subdirectory
/// (where `cargo test` leaves plugin libraries).
pub fn search_path(extra: &[PathBuf]) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = extra.to_vec();
    if let Some(env) = std::env::var_os("RLRT_PLUGIN_PATH") {
        dirs.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
    }
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
    {
        dirs.push(exe_dir.join("deps"));
        dirs.insert(dirs.len() - 1, exe_dir);
    }
    dirs
}

/// File names a plugin name may have: `librlrt_<name>.so` and `lib<name>.so` (`-` read as `_`).
pub fn candidate_files(name: &str) -> Vec<String> {
    let n = name.replace('-', "_");
    let (pre, suf) = (std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX);
    let mut v = vec![format!("{pre}rlrt_{n}{suf}"), format!("{pre}{n}{suf}")];
    v.dedup();
    v
}

/// Every library file on `dirs` that could be the plugin `name` (a plugin name, or a path to a
/// library file), in search order; an error naming what was tried when there is none.
pub fn find(name: &str, dirs: &[PathBuf]) -> Result<Vec<PathBuf>, PluginError> {
    let as_path = Path::new(name);
    let mut found = Vec::new();
    if name.ends_with(std::env::consts::DLL_SUFFIX) || name.contains('/') {
        if as_path.is_file() {
            found.push(as_path.to_path_buf());
        }
        found.extend(dirs.iter().map(|d| d.join(as_path)).filter(|p| p.is_file()));
    }
    let candidates = candidate_files(name);
    for d in dirs {
        for c in &candidates {
            let p = d.join(c);
            if p.is_file() && !found.contains(&p) {
                found.push(p);
            }
        }
    }
    if !found.is_empty() {
        return Ok(found);
    }
    let available: Vec<String> = discover(dirs).iter().map(|(n, _)| n.clone()).collect();
    let hint = match rlrt_core::diagnose::suggest(name, available.iter().map(String::as_str)) {
        Some(best) => format!("\n  did you mean `{best}`?"),
        None if !available.is_empty() => format!("\n  plugins found: {}", available.join(", ")),
        None => String::new(),
    };
    Err(PluginError::NotFound {
        name: name.to_string(),
        candidates: candidates.join(" or "),
        dirs: dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(", "),
        hint,
    })
}

/// Every plugin-looking library on `dirs`: (plugin name, file), first occurrence of a name wins.
pub fn discover(dirs: &[PathBuf]) -> Vec<(String, PathBuf)> {
    let (pre, suf) = (std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX);
    let mut found: Vec<(String, PathBuf)> = Vec::new();
    for d in dirs {
        let Ok(rd) = std::fs::read_dir(d) else {
            continue;
        };
        let mut files: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
        files.sort();
        for f in files {
            let Some(file_name) = f.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            let Some(stem) = file_name
                .strip_prefix(pre)
                .and_then(|s| s.strip_suffix(suf))
            else {
                continue;
            };
            // Hashed names (`libserde_derive-1a2b….so`) are cargo's build intermediates, not plugins.
            if stem.contains('-') {
                continue;
            }
            let name = stem.strip_prefix("rlrt_").unwrap_or(stem).to_string();
            if !found.iter().any(|(n, _)| *n == name) {
                found.push((name, f));
            }
        }
    }
    found
}

/// The library crate name of a plugin file (`librlrt_cartpole.so` → `rlrt_cartpole`).
fn crate_name(file: &Path) -> String {
    let name = file.file_name().and_then(|n| n.to_str()).unwrap_or("");
    let stem = name
        .strip_prefix(std::env::consts::DLL_PREFIX)
        .unwrap_or(name);
    let stem = stem
        .strip_suffix(std::env::consts::DLL_SUFFIX)
        .unwrap_or(stem);
    stem.to_string()
}

/// Loads `file`, checks its declaration, and lets it register into `registry` as `name`.
pub fn load(name: &str, file: &Path, registry: &mut Registry) -> Result<LoadedPlugin, PluginError> {
    let declaration = open_and_check(file)?;
    // SAFETY: the declaration passed every check, so its layout and strings are this host's.
    let (package, version) = unsafe { (declaration.name.as_str(), declaration.version.as_str()) };
    let mut registrar = Registrar::new(
        registry,
        name,
        tracing::dispatcher::get_default(|d| d.clone()),
    );
    (declaration.register)(&mut registrar).map_err(|message| PluginError::Register {
        file: file.to_path_buf(),
        message,
    })?;
    tracing::debug!(plugin = name, file = %file.display(), "loaded plugin");
    Ok(LoadedPlugin {
        name: name.to_string(),
        package: package.into(),
        version: version.into(),
        file: file.to_path_buf(),
    })
}

/// The build command of this host's profile, for fixes.
fn build_command() -> &'static str {
    if plugin::BUILD_PROFILE.starts_with("release") {
        "cargo build --release"
    } else {
        "cargo build"
    }
}

/// How to rebuild a plugin that does not match.
fn rebuild_fix() -> String {
    let build = build_command();
    format!(
        "rebuild the plugin with the same toolchain, profile and rlrt sources as this rlrt \
         (in this workspace: `{build}`; out of tree: `{build}` in the plugin's directory, with its \
         rlrt-core path dependency pointing at this checkout)"
    )
}

/// Checks a plugin file without loading it and returns its manifest: an ELF shared library of
/// this machine's class and byte order, every segment and section inside the file, an rlrt
/// manifest that matches this host, and the declaration symbol `rlrt_plugin_<crate name>`.
pub fn inspect(file: &Path) -> Result<Manifest, PluginError> {
    let malformed = |reason: String| PluginError::Malformed {
        file: file.to_path_buf(),
        reason,
    };
    let f = std::fs::File::open(file).map_err(|e| PluginError::Open {
        file: file.to_path_buf(),
        reason: e.to_string(),
    })?;
    let len = f
        .metadata()
        .map_err(|e| malformed(format!("cannot read its size: {e}")))?
        .len();
    let cache = object::ReadCache::new(f);
    let elf = object::File::parse(&cache).map_err(|e| {
        malformed(format!(
            "not a well-formed ELF shared library ({e}; the file has {len} bytes: truncated?)"
        ))
    })?;
    if elf.format() != object::BinaryFormat::Elf
        || elf.kind() != object::ObjectKind::Dynamic
        || elf.is_64() != cfg!(target_pointer_width = "64")
        || elf.is_little_endian() != cfg!(target_endian = "little")
    {
        return Err(malformed(format!(
            "not a {}-bit {}-endian ELF shared library (it is {:?} {:?}, {})",
            usize::BITS,
            if cfg!(target_endian = "little") {
                "little"
            } else {
                "big"
            },
            elf.format(),
            elf.kind(),
            if elf.is_64() { "64-bit" } else { "32-bit" },
        )));
    }
    let outside = |what: String, (offset, size): (u64, u64)| {
        offset
            .checked_add(size)
            .is_none_or(|end| end > len)
            .then(|| {
                malformed(format!(
                    "{what} ends at byte {} but the file has {len} bytes (truncated?)",
                    offset.saturating_add(size)
                ))
            })
    };
    for (i, segment) in elf.segments().enumerate() {
        if let Some(e) = outside(format!("segment {i}"), segment.file_range()) {
            return Err(e);
        }
    }
    for section in elf.sections() {
        let name = section.name().unwrap_or("?").to_string();
        if let Some(range) = section.file_range() {
            if let Some(e) = outside(format!("section `{name}`"), range) {
                return Err(e);
            }
        }
    }
    let not_a_plugin = |missing: String| PluginError::NotAPlugin {
        file: file.to_path_buf(),
        missing,
    };
    let section = elf
        .section_by_name(plugin::MANIFEST_SECTION)
        .ok_or_else(|| not_a_plugin(format!("`{}` manifest section", plugin::MANIFEST_SECTION)))?;
    let bytes = section.data().map_err(|e| {
        malformed(format!(
            "its `{}` section cannot be read: {e}",
            plugin::MANIFEST_SECTION
        ))
    })?;
    let manifest = Manifest::parse(bytes).map_err(|reason| PluginError::Mismatch {
        file: file.to_path_buf(),
        what: format!(
            "its `{}` manifest is unreadable: {reason}",
            plugin::MANIFEST_SECTION
        ),
        fix: rebuild_fix(),
    })?;
    if let Some((what, theirs, ours)) = manifest.differences().into_iter().next() {
        return Err(PluginError::Mismatch {
            file: file.to_path_buf(),
            what: format!("{what} differs: plugin has `{theirs}`, rlrt has `{ours}`"),
            fix: rebuild_fix(),
        });
    }
    let symbol = plugin::declaration_symbol(&crate_name(file));
    if !elf
        .dynamic_symbols()
        .any(|s| s.is_definition() && s.name_bytes().is_ok_and(|n| n == symbol.as_bytes()))
    {
        return Err(not_a_plugin(format!("exported `{symbol}` declaration")));
    }
    Ok(manifest)
}

/// Checks the file ([`inspect`]), opens the library (never to be closed) and checks its
/// declaration field by field.
fn open_and_check(file: &Path) -> Result<&'static PluginDeclaration, PluginError> {
    inspect(file)?;
    // SAFETY: the file passed `inspect`: a well-formed library built by this toolchain from these
    // core sources, whose initialisers are Rust's own.
    let lib = unsafe { libloading::Library::new(file) }.map_err(|e| PluginError::Open {
        file: file.to_path_buf(),
        reason: std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string()),
    })?;
    let lib: &'static libloading::Library = Box::leak(Box::new(lib));
    let symbol = plugin::declaration_symbol(&crate_name(file));
    // SAFETY: we only take the symbol's address; it is read as raw bytes until checked.
    let ptr: *const u8 = match unsafe { lib.get::<*const u8>(symbol.as_bytes()) } {
        Ok(sym) => *sym,
        Err(_) => {
            return Err(PluginError::NotAPlugin {
                file: file.to_path_buf(),
                missing: format!("exported `{symbol}` declaration"),
            })
        }
    };
    let mismatch = |what: String, fix: &str| PluginError::Mismatch {
        file: file.to_path_buf(),
        what,
        fix: fix.into(),
    };
    let rebuild = rebuild_fix();
    let rebuild = rebuild.as_str();
    // SAFETY: the first 16 bytes of every declaration version are magic, version and size.
    let (magic, version, size) = unsafe {
        let magic = std::ptr::read_unaligned(ptr as *const [u8; 8]);
        let version = std::ptr::read_unaligned(ptr.add(8) as *const u32);
        let size = std::ptr::read_unaligned(ptr.add(12) as *const u32);
        (magic, version, size)
    };
    if magic != MAGIC {
        return Err(mismatch(
            format!("`{symbol}` does not start with the rlrt magic number"),
            rebuild,
        ));
    }
    if version != DECLARATION_VERSION || size as usize != std::mem::size_of::<PluginDeclaration>() {
        return Err(mismatch(
            format!(
                "declaration layout version {version} ({size} bytes), this rlrt reads version {DECLARATION_VERSION} ({} bytes)",
                std::mem::size_of::<PluginDeclaration>()
            ),
            rebuild,
        ));
    }
    // SAFETY: magic, layout version and size match, so the struct layout is ours.
    let decl: &'static PluginDeclaration = unsafe { &*(ptr as *const PluginDeclaration) };
    // SAFETY: the library stays loaded for the life of the process.
    let field = |s: &rlrt_core::plugin::StaticStr| unsafe { s.as_str() };
    let checks = [
        ("rustc", field(&decl.rustc), plugin::RUSTC_VERSION),
        (
            "framework version",
            field(&decl.framework_version),
            plugin::FRAMEWORK_VERSION,
        ),
        ("build profile", field(&decl.profile), plugin::BUILD_PROFILE),
        (
            "framework ABI fingerprint",
            field(&decl.abi_fingerprint),
            plugin::ABI_FINGERPRINT,
        ),
    ];
    for (what, theirs, ours) in checks {
        if theirs != ours {
            return Err(mismatch(
                format!("{what} differs: plugin has `{theirs}`, rlrt has `{ours}`"),
                rebuild,
            ));
        }
    }
    Ok(decl)
}
