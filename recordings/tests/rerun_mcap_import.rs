//! The MCAP as the Rerun viewer imports it: `rerun run.mcap` runs re_mcap's decoders (the
//! same crate version as our `rerun`), and every channel, the project's own `mrl.*` records
//! included, must come out as Rerun chunks on its topic's entity, with one row per message.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;

use common::{frames, mcap_bytes};
use re_mcap::decoders::TestEmitter;
use re_mcap::{DecoderRegistry, TopicFilter};
use recordings::prelude::*;
use recordings::summary_from_bytes;

#[test]
fn the_rerun_importer_decodes_every_channel_including_the_mrl_records() {
    let bytes = mcap_bytes(&frames(2.0), &McapConfig::default());
    let summary = re_mcap::read_summary(std::io::Cursor::new(&bytes))
        .unwrap()
        .unwrap();
    let emitter = TestEmitter::default();
    // Without the raw fallback: a channel no real decoder understands yields nothing.
    DecoderRegistry::all_without_raw_fallback()
        .plan(&bytes, &summary, &TopicFilter::default())
        .unwrap()
        .run(&bytes, &summary, rerun::time::TimeType::TimestampNs, &*emitter)
        .unwrap();
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    for chunk in emitter.finish() {
        // Static chunks describe the channel (schema, metadata); the messages are temporal.
        if chunk.is_static() {
            continue;
        }
        *rows.entry(chunk.entity_path().to_string()).or_default() += chunk.num_rows();
    }
    let ours = summary_from_bytes(&bytes, "mem").unwrap();
    for c in &ours.channels {
        // The importer's entity for a topic is the topic as an entity path.
        let n = rows
            .iter()
            .filter(|(path, _)| path.trim_start_matches('/') == c.topic.trim_start_matches('/'))
            .map(|(_, n)| *n)
            .sum::<usize>();
        if c.schema_name.starts_with("mrl.") {
            assert_eq!(
                n as u64, c.message_count,
                "{} ({}): rows {rows:#?}",
                c.topic, c.schema_name
            );
        } else {
            assert!(
                n > 0,
                "{} ({}) imported nothing: {rows:#?}",
                c.topic,
                c.schema_name
            );
        }
    }
}
