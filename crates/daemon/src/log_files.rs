//! Where the log goes, on the logger thread: one explicit file, or a directory of
//! files named by their wall-clock start in UTC, rotated by size and age, with a
//! retention limit; and what happens when the disk refuses to write.
//!
//! A [`LogSink`] wraps the current [`LogWriter`]. A write error never reaches the
//! loop: the sink counts what it could not write (records, events), says so on stderr
//! once, and keeps going; in directory mode it tries a new file at most once a second
//! of log time, so a disk that frees up (retention, an operator) is used again. Every
//! file begins with the run's start-up event, so each one replays on its own.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use crate::config::LogConfig;
use standstill_controller::events::{
    ClockReading, LogEvent, LogFileRef, StartupEvent, write_event,
};
use standstill_dynamics::BikeParams;
use standstill_log::{
    LogError, LogSummary, LogWriter, PendulumKind, SceneGeometry, StatsRecord, TickRecord,
    WriterOptions,
};

/// Prefix of the files of a log directory; retention only ever deletes files with it.
pub const FILE_PREFIX: &str = "standstilld-";
/// Extension of the log files.
pub const FILE_SUFFIX: &str = ".mcap";
/// Log time between two attempts at a new file after a failure, ns.
const RETRY_NS: u64 = 1_000_000_000;

/// Rotation and retention of a log directory.
#[derive(Debug, Clone, PartialEq)]
pub struct DirectoryPolicy {
    /// The directory.
    pub dir: PathBuf,
    /// Start a new file once the current one has more than this on disk, bytes.
    pub max_file_bytes: u64,
    /// Start a new file once the current one spans this much log time, ns.
    pub max_age_ns: u64,
    /// Delete the oldest files beyond this total, bytes; 0 keeps everything.
    pub retention_bytes: u64,
}

/// Where the log goes (see [`LogConfig`] for how its keys choose).
#[derive(Debug, Clone, PartialEq)]
pub enum LogTarget {
    /// One explicit file, which must not exist: no rotation, no retention.
    File(PathBuf),
    /// A directory of rotated files.
    Directory(DirectoryPolicy),
}

impl LogTarget {
    /// `log.path` when given, the directory `log.dir` otherwise.
    pub fn from_config(log: &LogConfig) -> Self {
        match &log.path {
            Some(path) => Self::File(path.clone()),
            None => Self::Directory(DirectoryPolicy {
                dir: log.dir.clone(),
                max_file_bytes: log.max_file_bytes,
                max_age_ns: (log.max_age_s * 1e9) as u64,
                retention_bytes: log.retention_bytes,
            }),
        }
    }
}

/// What could not be written, for the shutdown event and the final message.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IoErrorCounts {
    /// Tick records dropped because writing them failed.
    pub dropped_records: u64,
    /// Events and `/stats` records dropped because writing them failed.
    pub dropped_events: u64,
    /// Write, sync, rotation or retention errors in all.
    pub errors: u64,
    /// The first error, as text.
    pub first_error: Option<String>,
}

impl IoErrorCounts {
    /// As the `log_io` member of the shutdown event.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "dropped_records": self.dropped_records,
            "dropped_events": self.dropped_events,
            "errors": self.errors,
            "first_error": self.first_error,
        })
    }
}

/// The log as the logger thread writes it: the current file and its successors.
#[derive(Debug)]
pub struct LogSink {
    target: LogTarget,
    options: WriterOptions,
    writer: LogWriter,
    files: Vec<PathBuf>,
    startup: Option<StartupEvent>,
    /// Log time of the first tick in the current file.
    file_start_ns: Option<u64>,
    /// The current file has failed a write (mcap refuses every later one).
    failed: bool,
    /// No new file is tried before this log time.
    retry_after_ns: u64,
    counts: IoErrorCounts,
    first_error: Option<LogError>,
    health: Arc<LogHealth>,
}

/// The log's health for other threads (the operator thread puts it on the status
/// service): the sink's error counts, mirrored in atomics.
#[derive(Debug, Default)]
pub struct LogHealth {
    errors: AtomicU64,
    lost: AtomicU64,
}

impl LogHealth {
    /// Errors writing, syncing, rotating or pruning the log so far.
    pub fn errors(&self) -> u64 {
        self.errors.load(Ordering::Relaxed)
    }

    /// Records, events and stats lost to those errors so far.
    pub fn lost(&self) -> u64 {
        self.lost.load(Ordering::Relaxed)
    }

