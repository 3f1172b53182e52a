//! A Rerun recording kept in memory and encoded as `.rrd` bytes on demand, without threads.
//!
//! This is what Rerun's `MemorySink` does, minus the SDK's batcher and forwarding threads,
//! which `wasm32-unknown-unknown` cannot start: rows are gathered per entity (and set of
//! timelines) into Rerun chunks here, on the caller's thread, and
//! [`MemoryRecording::to_rrd_bytes`] runs Rerun's own encoder (`re_log_encoding`) over them.
//! The bytes are a regular recording that any Rerun 0.36 viewer opens. The browser build uses
//! it for its "Download .rrd" button; natively it serves the same purpose in tests.

use super::recorder::Recorder;
use re_chunk::{ChunkBuilder, ChunkId, EntityPath, RowId};
use re_log_types::{
    LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreKind, StoreSource, TimeCell, TimePoint,
    TimelineName,
};
use re_sdk_types::AsComponents;
use std::collections::BTreeMap;

/// Rows per chunk before it is closed (the SDK's batcher closes chunks at a similar size).
const ROWS_PER_CHUNK: usize = 256;

/// A recording in memory. See the module docs.
pub struct MemoryRecording {
    store_id: StoreId,
    /// `SetStoreInfo` first, then the closed chunks in the order they were closed.
    messages: Vec<LogMsg>,
    /// Open chunks, one per entity path and set of timelines (a chunk's rows must all carry
    /// the same timelines).
    open: BTreeMap<(String, Vec<TimelineName>), (ChunkBuilder, usize)>,
    time: TimePoint,
    rows: u64,
    /// Sum of the closed chunks' heap sizes, a close upper bound of the encoded size.
    closed_bytes: u64,
    errors: u64,
    /// Another store's messages written after this one's ([`MemoryRecording::attach`]).
    extra: Vec<LogMsg>,
}

impl MemoryRecording {
    /// A new recording of application `app_id`, shown in the viewer as `name`.
    pub fn new(app_id: &'static str, name: &str) -> Self {
        let mut rec = Self::store(StoreKind::Recording, app_id);
        // What `RecordingStreamBuilder::recording_name` sends: the recording's properties.
        let props = re_sdk_types::archetypes::RecordingInfo::new().with_name(name);
        rec.push(EntityPath::properties(), TimePoint::default(), &props);
        rec
    }

    /// A new blueprint store (a viewer layout) of application `app_id`.
    pub fn blueprint(app_id: &'static str) -> Self {
        Self::store(StoreKind::Blueprint, app_id)
    }

    fn store(kind: StoreKind, app_id: &'static str) -> Self {
        let store_id = StoreId::random(kind, app_id);
        let info = StoreInfo::new(store_id.clone(), StoreSource::Other("pgae".into()));
        Self {
            store_id,
            messages: vec![LogMsg::SetStoreInfo(SetStoreInfo {
                row_id: *RowId::new(),
                info,
            })],
            open: BTreeMap::new(),
            time: TimePoint::default(),
            rows: 0,
            closed_bytes: 0,
            errors: 0,
            extra: Vec::new(),
        }
    }

    /// The store this recording writes.
    pub fn store_id(&self) -> &StoreId {
        &self.store_id
    }

    /// All messages so far (open chunks closed), e.g. a blueprint to send.
    pub fn into_messages(mut self) -> Vec<LogMsg> {
        self.flush();
        self.messages
    }

    /// Messages of another store (a blueprint) written after this recording's own in
    /// [`MemoryRecording::to_rrd_bytes`], so the file opens with that layout.
    pub fn attach(&mut self, msgs: Vec<LogMsg>) {
        self.extra = msgs;
    }

    /// Rows logged so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Rows that could not be turned into a chunk (none, unless an archetype fails to
    /// serialize).
    pub fn errors(&self) -> u64 {
        self.errors
    }

    /// Approximate memory held, in bytes (the closed chunks' arrow buffers; open chunks are at
    /// most a few hundred rows per entity).
    pub fn approx_bytes(&self) -> u64 {
        self.closed_bytes
    }

    fn push(&mut self, path: EntityPath, time: TimePoint, arch: &dyn AsComponents) {
        let mut names: Vec<TimelineName> = time.timeline_names().copied().collect();
        names.sort();
        let key = (path.to_string(), names);
        let (builder, n) = self
            .open
            .remove(&key)
            .unwrap_or_else(|| (ChunkBuilder::new(ChunkId::new(), path), 0));
        let builder = builder.with_archetype(RowId::new(), time, arch);
        self.rows += 1;
        if n + 1 >= ROWS_PER_CHUNK {
            self.close(builder);
        } else {
            self.open.insert(key, (builder, n + 1));
        }
    }

    fn close(&mut self, builder: ChunkBuilder) {
        use re_byte_size::SizeBytes as _;
        match builder.build().and_then(|c| {
            let bytes = c.heap_size_bytes();
            c.to_arrow_msg().map(|m| (m, bytes))
        }) {
            Ok((msg, bytes)) => {
                self.closed_bytes += bytes;
                self.messages
                    .push(LogMsg::ArrowMsg(self.store_id.clone(), msg));
            }
            Err(e) => {
                self.errors += 1;
                tracing::warn!("rrd: a chunk could not be built: {e}");
            }
        }
    }

    /// Closes the open chunks (later rows start new ones).
    pub fn flush(&mut self) {
        for (_, (builder, _)) in std::mem::take(&mut self.open) {
            self.close(builder);
        }
    }

    /// Everything recorded so far as an `.rrd` file (Rerun's encoder, its default options:
    /// protobuf framing, LZ4-compressed arrow). The recording goes on afterwards.
    pub fn to_rrd_bytes(&mut self) -> Result<Vec<u8>, String> {
        self.flush();
        re_log_encoding::Encoder::encode(self.messages.iter().chain(&self.extra).map(Ok))
            .map_err(|e| format!("could not encode the recording as .rrd: {e}"))
    }
}

impl Recorder for MemoryRecording {
    fn set_time_sequence(&mut self, timeline: &'static str, t: i64) {
        self.time
            .insert_cell(TimelineName::from(timeline), TimeCell::from_sequence(t));
    }

    fn reset_time(&mut self) {
        self.time = TimePoint::default();
    }

    fn log(&mut self, path: &str, arch: &dyn AsComponents) {
        let time = self.time.clone();
        self.push(EntityPath::parse_forgiving(path), time, arch);
    }

    fn log_static(&mut self, path: &str, arch: &dyn AsComponents) {
        self.push(
            EntityPath::parse_forgiving(path),
            TimePoint::default(),
            arch,
        );
    }
}
