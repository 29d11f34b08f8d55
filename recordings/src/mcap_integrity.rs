//! Checking an MCAP file against the CRCs it carries (each chunk's, the data section's, the
//! summary's) and its record framing, so that a damaged file is refused with the place of the
//! damage and a salvage can read the chunks that are intact.
//!
//! The MCAP library checks a chunk's CRC only once the chunk is decompressed to its end, and
//! not at all in its streaming reader without an option; this module walks the records itself
//! so that every damage is named by its byte offset.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::sync::Arc;

use mcap::records::{ChunkHeader, Record as McapRecord, op};
use rayon::prelude::*;

/// Bytes of a record's opcode and length.
const RECORD_PREFIX: usize = 1 + 8;
/// Bytes of the footer record's fields (summary start, summary offset start, summary CRC).
const FOOTER_FIELDS: usize = 8 + 8 + 4;

/// A part of an MCAP file that a CRC or the record framing found damaged.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DamagedPart {
    /// A chunk record.
    Chunk {
        /// Its number among the file's chunks, in file order, from 0.
        index: usize,
        /// Byte offset of its record in the file.
        offset: u64,
        /// First message log time its header gives, ns.
        start_ns: u64,
        /// Last message log time its header gives, ns.
        end_ns: u64,
    },
    /// The records of the data section outside the chunks (message indexes): the data
    /// section's CRC does not match though every chunk's own CRC does.
    DataSection {
        /// Byte offset of the data end record, where the CRC's range ends.
        end_offset: u64,
    },
    /// The summary section and the footer (the indexes, statistics, channel list).
    Summary {
        /// Byte offset where the summary section (or, without one, the footer) starts.
        offset: u64,
    },
    /// A record whose framing is broken, or that the file ends inside (a cut file).
    Record {
        /// Byte offset of the record.
        offset: u64,
    },
}

impl fmt::Display for DamagedPart {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Chunk {
                index,
                offset,
                start_ns,
                end_ns,
            } => write!(
                f,
                "chunk {index} at byte {offset} (t = {:.3} to {:.3} s)",
                *start_ns as f64 * 1e-9,
                *end_ns as f64 * 1e-9
            ),
            Self::DataSection { end_offset } => {
                write!(
                    f,
                    "the data section before byte {end_offset} (outside its chunks)"
                )
            }
            Self::Summary { offset } => write!(f, "the summary section at byte {offset}"),
            Self::Record { offset } => write!(f, "the record at byte {offset}"),
        }
    }
}

/// One damage found: where, and what did not match.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The damaged part.
    pub part: DamagedPart,
    /// What the check found (`CRC 0x1234abcd of the uncompressed data, the chunk says ...`).
    pub reason: String,
}

impl fmt::Display for Damage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.part, self.reason)
    }
}

/// A chunk record as the walk found it.
#[derive(Debug, Clone)]
pub(crate) struct ChunkRef {
    /// Number among the file's chunks, in file order.
    pub index: usize,
    /// Byte offset of the record.
    pub offset: usize,
    /// Byte offset just past the record.
    pub end: usize,
    /// The chunk's header.
    pub header: ChunkHeader,
}

impl ChunkRef {
    /// This chunk as a damaged part.
    pub fn part(&self) -> DamagedPart {
        DamagedPart::Chunk {
            index: self.index,
            offset: self.offset as u64,
            start_ns: self.header.message_start_time,
            end_ns: self.header.message_end_time,
        }
    }

    /// The chunk's records (decompressed as they are iterated; the chunk's CRC is checked when
    /// the last one has been read, and a mismatch is the iterator's last item). A record inside
    /// the chunk longer than the chunk's stated uncompressed size (at most
    /// [`MAX_CHUNK_RECORD_BYTES`]) is an error, not an allocation: a damaged length field must
    /// not make the reader reserve what it names.
    pub fn records<'a>(&self, bytes: &'a [u8]) -> Result<ChunkRecords<'a>, String> {
        let record = bytes
            .get(self.offset..self.end)
            .ok_or_else(|| "the chunk record lies outside the file".to_string())?;
        let declared = usize::try_from(self.header.uncompressed_size).unwrap_or(usize::MAX);
        let limit = declared.min(MAX_CHUNK_RECORD_BYTES).max(record.len());
        let reader = mcap::sans_io::LinearReader::new_with_options(
            mcap::sans_io::LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_validate_chunk_crcs(true)
                .with_record_length_limit(limit),
        );
        Ok(ChunkRecords { reader, rest: record })
    }
}

