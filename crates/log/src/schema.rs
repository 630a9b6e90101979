//! The schemas of the log: the protobuf messages generated from
//! `proto/standstill_log.proto`, the descriptor set embedded as MCAP schema data, and
//! the JSON schema of the events channel.

/// The protobuf messages of the per-tick channels, generated at build time from
/// `proto/standstill_log.proto` (protox + prost-build, no system `protoc`).
///
/// Every `double` is `optional` in the .proto so that `-0.0` survives the wire (proto3
/// drops a plain scalar equal to its default); in Rust those fields are `Option<f64>`,
/// always `Some` in logs this crate writes.
#[allow(clippy::all, clippy::pedantic, clippy::unwrap_used)]
pub mod proto {
    include!(concat!(env!("OUT_DIR"), "/standstill.log.rs"));
}

/// The serialized `google.protobuf.FileDescriptorSet` of `standstill_log.proto`: the
/// schema data of every protobuf channel, which is what Foxglove and the Python
/// `mcap-protobuf-support` decoder build their message classes from.
pub const FILE_DESCRIPTOR_SET: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/standstill_log.fds"));

/// MCAP schema encoding of the per-tick channels.
pub const SCHEMA_ENCODING_PROTOBUF: &str = "protobuf";
/// MCAP message encoding of the per-tick channels.
pub const MESSAGE_ENCODING_PROTOBUF: &str = "protobuf";
/// MCAP schema encoding of the events channel.
pub const SCHEMA_ENCODING_JSONSCHEMA: &str = "jsonschema";
/// MCAP message encoding of the events channel.
pub const MESSAGE_ENCODING_JSON: &str = "json";

/// Schema name (the full protobuf message name) of the `/sensor` channel.
pub const SCHEMA_SENSOR: &str = "standstill.log.SensorSample";
/// Schema name of the `/command` channel.
pub const SCHEMA_COMMAND: &str = "standstill.log.MotorCommand";
/// Schema name of the `/controller` channel.
pub const SCHEMA_CONTROLLER: &str = "standstill.log.ControllerState";
/// Schema name of the `/timing` channel.
pub const SCHEMA_TIMING: &str = "standstill.log.Timing";
/// Schema name of the `/raw` channel.
pub const SCHEMA_RAW: &str = "standstill.log.RawSensorSample";
/// Schema name of the `/estimate` channel.
pub const SCHEMA_ESTIMATE: &str = "standstill.log.Estimate";
/// Schema name of the `/stats` channel.
pub const SCHEMA_STATS: &str = "standstill.log.Stats";
/// Schema name of the `/events` channel (a JSON schema, not a protobuf message).
pub const SCHEMA_EVENT: &str = "standstill.log.Event";

/// The JSON schema of one `/events` message: `{"stamp_ns": u64, "kind": string,
/// "detail": any JSON}`.
pub const EVENT_JSON_SCHEMA: &str = r#"{
  "title": "standstill.log.Event",
  "description": "A low-rate event of standstilld: start-up info, a mode change, a fault, shutdown.",
  "type": "object",
  "properties": {
    "stamp_ns": {"type": "integer", "minimum": 0, "description": "CLOCK_MONOTONIC, ns"},
    "kind": {"type": "string", "description": "what happened, e.g. startup, mode, fault"},
    "detail": {"description": "the event's data, any JSON value"}
  },
  "required": ["stamp_ns", "kind", "detail"]
}"#;
