//! The log reader: decodes a (possibly truncated) standstilld MCAP log into columns.

use std::{
    collections::{BTreeMap, HashMap},
    fmt,
    io::{BufReader, Read},
    path::Path,
};

use mcap::records::{ChunkHeader, Record};
use prost::Message as _;
use serde::Deserialize;

use crate::{
    LogError,
    schema::{
        MESSAGE_ENCODING_JSON, MESSAGE_ENCODING_PROTOBUF, SCHEMA_COMMAND, SCHEMA_CONTROLLER,
        SCHEMA_ESTIMATE, SCHEMA_EVENT, SCHEMA_RAW, SCHEMA_SENSOR, SCHEMA_STATS, SCHEMA_TIMING,
        proto,
    },
    writer::{CLOCK_METADATA, ClockAnchor},
};

/// One channel's messages as columns, one entry per message in file order.
///
/// Floating-point fields are in [`fields`](Self::fields); integer fields (sequence
/// numbers, `CLOCK_MONOTONIC` stamps in ns, counters, modes, flags) are in
/// [`integers`](Self::integers), as `u64`, because an `f64` holds integers exactly only
/// up to 2^53: a monotonic stamp in ns passes that after about 104 days of uptime.
///
/// The column names are the protobuf field names (see `proto/standstill_log.proto`):
///
/// | channel | `fields` (f64) | `integers` (u64) |
/// |---|---|---|
/// | `/sensor` | `roll_rad`, `roll_rate_rad_s`, `pendulum_angle_rad`, `pendulum_rate_rad_s`, `motor_current_a` | `seq`, `stamp_ns`, `status_flags` |
/// | `/command` | `voltage_v` | `seq`, `stamp_ns`, `mode` |
/// | `/controller` | `roll_rad`, `roll_rate_rad_s`, `pendulum_angle_rad`, `pendulum_rate_rad_s`, `motor_torque_n_m`, `voltage_unsaturated_v`, `proposed_voltage_v` | `tick`, `mode`, `sample_age_ticks`, `request`, `request_result`, `seq_regressions`, `law`, `proposal` |
/// | `/timing` | (none) | `tick`, `deadline_ns`, `wake_latency_ns`, `compute_ns`, `missed_ticks`, `dropped_records`, `ipc_ns`, `controller_ns`, `sample_age_ns`, `mpc_ns`, `command_latency_ns` |
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChannelColumns {
    /// The MCAP log time of each message, ns: for per-tick channels the tick's
    /// deadline plus [`LogContents::clock_offset_ns`] (wall-clock time, ns since the
    /// Unix epoch), or the deadline itself (`CLOCK_MONOTONIC`) in a log without the
    /// clock anchor.
    pub log_time_ns: Vec<u64>,
    /// The floating-point fields, by name, each as long as `log_time_ns`.
    pub fields: BTreeMap<String, Vec<f64>>,
    /// The integer fields, by name, widened to `u64`, each as long as `log_time_ns`.
    pub integers: BTreeMap<String, Vec<u64>>,
}

impl ChannelColumns {
    /// Number of messages.
    pub fn len(&self) -> usize {
        self.log_time_ns.len()
    }

    /// Whether the channel has no messages.
    pub fn is_empty(&self) -> bool {
        self.log_time_ns.is_empty()
    }
}

/// One `/events` message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventRecord {
    /// When it happened, `CLOCK_MONOTONIC`, ns.
    pub stamp_ns: u64,
    /// What happened (`startup`, `mode`, `fault`, `shutdown`, ...).
    pub kind: String,
    /// The event's `detail` value, as JSON text.
    pub json: String,
}

/// How much of the file was read, and why reading stopped where it did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recovery {
    /// The file is a whole MCAP log: it ends with a footer and the closing magic.
    pub complete: bool,
    /// Messages decoded (all channels, events included).
    pub messages: u64,
    /// Whole chunks read. Only whole chunks count: the messages of a chunk cut by a
    /// truncation are dropped, since its checksum cannot be verified.
    pub chunks: u64,
    /// Bytes of the file that were read as whole records: everything after this was
    /// cut or could not be read.
    pub bytes_read: u64,
    /// Size of the file, bytes.
    pub bytes_total: u64,
    /// Why reading stopped before the end, when `complete` is false.
    pub stop_reason: Option<String>,
}

