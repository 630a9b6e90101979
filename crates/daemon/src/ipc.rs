//! The daemon's side of the transport: the driver kit's services
//! (`standstill_driver::transport`: [`SENSOR`], [`RAW`], [`COMMAND`], opened the same
//! way by both sides, in a root of the service's user's own), with
//! what only the daemon needs: the estimator's raw batch, and the kit's errors as the
//! daemon's ([`DaemonError`], with its exit codes).
//!
//! Operators do not use iceoryx2: `arm`, `disarm` and `status` speak to the daemon on
//! its Unix socket (`crate::operator`), which checks who asks; nothing an operator's
//! tool does touches the shared memory.

use standstill_controller::contract::RawSensorSample;
use standstill_controller::estimator::{RAW_BATCH, RawBatch};
pub use standstill_driver::transport::{
    COMMAND, Channel, Endpoint, Pub, RAW, SENSOR, SUBSCRIBER_BUFFER_SIZE, Sub, connect_now,
    drain_newest,
};
use standstill_driver::{DriverError, IpcConfig};

use crate::DaemonError;

// A tick's raw samples fit in a subscriber's buffer and in the estimator's batch alike.
const _: () = assert!(RAW_BATCH == SUBSCRIBER_BUFFER_SIZE);

impl From<DriverError> for DaemonError {
    fn from(error: DriverError) -> Self {
        match error {
            DriverError::Ipc { context, source } => DaemonError::Ipc { context, source },
            DriverError::AlreadyRunning { service, role } => {
                DaemonError::AlreadyRunning { service, role }
            }
            DriverError::UnsafeRuntime { path, problem } => {
                DaemonError::UnsafeRuntime { path, problem }
            }
            DriverError::Os { context, source } => DaemonError::Os { context, source },
            other => DaemonError::Driver(other),
        }
    }
}

/// This process's node in the runtime's iceoryx2 root, after checking that the root
/// is the user's own (`standstill_driver::transport::create_node`).
///
/// # Errors
/// [`DaemonError::UnsafeRuntime`]; [`DaemonError::Ipc`].
pub(crate) fn create_node(name: &str, ipc: &IpcConfig) -> Result<Endpoint, DaemonError> {
    Ok(standstill_driver::transport::create_node(name, ipc)?)
}

/// Every sample waiting on `subscriber`, oldest first, into a raw batch (a full batch
/// drops its oldest and counts them). A receive error ends the batch.
pub(crate) fn drain_raw(subscriber: &Sub<RawSensorSample>) -> RawBatch {
    let mut batch = RawBatch::default();
    while let Ok(Some(sample)) = subscriber.receive() {
        batch.push(*sample);
    }
    batch
}
