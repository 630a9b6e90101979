//! # standstill-log
//!
//! The one place that defines the daemon's MCAP log: channel names, the per-tick record
//! the control loop hands to its logger thread, the protobuf schemas, the writer the
//! logger thread uses and the reader the Python wheel uses. It lives apart from the
//! daemon so that the wheel can read logs without linking iceoryx2.
//!
//! SKELETON: the record types and the API below are the agreed interface; the writer
//! and the reader are filled in by issue 4.
#![forbid(unsafe_code)]

mod error;
mod record;

pub use error::LogError;
pub use record::{
    CHANNEL_COMMAND, CHANNEL_CONTROLLER, CHANNEL_EVENTS, CHANNEL_SENSOR, CHANNEL_TIMING,
    CommandRecord, ControllerRecord, SensorRecord, TickRecord, TimingRecord,
};
