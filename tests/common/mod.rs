//! What the Rust integration tests that drive the FMU binaries share: loading them.

use fmi2_slave::fmi::fmi2::binding::Fmi2Binding;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// The workspace root (this package is its `tests/` folder).
fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Where the FMU libraries are: `$FMU_LIB_DIR`, else the release folder of the target dir.
pub fn library_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("FMU_LIB_DIR") {
        return dir.into();
    }
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace().join("target"));
    target.join("release")
}

fn newest_source(dir: &Path) -> Option<(SystemTime, PathBuf)> {
    let mut newest: Option<(SystemTime, PathBuf)> = None;
    for entry in std::fs::read_dir(dir).ok()?.flatten() {
        let path = entry.path();
        let found = if path.is_dir() {
            newest_source(&path)
        } else {
            entry.metadata().ok()?.modified().ok().map(|t| (t, path))
        };
        if let Some(f) = found
            && newest.as_ref().is_none_or(|n| f.0 > n.0)
        {
            newest = Some(f);
        }
    }
    newest
}

/// Loads `lib<crate_name>.so`, failing clearly if it is missing and warning if the sources
/// (the physics, the FMI layer, the FMU crates) changed after it was built.
pub fn load(crate_name: &str) -> Fmi2Binding {
    let path = library_dir().join(format!("lib{crate_name}.so"));
    assert!(
        path.is_file(),
        "{} is missing: build the FMUs first (./build_fmu.sh, or cargo build --release --workspace)",
        path.display()
    );
    let built = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
    let newest = ["src", "fmi2", "fmus", "modelDescription"]
        .iter()
        .filter_map(|dir| newest_source(&workspace().join(dir)))
        .max_by_key(|(t, _)| *t);
    if let (Some(built), Some((changed, file))) = (built, newest)
        && changed > built
    {
        eprintln!(
            "warning: {} is older than {}: rebuild the FMUs (./build_fmu.sh) to test the current code",
            path.display(),
            file.display()
        );
    }
    // SAFETY: loading one of this product's FMU libraries, whose initializers are plain Rust.
    unsafe { Fmi2Binding::new(&path) }
        .unwrap_or_else(|e| panic!("cannot load {}: {e}", path.display()))
}