/// The largest record a chunk may hold that the reader allocates for, bytes: far above any
/// message `McapWriter` writes, far below what a damaged length field can name.
pub(crate) const MAX_CHUNK_RECORD_BYTES: usize = 256 * 1024 * 1024;

/// The records of one chunk, decompressed and checked as they are read ([`ChunkRef::records`]).
pub(crate) struct ChunkRecords<'a> {
    reader: mcap::sans_io::LinearReader,
    rest: &'a [u8],
}

impl Iterator for ChunkRecords<'_> {
    type Item = Result<McapRecord<'static>, mcap::McapError>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(mcap::sans_io::LinearReadEvent::ReadRequest(need)) => {
                    let n = need.min(self.rest.len());
                    self.reader.insert(n).copy_from_slice(&self.rest[..n]);
                    self.reader.notify_read(n);
                    self.rest = &self.rest[n..];
                }
                Ok(mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                    return Some(mcap::parse_record(opcode, data).map(McapRecord::into_owned));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}

/// The data section's layout: its chunks in file order, where it ends and, if the file was
/// cut or its framing broken, where.
#[derive(Debug, Clone, Default)]
pub(crate) struct Layout {
    /// The chunk records.
    pub chunks: Vec<ChunkRef>,
    /// Schema and channel records outside the chunks.
    pub definitions: Vec<Definition>,
    /// Offset and data-section CRC of the data end record (0: the writer wrote none).
    pub data_end: Option<(usize, u32)>,
    /// The first record the walk could not read, and why.
    pub broken: Option<Damage>,
}

/// A schema or channel record, owned.
#[derive(Debug, Clone)]
pub(crate) enum Definition {
    Schema(mcap::records::SchemaHeader, Vec<u8>),
    Channel(mcap::records::Channel),
}

impl Definition {
    fn of(record: McapRecord<'_>) -> Option<Self> {
        match record {
            McapRecord::Schema { header, data } => Some(Self::Schema(header, data.into_owned())),
            McapRecord::Channel(c) => Some(Self::Channel(c)),
            _ => None,
        }
    }
}

/// Walks the data section's records from the header magic to the data end record, by their
/// framing alone (opcode, length), parsing only chunk headers and definitions.
pub(crate) fn layout(bytes: &[u8]) -> Layout {
    let mut out = Layout::default();
    let mut at = mcap::MAGIC.len();
    loop {
        let broken = |reason: String| Damage {
            part: DamagedPart::Record { offset: at as u64 },
            reason,
        };
        if at + RECORD_PREFIX > bytes.len() {
            out.broken = Some(broken(format!(
                "the file ends after {} bytes, before the data section's end record",
                bytes.len()
            )));
            return out;
        }
        let opcode = bytes[at];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&bytes[at + 1..at + RECORD_PREFIX]);
        let len = u64::from_le_bytes(len_bytes);
        let end = usize::try_from(len)
            .ok()
            .and_then(|l| (at + RECORD_PREFIX).checked_add(l))
            .filter(|&e| e <= bytes.len());
        let Some(end) = end else {
            out.broken = Some(broken(format!(
                "its length ({len} bytes, opcode 0x{opcode:02x}) runs past the end of the file at byte {}",
                bytes.len()
            )));
            return out;
        };
        let body = &bytes[at + RECORD_PREFIX..end];
        match opcode {
            op::CHUNK => match mcap::read::parse_record(op::CHUNK, body) {
                Ok(McapRecord::Chunk { header, .. }) => out.chunks.push(ChunkRef {
                    index: out.chunks.len(),
                    offset: at,
                    end,
                    header,
                }),
                Ok(_) => {}
                Err(e) => {
                    out.broken = Some(broken(format!("its chunk header does not parse: {e}")));
                    return out;
                }
            },
            op::SCHEMA | op::CHANNEL => match mcap::read::parse_record(opcode, body) {
                Ok(r) => out.definitions.extend(Definition::of(r)),
                Err(e) => {
                    out.broken = Some(broken(format!("it does not parse: {e}")));
                    return out;
                }
            },
            op::DATA_END => {
                let crc = match mcap::read::parse_record(opcode, body) {
                    Ok(McapRecord::DataEnd(d)) => d.data_section_crc,
                    _ => {
                        out.broken = Some(broken("the data end record does not parse".into()));
                        return out;
                    }
                };
                out.data_end = Some((at, crc));
                return out;
            }
            op::FOOTER => {
                out.broken = Some(broken("a footer before the data section's end record".into()));
                return out;
            }
            _ => {}
        }
        at = end;
    }
}

