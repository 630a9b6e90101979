//! The systemd files in `deploy/`: each unit verifies clean with `systemd-analyze verify`
//! (pointed at the binary under test and the shipped configuration), its exposure by
//! `systemd-analyze security --offline=yes` is at most 1.0 (2.5 with the live view's
//! drop-in), and the settings the daemon depends on are there (real time by resource
//! limits; a runtime directory and a private `/dev/shm` shared with the driver alone);
//! the sysusers.d and tmpfiles.d entries create the user, the operators' group and the
//! directories. The test
//! command (`scripts/test`) installs systemd's tools when the machine lacks them.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

/// The repository's `deploy/` directory.
fn deploy() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../deploy")
}

/// A copy of `unit` in `dir` whose binary and configuration paths point at the binary
/// under test and the shipped configuration, so that `verify` can check them.
fn localized(unit: &str, dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(deploy().join(unit)).expect("read the unit");
    let config = deploy().join("standstilld.toml");
    // `verify` checks that each ExecStart= program exists: the daemon's binary stands
    // in for the VESC driver's, which this crate's tests cannot name (another
    // package's binary), and the shipped vesc.toml for its file.
    let text = text
        .replace("/usr/local/bin/standstill-vesc", BIN)
        .replace("/usr/local/bin/standstilld", BIN)
        .replace(
            "/etc/standstill/standstilld.toml",
            &config.display().to_string(),
        )
        .replace(
            "/etc/standstill/vesc.toml",
            &deploy().join("vesc.toml").display().to_string(),
        );
    let path = dir.join(unit);
    std::fs::write(&path, text).expect("write the unit copy");
    path
}

/// `systemd-analyze ARGS`; panics naming the missing tool.
fn analyze(args: &[&str]) -> std::process::Output {
    Command::new("systemd-analyze")
        .args(args)
        .output()
        .expect("systemd-analyze (Debian's `systemd` package; scripts/test installs it)")
}

/// The overall exposure `systemd-analyze security --offline=yes` gives `unit`.
fn exposure(unit: &Path) -> f64 {
    let output = analyze(&["security", "--offline=yes", &unit.display().to_string()]);
    let text = String::from_utf8_lossy(&output.stdout);
    let line = text
        .lines()
        .find(|l| l.contains("Overall exposure level"))
        .unwrap_or_else(|| panic!("no exposure level in: {text}"));
    line.split(':')
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("cannot read the exposure in `{line}`"))
}

/// The value of `key=` in a unit's text (the last one, as systemd reads it).
fn setting<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    text.lines()
        .filter_map(|l| l.trim().strip_prefix(key)?.strip_prefix('='))
        .next_back()
}

