//! Finding the user's Python, starting the embedded interpreter with that Python's packages
//! visible, and importing the bridge module (which imports `gymnasium`).
//!
//! The interpreter is libpython, linked into this plugin; the user's Python (`RLRT_PYTHON`, the
//! active virtual environment, ...) is asked for its `sys.path` and site directories, which the
//! embedded interpreter then uses. Both must be the same Python version.

use pyo3::prelude::*;
use pyo3::types::PyModule;
use serde::Deserialize;
use std::ffi::CString;
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// The Python version libpython was built for (`3.11`), from the build script.
pub const EMBEDDED_VERSION: &str = env!("RLRT_GYMNASIUM_PYTHON_VERSION");
/// The interpreter the plugin was built against (may be empty).
const BUILD_PYTHON: &str = env!("RLRT_GYMNASIUM_BUILD_PYTHON");

/// Where the chosen interpreter came from, for messages.
#[derive(Debug, Clone)]
pub struct Chosen {
    /// The interpreter.
    pub python: PathBuf,
    /// How it was chosen (`RLRT_PYTHON`, `VIRTUAL_ENV=/x/venv`, ...).
    pub origin: String,
}

/// What the chosen interpreter says about itself.
#[derive(Debug, Deserialize)]
struct Layout {
    version: (u32, u32),
    path: Vec<String>,
    site: Vec<String>,
    prefix: String,
    exec_prefix: String,
    executable: String,
}

const LAYOUT_SCRIPT: &str = r#"
import json, site, sys
dirs = []
try:
    dirs += site.getsitepackages()
except Exception:
    pass
if site.ENABLE_USER_SITE:
    dirs.append(site.getusersitepackages())
print(json.dumps({"version": list(sys.version_info[:2]), "path": sys.path[1:], "site": dirs,
    "prefix": sys.prefix, "exec_prefix": sys.exec_prefix, "executable": sys.executable}))
"#;

const CONFIGURE: &str = r#"
import json, os, site, sys
def configure(layout_json):
    layout = json.loads(layout_json)
    sys.path[:] = layout["path"]
    for d in layout["site"]:
        if os.path.isdir(d):
            site.addsitedir(d)
    sys.executable = layout["executable"]
    sys.prefix = layout["prefix"]
    sys.exec_prefix = layout["exec_prefix"]
"#;

/// The interpreter to use: `RLRT_PYTHON`, else the active virtual environment's (`VIRTUAL_ENV`,
/// then `CONDA_PREFIX`), else the one the plugin was built against, else `python3` on `PATH`.
pub fn choose() -> Chosen {
    if let Some(p) = std::env::var_os("RLRT_PYTHON").filter(|p| !p.is_empty()) {
        return Chosen {
            python: PathBuf::from(p),
            origin: "RLRT_PYTHON".into(),
        };
    }
    for var in ["VIRTUAL_ENV", "CONDA_PREFIX"] {
        if let Some(dir) = std::env::var_os(var).filter(|p| !p.is_empty()) {
            let dir = PathBuf::from(dir);
            for name in ["bin/python", "bin/python3"] {
                if dir.join(name).exists() {
                    return Chosen {
                        python: dir.join(name),
                        origin: format!("{var}={}", dir.display()),
                    };
                }
            }
        }
    }
    if !BUILD_PYTHON.is_empty() && std::path::Path::new(BUILD_PYTHON).exists() {
        return Chosen {
            python: PathBuf::from(BUILD_PYTHON),
            origin: "the Python rlrt-gymnasium was built with (no RLRT_PYTHON, no active virtual environment)".into(),
        };
    }
    Chosen {
        python: PathBuf::from("python3"),
        origin: "`python3` on PATH (no RLRT_PYTHON, no active virtual environment)".into(),
    }
}

/// How to point rlrt at another interpreter, for messages.
const CHOOSE_HINT: &str =
    "activate a virtual environment that has it, or set RLRT_PYTHON=/path/to/python";

