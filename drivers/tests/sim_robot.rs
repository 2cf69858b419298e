//! The simulated robot, with numbers: the deadband, steady-state speeds against the inverse
//! motor model, slip under a hard start, collisions, gyro drift, bumps, scans from a known
//! pose and skewed scans while turning, and determinism.

use mbot_drivers::sim::{steady_speed, SimConfig, SimRobot};
use mbot_drivers::{Encoders, Hardware, Imu, Lidar, MotorPwm, SimControl};
use mbot_runtime::msg::LidarScan;
use mbot_runtime::RobotConfig;

const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

fn sim(settings: &str, seed: u64) -> SimRobot {
    let table: toml::Table = toml::from_str(settings).unwrap();
    let mut sim = SimRobot::open(&RobotConfig::with_name("sim-test"), &table, seed).unwrap();
    sim.advance_to(0).unwrap();
    sim
}

fn empty_scan() -> Box<LidarScan> {
    LidarScan::boxed_empty()
}

/// Range from (x, y) along `angle` to the inner faces of the arena's walls (+-4.9 m).
fn arena_range(x: f64, y: f64, angle: f64) -> f64 {
    let (s, c) = angle.sin_cos();
    let mut t = f64::INFINITY;
    if c > 0.0 {
        t = t.min((4.9 - x) / c);
    } else if c < 0.0 {
        t = t.min((-4.9 - x) / c);
    }
    if s > 0.0 {
        t = t.min((4.9 - y) / s);
    } else if s < 0.0 {
        t = t.min((-4.9 - y) / s);
    }
    t
}

const QUIET: &str = "lidar = { range_noise_m = 0.0, dropout_probability = 0.0 }\n\
                     gyro = { bias_radps = 0.0, noise_radps = 0.0 }\n";

#[test]
fn duty_inside_the_deadband_does_not_move_the_robot() {
    let mut r = sim("world = \"empty\"", 1);
    // The true motors' deadbands (Table I, third robot): left 0.03394, right 0.01308.
    r.set_duty(0.033, 0.013).unwrap();
    r.advance_to(3 * S).unwrap();
    assert_eq!(r.read_ticks().unwrap(), (0, 0));
    assert_eq!(r.pose(), [0.0, 0.0, 0.0]);
    r.set_duty(-0.033, -0.013).unwrap();
    r.advance_to(6 * S).unwrap();
    assert_eq!(r.read_ticks().unwrap(), (0, 0));
    // Just past the left deadband the left wheel turns: 0.0057 m/s, about 100 ticks in 3 s.
    r.set_duty(0.04, 0.0).unwrap();
    r.advance_to(9 * S).unwrap();
    let (l, rt) = r.read_ticks().unwrap();
    // (The right wheel is dragged a little while the left one starts the body turning.)
    assert!(l > 80 && rt.abs() <= 1, "ticks {l} {rt}");
}

#[test]
fn steady_speed_from_duty_is_the_inverse_of_the_motor_model() {
    let config = SimConfig::default();
    let (left, right) = (config.motors.left, config.motors.right);
    let mpt = RobotConfig::with_name("x").geometry.meters_per_tick();
    for (dl, dr) in [(0.5, 0.5), (0.3, 0.8), (-0.6, -0.4), (0.7, -0.7)] {
        // A robot built exactly to its config, so the encoders measure the motor model alone.
        let exact = "world = \"empty\"\nmismatch = { wheelbase_scale = 1.0, left_wheel_scale = 1.0, right_wheel_scale = 1.0 }";
        let mut r = sim(exact, 2);
        r.set_duty(dl, dr).unwrap();
        r.advance_to(2 * S).unwrap();
        let (l0, r0) = r.read_ticks().unwrap();
        r.advance_to(4 * S).unwrap();
        let (l1, r1) = r.read_ticks().unwrap();
        let measured = [(l1 - l0) as f64 * mpt / 2.0, (r1 - r0) as f64 * mpt / 2.0];
        let expected = [
            steady_speed(&left, f64::from(dl)),
            steady_speed(&right, f64::from(dr)),
        ];
        // (duty - intercept) / slope, e.g. (0.5 - 0.03394) / 1.06783 = 0.436455 m/s.
        for (m, e) in measured.iter().zip(expected) {
            assert!((m - e).abs() < mpt, "duty ({dl}, {dr}): {m} vs {e}");
        }
        let [ul, ur] = r.wheel_speeds_mps();
        assert!((ul - expected[0]).abs() < 1e-9 && (ur - expected[1]).abs() < 1e-9);
    }
    assert!((steady_speed(&left, 0.5) - 0.436_455).abs() < 1e-6);
}

