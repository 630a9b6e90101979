//! The MCAP writer the daemon's logger thread drives.

use std::{
    collections::BTreeMap,
    fs::{File, OpenOptions},
    io::BufWriter,
    path::{Path, PathBuf},
};

use foxglove::Encode as _;
use foxglove::messages::{Log, SceneUpdate};
use mcap::records::MessageHeader;
use serde::{Deserialize, Serialize};

use crate::{
    LogError,
    record::{
        CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_ESTIMATE, CHANNEL_EVENTS, CHANNEL_RAW,
        CHANNEL_RAW_SAMPLES, CHANNEL_SENSOR, CHANNEL_STATS, CHANNEL_TIMING, Percentiles, RawRecord,
        StatsRecord, TickRecord,
    },
    scene::{
        CHANNEL_LOG, CHANNEL_SCENE, EventLevel, SceneGeometry, bicycle_scene, event_log,
        set_bicycle_pose,
    },
    schema::{
        EVENT_JSON_SCHEMA, FILE_DESCRIPTOR_SET, MESSAGE_ENCODING_JSON, MESSAGE_ENCODING_PROTOBUF,
        SCHEMA_COMMAND, SCHEMA_CONTROLLER, SCHEMA_ENCODING_JSONSCHEMA, SCHEMA_ENCODING_PROTOBUF,
        SCHEMA_ESTIMATE, SCHEMA_EVENT, SCHEMA_RAW, SCHEMA_SENSOR, SCHEMA_STATS, SCHEMA_TIMING,
        proto,
    },
};

/// The name of the MCAP metadata record that anchors a log's times to the wall clock.
pub const CLOCK_METADATA: &str = "standstill.clock";

/// The shortest interval between two `/scene` messages, ns (at most 100 Hz).
///
/// A scene message is several times the size of a tick's other messages together, and
/// Foxglove draws at the display's rate (60 Hz or so) anyway: at a 1 kHz loop a scene
/// per tick would multiply the log's size for frames nobody sees. 100 Hz keeps the
/// motion smooth, also when played back slower, and equals the default loop rate, so
/// there every tick is drawn.
pub const SCENE_PERIOD_NS: u64 = 10_000_000;

/// How much shorter than [`SCENE_PERIOD_NS`] an interval may be and still count as a
/// period: the loop's period is rounded to whole ns (300 Hz: 3 333 333 ns), and without
/// this slack three such ticks (9 999 999 ns) would miss the period by one ns and the
/// scene would drop to every fourth tick, 75 Hz.
const SCENE_SLACK_NS: u64 = 1_000;

/// How a log's monotonic times map to the wall clock: one reading of both clocks,
/// taken once at start-up.
///
/// A [`LogWriter`] given one sets every message's MCAP log and publish time to the
/// message's `CLOCK_MONOTONIC` time plus
/// [`realtime_minus_monotonic_ns`](Self::realtime_minus_monotonic_ns), so that
/// Foxglove shows the time of day; one constant per file, so intervals stay exactly
/// the monotonic ones. The messages' own `*_ns` fields stay `CLOCK_MONOTONIC`. The writer records the anchor in a
/// [`CLOCK_METADATA`] metadata record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClockAnchor {
    /// `CLOCK_REALTIME - CLOCK_MONOTONIC` at the reading, ns.
    pub realtime_minus_monotonic_ns: i64,
    /// The reading's wall-clock time, ns since the Unix epoch.
    pub wall_clock_start_unix_ns: u64,
    /// The reading's `CLOCK_MONOTONIC` time, ns.
    pub wall_clock_start_monotonic_ns: u64,
}

impl ClockAnchor {
    /// The anchor of one reading of both clocks.
    pub fn from_reading(unix_ns: u64, monotonic_ns: u64) -> Self {
        // Both fit in i64 until the year 2262; the difference then too.
        let offset = i128::from(unix_ns) - i128::from(monotonic_ns);
        Self {
            realtime_minus_monotonic_ns: i64::try_from(offset).unwrap_or(i64::MAX),
            wall_clock_start_unix_ns: unix_ns,
            wall_clock_start_monotonic_ns: monotonic_ns,
        }
    }