/// What a chunk holds that a reader needs before its messages: its schema and channel records.
#[derive(Debug, Clone, Default)]
pub(crate) struct ChunkCheck {
    /// The chunk's schema and channel records.
    pub definitions: Vec<Definition>,
}

/// Decompresses the chunk to its end and checks its CRC; gives its definitions, or why it is
/// damaged.
pub(crate) fn check_chunk(bytes: &[u8], chunk: &ChunkRef) -> Result<ChunkCheck, Damage> {
    let damaged = |reason: String| Damage {
        part: chunk.part(),
        reason,
    };
    let mut out = ChunkCheck::default();
    for record in chunk.records(bytes).map_err(damaged)? {
        out.definitions
            .extend(Definition::of(record.map_err(|e| damaged(e.to_string()))?));
    }
    Ok(out)
}

/// Checks the summary section's CRC (the footer's, over the summary section and the footer's
/// first two fields); `Ok` also when the writer wrote none (0). The file must end with the
/// magic.
pub(crate) fn check_summary_crc(bytes: &[u8]) -> Result<(), Damage> {
    let footer_start = bytes
        .len()
        .saturating_sub(mcap::MAGIC.len() + RECORD_PREFIX + FOOTER_FIELDS);
    let footer = mcap::read::footer(bytes).map_err(|e| Damage {
        part: DamagedPart::Summary {
            offset: footer_start as u64,
        },
        reason: format!("the footer does not parse: {e}"),
    })?;
    let start = if footer.summary_start == 0 {
        footer_start
    } else {
        usize::try_from(footer.summary_start).unwrap_or(usize::MAX)
    };
    let crc_at = bytes.len() - mcap::MAGIC.len() - 4;
    let damaged = |reason: String| Damage {
        part: DamagedPart::Summary { offset: start as u64 },
        reason,
    };
    if start > footer_start {
        return Err(damaged(format!(
            "the footer puts the summary at byte {start}, past the footer at byte {footer_start}"
        )));
    }
    if footer.summary_crc == 0 {
        return Ok(());
    }
    let crc = crc32fast::hash(&bytes[start..crc_at]);
    if crc != footer.summary_crc {
        return Err(damaged(format!(
            "its CRC is 0x{crc:08x}, the footer says 0x{:08x}",
            footer.summary_crc
        )));
    }
    Ok(())
}

/// Checks the data section's CRC (over every byte before the data end record); `None` when
/// it matches or the writer wrote none.
pub(crate) fn check_data_crc(bytes: &[u8], layout: &Layout) -> Option<Damage> {
    let (end, saved) = layout.data_end?;
    if saved == 0 {
        return None;
    }
    let crc = crc32fast::hash(&bytes[..end]);
    (crc != saved).then(|| Damage {
        part: DamagedPart::DataSection {
            end_offset: end as u64,
        },
        reason: format!("its CRC is 0x{crc:08x}, the data end record says 0x{saved:08x}"),
    })
}

