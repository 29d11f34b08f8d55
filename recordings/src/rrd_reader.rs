//! Reading a Rerun `.rrd` back with the Rerun crate's own decoder: which entities, timelines
//! and stores it holds (to check a recording, and for tests).

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use rerun::external::arrow::array::{Array, StringArray};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

use crate::RecordingError;

/// What an `.rrd` holds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RrdContents {
    /// Application id of the recording store.
    pub application_id: Option<String>,
    /// Entity paths of the recording store (without the leading `/`).
    pub entities: BTreeSet<String>,
    /// Rows logged per entity path of the recording store (static and temporal).
    pub rows_per_entity: BTreeMap<String, u64>,
    /// Timelines used by the recording store.
    pub timelines: BTreeSet<String>,
    /// Application id of the blueprint store (the recordings it applies to).
    pub blueprint_application_id: Option<String>,
    /// Entity paths of the blueprint store (empty when no blueprint was sent).
    pub blueprint_entities: BTreeSet<String>,
    /// The text values of the blueprint store, by `entity:component` (e.g.
    /// `time_panel:TimePanelBlueprint:timeline` -> `["sim_time"]`, a view's
    /// `view/<id>:ViewBlueprint:display_name`), in stream order.
    pub blueprint_strings: BTreeMap<String, Vec<String>>,
    /// Whether a blueprint activation command is in the stream.
    pub blueprint_activated: bool,
    /// Messages decoded.
    pub message_count: usize,
}

/// Decodes the `.rrd` at `path` with `re_log_encoding`'s decoder and lists what it holds.
pub fn read_rrd(path: impl AsRef<Path>) -> Result<RrdContents, RecordingError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|e| RecordingError::io(path, e))?;
    let decode = |reason: String| RecordingError::Decode {
        topic: path.display().to_string(),
        index: 0,
        log_time_ns: 0,
        reason,
    };
    let mut out = RrdContents::default();
    for (index, msg) in DecoderApp::decode_lazy(BufReader::new(file)).enumerate() {
        let msg = msg.map_err(|e| RecordingError::Decode {
            topic: path.display().to_string(),
            index,
            log_time_ns: 0,
            reason: e.to_string(),
        })?;
        out.message_count += 1;
        match msg {
            LogMsg::SetStoreInfo(info) => {
                let application_id = Some(info.info.store_id.application_id().to_string());
                match info.info.store_id.kind() {
                    rerun::StoreKind::Recording => out.application_id = application_id,
                    rerun::StoreKind::Blueprint => out.blueprint_application_id = application_id,
                }
            }
            LogMsg::ArrowMsg(store_id, arrow) => {
                let chunk = Chunk::from_arrow_msg(&arrow).map_err(|e| decode(e.to_string()))?;
                let path = chunk.entity_path().to_string();
                let path = path.trim_start_matches('/').to_string();
                if store_id.kind() == rerun::StoreKind::Blueprint {
                    for descriptor in chunk.component_descriptors() {
                        let Some(values) = chunk.raw_component_array(descriptor.component) else {
                            continue;
                        };
                        if let Some(strings) = values.as_any().downcast_ref::<StringArray>() {
                            out.blueprint_strings
                                .entry(format!("{path}:{}", descriptor.component))
                                .or_default()
                                .extend(strings.iter().flatten().map(str::to_string));
                        }
                    }
                    out.blueprint_entities.insert(path);
                } else {
                    for t in chunk.timelines().keys() {
                        out.timelines.insert(t.to_string());
                    }
                    *out.rows_per_entity.entry(path.clone()).or_insert(0) += chunk.num_rows() as u64;
                    out.entities.insert(path);
                }
            }
            LogMsg::BlueprintActivationCommand(_) => out.blueprint_activated = true,
        }
    }
    Ok(out)
}
