//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod pattern;

use std::path::PathBuf;

/// A fresh directory for one test, under the system temp dir.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("standstill-log-test-{}-{name}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}