    fn publish(&self, counts: &IoErrorCounts) {
        self.errors.store(counts.errors, Ordering::Relaxed);
        self.lost.store(
            counts.dropped_records + counts.dropped_events,
            Ordering::Relaxed,
        );
    }
}

impl LogSink {
    /// Opens the first file: `path` for [`LogTarget::File`], a new file in the
    /// directory (created when missing) for [`LogTarget::Directory`], followed by the
    /// retention pass. An error here is an error at start-up: nothing is running yet.
    ///
    /// # Errors
    /// [`LogError::AlreadyExists`] for an existing explicit file, [`LogError::Io`]
    /// naming the directory or the file when it cannot be created or written.
    pub fn open(target: LogTarget, options: WriterOptions) -> Result<Self, LogError> {
        let writer = match &target {
            LogTarget::File(path) => LogWriter::create(path, &options)?,
            LogTarget::Directory(policy) => {
                std::fs::create_dir_all(&policy.dir).map_err(|source| LogError::Io {
                    path: policy.dir.display().to_string(),
                    source,
                })?;
                new_file_in(&policy.dir, &options)?
            }
        };
        let mut sink = Self {
            files: vec![writer.path().to_path_buf()],
            target,
            options,
            writer,
            startup: None,
            file_start_ns: None,
            failed: false,
            retry_after_ns: 0,
            counts: IoErrorCounts::default(),
            first_error: None,
            health: Arc::new(LogHealth::default()),
        };
        sink.enforce_retention();
        Ok(sink)
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        self.writer.path()
    }

    /// Every file of this run, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// What could not be written so far.
    pub fn io_errors(&self) -> &IoErrorCounts {
        &self.counts
    }

    /// The same counts, readable from other threads while the sink writes.
    pub fn health(&self) -> Arc<LogHealth> {
        Arc::clone(&self.health)
    }

    /// Writes the start-up event into the current file and keeps it for the top of
    /// every later file; each copy gets a `log_file` member (index, path, previous
    /// file) and is otherwise the same.
    pub fn write_startup(&mut self, stamp_ns: u64, startup: StartupEvent) {
        self.startup = Some(startup);
        self.write_startup_copy(stamp_ns);
    }

    fn write_startup_copy(&mut self, stamp_ns: u64) {
        let Some(startup) = &self.startup else {
            return;
        };
        let index = self.files.len() - 1;
        let copy = StartupEvent {
            log_file: Some(LogFileRef {
                index: index as u64,
                path: self.writer.path().display().to_string(),
                previous: index
                    .checked_sub(1)
                    .map(|i| self.files[i].display().to_string()),
            }),
            ..startup.clone()
        };
        self.write(stamp_ns, &copy);
    }

    /// Writes one tick, first starting a new file when the current one is due (in
    /// directory mode). A failure is counted, never returned.
    pub fn write_tick(&mut self, record: &TickRecord) {
        let log_time = record.timing.deadline_ns;
        if self.new_file_due(log_time) {
            self.rotate(log_time);
        }
        self.file_start_ns.get_or_insert(log_time);
        if let Err(e) = self.writer.write_tick(record) {
            self.counts.dropped_records += 1;
            self.note_error(e);
        }
    }

    /// Writes one raw sample the estimator was given (after its tick's record, in the
    /// same file); a failure is counted with the records, never returned.
    pub fn write_raw_sample(&mut self, entry: &crate::logger::RawSampleEntry) {
        if let Err(e) = self
            .writer
            .write_raw_sample(entry.tick, entry.deadline_ns, &entry.raw)
        {
            self.counts.dropped_records += 1;
            self.note_error(e);
        }
    }

    /// Writes one event ([`write_event`]); a failure is counted, never returned.
    pub fn write<E: LogEvent>(&mut self, stamp_ns: u64, event: &E) {
        if let Err(e) = write_event(&mut self.writer, stamp_ns, event) {
            self.counts.dropped_events += 1;
            self.note_error(e);
        }
    }

    /// Writes one `/stats` record; a failure is counted with the events, never
    /// returned.
    pub fn write_stats(&mut self, stats: &StatsRecord) {
        if let Err(e) = self.writer.write_stats(stats) {
            self.counts.dropped_events += 1;
            self.note_error(e);
        }
    }

