//! `Mapper::integrate` allocates nothing after construction: counted by a global allocator
//! over scans that repeat their beam angles, change them, turn, drive, leave the grid and
//! carry bad and max-range beams; and the map's tiles are sent and put together again in
//! place once the map's extent is known.

use mbot_actors::mapping::{wire, Mapper, MapperConfig, TimedPose};
use mbot_maps::tiles::{TileAssembler, TileSender};
use mbot_runtime::msg::{LidarScan, MapTile, MAX_SCAN_BEAMS};
use mbot_testkit::{count_allocations, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn scan(beams: usize, angle_step: f32, phase: f32) -> Box<LidarScan> {
    let mut s = LidarScan::boxed_empty();
    s.beam_count = beams as u32;
    s.stamp_ns = 1_000_000;
    for i in 0..beams {
        s.angle_rad[i] = phase + i as f32 * angle_step;
        s.time_offset_ns[i] = (i * 500_000) as u32;
        s.range_m[i] = match i % 9 {
            0 => 0.0,
            1 => f32::NAN,
            2 => 20.0,
            3 => 0.05,
            _ => 0.5 + (i % 50) as f32 * 0.11,
        };
    }
    s
}

#[test]
fn integrating_scans_allocates_nothing_after_construction() {
    let mut mapper = Mapper::new(MapperConfig::default()).unwrap();
    let mut grid = mapper.new_grid();
    let scans = [
        scan(360, 0.01745, 0.0),
        scan(360, 0.01745, 0.0),
        scan(208, 0.0302, 0.1),
        scan(MAX_SCAN_BEAMS, 0.003, 0.0),
    ];
    let poses = [
        (
            TimedPose::new(0, 0.0, 0.0, 0.0),
            TimedPose::new(0, 0.0, 0.0, 0.0),
        ),
        (
            TimedPose::new(0, 0.1, 0.2, 3.0),
            TimedPose::new(200_000_000, 0.3, 0.1, -3.0),
        ),
        (
            TimedPose::new(0, -4.9, 4.9, 1.0),
            TimedPose::new(200_000_000, -6.0, 6.0, 1.0),
        ),
        (
            TimedPose::new(0, 40.0, 0.0, 0.0),
            TimedPose::new(1, 40.0, 0.0, 0.0),
        ),
        (
            TimedPose::new(0, f64::NAN, 0.0, 0.0),
            TimedPose::new(1, 0.0, 0.0, 0.0),
        ),
    ];
    let mut msg = MapTile::boxed_empty();
    let (mut sender, mut assembler) = (TileSender::new(), TileAssembler::new());
    let anchor = grid.origin_m();
    let mut round_trip = |grid: &mbot_maps::Grid, round: u32| {
        sender
            .send(grid, anchor, usize::MAX, 4, |e, t, c| {
                wire::write_tile(e, t, c, u64::from(round), round, &mut msg)?;
                let (extent, tile) = wire::read_tile(&msg)?;
                assembler.apply(extent, tile, &msg.cells)?;
                Ok::<(), wire::WireError>(())
            })
            .unwrap();
    };
    // The first round learns the map's extent (and allocates for it).
    round_trip(&grid, 0);
    let mut hits = 0;
    let (_, counts) = count_allocations(|| {
        for round in 0..20 {
            for (i, s) in scans.iter().enumerate() {
                let (before, after) = poses[(round + i) % poses.len()];
                hits += mapper.integrate(&mut grid, s, before, after).hits;
            }
            round_trip(&grid, round as u32 + 1);
        }
    });
    assert_eq!(
        assembler.grid(),
        Some(&grid),
        "the tiles carried the whole map"
    );
    assert!(hits > 10_000, "only {hits} hits: the scans did little");
    assert_eq!(
        counts.other + counts.loan_sized,
        0,
        "{counts:?} while integrating"
    );
}
