//! After the first plan on a map, planning allocates nothing: not for A*, the path, its
//! simplification, Dijkstra over the map, nor a new map of the same size.

use mbot_actors::planning::{Planner, PlannerConfig};
use mbot_maps::Grid;
use mbot_testkit::{count_allocations, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn counted(f: impl FnOnce()) -> u64 {
    let ((), counts) = count_allocations(f);
    counts.other + counts.loan_sized
}

/// A 6 m square room of 5 cm cells with a wall across it and a door near one end.
fn room(door_at: i64) -> Grid {
    let mut g = Grid::new(120, 120, 0.05, [-3.0, -3.0]);
    g.cells_mut().fill(-40);
    for i in 0..120 {
        for (x, y) in [(i, 0), (i, 119), (0, i), (119, i)] {
            g.set(x, y, 100);
        }
        if !(door_at..door_at + 12).contains(&i) {
            g.set(i, 60, 100);
        }
    }
    g
}

#[test]
fn planning_allocates_nothing_after_the_first_plan() {
    let mut planner = Planner::new(PlannerConfig::default()).unwrap();
    planner.set_map(&room(10));
    let (start, goal) = ([-2.0, -2.0], [2.0, 2.0]);
    assert!(planner.plan(start, goal).unwrap().len() > 2);
    assert_eq!(
        counted(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8)))),
        1,
        "the counter sees allocations"
    );
    let moved_door = room(90);
    let mut lengths = 0;
    let allocs = counted(|| {
        for i in 0..20 {
            let x = -2.5 + 0.25 * i as f64;
            lengths += planner.plan([x, -2.0], [-x, 2.5]).map_or(0, <[_]>::len);
            lengths += planner.plan(goal, [x, -2.5]).map_or(0, <[_]>::len);
            assert!(planner.plan(start, [0.0, 0.0]).is_err(), "in the wall");
            assert!(planner.plan(start, [50.0, 0.0]).is_err(), "off the map");
            std::hint::black_box(planner.costs_from([x, 2.0]).unwrap());
            std::hint::black_box(planner.segment_is_clear(start, [x, 2.0]));
        }
        // Another map of the same size: the door moved.
        planner.set_map(&moved_door);
        lengths += planner.plan(start, goal).unwrap().len();
    });
    assert!(lengths > 80, "{lengths}");
    assert_eq!(allocs, 0, "heap allocations while planning");
}
