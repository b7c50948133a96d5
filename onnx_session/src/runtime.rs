//! Finding the ONNX Runtime shared library (ort's `load-dynamic`): the library ships in the
//! `onnxruntime` wheel of the project's Python environment (`.venv`, pinned in
//! `tests/requirements.txt`), so the user sets nothing and nothing is downloaded.
//!
//! Order: the `model_runtime` parameter (a library file, or a directory searched as below);
//! else `ORT_DYLIB_PATH`; else `<root>/.venv/lib/python3*/site-packages/onnxruntime/capi/
//! libonnxruntime.so.1.*` for each root: the current directory and its ancestors, the
//! executable's directory and its ancestors, and the source tree this crate was built from.

use std::path::{Path, PathBuf};

/// The runtime library was not found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("ONNX Runtime library not found; looked at: {}. Install the pinned onnxruntime wheel into the repo's .venv (.venv/bin/pip install -r tests/requirements.txt), or set ORT_DYLIB_PATH or the model_runtime parameter to libonnxruntime.so.1.*", looked.join(", "))]
pub struct RuntimeNotFound {
    /// Every place looked at, in order.
    pub looked: Vec<String>,
}

/// The capi directories of onnxruntime wheels in a virtualenv at `venv`.
fn wheel_dirs(venv: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(venv.join("lib")) else {
        return out;
    };
    let mut pys: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python3"))
        })
        .collect();
    pys.sort();
    for py in pys {
        out.push(py.join("site-packages/onnxruntime/capi"));
    }
    out
}

/// The versioned `libonnxruntime.so.1.*` (newest name) in `dir`, if any.
pub fn library_in(dir: &Path) -> Option<PathBuf> {
    let mut libs: Vec<PathBuf> = std::fs::read_dir(dir)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.file_name().and_then(|n| n.to_str()).is_some_and(|n| {
                    n.starts_with("libonnxruntime.so.1.")
                        || n == "libonnxruntime.so"
                        || n == "libonnxruntime.dylib"
                })
        })
        .collect();
    libs.sort();
    libs.pop()
}

/// The default roots: current directory and executable directory with their ancestors,
/// then the source tree of this build.
pub fn default_roots() -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    let mut push_ancestors = |p: &Path| {
        for a in p.ancestors() {
            if !roots.iter().any(|r| r == a) {
                roots.push(a.to_owned());
            }
        }
    };
    if let Ok(cwd) = std::env::current_dir() {
        push_ancestors(&cwd);
    }
    if let Some(dir) = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_owned))
    {
        push_ancestors(&dir);
    }
    push_ancestors(Path::new(env!("CARGO_MANIFEST_DIR")));
    roots
}

/// Resolves the library: `override_path` (parameter), then `env_path` (`ORT_DYLIB_PATH`),
/// then the `.venv` of each root.
pub fn find_runtime(
    override_path: Option<&Path>,
    env_path: Option<&str>,
    roots: &[PathBuf],
) -> Result<PathBuf, RuntimeNotFound> {
    let mut looked = Vec::new();
    let explicit = override_path
        .map(|p| (p.to_owned(), "model_runtime"))
        .or_else(|| {
            env_path
                .filter(|s| !s.is_empty())
                .map(|s| (PathBuf::from(s), "ORT_DYLIB_PATH"))
        });
    if let Some((p, from)) = explicit {
        if p.is_file() {
            return Ok(p);
        }
        if p.is_dir() {
            if let Some(lib) = library_in(&p) {
                return Ok(lib);
            }
        }
        looked.push(format!("{} ({from})", p.display()));
        return Err(RuntimeNotFound { looked });
    }
    for root in roots {
        let venv = root.join(".venv");
        let dirs = wheel_dirs(&venv);
        if dirs.is_empty() {
            looked.push(format!(
                "{}/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.1.*",
                venv.display()
            ));
        }
        for d in dirs {
            if let Some(lib) = library_in(&d) {
                return Ok(lib);
            }
            looked.push(format!("{}/libonnxruntime.so.1.*", d.display()));
        }
    }
    Err(RuntimeNotFound { looked })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    #[test]
    fn finds_the_wheel_library_under_a_venv() {
        let t = tempfile::tempdir().unwrap();
        let capi = t
            .path()
            .join(".venv/lib/python3.11/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        std::fs::write(capi.join("libonnxruntime.so.1.32.0"), b"").unwrap();
        std::fs::write(capi.join("libonnxruntime_providers_shared.so"), b"").unwrap();
        let lib =
            find_runtime(None, None, &[t.path().join("nothing"), t.path().to_owned()]).unwrap();
        assert_eq!(lib, capi.join("libonnxruntime.so.1.32.0"));
        // The parameter wins over ORT_DYLIB_PATH; a directory is searched.
        let lib = find_runtime(Some(&capi), Some("/nonexistent/lib.so"), &[]).unwrap();
        assert_eq!(lib, capi.join("libonnxruntime.so.1.32.0"));
    }

    #[test]
    fn not_found_names_every_place() {
        let t = tempfile::tempdir().unwrap();
        let e = find_runtime(None, None, &[t.path().to_owned()]).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(".venv/lib/python3*"), "{msg}");
        assert!(msg.contains("ORT_DYLIB_PATH"), "{msg}");
        let e = find_runtime(None, Some("/nonexistent/libonnxruntime.so.1.32.0"), &[]).unwrap_err();
        assert!(e
            .to_string()
            .contains("/nonexistent/libonnxruntime.so.1.32.0 (ORT_DYLIB_PATH)"));
    }
}
