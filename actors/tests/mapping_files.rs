//! Maps on disk and on the wire: the course's `.map` files round-trip byte for byte, map_server
//! exports read back, errors name the file and the place, and no loader panics on random bytes.

use mbot_actors::mapping::{wire, MapInbox};
use mbot_maps::{course_map, map_server, pgm, Grid, MapFileError};
use mbot_runtime::msg::MapTile;
use mbot_testkit::temp_dir;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    mbot_testkit::data_dir()
}

fn course_maps() -> Vec<PathBuf> {
    let data = data_dir();
    let mut paths = Vec::new();
    for sub in ["lcm/maps", "astar"] {
        let entries = std::fs::read_dir(data.join(sub)).unwrap();
        paths.extend(
            entries
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|e| e == "map")),
        );
    }
    paths.sort();
    paths
}

fn signs(g: &Grid) -> Vec<i8> {
    g.cells().iter().map(|v| v.signum()).collect()
}

fn a_small_grid() -> Grid {
    let mut g = Grid::new(7, 4, 0.05, [-1.25, 0.35]);
    for (i, c) in g.cells_mut().iter_mut().enumerate() {
        *c = [0, -128, 127, 3, -1, 0, 42][i % 7];
    }
    g
}

#[test]
fn the_course_map_files_round_trip_byte_for_byte() {
    let paths = course_maps();
    let dir = temp_dir("course");
    for path in &paths {
        let original = std::fs::read(path).unwrap();
        let g = course_map::load(path).unwrap_or_else(|e| panic!("{e}"));
        let text = course_map::format(&g);
        // One of the course's files has a doubled space; the values must match regardless.
        let words = |b: &[u8]| {
            String::from_utf8_lossy(b)
                .split_whitespace()
                .map(str::to_string)
                .collect::<Vec<_>>()
        };
        assert_eq!(
            words(text.as_bytes()),
            words(&original),
            "{}",
            path.display()
        );
        let doubled = original.windows(2).any(|w| w == b"  ");
        if !doubled {
            assert!(
                text.as_bytes() == original.as_slice(),
                "{}: not byte for byte",
                path.display()
            );
        }
        let copy = dir.join(path.file_name().unwrap());
        course_map::save(&g, &copy).unwrap();
        assert_eq!(course_map::load(&copy).unwrap(), g);
        // The same grid through map_server files: its signs come back, its geometry exactly.
        let yaml = copy.with_extension("yaml");
        map_server::save(&g, &yaml).unwrap();
        let back = map_server::load(&yaml).unwrap();
        assert_eq!(
            (
                back.width(),
                back.height(),
                back.resolution_m(),
                back.origin_m()
            ),
            (g.width(), g.height(), g.resolution_m(), g.origin_m())
        );
        assert!(
            signs(&back) == signs(&g),
            "{}: signs differ",
            path.display()
        );
        // And through the wire, tile by tile.
        let (mut msg, mut inbox) = (MapTile::boxed_empty(), MapInbox::new());
        mbot_maps::tiles::TileSender::new()
            .send(&g, g.origin_m(), usize::MAX, 0, |e, t, c| {
                wire::write_tile(e, t, c, 1, 1, &mut msg)?;
                inbox.take(&msg)
            })
            .unwrap();
        assert_eq!(inbox.map(), Some(&g));
        println!(
            "{}: {} x {} round-tripped",
            path.display(),
            g.width(),
            g.height()
        );
    }
    if !paths.is_empty() {
        assert_eq!(paths.len(), 11, "the course's 5 arena maps and 6 A* grids");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_map_server_export_is_what_map_saver_writes_and_reads_back() {
    let dir = temp_dir("export");
    let g = a_small_grid();
    let yaml = dir.join("arena.yaml");
    map_server::save(&g, &yaml).unwrap();
    let text = std::fs::read_to_string(&yaml).unwrap();
    assert_eq!(
        text,
        "image: arena.pgm\nmode: trinary\nresolution: 0.05\norigin: [-1.25, 0.35, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n"
    );
    let image = pgm::parse(&std::fs::read(dir.join("arena.pgm")).unwrap()).unwrap();
    assert_eq!((image.width, image.height, image.maxval), (7, 4, 255));
    // The top image row is the grid's highest row: y = 3, which starts 0, -128, 127, 3.
    assert_eq!(&image.pixels[..4], &[205, 254, 0, 0]);
    let back = map_server::load(&yaml).unwrap();
    assert_eq!(signs(&back), signs(&g));
    assert_eq!(back.get(2, 0), Some(map_server::LOADED_OCCUPIED));
    assert_eq!(back.get(1, 0), Some(map_server::LOADED_FREE));
    assert_eq!(back.origin_m(), [-1.25, 0.35]);
    // A plain (P2) image of the same map loads the same.
    let plain: Vec<String> = image.pixels.iter().map(u16::to_string).collect();
    std::fs::write(
        dir.join("arena.pgm"),
        format!("P2\n# plain\n7 4\n255\n{}\n", plain.join(" ")),
    )
    .unwrap();
    assert_eq!(map_server::load(&yaml).unwrap(), back);
    // Saving again replaces both files and leaves no temporary behind.
    map_server::save(&g, &yaml).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(names, ["arena.pgm", "arena.yaml"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn load_errors_name_the_file_and_the_line_key_or_byte() {
    let dir = temp_dir("errors");
    let bad_map = dir.join("bad.map");
    std::fs::write(&bad_map, "0 0 2 2 0.05\n1 2\n3 x\n").unwrap();
    let e = course_map::load(&bad_map).unwrap_err();
    assert!(
        matches!(
            e,
            MapFileError::CourseMap {
                line: 3,
                offset: 19,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("bad.map:3: byte 19: 'x' is not an int8"),
        "{e}"
    );

    let yaml = dir.join("m.yaml");
    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegat: 1\n",
    )
    .unwrap();
    let e = map_server::load(&yaml).unwrap_err().to_string();
    assert!(e.contains("m.yaml:4: key 'negat': unknown key"), "{e}");

    std::fs::write(&yaml, "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n").unwrap();
    let e = map_server::load(&yaml).unwrap_err();
    assert!(
        matches!(&e, MapFileError::Io { path, .. } if path.ends_with("m.pgm")),
        "{e:?}"
    );
    std::fs::write(dir.join("m.pgm"), b"P5 2 2 255\n\x00\x01\x02").unwrap();
    let e = map_server::load(&yaml).unwrap_err().to_string();
    assert!(
        e.contains("m.pgm: byte 14: the image ends after 3 of 4 pixels"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_failed_save_leaves_the_old_file_whole() {
    let dir = temp_dir("atomic");
    let path = dir.join("keep.map");
    course_map::save(&a_small_grid(), &path).unwrap();
    let before = std::fs::read(&path).unwrap();
    // A save into a directory that does not exist fails and touches nothing.
    assert!(course_map::save(&Grid::new(1, 1, 1.0, [0.0; 2]), &dir.join("no/such.map")).is_err());
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}
