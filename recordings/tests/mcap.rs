//! The MCAP writer and reader on synthetic frames: channels and schemas, message counts,
//! decoding with the Foxglove types and with the schemas embedded in the file, bit-exact round trip, determinism, typed errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::collections::BTreeMap;

use common::{AnyFrame, counts, frames, header, mcap_bytes, out_path};
use foxglove::Decode;
use foxglove::schemas::{
    FrameTransforms, Grid, LaserScan, Log, Odometry, PointCloud, PoseInFrame, PosesInFrame, SceneUpdate,
};
use localization::mrl::UpdateOutcome;
use prost_reflect::{DescriptorPool, DynamicMessage, Value};
use recordings::codec::topic;
use recordings::prelude::*;
use recordings::{McapSummary, Records, summary, summary_from_bytes};

fn two_second_run() -> (Vec<AnyFrame>, Vec<u8>) {
    let f = frames(2.0);
    let bytes = mcap_bytes(&f, &McapConfig::default());
    (f, bytes)
}

fn count(s: &McapSummary, topic: &str) -> u64 {
    s.channel(topic)
        .unwrap_or_else(|| {
            panic!(
                "no channel {topic}; channels: {:?}",
                s.channels.iter().map(|c| &c.topic).collect::<Vec<_>>()
            )
        })
        .message_count
}

#[test]
fn summary_lists_foxglove_and_mrl_protobuf_channels() {
    let (_, bytes) = two_second_run();
    let s = summary_from_bytes(&bytes, "mem").unwrap();
    let expected: &[(&str, &str, &str)] = &[
        (topic::HEADER, "mrl.RunHeader", "protobuf"),
        (topic::TRUTH_STATE, "mrl.Truth", "protobuf"),
        (topic::TF_TRUTH, "foxglove.FrameTransforms", "protobuf"),
        (topic::TRUTH_ROBOTS, "foxglove.PosesInFrame", "protobuf"),
        (topic::TRUTH_UAV, "foxglove.PoseInFrame", "protobuf"),
        (topic::ROBOT_ESTIMATE, "mrl.RobotEstimate", "protobuf"),
        (topic::TF_ROBOT_ESTIMATES, "foxglove.FrameTransforms", "protobuf"),
        ("/robot_1/estimate", "foxglove.Odometry", "protobuf"),
        ("/robot_3/scan", "foxglove.LaserScan", "protobuf"),
        ("/robot_2/scan_points", "foxglove.PointCloud", "protobuf"),
        (topic::CAMERA_RANGE, "mrl.CameraRange", "protobuf"),
        (topic::CAMERA_RAYS, "foxglove.SceneUpdate", "protobuf"),
        (topic::MRL_STEP, "mrl.MrlStep", "protobuf"),
        (topic::TF_UAV_ESTIMATES, "foxglove.FrameTransforms", "protobuf"),
        ("/uav/estimate/pf", "foxglove.Odometry", "protobuf"),
        (topic::UAV_COVARIANCE, "foxglove.SceneUpdate", "protobuf"),
        (topic::MRL_TRIAD, "foxglove.SceneUpdate", "protobuf"),
        (topic::METRICS, "mrl.Metrics", "protobuf"),
        (topic::FORMATION, "mrl.Formation", "protobuf"),
        (topic::FORMATION_CENTER, "foxglove.PoseInFrame", "protobuf"),
        (topic::SOLVABILITY, "foxglove.Grid", "protobuf"),
        (topic::SCENE, "foxglove.SceneUpdate", "protobuf"),
        (topic::LOG, "foxglove.Log", "protobuf"),
    ];
    for (t, schema, encoding) in expected {
        let c = s.channel(t).unwrap_or_else(|| panic!("missing channel {t}"));
        assert_eq!(c.schema_name, *schema, "schema of {t}");
        assert_eq!(c.message_encoding, *encoding, "message encoding of {t}");
        assert_eq!(c.schema_encoding, "protobuf", "schema encoding of {t}");
    }
    // 3 robots x (odometry, scan, points) + 3 estimators + 20 shared channels (incl. /mrl/inputs).
    assert_eq!(s.channels.len(), 3 * 3 + 3 + 20, "channels: {:#?}", s.channels);
    assert_eq!(s.compressions, vec!["zstd".to_string()]);
    assert!(s.library.starts_with("mrl-recordings/"), "library {}", s.library);
    assert_eq!(s.time_range_ns, Some((0, 1_990_000_000)));
}

