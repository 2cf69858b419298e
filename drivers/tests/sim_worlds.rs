//! Worlds: the files in `configs/worlds/` are what the generator makes (rewrite them with
//! `MBOT_WRITE_WORLDS=1 cargo test -p mbot-drivers --test sim_worlds`), they load as the
//! built-in worlds, ray casts in the arena measure its walls, bad YAML / PGM / `.map` files
//! are refused saying where, and the course's `.map` grids in `$MBOT_DATA` load with their
//! declared size.

use mbot_drivers::sim::builtin::{self, WORLD_FILES};
use mbot_drivers::sim::{World, WorldError};
use mbot_maps::{course_map, MapFileError};
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

fn worlds_dir() -> PathBuf {
    root().join("configs/worlds")
}

#[test]
fn committed_world_files_are_what_the_generator_makes() {
    let dir = worlds_dir();
    let write = std::env::var_os("MBOT_WRITE_WORLDS").is_some();
    if write {
        std::fs::create_dir_all(&dir).unwrap();
    }
    for name in WORLD_FILES {
        let (yaml, image) = builtin::files(name).unwrap();
        let (yaml_path, pgm_path) = (
            dir.join(format!("{name}.yaml")),
            dir.join(format!("{name}.pgm")),
        );
        if write {
            std::fs::write(&yaml_path, &yaml).unwrap();
            std::fs::write(&pgm_path, &image).unwrap();
        }
        let on_disk = std::fs::read_to_string(&yaml_path).unwrap();
        assert!(
            on_disk == yaml,
            "{} differs from the generator",
            yaml_path.display()
        );
        let on_disk = std::fs::read_to_string(&pgm_path).unwrap();
        assert!(
            on_disk == image,
            "{} differs from the generator",
            pgm_path.display()
        );
        assert!(image.len() < 300_000, "{name}.pgm is {} bytes", image.len());
    }
}

#[test]
fn world_files_load_as_the_builtin_worlds() {
    for name in WORLD_FILES {
        let path = worlds_dir().join(format!("{name}.yaml"));
        let loaded = World::load(path.to_str().unwrap()).unwrap();
        assert_eq!(loaded, World::builtin(name).unwrap(), "{name}");
        assert!(loaded.occupied_count() > 1000, "{name}");
    }
}

#[test]
fn rays_from_the_arena_centre_reach_the_inner_wall_faces() {
    let w = World::builtin("arena").unwrap();
    assert_eq!((w.width(), w.height(), w.resolution_m()), (220, 220, 0.05));
    // The outer wall faces are 5 m from the centre and the walls 0.1 m thick: 4.9 m.
    for k in 0..4 {
        let a = f64::from(k) * core::f64::consts::FRAC_PI_2;
        let r = w.cast_ray(0.0, 0.0, a, 12.0).unwrap();
        assert!((r - 4.9).abs() < 1e-9, "angle {a}: {r}");
    }
    // To the corner: 4.9 * sqrt(2), within a cell.
    let r = w
        .cast_ray(0.0, 0.0, core::f64::consts::FRAC_PI_4, 12.0)
        .unwrap();
    assert!((r - 4.9 * 2f64.sqrt()).abs() < 0.05 * 2f64.sqrt(), "{r}");
    // Off-centre and oblique: x = 4.9 is reached after (4.9 - 1) / cos(0.3).
    let r = w.cast_ray(1.0, -0.5, 0.3, 12.0).unwrap();
    assert!((r - 3.9 / 0.3f64.cos()).abs() < 1e-9, "{r}");
    assert_eq!(w.cast_ray(0.0, 0.0, 0.0, 4.0), None, "beyond max range");
    // The obstacles world has something nearer in most directions.
    let o = World::builtin("obstacles").unwrap();
    let nearer = (0..360)
        .filter(|&i| {
            let a = f64::from(i).to_radians();
            o.cast_ray(0.0, 0.0, a, 12.0).unwrap() < w.cast_ray(0.0, 0.0, a, 12.0).unwrap() - 1e-6
        })
        .count();
    assert!(nearer > 60, "{nearer} beams see an obstacle");
}

fn scratch(tag: &str) -> PathBuf {
    mbot_testkit::temp_dir(&format!("sim-worlds-{tag}"))
}

