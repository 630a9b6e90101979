//! The Debian package (`scripts/build-deb`), built around the binary under test: every
//! path it installs, with its mode and owner; the configuration a conffile; unpacked
//! into a scratch root, `systemd-sysusers --root` and `systemd-tmpfiles --root --create`
//! make the user, the operators' group and the directories there, `systemd-analyze
//! verify --root` finds the units clean (the packaged binary in their `ExecStart=`),
//! the packaged binary checks the packaged configuration, and the C example driver
//! builds with pkg-config's flags against the packaged driver kit and runs on it.

mod common;

use std::collections::BTreeMap;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::Command;

use common::*;

fn repository() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Every path of the package with its mode and owner, as `dpkg-deb --contents` lists
/// them (`-rw-r--r-- root/root 8598 2026-12-25 08:59 ./etc/standstill/standstilld.toml`).
fn contents(deb: &str) -> BTreeMap<String, (String, String)> {
    run_checked("dpkg-deb", &["--contents", deb])
        .lines()
        .filter_map(|line| {
            let fields: Vec<&str> = line.split_whitespace().collect();
            let path = fields.get(5)?.trim_start_matches('.').replace("\\\\", "\\");
            Some((path, (fields[0].to_owned(), fields[1].to_owned())))
        })
        .collect()
}

/// The uid of `name` in the scratch root's `/etc/passwd` (or gid in `/etc/group`).
fn id_in(file: &Path, name: &str) -> u32 {
    std::fs::read_to_string(file)
        .expect("the scratch root's database")
        .lines()
        .find_map(|l| {
            let fields: Vec<&str> = l.split(':').collect();
            (fields.first() == Some(&name)).then(|| fields[2].parse().expect("an id"))
        })
        .unwrap_or_else(|| panic!("no {name} in {}", file.display()))
}

