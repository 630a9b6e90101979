//! # standstill-log
//!
//! The one place that defines the daemon's MCAP log: channel names, the per-tick record
//! the control loop hands to its logger thread, the protobuf schemas, the writer the
//! logger thread uses and the reader the Python wheel uses. It lives apart from the
//! daemon so that the wheel can read logs without linking iceoryx2.
//!
//! ## The file
//!
//! | channel | message encoding | schema (encoding) |
//! |---|---|---|
//! | [`CHANNEL_SENSOR`] `/sensor` | protobuf | `standstill.log.SensorSample` (protobuf) |
//! | [`CHANNEL_COMMAND`] `/command` | protobuf | `standstill.log.MotorCommand` (protobuf) |
//! | [`CHANNEL_CONTROLLER`] `/controller` | protobuf | `standstill.log.ControllerState` (protobuf) |
//! | [`CHANNEL_TIMING`] `/timing` | protobuf | `standstill.log.Timing` (protobuf) |
//! | [`CHANNEL_RAW`] `/raw` | protobuf | `standstill.log.RawSensorSample` (protobuf), raw mode |
//! | [`CHANNEL_ESTIMATE`] `/estimate` | protobuf | `standstill.log.Estimate` (protobuf), raw mode |
//! | [`CHANNEL_RAW_SAMPLES`] `/raw_samples` | protobuf | `standstill.log.RawSensorSample` (protobuf), raw mode: every sample, at its tick's log time |
//! | [`CHANNEL_STATS`] `/stats` | protobuf | `standstill.log.Stats` (protobuf), one a second |
//! | [`CHANNEL_EVENTS`] `/events` | json | `standstill.log.Event` (jsonschema) |
//! | [`CHANNEL_LOG`] `/log` | protobuf | `foxglove.Log` (protobuf), one per event |
//! | [`CHANNEL_SCENE`] `/scene` | protobuf | `foxglove.SceneUpdate` (protobuf), at most 100 Hz, with [`WriterOptions::scene`] |
//!
//! Every per-tick message's MCAP log time is its tick's deadline, `CLOCK_MONOTONIC`,
//! plus one constant per file, `realtime_minus_monotonic_ns` (read once at start-up,
//! [`ClockAnchor`], recorded in the [`CLOCK_METADATA`] metadata record): so Foxglove
//! shows the time of day, and intervals stay exactly the monotonic ones. The messages'
//! own `*_ns` fields stay `CLOCK_MONOTONIC`. A log written without an anchor (and every
//! log before it existed) has monotonic log times; [`LogContents::clock_offset_ns`] is
//! then `None`.
//!
//! The protobuf schema data is [`FILE_DESCRIPTOR_SET`], compiled at build time from
//! `proto/standstill_log.proto` by protox (no system `protoc`), so Foxglove and the
//! official Python `mcap` reader with `mcap-protobuf-support` decode and plot every
//! field by name. `/log` and `/scene` use Foxglove's own schemas as its SDK (the
//! `foxglove` crate, re-exported here) provides them, so that its Log and 3D panels
//! draw them; [`bicycle_scene`] builds the scene. Chunks are zstd-compressed on the
//! writing thread.
//!
//! ## Writing and reading
//!
//! [`LogWriter`] writes one message per tick on each per-tick channel
//! ([`LogWriter::write_tick`]), the loop's timing summaries ([`LogWriter::write_stats`])
//! and events ([`LogWriter::write_event`], each also a `/log` line);
//! [`read_log`] decodes a log, whole or truncated, into columns ([`LogContents`]).
//!
//! ## What survives
//!
//! [`LogWriter::create`] never overwrites: an existing file is
//! [`LogError::AlreadyExists`]. The writer closes every chunk itself (on
//! [`WriterOptions::chunk_size_bytes`] or [`WriterOptions::max_chunk_duration_ns`]),
//! rather than letting mcap close chunks by size inside its `BufWriter`, so that each
//! closed chunk is flushed to the OS at once and, with [`FsyncPolicy::Chunk`],
//! `fdatasync`ed: a killed process loses only the open chunk, and [`read_log`] recovers
//! the rest. A write error is returned from the call that hit it; after an I/O error
//! mcap refuses further writes to that file (the daemon then counts what it drops and
//! opens a new file).
#![forbid(unsafe_code)]

mod error;
mod reader;
mod record;
mod scene;
mod schema;
mod to_proto;
mod writer;

pub use error::LogError;
/// The Foxglove SDK this crate builds its scene and log lines with, so that callers
/// name the very same schema types (`standstill_log::foxglove::messages::SceneUpdate`;
/// the SDK's older path `foxglove::schemas` is a deprecated alias of `messages`).
pub use foxglove;
pub use reader::{ChannelColumns, EventRecord, LogContents, Recovery, read_log, read_log_bytes};
pub use record::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_EVENTS, CHANNEL_RAW,
    CHANNEL_RAW_SAMPLES, CHANNEL_SENSOR, CHANNEL_STATS, CHANNEL_TIMING, CommandRecord,
    ControllerRecord, EstimateRecord, Percentiles, RawRecord, SensorRecord, StatsRecord,
    TickRecord, TimingRecord,
};
pub use scene::{
    CHANNEL_LOG, CHANNEL_SCENE, EventLevel, LOG_NAME, PendulumKind, SCENE_ENTITY_ID, SCENE_FRAME,
    SceneGeometry, bicycle_scene, event_log, set_bicycle_pose, timestamp,
};
pub use schema::{
    EVENT_JSON_SCHEMA, FILE_DESCRIPTOR_SET, MESSAGE_ENCODING_JSON, MESSAGE_ENCODING_PROTOBUF,
    SCHEMA_COMMAND, SCHEMA_CONTROLLER, SCHEMA_ENCODING_JSONSCHEMA, SCHEMA_ENCODING_PROTOBUF,
    SCHEMA_ESTIMATE, SCHEMA_EVENT, SCHEMA_RAW, SCHEMA_SENSOR, SCHEMA_STATS, SCHEMA_TIMING, proto,
};
pub use writer::{
    CLOCK_METADATA, ClockAnchor, Compression, FsyncPolicy, LogSummary, LogWriter, SCENE_PERIOD_NS,
    WriterOptions,
};
