//! Build script: turns each hand-written model description into Rust tables (see
//! `build_support/interface.rs`), so the XML stays the single source of the interface.

#[path = "build_support/elastica_table.rs"]
mod elastica_table;
#[path = "build_support/interface.rs"]
mod interface;

use std::path::{Path, PathBuf};

const MODELS: &[&str] = &["CompliantMechanism", "FeedbackLinearizingController"];

fn main() {
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed=build_support");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/physics/elastica/exact.rs");
    elastica_table::write_table(&out_dir).expect("generate the elastica table");
    for model in MODELS {
        let path = Path::new("modelDescription").join(format!("{model}.xml"));
        println!("cargo:rerun-if-changed={}", path.display());
        let xml = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        match interface::generate(&xml, &path.display().to_string()) {
            Ok(code) => std::fs::write(out_dir.join(format!("{model}.rs")), code)
                .expect("write generated interface"),
            Err(e) => panic!("{e}"),
        }
    }
}