#[test]
fn the_built_robot_differs_from_its_config_as_the_mismatch_says() {
    // Straight at equal duty on the empty floor: the left wheel, 0.15% larger, counts 0.15%
    // fewer ticks per metre than the config expects.
    let mut r = sim("world = \"empty\"\nmotors = { left = { slope_fwd = 1.0, intercept_fwd = 0.0, slope_rev = 1.0, intercept_rev = 0.0 }, right = { slope_fwd = 1.0, intercept_fwd = 0.0, slope_rev = 1.0, intercept_rev = 0.0 } }", 3);
    r.set_duty(0.4, 0.4).unwrap();
    r.advance_to(10 * S).unwrap();
    let mpt = RobotConfig::with_name("x").geometry.meters_per_tick();
    let (l, rt) = r.read_ticks().unwrap();
    let [gl, gr] = r.ground_travel_m();
    assert!(
        ((l as f64 * mpt) / gl - 1.0 / 1.0015).abs() < 1e-4,
        "{l} ticks for {gl} m"
    );
    assert!(
        ((rt as f64 * mpt) / gr - 1.0 / 0.9985).abs() < 1e-4,
        "{rt} ticks for {gr} m"
    );
}

#[test]
fn equal_duty_curves_toward_the_weaker_wheel() {
    // The true left motor has the larger deadband: at equal duty the left wheel is slower
    // ((0.4 - 0.03394) / 1.06783 = 0.343 m/s against 0.361), so the robot turns left.
    let mut r = sim("world = \"empty\"", 3);
    r.set_duty(0.4, 0.4).unwrap();
    r.advance_to(2 * S).unwrap();
    let [x, _, theta] = r.pose();
    assert!(x > 0.5, "x = {x}");
    assert!(
        theta > 0.0,
        "the faster right wheel turns it left: theta = {theta}"
    );
}

#[test]
fn a_hard_start_slips_so_the_encoders_overcount_the_ground() {
    let symmetric = "world = \"empty\"\n\
        [motors]\n\
        left = { slope_fwd = 1.0, intercept_fwd = 0.05, slope_rev = 1.0, intercept_rev = -0.05 }\n\
        right = { slope_fwd = 1.0, intercept_fwd = 0.05, slope_rev = 1.0, intercept_rev = -0.05 }\n";
    let mpt = RobotConfig::with_name("x").geometry.meters_per_tick();
    let encoder_m = |r: &mut SimRobot| {
        let (l, rt) = r.read_ticks().unwrap();
        (l + rt) as f64 / 2.0 * mpt
    };
    // Full duty from rest asks for (0.95 m/s) / 0.1 s = 9.5 m/s^2. On a slippery floor
    // (2 m/s^2 of traction) the wheels spin up ahead of the body: while they slip at about
    // 0.95 - 0.14 / 0.03 * 0.03 = 0.81 m/s the ground needs 0.4 s to catch up, so the
    // encoders count about 0.81 * 0.4 / 2 = 0.16 m more than the robot travelled.
    let mut slippery = sim(
        &format!("{symmetric}[physics]\ntraction_limit_mps2 = 2.0\n"),
        4,
    );
    slippery.set_duty(1.0, 1.0).unwrap();
    slippery.advance_to(100 * MS).unwrap();
    assert_eq!(slippery.slipping(), [true, true]);
    slippery.advance_to(2 * S).unwrap();
    assert_eq!(
        slippery.slipping(),
        [false, false],
        "grips again once up to speed"
    );
    let [gl, gr] = slippery.ground_travel_m();
    let ground_m = slippery.pose()[0];
    assert!((ground_m - (gl + gr) / 2.0).abs() < 1e-9);
    assert!(slippery.pose()[1].abs() < 1e-9, "straight");
    let slip_m = encoder_m(&mut slippery) - ground_m;
    assert!(
        (slip_m - 0.16).abs() < 0.03,
        "encoders overcount by {slip_m:.4} m (ground {ground_m:.4} m)"
    );
    // The default floor (8 m/s^2) still slips for a moment at full duty, by under a mm.
    let mut hard = sim(symmetric, 4);
    hard.set_duty(1.0, 1.0).unwrap();
    hard.advance_to(5 * MS).unwrap();
    assert_eq!(hard.slipping(), [true, true]);
    hard.advance_to(2 * S).unwrap();
    let slip_m = encoder_m(&mut hard) - hard.pose()[0];
    assert!(slip_m > 0.0 && slip_m < 0.002, "{slip_m}");
    // A gentle start does not slip: encoders and ground agree to a tick.
    let mut gentle = sim(symmetric, 4);
    gentle.set_duty(0.5, 0.5).unwrap();
    for t in 1..=1000 {
        gentle.advance_to(t * MS).unwrap();
        assert_eq!(gentle.slipping(), [false, false]);
    }
    let slip_m = encoder_m(&mut gentle) - gentle.pose()[0];
    assert!(slip_m.abs() < mpt, "{slip_m}");
}

