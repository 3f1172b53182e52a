//! `metrics.csv`: one row per iteration, appended as the run goes (so the trainer keeps no
//! history), written out at least every 10 s and synced at every checkpoint. A resumed run
//! first drops the rows written after its checkpoint ([`MetricsCsv::truncate_after`]), so the
//! file always matches the run.

use crate::events::{Event, EventSink, IterationMetrics};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

pub struct MetricsCsv {
    path: PathBuf,
    writer: Option<csv::Writer<File>>,
    error: Option<String>,
    /// Rows reach the file at least every [`MetricsCsv::FLUSH_EVERY`] (so `tail -f` follows
    /// a long run between checkpoints); a checkpoint also syncs them to disk.
    last_flush: std::time::Instant,
}

impl MetricsCsv {
    /// Appends to `path` (created with a header if missing or empty).
    pub fn append(path: &Path) -> Result<Self, String> {
        let fresh = std::fs::metadata(path)
            .map(|m| m.len() == 0)
            .unwrap_or(true);
        let file = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        let writer = csv::WriterBuilder::new()
            .has_headers(fresh)
            .from_writer(file);
        Ok(Self {
            path: path.to_path_buf(),
            writer: Some(writer),
            error: None,
            last_flush: std::time::Instant::now(),
        })
    }

    /// Keeps the header and the rows of iterations `< iteration` (what a checkpoint taken
    /// after `iteration` updates knows); a missing file is fine.
    pub fn truncate_after(path: &Path, iteration: u64) -> Result<(), String> {
        let Ok(f) = File::open(path) else {
            return Ok(());
        };
        let mut keep = String::new();
        for (i, line) in BufReader::new(f).lines().enumerate() {
            let line = line.map_err(|e| format!("reading {}: {e}", path.display()))?;
            let it = line.split(',').next().and_then(|x| x.parse::<u64>().ok());
            if i == 0 || it.is_some_and(|it| it < iteration) {
                keep.push_str(&line);
                keep.push('\n');
            }
        }
        crate::trainer::write_atomic(path, keep.as_bytes())
            .map_err(|e| format!("writing {}: {e}", path.display()))
    }

    /// Reads every row of a `metrics.csv`.
    pub fn read(path: &Path) -> Result<Vec<IterationMetrics>, String> {
        let mut r = csv::Reader::from_path(path).map_err(|e| format!("{}: {e}", path.display()))?;
        r.deserialize()
            .map(|row| row.map_err(|e| format!("{}: {e}", path.display())))
            .collect()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub const FLUSH_EVERY: std::time::Duration = std::time::Duration::from_secs(10);
}

impl EventSink for MetricsCsv {
    fn log(&mut self, e: &Event) {
        if let (Event::Iteration(m), Some(w)) = (e, &mut self.writer)
            && let Err(err) = w.serialize(m.as_ref())
            && self.error.is_none()
        {
            self.error = Some(format!("writing {}: {err}", self.path.display()));
        }
        if let Some(w) = &mut self.writer
            && self.last_flush.elapsed() >= Self::FLUSH_EVERY
        {
            self.last_flush = std::time::Instant::now();
            if let Err(err) = w.flush()
                && self.error.is_none()
            {
                self.error = Some(format!("writing {}: {err}", self.path.display()));
            }
        }
    }

    fn flush(&mut self) -> Result<(), String> {
        if let Some(w) = &mut self.writer
            && let Err(e) = w.flush().and_then(|_| w.get_ref().sync_data())
        {
            self.error
                .get_or_insert(format!("writing {}: {e}", self.path.display()));
        }
        match self.error.take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
    fn keeps_record(&self) -> bool {
        true
    }
}

impl Drop for MetricsCsv {
    fn drop(&mut self) {
        if let Some(mut w) = self.writer.take() {
            let _ = w.flush();
        }
    }
}