#[test]
fn bad_yaml_names_file_line_and_key() {
    let dir = scratch("yaml");
    std::fs::write(dir.join("m.pgm"), "P2 2 2 255 0 254 254 0\n").unwrap();
    let yaml = dir.join("m.yaml");
    std::fs::write(&yaml, "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n").unwrap();
    let ok = World::load(yaml.to_str().unwrap()).unwrap();
    assert_eq!((ok.width(), ok.occupied_count()), (2, 2));

    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.05\n# fine so far\norigin: [0, zero, 0]\n",
    )
    .unwrap();
    let e = World::load(yaml.to_str().unwrap()).unwrap_err();
    let WorldError::Map(MapFileError::Yaml { line, key, .. }) = &e else {
        panic!("{e}")
    };
    assert_eq!((*line, key.as_deref()), (Some(4), Some("origin")));
    let shown = e.to_string();
    assert!(shown.contains("m.yaml:4: key 'origin'"), "{shown}");

    std::fs::write(
        &yaml,
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\nnegte: 1\n",
    )
    .unwrap();
    let e = World::load(yaml.to_str().unwrap()).unwrap_err();
    assert!(e.to_string().contains(":4: key 'negte'"), "{e}");

    // A bad image names the image file and the byte.
    std::fs::write(&yaml, "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n").unwrap();
    std::fs::write(dir.join("m.pgm"), "P2 2 2 255 0 254 254").unwrap();
    let e = World::load(yaml.to_str().unwrap()).unwrap_err();
    let WorldError::Map(MapFileError::Pgm { path, offset, .. }) = &e else {
        panic!("{e}")
    };
    assert!(path.ends_with("m.pgm"));
    assert_eq!(*offset, 20, "{e}");
    std::fs::remove_file(dir.join("m.pgm")).unwrap();
    let e = World::load(yaml.to_str().unwrap()).unwrap_err();
    assert!(matches!(e, WorldError::Map(MapFileError::Io { .. })), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_map_files_name_line_and_byte() {
    let dir = scratch("map");
    let path = dir.join("bad.map");
    std::fs::write(&path, "-1 -1 2 2 0.5\n0 0\n0 12x\n").unwrap();
    let e = World::load(path.to_str().unwrap()).unwrap_err();
    let WorldError::Map(MapFileError::CourseMap { line, offset, .. }) = &e else {
        panic!("{e}")
    };
    assert_eq!((*line, *offset), (3, 20));
    assert!(e.to_string().contains("bad.map:3: byte 20"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
    let e = World::load("nowhere").unwrap_err();
    assert!(
        e.to_string()
            .contains("built in: arena, obstacles, maze, warehouse, empty"),
        "{e}"
    );
}

fn data_dir() -> PathBuf {
    mbot_testkit::data_dir()
}

#[test]
fn the_course_maps_load_with_their_declared_size() {
    let data = data_dir();
    let mut loaded = 0;
    for sub in ["astar", "lcm/maps"] {
        let entries = std::fs::read_dir(data.join(sub)).unwrap();
        let mut paths: Vec<_> = entries
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "map"))
            .collect();
        paths.sort();
        for path in paths {
            let text = std::fs::read_to_string(&path).unwrap();
            let header: Vec<f64> = text
                .lines()
                .next()
                .unwrap()
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            let grid = course_map::parse(text.as_bytes()).unwrap();
            assert_eq!(
                (grid.width(), grid.height()),
                (header[2] as usize, header[3] as usize),
                "{}",
                path.display()
            );
            assert_eq!(grid.cells().len(), grid.width() * grid.height());
            let world = World::load(path.to_str().unwrap()).unwrap();
            assert_eq!(
                (world.width(), world.height()),
                (grid.width(), grid.height())
            );
            assert_eq!(world.origin(), [header[0], header[1], 0.0]);
            assert_eq!(world.resolution_m(), header[4]);
            let occupied = grid.cells().iter().filter(|&&v| v > 0).count();
            assert_eq!(world.occupied_count(), occupied, "{}", path.display());
            loaded += 1;
        }
    }
    println!("loaded {loaded} course maps");
    // The A* "filled" grid is all walls, "empty" has none.
    if let Some(filled) = load_data(&data, "astar/filled.map") {
        assert_eq!(filled.occupied_count(), filled.width() * filled.height());
        assert_eq!(filled.cast_ray(0.0, 0.0, 0.0, 5.0), Some(0.0));
    }
    if let Some(empty) = load_data(&data, "astar/empty.map") {
        assert_eq!(empty.occupied_count(), 0);
        assert_eq!(empty.cast_ray(0.0, 0.0, 0.0, 5.0), None);
    }
}

fn load_data(data: &Path, name: &str) -> Option<World> {
    let path = data.join(name);
    path.is_file()
        .then(|| World::load(path.to_str().unwrap()).unwrap())
}

#[test]
fn a_simulator_scans_a_course_map() {
    use mbot_drivers::sim::{SimConfig, SimRobot};
    use mbot_drivers::{Lidar, SimControl};
    let path = mbot_testkit::data_file("lcm/maps/convex_10mx10m_5cm.map");
    let grid = course_map::parse(&std::fs::read(&path).unwrap()).unwrap();
    // Start at the centroid of the free (mapped, log-odds < 0) cells.
    let free: Vec<(usize, usize)> = (0..grid.height())
        .flat_map(|y| (0..grid.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| grid.cells()[y * grid.width() + x] < 0)
        .collect();
    let n = free.len() as f64;
    let cx = free.iter().map(|p| p.0 as f64 + 0.5).sum::<f64>() / n;
    let cy = free.iter().map(|p| p.1 as f64 + 0.5).sum::<f64>() / n;
    let (x, y) = (
        grid.origin_m()[0] + cx * grid.resolution_m(),
        grid.origin_m()[1] + cy * grid.resolution_m(),
    );
    let config = SimConfig {
        world: path.to_str().unwrap().to_string(),
        start_pose: [x, y, 0.0],
        ..SimConfig::default()
    };
    let robot = mbot_runtime::RobotConfig::with_name("course-map");
    let mut sim = SimRobot::new(&robot, config, 5).unwrap();
    sim.advance_to(0).unwrap();
    sim.advance_to(200_000_000).unwrap();
    let mut scan = Box::new(unsafe { std::mem::zeroed::<mbot_runtime::msg::LidarScan>() });
    assert!(sim.read_scan(&mut scan).unwrap());
    let valid = scan.beams().filter(|b| b.0 > 0.0).count();
    // The enclosure is about 3.3 m across and open in a few places.
    assert!(
        valid > 250,
        "{valid} of 360 beams returned from ({x:.2}, {y:.2})"
    );
    assert!(
        scan.beams().all(|b| b.0 < 3.5),
        "every return is inside the enclosure"
    );
}
