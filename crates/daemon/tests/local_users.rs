//! Other local users against the daemon, with real accounts: the daemon and its driver
//! run as a service user in the runtime directory and private `/dev/shm` the units give
//! them (here: a root-owned `/run/standstill-test-*` with the service user's directory
//! in it, and a private tmpfs on `/dev/shm` in a mount namespace of their own, as
//! `BindPaths=` makes one); an operator in the operators' group, and a user in no group
//! of the daemon's, then try what they can.
//!
//! Needs root (to create the accounts, mount and change users); on a machine where the
//! tests do not run as root these tests say so and do nothing. CI runs as root.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use common::{BIN, run_checked};
use standstill_controller::events::RequestEvent;
use standstill_log::read_log;

/// The daemon's and its driver's user.
const SERVICE: &str = "ss-test-svc";
/// A member of the operators' group.
const OPERATOR: &str = "ss-test-op";
/// Another local user: in no group of the daemon's.
const OTHER: &str = "ss-test-other";
/// The operators' group of these tests (not the deployment's, so that a real one on
/// the machine is left alone).
const OPERATORS: &str = "ss-test-operators";

/// How long a wait may take before the test fails (a bound, not a measure).
const WITHIN: Duration = Duration::from_secs(60);

fn is_root() -> bool {
    nix::unistd::Uid::effective().is_root()
}