impl fmt::Display for Recovery {
    /// One sentence for a user: `complete log: ...` or `truncated log: recovered ...`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.complete {
            write!(
                f,
                "complete log: {} messages in {} chunks, {} bytes",
                self.messages, self.chunks, self.bytes_total
            )
        } else {
            let percent = if self.bytes_total == 0 {
                0.0
            } else {
                100.0 * self.bytes_read as f64 / self.bytes_total as f64
            };
            write!(
                f,
                "incomplete log: recovered {} messages from {} whole chunks, the first {} of \
                 {} bytes ({percent:.1} %)",
                self.messages, self.chunks, self.bytes_read, self.bytes_total
            )?;
            if let Some(reason) = &self.stop_reason {
                write!(f, "; {reason}")?;
            }
            Ok(())
        }
    }
}

/// A decoded log.
#[derive(Debug, Clone, PartialEq)]
pub struct LogContents {
    /// The protobuf channels of this schema, by topic (`/sensor`, `/command`,
    /// `/controller`, `/timing`, `/stats`, `/raw`, `/estimate`); a channel declared in the file is present even when
    /// it has no message. Channels of other schemas are skipped.
    pub channels: BTreeMap<String, ChannelColumns>,
    /// The `/events` messages in file order.
    pub events: Vec<EventRecord>,
    /// How much was read.
    pub recovery: Recovery,
    /// The constant from the messages' `CLOCK_MONOTONIC` times to their MCAP log
    /// times, ns (`CLOCK_REALTIME - CLOCK_MONOTONIC` at start-up): `log_time_ns -
    /// clock_offset_ns` is the monotonic time. `None` for a log without the
    /// [`CLOCK_METADATA`] record (older logs, whose log times are monotonic).
    pub clock_offset_ns: Option<i64>,
    /// The whole clock reading of the [`CLOCK_METADATA`] record, when there is one.
    pub clock: Option<ClockAnchor>,
}

impl LogContents {
    /// The JSON detail of the first event of `kind` (`"startup"`, `"shutdown"`, ...),
    /// `None` when there is none or its detail is not JSON.
    pub fn event_detail(&self, kind: &str) -> Option<serde_json::Value> {
        let event = self.events.iter().find(|e| e.kind == kind)?;
        serde_json::from_str(&event.json).ok()
    }
}

/// Reads a standstilld MCAP log into columns, decoding the protobuf in Rust.
///
/// A log cut short (the daemon killed mid-write, so there is no footer or summary)
/// reads up to its last whole chunk: [`Recovery::complete`] is then false and
/// [`Recovery`] says how many messages and bytes were recovered and why reading
/// stopped. A tick's four messages can straddle a chunk boundary, so after a
/// truncation the per-tick channels may differ in length by one tick (each is still an
/// exact prefix of what was written). The file is read record by record from the
/// start (the summary section is not needed), so memory holds the columns and one
/// chunk, not the whole file.
///
/// # Errors
///
/// [`LogError::Io`] when the file cannot be read; [`LogError::Format`] when it is not
/// an MCAP file at all, or when a whole, checksum-valid chunk holds a message that does
/// not decode with this crate's schema.
///
/// # Example
///
/// ```
/// use standstill_log::{LogWriter, TickRecord, WriterOptions, read_log};
///
/// # fn main() -> Result<(), standstill_log::LogError> {
/// # let dir = std::env::temp_dir().join(format!("standstill-doc-r-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir).map_err(|e| standstill_log::LogError::Io { path: dir.display().to_string(), source: e })?;
/// # let path = dir.join("run.mcap");
/// # let mut writer = LogWriter::create(&path, &WriterOptions::default())?;
/// # for tick in 0..10_u64 {
/// #     let mut record = TickRecord::default();
/// #     record.timing.tick = tick;
/// #     record.controller.tick = tick;
/// #     record.timing.deadline_ns = tick * 10_000_000;
/// #     record.controller.state[0] = -0.5 * tick as f64;
/// #     writer.write_tick(&record)?;
/// # }
/// # writer.finish()?;
/// let log = read_log(&path)?;
/// println!("{}", log.recovery);
/// let controller = &log.channels["/controller"];
/// let roll_rad = &controller.fields["roll_rad"];
/// let tick = &controller.integers["tick"];
/// assert_eq!(roll_rad.len(), controller.len());
/// assert_eq!(roll_rad[4], -2.0);
/// assert_eq!(tick[4], 4);
/// assert!(log.recovery.complete);
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok(())
/// # }
/// ```
pub fn read_log(path: &Path) -> Result<LogContents, LogError> {
    let source = path.display().to_string();
    let io_error = |source_error| LogError::Io {
        path: source.clone(),
        source: source_error,
    };
    let file = std::fs::File::open(path).map_err(io_error)?;
    let bytes_total = file.metadata().map_err(io_error)?.len();
    read_records(BufReader::new(file), bytes_total, &source)
}

