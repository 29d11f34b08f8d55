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

/// The chunks re_mcap's decoders make of an MCAP, as `rerun run.mcap` imports it, without the
/// raw fallback: a channel no real decoder understands yields nothing.
fn imported_chunks(bytes: &[u8]) -> Vec<rerun::log::Chunk> {
    let summary = re_mcap::read_summary(std::io::Cursor::new(bytes))
        .unwrap()
        .unwrap();
    let emitter = TestEmitter::default();
    DecoderRegistry::all_without_raw_fallback()
        .plan(bytes, &summary, &TopicFilter::default())
        .unwrap()
        .run(bytes, &summary, rerun::time::TimeType::TimestampNs, &*emitter)
        .unwrap();
    emitter.finish()
}

#[test]
fn the_rerun_importer_decodes_every_channel_including_the_mrl_records() {
    let bytes = mcap_bytes(&frames(2.0), &McapConfig::default());
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    for chunk in imported_chunks(&bytes) {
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

/// `run.rbl` beside `run.mcap` lays out what the importer makes of it: the blueprint is for the
/// application id the viewer gives an MCAP it opens (the file's stem), its time panel is on a
/// timeline the importer writes, its 3D view looks from frame `world`, where the importer puts
/// the poses and the scan points, and gives the poses bodies to draw.
#[test]
fn the_mcap_blueprint_matches_what_the_importer_makes_of_the_mcap() {
    let dir = common::out_path("mcap-blueprint");
    std::fs::create_dir_all(&dir).unwrap();
    let mcap_path = dir.join("run.mcap");
    let rbl = recordings::write_mcap_blueprint(&mcap_path, &common::header()).unwrap();
    assert_eq!(rbl, dir.join("run.rbl"));
    let c = recordings::read_rrd(&rbl).unwrap();
    assert_eq!(c.blueprint_application_id.as_deref(), Some("run"), "{c:?}");
    assert!(c.blueprint_activated, "{c:?}");
    assert_eq!(c.application_id, None, "an .rbl holds no recording: {c:?}");
    let timeline = c
        .blueprint_strings
        .get("time_panel:TimePanelBlueprint:timeline")
        .cloned()
        .unwrap_or_default();
    assert_eq!(timeline, vec!["message_log_time".to_string()], "{c:?}");
    let strings = |suffix: &str| -> Vec<String> {
        c.blueprint_strings
            .iter()
            .filter(|(k, _)| k.ends_with(suffix))
            .flat_map(|(_, v)| v.clone())
            .collect()
    };
    assert!(strings(":class_identifier").iter().any(|v| v == "3D"), "{c:?}");
    assert!(
        strings(":display_name")
            .iter()
            .any(|v| v == recordings::MCAP_SCENE_VIEW),
        "{c:?}"
    );
    assert_eq!(
        strings("/SpatialInformation:SpatialInformation:target_frame"),
        vec!["world".to_string()],
        "{c:?}"
    );
    assert_eq!(
        strings("/EyeControls3D:EyeControls3D:tracking_entity"),
        vec!["/truth/uav".to_string()],
        "{c:?}"
    );
    // The bodies of the poses and the transforms' axes (`Lines3D` draws `LineStrips3D`).
    let visualizers = strings(":visualizer_type");
    for v in [
        "Cylinders3D",
        "Lines3D",
        "Points3D",
        "Arrows3D",
        "TransformAxes3D",
    ] {
        assert!(visualizers.iter().any(|t| t == v), "{v}: {visualizers:?}");
    }

    let bytes = mcap_bytes(&frames(2.0), &McapConfig::default());
    let mut timelines = std::collections::BTreeSet::new();
    let mut components: BTreeMap<String, std::collections::BTreeSet<String>> = BTreeMap::new();
    // The Foxglove lenses, as the viewer applies them to the imported chunks.
    let lenses = re_lenses::semantic::foxglove::all(rerun::time::TimeType::TimestampNs)
        .unwrap()
        .into_iter()
        .fold(
            re_lenses::Lenses::new(re_lenses::OutputMode::ForwardUnmatched),
            |l, lens| l.add_lens(lens),
        );
    let runtime = re_lenses::default_runtime();
    let chunks: Vec<rerun::log::Chunk> = imported_chunks(&bytes)
        .iter()
        .flat_map(|c| lenses.apply(c, &runtime).collect::<Vec<_>>())
        .map(|c| c.unwrap())
        .collect();
    let mut scan_points = 0;
    for chunk in chunks {
        let positions = chunk
            .iter_slices::<[f32; 3]>("Points3D:positions".into())
            .map(|p| p.len())
            .sum::<usize>();
        if chunk.entity_path().to_string().ends_with("/scan_points") && positions > 0 {
            let frames = chunk
                .iter_slices::<String>("CoordinateFrame:frame".into())
                .flatten()
                .map(|f| f.to_string())
                .collect::<std::collections::BTreeSet<_>>();
            assert_eq!(frames, ["world".to_string()].into(), "{}", chunk.entity_path());
            scan_points += positions;
        }
        timelines.extend(chunk.timelines().keys().map(|t| t.to_string()));
        components
            .entry(chunk.entity_path().to_string())
            .or_default()
            .extend(chunk.component_descriptors().map(|d| d.component.to_string()));
    }
    assert!(
        timelines.contains(&timeline[0]),
        "importer timelines {timelines:?}"
    );
    // Every 10th scan of each robot is a cloud; every beam of the test scans returns.
    let expected: usize = frames(2.0)
        .iter()
        .filter_map(|f| match f {
            common::AnyFrame::Scan(s) => Some(s),
            _ => None,
        })
        .fold(BTreeMap::<u32, Vec<usize>>::new(), |mut by_robot, s| {
            by_robot
                .entry(s.robot_id)
                .or_default()
                .push(s.ranges_m.iter().filter(|r| r.is_finite()).count());
            by_robot
        })
        .values()
        .flat_map(|scans| scans.iter().step_by(10))
        .sum();
    assert!(expected > 0);
    assert_eq!(scan_points, expected, "Points3D positions of the scan clouds");
    for (entity, component) in [
        ("/tf/truth", "Transform3D:translation"),
        ("/tf/robot_estimates", "Transform3D:translation"),
        ("/truth/robots", "InstancePoses3D:translations"),
    ] {
        let got = components.get(entity).cloned().unwrap_or_default();
        assert!(got.contains(component), "{entity}: {got:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}
