//! The operators' side of the daemon: a thread that owns the operators' Unix socket, so
//! that the control loop never talks to an operator's tool itself, and that checks who
//! is asking.
//!
//! **Who may ask.** The socket (`<runtime_dir>/<prefix>.sock`, [`IpcConfig::operator_socket`])
//! is mode 0660, owned by the daemon's user and the group `ipc.operators_group`
//! (`standstill-operators`), so the kernel lets only that user, the group's members and
//! root connect; everyone else's `connect` fails with "permission denied", which the
//! tools turn into a sentence naming the group ([`DaemonError::PermissionDenied`]). On
//! each connection the thread reads the caller's credentials from the kernel
//! (`SO_PEERCRED`, not the tool's word), checks them again against the same rule, and
//! hands the caller's uid and pid with the request to the loop, which logs them in the
//! request's event on `/events`. Nothing here touches iceoryx2, so a disarm works
//! whatever state the shared memory is in.
//!
//! **The protocol.** One JSON line each way: a [`Question`] (`{"action":"arm"}`,
//! `"disarm"` or `"status"`), then an [`Answer`]: the result of the tick that handled an
//! arm or disarm, with that tick's [`DaemonStatus`], or the newest status; or an error.
//!
//! **Why a thread.** A tool's connection, its reads and its writes land here, on the
//! normal scheduler, never in a tick. The loop and this thread share two bounded
//! lock-free queues (rtrb): arm requests in (oldest first, one taken per tick, so that
//! each gets its own tick and result) and the loop's [`DaemonStatus`] out, one a tick.
//! The thread polls every [`POLL_INTERVAL`], so a request reaches the loop, and its
//! answer the tool, within about a millisecond more than a tick.

use std::io::{ErrorKind, Read, Write};
use std::os::unix::fs::{FileTypeExt, MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use standstill_controller::contract::{
    ARM_ACTION_ARM, ARM_ACTION_DISARM, ArmRequest, DaemonStatus,
};

use crate::DaemonError;
use crate::config::IpcConfig;
use crate::log_files::LogHealth;
use crate::rt;

/// How often the thread accepts, reads, moves requests in and answers.
pub const POLL_INTERVAL: Duration = Duration::from_millis(1);
/// Arm requests waiting for the loop; more than a person can type between two ticks.
const REQUEST_QUEUE: usize = 16;
/// Statuses waiting for the thread: the loop pushes one a tick; the thread takes them
/// every millisecond.
const STATUS_QUEUE: usize = 64;
/// Tools connected at once; one more is answered "busy" and closed.
const MAX_CLIENTS: usize = 16;
/// Longest question, bytes.
const MAX_QUESTION: usize = 256;
/// How long a tool may take to ask, and the loop to answer, before the connection is
/// closed.
const CLIENT_DEADLINE: Duration = Duration::from_secs(3);

/// What a tool asks, one JSON line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Question {
    /// What to do.
    pub action: Ask,
}

/// The actions a tool may ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Ask {
    /// Engage the controller.
    Arm,
    /// Motor off, a latched fault cleared.
    Disarm,
    /// The newest status, nothing changed.
    Status,
}

/// The daemon's answer, one JSON line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Answer {
    /// For an arm or disarm: its result code (`RequestResult::code`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub result: Option<u32>,
    /// The status of the tick that handled the request, or the newest.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub status: Option<DaemonStatus>,
    /// Why the question was not answered (refused, malformed, the daemon stopping).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl Answer {
    fn error(text: impl Into<String>) -> Self {
        Self {
            result: None,
            status: None,
            error: Some(text.into()),
        }
    }
}

/// The loop's ends of the operator thread's queues.
#[derive(Debug)]
pub struct OperatorQueues {
    /// Arm requests, oldest first.
    pub requests: rtrb::Consumer<ArmRequest>,
    /// The loop's status, one a tick.
    pub status: rtrb::Producer<DaemonStatus>,
}

/// What the operator thread counted, for the shutdown event.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OperatorCounts {
    /// Arm and disarm requests handed to the loop.
    pub requests: u64,
    /// Arm requests dropped because the loop's queue was full.
    pub dropped_requests: u64,
    /// Answers written to tools (results and statuses).
    pub answers: u64,
    /// Connections refused: a caller outside the operators (past the socket's mode,
    /// which should not happen), more tools than [`MAX_CLIENTS`], a malformed question.
    pub refused: u64,
    /// Connections closed unanswered (the tool went away or took too long).
    pub abandoned: u64,
}