/// The three accounts and the group, made once per test binary (kept between runs:
/// system accounts without a home or a shell).
fn accounts() {
    static MADE: OnceLock<()> = OnceLock::new();
    MADE.get_or_init(|| {
        let exists = |kind: &str, name: &str| {
            Command::new("getent")
                .args([kind, name])
                .stdout(Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
        };
        if !exists("group", OPERATORS) {
            run_checked("groupadd", &["--system", OPERATORS]);
        }
        for user in [SERVICE, OPERATOR, OTHER] {
            if !exists("passwd", user) {
                run_checked(
                    "useradd",
                    &[
                        "--system",
                        "--no-create-home",
                        "--shell",
                        "/usr/sbin/nologin",
                        "--user-group",
                        user,
                    ],
                );
            }
        }
        for user in [SERVICE, OPERATOR] {
            run_checked("usermod", &["-aG", OPERATORS, user]);
        }
    });
}

/// A user's uid and primary gid.
fn ids(user: &str) -> (u32, u32) {
    let user = nix::unistd::User::from_name(user)
        .expect("the user database")
        .unwrap_or_else(|| panic!("no user {user}"));
    (user.uid.as_raw(), user.gid.as_raw())
}

/// `setpriv` to `user` with its groups, then `args`.
fn as_user(user: &str) -> Command {
    let (uid, gid) = ids(user);
    let mut command = Command::new("setpriv");
    command.args([
        format!("--reuid={uid}"),
        format!("--regid={gid}"),
        "--init-groups".into(),
        "--".into(),
    ]);
    command
}

/// Runs the shell line `script` as `user` inside the mount namespace of `holder`
/// (where `/dev/shm` is the private one), or outside it when `holder` is `None`.
fn shell(holder: Option<u32>, user: &str, script: &str) -> Output {
    let mut command = match holder {
        Some(pid) => {
            let (uid, gid) = ids(user);
            let mut c = Command::new("nsenter");
            c.arg(format!("--mount=/proc/{pid}/ns/mnt")).args([
                "--".into(),
                "setpriv".to_string(),
                format!("--reuid={uid}"),
                format!("--regid={gid}"),
                "--init-groups".into(),
                "--".into(),
            ]);
            c
        }
        None => as_user(user),
    };
    command
        .args(["sh", "-c", script])
        .output()
        .expect("start a shell")
}

fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// The layout of a deployment: `/run/standstill-test-*` (root's, 0755, as `/run`) holds
/// the service user's runtime directory, the binary (readable by all, as
/// `/usr/bin/standstilld`), the configuration (0644, as `/etc/standstill`) and the
/// service user's log directory (0750, as `/var/lib/standstill`).
struct Site {
    base: PathBuf,
    binary: PathBuf,
    config: PathBuf,
    log: PathBuf,
}

impl Site {
    fn new(name: &str) -> Self {
        let base = PathBuf::from(format!(
            "/run/standstill-test-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).expect("the site");
        std::fs::set_permissions(&base, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        // A copy of the binary where every user may run it (the test's own may sit in a
        // directory only root enters).
        let binary = base.join("standstilld");
        std::fs::copy(BIN, &binary).expect("copy the binary");
        std::fs::set_permissions(&binary, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        let (uid, gid) = ids(SERVICE);
        let runtime = base.join("runtime");
        std::fs::create_dir(&runtime).expect("the runtime directory");
        std::os::unix::fs::chown(&runtime, Some(uid), Some(gid)).expect("chown");
        let logs = base.join("logs");
        std::fs::create_dir(&logs).expect("the log directory");
        std::fs::set_permissions(&logs, std::fs::Permissions::from_mode(0o750)).expect("chmod");
        std::os::unix::fs::chown(&logs, Some(uid), Some(gid)).expect("chown");
        let prefix = format!("ss-users-{name}-{}", std::process::id());
        let log = logs.join("run.mcap");
        let config = base.join("standstilld.toml");
        std::fs::write(
            &config,
            format!(
                "[sensors]\nmode = \"ideal\"\n[ipc]\nservice_prefix = \"{prefix}\"\nruntime_dir = \"{}\"\noperators_group = \"{OPERATORS}\"\nrequire_private_shm = true\n[log]\npath = \"{}\"\n",
                runtime.display(),
                log.display()
            ),
        )
        .expect("the configuration");
        std::fs::set_permissions(&config, std::fs::Permissions::from_mode(0o644)).expect("chmod");
        Self {
            base,
            binary,
            config,
            log,
        }
    }

    /// `standstilld ARGS --config CONFIG` as a shell line.
    fn tool(&self, args: &str) -> String {
        format!(
            "{} {args} --config {} --timeout-ms 2000",
            self.binary.display(),
            self.config.display()
        )
    }
}

impl Drop for Site {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.base);
    }
}

/// A mount namespace with a private tmpfs on `/dev/shm`, owned by the service user and
/// mode 0750, as the units' `BindPaths=/run/standstill-shm:/dev/shm` gives: a process
/// that holds it (and whose pid names it) until dropped.
struct PrivateShm(Child);

impl PrivateShm {
    fn new() -> Self {
        let (uid, gid) = ids(SERVICE);
        let mut holder = Command::new("unshare")
            .args(["--mount", "--propagation", "private", "sh", "-c"])
            .arg(format!(
                "mount -t tmpfs -o size=64m,mode=0750,uid={uid},gid={gid} standstill-shm /dev/shm && echo mounted && exec sleep 600"
            ))
            .stdout(Stdio::piped())
            .spawn()
            .expect("unshare");
        let mut line = String::new();
        let stdout = holder.stdout.take().expect("stdout");
        std::io::BufRead::read_line(&mut std::io::BufReader::new(stdout), &mut line)
            .expect("the holder's line");
        assert_eq!(
            line.trim(),
            "mounted",
            "the private /dev/shm was not mounted"
        );
        Self(holder)
    }

    fn pid(&self) -> u32 {
        self.0.id()
    }

    /// Starts `standstilld ARGS --config CONFIG` as the service user in the namespace,
    /// with the units' umask.
    fn start(&self, site: &Site, args: &str) -> Child {
        let (uid, gid) = ids(SERVICE);
        Command::new("nsenter")
            .arg(format!("--mount=/proc/{}/ns/mnt", self.pid()))
            .args(["--", "setpriv"])
            .args([
                format!("--reuid={uid}"),
                format!("--regid={gid}"),
                "--init-groups".into(),
                "--".into(),
            ])
            .args(["sh", "-c"])
            .arg(format!(
                "umask 027; exec {} {args} --config {} --stop-after-s 120",
                site.binary.display(),
                site.config.display()
            ))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start as the service user")
    }
}

impl Drop for PrivateShm {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Asks `child` to stop (SIGTERM) and collects it.
fn stop(child: Child) -> Output {
    let _ = standstill_daemon::rt::send_signal(child.id(), libc::SIGTERM);
    collect(child)
}

/// Waits for `child` to exit (killing it after [`WITHIN`]) and collects it.
fn collect(mut child: Child) -> Output {
    let deadline = Instant::now() + WITHIN;
    while Instant::now() < deadline {
        if let Ok(Some(_)) = child.try_wait() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    child.wait_with_output().expect("its output")
}

/// Polls `status --json` as `user` until `done` holds of it.
fn wait_for_status(
    site: &Site,
    user: &str,
    what: &str,
    done: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = Instant::now();
    let mut last = String::new();
    while start.elapsed() < WITHIN {
        let output = shell(None, user, &site.tool("status --json"));
        if output.status.success()
            && let Ok(status) = serde_json::from_slice::<serde_json::Value>(&output.stdout)
            && done(&status)
        {
            return status;
        }
        last = text(&output);
        std::thread::sleep(Duration::from_millis(100));
    }
    panic!("{what}: not within {WITHIN:?}; last answer {last}");
}

#[test]
fn another_user_cannot_block_fool_arm_or_watch_the_daemon_and_an_operator_can_arm() {
    if !is_root() {
        eprintln!("skipped: creating accounts and mounts needs root");
        return;
    }
    accounts();
    let site = Site::new("all");
    let shm = PrivateShm::new();

    // Before the daemon starts: the other user cannot take the runtime directory's
    // place (its parent is root's), nor iceoryx2's default root in its way matter.
    let runtime = site.base.join("runtime");
    let squat = shell(
        None,
        OTHER,
        &format!(
            "mkdir {0}/runtime2 ; mkdir {0}/runtime/iceoryx2 ; mkdir -p /tmp/iceoryx2",
            site.base.display()
        ),
    );
    assert!(!site.base.join("runtime2").exists(), "{}", text(&squat));
    assert!(!runtime.join("iceoryx2").exists(), "{}", text(&squat));

    let sim = shm.start(&site, "sim");
    let run = shm.start(&site, "run");
    // The operator sees it come up and be fed by its driver.
    wait_for_status(&site, OPERATOR, "the daemon fed by its driver", |s| {
        s["arm_switch_closed"] == true
    });

    // The other user: no arm, disarm or status, each with a sentence naming the group.
    for action in ["arm", "disarm", "status"] {
        let output = shell(None, OTHER, &site.tool(action));
        let said = text(&output);
        assert_eq!(output.status.code(), Some(1), "{action}: {said}");
        assert!(
            said.contains("permission denied") && said.contains(OPERATORS),
            "{action}: {said}"
        );
    }
    // Nor can it reach the shared memory to publish samples or commands, or read the
    // telemetry: iceoryx2's root, the private /dev/shm (even from inside the daemon's
    // namespace) and the log are closed to it.
    let root = runtime.join("iceoryx2");
    for (holder, script) in [
        (None, format!("ls {}", root.display())),
        (None, format!("touch {}/services/x", root.display())),
        (Some(shm.pid()), "ls /dev/shm".to_string()),
        (Some(shm.pid()), "touch /dev/shm/iox2_fake".to_string()),
        (None, format!("head -c 1 {}", site.log.display())),
    ] {
        let output = shell(holder, OTHER, &script);
        assert!(
            !output.status.success(),
            "`{script}` succeeded: {}",
            text(&output)
        );
        assert!(
            text(&output).contains("Permission denied"),
            "`{script}`: {}",
            text(&output)
        );
    }
    // A driver (samples) or a daemon (commands) of its own on the daemon's services is
    // refused before it opens any.
    for role in ["sim", "run"] {
        let output = shell(
            Some(shm.pid()),
            OTHER,
            &format!(
                "{} {role} --config {} --stop-after-s 5",
                site.binary.display(),
                site.config.display()
            ),
        );
        assert_eq!(output.status.code(), Some(2), "{role}: {}", text(&output));
        assert!(
            text(&output).contains(&runtime.display().to_string()),
            "{role}: {}",
            text(&output)
        );
    }

    // The operator arms and disarms.
    let output = shell(None, OPERATOR, &site.tool("arm"));
    assert_eq!(output.status.code(), Some(0), "{}", text(&output));
    wait_for_status(&site, OPERATOR, "balancing", |s| s["mode"] == "balancing");

    // With iceoryx2's node counter in the daemon's /dev/shm destroyed (no new node can
    // be made there), a disarm still works: it does not use the shared memory.
    let broken = shell(
        Some(shm.pid()),
        SERVICE,
        "set -e; ls /dev/shm/*global_mgmt* > /dev/null; for f in /dev/shm/*global_mgmt*; do truncate -s 0 \"$f\"; done",
    );
    assert!(broken.status.success(), "{}", text(&broken));
    let output = shell(None, OPERATOR, &site.tool("disarm"));
    assert_eq!(output.status.code(), Some(0), "{}", text(&output));
    wait_for_status(&site, OPERATOR, "disarmed", |s| s["mode"] == "waiting");

    let run_output = stop(run);
    assert!(run_output.status.success(), "{}", text(&run_output));
    let _ = stop(sim);

    // The log names who asked: the operator's uid and pid, from the kernel.
    let log = read_log(&site.log).expect("the log");
    let requests = RequestEvent::all(&log);
    let (operator_uid, _) = ids(OPERATOR);
    assert_eq!(requests.len(), 2, "{requests:?}");
    for (_, request) in &requests {
        assert_eq!(request.uid, Some(operator_uid), "{request:?}");
        assert!(request.pid.is_some_and(|p| p > 0), "{request:?}");
    }
    // The start-up event records who may ask and where.
    let startup = standstill_controller::events::StartupEvent::of(&log).expect("start-up");
    let access = startup.access.expect("the access section");
    assert_eq!(access["operators"]["group"], OPERATORS, "{access}");
    assert_eq!(access["operators"]["mode"], 0o660, "{access}");
    assert_eq!(access["runtime"]["shm_private"], true, "{access}");
}

#[test]
fn a_runtime_directory_someone_else_made_first_or_a_shared_dev_shm_stops_the_daemon() {
    if !is_root() {
        eprintln!("skipped: creating accounts needs root");
        return;
    }
    accounts();
    let site = Site::new("squat");
    // The other user made the runtime directory first (as anyone can under /tmp).
    let runtime = site.base.join("runtime");
    let (other_uid, other_gid) = ids(OTHER);
    std::os::unix::fs::chown(&runtime, Some(other_uid), Some(other_gid)).expect("chown");
    let shm = PrivateShm::new();
    let output = collect(shm.start(&site, "run"));
    let said = text(&output);
    assert_eq!(output.status.code(), Some(2), "{said}");
    assert!(
        said.contains(&runtime.display().to_string()) && said.contains(&format!("uid {other_uid}")),
        "{said}"
    );
    // Given back, the daemon starts; outside its private /dev/shm it refuses to.
    let (uid, gid) = ids(SERVICE);
    std::os::unix::fs::chown(&runtime, Some(uid), Some(gid)).expect("chown");
    let output = shell(
        None,
        SERVICE,
        &format!(
            "{} run --config {} --stop-after-s 5",
            site.binary.display(),
            site.config.display()
        ),
    );
    let said = text(&output);
    assert_eq!(output.status.code(), Some(2), "{said}");
    assert!(
        said.contains("/dev/shm") && said.contains("require_private_shm"),
        "{said}"
    );
}
