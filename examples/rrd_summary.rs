//! What an `.rrd` file holds, read with Rerun's own decoder: one line per entity with its rows,
//! timelines and components, and a check that named entities are there.
//!
//!     cargo run --release --example rrd_summary -- FILE.rrd [--require /bias/B_t,/advantage/full] [--require-blueprint]
//!
//! Exits with 1 if the file does not decode or a required entity has no rows. The browser test
//! (scripts/test-web.sh) checks the page's "Download .rrd" with it.

use re_log_types::{LogMsg, StoreKind};
use std::collections::{BTreeMap, BTreeSet};

#[derive(Default)]
struct Entity {
    rows: usize,
    timelines: BTreeSet<String>,
    components: BTreeSet<String>,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: rrd_summary FILE.rrd [--require ENTITY,ENTITY,...]");
        std::process::exit(2);
    };
    let required: Vec<String> = args
        .iter()
        .position(|a| a == "--require")
        .and_then(|i| args.get(i + 1))
        .map(|s| s.split(',').map(str::to_string).collect())
        .unwrap_or_default();
    let file = match std::fs::File::open(path) {
        Ok(f) => std::io::BufReader::new(f),
        Err(e) => {
            eprintln!("rrd_summary: cannot open {path}: {e}");
            std::process::exit(1);
        }
    };
    let mut entities: BTreeMap<String, Entity> = BTreeMap::new();
    let (mut recordings, mut blueprints, mut chunks) = (BTreeSet::new(), 0usize, 0usize);
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        let msg = match msg {
            Ok(m) => m,
            Err(e) => {
                eprintln!("rrd_summary: {path} does not decode: {e}");
                std::process::exit(1);
            }
        };
        match msg {
            LogMsg::SetStoreInfo(info) if info.info.store_id.kind() == StoreKind::Recording => {
                recordings.insert(info.info.store_id.recording_id().to_string());
            }
            LogMsg::ArrowMsg(store, arrow) if store.kind() == StoreKind::Recording => {
                let chunk = match re_chunk::Chunk::from_arrow_msg(&arrow) {
                    Ok(c) => c,
                    Err(e) => {
                        eprintln!("rrd_summary: a chunk of {path} is invalid: {e}");
                        std::process::exit(1);
                    }
                };
                chunks += 1;
                let e = entities.entry(chunk.entity_path().to_string()).or_default();
                e.rows += chunk.num_rows();
                e.timelines
                    .extend(chunk.timelines().keys().map(|t| t.as_str().to_string()));
                e.components.extend(
                    chunk
                        .components_identifiers()
                        .map(|c| c.as_str().to_string()),
                );
            }
            LogMsg::ArrowMsg(..) => blueprints += 1,
            _ => {}
        }
    }
    println!(
        "{path}: {} recording(s), {chunks} chunks, {} entities, {} rows, {blueprints} blueprint chunks",
        recordings.len(),
        entities.len(),
        entities.values().map(|e| e.rows).sum::<usize>()
    );
    for (name, e) in &entities {
        let tl: Vec<_> = e.timelines.iter().map(String::as_str).collect();
        let comps: Vec<_> = e.components.iter().map(String::as_str).collect();
        println!(
            "  {name}: {} rows [{}] {}",
            e.rows,
            if tl.is_empty() {
                "static".to_string()
            } else {
                tl.join(", ")
            },
            comps.join(" ")
        );
    }
    let missing: Vec<&String> = required
        .iter()
        .filter(|r| entities.get(*r).is_none_or(|e| e.rows == 0))
        .collect();
    if std::env::args().any(|a| a == "--require-blueprint") && blueprints == 0 {
        eprintln!("rrd_summary: {path} carries no blueprint (the viewer layout)");
        std::process::exit(1);
    }
    if recordings.is_empty() || !missing.is_empty() {
        eprintln!(
            "rrd_summary: {path} lacks {}",
            if recordings.is_empty() {
                "a recording".to_string()
            } else {
                format!("{missing:?}")
            }
        );
        std::process::exit(1);
    }
}
