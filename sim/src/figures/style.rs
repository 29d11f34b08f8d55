//! The look shared by every figure: the shipped font, the line colours (distinct in
//! lightness, so that they stay apart printed in grey), the map colour scale, and number
//! formatting for the CSVs.

use std::sync::OnceLock;

use plotters::prelude::*;

/// The font of every PNG, shipped so that a machine without fonts can draw labels
/// (DejaVu Sans, Bitstream Vera / DejaVu licence, free to redistribute).
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Registers the shipped font once under the family name "sans-serif" (plotters'
/// ab_glyph backend has no system fonts); false if it cannot be loaded.
pub fn register_font() -> bool {
    static DONE: OnceLock<bool> = OnceLock::new();
    *DONE.get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok())
}

/// Line colours, darkest first; neighbours differ in lightness by about 20 % so that a
/// grey print keeps them apart (black, blue, vermilion, orange, sky blue, grey).
pub const LINE_COLOURS: [RGBColor; 6] = [
    RGBColor(0, 0, 0),
    RGBColor(0, 90, 181),
    RGBColor(213, 94, 0),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(150, 150, 150),
];

/// The colour of line `i` (cycling).
pub fn line_colour(i: usize) -> RGBColor {
    LINE_COLOURS[i % LINE_COLOURS.len()]
}

/// The map colour scale at `v` in `[0, 1]`: viridis, whose lightness rises monotonically,
/// so that a grey print still reads low to high.
pub fn map_colour(v: f64) -> RGBColor {
    ViridisRGB::get_color(v.clamp(0.0, 1.0))
}

/// Title font size (px).
pub const TITLE_PX: u32 = 20;
/// Axis label and legend font size (px).
pub const LABEL_PX: u32 = 15;

/// A value for a CSV: six decimals, `-0` printed as `0`, NaN as empty (no value).
pub fn csv_number(v: f64) -> String {
    if v.is_nan() {
        return String::new();
    }
    let s = format!("{v:.6}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        "0.000000".into()
    } else {
        s
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn csv_numbers_have_six_decimals_and_no_negative_zero() {
        assert_eq!(csv_number(-0.0000001), "0.000000");
        assert_eq!(csv_number(1.25), "1.250000");
        assert_eq!(csv_number(-2.5), "-2.500000");
        assert_eq!(csv_number(f64::NAN), "");
    }

    #[test]
    fn line_colours_differ_in_lightness() {
        let grey = |c: RGBColor| 0.299 * c.0 as f64 + 0.587 * c.1 as f64 + 0.114 * c.2 as f64;
        for w in LINE_COLOURS.windows(2).take(3) {
            assert!((grey(w[0]) - grey(w[1])).abs() > 30.0, "{:?} vs {:?}", w[0], w[1]);
        }
    }
}
