//! Test library: not an rlrt plugin (no manifest, no declaration), with an initialiser that runs
//! when the library is loaded and writes the file named by `RLRT_TEST_FOREIGN_MARK`. The host must
//! refuse it from the file alone, so the mark file is never written.

/// Runs when the library is loaded (an entry of `.init_array`).
extern "C" fn mark_loaded() {
    if let Some(path) = std::env::var_os("RLRT_TEST_FOREIGN_MARK") {
        let _ = std::fs::write(path, "the foreign library's initialiser ran\n");
    }
}

#[used]
#[link_section = ".init_array"]
static INITIALISER: extern "C" fn() = mark_loaded;