    /// Finishes the current file (summary, footer, sync): attempted even after write
    /// errors. Returns the last file's summary.
    ///
    /// # Errors
    /// The first write error of the run when there was one (the file is finished all
    /// the same, as far as the disk allows), otherwise the error of finishing.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        let finished = self.writer.finish();
        match (self.first_error.take(), finished) {
            (Some(first), _) => Err(first),
            (None, result) => result,
        }
    }

    fn new_file_due(&self, log_time: u64) -> bool {
        let LogTarget::Directory(policy) = &self.target else {
            return false;
        };
        if log_time < self.retry_after_ns {
            return false;
        }
        self.failed
            || self.writer.bytes_flushed() > policy.max_file_bytes
            || self
                .file_start_ns
                .is_some_and(|start| log_time.saturating_sub(start) >= policy.max_age_ns)
    }

    /// A new file in the directory; the old one is finished only once the new one is
    /// open, so a failure to open leaves the log where it was.
    fn rotate(&mut self, log_time: u64) {
        let LogTarget::Directory(policy) = &self.target else {
            return;
        };
        match new_file_in(&policy.dir, &self.options) {
            Ok(new) => {
                let old = std::mem::replace(&mut self.writer, new);
                self.files.push(self.writer.path().to_path_buf());
                if self.failed {
                    // mcap refuses to finish after a failed write; dropping it is all
                    // that can be done for that file (read_log recovers its chunks).
                    drop(old);
                } else if let Err(e) = old.finish() {
                    self.note_error(e);
                }
                self.failed = false;
                self.file_start_ns = None;
                self.write_startup_copy(log_time);
                self.enforce_retention();
            }
            Err(e) => {
                self.retry_after_ns = log_time.saturating_add(RETRY_NS);
                self.note_error(e);
            }
        }
    }

    /// Deletes the oldest `standstilld-*.mcap` files of the directory until they total
    /// at most `retention_bytes`; never the file being written.
    fn enforce_retention(&mut self) {
        let LogTarget::Directory(policy) = &self.target else {
            return;
        };
        if policy.retention_bytes == 0 {
            return;
        }
        let entries = match std::fs::read_dir(&policy.dir) {
            Ok(entries) => entries,
            Err(source) => {
                let dir = policy.dir.display().to_string();
                self.note_error(LogError::Io { path: dir, source });
                return;
            }
        };
        let mut files: Vec<(SystemTime, PathBuf, u64)> = entries
            .filter_map(Result::ok)
            .filter(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                name.starts_with(FILE_PREFIX) && name.ends_with(FILE_SUFFIX)
            })
            .filter_map(|e| {
                let meta = e.metadata().ok()?;
                meta.is_file()
                    .then(|| (meta.modified().unwrap_or(UNIX_EPOCH), e.path(), meta.len()))
            })
            .collect();
        // Oldest first; names begin with the UTC start, so they break ties in order.
        files.sort();
        let mut total: u64 = files.iter().map(|f| f.2).sum();
        let current = self.writer.path().to_path_buf();
        let mut errors = Vec::new();
        for (_, path, len) in files {
            if total <= policy.retention_bytes {
                break;
            }
            if path == current {
                continue;
            }
            match std::fs::remove_file(&path) {
                Ok(()) => {
                    eprintln!("standstilld: log retention: deleted {}", path.display());
                    total -= len;
                }
                Err(source) => errors.push(LogError::Io {
                    path: path.display().to_string(),
                    source,
                }),
            }
        }
        for e in errors {
            self.note_error(e);
        }
    }

    fn note_error(&mut self, error: LogError) {
        self.counts.errors += 1;
        self.health.publish(&self.counts);
        if matches!(error, LogError::Io { .. } | LogError::Mcap { .. }) {
            self.failed = true;
        }
        if self.first_error.is_none() {
            // Once: a full disk fails every write, and stderr must not flood.
            eprintln!(
                "standstilld: writing the log failed: {error}; the loop keeps running, and \
                 what cannot be written is counted (shutdown event, final message)"
            );
            self.counts.first_error = Some(error.to_string());
            self.first_error = Some(error);
        }
    }
}

/// How many numbered names (`-1`, `-2`, ...) are tried after the first is taken.
const MAX_NAME_ATTEMPTS: u32 = 10_000;