#[test]
fn message_counts_match_the_frames_written() {
    let (f, bytes) = two_second_run();
    let c = counts(&f);
    let s = summary_from_bytes(&bytes, "mem").unwrap();
    let n = |k: &str| c.get(k).copied().unwrap_or(0) as u64;
    assert_eq!(n("step"), 200);
    assert_eq!(count(&s, topic::HEADER), 1);
    assert_eq!(count(&s, topic::SCENE), 1);
    // Exact records and transforms at the full rate; derived views at the 10 Hz scene rate
    // (20 messages in 2 s); point clouds of every 10th scan.
    assert_eq!(count(&s, topic::TRUTH_STATE), n("truth"));
    assert_eq!(n("truth"), 200);
    // The true transforms at McapConfig::default().tf_rate_hz (25 Hz): 50 in 2 s.
    assert_eq!(count(&s, topic::TF_TRUTH), 50);
    for t in [topic::TRUTH_ROBOTS, topic::TRUTH_UAV, topic::UAV_COVARIANCE] {
        assert_eq!(count(&s, t), 20, "{t}");
    }
    assert_eq!(count(&s, topic::ROBOT_ESTIMATE), n("robot_estimate"));
    assert_eq!(count(&s, topic::TF_ROBOT_ESTIMATES), 3 * 20);
    for i in 1..=3 {
        assert_eq!(
            count(&s, &format!("/robot_{i}/estimate")),
            20,
            "robot {i} odometry"
        );
        assert_eq!(count(&s, &format!("/robot_{i}/scan")), 20, "robot {i} scans");
        assert_eq!(
            count(&s, &format!("/robot_{i}/scan_points")),
            2,
            "robot {i} point clouds"
        );
    }
    assert_eq!(n("scan"), 60, "10 Hz x 3 robots x 2 s");
    assert_eq!(count(&s, topic::CAMERA_RANGE), n("camera"));
    assert_eq!(count(&s, topic::CAMERA_RAYS), n("camera"));
    assert_eq!(count(&s, topic::MRL_STEP), n("step"));
    assert_eq!(count(&s, topic::TF_UAV_ESTIMATES), 20);
    for e in common::ESTIMATORS {
        assert_eq!(count(&s, &format!("/uav/estimate/{e}")), 20, "{e} odometry");
    }
    assert_eq!(count(&s, topic::METRICS), n("metrics"));
    assert_eq!(count(&s, topic::FORMATION), n("formation"));
    assert_eq!(count(&s, topic::FORMATION_CENTER), n("formation"));
    assert_eq!(count(&s, topic::SOLVABILITY), n("solvability"));
    assert_eq!(count(&s, topic::LOG), n("event"));
    let total: u64 = s.channels.iter().map(|c| c.message_count).sum();
    assert_eq!(total, s.message_count);
}

fn decode_as(schema: &str, data: &[u8]) -> Result<(), String> {
    fn d<T: Decode>(data: &[u8]) -> Result<(), String>
    where
        T::Error: std::fmt::Display,
    {
        T::decode(data).map(|_| ()).map_err(|e| e.to_string())
    }
    match schema {
        "foxglove.FrameTransforms" => d::<FrameTransforms>(data),
        "foxglove.PosesInFrame" => d::<PosesInFrame>(data),
        "foxglove.PoseInFrame" => d::<PoseInFrame>(data),
        "foxglove.Odometry" => d::<Odometry>(data),
        "foxglove.LaserScan" => d::<LaserScan>(data),
        "foxglove.PointCloud" => d::<PointCloud>(data),
        "foxglove.SceneUpdate" => d::<SceneUpdate>(data),
        "foxglove.Grid" => d::<Grid>(data),
        "foxglove.Log" => d::<Log>(data),
        other => Err(format!("unexpected schema {other}")),
    }
}

/// Fields of `m` (nested messages included) that its descriptor does not know.
fn unknown_fields(m: &DynamicMessage) -> usize {
    fn in_value(v: &Value) -> usize {
        match v {
            Value::Message(m) => unknown_fields(m),
            Value::List(l) => l.iter().map(in_value).sum(),
            _ => 0,
        }
    }
    m.unknown_fields().count() + m.fields().map(|(_, v)| in_value(v)).sum::<usize>()
}

