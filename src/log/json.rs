//! Messages as JSON, decoded through the schema each channel carries: a
//! protobuf channel by the FileDescriptorSet in its schema record (so the
//! channels of other programs decode as well as mi20's), a JSON channel as
//! its text. For `mi20 cat --json`.
//!
//! The mapping is proto3's JSON mapping with the field names as the .proto
//! writes them, every field present (a field at its default is written,
//! so robot 0 is not a missing robot id; an unset message field is null),
//! 64-bit integers as numbers, enums by name, bytes as base64 and
//! non-finite floats as the strings "NaN", "Infinity" and "-Infinity".

use std::collections::BTreeMap;

use base64::Engine as _;
use prost_reflect::{DescriptorPool, DynamicMessage, Kind, MapKey, MessageDescriptor, ReflectMessage as _, Value};
use serde_json::{json, Map, Value as Json};

use super::{ChannelInfo, RawMessage};

/// Decodes messages, keeping each channel's descriptor once built.
#[derive(Default)]
pub struct JsonDecoder {
    descriptors: BTreeMap<u16, Result<MessageDescriptor, String>>,
}

impl JsonDecoder {
    /// The message's content as JSON, or why it is not decoded.
    pub fn decode(&mut self, raw: &RawMessage<'_>) -> Result<Json, String> {
        let c = raw.channel;
        match c.message_encoding.as_str() {
            "protobuf" => {
                let desc = self.descriptors.entry(c.id).or_insert_with(|| descriptor(c)).clone()?;
                let msg = DynamicMessage::decode(desc, raw.data).map_err(|e| format!("does not decode as {}: {e}", c.schema_name))?;
                Ok(message(&msg))
            }
            "json" => serde_json::from_slice(raw.data).map_err(|e| format!("is not JSON: {e}")),
            other => Err(format!("message encoding {other:?} is not decoded (protobuf and json are)")),
        }
    }
}

fn descriptor(c: &ChannelInfo) -> Result<MessageDescriptor, String> {
    if c.schema_encoding != "protobuf" {
        return Err(format!("schema encoding {:?} is not a protobuf descriptor set", c.schema_encoding));
    }
    let pool = DescriptorPool::decode(c.schema_data.as_slice()).map_err(|e| format!("schema {}: {e}", c.schema_name))?;
    pool.get_message_by_name(&c.schema_name).ok_or_else(|| format!("schema {} does not define the message it names", c.schema_name))
}

fn message(msg: &DynamicMessage) -> Json {
    let mut out = Map::new();
    for field in msg.descriptor().fields() {
        let v = if field.kind().as_message().is_some() && !field.is_list() && !field.is_map() && !msg.has_field(&field) {
            Json::Null
        } else {
            value(&msg.get_field(&field), &field.kind())
        };
        out.insert(field.name().to_owned(), v);
    }
    Json::Object(out)
}

fn value(v: &Value, kind: &Kind) -> Json {
    match v {
        Value::Bool(b) => json!(b),
        Value::I32(n) => json!(n),
        Value::I64(n) => json!(n),
        Value::U32(n) => json!(n),
        Value::U64(n) => json!(n),
        Value::F32(x) => float(f64::from(*x)),
        Value::F64(x) => float(*x),
        Value::String(s) => json!(s),
        Value::Bytes(b) => json!(base64::engine::general_purpose::STANDARD.encode(b)),
        Value::EnumNumber(n) => match kind.as_enum().and_then(|e| e.get_value(*n)) {
            Some(e) => json!(e.name()),
            None => json!(n),
        },
        Value::Message(m) => message(m),
        Value::List(items) => Json::Array(items.iter().map(|i| value(i, kind)).collect()),
        Value::Map(entries) => {
            let value_kind = kind.as_message().map(|m| m.map_entry_value_field().kind());
            Json::Object(
                entries
                    .iter()
                    .map(|(k, v)| (key(k), value_kind.as_ref().map_or(Json::Null, |vk| value(v, vk))))
                    .collect(),
            )
        }
    }
}

fn key(k: &MapKey) -> String {
    match k {
        MapKey::Bool(b) => b.to_string(),
        MapKey::I32(n) => n.to_string(),
        MapKey::I64(n) => n.to_string(),
        MapKey::U32(n) => n.to_string(),
        MapKey::U64(n) => n.to_string(),
        MapKey::String(s) => s.clone(),
    }
}

fn float(x: f64) -> Json {
    match serde_json::Number::from_f64(x) {
        Some(n) => Json::Number(n),
        None if x.is_nan() => json!("NaN"),
        None => json!(if x > 0.0 { "Infinity" } else { "-Infinity" }),
    }
}
