//! Compiles `proto/standstill_log.proto` without a system `protoc`: protox parses it
//! into a `FileDescriptorSet`, prost-build generates the Rust types from that, and the
//! serialized set is written to `OUT_DIR` so the crate can embed it as the MCAP schema
//! data (what Foxglove and `mcap-protobuf-support` decode messages with).

use std::{env, fs, path::PathBuf};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto_file = "proto/standstill_log.proto";
    println!("cargo:rerun-if-changed={proto_file}");
    let out_dir = PathBuf::from(env::var("OUT_DIR")?);

    let mut compiler = protox::Compiler::new(["proto"])?;
    // The schema data readers get: the file and its imports (none today), without
    // source positions, which only make every log larger.
    compiler.include_imports(true).include_source_info(false);
    compiler.open_file(proto_file)?;
    fs::write(
        out_dir.join("standstill_log.fds"),
        compiler.encode_file_descriptor_set(),
    )?;

    // The generated code keeps the .proto's comments as doc comments, so keep the
    // source info for prost-build alone.
    let mut documented = protox::Compiler::new(["proto"])?;
    documented.include_imports(true).include_source_info(true);
    documented.open_file(proto_file)?;
    prost_build::Config::new().compile_fds(documented.file_descriptor_set())?;
    Ok(())
}