/// The names a new file of the log directory `dir` takes, in the order they are tried:
/// `standstilld-20261216T221530Z-<pid>.mcap` by the current UTC time and this
/// process, then `-1`, `-2`, ... before the extension when that name is taken (two
/// files within one second).
fn file_names_in(dir: &Path) -> impl Iterator<Item = PathBuf> + '_ {
    let stem = format!(
        "{FILE_PREFIX}{}-{}",
        utc_compact(unix_now_ns()),
        std::process::id()
    );
    (0..=MAX_NAME_ATTEMPTS).map(move |attempt| {
        dir.join(if attempt == 0 {
            format!("{stem}{FILE_SUFFIX}")
        } else {
            format!("{stem}-{attempt}{FILE_SUFFIX}")
        })
    })
}

/// Creates a new file in `dir`, the first of [`file_names_in`] that does not exist
/// (created with `O_EXCL`, so a name taken meanwhile is skipped). A file whose header
/// cannot be written is removed again, so a full disk does not fill the directory with
/// empty files.
fn new_file_in(dir: &Path, options: &WriterOptions) -> Result<LogWriter, LogError> {
    let mut taken = None;
    for path in file_names_in(dir) {
        match LogWriter::create(&path, options) {
            Ok(writer) => return Ok(writer),
            Err(e @ LogError::AlreadyExists { .. }) => taken = Some(e),
            Err(e) => {
                if !matches!(e, LogError::Io { .. }) {
                    // The file was created, its header was not written.
                    let _ = std::fs::remove_file(&path);
                }
                return Err(e);
            }
        }
    }
    Err(taken.unwrap_or_else(|| LogError::AlreadyExists {
        path: dir.display().to_string(),
    }))
}

/// The path a new log file in `dir` would have now, named as `run` names the files
/// of its log directory (the first of those names that does not exist), for a process
/// that hands the file to another: the demo gives it to `run` as `log.path`, which
/// creates it and refuses to start if a file appeared there meanwhile.
///
/// # Errors
/// [`LogError::AlreadyExists`] when every name is taken.
pub fn new_file_path(dir: &Path) -> Result<PathBuf, LogError> {
    let mut last = None;
    for path in file_names_in(dir) {
        if std::fs::symlink_metadata(&path).is_err() {
            return Ok(path);
        }
        last = Some(path);
    }
    Err(LogError::AlreadyExists {
        path: last
            .unwrap_or_else(|| dir.to_path_buf())
            .display()
            .to_string(),
    })
}

/// What the log's `/scene` draws of a preset's bicycle: its centre-of-mass height, the
/// pendulum's hinge height and length, and which pendulum it is (the drawn-only sizes
/// at their defaults).
pub fn scene_geometry(bike: &BikeParams) -> SceneGeometry {
    match bike {
        BikeParams::Lateral(p) => SceneGeometry::new(
            PendulumKind::Lateral,
            p.bike_com_height_m,
            p.pendulum_hinge_height_m,
            p.pendulum_length_m,
        ),
        BikeParams::Vertical(p) => SceneGeometry::new(
            PendulumKind::Vertical,
            p.bike_com_height_m,
            p.pendulum_hinge_height_m,
            p.pendulum_length_m,
        ),
    }
}

/// Wall-clock time now, ns since the Unix epoch (0 on a clock before 1970).
pub fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// The civil date and time in UTC of `unix_ns`: year, month, day, hour, minute,
/// second, nanosecond. Howard Hinnant's `civil_from_days`, exact for the proleptic
/// Gregorian calendar (no leap seconds, as in Unix time).
fn utc_fields(unix_ns: u64) -> (u64, u64, u64, u64, u64, u64, u64) {
    let secs = unix_ns / 1_000_000_000;
    let nanos = unix_ns % 1_000_000_000;
    let days = secs / 86_400;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z / 146_097;
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + u64::from(month <= 2);
    (
        year,
        month,
        day,
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        nanos,
    )
}

/// `unix_ns` as RFC 3339 in UTC with nanoseconds: `2026-12-16T22:15:30.123456789Z`.
pub fn utc_rfc3339(unix_ns: u64) -> String {
    let (y, mo, d, h, mi, s, ns) = utc_fields(unix_ns);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}.{ns:09}Z")
}

