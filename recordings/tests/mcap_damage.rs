//! A bit flipped inside a zstd chunk was read without a word, and a killed writer's file
//! could not be read at all: the reader checked no CRC (the MCAP library's streaming reader
//! does not unless asked, and the chunk reader's CRC error was taken for "read in order
//! instead"), and had no way to read a file without its summary. Now every CRC is checked,
//! a damaged file is refused naming the chunk and its byte offset, and a salvage reads the
//! intact chunks and a cut file up to its last complete chunk.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::cell::RefCell;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::rc::Rc;

use common::{AnyFrame, frames, header, mcap_bytes};
use recordings::prelude::*;
use recordings::{ChunkGroup, DamagedPart, Records};

/// Chunk records of an MCAP file in file order: (offset, offset of the middle byte of its
/// compressed data, its group).
fn chunks(bytes: &[u8]) -> Vec<(u64, usize, ChunkGroup)> {
    let s = mcap::Summary::read(bytes).unwrap().unwrap();
    let mut out: Vec<(u64, usize, ChunkGroup)> = s
        .chunk_indexes
        .iter()
        .map(|c| {
            let group = c
                .message_index_offsets
                .keys()
                .map(|id| ChunkGroup::of_topic(&s.channels[id].topic))
                .next()
                .unwrap();
            // opcode, length, start, end, size, crc, compression string, compressed size
            let data = c.chunk_start_offset as usize + 9 + 8 + 8 + 8 + 4 + 4 + c.compression.len() + 8;
            (c.chunk_start_offset, data + c.compressed_size as usize / 2, group)
        })
        .collect();
    out.sort_by_key(|c| c.0);
    out
}

fn t_of(f: &AnyFrame) -> i64 {
    match f {
        AnyFrame::Truth(f) => f.t_ns,
        AnyFrame::RobotEstimate(f) => f.t_ns,
        AnyFrame::Scan(f) => f.t_ns,
        AnyFrame::Camera(f) => f.t_ns,
        AnyFrame::Step(f) => f.t_ns,
        AnyFrame::Metrics(f) => f.t_ns,
        AnyFrame::Formation(f) => f.t_ns,
        AnyFrame::Solvability(f) => f.t_ns,
        AnyFrame::Event(f) => f.t_ns,
    }
}

fn bits<T: std::fmt::Debug>(v: &T) -> String {
    format!("{v:?}")
}

#[test]
fn a_bit_flip_in_any_chunk_is_refused_naming_the_chunk_and_the_salvage_reads_the_rest() {
    let bytes = mcap_bytes(&frames(6.0), &McapConfig::default());
    let full = McapReader::from_bytes(&bytes, "good.mcap").unwrap();
    let chunks = chunks(&bytes);
    assert!(chunks.len() >= 8, "{} chunks", chunks.len());
    for (index, &(offset, middle, group)) in chunks.iter().enumerate() {
        let mut bad = bytes.clone();
        bad[middle] ^= 0x08;
        let err = McapReader::from_bytes(&bad, "bad.mcap").unwrap_err();
        match &err {
            RecordingError::Damaged { damage, .. } => match damage.part {
                DamagedPart::Chunk {
                    index: i, offset: o, ..
                } => {
                    assert_eq!((i, o), (index, offset), "{err}")
                }
                ref other => panic!("chunk {index}: damage named {other:?}: {err}"),
            },
            other => panic!("chunk {index}: {other}"),
        }
        let text = err.to_string();
        assert!(
            text.contains(&format!("chunk {index} at byte {offset}")),
            "{text}"
        );
        assert!(recordings::summary_from_bytes(&bad, "bad.mcap").is_err());

        if index == 0 {
            // The first chunk holds the run header: without it nothing is an mrl recording.
            assert!(McapReader::salvage_from_bytes(&bad, "bad.mcap", &Records::ALL).is_err());
            continue;
        }
        let s = McapReader::salvage_from_bytes(&bad, "bad.mcap", &Records::ALL).unwrap();
        assert_eq!(s.report.damages.len(), 1, "{:?}", s.report);
        assert!(
            matches!(s.report.damages[0].part, DamagedPart::Chunk { index: i, offset: o, .. } if (i, o) == (index, offset)),
            "chunk {index}: {:?}",
            s.report.damages
        );
        assert_eq!(s.report.chunks_read, chunks.len() - 1);
        assert!(s.report.cut.is_none());
        let r = &s.recording;
        assert_eq!(bits(&r.header), bits(&full.header));
        // What the lost chunk's group holds is shorter, every other group is whole.
        let (replay_same, steps_same) = (
            bits(&r.truth) == bits(&full.truth),
            bits(&r.mrl_steps) == bits(&full.mrl_steps),
        );
        match group {
            ChunkGroup::Replay => assert!(!replay_same && steps_same && r.truth.len() < full.truth.len()),
            ChunkGroup::Steps => {
                assert!(replay_same && !steps_same && r.mrl_steps.len() < full.mrl_steps.len())
            }
            ChunkGroup::Views => {
                let views_differ = bits(&r.laser_scans) != bits(&full.laser_scans)
                    || bits(&r.metrics) != bits(&full.metrics)
                    || bits(&r.robot_estimates) != bits(&full.robot_estimates)
                    || bits(&r.camera_ranges) != bits(&full.camera_ranges)
                    || bits(&r.formation) != bits(&full.formation)
                    || bits(&r.solvability) != bits(&full.solvability);
                assert!(
                    replay_same && steps_same && views_differ,
                    "chunk {index} of the views"
                );
            }
        }
        // What was read is what was written: every salvaged truth frame is the full file's.
        for f in &r.truth {
            let same = full.truth.iter().find(|g| g.t_ns == f.t_ns).unwrap();
            assert_eq!(bits(f), bits(same));
        }
    }
}