/// Decodes a message the way a viewer does, with nothing but the schema in the file (the
/// descriptor set): every field must be known to it.
fn decode_with_file_schema(schema: &mcap::Schema, data: &[u8]) -> Result<DynamicMessage, String> {
    let pool = DescriptorPool::decode(schema.data.as_ref()).map_err(|e| e.to_string())?;
    let desc = pool
        .get_message_by_name(&schema.name)
        .ok_or_else(|| format!("the descriptor set does not define {}", schema.name))?;
    let m = DynamicMessage::decode(desc, data).map_err(|e| e.to_string())?;
    match unknown_fields(&m) {
        0 => Ok(m),
        n => Err(format!("{n} fields unknown to the schema")),
    }
}

#[test]
fn every_message_decodes_with_its_schema() {
    let (_, bytes) = two_second_run();
    let mut decoded: BTreeMap<String, usize> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "protobuf", "{}", schema.name);
        decode_with_file_schema(schema, &m.data)
            .unwrap_or_else(|e| panic!("{} on {}: {e}", schema.name, m.channel.topic));
        if schema.name.starts_with("foxglove.") {
            decode_as(&schema.name, &m.data)
                .unwrap_or_else(|e| panic!("{} on {}: {e}", schema.name, m.channel.topic));
        }
        *decoded.entry(schema.name.clone()).or_insert(0) += 1;
    }
    assert_eq!(decoded.len(), 16, "schemas seen: {decoded:?}");
    // The records read by the file's schema alone: the first MRL step with a belief carries
    // its estimators by name, in the header's order.
    let step = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topic::MRL_STEP)
        .map(|m| decode_with_file_schema(m.channel.schema.as_ref().unwrap(), &m.data).unwrap())
        .find(|s| {
            s.get_field_by_name("estimators")
                .is_some_and(|v| !v.as_list().unwrap().is_empty())
        })
        .unwrap();
    let estimators = step.get_field_by_name("estimators").unwrap();
    let names: Vec<String> = estimators
        .as_list()
        .unwrap()
        .iter()
        .map(|e| {
            e.as_message()
                .unwrap()
                .get_field_by_name("name")
                .unwrap()
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    assert_eq!(names, common::ESTIMATORS);
    // Spot-check content: the first scan keeps its 667 ranges and an infinite no-return.
    let scan = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(Result::unwrap)
        .find(|m| m.channel.topic == "/robot_1/scan")
        .unwrap();
    let scan = LaserScan::decode(scan.data.as_ref()).unwrap();
    assert_eq!(scan.ranges.len(), 667);
    assert!(scan.ranges[13].is_infinite());
    assert_eq!(scan.frame_id, "world");
}

/// `{:?}` of an f64 is its shortest round-trip representation: equal strings mean equal bits
/// (and `-0.0` differs from `0.0`).
fn bits<T: std::fmt::Debug>(v: &T) -> String {
    format!("{v:?}")
}

#[test]
fn mrl_steps_and_record_frames_round_trip_bit_exact() {
    let mut f = frames(2.0);
    // Awkward values in an MRL step: signed zero, subnormal, extremes, non-terminating binary.
    if let Some(AnyFrame::Step(s)) = f.iter_mut().find(|x| matches!(x, AnyFrame::Step(_))) {
        s.u_t_mps = [-0.0, 5e-324, 0.1 + 0.2];
        s.estimators[0].belief.as_mut().unwrap().position = nalgebra::Vector3::new(
            1.7976931348623157e308,
            -2.2250738585072014e-308,
            std::f64::consts::PI,
        );
        s.estimators[1].belief.as_mut().unwrap().position_cov[(0, 1)] = f64::EPSILON;
        s.estimators[1].belief.as_mut().unwrap().position_cov[(1, 0)] = f64::EPSILON;
        // An asymmetric matrix takes the three-row form and must survive too.
        s.estimators[2].belief.as_mut().unwrap().velocity_cov[(0, 2)] += 1e-12;
    }
    if let Some(AnyFrame::RobotEstimate(e)) = f.iter_mut().find(|x| matches!(x, AnyFrame::RobotEstimate(_))) {
        e.covariance[1][0] = -e.covariance[0][1];
    }
    let path = out_path("roundtrip.mcap");
    let mut w = McapWriter::create(&path, &header(), &McapConfig::default()).unwrap();
    for x in &f {
        x.write(&mut w).unwrap();
    }
    w.finish().unwrap();
    let rec = McapReader::open(&path).unwrap();
    assert_eq!(bits(&rec.header), bits(&header()));
    let steps: Vec<&MrlStepFrame> = f
        .iter()
        .filter_map(|x| if let AnyFrame::Step(s) = x { Some(s) } else { None })
        .collect();
    assert_eq!(rec.mrl_steps.len(), steps.len());
    for (got, want) in rec.mrl_steps.iter().zip(&steps) {
        assert_eq!(bits(got), bits(*want), "MRL step {} differs", want.step);
    }
    assert_eq!(
        bits(&rec.mrl_steps[0].u_t_mps),
        "[-0.0, 5e-324, 0.30000000000000004]"
    );
    // The NaN NIS of a gated update survives as NaN.
    let gated_nan = rec
        .mrl_steps
        .iter()
        .flat_map(|s| &s.estimators)
        .any(|e| matches!(e.outcome, Some(UpdateOutcome::Gated { nis, .. }) if nis.is_nan()));
    assert!(gated_nan, "a gated NaN NIS was written and must come back");
    let pick = |k: fn(&AnyFrame) -> Option<String>| f.iter().filter_map(k).collect::<Vec<_>>();
    let truth = pick(|x| {
        if let AnyFrame::Truth(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.truth.iter().map(bits).collect::<Vec<_>>(), truth);
    let est = pick(|x| {
        if let AnyFrame::RobotEstimate(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.robot_estimates.iter().map(bits).collect::<Vec<_>>(), est);
    let cam = pick(|x| {
        if let AnyFrame::Camera(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.camera_ranges.iter().map(bits).collect::<Vec<_>>(), cam);
    let met = pick(|x| {
        if let AnyFrame::Metrics(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.metrics.iter().map(bits).collect::<Vec<_>>(), met);
    let form = pick(|x| {
        if let AnyFrame::Formation(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.formation.iter().map(bits).collect::<Vec<_>>(), form);
    let sol = pick(|x| {
        if let AnyFrame::Solvability(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.solvability.iter().map(bits).collect::<Vec<_>>(), sol);
    let ev = pick(|x| {
        if let AnyFrame::Event(v) = x {
            Some(bits(v))
        } else {
            None
        }
    });
    assert_eq!(rec.events.iter().map(bits).collect::<Vec<_>>(), ev);
    std::fs::remove_file(&path).ok();
}

#[test]
fn scans_come_back_exact_except_the_recomputed_angle_step() {
    let (f, bytes) = two_second_run();
    let rec = McapReader::from_bytes(&bytes, "mem").unwrap();
    let scans: Vec<&LaserScanFrame> = f
        .iter()
        .filter_map(|x| if let AnyFrame::Scan(s) = x { Some(s) } else { None })
        .collect();
    assert_eq!(rec.laser_scans.len(), scans.len());
    for (got, want) in rec.laser_scans.iter().zip(&scans) {
        assert_eq!((got.t_ns, got.robot_id), (want.t_ns, want.robot_id));
        assert_eq!(bits(&got.world_from_sensor), bits(&want.world_from_sensor));
        assert_eq!(got.start_angle_rad.to_bits(), want.start_angle_rad.to_bits());
        assert_eq!(bits(&got.ranges_m), bits(&want.ranges_m));
        let rel = (got.angle_step_rad - want.angle_step_rad).abs() / want.angle_step_rad;
        assert!(
            rel < 1e-13,
            "angle step {} vs {} (rel {rel:e})",
            got.angle_step_rad,
            want.angle_step_rad
        );
    }
}

#[test]
fn the_same_frames_give_byte_identical_files() {
    let f = frames(3.0);
    let a = out_path("det_a.mcap");
    let b = out_path("det_b.mcap");
    for p in [&a, &b] {
        let mut w = McapWriter::create(p, &header(), &McapConfig::default()).unwrap();
        for x in &f {
            x.write(&mut w).unwrap();
        }
        w.finish().unwrap();
    }
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(ba.len() > 100_000, "file of {} bytes", ba.len());
    assert!(ba == bb, "files differ: {} vs {} bytes", ba.len(), bb.len());
    assert_eq!(
        ba,
        mcap_bytes(&f, &McapConfig::default()),
        "file and in-memory writes differ"
    );
    std::fs::remove_file(&a).ok();
    std::fs::remove_file(&b).ok();
}

#[test]
fn a_truncated_file_is_a_typed_error() {
    let (_, bytes) = two_second_run();
    for cut in [bytes.len() - 1, bytes.len() / 2, 20] {
        let path = out_path(&format!("truncated_{cut}.mcap"));
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let err = McapReader::open(&path).unwrap_err();
        assert!(
            matches!(err, RecordingError::Truncated { .. }),
            "cut at {cut}: {err}"
        );
        let err = summary(&path).unwrap_err();
        assert!(
            matches!(err, RecordingError::Truncated { .. }),
            "summary, cut at {cut}: {err}"
        );
        std::fs::remove_file(&path).ok();
    }
}

#[test]
fn a_file_that_is_not_mcap_is_a_typed_error() {
    let path = out_path("not.mcap");
    std::fs::write(&path, b"{\"this\": \"is json, not mcap\"}").unwrap();
    let err = McapReader::open(&path).unwrap_err();
    assert!(matches!(err, RecordingError::NotMcap { .. }), "{err}");
    std::fs::write(&path, b"").unwrap();
    assert!(matches!(
        McapReader::open(&path).unwrap_err(),
        RecordingError::NotMcap { .. }
    ));
    std::fs::remove_file(&path).ok();
    let missing = out_path("missing.mcap");
    assert!(matches!(
        McapReader::open(&missing).unwrap_err(),
        RecordingError::Io { .. }
    ));
}

#[test]
fn an_mcap_written_by_something_else_is_a_typed_error() {
    let mut buf = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut buf).unwrap();
        let ch = w.add_channel(0, "/chatter", "json", &BTreeMap::new()).unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: 1,
                publish_time: 1,
            },
            b"{}",
        )
        .unwrap();
        w.finish().unwrap();
    }
    let err = McapReader::from_bytes(buf.get_ref(), "foreign.mcap").unwrap_err();
    assert!(matches!(err, RecordingError::ForeignMcap { .. }), "{err}");
    // Its summary still lists it.
    let s = summary_from_bytes(buf.get_ref(), "foreign.mcap").unwrap();
    assert_eq!(s.channel("/chatter").map(|c| c.message_count), Some(1));
}

#[test]
fn bad_frames_are_refused_with_typed_errors() {
    let mut w = McapWriter::new(
        std::io::Cursor::new(Vec::new()),
        &header(),
        &McapConfig::default(),
    )
    .unwrap();
    let f = frames(0.05);
    let mut step = f
        .iter()
        .find_map(|x| {
            if let AnyFrame::Step(s) = x {
                Some(s.clone())
            } else {
                None
            }
        })
        .unwrap();
    step.estimators[1].belief.as_mut().unwrap().position[2] = f64::NAN;
    match w.write_mrl_step(&step).unwrap_err() {
        RecordingError::NonFinite { field, .. } => assert_eq!(field, "pf.belief.position_m[2]"),
        e => panic!("unexpected {e}"),
    }
    let mut est = f
        .iter()
        .find_map(|x| {
            if let AnyFrame::RobotEstimate(s) = x {
                Some(*s)
            } else {
                None
            }
        })
        .unwrap();
    est.robot_id = 9;
    assert!(matches!(
        w.write_robot_estimate(&est).unwrap_err(),
        RecordingError::InvalidFrame { .. }
    ));
    est.robot_id = 1;
    est.t_ns = -1;
    assert!(matches!(
        w.write_robot_estimate(&est).unwrap_err(),
        RecordingError::NegativeTime { t_ns: -1, .. }
    ));
    let mut scan = f
        .iter()
        .find_map(|x| {
            if let AnyFrame::Scan(s) = x {
                Some(s.clone())
            } else {
                None
            }
        })
        .unwrap();
    scan.ranges_m[5] = f32::NAN;
    assert!(matches!(
        w.write_laser_scan(&scan).unwrap_err(),
        RecordingError::InvalidFrame { .. }
    ));
    let mut bad_header = header();
    bad_header.active_estimator = "ukf".into();
    assert!(matches!(
        McapWriter::new(
            std::io::Cursor::new(Vec::new()),
            &bad_header,
            &McapConfig::default()
        )
        .err(),
        Some(RecordingError::InvalidHeader { .. })
    ));
    w.finish().unwrap();
    w.finish().unwrap();
    est.t_ns = 0;
    assert!(matches!(
        w.write_robot_estimate(&est).unwrap_err(),
        RecordingError::Finished
    ));
    // Refused frames wrote nothing: only the header and the static scene.
    let bytes = w.into_inner().unwrap().into_inner();
    let s = summary_from_bytes(&bytes, "mem").unwrap();
    assert_eq!(
        s.message_count,
        2,
        "{:?}",
        s.channels
            .iter()
            .filter(|c| c.message_count > 0)
            .collect::<Vec<_>>()
    );
}

#[test]
fn every_chunk_holds_one_group_and_a_replay_read_skips_the_others() {
    let f = frames(3.0);
    let small = McapConfig {
        chunk_size_bytes: 16 * 1024,
        ..McapConfig::default()
    };
    let bytes = mcap_bytes(&f, &small);
    let s = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut per_group = BTreeMap::new();
    for c in &s.chunk_indexes {
        let groups: std::collections::BTreeSet<_> = c
            .message_index_offsets
            .keys()
            .map(|id| recordings::ChunkGroup::of_topic(&s.channels[id].topic) as u8)
            .collect();
        assert_eq!(groups.len(), 1, "a chunk mixes groups {groups:?}");
        *per_group.entry(groups.into_iter().next().unwrap()).or_insert(0) += 1;
    }
    assert_eq!(per_group.len(), 3, "chunks per group {per_group:?}");
    let replay_chunks = per_group[&(recordings::ChunkGroup::Replay as u8)];
    assert!(
        replay_chunks >= 2 && replay_chunks < s.chunk_indexes.len() / 2,
        "{per_group:?}"
    );
    // A reader of the replay kinds gets exactly what the full read holds for them.
    let all = McapReader::from_bytes(&bytes, "all.mcap").unwrap();
    // (The synthetic frames have no MRL inputs.)
    let kinds = [Records::Truth, Records::MrlInputs, Records::Events];
    let some = McapReader::from_bytes_only(&bytes, "some.mcap", &kinds).unwrap();
    assert!(!some.truth.is_empty() && !some.events.is_empty());
    assert!(bits(&some.truth) == bits(&all.truth));
    assert!(bits(&some.mrl_inputs) == bits(&all.mrl_inputs));
    assert!(bits(&some.events) == bits(&all.events));
    assert!(some.mrl_steps.is_empty() && some.laser_scans.is_empty() && some.metrics.is_empty());
    assert_eq!(bits(&some.header), bits(&all.header));
}

#[test]
fn many_chunks_read_back_in_file_order_like_one_chunk() {
    // The reader decodes chunks in parallel and concatenates them in file order: a file cut
    // into many small chunks must give exactly the recording of the file with one chunk per
    // group.
    let f = frames(3.0);
    let one = mcap_bytes(
        &f,
        &McapConfig {
            chunk_size_bytes: u64::MAX,
            chunk_span_s: f64::INFINITY,
            ..McapConfig::default()
        },
    );
    let small = McapConfig {
        chunk_size_bytes: 16 * 1024,
        ..McapConfig::default()
    };
    let many = mcap_bytes(&f, &small);
    let chunks = summary_from_bytes(&many, "many.mcap").unwrap().chunk_count;
    assert!(chunks > 20, "only {chunks} chunks");
    // One chunk per group, and the first chunk with the schemas, channels and run header.
    assert_eq!(
        summary_from_bytes(&one, "one.mcap").unwrap().chunk_count,
        recordings::ChunkGroup::ALL.len() + 1
    );
    let a = McapReader::from_bytes(&one, "one.mcap").unwrap();
    let b = McapReader::from_bytes(&many, "many.mcap").unwrap();
    assert!(!b.mrl_steps.is_empty() && !b.truth.is_empty() && !b.laser_scans.is_empty());
    // Debug text compares NaN fields too (the synthetic frames carry some).
    assert!(bits(&a) == bits(&b), "the many-chunk file reads back differently");
}
