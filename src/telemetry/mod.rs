//! Telemetry: event sinks ([`crate::events::EventSink`]) that write a run down: the stream
//! to Rerun ([`rerun_sink`], cargo feature `rerun`; without threads into memory, [`memory`],
//! feature `rrd`), the viewer layout both carry ([`blueprint`]) and the appending `metrics.csv` writer ([`csv_sink`], native).
//! The bias itself is measured by the run's tracker (`trainer::BiasTracker`) and arrives in
//! the events.

#[cfg(feature = "rrd")]
pub mod bias_profile;
#[cfg(feature = "rrd")]
pub mod blueprint;
#[cfg(not(target_arch = "wasm32"))]
pub mod csv_sink;
#[cfg(feature = "rrd")]
pub mod memory;
#[cfg(feature = "rrd")]
pub mod recorder;
#[cfg(feature = "rrd")]
mod rerun_scene;
#[cfg(feature = "rrd")]
pub mod rerun_sink;

#[cfg(not(target_arch = "wasm32"))]
pub use csv_sink::MetricsCsv;