#[test]
fn a_wall_stops_the_robot_at_contact_and_counts() {
    // Facing the +x wall (inner face 4.9 m) from 4 m: contact at 4.9 - 0.1 = 4.8 m.
    let mut r = sim("start_pose = [4.0, 0.0, 0.0]", 5);
    r.set_duty(0.5, 0.5).unwrap();
    r.advance_to(6 * S).unwrap();
    let [x, _, _] = r.pose();
    assert!(r.in_collision());
    assert_eq!(r.collisions(), 1);
    assert!(r.world().cast_ray(x, r.pose()[1], 0.0, 1.0).unwrap() >= 0.1 - 1e-9);
    // It pressed on for seconds and stayed at the wall.
    assert!(x <= 4.8 + 1e-9 && x > 4.8 - 1e-3, "x = {x}");
    assert_eq!(r.body_velocity().0, 0.0);
    // Backing off clears the contact; driving in again counts a second collision.
    r.set_duty(-0.5, -0.5).unwrap();
    r.advance_to(7 * S).unwrap();
    assert!(!r.in_collision());
    assert!(r.pose()[0] < 4.6);
    r.set_duty(0.5, 0.5).unwrap();
    r.advance_to(10 * S).unwrap();
    assert!(r.in_collision());
    assert_eq!(r.collisions(), 2);
    assert!(r.pose()[0] <= 4.8 + 1e-9);
}

#[test]
fn a_fast_robot_never_passes_through_a_thin_wall() {
    // The obstacles world's thin wall: y in [3.5, 3.6] for x in [-1, 1].
    let mut r = sim(
        "world = \"obstacles\"\nstart_pose = [0.0, 2.5, 1.5707963267948966]",
        6,
    );
    r.set_duty(1.0, 1.0).unwrap();
    r.advance_to(5 * S).unwrap();
    let [_, y, _] = r.pose();
    assert!(y <= 3.4 + 1e-6 && y > 3.3, "y = {y}");
    assert_eq!(r.collisions(), 1);
}

#[test]
fn gyro_bias_shows_as_drift_of_the_imu_yaw() {
    let mut r = sim(
        "world = \"empty\"\ngyro = { bias_radps = 0.01, noise_radps = 0.0 }",
        7,
    );
    r.advance_to(10 * S).unwrap();
    let imu = r.read_imu().unwrap();
    assert!(
        (f64::from(imu.yaw_rad) - 0.1).abs() < 1e-4,
        "yaw {}",
        imu.yaw_rad
    );
    assert!((f64::from(imu.gyro_radps[2]) - 0.01).abs() < 1e-6);
    assert_eq!(r.pose()[2], 0.0, "the robot did not turn");
    // With noise the mean is still the bias.
    let mut r = sim(
        "world = \"empty\"\ngyro = { bias_radps = 0.01, noise_radps = 0.05 }",
        7,
    );
    let mut sum = 0.0;
    for t in 1..=2000 {
        r.advance_to(t * MS).unwrap();
        sum += f64::from(r.read_imu().unwrap().gyro_radps[2]);
    }
    let mean = sum / 2000.0;
    assert!((mean - 0.01).abs() < 0.005, "mean {mean}");
}