#[test]
fn the_units_verify_clean_and_are_hardened() {
    let dir = scratch_dir("units");
    for unit in [
        "standstilld.service",
        "standstill-sim.service",
        "standstill-vesc.service",
    ] {
        let path = localized(unit, &dir);
        let verify = analyze(&["verify", &path.display().to_string()]);
        let stderr = String::from_utf8_lossy(&verify.stderr);
        // A misspelt key is only a warning to systemd: any output is a failure here.
        assert!(
            verify.status.success() && stderr.trim().is_empty(),
            "{unit}: systemd-analyze verify: {stderr}"
        );
        let score = exposure(&path);
        eprintln!("{unit}: exposure {score}");
        assert!(score <= 1.0, "{unit}: exposure {score} > 1.0");

        // The daemon and its driver share a runtime directory (iceoryx2's root, the
        // socket) and a private /dev/shm, and nothing in the machine's /tmp.
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(setting(&text, "User"), Some("standstill"), "{unit}");
        assert_eq!(setting(&text, "PrivateTmp"), Some("yes"), "{unit}");
        assert_eq!(
            setting(&text, "RuntimeDirectory"),
            Some("standstill"),
            "{unit}"
        );
        assert_eq!(
            setting(&text, "RuntimeDirectoryPreserve"),
            Some("yes"),
            "{unit}"
        );
        assert_eq!(
            setting(&text, "BindPaths"),
            Some("/run/standstill-shm:/dev/shm"),
            "{unit}"
        );
        assert_eq!(
            setting(&text, "RequiresMountsFor"),
            Some("/run/standstill-shm"),
            "{unit}"
        );
        assert!(
            setting(&text, "ReadWritePaths")
                .is_none_or(|p| !p.split_whitespace().any(|p| p == "/tmp" || p == "/dev/shm")),
            "{unit}"
        );
    }
    // The daemon's socket must see its callers' real uids: no user namespace.
    let daemon = std::fs::read_to_string(deploy().join("standstilld.service")).expect("read");
    assert_ne!(setting(&daemon, "PrivateUsers"), Some("yes"));

    // The private /dev/shm: the mount unit is named for its path and verifies, and the
    // shipped configuration asks for it and for the units' runtime directory.
    let mount = "run-standstill\\x2dshm.mount";
    let path = dir.join(mount);
    std::fs::copy(deploy().join(mount), &path).expect("copy the mount unit");
    let verify = analyze(&["verify", &path.display().to_string()]);
    let stderr = String::from_utf8_lossy(&verify.stderr);
    assert!(
        verify.status.success() && stderr.trim().is_empty(),
        "{mount}: systemd-analyze verify: {stderr}"
    );
    let text = std::fs::read_to_string(&path).expect("read");
    assert_eq!(setting(&text, "Where"), Some("/run/standstill-shm"));
    let options = setting(&text, "Options").expect("Options");
    for option in [
        "mode=0750",
        "uid=standstill",
        "gid=standstill",
        "size=",
        "nosuid",
        "nodev",
    ] {
        assert!(options.contains(option), "{options} lacks {option}");
    }
    let shipped =
        standstill_daemon::config::DaemonConfig::load(Some(&deploy().join("standstilld.toml")))
            .expect("the shipped configuration loads");
    assert_eq!(
        shipped.ipc.runtime_dir.as_deref(),
        Some(Path::new("/run/standstill"))
    );
    assert!(shipped.ipc.require_private_shm);

    // The daemon gets SCHED_FIFO and mlockall by resource limits, so its configured
    // priority must fit, and nothing may forbid real time.
    let text = std::fs::read_to_string(deploy().join("standstilld.service")).expect("read");
    assert_ne!(setting(&text, "RestrictRealtime"), Some("yes"));
    assert_eq!(setting(&text, "LimitMEMLOCK"), Some("infinity"));
    let rtprio: u32 = setting(&text, "LimitRTPRIO")
        .and_then(|v| v.parse().ok())
        .expect("LimitRTPRIO");
    let loaded =
        standstill_daemon::config::DaemonConfig::load(Some(&deploy().join("standstilld.toml")))
            .expect("the shipped configuration loads");
    assert!(
        loaded.realtime.priority <= rtprio,
        "realtime.priority {} > LimitRTPRIO {rtprio}",
        loaded.realtime.priority
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The live view's drop-in, applied as systemd applies it: its settings after the
/// unit's (a later assignment wins; an empty `ExecStart=` clears the list).
#[test]
fn the_live_view_drop_in_verifies_and_opens_only_what_the_server_needs() {
    let dir = scratch_dir("units-live");
    let unit = localized("standstilld.service", &dir);
    let drop_in =
        std::fs::read_to_string(deploy().join("standstilld.service.d/live.conf")).expect("read");
    let drop_in_settings: String = drop_in
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('[') && !l.trim().is_empty())
        .map(|l| format!("{l}\n"))
        .collect::<String>()
        .replace("/usr/local/bin/standstilld", BIN)
        .replace(
            "/etc/standstill/standstilld.toml",
            &deploy().join("standstilld.toml").display().to_string(),
        );
    let text = std::fs::read_to_string(&unit).expect("read");
    // The drop-in's lines go at the end of the [Service] section, before [Install].
    let merged = text.replacen("[Install]", &format!("{drop_in_settings}\n[Install]"), 1);
    std::fs::write(&unit, &merged).expect("write the merged unit");
    let verify = analyze(&["verify", &unit.display().to_string()]);
    let stderr = String::from_utf8_lossy(&verify.stderr);
    assert!(
        verify.status.success() && stderr.trim().is_empty(),
        "with the live drop-in: systemd-analyze verify: {stderr}"
    );
    let score = exposure(&unit);
    assert!(
        score <= 2.5,
        "with the live drop-in: exposure {score} > 2.5"
    );
    assert_eq!(setting(&merged, "PrivateNetwork"), Some("no"));
    assert_eq!(setting(&merged, "IPAddressDeny"), Some("any"));
    let families = setting(&merged, "RestrictAddressFamilies").expect("address families");
    assert_eq!(families, "AF_UNIX AF_INET AF_INET6");
    let exec = setting(&merged, "ExecStart").expect("ExecStart");
    assert!(exec.contains(" run ") && exec.contains("--live "), "{exec}");
    // Beyond loopback the daemon needs its token: systemd hands it over as a credential.
    assert_eq!(
        setting(&merged, "LoadCredential"),
        Some("live-token:/etc/standstill/live.token")
    );
    assert!(
        exec.contains("--live-token-file ${CREDENTIALS_DIRECTORY}/live-token"),
        "{exec}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sysusers_and_tmpfiles_create_the_user_and_the_directories() {
    let root = scratch_dir("sysusers-root");
    // An empty system image: sysusers takes its lock in `<root>/etc`.
    std::fs::create_dir_all(root.join("etc")).expect("create etc");
    let sysusers = deploy().join("sysusers.d/standstill.conf");
    let output = Command::new("systemd-sysusers")
        .arg(format!("--root={}", root.display()))
        .arg(&sysusers)
        .output()
        .expect("systemd-sysusers (Debian's `systemd` package)");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let passwd = std::fs::read_to_string(root.join("etc/passwd")).expect("passwd written");
    let user = passwd
        .lines()
        .find(|l| l.starts_with("standstill:"))
        .unwrap_or_else(|| panic!("no standstill user in {passwd}"));
    // name:password:uid:gid:gecos:home:shell
    let fields: Vec<&str> = user.split(':').collect();
    assert_eq!(fields.get(5), Some(&"/var/lib/standstill"), "{user}");
    assert!(
        fields
            .get(6)
            .is_some_and(|shell| shell.ends_with("nologin")),
        "a system user without a login shell: {user}"
    );
    // The operators' group, with the daemon's user in it (so that it may give the
    // socket to the group).
    let group = std::fs::read_to_string(root.join("etc/group")).expect("group written");
    let operators = group
        .lines()
        .find(|l| l.starts_with("standstill-operators:"))
        .unwrap_or_else(|| panic!("no standstill-operators group in {group}"));
    // name:password:gid:members
    let members = operators.split(':').nth(3).unwrap_or_default();
    assert!(
        members.split(',').any(|m| m == "standstill"),
        "the daemon's user is not an operator: {operators}"
    );

    let tmpfiles = deploy().join("tmpfiles.d/standstill.conf");
    let output = Command::new("systemd-tmpfiles")
        .arg(format!("--root={}", root.display()))
        .arg("--create")
        .arg(&tmpfiles)
        .output()
        .expect("systemd-tmpfiles (Debian's `systemd` package)");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let state = root.join("var/lib/standstill");
    assert!(state.is_dir(), "{} not created", state.display());
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(&state)
        .expect("stat")
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o750);
    let _ = std::fs::remove_dir_all(&root);
}