impl OperatorCounts {
    /// The JSON form, for the shutdown event.
    pub fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "requests": self.requests,
            "dropped_requests": self.dropped_requests,
            "answers": self.answers,
            "refused": self.refused,
            "abandoned": self.abandoned,
        })
    }
}

/// Who may use the socket, as the daemon set it up (for the start-up event).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct OperatorAccess {
    /// The socket.
    pub socket: PathBuf,
    /// Its mode (0660 with the group, 0600 without).
    pub mode: u32,
    /// The operators' group, when it exists and owns the socket.
    pub group: Option<String>,
    /// Its gid.
    pub gid: Option<u32>,
    /// Why the group does not own the socket, when it does not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub problem: Option<String>,
}

/// The running operator thread.
#[derive(Debug)]
pub struct Operator {
    handle: JoinHandle<OperatorCounts>,
    stop: Arc<AtomicBool>,
    socket: PathBuf,
}

impl Operator {
    /// Binds the operators' socket of `ipc` and starts the thread on it. Call it after
    /// the daemon's own iceoryx2 publisher is created: a second daemon on the prefix has
    /// been refused by then, so a socket already at the path is a dead daemon's and is
    /// replaced. Every status it answers carries the log's health from `log` (the logger
    /// thread's counts, which the loop does not see).
    ///
    /// Spawn it before the loop's thread switches to `SCHED_FIFO`, as the logger.
    ///
    /// # Errors
    /// [`DaemonError::UnsafeRuntime`] when something other than this user's socket is
    /// at the path; [`DaemonError::Os`] when the socket cannot be bound or the thread
    /// spawned.
    pub fn spawn(
        ipc: &IpcConfig,
        log: Arc<LogHealth>,
    ) -> Result<(Self, OperatorQueues, OperatorAccess), DaemonError> {
        let (listener, access) = bind(ipc)?;
        let (request_tx, request_rx) = rtrb::RingBuffer::<ArmRequest>::new(REQUEST_QUEUE);
        let (status_tx, status_rx) = rtrb::RingBuffer::<DaemonStatus>::new(STATUS_QUEUE);
        let stop = Arc::new(AtomicBool::new(false));
        let server = Server {
            listener,
            rule: Rule {
                own_uid: nix::unistd::Uid::effective().as_raw(),
                operators_gid: access.gid,
            },
            requests: request_tx,
            statuses: status_rx,
            log,
            clients: Vec::new(),
            latest: None,
            next_id: 1,
            counts: OperatorCounts::default(),
        };
        let handle = {
            let stop = Arc::clone(&stop);
            std::thread::Builder::new()
                .name("standstilld-operator".into())
                .spawn(move || server.serve(&stop))
                .map_err(|source| DaemonError::Os {
                    context: "spawning the operator thread".into(),
                    source,
                })?
        };
        Ok((
            Self {
                handle,
                stop,
                socket: access.socket.clone(),
            },
            OperatorQueues {
                requests: request_rx,
                status: status_tx,
            },
            access,
        ))
    }

    /// Answers what the loop left in the queue, stops the thread, removes the socket
    /// and returns the thread's counts (zeros if it panicked: nothing of the loop
    /// depends on them).
    pub fn finish(self) -> OperatorCounts {
        self.stop.store(true, Ordering::Release);
        let counts = self.handle.join().unwrap_or_default();
        let _ = std::fs::remove_file(&self.socket);
        counts
    }
}

