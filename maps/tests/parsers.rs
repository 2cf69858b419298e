//! The map parsers never panic: random bytes, and valid files with bytes changed or cut
//! off, give a world or an error, never a panic or a huge allocation.

use mbot_maps::{course_map, map_server, pgm};
use proptest::prelude::*;

fn small_pgm(plain: bool) -> Vec<u8> {
    let mut v = if plain {
        b"P2\n# c\n4 3\n255\n0 1 2 3\n4 5 6 7\n8 9 10 255\n".to_vec()
    } else {
        b"P5 4 3 255\n".to_vec()
    };
    if !plain {
        v.extend(0u8..12);
    }
    v
}

const SMALL_MAP: &[u8] = b"-1 -1 4 2 0.5\n0 -1 2 -128 \n127 0 0 5\n";

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d62_6f74), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes_never_panic_the_pgm_parser(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = pgm::parse(&bytes);
        let mut with_magic = b"P5 ".to_vec();
        with_magic.extend(&bytes);
        let _ = pgm::parse(&with_magic);
        with_magic[1] = b'2';
        let _ = pgm::parse(&with_magic);
    }

    #[test]
    fn random_bytes_never_panic_the_map_parser(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        let _ = course_map::parse(&bytes);
        let mut with_header = b"0 0 3 2 0.05\n".to_vec();
        with_header.extend(&bytes);
        let _ = course_map::parse(&with_header);
    }

    #[test]
    fn random_text_never_panics_the_yaml_parser(text in "[a-z_:#\\[\\], .0-9\\-\"'\n ]{0,200}") {
        let _ = map_server::parse_yaml(&text);
    }

    #[test]
    fn edited_files_parse_or_fail_cleanly(
        plain in any::<bool>(),
        at in 0usize..64,
        byte in any::<u8>(),
        cut in 0usize..64,
    ) {
        for original in [small_pgm(plain), SMALL_MAP.to_vec()] {
            let mut edited = original.clone();
            let i = at % edited.len();
            edited[i] = byte;
            edited.truncate(edited.len() - cut % edited.len());
            if original.starts_with(b"P") {
                if let Ok(image) = pgm::parse(&edited) {
                    prop_assert_eq!(image.pixels.len(), image.width * image.height);
                }
            } else if let Ok(grid) = course_map::parse(&edited) {
                prop_assert_eq!(grid.cells().len(), grid.width() * grid.height());
            }
        }
    }
}

#[test]
fn huge_declared_sizes_are_refused_without_allocating() {
    assert!(pgm::parse(b"P2 4000000000 4000000000 255 0").is_err());
    let e = pgm::parse(b"P5 4096 4096 255\n\x00").unwrap_err();
    assert_eq!(e.offset, 18, "{e}");
    assert!(e.message.contains("ends after 1 of"), "{e}");
    assert!(course_map::parse(b"0 0 100000 100000 0.05\n").is_err());
    let e = course_map::parse(b"0 0 4096 4096 0.05\n0\n").unwrap_err();
    assert_eq!(e.line, 2, "{e}");
}

const ROUND_TRIP_MAP: &[u8] = b"-1 -1 4 2 0.5\n0 -1 2 -128 \n127 0 0 5 \n";

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d61_7073), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn whatever_map_parses_formats_back_the_same(at in 0usize..64, byte in any::<u8>(), cut in 0usize..64) {
        let mut edited = ROUND_TRIP_MAP.to_vec();
        let i = at % edited.len();
        edited[i] = byte;
        edited.truncate(edited.len() - cut % edited.len());
        if let Ok(g) = course_map::parse(&edited) {
            // Whatever parses, formats and parses back the same.
            prop_assert_eq!(course_map::parse(course_map::format(&g).as_bytes()).unwrap(), g);
        }
        let image = map_server::to_pgm(&course_map::parse(ROUND_TRIP_MAP).unwrap());
        let mut edited = image.clone();
        let i = at % edited.len();
        edited[i] = byte;
        edited.truncate(edited.len() - cut % edited.len());
        if let Ok(p) = pgm::parse(&edited) {
            prop_assert_eq!(p.pixels.len(), p.width * p.height);
        }
    }
}

#[test]
fn a_pgm_with_more_data_than_its_header_declares_is_refused_before_it_is_read() {
    // Netpbm allows images one after another (netpbm's pgm(5)); a map is one image, so the
    // extra bytes mean a width or height that does not match the data.
    let dir = mbot_testkit::temp_dir("maps-pgm-twice");
    let mut image = mbot_maps::pgm::write_raw(4, 3, "test", &[254; 12]);
    image.extend_from_slice(&[254; 12]);
    std::fs::write(dir.join("m.pgm"), &image).unwrap();
    std::fs::write(
        dir.join("m.yaml"),
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    let e = mbot_maps::map_server::load(&dir.join("m.yaml")).unwrap_err();
    let text = e.to_string();
    let header = image.len() - 24;
    assert!(
        text.contains(&format!("byte {}", header + 12))
            && text.contains("a 4 x 3 image ends by byte"),
        "{text}"
    );
    // The parser alone says the same of the bytes.
    let e = mbot_maps::pgm::parse(&image).unwrap_err();
    assert_eq!(e.offset, header + 12);
    assert!(e.message.contains("12 bytes after the last"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_huge_pgm_is_refused_from_its_header_without_reading_the_pixels() {
    // A header that declares 10000 x 40000 pixels, then a few bytes: the size check comes
    // from the header, so even a file of that size would not be read.
    let dir = mbot_testkit::temp_dir("maps-pgm-huge");
    std::fs::write(dir.join("m.pgm"), b"P5\n10000 40000\n255\n\x00\x00").unwrap();
    std::fs::write(
        dir.join("m.yaml"),
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
    )
    .unwrap();
    let e = mbot_maps::map_server::load(&dir.join("m.yaml")).unwrap_err();
    assert!(
        e.to_string().contains("is more than 16777216 pixels"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn resolutions_outside_a_millimetre_to_ten_metres_are_refused_in_both_formats() {
    for bad in ["1e6", "0.0001", "0", "-0.05"] {
        let yaml = format!("image: m.pgm\nresolution: {bad}\norigin: [0, 0, 0]\n");
        let e = mbot_maps::map_server::parse_yaml(&yaml).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("resolution"), "{bad}");
        assert!(
            e.message.contains("between 0.001 and 10"),
            "{bad}: {}",
            e.message
        );
        let course = format!("0 0 2 1 {bad}\n0 0\n");
        let e = mbot_maps::course_map::parse(course.as_bytes()).unwrap_err();
        assert!(
            e.message.contains("meters_per_cell must be between"),
            "{bad}: {e}"
        );
    }
}