#[test]
fn a_flip_in_the_summary_is_refused_and_the_salvage_reads_every_chunk() {
    let bytes = mcap_bytes(&frames(3.0), &McapConfig::default());
    let full = McapReader::from_bytes(&bytes, "good.mcap").unwrap();
    let footer = mcap::read::footer(&bytes).unwrap();
    let mut bad = bytes.clone();
    // A byte of the summary's first record (a schema), not its opcode or length.
    bad[footer.summary_start as usize + 20] ^= 0x01;
    let err = McapReader::from_bytes(&bad, "bad.mcap").unwrap_err();
    assert!(
        matches!(&err, RecordingError::Damaged { damage, .. } if matches!(damage.part, DamagedPart::Summary { offset } if offset == footer.summary_start)),
        "{err}"
    );
    let s = McapReader::salvage_from_bytes(&bad, "bad.mcap", &Records::ALL).unwrap();
    assert_eq!(s.report.chunks_read, s.report.chunks);
    assert!(
        bits(&s.recording) == bits(&full),
        "the salvage without a summary reads differently"
    );
}

/// A file that keeps what was written into it when the writer is forgotten (as a killed
/// process leaves its file: every chunk that was flushed, nothing of what was waiting).
#[derive(Clone, Default)]
struct SharedFile(Rc<RefCell<Cursor<Vec<u8>>>>);

impl Write for SharedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for SharedFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

#[test]
fn a_killed_writer_leaves_a_file_the_salvage_reads_to_within_the_chunk_span() {
    let all = frames(20.0);
    let config = McapConfig::default();
    let kill_ns: i64 = 15_000_000_000;
    let file = SharedFile::default();
    let mut w = McapWriter::new(file.clone(), &header(), &config).unwrap();
    for f in all.iter().filter(|f| t_of(f) <= kill_ns) {
        f.write(&mut w).unwrap();
    }
    std::mem::forget(w); // SIGKILL: no finish, no summary
    let cut = file.0.borrow().get_ref().clone();
    assert!(matches!(
        McapReader::from_bytes(&cut, "cut.mcap"),
        Err(RecordingError::Truncated { .. })
    ));
    let s = McapReader::salvage_from_bytes(&cut, "cut.mcap", &Records::ALL).unwrap();
    assert!(s.report.damages.is_empty(), "{:?}", s.report.damages);
    assert!(s.report.cut.is_some(), "{:?}", s.report);
    let complete = mcap_bytes(&all, &config);
    let full = McapReader::from_bytes(&complete, "full.mcap").unwrap();
    let r = &s.recording;
    let span_ns = (config.chunk_span_s * 1e9) as i64;
    for (what, last) in [
        ("truth", r.truth.last().map(|f| f.t_ns)),
        ("mrl steps", r.mrl_steps.last().map(|f| f.t_ns)),
        ("robot estimates", r.robot_estimates.last().map(|f| f.t_ns)),
    ] {
        let last = last.unwrap_or(0);
        let lost_s = (kill_ns - last) as f64 * 1e-9;
        assert!(
            lost_s <= config.chunk_span_s + 0.011 && lost_s <= 5.0,
            "{what}: the salvage ends at {:.3} s, {lost_s:.3} s before the kill at 15 s (chunk span {} s)",
            last as f64 * 1e-9,
            config.chunk_span_s
        );
        assert!(last <= kill_ns && kill_ns - last < span_ns + 11_000_000);
    }
    // Exactly the first frames of the complete file.
    assert_eq!(bits(&r.truth), bits(&full.truth[..r.truth.len()].to_vec()));
    assert_eq!(
        bits(&r.mrl_steps),
        bits(&full.mrl_steps[..r.mrl_steps.len()].to_vec())
    );
    assert!(r.events.iter().all(|e| e.t_ns <= kill_ns));
}