#[test]
fn bumps_kick_the_heading_but_not_the_encoders() {
    let mut r = sim(
        &format!("world = \"empty\"\n{QUIET}bumps = {{ times_s = [1.0], kick_rad = 0.1 }}"),
        8,
    );
    r.set_duty(0.3, 0.3).unwrap();
    r.advance_to(S).unwrap();
    let before = r.pose()[2];
    let yaw_before = r.read_imu().unwrap().yaw_rad;
    let ticks_before = r.read_ticks().unwrap();
    r.advance_to(S + 100 * MS).unwrap();
    assert_eq!(r.bumps(), 1);
    let kick = r.pose()[2] - before;
    let (l, rt) = r.read_ticks().unwrap();
    let encoder_turn = ((rt - ticks_before.1) - (l - ticks_before.0)) as f64
        * RobotConfig::with_name("x").geometry.meters_per_tick()
        / 0.1584;
    // The heading jumped by 0.1 rad more than the wheels turned it (the mismatched motors
    // curve it slowly), to a tick of encoder resolution.
    let unseen = kick - encoder_turn;
    assert!(
        (unseen.abs() - 0.1).abs() < 0.003,
        "kick {kick}, encoders {encoder_turn}"
    );
    let gyro_turn = f64::from(r.read_imu().unwrap().yaw_rad - yaw_before);
    assert!(
        (gyro_turn - kick).abs() < 1e-4,
        "gyro {gyro_turn} vs {kick}"
    );
}

#[test]
fn a_scan_from_a_known_pose_matches_the_geometry() {
    let (x, y, theta) = (1.0, -0.5, 0.3);
    let mut r = sim(&format!("start_pose = [{x}, {y}, {theta}]\n{QUIET}"), 9);
    let mut scan = empty_scan();
    assert!(!r.read_scan(&mut scan).unwrap(), "no revolution yet");
    r.advance_to(124 * MS).unwrap();
    assert!(!r.read_scan(&mut scan).unwrap());
    r.advance_to(125 * MS).unwrap();
    assert!(
        r.read_scan(&mut scan).unwrap(),
        "8 Hz: a revolution every 125 ms"
    );
    assert!(!r.read_scan(&mut scan).unwrap(), "once");
    assert_eq!(scan.beam_count, 360);
    assert_eq!(scan.stamp_ns, 0, "the first beam's time");
    for (i, (range, angle, offset)) in scan.beams().enumerate() {
        assert!((f64::from(angle) - (i as f64).to_radians()).abs() < 1e-6);
        assert_eq!(u64::from(offset), i as u64 * 125 * MS / 360);
        let expected = arena_range(x, y, theta + f64::from(angle));
        assert!(
            (f64::from(range) - expected).abs() < 1e-5,
            "beam {i}: {range} vs {expected}"
        );
        assert_eq!(scan.intensity[i], 1.0);
    }
    // The next scan starts 125 ms later.
    r.advance_to(250 * MS).unwrap();
    assert!(r.read_scan(&mut scan).unwrap());
    assert_eq!(scan.stamp_ns, 125 * MS);
}

#[test]
fn noise_dropouts_and_max_range_shape_the_ranges() {
    let mut r = sim(
        "start_pose = [1.0, -0.5, 0.3]\nlidar = { range_noise_m = 0.02, dropout_probability = 0.1, max_range_m = 5.0 }",
        10,
    );
    r.advance_to(S).unwrap();
    let mut scan = empty_scan();
    assert!(r.read_scan(&mut scan).unwrap());
    let (mut zero, mut far, mut sq, mut n) = (0, 0, 0.0, 0);
    for (range, angle, _) in scan.beams() {
        let expected = arena_range(1.0, -0.5, 0.3 + f64::from(angle));
        if expected > 5.0 {
            far += 1;
            assert_eq!(range, 0.0, "nothing within max range");
        } else if range == 0.0 {
            zero += 1;
        } else {
            sq += (f64::from(range) - expected).powi(2);
            n += 1;
        }
    }
    let rms = (sq / f64::from(n)).sqrt();
    assert!(far > 0);
    assert!((rms - 0.02).abs() < 0.005, "rms {rms}");
    let rate = f64::from(zero) / f64::from(zero + n);
    assert!((rate - 0.1).abs() < 0.06, "dropout rate {rate}");
}

