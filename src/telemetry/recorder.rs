//! Where [`super::rerun_sink::RerunLogger`] writes: the four calls it needs from a Rerun
//! recording. Implemented by the SDK's `RecordingStream` (feature `rerun`: viewer, gRPC,
//! `.rrd` files, with background threads) and by [`super::memory::MemoryRecording`] (no threads:
//! the browser build).

use re_sdk_types::AsComponents;

/// A Rerun recording that rows can be logged into at the current time.
pub trait Recorder {
    /// Sets the time of later rows on a sequence timeline.
    fn set_time_sequence(&mut self, timeline: &'static str, t: i64);
    /// Clears the time: later rows carry no timeline until one is set.
    fn reset_time(&mut self);
    /// Logs `arch` at `path` at the current time.
    fn log(&mut self, path: &str, arch: &dyn AsComponents);
    /// Logs `arch` at `path` for all times.
    fn log_static(&mut self, path: &str, arch: &dyn AsComponents);
}

#[cfg(feature = "rerun")]
impl Recorder for rerun::RecordingStream {
    fn set_time_sequence(&mut self, timeline: &'static str, t: i64) {
        rerun::RecordingStream::set_time_sequence(self, timeline, t);
    }
    fn reset_time(&mut self) {
        rerun::RecordingStream::reset_time(self);
    }
    fn log(&mut self, path: &str, arch: &dyn AsComponents) {
        // A closed or unreachable viewer only loses data; the SDK reports it once itself.
        let _ = rerun::RecordingStream::log(self, path, arch);
    }
    fn log_static(&mut self, path: &str, arch: &dyn AsComponents) {
        let _ = rerun::RecordingStream::log_static(self, path, arch);
    }
}