/// Binds the socket: a dead daemon's socket at the path is removed first (anything
/// else there is refused), then the socket is given to the operators' group with mode
/// 0660, or kept the user's own (0600) when the group is missing or cannot be given it.
fn bind(ipc: &IpcConfig) -> Result<(UnixListener, OperatorAccess), DaemonError> {
    let socket = ipc.operator_socket();
    let uid = nix::unistd::Uid::effective().as_raw();
    if let Ok(meta) = std::fs::symlink_metadata(&socket) {
        if !meta.file_type().is_socket() || meta.uid() != uid {
            return Err(DaemonError::UnsafeRuntime {
                path: socket,
                problem: format!(
                    "something other than this user's socket is there (uid {}): remove it",
                    meta.uid()
                ),
            });
        }
        std::fs::remove_file(&socket).map_err(|source| DaemonError::Os {
            context: format!("removing a dead daemon's socket `{}`", socket.display()),
            source,
        })?;
    }
    let os = |what: &str, source: std::io::Error| DaemonError::Os {
        context: format!("{what} `{}`", socket.display()),
        source,
    };
    // Until the mode is set the umask decides; without a write bit for them, nobody
    // but this user can connect in that moment.
    let listener =
        UnixListener::bind(&socket).map_err(|e| os("binding the operators' socket", e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| os("making non-blocking", e))?;
    let group = nix::unistd::Group::from_name(&ipc.operators_group)
        .ok()
        .flatten();
    let (mode, group, gid, problem) = match group {
        Some(group) => match std::os::unix::fs::chown(&socket, None, Some(group.gid.as_raw())) {
            Ok(()) => (
                0o660,
                Some(ipc.operators_group.clone()),
                Some(group.gid.as_raw()),
                None,
            ),
            Err(e) => (
                0o600,
                None,
                None,
                Some(format!(
                    "the group `{}` cannot be given the socket ({e}): the daemon's user must be a member of it",
                    ipc.operators_group
                )),
            ),
        },
        None => (
            0o600,
            None,
            None,
            Some(format!(
                "there is no group `{}`: only the daemon's user and root may arm",
                ipc.operators_group
            )),
        ),
    };
    std::fs::set_permissions(&socket, std::fs::Permissions::from_mode(mode))
        .map_err(|e| os("setting the mode of", e))?;
    if let Some(problem) = &problem {
        eprintln!("standstilld: warning: {problem}");
    }
    Ok((
        listener,
        OperatorAccess {
            socket,
            mode,
            group,
            gid,
            problem,
        },
    ))
}

/// Who may ask: the daemon's own user, root, and the operators' group's members.
#[derive(Debug, Clone, Copy)]
struct Rule {
    own_uid: u32,
    operators_gid: Option<u32>,
}

impl Rule {
    /// Whether the caller `uid` with primary group `gid` may ask. Membership is the
    /// group database's (the caller's supplementary groups), as `login` gives them.
    fn admits(&self, uid: u32, gid: u32) -> bool {
        if uid == 0 || uid == self.own_uid {
            return true;
        }
        let Some(operators) = self.operators_gid else {
            return false;
        };
        if gid == operators {
            return true;
        }
        let Ok(Some(user)) = nix::unistd::User::from_uid(nix::unistd::Uid::from_raw(uid)) else {
            return false;
        };
        let Ok(name) = std::ffi::CString::new(user.name) else {
            return false;
        };
        nix::unistd::getgrouplist(&name, nix::unistd::Gid::from_raw(gid))
            .is_ok_and(|groups| groups.iter().any(|g| g.as_raw() == operators))
    }
}

/// One connected tool.
struct Client {
    stream: UnixStream,
    uid: u32,
    pid: u32,
    since: Instant,
    question: Vec<u8>,
    /// The request's identifier once handed to the loop (an arm or disarm).
    waiting_for: Option<u64>,
    /// It asked for the status and waits for the first one.
    wants_status: bool,
    done: bool,
}

/// The thread's state.
struct Server {
    listener: UnixListener,
    rule: Rule,
    requests: rtrb::Producer<ArmRequest>,
    statuses: rtrb::Consumer<DaemonStatus>,
    log: Arc<LogHealth>,
    clients: Vec<Client>,
    latest: Option<DaemonStatus>,
    next_id: u64,
    counts: OperatorCounts,
}

impl Server {
    fn serve(mut self, stop: &AtomicBool) -> OperatorCounts {
        loop {
            // Read the flag first, so that the last status the loop pushed before it
            // was set still answers.
            let stopping = stop.load(Ordering::Acquire);
            self.accept();
            self.read_questions();
            self.answer_from_statuses();
            if stopping {
                for client in &mut self.clients {
                    answer(client, &Answer::error("the daemon is stopping"));
                }
                return self.counts;
            }
            self.drop_finished();
            std::thread::sleep(POLL_INTERVAL);
        }
    }

    fn accept(&mut self) {
        loop {
            let stream = match self.listener.accept() {
                Ok((stream, _)) => stream,
                // WouldBlock: nobody else waiting; another error: try again next poll.
                Err(_) => return,
            };
            let credentials =
                nix::sys::socket::getsockopt(&stream, nix::sys::socket::sockopt::PeerCredentials);
            let mut client = Client {
                stream,
                uid: u32::MAX,
                pid: 0,
                since: Instant::now(),
                question: Vec::new(),
                waiting_for: None,
                wants_status: false,
                done: false,
            };
            let Ok(credentials) = credentials else {
                self.refuse(
                    &mut client,
                    "the caller's credentials cannot be read".into(),
                );
                continue;
            };
            client.uid = credentials.uid();
            client.pid = u32::try_from(credentials.pid()).unwrap_or(0);
            if !self.rule.admits(credentials.uid(), credentials.gid()) {
                self.refuse(
                    &mut client,
                    format!(
                        "permission denied: uid {} is not the daemon's user nor in the operators' group",
                        credentials.uid()
                    ),
                );
                continue;
            }
            if self.clients.len() >= MAX_CLIENTS {
                self.refuse(&mut client, "busy: too many tools connected".into());
                continue;
            }
            // Reads and writes must never block the thread; an answer is a few hundred
            // bytes, which a socket's buffer always takes.
            if client.stream.set_nonblocking(true).is_err() {
                self.counts.abandoned += 1;
                continue;
            }
            self.clients.push(client);
        }
    }

    fn refuse(&mut self, client: &mut Client, why: String) {
        self.counts.refused += 1;
        let _ = client.stream.set_nonblocking(true);
        answer(client, &Answer::error(why));
    }

    fn read_questions(&mut self) {
        for i in 0..self.clients.len() {
            let client = &mut self.clients[i];
            if client.done || client.waiting_for.is_some() || client.wants_status {
                continue;
            }
            let mut buffer = [0_u8; MAX_QUESTION];
            match client.stream.read(&mut buffer) {
                Ok(0) => {
                    client.done = true;
                    self.counts.abandoned += 1;
                    continue;
                }
                Ok(n) => client.question.extend_from_slice(&buffer[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => continue,
                Err(_) => {
                    client.done = true;
                    self.counts.abandoned += 1;
                    continue;
                }
            }
            let Some(end) = client.question.iter().position(|&b| b == b'\n') else {
                if client.question.len() > MAX_QUESTION {
                    self.counts.refused += 1;
                    answer(client, &Answer::error("the question is too long"));
                }
                continue;
            };
            let question: Result<Question, _> = serde_json::from_slice(&client.question[..end]);
            match question {
                Err(e) => {
                    self.counts.refused += 1;
                    answer(client, &Answer::error(format!("malformed question: {e}")));
                }
                Ok(Question {
                    action: Ask::Status,
                }) => client.wants_status = true,
                Ok(Question { action }) => {
                    let id = self.next_id;
                    self.next_id += 1;
                    let request = ArmRequest {
                        id,
                        stamp_ns: rt::monotonic_ns(),
                        action: if action == Ask::Arm {
                            ARM_ACTION_ARM
                        } else {
                            ARM_ACTION_DISARM
                        },
                        pid: client.pid,
                        uid: client.uid,
                        reserved: 0,
                    };
                    if self.requests.push(request).is_ok() {
                        self.counts.requests += 1;
                        client.waiting_for = Some(id);
                    } else {
                        self.counts.dropped_requests += 1;
                        answer(
                            client,
                            &Answer::error("busy: the loop's request queue is full"),
                        );
                    }
                }
            }
        }
    }

    /// Every status the loop pushed answers the requests it handled; the newest
    /// answers those who asked for the status.
    fn answer_from_statuses(&mut self) {
        while let Ok(mut status) = self.statuses.pop() {
            status.log_errors = self.log.errors();
            status.log_lost = self.log.lost();
            for client in &mut self.clients {
                if !client.done && client.waiting_for == Some(status.last_request_id) {
                    answer(
                        client,
                        &Answer {
                            result: Some(status.last_request_result),
                            status: Some(status),
                            error: None,
                        },
                    );
                    self.counts.answers += 1;
                }
            }
            self.latest = Some(status);
        }
        if let Some(status) = self.latest {
            for client in &mut self.clients {
                if !client.done && client.wants_status {
                    answer(
                        client,
                        &Answer {
                            result: None,
                            status: Some(status),
                            error: None,
                        },
                    );
                    self.counts.answers += 1;
                }
            }
        }
    }

    /// Forgets the answered and closed, and closes those past [`CLIENT_DEADLINE`]
    /// (a tool that never asks, a request the loop never handled).
    fn drop_finished(&mut self) {
        let mut expired = 0;
        self.clients.retain(|client| {
            let late = !client.done && client.since.elapsed() >= CLIENT_DEADLINE;
            expired += u64::from(late);
            !client.done && !late
        });
        self.counts.abandoned += expired;
    }
}

/// Writes `answer` as one line and marks the client done.
fn answer(client: &mut Client, answer: &Answer) {
    if let Ok(mut line) = serde_json::to_vec(answer) {
        line.push(b'\n');
        let _ = client.stream.write_all(&line);
    }
    client.done = true;
}

/// One question to the daemon whose operators' socket is `socket`, and its answer,
/// waiting up to `timeout` (a tool's side, for `standstilld arm`, `disarm`, `status`).
///
/// # Errors
/// [`DaemonError::PermissionDenied`] when the socket refuses this user,
/// [`DaemonError::NoDaemon`] when nobody listens or answers in time,
/// [`DaemonError::OperatorRefused`] when the daemon answers with an error.
pub fn ask(
    socket: &Path,
    operators_group: &str,
    action: Ask,
    timeout: Duration,
) -> Result<Answer, DaemonError> {
    let waited_ms = u64::try_from(timeout.as_millis()).unwrap_or(u64::MAX);
    let no_daemon = |reason: Option<String>| DaemonError::NoDaemon {
        socket: socket.to_path_buf(),
        waited_ms,
        reason,
    };
    let mut stream = UnixStream::connect(socket).map_err(|e| match e.kind() {
        ErrorKind::PermissionDenied => DaemonError::PermissionDenied {
            socket: socket.to_path_buf(),
            group: operators_group.to_owned(),
            uid: nix::unistd::Uid::current().as_raw(),
        },
        ErrorKind::NotFound => no_daemon(Some("no socket there".into())),
        ErrorKind::ConnectionRefused => {
            no_daemon(Some("nobody listens on it: a daemon that stopped".into()))
        }
        _ => no_daemon(Some(e.to_string())),
    })?;
    let started = Instant::now();
    let mut line = serde_json::to_vec(&Question { action })
        .map_err(|e| DaemonError::OperatorRefused(e.to_string()))?;
    line.push(b'\n');
    let io = |e: std::io::Error| {
        if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) {
            no_daemon(None)
        } else {
            no_daemon(Some(e.to_string()))
        }
    };
    stream.set_write_timeout(Some(timeout)).map_err(io)?;
    stream.write_all(&line).map_err(io)?;
    let mut reply = Vec::new();
    let mut buffer = [0_u8; 1024];
    while !reply.contains(&b'\n') {
        let left = timeout.saturating_sub(started.elapsed());
        if left.is_zero() {
            return Err(no_daemon(None));
        }
        stream.set_read_timeout(Some(left)).map_err(io)?;
        match stream.read(&mut buffer) {
            Ok(0) => return Err(no_daemon(Some("it closed the connection".into()))),
            Ok(n) => reply.extend_from_slice(&buffer[..n]),
            Err(e) => return Err(io(e)),
        }
    }
    let end = reply
        .iter()
        .position(|&b| b == b'\n')
        .unwrap_or(reply.len());
    let answer: Answer = serde_json::from_slice(&reply[..end])
        .map_err(|e| DaemonError::OperatorRefused(format!("an answer that does not read: {e}")))?;
    match answer.error {
        Some(error) => Err(DaemonError::OperatorRefused(error)),
        None => Ok(answer),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn questions_and_answers_read_back_and_unknown_actions_are_refused() {
        let json = serde_json::to_string(&Question {
            action: Ask::Disarm,
        })
        .expect("json");
        assert_eq!(json, r#"{"action":"disarm"}"#);
        assert!(serde_json::from_str::<Question>(r#"{"action":"fire"}"#).is_err());
        assert!(serde_json::from_str::<Question>(r#"{"action":"arm","uid":0}"#).is_err());
        let status = DaemonStatus {
            tick: 7,
            last_request_id: 3,
            gyro_bias_std_rad_s: 0.25,
            ..DaemonStatus::default()
        };
        let answer = Answer {
            result: Some(1),
            status: Some(status),
            error: None,
        };
        let text = serde_json::to_string(&answer).expect("json");
        assert_eq!(
            serde_json::from_str::<Answer>(&text).expect("reads"),
            answer
        );
    }

    #[test]
    fn the_rule_admits_the_user_root_and_the_group_and_no_one_else() {
        let rule = Rule {
            own_uid: 990,
            operators_gid: Some(991),
        };
        assert!(rule.admits(990, 990));
        assert!(rule.admits(0, 0));
        // Primary group: the group's gid itself.
        assert!(rule.admits(12345, 991));
        // Nobody's uid (no such user): no supplementary groups either.
        assert!(!rule.admits(4_000_000_000, 4_000_000_000));
        let without_group = Rule {
            own_uid: 990,
            operators_gid: None,
        };
        assert!(!without_group.admits(12345, 991));
        assert!(without_group.admits(990, 5));
    }
}
