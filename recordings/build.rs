//! Compiles `proto/mrl.proto` (the exact records' schema) with protox, a protobuf compiler in
//! Rust (no `protoc` on the machine needed), into the prost types (`$OUT_DIR/mrl.rs`) and the
//! FileDescriptorSet that each `mrl.*` MCAP channel carries as its schema
//! (`$OUT_DIR/mrl_descriptor_set.bin`).

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "proto/mrl.proto";
    println!("cargo:rerun-if-changed={proto}");
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    let mut compiler = protox::Compiler::new(["proto"])?;
    // No source info in the schema that every recording embeds: field names and types only.
    compiler.include_source_info(false).include_imports(true);
    compiler.open_file("mrl.proto")?;
    std::fs::write(
        out.join("mrl_descriptor_set.bin"),
        compiler.encode_file_descriptor_set(),
    )?;
    // The Rust types get the .proto's comments as doc comments.
    let mut with_docs = protox::Compiler::new(["proto"])?;
    with_docs.include_source_info(true);
    with_docs.open_file("mrl.proto")?;
    prost_build::Config::new()
        .out_dir(&out)
        .compile_fds(with_docs.file_descriptor_set())?;
    Ok(())
}
