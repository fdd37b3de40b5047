//! Compiles `schemas/**/*.proto` with protox (pure Rust, no system `protoc`)
//! into prost types, and writes the FileDescriptorSet that each MCAP schema
//! record embeds. Never reads anything outside `schemas/`.

use std::path::{Path, PathBuf};

use prost::Message as _;

fn proto_files(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let mut entries: Vec<_> = std::fs::read_dir(dir)?.collect::<Result<_, _>>()?;
    entries.sort_by_key(|e| e.path());
    for entry in entries {
        let path = entry.path();
        if path.is_dir() {
            proto_files(&path, out)?;
        } else if path.extension().is_some_and(|e| e == "proto") {
            out.push(path);
        }
    }
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=schemas");
    let mut files = Vec::new();
    proto_files(Path::new("schemas"), &mut files)?;
    for file in &files {
        println!("cargo:rerun-if-changed={}", file.display());
    }
    let fds = protox::compile(&files, ["schemas"])?;
    let out_dir = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out_dir.join("descriptor_set.bin"), fds.encode_to_vec())?;
    prost_build::Config::new()
        // BTreeMap keeps any map field's bytes deterministic.
        .btree_map(["."])
        .enable_type_names()
        .compile_fds(fds)?;
    Ok(())
}
