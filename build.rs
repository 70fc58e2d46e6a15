//! Build script: the table of the exact elastica that `physics::elastica` evaluates (see
//! `build_support/elastica_table.rs`).

#[path = "build_support/elastica_table.rs"]
mod elastica_table;

use std::path::PathBuf;

fn main() {
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    println!("cargo:rerun-if-changed=build_support");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/physics/elastica/exact.rs");
    elastica_table::write_table(&out_dir).expect("generate the elastica table");
}