/// [`read_log`] of a log already in memory; `source` names it in errors.
///
/// # Errors
///
/// As [`read_log`].
pub fn read_log_bytes(data: &[u8], source: &str) -> Result<LogContents, LogError> {
    read_records(data, data.len() as u64, source)
}

/// Reads `input` (of `bytes_total` bytes) one top-level record at a time, so memory
/// holds the columns and one record (at most a chunk), not the file.
fn read_records(
    mut input: impl Read,
    bytes_total: u64,
    source: &str,
) -> Result<LogContents, LogError> {
    let mut state = ReadState::default();
    let magic = mcap::MAGIC;
    let format_error = |reason: String| LogError::Format {
        path: source.to_string(),
        reason,
    };
    let io_error = |source_error| LogError::Io {
        path: source.to_string(),
        source: source_error,
    };

    // A file shorter than the magic that matches it as far as it goes is a log killed
    // before its first write reached the disk: nothing to recover, but not foreign.
    let mut head = [0_u8; 8];
    let head_len = read_up_to(&mut input, &mut head).map_err(io_error)?;
    if head[..head_len] != magic[..head_len] {
        return Err(format_error(
            "not an MCAP file: it does not start with the MCAP magic bytes".to_string(),
        ));
    }
    let mut recovery = Recovery {
        complete: false,
        messages: 0,
        chunks: 0,
        bytes_read: head_len as u64,
        bytes_total,
        stop_reason: None,
    };
    if head_len < magic.len() {
        recovery.stop_reason = Some("the file ends inside the MCAP magic".to_string());
        return Ok(state.into_contents(recovery));
    }

    let mut pos = magic.len() as u64;
    let mut body = Vec::new();
    let stop_reason = loop {
        let mut opcode_and_length = [0_u8; 9];
        let got = read_up_to(&mut input, &mut opcode_and_length).map_err(io_error)?;
        if got == 0 {
            break format!("the file ends after byte {pos}, with no footer");
        }
        if got < 9 {
            break format!("a record is cut at byte {pos} (within its 9-byte opcode and length)");
        }
        let opcode = opcode_and_length[0];
        let mut length_bytes = [0_u8; 8];
        length_bytes.copy_from_slice(&opcode_and_length[1..9]);
        let length = u64::from_le_bytes(length_bytes);
        let available = bytes_total.saturating_sub(pos + 9);
        if length > available {
            break format!(
                "the {} record at byte {pos} is cut: it declares {length} bytes, {available} \
                 are in the file",
                record_name(opcode)
            );
        }
        // `length <= available`, and `available` bytes fit in memory as the file does
        // for `read_log_bytes`; for a file, a record larger than memory fails here.
        let Ok(length) = usize::try_from(length) else {
            break format!("the record at byte {pos} is larger than this machine's memory");
        };
        body.resize(length, 0);
        let got = read_up_to(&mut input, &mut body).map_err(io_error)?;
        if got < length {
            // The file shrank while being read.
            break format!(
                "the {} record at byte {pos} is cut: it declares {length} bytes, {got} were read",
                record_name(opcode)
            );
        }
        let end = pos + 9 + length as u64;
        let record = match mcap::parse_record(opcode, &body) {
            Ok(record) => record,
            Err(e) => {
                break format!(
                    "the {} record at byte {pos} is damaged: {e}",
                    record_name(opcode)
                );
            }
        };
        match record {
            Record::Footer(_) => {
                let mut tail = [0_u8; 9];
                let got = read_up_to(&mut input, &mut tail).map_err(io_error)?;
                if tail[..got] == magic[..] {
                    recovery.complete = true;
                    recovery.bytes_read = bytes_total;
                    return Ok(state.into_contents(recovery));
                }
                break format!("the footer at byte {pos} is not followed by the closing magic");
            }
            Record::Chunk {
                header,
                data: chunk,
            } => {
                let mark = state.mark();
                match state.read_chunk(header, &chunk) {
                    Ok(()) => recovery.chunks += 1,
                    Err(ChunkError::Damaged(reason)) => {
                        state.rollback(&mark);
                        break format!("the chunk at byte {pos} is damaged: {reason}");
                    }
                    Err(ChunkError::Format(reason)) => {
                        return Err(format_error(format!(
                            "in the chunk at byte {pos}: {reason}"
                        )));
                    }
                }
            }
            other => state
                .on_record(other)
                .map_err(|reason| format_error(format!("at byte {pos}: {reason}")))?,
        }
        pos = end;
        recovery.bytes_read = pos;
    };
    recovery.stop_reason = Some(stop_reason);
    Ok(state.into_contents(recovery))
}