/// `unix_ns` as the compact UTC stamp of file names: `20261216T221530Z`.
pub fn utc_compact(unix_ns: u64) -> String {
    let (y, mo, d, h, mi, s, _) = utc_fields(unix_ns);
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

/// A wall-clock reading with the monotonic time it was taken at: the pair maps any
/// logged monotonic stamp to wall-clock time.
pub fn clock_reading(unix_ns: u64, monotonic_ns: u64) -> ClockReading {
    ClockReading {
        utc: utc_rfc3339(unix_ns),
        unix_ns,
        monotonic_ns,
        tick: None,
    }
}

/// The machine's host name (Linux: `/proc/sys/kernel/hostname`), or `unknown`.
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_owned())
}

#[cfg(test)]
mod tests {
    use super::*;
    use standstill_log::read_log;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!(
            "standstilld-logfiles-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn tick(i: u64) -> TickRecord {
        let mut record = TickRecord::default();
        record.timing.tick = i;
        record.timing.deadline_ns = 1_000_000_000 + i * 10_000_000;
        record.controller.tick = i;
        record.sensor.roll_rad = (i as f64 * 0.37).sin();
        record
    }

    fn log_files_in(dir: &Path) -> Vec<PathBuf> {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .expect("read dir")
            .map(|e| e.expect("entry").path())
            .filter(|p| {
                let name = p.file_name().expect("name").to_string_lossy().into_owned();
                name.starts_with(FILE_PREFIX) && name.ends_with(FILE_SUFFIX)
            })
            .collect();
        files.sort();
        files
    }

