//! The score digits of the indicator bar, as our own seven-segment glyphs.
//!
//! Gymnasium renders the score with pygame's FreeSansBold at 42 px. We do not ship that font;
//! these glyphs use its metrics (about 24 px advance, 13 px for `-`, ink 20 × 30 px starting 3 px below
//! the top of a 46 px line) so the text covers the same pixels of the state, with a different
//! shape. In the 96×96 state the score spans about 10 × 4 pixels.

/// Advance of a digit within a string (px at 42 px size; pygame's "0006" spans 93 px of ink).
const DIGIT_ADVANCE: i32 = 24;
/// Advance of the minus sign.
const MINUS_ADVANCE: i32 = 13;
/// Height of the text line.
const LINE_HEIGHT: i32 = 46;
/// Stroke thickness of the segments.
const STROKE: i32 = 6;

/// Segments a..g of a seven-segment digit (a top, b top-right, c bottom-right, d bottom,
/// e bottom-left, f top-left, g middle).
const SEGMENTS: [u8; 10] = [
    0b0111111, 0b0000110, 0b1011011, 0b1001111, 0b1100110, 0b1101101, 0b1111101, 0b0000111,
    0b1111111, 0b1101111,
];

/// Axis-aligned rectangles `[x0, y0, x1, y1]` (inclusive, final window pixels) of the text
/// `s` (digits and `-`) centred at `(cx, cy)` like pygame's `text_rect.center = (cx, cy)`.
pub fn text_rects(s: &str, cx: i32, cy: i32) -> Vec<[i32; 4]> {
    let width: i32 = s
        .chars()
        .map(|c| {
            if c == '-' {
                MINUS_ADVANCE
            } else {
                DIGIT_ADVANCE
            }
        })
        .sum::<i32>();
    let mut x = cx - width / 2;
    let top = cy - LINE_HEIGHT / 2;
    let mut out = Vec::new();
    for c in s.chars() {
        let (x0, x1) = (x + 1, x + 21);
        let (y0, ym, y1) = (top + 3, top + 18, top + 33);
        if c == '-' {
            out.push([x + 1, top + 19, x + 11, top + 24]);
            x += MINUS_ADVANCE;
            continue;
        }
        let Some(d) = c.to_digit(10) else {
            x += DIGIT_ADVANCE;
            continue;
        };
        let seg = SEGMENTS[d as usize];
        let t = STROKE;
        let rects = [
            [x0, y0, x1, y0 + t - 1],             // a
            [x1 - t + 1, y0, x1, ym],             // b
            [x1 - t + 1, ym, x1, y1],             // c
            [x0, y1 - t + 1, x1, y1],             // d
            [x0, ym, x0 + t - 1, y1],             // e
            [x0, y0, x0 + t - 1, ym],             // f
            [x0, ym - t / 2, x1, ym + t / 2 - 1], // g
        ];
        for (k, r) in rects.iter().enumerate() {
            if seg & (1 << k) != 0 {
                out.push(*r);
            }
        }
        x += DIGIT_ADVANCE;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_centred_like_pygame() {
        // pygame: "0006" at 42 px has its ink in x 13..=106, y 730..=760 when centred at (60, 750).
        let r = text_rects("0006", 60, 750);
        let x0 = r.iter().map(|r| r[0]).min().unwrap();
        let x1 = r.iter().map(|r| r[2]).max().unwrap();
        let y0 = r.iter().map(|r| r[1]).min().unwrap();
        let y1 = r.iter().map(|r| r[3]).max().unwrap();
        assert!((x0 - 13).abs() <= 1 && (x1 - 106).abs() <= 3, "{x0} {x1}");
        assert!((y0 - 730).abs() <= 1 && (y1 - 760).abs() <= 1, "{y0} {y1}");
    }
}
