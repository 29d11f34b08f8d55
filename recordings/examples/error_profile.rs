//! Prints, per window of simulated time, each estimator's RMS error per axis and the chosen
//! triad and DOP, from an MCAP written by `mrl run` (a diagnostic: where in a run the error
//! comes from): `cargo run --release -p recordings --example error_profile -- FILE.mcap [WINDOW_S]`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use recordings::{McapReader, Records};

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: error_profile FILE.mcap [WINDOW_S]");
    let window_s: f64 = std::env::args()
        .nth(2)
        .map_or(2.0, |w| w.parse().expect("WINDOW_S"));
    let rec = McapReader::open_only(&path, &[Records::Metrics]).expect("read");
    let Some(first) = rec.metrics.first() else {
        return;
    };
    let names: Vec<&str> = first.estimators.iter().map(|e| e.name.as_str()).collect();
    print!("{:>6} {:>6} {:>5}", "t_s", "triad", "dop");
    for n in &names {
        print!(
            " {:>7} {:>7} {:>7}",
            format!("{n}.x"),
            format!("{n}.y"),
            format!("{n}.z")
        );
    }
    println!();
    let window_ns = (window_s * 1e9) as i64;
    let mut start = 0usize;
    while start < rec.metrics.len() {
        let t0 = rec.metrics[start].t_ns;
        let end = rec.metrics[start..]
            .iter()
            .position(|m| m.t_ns >= t0 + window_ns)
            .map_or(rec.metrics.len(), |p| start + p);
        let frames = &rec.metrics[start..end];
        let last = &frames[frames.len() - 1];
        print!(
            "{:>6.1} {:>6} {:>5.2}",
            t0 as f64 * 1e-9,
            last.triad_number.map_or("-".into(), |n| n.to_string()),
            last.dop.unwrap_or(f64::NAN)
        );
        for (k, _) in names.iter().enumerate() {
            let mut s = [0.0f64; 3];
            for f in frames {
                let e = f.estimators[k].error_m;
                s[0] += e[0] * e[0];
                s[1] += e[1] * e[1];
                s[2] += e[2] * e[2];
            }
            let n = frames.len() as f64;
            print!(
                " {:>7.3} {:>7.3} {:>7.3}",
                (s[0] / n).sqrt(),
                (s[1] / n).sqrt(),
                (s[2] / n).sqrt()
            );
        }
        println!();
        start = end;
    }
}
