//! Finding and loading the ONNX Runtime library. `ort` is built with `load-dynamic`: the
//! library is opened at run time, once per process. `ort::init()` would open whatever
//! `ORT_DYLIB_PATH` names and panic when that fails, so the path is resolved and checked here
//! and handed to `ort::init_from`, whose failure is an error.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use ort::environment::Environment;

use crate::PolicyError;

/// The variable `ort` itself reads; also the second place looked in here.
pub const RUNTIME_ENV: &str = "ORT_DYLIB_PATH";

/// The library to load: `explicit` if given, else `$ORT_DYLIB_PATH`, else the
/// `onnxruntime/capi/libonnxruntime.so.1.*` of the cached test environment
/// (`$SWAN_VENV`, default `~/.cache/swan/venv`, made by `tools/python-env.sh`). A path that is
/// given must exist; no fallback hides a wrong one.
pub fn resolve_runtime_library(explicit: Option<&Path>) -> Result<PathBuf, PolicyError> {
    if let Some(p) = explicit.filter(|p| !p.as_os_str().is_empty()) {
        return existing(p, "runtime_library");
    }
    if let Some(p) = std::env::var_os(RUNTIME_ENV).filter(|v| !v.is_empty()) {
        return existing(Path::new(&p), RUNTIME_ENV);
    }
    let venv = std::env::var_os("SWAN_VENV")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/swan/venv")));
    let Some(venv) = venv else {
        return Err(PolicyError::RuntimeLibraryNotFound {
            tried: format!("no runtime_library, no {RUNTIME_ENV}, no SWAN_VENV or HOME"),
        });
    };
    let pattern = venv.join("lib/python*/site-packages/onnxruntime/capi/libonnxruntime.so.1.*");
    match venv_library(&venv) {
        Some(p) => Ok(p),
        None => Err(PolicyError::RuntimeLibraryNotFound {
            tried: format!(
                "no runtime_library, no {RUNTIME_ENV}, nothing matches {}",
                pattern.display()
            ),
        }),
    }
}

fn existing(p: &Path, from: &str) -> Result<PathBuf, PolicyError> {
    if p.is_file() {
        Ok(p.to_path_buf())
    } else {
        Err(PolicyError::RuntimeLibraryNotFound {
            tried: format!("{from} = {} (no such file)", p.display()),
        })
    }
}

/// `<venv>/lib/python*/site-packages/onnxruntime/capi/libonnxruntime.so.1.*`, the newest name
/// if there are several (the providers' `libonnxruntime_providers_shared.so` is not it).
fn venv_library(venv: &Path) -> Option<PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(venv.join("lib")).ok()?.flatten() {
        if !entry.file_name().to_string_lossy().starts_with("python") {
            continue;
        }
        let capi = entry.path().join("site-packages/onnxruntime/capi");
        let Ok(files) = std::fs::read_dir(&capi) else {
            continue;
        };
        for f in files.flatten() {
            if f.file_name()
                .to_string_lossy()
                .starts_with("libonnxruntime.so.1.")
            {
                found.push(f.path());
            }
        }
    }
    found.sort();
    found.pop()
}

/// The environment of the process and the library it runs on.
static LOADED: Mutex<Option<(PathBuf, Environment)>> = Mutex::new(None);

/// The ONNX Runtime library loaded in this process, if any.
pub fn loaded_runtime_library() -> Option<PathBuf> {
    LOADED
        .lock()
        .ok()
        .and_then(|g| g.as_ref().map(|(p, _)| p.clone()))
}

/// Loads `lib` (the first time) and returns the process's environment. The library cannot be
/// swapped once loaded: a later call with another path gets the loaded one, and says which.
pub(crate) fn environment(lib: &Path) -> Result<(Environment, PathBuf), PolicyError> {
    let mut guard = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some((path, env)) = guard.as_ref() {
        return Ok((env.clone(), path.clone()));
    }
    let fail = |message: String| PolicyError::RuntimeLibrary {
        path: lib.to_path_buf(),
        message,
    };
    let builder = ort::init_from(lib).map_err(|e| fail(e.to_string()))?;
    let env = builder
        .with_name("swan-weight-policy")
        .build()
        .map_err(|e| fail(e.to_string()))?;
    *guard = Some((lib.to_path_buf(), env.clone()));
    Ok((env, lib.to_path_buf()))
}