/// Fills as much of `buffer` as the input holds; fewer bytes only at its end.
fn read_up_to(input: &mut impl Read, buffer: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buffer.len() {
        match input.read(&mut buffer[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

fn record_name(opcode: u8) -> &'static str {
    use mcap::records::op;
    match opcode {
        op::HEADER => "header",
        op::FOOTER => "footer",
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        op::MESSAGE => "message",
        op::CHUNK => "chunk",
        op::MESSAGE_INDEX => "message index",
        op::CHUNK_INDEX => "chunk index",
        op::ATTACHMENT => "attachment",
        op::ATTACHMENT_INDEX => "attachment index",
        op::STATISTICS => "statistics",
        op::METADATA => "metadata",
        op::METADATA_INDEX => "metadata index",
        op::SUMMARY_OFFSET => "summary offset",
        op::DATA_END => "data end",
        _ => "unknown",
    }
}

/// Which decoder a channel's messages need.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Sensor,
    Command,
    Controller,
    Timing,
    Stats,
    Raw,
    Estimate,
    Event,
}

impl Kind {
    fn from_schema(name: &str, message_encoding: &str) -> Option<Kind> {
        match (name, message_encoding) {
            (SCHEMA_SENSOR, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Sensor),
            (SCHEMA_COMMAND, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Command),
            (SCHEMA_CONTROLLER, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Controller),
            (SCHEMA_TIMING, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Timing),
            (SCHEMA_STATS, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Stats),
            (SCHEMA_RAW, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Raw),
            (SCHEMA_ESTIMATE, MESSAGE_ENCODING_PROTOBUF) => Some(Kind::Estimate),
            (SCHEMA_EVENT, MESSAGE_ENCODING_JSON) => Some(Kind::Event),
            _ => None,
        }
    }

    /// Names of the f64 columns and of the u64 columns, in the order `decode` pushes.
    fn columns(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            Kind::Sensor => (
                &[
                    "roll_rad",
                    "roll_rate_rad_s",
                    "pendulum_angle_rad",
                    "pendulum_rate_rad_s",
                    "motor_current_a",
                ],
                &["seq", "stamp_ns", "status_flags"],
            ),
            Kind::Command => (&["voltage_v"], &["seq", "stamp_ns", "mode"]),
            Kind::Controller => (
                &[
                    "roll_rad",
                    "roll_rate_rad_s",
                    "pendulum_angle_rad",
                    "pendulum_rate_rad_s",
                    "motor_torque_n_m",
                    "voltage_unsaturated_v",
                    "proposed_voltage_v",
                ],
                &[
                    "tick",
                    "mode",
                    "sample_age_ticks",
                    "request",
                    "request_result",
                    "seq_regressions",
                    "law",
                    "proposal",
                ],
            ),
            Kind::Timing => (
                &[],
                &[
                    "tick",
                    "deadline_ns",
                    "wake_latency_ns",
                    "compute_ns",
                    "missed_ticks",
                    "dropped_records",
                    "ipc_ns",
                    "controller_ns",
                    "sample_age_ns",
                    "mpc_ns",
                    "command_latency_ns",
                ],
            ),
            Kind::Stats => (&[], &STATS_COLUMNS),
            Kind::Raw => (
                &[
                    "gyro_x_rad_s",
                    "gyro_y_rad_s",
                    "gyro_z_rad_s",
                    "accel_x_m_s2",
                    "accel_y_m_s2",
                    "accel_z_m_s2",
                    "motor_current_a",
                    // An i64 in the message; as f64 it is exact to 2^53 counts.
                    "encoder_count",
                ],
                &[
                    "seq",
                    "stamp_ns",
                    "imu_stamp_ns",
                    "encoder_counts_per_rev",
                    "status_flags",
                    "raw_flags",
                ],
            ),
            Kind::Estimate => (
                &[
                    "roll_rad",
                    "roll_rate_rad_s",
                    "pendulum_angle_rad",
                    "pendulum_rate_rad_s",
                    "motor_torque_n_m",
                    "gyro_bias_rad_s",
                    "innovation_gyro",
                    "innovation_accel",
                    "innovation_encoder",
                    "innovation_current",
                    "nis",
                    "nis_average",
                    "current_offset_a",
                    "gyro_bias_std_rad_s",
                    "current_offset_std_a",
                ],
                &[
                    "tick",
                    "fault",
                    "samples",
                    "dropped_samples",
                    "pushes",
                    "converged",
                ],
            ),
            Kind::Event => (&[], &[]),
        }
    }
}

/// The integer columns of `/stats`: the window's counts, then `<figure>_<field>` for
/// each figure's percentiles, flattened so that every channel reads as columns.
const STATS_COLUMNS: [&str; 27] = [
    "window_start_ns",
    "window_end_ns",
    "ticks",
    "missed_ticks",
    "dropped_records",
    "loop_allocations",
    "send_allocations",
    "wake_latency_count",
    "wake_latency_p50_ns",
    "wake_latency_p99_ns",
    "wake_latency_p999_ns",
    "wake_latency_max_ns",
    "ipc_count",
    "ipc_p50_ns",
    "ipc_p99_ns",
    "ipc_p999_ns",
    "ipc_max_ns",
    "controller_count",
    "controller_p50_ns",
    "controller_p99_ns",
    "controller_p999_ns",
    "controller_max_ns",
    "sample_age_count",
    "sample_age_p50_ns",
    "sample_age_p99_ns",
    "sample_age_p999_ns",
    "sample_age_max_ns",
];

/// One `/stats` message as a row in the order of [`STATS_COLUMNS`] (an absent
/// figure reads as zeros).
fn stats_columns(m: &proto::Stats) -> [u64; 27] {
    const COUNTS: usize = 7;
    let mut row = [0; 27];
    row[..COUNTS].copy_from_slice(&[
        m.window_start_ns,
        m.window_end_ns,
        m.ticks,
        m.missed_ticks,
        m.dropped_records,
        m.loop_allocations,
        m.send_allocations,
    ]);
    for (slot, figure) in [&m.wake_latency, &m.ipc, &m.controller, &m.sample_age]
        .into_iter()
        .enumerate()
    {
        let p = figure.unwrap_or_default();
        row[COUNTS + 5 * slot..COUNTS + 5 + 5 * slot]
            .copy_from_slice(&[p.count, p.p50_ns, p.p99_ns, p.p999_ns, p.max_ns]);
    }
    row
}

/// Columns of one protobuf channel while reading, indexed like `Kind::columns`.
#[derive(Debug)]
struct Builder {
    topic: String,
    kind: Kind,
    log_time_ns: Vec<u64>,
    floats: Vec<Vec<f64>>,
    integers: Vec<Vec<u64>>,
}

impl Builder {
    fn new(topic: String, kind: Kind) -> Self {
        let (floats, integers) = kind.columns();
        Builder {
            topic,
            kind,
            log_time_ns: Vec::new(),
            floats: vec![Vec::new(); floats.len()],
            integers: vec![Vec::new(); integers.len()],
        }
    }

    /// Decodes one message and appends it to every column, or to none.
    fn push(&mut self, log_time_ns: u64, data: &[u8]) -> Result<(), prost::DecodeError> {
        // Absent doubles read as the protobuf default, 0; this crate's writer always
        // sends them.
        let stats_row;
        let (raw_floats, raw_integers): ([f64; 8], [u64; 6]);
        let (estimate_floats, estimate_integers): ([f64; 15], [u64; 6]);
        let (floats, integers): (&[f64], &[u64]) = match self.kind {
            Kind::Sensor => {
                let m = proto::SensorSample::decode(data)?;
                (
                    &[
                        m.roll_rad.unwrap_or_default(),
                        m.roll_rate_rad_s.unwrap_or_default(),
                        m.pendulum_angle_rad.unwrap_or_default(),
                        m.pendulum_rate_rad_s.unwrap_or_default(),
                        m.motor_current_a.unwrap_or_default(),
                    ],
                    &[m.seq, m.stamp_ns, u64::from(m.status_flags)],
                )
            }
            Kind::Command => {
                let m = proto::MotorCommand::decode(data)?;
                (
                    &[m.voltage_v.unwrap_or_default()],
                    &[m.seq, m.stamp_ns, u64::from(m.mode)],
                )
            }
            Kind::Controller => {
                let m = proto::ControllerState::decode(data)?;
                (
                    &[
                        m.roll_rad.unwrap_or_default(),
                        m.roll_rate_rad_s.unwrap_or_default(),
                        m.pendulum_angle_rad.unwrap_or_default(),
                        m.pendulum_rate_rad_s.unwrap_or_default(),
                        m.motor_torque_n_m.unwrap_or_default(),
                        m.voltage_unsaturated_v.unwrap_or_default(),
                        m.proposed_voltage_v.unwrap_or_default(),
                    ],
                    &[
                        m.tick,
                        u64::from(m.mode),
                        u64::from(m.sample_age_ticks),
                        u64::from(m.request),
                        u64::from(m.request_result),
                        m.seq_regressions,
                        u64::from(m.law),
                        u64::from(m.proposal),
                    ],
                )
            }
            Kind::Timing => {
                let m = proto::Timing::decode(data)?;
                (
                    &[],
                    &[
                        m.tick,
                        m.deadline_ns,
                        m.wake_latency_ns,
                        m.compute_ns,
                        u64::from(m.missed_ticks),
                        m.dropped_records,
                        m.ipc_ns,
                        m.controller_ns,
                        m.sample_age_ns,
                        m.mpc_ns,
                        m.command_latency_ns,
                    ],
                )
            }
            Kind::Stats => {
                let m = proto::Stats::decode(data)?;
                stats_row = stats_columns(&m);
                (&[], &stats_row)
            }
            Kind::Raw => {
                let m = proto::RawSensorSample::decode(data)?;
                raw_floats = [
                    m.gyro_x_rad_s.unwrap_or_default(),
                    m.gyro_y_rad_s.unwrap_or_default(),
                    m.gyro_z_rad_s.unwrap_or_default(),
                    m.accel_x_m_s2.unwrap_or_default(),
                    m.accel_y_m_s2.unwrap_or_default(),
                    m.accel_z_m_s2.unwrap_or_default(),
                    m.motor_current_a.unwrap_or_default(),
                    m.encoder_count as f64,
                ];
                raw_integers = [
                    m.seq,
                    m.stamp_ns,
                    m.imu_stamp_ns,
                    u64::from(m.encoder_counts_per_rev),
                    u64::from(m.status_flags),
                    u64::from(m.raw_flags),
                ];
                (&raw_floats, &raw_integers)
            }
            Kind::Estimate => {
                let m = proto::Estimate::decode(data)?;
                estimate_floats = [
                    m.roll_rad.unwrap_or_default(),
                    m.roll_rate_rad_s.unwrap_or_default(),
                    m.pendulum_angle_rad.unwrap_or_default(),
                    m.pendulum_rate_rad_s.unwrap_or_default(),
                    m.motor_torque_n_m.unwrap_or_default(),
                    m.gyro_bias_rad_s.unwrap_or_default(),
                    m.innovation_gyro.unwrap_or_default(),
                    m.innovation_accel.unwrap_or_default(),
                    m.innovation_encoder.unwrap_or_default(),
                    m.innovation_current.unwrap_or_default(),
                    m.nis.unwrap_or_default(),
                    m.nis_average.unwrap_or_default(),
                    m.current_offset_a.unwrap_or_default(),
                    m.gyro_bias_std_rad_s.unwrap_or_default(),
                    m.current_offset_std_a.unwrap_or_default(),
                ];
                estimate_integers = [
                    m.tick,
                    u64::from(m.fault),
                    u64::from(m.samples),
                    m.dropped_samples,
                    m.pushes,
                    u64::from(m.converged),
                ];
                (&estimate_floats, &estimate_integers)
            }
            // Events are not columns; `ReadState` routes them elsewhere.
            Kind::Event => (&[], &[]),
        };
        self.log_time_ns.push(log_time_ns);
        for (column, value) in self.floats.iter_mut().zip(floats) {
            column.push(*value);
        }
        for (column, value) in self.integers.iter_mut().zip(integers) {
            column.push(*value);
        }
        Ok(())
    }

    fn truncate(&mut self, len: usize) {
        self.log_time_ns.truncate(len);
        self.floats.iter_mut().for_each(|c| c.truncate(len));
        self.integers.iter_mut().for_each(|c| c.truncate(len));
    }

    fn into_columns(self) -> ChannelColumns {
        let (float_names, integer_names) = self.kind.columns();
        ChannelColumns {
            log_time_ns: self.log_time_ns,
            fields: float_names
                .iter()
                .map(|name| (*name).to_string())
                .zip(self.floats)
                .collect(),
            integers: integer_names
                .iter()
                .map(|name| (*name).to_string())
                .zip(self.integers)
                .collect(),
        }
    }
}

/// Where a channel's messages go.
#[derive(Debug, Clone, Copy)]
enum Route {
    Columns(usize),
    Events,
    /// A channel of another schema: skipped.
    Skip,
}

/// The `/events` message as read.
#[derive(Deserialize)]
struct EventMessage {
    stamp_ns: u64,
    kind: String,
    detail: serde_json::Value,
}

/// Why a chunk could not be taken.
enum ChunkError {
    /// Its bytes are wrong (checksum, decompression): reading stops before it.
    Damaged(String),
    /// Its bytes are right but a message does not fit this schema.
    Format(String),
}

/// Lengths to roll back to when a chunk turns out damaged half way.
struct Mark {
    builders: Vec<usize>,
    events: usize,
    messages: u64,
}

#[derive(Default)]
struct ReadState {
    /// Schema id -> schema name.
    schemas: HashMap<u16, String>,
    routes: HashMap<u16, Route>,
    builders: Vec<Builder>,
    events: Vec<EventRecord>,
    messages: u64,
    clock: Option<ClockAnchor>,
}

impl ReadState {
    fn mark(&self) -> Mark {
        Mark {
            builders: self.builders.iter().map(|b| b.log_time_ns.len()).collect(),
            events: self.events.len(),
            messages: self.messages,
        }
    }

    fn rollback(&mut self, mark: &Mark) {
        for (builder, len) in self.builders.iter_mut().zip(&mark.builders) {
            builder.truncate(*len);
        }
        self.events.truncate(mark.events);
        self.messages = mark.messages;
    }

    /// Reads every record of a chunk; the chunk's checksum is verified when its last
    /// record has been read, and the caller rolls back on a `Damaged` error.
    fn read_chunk(&mut self, header: ChunkHeader, compressed: &[u8]) -> Result<(), ChunkError> {
        let records = mcap::read::ChunkReader::new(header, compressed)
            .map_err(|e| ChunkError::Damaged(e.to_string()))?;
        for record in records {
            let record = record.map_err(|e| ChunkError::Damaged(e.to_string()))?;
            self.on_record(record).map_err(ChunkError::Format)?;
        }
        Ok(())
    }

    fn on_record(&mut self, record: Record<'_>) -> Result<(), String> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(channel) => {
                let kind = self
                    .schemas
                    .get(&channel.schema_id)
                    .and_then(|name| Kind::from_schema(name, &channel.message_encoding));
                let route = match kind {
                    None => Route::Skip,
                    Some(Kind::Event) => Route::Events,
                    Some(kind) => {
                        let existing = self
                            .builders
                            .iter()
                            .position(|b| b.topic == channel.topic && b.kind == kind);
                        Route::Columns(existing.unwrap_or_else(|| {
                            self.builders
                                .push(Builder::new(channel.topic.clone(), kind));
                            self.builders.len() - 1
                        }))
                    }
                };
                self.routes.insert(channel.id, route);
            }
            Record::Message { header, data } => {
                match self.routes.get(&header.channel_id).copied() {
                    Some(Route::Columns(index)) => {
                        let builder = &mut self.builders[index];
                        builder.push(header.log_time, &data).map_err(|e| {
                            format!(
                                "a {} message (log time {} ns) does not decode: {e}",
                                builder.topic, header.log_time
                            )
                        })?;
                    }
                    Some(Route::Events) => {
                        let event: EventMessage = serde_json::from_slice(&data).map_err(|e| {
                            format!(
                                "an event message (log time {} ns) is not a standstill event: {e}",
                                header.log_time
                            )
                        })?;
                        self.events.push(EventRecord {
                            stamp_ns: event.stamp_ns,
                            kind: event.kind,
                            json: event.detail.to_string(),
                        });
                    }
                    Some(Route::Skip) => return Ok(()),
                    None => {
                        return Err(format!(
                            "a message on channel id {} comes before that channel's record",
                            header.channel_id
                        ));
                    }
                }
                self.messages += 1;
            }
            Record::Metadata(metadata) if metadata.name == CLOCK_METADATA => {
                let anchor = ClockAnchor::from_metadata(&metadata.metadata).ok_or_else(|| {
                    format!(
                        "the {CLOCK_METADATA} metadata record lacks an integer entry: {:?}",
                        metadata.metadata
                    )
                })?;
                self.clock = Some(anchor);
            }
            // Indexes, statistics, attachments and other metadata are not needed to
            // read the messages in order.
            _ => {}
        }
        Ok(())
    }

    fn into_contents(self, mut recovery: Recovery) -> LogContents {
        recovery.messages = self.messages;
        LogContents {
            channels: self
                .builders
                .into_iter()
                .map(|b| (b.topic.clone(), b.into_columns()))
                .collect(),
            events: self.events,
            recovery,
            clock_offset_ns: self.clock.map(|c| c.realtime_minus_monotonic_ns),
            clock: self.clock,
        }
    }
}