#[test]
fn the_package_installs_its_files_with_their_modes_and_sets_up_a_scratch_root() {
    let dir = scratch_dir("package");
    // The driver kit's C library, built next to this test (the daemon's tests depend on
    // standstill-driver-c).
    let exe = std::env::current_exe().expect("the test's path");
    let libraries = exe
        .parent()
        .expect("the deps directory")
        .display()
        .to_string();
    let printed = run_checked(
        "python3",
        &[
            &repository().join("scripts/build-deb").display().to_string(),
            "--binary",
            BIN,
            "--driver-lib",
            &libraries,
            "--out",
            &dir.display().to_string(),
            "--compression",
            "none",
        ],
    );
    let deb = printed.trim().to_owned();
    assert!(
        deb.ends_with(".deb") && Path::new(&deb).is_file(),
        "{printed}"
    );

    // Exactly these files, root's, with these modes; directories 0755.
    let listed = contents(&deb);
    let libdir = listed
        .keys()
        .find_map(|p| p.strip_suffix("/libstandstill_driver.so"))
        .unwrap_or_else(|| panic!("no libstandstill_driver.so in {listed:?}"))
        .to_owned();
    assert!(
        libdir.starts_with("/usr/lib/") && libdir.ends_with("-linux-gnu"),
        "{libdir}"
    );
    let kit_files = [
        format!("{libdir}/libstandstill_driver.so"),
        format!("{libdir}/libstandstill_driver.a"),
        format!("{libdir}/pkgconfig/standstill-driver.pc"),
        "/usr/include/standstill/standstill_ipc.h".to_owned(),
        "/usr/include/standstill/standstill_driver.h".to_owned(),
    ];
    let kit: Vec<(&str, &str)> = kit_files
        .iter()
        .map(|p| (p.as_str(), "-rw-r--r--"))
        .collect();
    let expected_files = [
        ("/usr/bin/standstilld", "-rwxr-xr-x"),
        ("/usr/lib/systemd/system/standstilld.service", "-rw-r--r--"),
        (
            "/usr/lib/systemd/system/standstill-sim.service",
            "-rw-r--r--",
        ),
        (
            "/usr/lib/systemd/system/run-standstill\\x2dshm.mount",
            "-rw-r--r--",
        ),
        ("/usr/lib/sysusers.d/standstill.conf", "-rw-r--r--"),
        ("/usr/lib/tmpfiles.d/standstill.conf", "-rw-r--r--"),
        ("/etc/standstill/standstilld.toml", "-rw-r--r--"),
        ("/usr/share/doc/standstill/README.md", "-rw-r--r--"),
        ("/usr/share/doc/standstill/copyright", "-rw-r--r--"),
        ("/usr/share/doc/standstill/examples/live.conf", "-rw-r--r--"),
        (
            "/usr/share/doc/standstill/examples/standstilld-paper-weights.toml",
            "-rw-r--r--",
        ),
    ];
    let expected_files: Vec<(&str, &str)> = expected_files.into_iter().chain(kit).collect();
    for (path, (mode, owner)) in &listed {
        assert_eq!(owner, "root/root", "{path}");
        if mode.starts_with('d') {
            assert_eq!(mode, "drwxr-xr-x", "{path}");
        } else {
            let expected = expected_files.iter().find(|(p, _)| p == path);
            assert_eq!(
                expected.map(|(_, m)| *m),
                Some(mode.as_str()),
                "{path}: {mode}"
            );
        }
    }
    for (path, _) in &expected_files {
        assert!(
            listed.contains_key(*path),
            "{path} not packaged: {listed:?}"
        );
    }
    let fields = run_checked(
        "dpkg-deb",
        &["--field", &deb, "Package", "Version", "Depends"],
    );
    assert!(fields.contains("Package: standstilld"), "{fields}");
    assert!(
        fields.contains(&format!("Version: {}", env!("CARGO_PKG_VERSION"))),
        "{fields}"
    );
    let conffiles = run_checked("dpkg-deb", &["--info", &deb, "conffiles"]);
    assert_eq!(conffiles.trim(), "/etc/standstill/standstilld.toml");
    // The drop-in that opens the network is an example, not installed where systemd
    // would apply it.
    assert!(!listed.keys().any(|p| p.contains("standstilld.service.d")));

    // Unpacked into a scratch root as dpkg would, then set up as the maintainer
    // scripts do.
    let root = dir.join("root");
    run_checked(
        "dpkg-deb",
        &["--extract", &deb, &root.display().to_string()],
    );
    let root_arg = format!("--root={}", root.display());
    run_checked("systemd-sysusers", &[&root_arg]);
    run_checked("systemd-tmpfiles", &[&root_arg, "--create"]);
    let uid = id_in(&root.join("etc/passwd"), "standstill");
    let gid = id_in(&root.join("etc/group"), "standstill");
    let group = std::fs::read_to_string(root.join("etc/group")).expect("group");
    assert!(
        group
            .lines()
            .any(|l| l.starts_with("standstill-operators:") && l.ends_with(":standstill")),
        "{group}"
    );
    let state = std::fs::metadata(root.join("var/lib/standstill")).expect("the state dir");
    assert_eq!(
        (
            state.uid(),
            state.gid(),
            state.permissions().mode() & 0o7777
        ),
        (uid, gid, 0o750)
    );
    let etc = std::fs::metadata(root.join("etc/standstill")).expect("/etc/standstill");
    assert_eq!((etc.uid(), etc.permissions().mode() & 0o7777), (0, 0o755));

    // The units verify in the scratch root, with systemd's own targets beside them (a
    // unit refers to multi-user.target; an empty root has none).
    let units = root.join("usr/lib/systemd/system");
    for target in std::fs::read_dir("/usr/lib/systemd/system")
        .expect("systemd's units")
        .flatten()
    {
        let name = target.file_name();
        if name.to_string_lossy().ends_with(".target") && !units.join(&name).exists() {
            std::fs::copy(target.path(), units.join(&name)).expect("copy a target");
        }
    }
    let verify = Command::new("systemd-analyze")
        .arg(&root_arg)
        .arg("verify")
        .args([
            "/usr/lib/systemd/system/standstilld.service",
            "/usr/lib/systemd/system/standstill-sim.service",
            "/usr/lib/systemd/system/run-standstill\\x2dshm.mount",
        ])
        .output()
        .expect("systemd-analyze");
    let said = String::from_utf8_lossy(&verify.stderr);
    assert!(
        verify.status.success() && said.trim().is_empty(),
        "verify: {said}"
    );
    let service = std::fs::read_to_string(units.join("standstilld.service")).expect("the unit");
    assert!(
        service.contains("ExecStart=/usr/bin/standstilld run"),
        "{service}"
    );
    assert!(!service.contains("/usr/local/bin"), "{service}");

    // A C driver builds against the installed kit as pkg-config says (the scratch root
    // as the system root), and runs on its library.
    let pc_dir = root.join(libdir.trim_start_matches('/')).join("pkgconfig");
    let flags = Command::new("pkg-config")
        .args(["--cflags", "--libs", "standstill-driver"])
        .env("PKG_CONFIG_LIBDIR", &pc_dir)
        .env("PKG_CONFIG_SYSROOT_DIR", &root)
        .output()
        .expect("pkg-config");
    let flags = String::from_utf8_lossy(&flags.stdout).into_owned();
    assert!(flags.contains("-lstandstill_driver"), "{flags}");
    let driver = dir.join("example_driver");
    let mut cc = Command::new(std::env::var("CC").unwrap_or_else(|_| "cc".to_owned()));
    cc.args(["-std=c11", "-Wall", "-Werror", "-o"])
        .arg(&driver)
        .arg(repository().join("crates/driver-c/examples/example_driver.c"))
        .args(flags.split_whitespace())
        .arg("-lm")
        .arg(format!(
            "-Wl,-rpath,{}",
            root.join(libdir.trim_start_matches('/')).display()
        ));
    let built = cc.output().expect("cc");
    assert!(
        built.status.success(),
        "{}",
        String::from_utf8_lossy(&built.stderr)
    );
    let alone = Command::new(&driver)
        .args([
            "--prefix",
            &format!("standstill-test-package-{}", std::process::id()),
            "--seconds",
            "0.05",
        ])
        .output()
        .expect("run the example");
    assert!(
        alone.status.success()
            && String::from_utf8_lossy(&alone.stdout).contains("\"event\":\"stop\""),
        "{} {}",
        String::from_utf8_lossy(&alone.stdout),
        String::from_utf8_lossy(&alone.stderr)
    );

    // The packaged binary checks the packaged configuration.
    run_checked(
        &root.join("usr/bin/standstilld").display().to_string(),
        &[
            "check",
            "--config",
            &root
                .join("etc/standstill/standstilld.toml")
                .display()
                .to_string(),
        ],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