    /// `monotonic_ns` on the wall clock (ns since the Unix epoch), saturating.
    pub fn wall_clock_ns(&self, monotonic_ns: u64) -> u64 {
        monotonic_ns.saturating_add_signed(self.realtime_minus_monotonic_ns)
    }

    /// The metadata record's entries (decimal integers as strings, as MCAP metadata
    /// holds strings).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        [
            (
                "realtime_minus_monotonic_ns",
                self.realtime_minus_monotonic_ns.to_string(),
            ),
            (
                "wall_clock_start_unix_ns",
                self.wall_clock_start_unix_ns.to_string(),
            ),
            (
                "wall_clock_start_monotonic_ns",
                self.wall_clock_start_monotonic_ns.to_string(),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }

    /// The anchor of a metadata record's entries, `None` when one is missing or is not
    /// an integer.
    pub fn from_metadata(entries: &BTreeMap<String, String>) -> Option<Self> {
        Some(Self {
            realtime_minus_monotonic_ns: entries
                .get("realtime_minus_monotonic_ns")?
                .parse()
                .ok()?,
            wall_clock_start_unix_ns: entries.get("wall_clock_start_unix_ns")?.parse().ok()?,
            wall_clock_start_monotonic_ns: entries
                .get("wall_clock_start_monotonic_ns")?
                .parse()
                .ok()?,
        })
    }
}

/// How the chunks of a log are compressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Compression {
    /// zstd at its default level, single-threaded on the writing thread.
    #[default]
    Zstd,
    /// No compression (largest files, least CPU).
    None,
}

/// When a [`LogWriter`] asks the operating system to put a closed chunk on the disk.
///
/// Every closed chunk is handed to the OS at once (the `BufWriter` is flushed), so it
/// survives the process being killed either way; `fdatasync` makes it survive a power
/// cut or a kernel crash too, at the price of a disk round trip per chunk on the
/// writing thread (the logger thread, never the control thread; `BENCHMARKS.md` has the
/// figures).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum FsyncPolicy {
    /// `fdatasync` after every closed chunk (at most about a second of log at risk).
    #[default]
    Chunk,
    /// Never `fdatasync` while writing (only [`LogWriter::finish`] syncs): what the OS
    /// has not written back yet is lost on a power cut.
    Never,
}

/// Settings of a [`LogWriter`].
#[derive(Debug, Clone, PartialEq)]
pub struct WriterOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Target uncompressed size of a chunk, bytes: a chunk is closed, compressed and
    /// written once it holds this much. Smaller chunks lose less on a crash and cost a
    /// little compression ratio.
    pub chunk_size_bytes: u64,
    /// Close the current chunk once it spans this much log time, ns, even when it is
    /// not full, so that a killed daemon loses at most about this much of the log (only
    /// whole chunks are recoverable). `None` closes chunks on size alone.
    pub max_chunk_duration_ns: Option<u64>,
    /// Whether each closed chunk is also synced to the disk.
    pub fsync: FsyncPolicy,
    /// The wall-clock anchor of the MCAP log and publish times; `None` leaves them
    /// `CLOCK_MONOTONIC` (as logs before the anchor were).
    pub clock: Option<ClockAnchor>,
    /// The bicycle to draw on [`CHANNEL_SCENE`] (at most every [`SCENE_PERIOD_NS`]);
    /// `None` writes no scene.
    pub scene: Option<SceneGeometry>,
}

impl Default for WriterOptions {
    /// zstd, 64 KiB chunks, at most 1 s of log per chunk, `fdatasync` per chunk. At
    /// 100 Hz a tick is about 200 bytes before compression, so the 1 s bound is the one
    /// that closes chunks.
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            chunk_size_bytes: 64 * 1024,
            max_chunk_duration_ns: Some(1_000_000_000),
            fsync: FsyncPolicy::Chunk,
            clock: None,
            scene: None,
        }
    }
}

