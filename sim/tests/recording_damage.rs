//! One bit flipped inside any zstd chunk of run.mcap was read by `mrl report` and `mrl
//! replay` without a word, printing the changed numbers: the reader checked no CRC. Now both
//! exit 2 naming the chunk and its byte offset, and `--salvage` reads the other chunks.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod recording_support;

use recording_support::{record, rt_circle, run_mrl, temp_dir};

/// Each chunk record of an MCAP file: its offset and the offset of the middle byte of its
/// compressed data (walked by the record framing: opcode, u64 length).
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        match bytes[at] {
            0x06 => {
                // start, end, uncompressed size, CRC, compression string, compressed size
                let name_len = u32::from_le_bytes(bytes[at + 37..at + 41].try_into().unwrap()) as usize;
                let size_at = at + 41 + name_len;
                let size = u64::from_le_bytes(bytes[size_at..size_at + 8].try_into().unwrap()) as usize;
                out.push((at, size_at + 8 + size / 2));
            }
            0x0f => break, // data end
            _ => {}
        }
        at += 9 + len;
    }
    out
}

#[test]
fn a_bit_flip_in_a_chunk_makes_report_and_replay_exit_2_and_the_salvage_reads_the_rest() {
    let run = record("damage", &rt_circle(), &["--duration", "20", "--no-rrd"]);
    let bytes = std::fs::read(run.mcap()).unwrap();
    let chunks = chunks(&bytes);
    assert!(chunks.len() > 10, "{} chunks", chunks.len());
    let (_, intact, _) = run_mrl(&["report", run.mcap().to_str().unwrap()]);
    let table = |stdout: &str| -> String {
        stdout
            .lines()
            .filter(|l| l.starts_with("ekf") || l.starts_with("pf") || l.starts_with("range_ekf"))
            .collect::<Vec<_>>()
            .join("\n")
    };
    let dir = temp_dir("damaged");
    let picks = [1, 2, 3, chunks.len() / 2, chunks.len() - 1];
    for &index in &picks {
        let (offset, middle) = chunks[index];
        let mut bad = bytes.clone();
        bad[middle] ^= 0x10;
        let path = dir.join(format!("chunk{index}.mcap"));
        std::fs::write(&path, &bad).unwrap();
        let file = path.to_str().unwrap();
        let named = format!("chunk {index} at byte {offset}");
        for command in ["report", "replay"] {
            let (out, stdout, stderr) = run_mrl(&[command, file]);
            assert_eq!(out.status.code(), Some(2), "{command} of {named}: {stderr}");
            assert!(stderr.contains(&named), "{command}: {stderr}");
            assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
            assert!(!stdout.contains("ekf*"), "{command} printed a table: {stdout}");

            let (out, stdout, stderr) = run_mrl(&[command, "--salvage", file]);
            assert!(out.status.success(), "{command} --salvage of {named}: {stderr}");
            assert!(stderr.contains(&format!("skipped {named}")), "{stderr}");
            assert!(
                stderr.contains(&format!("read {} of {} chunks", chunks.len() - 1, chunks.len())),
                "{stderr}"
            );
            assert!(stdout.contains("ekf*"), "{stdout}");
        }
        // A lost chunk of the views leaves the report's inputs whole: the same table.
        let (_, salvaged, _) = run_mrl(&["report", "--salvage", file]);
        let views_only = table(&salvaged) == table(&intact);
        let (_, replayed, _) = run_mrl(&["replay", "--salvage", file]);
        if views_only {
            assert!(replayed.contains("(bit for bit)"), "{replayed}");
        }
    }
    // The first chunk holds the run header: the salvage says it cannot read without it.
    let mut bad = bytes.clone();
    bad[chunks[0].1] ^= 0x10;
    let path = dir.join("chunk0.mcap");
    std::fs::write(&path, &bad).unwrap();
    let (out, _, stderr) = run_mrl(&["report", "--salvage", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("skipped chunk 0 at byte"), "{stderr}");
    assert!(stderr.contains("no run header in the intact chunks"), "{stderr}");
}
