//! A tiny 5 x 7 bitmap font: the digits, '.', '-', '+', a space, and the few lowercase
//! letters the plots' units need (s, m, rad, deg). Enough for tick labels without a font
//! file or a font library.

use crate::{Raster, Rgb, VizError};

pub const GLYPH_WIDTH_PX: usize = 5;
pub const GLYPH_HEIGHT_PX: usize = 7;
/// A glyph and the blank column after it.
pub const ADVANCE_PX: usize = GLYPH_WIDTH_PX + 1;

/// Rows top first; bit 4 is the leftmost column.
const GLYPHS: [(char, [u8; GLYPH_HEIGHT_PX]); 22] = [
    ('0', [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E]),
    ('1', [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E]),
    ('2', [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F]),
    ('3', [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E]),
    ('4', [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02]),
    ('5', [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E]),
    ('6', [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E]),
    ('7', [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08]),
    ('8', [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E]),
    ('9', [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C]),
    ('.', [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C]),
    ('-', [0x00, 0x00, 0x00, 0x0E, 0x00, 0x00, 0x00]),
    ('+', [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00]),
    (' ', [0x00; GLYPH_HEIGHT_PX]),
    ('a', [0x00, 0x00, 0x0E, 0x01, 0x0F, 0x11, 0x0F]),
    ('d', [0x01, 0x01, 0x0D, 0x13, 0x11, 0x11, 0x0F]),
    ('e', [0x00, 0x00, 0x0E, 0x11, 0x1F, 0x10, 0x0E]),
    ('g', [0x00, 0x0F, 0x11, 0x11, 0x0F, 0x01, 0x0E]),
    ('m', [0x00, 0x00, 0x1A, 0x15, 0x15, 0x11, 0x11]),
    ('r', [0x00, 0x00, 0x16, 0x19, 0x10, 0x10, 0x10]),
    ('s', [0x00, 0x00, 0x0E, 0x10, 0x0E, 0x01, 0x1E]),
    ('t', [0x08, 0x08, 0x1C, 0x08, 0x08, 0x09, 0x06]),
];

/// The rows of `c`'s glyph, if the font has one.
pub fn glyph(c: char) -> Option<[u8; GLYPH_HEIGHT_PX]> {
    GLYPHS.iter().find(|(g, _)| *g == c).map(|&(_, rows)| rows)
}

/// Width of `text` drawn at `scale`, without the blank column after the last glyph.
pub fn text_width_px(text: &str, scale: usize) -> usize {
    (text.chars().count() * ADVANCE_PX).saturating_sub(1) * scale
}

/// Draws `text` with its top-left corner at (col, row), each font pixel `scale` x `scale`.
/// A character without a glyph is an error, and then nothing is drawn.
pub fn draw_text(
    raster: &mut Raster,
    col: i64,
    row: i64,
    text: &str,
    scale: usize,
    c: Rgb,
) -> Result<(), VizError> {
    let glyphs = text
        .chars()
        .map(|ch| glyph(ch).ok_or(VizError::NoGlyph(ch)))
        .collect::<Result<Vec<_>, _>>()?;
    let k = scale.max(1) as i64;
    for (i, rows) in glyphs.iter().enumerate() {
        let left = col + (i * ADVANCE_PX) as i64 * k;
        for (y, bits) in rows.iter().enumerate() {
            for x in 0..GLYPH_WIDTH_PX {
                if bits & (0x10 >> x) != 0 {
                    let (c0, r0) = (left + x as i64 * k, row + y as i64 * k);
                    raster.fill(c0, r0, c0 + k, r0 + k, c);
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BLACK, WHITE};

    /// The glyph as drawn, '#' for ink, one string a row.
    fn drawn(text: &str, scale: usize) -> Vec<String> {
        let (w, h) = (text_width_px(text, scale), GLYPH_HEIGHT_PX * scale);
        let mut r = Raster::new(w, h, WHITE);
        draw_text(&mut r, 0, 0, text, scale, BLACK).unwrap();
        (0..h)
            .map(|y| {
                (0..w)
                    .map(|x| {
                        if r.pixel(x, y) == Some(BLACK) {
                            '#'
                        } else {
                            '.'
                        }
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_digit_inks_exactly_its_pixels() {
        assert_eq!(
            drawn("7", 1),
            ["#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#..."]
        );
        assert_eq!(
            drawn("0", 1),
            [".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###."]
        );
    }

    #[test]
    fn glyphs_stand_one_column_apart_and_scale_as_blocks() {
        let rows = drawn("1.", 1);
        assert_eq!(rows[6], ".###...##..");
        let big = drawn("-", 2);
        assert_eq!(big.len(), 14);
        assert_eq!(big[6], "..######..");
        assert_eq!(big[7], "..######..");
        assert_eq!(big[5], "..........");
    }

    #[test]
    fn every_digit_and_the_unit_letters_have_distinct_glyphs() {
        let chars: Vec<char> = "0123456789.-+adegmrst".chars().collect();
        for (i, a) in chars.iter().enumerate() {
            let ga = glyph(*a).unwrap();
            assert!(ga.iter().any(|&r| r != 0), "{a} is blank");
            assert!(ga.iter().all(|&r| r < 0x20), "{a} is wider than 5");
            for b in &chars[i + 1..] {
                assert_ne!(Some(ga), glyph(*b), "{a} and {b}");
            }
        }
    }

    #[test]
    fn a_character_without_a_glyph_is_an_error_and_draws_nothing() {
        let mut r = Raster::new(40, 10, WHITE);
        let err = draw_text(&mut r, 0, 0, "1Q", 1, BLACK).unwrap_err();
        assert!(err.to_string().contains("'Q'"), "{err}");
        assert_eq!(r.count(BLACK), 0);
        assert_eq!(text_width_px("", 3), 0);
        assert_eq!(text_width_px("12", 2), 22);
    }
}