/// Bytes a message adds to a chunk before compression: the record's opcode (1) and
/// length (8), channel id (2), sequence (4), log and publish times (8 + 8), the data.
const MESSAGE_RECORD_OVERHEAD: u64 = 31;

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogSummary {
    /// Messages written per channel name (every channel of this crate is present, zero
    /// or not).
    pub messages: BTreeMap<String, u64>,
    /// Chunks in the file.
    pub chunks: u64,
    /// Size of the finished file, bytes.
    pub bytes: u64,
}

/// The channels in a fixed order, to count messages without a map lookup per message.
const CHANNEL_ORDER: [&str; CHANNELS] = [
    CHANNEL_SENSOR,
    CHANNEL_COMMAND,
    CHANNEL_CONTROLLER,
    CHANNEL_TIMING,
    CHANNEL_EVENTS,
    CHANNEL_STATS,
    CHANNEL_RAW,
    CHANNEL_ESTIMATE,
    CHANNEL_SCENE,
    CHANNEL_LOG,
    CHANNEL_RAW_SAMPLES,
];
const CHANNELS: usize = 11;
const SENSOR: usize = 0;
const COMMAND: usize = 1;
const CONTROLLER: usize = 2;
const TIMING: usize = 3;
const EVENTS: usize = 4;
const STATS: usize = 5;
const RAW: usize = 6;
const ESTIMATE: usize = 7;
const SCENE: usize = 8;
const LOG: usize = 9;
const RAW_SAMPLES: usize = 10;

/// The `/events` message as written: borrowed, so writing one copies nothing.
#[derive(Serialize)]
struct EventMessage<'a> {
    stamp_ns: u64,
    kind: &'a str,
    detail: &'a serde_json::Value,
}

/// Writes a standstilld MCAP log: the four per-tick protobuf channels ([`CHANNEL_SENSOR`],
/// [`CHANNEL_COMMAND`], [`CHANNEL_CONTROLLER`], [`CHANNEL_TIMING`]), the once-a-second
/// [`CHANNEL_STATS`] and the JSON [`CHANNEL_EVENTS`] channel, and for Foxglove a
/// [`CHANNEL_LOG`] line per event and, with [`WriterOptions::scene`], the bicycle on
/// [`CHANNEL_SCENE`]; with [`WriterOptions::clock`], every MCAP time on the wall clock.
///
/// Chunking and compression happen inside the calls of this writer, on the thread that
/// makes them (the daemon's logger thread, never the control thread): zstd's own worker
/// threads are turned off, because the mcap crate's default is one compression thread
/// per physical core, and those would compete with the control thread for the CPU.
///
/// Per message, the writer encodes into one reused buffer, and the `/scene` message is
/// one [`SceneUpdate`] moved in place ([`set_bicycle_pose`]); it allocates only when a
/// chunk is opened or closed (inside mcap) and for events (their JSON detail and their
/// `/log` line's text).
///
/// Dropping a writer without [`finish`](Self::finish) still finishes the file (mcap
/// does so on drop) but loses any error; call `finish`.
///
/// # Example
///
/// ```
/// use standstill_log::{EventLevel, LogWriter, TickRecord, WriterOptions, read_log};
///
/// # fn main() -> Result<(), standstill_log::LogError> {
/// # let dir = std::env::temp_dir().join(format!("standstill-doc-w-{}", std::process::id()));
/// # std::fs::create_dir_all(&dir).map_err(|e| standstill_log::LogError::Io { path: dir.display().to_string(), source: e })?;
/// let path = dir.join("run.mcap");
/// let mut writer = LogWriter::create(&path, &WriterOptions::default())?;
/// writer.write_event(0, "startup", EventLevel::Info, &serde_json::json!({"rate_hz": 100}))?;
/// for tick in 0..100_u64 {
///     let mut record = TickRecord::default();
///     record.timing.tick = tick;
///     record.timing.deadline_ns = 1_000_000_000 + tick * 10_000_000;
///     record.sensor.roll_rad = 0.01 * tick as f64;
///     writer.write_tick(&record)?;
/// }
/// let summary = writer.finish()?;
/// assert_eq!(summary.messages["/sensor"], 100);
/// assert_eq!(summary.messages["/events"], 1);
/// # assert!(read_log(&path)?.recovery.complete);
/// # std::fs::remove_dir_all(&dir).ok();
/// # Ok(())
/// # }
/// ```
pub struct LogWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// A second handle on the file (`dup`), to `fdatasync` it under mcap and the
    /// `BufWriter`, which do not lend theirs out.
    sync_handle: File,
    fsync: FsyncPolicy,
    chunk_size_bytes: u64,
    /// Uncompressed bytes in the current chunk.
    chunk_bytes: u64,
    /// Chunks closed so far.
    chunks_closed: u64,
    /// Bytes handed to the OS so far (the file's size after the last flush).
    bytes_flushed: u64,
    channel_ids: [u16; CHANNELS],
    messages: [u64; CHANNELS],
    /// The encoded message, reused for every message.
    scratch: Vec<u8>,
    max_chunk_duration_ns: Option<u64>,
    /// Log time of the first tick in the current chunk, if a chunk is open.
    chunk_start_ns: Option<u64>,
    /// Added to every monotonic time to make the MCAP log and publish times, ns.
    clock_offset_ns: i64,
    /// The bicycle drawn on `/scene`, and the message moved to each instant.
    scene: Option<(SceneGeometry, SceneUpdate)>,
    /// Monotonic time of the last `/scene` message.
    last_scene_ns: Option<u64>,
}

