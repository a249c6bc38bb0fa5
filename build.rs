//! Build script: compiles the Foxglove and posefix `.proto` files under `schemas/foxglove/` into
//! binary `FileDescriptorSet`s in `OUT_DIR` (pure Rust, through `protox`; no `protoc` needed),
//! which `src/codec/foxglove/proto.rs` embeds. One set per message, holding its file and every
//! file it imports (google/protobuf/timestamp.proto included), as MCAP Schema records want it,
//! and one set holding all of them.

use std::path::{Path, PathBuf};

/// (schema name, file relative to schemas/foxglove/).
const MESSAGES: &[(&str, &str)] = &[
    ("foxglove.LaserScan", "foxglove/LaserScan.proto"),
    ("foxglove.PoseInFrame", "foxglove/PoseInFrame.proto"),
    ("foxglove.PosesInFrame", "foxglove/PosesInFrame.proto"),
    ("foxglove.FrameTransform", "foxglove/FrameTransform.proto"),
    ("foxglove.FrameTransforms", "foxglove/FrameTransforms.proto"),
    ("foxglove.Pose", "foxglove/Pose.proto"),
    ("foxglove.Vector3", "foxglove/Vector3.proto"),
    ("foxglove.Quaternion", "foxglove/Quaternion.proto"),
    ("posefix.Alignment", "posefix/Alignment.proto"),
    ("foxglove.SceneUpdate", "foxglove/SceneUpdate.proto"),
];

fn compile(include: &Path, files: &[&str]) -> Vec<u8> {
    let mut compiler = protox::Compiler::new([include])
        .unwrap_or_else(|e| panic!("protox include path {}: {e}", include.display()));
    compiler.include_imports(true).include_source_info(false);
    compiler
        .open_files(files)
        .unwrap_or_else(|e| panic!("compiling {files:?} under {}: {e:?}", include.display()));
    compiler.encode_file_descriptor_set()
}

fn main() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let include = root.join("schemas").join("foxglove");
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("OUT_DIR"));
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=schemas/foxglove");
    for (name, file) in MESSAGES {
        let bytes = compile(&include, &[file]);
        std::fs::write(out.join(format!("{name}.fds")), bytes).expect("write FileDescriptorSet");
    }
    let all: Vec<&str> = MESSAGES.iter().map(|(_, f)| *f).collect();
    std::fs::write(out.join("all.fds"), compile(&include, &all)).expect("write FileDescriptorSet");
}