/// Every damage of a complete MCAP file (one that ends with its magic), in file order: the
/// framing, every chunk's CRC (decompressing them all, in parallel), the data section's CRC
/// when no chunk explains its mismatch, and the summary's CRC. Empty for an intact file.
pub(crate) fn damages(bytes: &[u8]) -> Vec<Damage> {
    let layout = layout(bytes);
    let mut out: Vec<Damage> = layout
        .chunks
        .par_iter()
        .filter_map(|c| check_chunk(bytes, c).err())
        .collect();
    if out.is_empty()
        && let Some(d) = check_data_crc(bytes, &layout)
    {
        out.push(d);
    }
    out.extend(layout.broken);
    out.extend(check_summary_crc(bytes).err());
    out
}

/// The channels a salvage can decode messages of: the summary's when its CRC holds, then the
/// definitions found in the data section and in the intact chunks, in file order (a
/// definition that conflicts with an earlier one is ignored).
pub(crate) fn channels(
    summary: Option<&mcap::Summary>,
    definitions: impl IntoIterator<Item = Definition>,
) -> BTreeMap<u16, Arc<mcap::Channel<'static>>> {
    let mut acc = summary.map_or_else(mcap::read::ChannelAccumulator::default, |s| {
        mcap::read::ChannelAccumulator::from_summary(s)
    });
    let mut ids: BTreeSet<u16> = summary
        .map(|s| s.channels.keys().copied().collect())
        .unwrap_or_default();
    for d in definitions {
        match d {
            Definition::Schema(h, data) => {
                let _ = acc.add_schema(h, std::borrow::Cow::Owned(data));
            }
            Definition::Channel(c) => {
                let id = c.id;
                if acc.add_channel(c).is_ok() {
                    ids.insert(id);
                }
            }
        }
    }
    ids.into_iter()
        .filter_map(|id| Some((id, acc.get(id)?)))
        .collect()
}

/// A damaged record length inside a chunk aborted the whole process ("memory allocation of
/// 2395841746966280616 bytes failed"): the MCAP library's chunk reader reserved whatever length
/// a record inside the chunk named, with no limit. The chunk is now read with a record-length
/// limit (its stated uncompressed size), so the length is a damage report.
#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    /// An MCAP of one uncompressed chunk holding `messages` messages of 16 bytes.
    fn uncompressed_mcap(messages: u32) -> Vec<u8> {
        let mut out = std::io::Cursor::new(Vec::new());
        let mut w = mcap::WriteOptions::new()
            .compression(None)
            .create(&mut out)
            .unwrap();
        let schema = w.add_schema("s", "protobuf", b"").unwrap();
        let channel = w.add_channel(schema, "/t", "protobuf", &BTreeMap::new()).unwrap();
        for i in 0..messages {
            let header = mcap::records::MessageHeader {
                channel_id: channel,
                sequence: i,
                log_time: u64::from(i),
                publish_time: u64::from(i),
            };
            w.write_to_known_channel(&header, &[7u8; 16]).unwrap();
        }
        w.finish().unwrap();
        drop(w);
        out.into_inner()
    }

    #[test]
    fn a_huge_record_length_inside_a_chunk_is_damage_not_an_allocation() {
        let mut bytes = uncompressed_mcap(3);
        let chunk = layout(&bytes).chunks.first().cloned().expect("one chunk");
        assert!(check_chunk(&bytes, &chunk).is_ok(), "the intact chunk reads");
        // The first message record inside the chunk: after the chunk's opcode and length, its
        // header fields (start, end, uncompressed size, crc, compression string, compressed
        // size), the schema and channel records; find its opcode and damage its length.
        let data_start = chunk.offset + 1 + 8 + 8 + 8 + 8 + 4 + 4 + 8;
        let message = (data_start..chunk.end)
            .find(|&i| {
                bytes[i] == op::MESSAGE
                    && u64::from_le_bytes(bytes[i + 1..i + 9].try_into().unwrap()) == 2 + 4 + 8 + 8 + 16
            })
            .expect("a message record in the chunk");
        bytes[message + 1..message + 9].copy_from_slice(&2_395_841_746_966_280_616u64.to_le_bytes());
        let damage = check_chunk(&bytes, &chunk).expect_err("the damaged chunk is reported");
        assert!(
            damage.reason.contains("too large") || damage.reason.to_lowercase().contains("length"),
            "reason: {}",
            damage.reason
        );
    }
}
