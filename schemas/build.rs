//! Compiles `proto/` with protox (no system protoc) and writes the encoded
//! `FileDescriptorSet` next to the generated code, so binaries can embed it in
//! their recordings (MCAP schema encoding `protobuf`).

use prost::Message;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let protos = ["proto/slipstream/v1/slipstream.proto"];
    for p in &protos {
        println!("cargo:rerun-if-changed={p}");
    }
    let fds = protox::compile(protos, ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("slipstream_fds.bin"), fds.encode_to_vec())?;
    prost_build::Config::new()
        .enable_type_names()
        .btree_map(["."])
        .compile_fds(fds)?;
    Ok(())
}
