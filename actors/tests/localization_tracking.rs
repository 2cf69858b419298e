//! The filter on a synthetic room: scans are ray cast here from the true pose (exact grid
//! traversal), odometry is the true motion with scale errors, drift and noise.

mod common;

use common::{ray, scan};
use mbot_actors::localization::{
    Beams, FilterConfig, LikelihoodField, ParticleFilter, Rng, SensorConfig, SensorModel,
};
use mbot_maps::Grid;
use mbot_runtime::geometry::wrap_angle;
use mbot_runtime::msg::LidarScan;

/// An 8 m x 6 m walled room with four boxes, on a 200 x 200 grid of 5 cm centred on (0, 0).
fn room() -> Grid {
    let mut g = Grid::new(200, 200, 0.05, [-5.0, -5.0]);
    let mut fill = |x0: f64, y0: f64, x1: f64, y1: f64| {
        let ((ax, ay), (bx, by)) = (g.cell_of(x0, y0), g.cell_of(x1 - 1e-9, y1 - 1e-9));
        for cy in ay..=by {
            for cx in ax..=bx {
                g.set(cx, cy, 100);
            }
        }
    };
    fill(-4.0, -3.0, 4.0, -2.9);
    fill(-4.0, 2.9, 4.0, 3.0);
    fill(-4.0, -3.0, -3.9, 3.0);
    fill(3.9, -3.0, 4.0, 3.0);
    fill(-0.6, -0.3, 0.9, 0.4);
    fill(3.0, 1.9, 3.5, 2.5);
    fill(-3.6, 0.2, -3.2, 1.0);
    fill(1.5, -2.9, 1.8, -2.3);
    g
}

#[test]
fn the_scan_is_likelier_at_the_true_pose_than_off_it() {
    let g = room();
    let mut rng = Rng::new(1);
    for model in [SensorModel::LikelihoodField, SensorModel::EndPoint] {
        let config = SensorConfig {
            model,
            ..SensorConfig::default()
        };
        let field = LikelihoodField::from_grid(&config, &g).unwrap();
        for truth in [[-2.5, -1.5, 0.0], [2.2, 1.0, 2.0], [0.0, -1.8, -2.5]] {
            let mut beams = Beams::new();
            assert!(beams.load(&scan(&g, truth, &mut rng), &config) > 300);
            let at = |d: [f64; 3]| {
                let p = [truth[0] + d[0], truth[1] + d[1], truth[2] + d[2]];
                field.scan_log_likelihood(&p, &beams)
            };
            let best = at([0.0; 3]);
            for d in [
                [0.2, 0.0, 0.0],
                [-0.2, 0.0, 0.0],
                [0.0, 0.2, 0.0],
                [0.0, -0.2, 0.0],
                [0.0, 0.0, 0.1],
                [0.0, 0.0, -0.1],
            ] {
                let off = at(d);
                assert!(
                    best > off + 10.0,
                    "{model:?} at {truth:?}: {best} vs {off} at {d:?}"
                );
            }
        }
    }
}

/// A scan taken while turning at `rate` rad/s and driving at `v` m/s: beam i is cast from the
/// pose the robot had `i` / 360 of `span_s` after the first beam.
fn moving_scan(g: &Grid, start: [f64; 3], v: f64, rate: f64, span_s: f64) -> Box<LidarScan> {
    let mut scan = LidarScan::boxed_empty();
    scan.beam_count = 360;
    for i in 0..360 {
        let t = span_s * i as f64 / 360.0;
        let th = start[2] + rate * t;
        // Exact arc when turning, a line otherwise.
        let (x, y) = if rate.abs() > 1e-9 {
            let r = v / rate;
            (
                start[0] + r * (th.sin() - start[2].sin()),
                start[1] - r * (th.cos() - start[2].cos()),
            )
        } else {
            (
                start[0] + v * t * start[2].cos(),
                start[1] + v * t * start[2].sin(),
            )
        };
        let a = wrap_angle((i as f64).to_radians());
        scan.range_m[i] = ray(g, x, y, th + a, 12.0).unwrap_or(0.0) as f32;
        scan.angle_rad[i] = a as f32;
        scan.time_offset_ns[i] = (t * 1e9) as u32;
    }
    scan
}

#[test]
fn a_scan_taken_while_turning_scores_best_at_its_first_beam_pose_once_compensated() {
    let g = room();
    let config = SensorConfig::default();
    let field = LikelihoodField::from_grid(&config, &g).unwrap();
    let (start, rate, span_s) = ([-2.0, -1.0, 0.3], 1.6, 0.125);
    let scan = moving_scan(&g, start, 0.0, rate, span_s);
    let best_heading = |beams: &Beams| {
        (-100..=100)
            .map(|k| start[2] + f64::from(k) * 0.002)
            .max_by(|a, b| {
                let score = |th: f64| field.scan_log_likelihood(&[start[0], start[1], th], beams);
                score(*a).total_cmp(&score(*b))
            })
            .unwrap()
    };
    let (mut smeared, mut compensated) = (Beams::new(), Beams::new());
    smeared.load(&scan, &config);
    // The odometry's change over the scan, in the first beam's frame.
    compensated.load_moving(&scan, &config, [0.0, 0.0, rate * span_s * 359.0 / 360.0]);
    let (plain, moving) = (best_heading(&smeared), best_heading(&compensated));
    // Uncompensated, the best heading is the scan's middle one: ~0.1 rad ahead.
    assert!(
        (plain - start[2] - rate * span_s / 2.0).abs() < 0.03,
        "{plain}"
    );
    assert!((moving - start[2]).abs() < 0.005, "{moving}");
}

