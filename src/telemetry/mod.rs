//! Telemetry: the bias of the advantages used for training, measured against the full-episode
//! GAE ([`bias`]), and the stream of everything the trainer reports to Rerun ([`rerun_sink`],
//! cargo feature `rerun`).

pub mod bias;
#[cfg(feature = "rerun")]
pub mod rerun_sink;

pub use bias::{BiasSample, BiasSummary, BiasTracker, summarize};
