//! After construction, the particle filter's steps and a same-size likelihood field
//! recompute allocate nothing (a counting global allocator, as the workspace's
//! tests/no_alloc.rs).

use mbot_actors::localization::{FilterConfig, LikelihoodField, ParticleFilter};
use mbot_maps::Grid;
use mbot_runtime::msg::{LidarScan, Particle, Particles, MAX_PARTICLES};
use mbot_testkit::{count_allocations, CountingAlloc};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Every allocation `f` makes, whatever its size.
fn counted(f: impl FnOnce()) -> u64 {
    let ((), counts) = count_allocations(f);
    counts.other + counts.loan_sized
}

#[test]
fn filter_steps_allocate_nothing_after_construction() {
    let mut grid = Grid::new(120, 120, 0.05, [-3.0, -3.0]);
    for i in 10..110 {
        for (x, y) in [(i, 10), (i, 109), (10, i), (109, i), (i, 60)] {
            grid.set(x, y, 100);
        }
    }
    let config = FilterConfig {
        particles: 2000,
        max_particles: Some(4000),
        ..FilterConfig::default()
    };
    let mut field = LikelihoodField::from_grid(&config.sensor, &grid).unwrap();
    let mut pf = ParticleFilter::new(config, 3).unwrap();
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 360;
    for i in 0..360 {
        scan.range_m[i] = 1.0 + 0.5 * ((i as f32) * 0.1).sin();
        scan.angle_rad[i] = (i as f32).to_radians();
    }
    let mut out = Box::new(Particles {
        stamp_ns: 0,
        particle_count: 0,
        filter_count: 0,
        particles: [Particle::default(); MAX_PARTICLES],
    });
    // The counter itself sees allocations.
    assert_eq!(
        counted(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8)))),
        1
    );
    let mut resampled = 0;
    let allocs = counted(|| {
        pf.init_at([0.0, -1.0, 0.3], [0.3, 0.3, 0.2]);
        for i in 0..60 {
            let x = i as f64 * 0.02;
            pf.predict([x, 0.0, 0.0], [x + 0.02, 0.0, 0.01]);
            let report = pf.update(&scan, &field);
            assert_eq!(report.beams_used, 360);
            resampled += usize::from(pf.resample_if_needed());
            std::hint::black_box(pf.estimate());
            pf.write_particles(i, &mut out);
            if i == 30 {
                pf.set_particle_count(4000).unwrap();
            }
            if i == 40 {
                grid.set(20, 20, 100);
                field.update_from(&grid);
            }
        }
    });
    assert!(resampled > 5, "{resampled}");
    assert_eq!(out.particle_count, 4000);
    assert_eq!(allocs, 0, "heap allocations in the filter's steps");
}
