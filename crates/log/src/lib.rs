//! # standstill-log
//!
//! The one place that defines the daemon's MCAP log: channel names, protobuf schemas,
//! the writer the daemon's logger thread uses and the reader the Python wheel uses.
//! It lives apart from the daemon so that the wheel can read logs without linking
//! iceoryx2. SKELETON: filled in by issue 4.
#![forbid(unsafe_code)]