#[test]
fn a_turning_robot_takes_a_skewed_scan() {
    // Turning in place at a steady rate: each beam is cast from the heading at its own time.
    let mut r = sim(&format!("start_pose = [0.5, 0.5, 0.0]\n{QUIET}"), 11);
    r.set_duty(-0.5, 0.5).unwrap();
    r.advance_to(2 * S).unwrap();
    let mut scan = empty_scan();
    r.read_scan(&mut scan).unwrap();
    // Record the true pose every millisecond through the next full revolution.
    let mut truth = vec![(r.now_ns().unwrap(), r.pose())];
    let mut got = false;
    while !got {
        let t = r.now_ns().unwrap() + MS;
        r.advance_to(t).unwrap();
        truth.push((t, r.pose()));
        got = r.read_scan(&mut scan).unwrap();
    }
    let w = r.body_velocity().1;
    assert!(w > 3.0, "turning at {w} rad/s");
    let pose_at = |t: u64| {
        let k = truth.iter().position(|&(tt, _)| tt >= t).unwrap();
        let ((t0, p0), (t1, p1)) = (truth[k.saturating_sub(1)], truth[k]);
        let a = if t1 > t0 {
            (t - t0) as f64 / (t1 - t0) as f64
        } else {
            0.0
        };
        let turn = mbot_runtime::geometry::wrap_angle(p1[2] - p0[2]);
        [
            p0[0] + a * (p1[0] - p0[0]),
            p0[1] + a * (p1[1] - p0[1]),
            p0[2] + a * turn,
        ]
    };
    let start = pose_at(scan.stamp_ns);
    let (mut worst_timed, mut worst_static) = (0.0f64, 0.0f64);
    for (range, angle, offset) in scan.beams() {
        let p = pose_at(scan.stamp_ns + u64::from(offset));
        let timed = arena_range(p[0], p[1], p[2] + f64::from(angle));
        let unskewed = arena_range(start[0], start[1], start[2] + f64::from(angle));
        worst_timed = worst_timed.max((f64::from(range) - timed).abs());
        worst_static = worst_static.max((f64::from(range) - unskewed).abs());
    }
    // One revolution at w rad/s turns the robot by w * 0.125 s (over 0.4 rad) by the last beam.
    assert!(
        worst_timed < 1e-4,
        "per-beam poses explain the scan: {worst_timed}"
    );
    assert!(
        worst_static > 0.5,
        "the scan start's pose does not: {worst_static}"
    );
}

#[test]
fn the_same_seed_gives_the_same_run_bit_for_bit() {
    fn run(seed: u64) -> (Vec<u64>, Vec<u32>) {
        let mut r = sim(
            "world = \"obstacles\"\nstart_pose = [0.0, 0.0, 0.5]\nbumps = { rate_hz = 2.0 }",
            seed,
        );
        let mut scan = empty_scan();
        let (mut state, mut ranges) = (Vec::new(), Vec::new());
        for tick in 1..=500u64 {
            let phase = (tick / 50) % 4;
            let (l, rt) = [(0.6, 0.6), (0.5, -0.4), (-0.3, -0.5), (1.0, 0.7)][phase as usize];
            r.set_duty(l, rt).unwrap();
            r.advance_to(tick * 20 * MS).unwrap();
            let (tl, tr) = r.read_ticks().unwrap();
            let imu = r.read_imu().unwrap();
            let p = r.ground_truth();
            state.extend([tl as u64, tr as u64, u64::from(imu.gyro_radps[2].to_bits())]);
            state.extend(p.map(f64::to_bits));
            if r.read_scan(&mut scan).unwrap() {
                ranges.extend(scan.range_m[..360].iter().map(|r| r.to_bits()));
                ranges.push(scan.stamp_ns as u32);
            }
        }
        state.push(r.collisions());
        (state, ranges)
    }
    let (a, b, c) = (run(21), run(21), run(22));
    assert_eq!(a, b);
    assert_eq!(a.1.len(), 80 * 361, "80 scans in 10 s");
    assert_ne!(a.0, c.0);
    assert_ne!(a.1, c.1);
}

#[test]
fn a_disabled_lidar_never_reports_a_scan() {
    let mut r = sim("lidar = { enabled = false }", 12);
    r.advance_to(2 * S).unwrap();
    assert!(!r.read_scan(&mut empty_scan()).unwrap());
    assert_eq!(r.lidar_revolutions(), 0);
}
