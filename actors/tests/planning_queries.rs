//! The queries parser never panics: random bytes, random text of the file's alphabet, and
//! course files with a byte changed or cut off give queries or an error naming a line of
//! the text, never a panic or a huge allocation.

use mbot_actors::planning::queries::{parse, QueriesError};
use proptest::prelude::*;

const COURSE_FILE: &str = "4\n0 0 0 1 1\n0 0 0 3 0\n0.5 0 0 0 1\n0 3 0 0 0\n";

fn check(text: &str) -> Result<(), TestCaseError> {
    match parse(text, "q.txt") {
        Ok(queries) => {
            prop_assert!(queries.len() <= text.len() / 10 + 1);
            for q in &queries {
                prop_assert!(q.start.iter().chain(&q.goal).all(|v| v.is_finite()));
            }
        }
        Err(QueriesError::Parse { file, line, .. }) => {
            prop_assert_eq!(file, "q.txt");
            prop_assert!(
                line >= 1 && line <= text.lines().count().max(1),
                "line {}",
                line
            );
        }
        Err(e) => prop_assert!(false, "not a parse error: {}", e),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 2000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6173_7472),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_bytes_never_panic_the_parser(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        check(&String::from_utf8_lossy(&bytes))?;
    }

    #[test]
    fn random_text_never_panics_the_parser(text in "[0-9 .eE+\\-\n\tinfa]{0,200}") {
        check(&text)?;
        check(&format!("3\n{text}"))?;
        check(&format!("99999999999999999999\n{text}"))?;
    }

    #[test]
    fn edited_course_files_parse_or_fail_cleanly(at in 0usize..64, byte in 0x20u8..0x7f, cut in 0usize..64) {
        let mut edited = COURSE_FILE.as_bytes().to_vec();
        let i = at % edited.len();
        edited[i] = byte;
        edited.truncate(edited.len() - cut % edited.len());
        check(&String::from_utf8_lossy(&edited))?;
    }
}

#[test]
fn the_course_file_itself_parses() {
    let q = parse(COURSE_FILE, "convex_poses.txt").unwrap();
    assert_eq!(q.len(), 4);
}
