//! Prints messages and uncompressed bytes per channel of an MCAP file, and with a topic as
//! the second argument the first message after 30 s on it as text (a diagnostic:
//! `cargo run --release -p recordings --example channel_sizes -- FILE.mcap [TOPIC]`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::BTreeMap;

fn main() {
    let path = std::env::args().nth(1).expect("usage: channel_sizes FILE.mcap");
    let bytes = std::fs::read(&path).expect("read");
    let mut sizes: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("mcap") {
        let m = m.expect("message");
        let e = sizes.entry(m.channel.topic.clone()).or_default();
        e.0 += 1;
        e.1 += m.data.len() as u64;
    }
    if let Some(t) = std::env::args().nth(2) {
        for m in mcap::MessageStream::new(&bytes).expect("mcap") {
            let m = m.expect("message");
            if m.channel.topic == t && m.log_time > 30_000_000_000 {
                println!("{}", String::from_utf8_lossy(&m.data));
                break;
            }
        }
    }
    let total: u64 = sizes.values().map(|v| v.1).sum();
    println!("{:<40} {:>9} {:>12} {:>6}", "topic", "messages", "bytes", "%");
    for (topic, (n, b)) in &sizes {
        println!(
            "{topic:<40} {n:>9} {b:>12} {:>5.1}%",
            100.0 * *b as f64 / total as f64
        );
    }
    println!(
        "{:<40} {:>9} {:>12} (file {} bytes)",
        "total",
        "",
        total,
        bytes.len()
    );
}