impl std::fmt::Debug for LogWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogWriter")
            .field("path", &self.path)
            .field("messages", &self.messages)
            .finish_non_exhaustive()
    }
}

impl LogWriter {
    /// Creates the log file at `path`, which must not exist yet (a log is never
    /// overwritten), and writes its header, schemas and channels.
    ///
    /// # Errors
    ///
    /// [`LogError::AlreadyExists`] when `path` exists, [`LogError::Io`] when the file
    /// cannot be created, [`LogError::Mcap`] when the header cannot be written.
    pub fn create(path: &Path, options: &WriterOptions) -> Result<LogWriter, LogError> {
        // create_new: O_CREAT | O_EXCL, so that the check and the creation are one step
        // and a restarted daemon can never truncate the log of the run that crashed.
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|source| {
                if source.kind() == std::io::ErrorKind::AlreadyExists {
                    LogError::AlreadyExists {
                        path: path.display().to_string(),
                    }
                } else {
                    LogError::Io {
                        path: path.display().to_string(),
                        source,
                    }
                }
            })?;
        Self::from_file(file, path, options)
    }

    /// Writes a log into a file the caller has opened (for writing, empty, at its
    /// start); `path` names it in errors. [`create`](Self::create) is this with a file
    /// that did not exist; this one exists for devices (`/dev/full` in the tests) and
    /// for callers with their own way of opening files.
    ///
    /// # Errors
    ///
    /// [`LogError::Io`] when the file cannot be duplicated for syncing,
    /// [`LogError::Mcap`] when the header cannot be written.
    pub fn from_file(
        file: File,
        path: &Path,
        options: &WriterOptions,
    ) -> Result<LogWriter, LogError> {
        let sync_handle = file.try_clone().map_err(|source| LogError::Io {
            path: path.display().to_string(),
            source,
        })?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::None => None,
        };
        let mcap_error = |source| LogError::Mcap {
            path: path.display().to_string(),
            source,
        };
        let mut writer = mcap::WriteOptions::new()
            .compression(compression)
            // Zero = no zstd worker threads: compress on the calling thread.
            .compression_threads(0)
            // This writer closes every chunk itself (`close_chunk_if_due`), so that it
            // knows when one has been written and can flush and sync it; mcap's own
            // size bound would close chunks silently, into the `BufWriter`.
            .chunk_size(None)
            .library(concat!("standstill-log/", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mcap_error)?;

        let no_metadata = BTreeMap::new();
        let mut channel_ids = [0_u16; CHANNELS];
        for (slot, topic, schema) in [
            (SENSOR, CHANNEL_SENSOR, SCHEMA_SENSOR),
            (COMMAND, CHANNEL_COMMAND, SCHEMA_COMMAND),
            (CONTROLLER, CHANNEL_CONTROLLER, SCHEMA_CONTROLLER),
            (TIMING, CHANNEL_TIMING, SCHEMA_TIMING),
            (STATS, CHANNEL_STATS, SCHEMA_STATS),
            (RAW, CHANNEL_RAW, SCHEMA_RAW),
            (ESTIMATE, CHANNEL_ESTIMATE, SCHEMA_ESTIMATE),
            (RAW_SAMPLES, CHANNEL_RAW_SAMPLES, SCHEMA_RAW),
        ] {
            let schema_id = writer
                .add_schema(schema, SCHEMA_ENCODING_PROTOBUF, FILE_DESCRIPTOR_SET)
                .map_err(mcap_error)?;
            channel_ids[slot] = writer
                .add_channel(schema_id, topic, MESSAGE_ENCODING_PROTOBUF, &no_metadata)
                .map_err(mcap_error)?;
        }
        // Foxglove's own schemas, as its SDK provides them (name `foxglove.*`, the
        // protobuf descriptor set as data), so that its panels know the channels.
        let foxglove_channels = [
            Some((LOG, CHANNEL_LOG, Log::get_schema())),
            options
                .scene
                .map(|_| (SCENE, CHANNEL_SCENE, SceneUpdate::get_schema())),
        ];
        for (slot, topic, schema) in foxglove_channels.into_iter().flatten() {
            let schema = schema.ok_or_else(|| LogError::Format {
                path: path.display().to_string(),
                reason: format!("the Foxglove SDK gives no schema for {topic}"),
            })?;
            let schema_id = writer
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(mcap_error)?;
            channel_ids[slot] = writer
                .add_channel(schema_id, topic, MESSAGE_ENCODING_PROTOBUF, &no_metadata)
                .map_err(mcap_error)?;
        }
        if let Some(clock) = &options.clock {
            writer
                .write_metadata(&mcap::records::Metadata {
                    name: CLOCK_METADATA.to_string(),
                    metadata: clock.to_metadata(),
                })
                .map_err(mcap_error)?;
        }
        let event_schema = writer
            .add_schema(
                SCHEMA_EVENT,
                SCHEMA_ENCODING_JSONSCHEMA,
                EVENT_JSON_SCHEMA.as_bytes(),
            )
            .map_err(mcap_error)?;
        channel_ids[EVENTS] = writer
            .add_channel(
                event_schema,
                CHANNEL_EVENTS,
                MESSAGE_ENCODING_JSON,
                &no_metadata,
            )
            .map_err(mcap_error)?;

        // Hand the header, schemas and channels to the OS now, so that a daemon killed
        // before its first chunk closes leaves a file that reads as an (empty) log.
        writer.flush().map_err(mcap_error)?;
        let bytes_flushed =
            sync_handle
                .metadata()
                .map(|m| m.len())
                .map_err(|source| LogError::Io {
                    path: path.display().to_string(),
                    source,
                })?;

        Ok(LogWriter {
            path: path.to_path_buf(),
            writer,
            sync_handle,
            fsync: options.fsync,
            chunk_size_bytes: options.chunk_size_bytes.max(1),
            chunk_bytes: 0,
            chunks_closed: 0,
            bytes_flushed,
            channel_ids,
            messages: [0; CHANNELS],
            scratch: Vec::with_capacity(256),
            max_chunk_duration_ns: options.max_chunk_duration_ns,
            chunk_start_ns: None,
            clock_offset_ns: options.clock.map_or(0, |c| c.realtime_minus_monotonic_ns),
            scene: options
                .scene
                .map(|geometry| (geometry, bicycle_scene(&geometry, 0.0, 0.0, 0))),
            last_scene_ns: None,
        })
    }

    /// The constant added to every monotonic time to make the MCAP log and publish
    /// times, ns (0 without a [`ClockAnchor`]).
    pub fn clock_offset_ns(&self) -> i64 {
        self.clock_offset_ns
    }

    /// The file this writer writes.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Bytes of the file handed to the operating system so far: its size after the
    /// last closed chunk (the open chunk is not counted). A rotating caller compares
    /// this with its size limit.
    pub fn bytes_flushed(&self) -> u64 {
        self.bytes_flushed
    }

    /// Chunks of messages closed (and flushed, and synced per [`FsyncPolicy`]) so far
    /// (not counting the one `create` writes with the schemas and channels).
    pub fn chunks_closed(&self) -> u64 {
        self.chunks_closed
    }

    /// Writes one message on each per-tick channel. Each message's log time is the
    /// tick's deadline (`timing.deadline_ns`, plus the [`ClockAnchor`]'s offset when
    /// there is one) and its MCAP sequence is the tick number (`timing.tick`, modulo
    /// 2^32: MCAP sequences are 32-bit); the publish time is the record's own stamp
    /// where it has one (`sensor.stamp_ns`, `command.stamp_ns`) and the deadline
    /// otherwise, offset the same way.
    ///
    /// With a [`WriterOptions::scene`], the tick also draws the bicycle on
    /// [`CHANNEL_SCENE`] at the controller's roll and pendulum angle
    /// (`controller.state[0]`, `[2]`), unless the last scene is less than
    /// [`SCENE_PERIOD_NS`] older.
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when writing fails (a full disk, for example).
    pub fn write_tick(&mut self, record: &TickRecord) -> Result<(), LogError> {
        let log_time = record.timing.deadline_ns;
        // Truncation intended: MCAP's sequence field is 32 bits; the full tick number
        // is in the message itself.
        let sequence = record.timing.tick as u32;

        let sensor = proto::SensorSample::from(&record.sensor);
        self.write_proto(SENSOR, &sensor, sequence, log_time, record.sensor.stamp_ns)?;
        let command = proto::MotorCommand::from(&record.command);
        self.write_proto(
            COMMAND,
            &command,
            sequence,
            log_time,
            record.command.stamp_ns,
        )?;
        let k = &record.controller;
        let controller = proto::ControllerState::from(k);
        self.write_proto(CONTROLLER, &controller, sequence, log_time, log_time)?;
        let timing = proto::Timing::from(&record.timing);
        self.write_proto(TIMING, &timing, sequence, log_time, log_time)?;
        if let Some(r) = &record.raw {
            let raw = proto::RawSensorSample::from(r);
            self.write_proto(RAW, &raw, sequence, log_time, r.stamp_ns)?;
        }
        if let Some(e) = &record.estimate {
            let estimate = proto::Estimate::from(e);
            self.write_proto(ESTIMATE, &estimate, sequence, log_time, log_time)?;
        }
        let scene_due = self
            .last_scene_ns
            .is_none_or(|last| log_time >= last.saturating_add(SCENE_PERIOD_NS - SCENE_SLACK_NS));
        if scene_due && let Some((geometry, update)) = &mut self.scene {
            let [roll, _, pendulum_angle, ..] = k.state;
            let stamp = log_time.saturating_add_signed(self.clock_offset_ns);
            set_bicycle_pose(update, geometry, roll, pendulum_angle, stamp);
            self.scratch.clear();
            update
                .encode(&mut self.scratch)
                .map_err(|e| LogError::Format {
                    path: self.path.display().to_string(),
                    reason: format!("{CHANNEL_SCENE} message cannot be encoded: {e}"),
                })?;
            // Truncation intended, as for events.
            let sequence = self.messages[SCENE] as u32;
            self.write_scratch(SCENE, sequence, log_time, log_time)?;
            self.last_scene_ns = Some(log_time);
        }

        self.close_chunk_if_due(log_time)
    }

    /// Writes one raw sample the estimator was given on [`CHANNEL_RAW_SAMPLES`], at the
    /// log time of the tick that took it (its `deadline_ns`), its MCAP sequence the
    /// tick's (modulo 2^32).
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when writing fails.
    pub fn write_raw_sample(
        &mut self,
        tick: u64,
        deadline_ns: u64,
        raw: &RawRecord,
    ) -> Result<(), LogError> {
        let message = proto::RawSensorSample::from(raw);
        // Truncation intended, as for the ticks.
        self.write_proto(
            RAW_SAMPLES,
            &message,
            tick as u32,
            deadline_ns,
            raw.stamp_ns,
        )
    }

    /// Writes one [`StatsRecord`] on [`CHANNEL_STATS`], at log time
    /// `stats.window_end_ns`; its MCAP sequence counts the stats records (modulo
    /// 2^32).
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when writing fails.
    pub fn write_stats(&mut self, stats: &StatsRecord) -> Result<(), LogError> {
        let percentiles = |p: &Percentiles| proto::Percentiles {
            count: p.count,
            p50_ns: p.p50_ns,
            p99_ns: p.p99_ns,
            p999_ns: p.p999_ns,
            max_ns: p.max_ns,
        };
        let message = proto::Stats {
            window_start_ns: stats.window_start_ns,
            window_end_ns: stats.window_end_ns,
            ticks: stats.ticks,
            missed_ticks: stats.missed_ticks,
            dropped_records: stats.dropped_records,
            wake_latency: Some(percentiles(&stats.wake_latency)),
            ipc: Some(percentiles(&stats.ipc)),
            controller: Some(percentiles(&stats.controller)),
            sample_age: Some(percentiles(&stats.sample_age)),
            loop_allocations: stats.loop_allocations,
            send_allocations: stats.send_allocations,
        };
        // Truncation intended, as for events.
        let sequence = self.messages[STATS] as u32;
        let log_time = stats.window_end_ns;
        self.write_proto(STATS, &message, sequence, log_time, log_time)
    }

    /// Writes one event on [`CHANNEL_EVENTS`] as the JSON object
    /// `{"stamp_ns": stamp_ns, "kind": kind, "detail": detail}`, at log time `stamp_ns`
    /// (offset by the [`ClockAnchor`]), and the same event as a Foxglove log line
    /// ([`event_log`], at `level`) on [`CHANNEL_LOG`] at the same log time.
    ///
    /// `kind` says what happened; `detail` is any JSON value. The daemon's events are
    /// types (`standstill_controller::events`), written through one function that
    /// gives their kind, level and detail.
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when writing fails.
    pub fn write_event(
        &mut self,
        stamp_ns: u64,
        kind: &str,
        level: EventLevel,
        detail: &serde_json::Value,
    ) -> Result<(), LogError> {
        self.scratch.clear();
        let message = EventMessage {
            stamp_ns,
            kind,
            detail,
        };
        serde_json::to_writer(&mut self.scratch, &message).map_err(|e| LogError::Format {
            path: self.path.display().to_string(),
            reason: format!("event {kind:?} cannot be serialized as JSON: {e}"),
        })?;
        // Truncation intended, as for ticks: the count of events modulo 2^32.
        let sequence = self.messages[EVENTS] as u32;
        self.write_scratch(EVENTS, sequence, stamp_ns, stamp_ns)?;

        let line = event_log(
            stamp_ns.saturating_add_signed(self.clock_offset_ns),
            kind,
            level,
            detail,
        );
        self.scratch.clear();
        line.encode(&mut self.scratch)
            .map_err(|e| LogError::Format {
                path: self.path.display().to_string(),
                reason: format!("{CHANNEL_LOG} line of event {kind:?} cannot be encoded: {e}"),
            })?;
        let sequence = self.messages[LOG] as u32;
        self.write_scratch(LOG, sequence, stamp_ns, stamp_ns)
    }

    /// Closes the current chunk, hands everything written so far to the operating
    /// system (so that it survives the process being killed) and, with
    /// [`FsyncPolicy::Chunk`], `fdatasync`s the file (so that it survives a power cut).
    /// The writer does this by itself whenever a chunk reaches
    /// [`WriterOptions::chunk_size_bytes`] or spans
    /// [`WriterOptions::max_chunk_duration_ns`]; call it at a shutdown that cannot
    /// [`finish`](Self::finish).
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when writing fails, [`LogError::Io`] when syncing fails.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.chunk_start_ns = None;
        let had_chunk = self.chunk_bytes > 0;
        self.chunk_bytes = 0;
        // mcap's flush ends the open chunk (writing the chunk record and its message
        // indexes) and then flushes the `BufWriter` into the file.
        self.writer.flush().map_err(|source| LogError::Mcap {
            path: self.path.display().to_string(),
            source,
        })?;
        let io_error = |source| LogError::Io {
            path: self.path.display().to_string(),
            source,
        };
        if self.fsync == FsyncPolicy::Chunk {
            self.sync_handle.sync_data().map_err(io_error)?;
        }
        self.bytes_flushed = self.sync_handle.metadata().map_err(io_error)?.len();
        if had_chunk {
            self.chunks_closed += 1;
        }
        Ok(())
    }

    /// Closes the last chunk, writes the summary section (indexes and statistics) and
    /// the footer, and syncs the file to disk.
    ///
    /// # Errors
    ///
    /// [`LogError::Mcap`] when the summary cannot be written, [`LogError::Io`] when
    /// the file cannot be flushed or synced.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        let path = self.path.display().to_string();
        let summary = self.writer.finish().map_err(|source| LogError::Mcap {
            path: path.clone(),
            source,
        })?;
        let io_error = |source| LogError::Io {
            path: path.clone(),
            source,
        };
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| io_error(e.into_error()))?;
        file.sync_all().map_err(io_error)?;
        let bytes = file.metadata().map_err(io_error)?.len();
        let chunks = summary
            .stats
            .map_or(summary.chunk_indexes.len() as u64, |s| {
                u64::from(s.chunk_count)
            });
        Ok(LogSummary {
            messages: CHANNEL_ORDER
                .iter()
                .zip(self.messages)
                .map(|(name, count)| ((*name).to_string(), count))
                .collect(),
            chunks,
            bytes,
        })
    }

    fn write_proto(
        &mut self,
        slot: usize,
        message: &impl prost::Message,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), LogError> {
        self.scratch.clear();
        // Encoding into a Vec cannot run out of room, so this error is unreachable in
        // practice; it is still reported rather than unwrapped.
        message
            .encode(&mut self.scratch)
            .map_err(|e| LogError::Format {
                path: self.path.display().to_string(),
                reason: format!("{} message cannot be encoded: {e}", CHANNEL_ORDER[slot]),
            })?;
        self.write_scratch(slot, sequence, log_time, publish_time)
    }

    /// Writes the scratch buffer as one message; `log_time` and `publish_time` are
    /// monotonic, and are offset onto the wall clock here, the one place.
    fn write_scratch(
        &mut self,
        slot: usize,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
    ) -> Result<(), LogError> {
        let header = MessageHeader {
            channel_id: self.channel_ids[slot],
            sequence,
            log_time: log_time.saturating_add_signed(self.clock_offset_ns),
            publish_time: publish_time.saturating_add_signed(self.clock_offset_ns),
        };
        self.writer
            .write_to_known_channel(&header, &self.scratch)
            .map_err(|source| LogError::Mcap {
                path: self.path.display().to_string(),
                source,
            })?;
        self.messages[slot] += 1;
        self.chunk_bytes += MESSAGE_RECORD_OVERHEAD + self.scratch.len() as u64;
        Ok(())
    }

    /// Closes the chunk once it is full or old enough; called after each tick, so
    /// that a tick's four messages share a chunk.
    fn close_chunk_if_due(&mut self, log_time: u64) -> Result<(), LogError> {
        if self.chunk_bytes >= self.chunk_size_bytes {
            return self.flush();
        }
        let Some(max_duration) = self.max_chunk_duration_ns else {
            return Ok(());
        };
        match self.chunk_start_ns {
            None => self.chunk_start_ns = Some(log_time),
            Some(start) if log_time.saturating_sub(start) >= max_duration => self.flush()?,
            Some(_) => {}
        }
        Ok(())
    }
}