fn layout(chosen: &Chosen) -> Result<Layout, String> {
    let out = Command::new(&chosen.python)
        .arg("-c")
        .arg(LAYOUT_SCRIPT)
        .output()
        .map_err(|e| {
            format!(
                "the Gymnasium plugin needs Python {EMBEDDED_VERSION} with `gymnasium` installed, \
                 but {} (from {}) could not be run: {e}; {CHOOSE_HINT}",
                chosen.python.display(),
                chosen.origin
            )
        })?;
    if !out.status.success() {
        return Err(format!(
            "{} (from {}) failed to report its sys.path ({}): {}",
            chosen.python.display(),
            chosen.origin,
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let layout: Layout = serde_json::from_str(text.trim()).map_err(|e| {
        format!(
            "{} (from {}) printed an unexpected answer about its sys.path ({e}): {}",
            chosen.python.display(),
            chosen.origin,
            text.trim()
        )
    })?;
    let version = format!("{}.{}", layout.version.0, layout.version.1);
    if version != EMBEDDED_VERSION {
        return Err(format!(
            "{} (from {}) is Python {version}, but the Gymnasium plugin embeds Python \
             {EMBEDDED_VERSION}: use a Python {EMBEDDED_VERSION} environment, or rebuild the plugin \
             for this one with `PYO3_PYTHON={} cargo build -p rlrt-gymnasium`",
            chosen.python.display(),
            chosen.origin,
            chosen.python.display()
        ));
    }
    Ok(layout)
}

/// Makes the already loaded libpython's symbols global, so that the C extension modules Python
/// loads later (NumPy, Box2D, the standard library's own) resolve them: the host opened this
/// plugin with `RTLD_LOCAL`, which hides them.
fn make_libpython_global() -> Result<(), String> {
    // SAFETY: dladdr reads the loader's tables for an address inside a loaded library; dlopen with
    // RTLD_NOLOAD only changes the flags of a library that is already loaded (it is: this plugin
    // links it), and the name it is given is the loader's own NUL-terminated path.
    unsafe {
        let mut info: libc::Dl_info = std::mem::zeroed();
        let symbol = pyo3::ffi::Py_IsInitialized as *const libc::c_void;
        if libc::dladdr(symbol, &mut info) == 0 || info.dli_fname.is_null() {
            return Err("could not find which libpython this plugin loaded (dladdr failed)".into());
        }
        let handle = libc::dlopen(
            info.dli_fname,
            libc::RTLD_NOW | libc::RTLD_GLOBAL | libc::RTLD_NOLOAD,
        );
        if handle.is_null() {
            let name = std::ffi::CStr::from_ptr(info.dli_fname).to_string_lossy();
            return Err(format!(
                "could not make {name}'s symbols global for Python's extension modules"
            ));
        }
    }
    Ok(())
}

fn start(chosen: &Chosen) -> Result<Py<PyModule>, String> {
    // SAFETY: Py_IsInitialized may be called at any time.
    let hosted = unsafe { pyo3::ffi::Py_IsInitialized() } != 0;
    // Inside a running Python (the plugin loaded from Python) that Python's packages are used.
    let (executable, origin) = if hosted {
        ("the running Python".to_string(), "the process".to_string())
    } else {
        let layout = layout(chosen)?;
        make_libpython_global()?;
        Python::initialize();
        configure(&layout)?;
        (layout.executable, chosen.origin.clone())
    };
    Python::attach(|py| -> Result<Py<PyModule>, String> {
        let bridge =
            module(py, include_str!("bridge.py"), "rlrt_gymnasium_bridge").map_err(|e| {
                let what = if e.is_instance_of::<pyo3::exceptions::PyImportError>(py) {
                    "is missing a package"
                } else {
                    "failed to import the plugin's bridge"
                };
                format!(
                    "{} (from {}) {what}: {e}; install Gymnasium into it with `{} -m pip install \
                 gymnasium` (CarRacing and LunarLander need `\"gymnasium[box2d]\"`, Atari \
                 `ale-py`, MuJoCo `\"gymnasium[mujoco]\"`), or {CHOOSE_HINT}",
                    executable, origin, executable
                )
            })?;
        Ok(bridge.unbind())
    })
}

/// Gives the embedded interpreter the chosen Python's `sys.path` (its `.pth` files processed).
fn configure(layout: &Layout) -> Result<(), String> {
    Python::attach(|py| -> Result<(), String> {
        let configure = module(py, CONFIGURE, "rlrt_gymnasium_configure")
            .map_err(|e| format!("could not set up the embedded Python: {e}"))?;
        let layout_json = serde_json::json!({
            "path": layout.path,
            "site": layout.site,
            "prefix": layout.prefix,
            "exec_prefix": layout.exec_prefix,
            "executable": layout.executable,
        })
        .to_string();
        configure
            .call_method1("configure", (layout_json,))
            .map_err(|e| {
                format!(
                    "could not give the embedded Python {}'s sys.path: {e}",
                    layout.executable
                )
            })?;
        Ok(())
    })
}

fn module<'py>(py: Python<'py>, code: &str, name: &str) -> PyResult<Bound<'py, PyModule>> {
    let cstr = |s: &str| CString::new(s).expect("no NUL in the plugin's own Python code");
    let file = format!("<{name}>");
    PyModule::from_code(py, &cstr(code), &cstr(&file), &cstr(name))
}

/// The bridge module (`bridge.py`), the interpreter started on first use; the same error for
/// every call when Python or Gymnasium cannot be found.
pub fn bridge() -> Result<&'static Py<PyModule>, String> {
    static BRIDGE: OnceLock<Result<Py<PyModule>, String>> = OnceLock::new();
    BRIDGE
        .get_or_init(|| start(&choose()))
        .as_ref()
        .map_err(Clone::clone)
}

/// A Python exception as one line (`ValueError: ...`), with the innermost frames of its
/// traceback when it has one.
pub fn describe_error(py: Python<'_>, e: &PyErr) -> String {
    let mut text = e.to_string();
    if let Some(tb) = e.traceback(py).and_then(|tb| tb.format().ok()) {
        let lines: Vec<&str> = tb.lines().filter(|l| !l.trim().is_empty()).collect();
        let tail = &lines[lines.len().saturating_sub(6)..];
        if !tail.is_empty() {
            text += &format!(" (traceback, innermost last:\n{})", tail.join("\n"));
        }
    }
    text
}