#[test]
fn a_scan_taken_while_driving_is_compensated_along_the_heading() {
    let g = room();
    let config = SensorConfig::default();
    let field = LikelihoodField::from_grid(&config, &g).unwrap();
    let (start, v, span_s) = ([-2.0, -1.0, 0.0], 2.0, 0.2);
    let scan = moving_scan(&g, start, v, 0.0, span_s);
    let mut beams = Beams::new();
    beams.load_moving(&scan, &config, [v * span_s * 359.0 / 360.0, 0.0, 0.0]);
    let at = |dx: f64| field.scan_log_likelihood(&[start[0] + dx, start[1], start[2]], &beams);
    let best = (-40..=40)
        .map(|k| f64::from(k) * 0.01)
        .max_by(|a, b| at(*a).total_cmp(&at(*b)))
        .unwrap();
    assert!(best.abs() <= 0.03, "{best}");
}

/// A loop around the room's centre box with a reverse leg: (forward m, turn rad) per step.
fn drive() -> Vec<(f64, f64)> {
    let mut steps = Vec::new();
    let mut leg = |metres: f64, radians: f64| {
        let n = ((metres.abs() / 0.025).max(radians.abs() / 0.1)).ceil() as usize;
        steps.extend((0..n).map(|_| (metres / n as f64, radians / n as f64)));
    };
    for len in [5.0, 3.0, 5.0, 3.0] {
        leg(len, 0.0);
        leg(0.0, std::f64::consts::FRAC_PI_2);
        if len == 3.0 {
            leg(-0.5, 0.0); // backwards, then on
            leg(0.5, 0.0);
        }
    }
    leg(1.0, 0.6); // an arc
    steps
}

fn track(model: SensorModel, particles: usize, seed: u64) -> (f64, f64, f64) {
    let g = room();
    let mut config = FilterConfig {
        particles,
        ..FilterConfig::default()
    };
    config.sensor.model = model;
    let field = LikelihoodField::from_grid(&config.sensor, &g).unwrap();
    let mut pf = ParticleFilter::new(config, seed).unwrap();
    let mut rng = Rng::new(seed ^ 0xabc);
    let mut truth = [-2.5, -1.5, 0.0];
    let mut odo = [10.0, -3.0, 1.0]; // odometry starts in its own frame
    pf.init_at(truth, [0.02, 0.02, 0.02]);
    let (mut max_xy, mut max_theta, mut sq) = (0.0f64, 0.0f64, 0.0);
    let steps = drive();
    for &(ds, dtheta) in &steps {
        let mid = truth[2] + 0.5 * dtheta;
        truth = [
            truth[0] + ds * mid.cos(),
            truth[1] + ds * mid.sin(),
            wrap_angle(truth[2] + dtheta),
        ];
        // Odometry: 3 % long, turns 4 % short, a drift of 0.02 rad/s, and noise.
        let ds_odo = 1.03 * ds + 0.001 * rng.normal();
        let dt_odo = 0.96 * dtheta + 0.002 + 0.002 * rng.normal();
        let before = odo;
        let mid = odo[2] + 0.5 * dt_odo;
        odo = [
            odo[0] + ds_odo * mid.cos(),
            odo[1] + ds_odo * mid.sin(),
            wrap_angle(odo[2] + dt_odo),
        ];
        pf.predict(before, odo);
        let report = pf.update(&scan(&g, truth, &mut rng), &field);
        assert!(report.beams_used > 300, "{report:?}");
        pf.resample_if_needed();
        let est = pf.estimate();
        let exy = (est[0] - truth[0]).hypot(est[1] - truth[1]);
        max_xy = max_xy.max(exy);
        max_theta = max_theta.max(wrap_angle(est[2] - truth[2]).abs());
        sq += exy * exy;
    }
    (max_xy, max_theta, (sq / steps.len() as f64).sqrt())
}

#[test]
fn the_filter_follows_a_robot_around_the_room() {
    for seed in [1, 2] {
        let (max_xy, max_theta, rms) = track(SensorModel::LikelihoodField, 500, seed);
        println!(
            "likelihood field, seed {seed}: max {max_xy:.4} m, {max_theta:.4} rad, rms {rms:.4} m"
        );
        assert!(
            max_xy <= 0.05 && max_theta <= 0.05,
            "{max_xy} m, {max_theta} rad"
        );
    }
}

#[test]
fn end_point_scoring_also_tracks_but_less_tightly() {
    let (max_xy, max_theta, rms) = track(SensorModel::EndPoint, 500, 1);
    println!("end point: max {max_xy:.4} m, {max_theta:.4} rad, rms {rms:.4} m");
    assert!(
        max_xy <= 0.15 && max_theta <= 0.1,
        "{max_xy} m, {max_theta} rad"
    );
}
