//! The `[ipc]` section of the daemon's configuration file: where the daemon, its
//! driver and its operators meet. A driver reads the same section of the same file
//! ([`DriverSettings::load`](crate::DriverSettings::load)), so that both sides find
//! the same services in the same root.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

/// Where the daemon, its driver and its operators meet: the iceoryx2 services' names and
/// root, the operators' socket and who may use it.
///
/// Everything lives in one runtime directory of the service's user: iceoryx2's root
/// (`<runtime_dir>/iceoryx2`, mode 0750) and the operators' socket
/// (`<runtime_dir>/<prefix>.sock`, mode 0660, group `operators_group`). Both are
/// checked at start-up ([`crate::transport::prepare_runtime`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IpcConfig {
    /// Prefix of the iceoryx2 service names (`<prefix>/sensor`, `<prefix>/command`).
    pub service_prefix: String,
    /// The runtime directory: owned by the daemon's user, writable by nobody else
    /// (`/run/standstill` in the shipped file, the unit's `RuntimeDirectory=`). The
    /// default, `/tmp/standstill-<uid>`, is for a developer's machine: any local user
    /// can create that name first (the daemon then refuses to start, naming it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub runtime_dir: Option<PathBuf>,
    /// The group whose members may arm, disarm and ask the status (besides the
    /// daemon's own user and root). When the system has no such group the socket is
    /// the daemon's user's alone (mode 0600), and the start-up event says so.
    pub operators_group: String,
    /// Refuse to start unless `/dev/shm` is private to the daemon's user (owned by it,
    /// writable by nobody else), as the units make it: on the shared `/dev/shm`
    /// iceoryx2's node counter is writable by every user, and any of them can make a
    /// new node hang.
    pub require_private_shm: bool,
}

impl Default for IpcConfig {
    fn default() -> Self {
        Self {
            service_prefix: "standstill".to_owned(),
            runtime_dir: None,
            operators_group: "standstill-operators".to_owned(),
            require_private_shm: false,
        }
    }
}

impl IpcConfig {
    /// The runtime directory: `runtime_dir`, or `/tmp/standstill-<uid>` (the effective
    /// user's).
    pub fn runtime_dir(&self) -> PathBuf {
        self.runtime_dir.clone().unwrap_or_else(|| {
            PathBuf::from(format!("/tmp/standstill-{}", nix::unistd::Uid::effective()))
        })
    }

    /// iceoryx2's root directory: `<runtime_dir>/iceoryx2`.
    pub fn iceoryx2_root(&self) -> PathBuf {
        self.runtime_dir().join("iceoryx2")
    }

    /// The operators' socket: `<runtime_dir>/<prefix>.sock`, each `/` of the prefix
    /// turned into `_`.
    pub fn operator_socket(&self) -> PathBuf {
        let name = self.service_prefix.trim_end_matches('/').replace('/', "_");
        self.runtime_dir().join(format!("{name}.sock"))
    }
}
