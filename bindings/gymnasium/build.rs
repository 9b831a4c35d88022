//! Links libpython into the plugin and records which Python it embeds.
//!
//! PyO3 links libpython itself in a build of this crate alone; in a `cargo --workspace` build its
//! features are unified with the Python bindings' `extension-module`, which links none, so the
//! link lines are emitted here too (they are harmless twice). The rpath lets `dlopen` find a
//! libpython outside the linker's default directories (pyenv, conda, a built-from-source Python).

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=PYO3_PYTHON");
    let config = pyo3_build_config::get();
    println!(
        "cargo:rustc-env=RLRT_GYMNASIUM_PYTHON_VERSION={}.{}",
        config.version.major, config.version.minor
    );
    println!(
        "cargo:rustc-env=RLRT_GYMNASIUM_BUILD_PYTHON={}",
        config.executable.as_deref().unwrap_or("")
    );
    match (&config.lib_dir, &config.lib_name) {
        (Some(dir), Some(name))
            if config.shared
                && std::path::Path::new(dir)
                    .join(format!("lib{name}.so"))
                    .exists() =>
        {
            println!("cargo:rustc-link-search=native={dir}");
            println!("cargo:rustc-link-lib=dylib={name}");
            println!("cargo:rustc-link-arg-cdylib=-Wl,-rpath,{dir}");
            println!("cargo:rustc-env=RLRT_GYMNASIUM_LINKED=1");
        }
        _ => {
            println!("cargo:rustc-env=RLRT_GYMNASIUM_LINKED=0");
            println!(
                "cargo:warning=rlrt-gymnasium: no shared libpython was found (PyO3 found {}); the \
             plugin will not load. Install Python's development files (Debian: `apt-get install \
             libpython3-dev`) or point PYO3_PYTHON at a Python built with --enable-shared, then \
             rebuild",
                config.executable.as_deref().unwrap_or("no interpreter")
            )
        }
    }
}
