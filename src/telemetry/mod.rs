//! Telemetry: the bias of the advantages used for training, measured against the full-episode
//! GAE ([`bias`]), and the stream of everything the trainer reports to Rerun ([`rerun_sink`],
//! cargo feature `rerun`; without threads into memory, [`memory`], feature `rrd`).

pub mod bias;
#[cfg(feature = "rrd")]
pub mod memory;
#[cfg(feature = "rrd")]
pub mod recorder;
#[cfg(feature = "rrd")]
pub mod rerun_sink;

pub use bias::{BiasSample, BiasSummary, BiasTracker, summarize};
