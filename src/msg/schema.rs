//! The schema records embedded in logs: for each message, a binary
//! FileDescriptorSet holding its `.proto` file and everything it imports, as
//! `protoc --include_imports --descriptor_set_out` would write it.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::OnceLock;

use prost::Message as _;
use prost_types::{FileDescriptorProto, FileDescriptorSet};

/// MCAP schema and message encoding for protobuf.
pub const PROTOBUF_ENCODING: &str = "protobuf";

static DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/descriptor_set.bin"));

/// The schema set could not serve a message name.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    #[error("neither a .proto file in schemas/ nor Foxglove's schemas define message {name:?}")]
    UnknownMessage { name: String },
}

/// The FileDescriptorSet of every file in `schemas/`, with imports.
pub fn descriptor_set() -> &'static [u8] {
    DESCRIPTOR_SET
}

fn files() -> &'static BTreeMap<String, FileDescriptorProto> {
    static FILES: OnceLock<BTreeMap<String, FileDescriptorProto>> = OnceLock::new();
    FILES.get_or_init(|| {
        // The set is produced by our own build script, so it always decodes;
        // an empty map would surface as UnknownMessage errors, never a panic.
        let set = FileDescriptorSet::decode(DESCRIPTOR_SET).unwrap_or_default();
        set.file.into_iter().map(|f| (f.name().to_owned(), f)).collect()
    })
}

fn file_defining(full_name: &str) -> Option<&'static FileDescriptorProto> {
    files().values().find(|f| {
        let package = f.package();
        f.message_type.iter().any(|m| {
            let name = if package.is_empty() {
                m.name().to_owned()
            } else {
                format!("{package}.{}", m.name())
            };
            name == full_name
        })
    })
}

/// Schema record data for the message `full_name` (for example
/// `mi20.v1.Snapshot`): a FileDescriptorSet of its file and all files it
/// imports, dependencies first.
pub fn schema_data(full_name: &str) -> Result<Vec<u8>, SchemaError> {
    static CACHE: OnceLock<std::sync::Mutex<BTreeMap<String, Vec<u8>>>> = OnceLock::new();
    let cache = CACHE.get_or_init(Default::default);
    if let Ok(cache) = cache.lock()
        && let Some(data) = cache.get(full_name)
    {
        return Ok(data.clone());
    }
    let Some(root) = file_defining(full_name) else {
        return foxglove_schema(full_name).ok_or_else(|| SchemaError::UnknownMessage { name: full_name.to_owned() });
    };
    let mut ordered = Vec::new();
    let mut seen = BTreeSet::new();
    push_with_deps(root, &mut seen, &mut ordered);
    let data = FileDescriptorSet { file: ordered }.encode_to_vec();
    if let Ok(mut cache) = cache.lock() {
        cache.insert(full_name.to_owned(), data.clone());
    }
    Ok(data)
}

fn push_with_deps(
    file: &FileDescriptorProto,
    seen: &mut BTreeSet<String>,
    out: &mut Vec<FileDescriptorProto>,
) {
    if !seen.insert(file.name().to_owned()) {
        return;
    }
    for dep in &file.dependency {
        if let Some(dep_file) = files().get(dep) {
            push_with_deps(dep_file, seen, out);
        }
    }
    out.push(file.clone());
}

/// The display schemas ([`crate::display`]), as the official `foxglove`
/// crate ships them: Foxglove's own descriptor sets, not copies.
fn foxglove_schema(name: &str) -> Option<Vec<u8>> {
    use foxglove::messages::{FrameTransforms, ImageAnnotations, Log, PointCloud, SceneUpdate};
    use foxglove::Encode;
    let schema = match name {
        "foxglove.SceneUpdate" => SceneUpdate::get_schema(),
        "foxglove.FrameTransforms" => FrameTransforms::get_schema(),
        "foxglove.ImageAnnotations" => ImageAnnotations::get_schema(),
        "foxglove.Log" => Log::get_schema(),
        "foxglove.PointCloud" => PointCloud::get_schema(),
        _ => None,
    };
    schema.map(|s| s.data.into_owned())
}