    /// Rotation by size: every file is a whole MCAP log that starts with the same
    /// start-up event, and the files together hold every tick once, in order.
    #[test]
    fn rotated_files_are_standalone_and_together_hold_every_tick() {
        let dir = scratch("rotate");
        let policy = DirectoryPolicy {
            dir: dir.clone(),
            max_file_bytes: 20_000,
            max_age_ns: u64::MAX,
            retention_bytes: 0,
        };
        // One anchor for the run: every file maps monotonic time to the wall clock by
        // the same constant, so the files line up in Foxglove.
        let clock = standstill_log::ClockAnchor::from_reading(1_765_238_400_000_000_000, 3);
        let options = WriterOptions {
            chunk_size_bytes: 4096,
            clock: Some(clock),
            ..WriterOptions::default()
        };
        let mut sink = LogSink::open(LogTarget::Directory(policy), options).expect("open");
        let detail = StartupEvent {
            pid: Some(7),
            ..StartupEvent::default()
        };
        sink.write_startup(5, detail.clone());
        let n = 3_000;
        for i in 0..n {
            sink.write_tick(&tick(i));
        }
        let files = sink.files().to_vec();
        sink.finish().expect("finish");
        assert!(files.len() >= 3, "{} files", files.len());
        assert_eq!(log_files_in(&dir), {
            let mut sorted = files.clone();
            sorted.sort();
            sorted
        });
        let empty_path = dir.join("empty.mcap.tmp");
        let empty_options = WriterOptions {
            clock: Some(clock),
            ..WriterOptions::default()
        };
        let empty_log_bytes = LogWriter::create(&empty_path, &empty_options)
            .expect("create")
            .finish()
            .expect("finish")
            .bytes;
        let _ = std::fs::remove_file(&empty_path);
        let mut all_ticks = Vec::new();
        for (index, file) in files.iter().enumerate() {
            let log = read_log(file).expect("read");
            assert!(
                log.recovery.complete,
                "{}: {}",
                file.display(),
                log.recovery
            );
            let first = log.events.first().expect("an event");
            assert_eq!(first.kind, "startup");
            let startup: StartupEvent = serde_json::from_str(&first.json).expect("json");
            assert_eq!(startup.pid, detail.pid);
            assert_eq!(startup.log_file.map(|f| f.index), Some(index as u64));
            assert_eq!(log.clock, Some(clock), "{}", file.display());
            // The limit is checked per closed chunk, on top of what every file holds
            // anyway (the schemas, written at the start and again in the summary: the
            // size of an empty log); one chunk may cross it.
            let len = std::fs::metadata(file).expect("stat").len();
            assert!(
                len < 20_000 + empty_log_bytes + 10_000,
                "{}: {len} bytes (an empty log is {empty_log_bytes})",
                file.display()
            );
            all_ticks.extend_from_slice(&log.channels["/timing"].integers["tick"]);
        }
        assert_eq!(all_ticks, (0..n).collect::<Vec<_>>());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn files_rotate_on_age_too() {
        let dir = scratch("age");
        let policy = DirectoryPolicy {
            dir: dir.clone(),
            max_file_bytes: u64::MAX,
            max_age_ns: 2_000_000_000,
            retention_bytes: 0,
        };
        let mut sink =
            LogSink::open(LogTarget::Directory(policy), WriterOptions::default()).expect("open");
        // 10 s of ticks at 100 Hz: a new file at 2, 4, 6, 8 s.
        for i in 0..1_000 {
            sink.write_tick(&tick(i));
        }
        let files = sink.files().to_vec();
        sink.finish().expect("finish");
        assert_eq!(files.len(), 5);
        for file in &files {
            let ticks = read_log(file).expect("read").channels["/timing"].len();
            assert_eq!(ticks, 200, "{}", file.display());
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn retention_deletes_the_oldest_logs_only() {
        let dir = scratch("retention");
        std::fs::create_dir_all(&dir).expect("mkdir");
        // Old logs of earlier runs (oldest by name and by time), and a file that is
        // not a standstilld log, which retention must leave alone whatever its size.
        let old: Vec<PathBuf> = (0..3)
            .map(|i| dir.join(format!("{FILE_PREFIX}2000010{}T000000Z-1.mcap", i + 1)))
            .collect();
        for path in &old {
            std::fs::write(path, vec![0_u8; 30_000]).expect("write");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let other = dir.join("notes.mcap");
        std::fs::write(&other, vec![0_u8; 500_000]).expect("write");
        let policy = DirectoryPolicy {
            dir: dir.clone(),
            max_file_bytes: u64::MAX,
            max_age_ns: u64::MAX,
            retention_bytes: 50_000,
        };
        let sink =
            LogSink::open(LogTarget::Directory(policy), WriterOptions::default()).expect("open");
        let current = sink.path().to_path_buf();
        // 90 000 bytes of old logs plus the new file's header (a few kB): without the
        // oldest 60 000 + header > 50 000, so the second goes too, then 30 000 + header.
        assert!(!old[0].exists() && !old[1].exists());
        assert!(old[2].exists() && other.exists() && current.exists());
        sink.finish().expect("finish");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unwritable_directory_is_an_error_naming_it() {
        let file = scratch("not-a-dir");
        std::fs::write(&file, b"a file, not a directory").expect("write");
        let policy = DirectoryPolicy {
            dir: file.join("logs"),
            max_file_bytes: u64::MAX,
            max_age_ns: u64::MAX,
            retention_bytes: 0,
        };
        let e = LogSink::open(LogTarget::Directory(policy), WriterOptions::default())
            .expect_err("cannot create a directory under a file");
        assert!(e.to_string().contains("not-a-dir"), "{e}");
        let _ = std::fs::remove_file(&file);
    }

    #[test]
    fn a_new_file_path_is_a_free_name_of_the_directory() {
        let dir = scratch("new-path");
        std::fs::create_dir_all(&dir).expect("mkdir");
        let first = new_file_path(&dir).expect("a free name");
        assert_eq!(first.parent(), Some(dir.as_path()));
        let name = first
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        assert!(
            name.starts_with(FILE_PREFIX) && name.ends_with(FILE_SUFFIX),
            "{name}"
        );
        assert!(!first.exists());
        // Once taken, the next is another name (`-1`, or the next second's).
        std::fs::write(&first, b"taken").expect("write");
        let second = new_file_path(&dir).expect("another free name");
        assert_ne!(first, second);
        assert!(!second.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn utc_formatting_matches_known_dates() {
        // Oracles: the epoch, a leap day, and 1.7e9 s (a widely quoted instant).
        assert_eq!(utc_rfc3339(0), "1970-01-01T00:00:00.000000000Z");
        assert_eq!(
            utc_rfc3339(951_782_400_000_000_000 + 1),
            "2000-02-29T00:00:00.000000001Z"
        );
        assert_eq!(utc_compact(1_700_000_000_000_000_000), "20231114T221320Z");
        assert_eq!(utc_compact(1_798_150_530_000_000_000), "20261224T221530Z");
        // Every day boundary of four years maps to the next calendar day.
        let mut last = utc_fields(0);
        for day in 1..(4 * 366) {
            let f = utc_fields(day * 86_400 * 1_000_000_000);
            assert!((f.0, f.1, f.2) > (last.0, last.1, last.2));
            assert_eq!((f.3, f.4, f.5), (0, 0, 0));
            last = f;
        }
    }
}
