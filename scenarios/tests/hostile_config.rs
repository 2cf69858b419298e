//! Every number of the shipped robot config and of the shipped simulator schedules'
//! parameters, driven through NaN, ±inf, 0, a negative and 1e30: each is refused (a robot
//! config value with its key, before anything runs; a parameter when its actor is built or
//! fails), or the robot runs on it (3 simulated seconds driving to a goal) without a panic
//! and without one motor command that is not a finite duty within ±1.
//!
//! The cases are fixed (every key, every value), so a run is the same every time; the
//! schedule's SLAM and simulator are seeded.

use mbot_runtime::msg::{MotorPwm, Pose2D};
use mbot_runtime::topics;
use mbot_scenarios::harness::Scenario;
use std::path::{Path, PathBuf};

const HOSTILE: [f64; 6] = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 0.0, -1.0, 1e30];
const SCHEDULE: &str = "../schedules/navigate.toml";
const ROBOT: &str = "../configs/robots/sim.toml";

/// Dotted paths of every number (not inside an array) in `table`.
fn numeric_keys(table: &toml::Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in table {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path),
            toml::Value::Table(t) => numeric_keys(t, &path, out),
            _ => {}
        }
    }
}

fn set(table: &mut toml::Table, path: &str, value: f64) {
    let mut keys: Vec<&str> = path.split('.').collect();
    let last = keys.pop().unwrap();
    let mut t = table;
    for k in keys {
        t = t.get_mut(k).and_then(toml::Value::as_table_mut).unwrap();
    }
    // An integer key gets the nearest integer where TOML has one, else the float.
    let v = match t.get(last) {
        Some(toml::Value::Integer(_)) if value.is_finite() && value.abs() < 9e18 => {
            toml::Value::Integer(value as i64)
        }
        _ => toml::Value::Float(value),
    };
    t.insert(last.to_string(), v);
}

/// What a run of `scenario` on its config did: `Err` a refusal, `Ok` the duties commanded.
fn run(scenario: Scenario) -> Result<Vec<[f32; 2]>, String> {
    let (bus, mut lockstep) = scenario.start().map_err(|e| e.to_string())?;
    let pwm = bus
        .subscriber(topics::MOTOR_PWM)
        .map_err(|e| e.to_string())?;
    let goals = bus.publisher(topics::GOAL).map_err(|e| e.to_string())?;
    let mut duties = Vec::new();
    let drain = |duties: &mut Vec<[f32; 2]>| {
        while let Some(d) = pwm.receive().unwrap() {
            let d: &MotorPwm = &d;
            duties.push([d.left_duty, d.right_duty]);
        }
    };
    lockstep.run_until(500_000_000).map_err(|e| e.to_string())?;
    drain(&mut duties);
    goals
        .publish(&Pose2D {
            stamp_ns: lockstep.clock().now_ns(),
            x_m: 0.5,
            ..Pose2D::default()
        })
        .unwrap();
    for step in 1..=25 {
        let result = lockstep.run_until(500_000_000 + step * 100_000_000);
        drain(&mut duties);
        // A run that ends on a refused value (an actor failing) ended cleanly too.
        if let Err(e) = result {
            lockstep.stop();
            return Err(e.to_string());
        }
    }
    lockstep.stop();
    Ok(duties)
}

fn temp(tag: &str) -> PathBuf {
    mbot_testkit::temp_dir(&format!("hostile-{tag}"))
}

fn check_case(what: &str, scenario: Result<Scenario, String>, cases: &mut Cases) {
    let outcome = scenario.and_then(|s| {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || run(s)))
            .unwrap_or_else(|_| panic!("{what}: panicked"))
    });
    match outcome {
        Err(e) => {
            assert!(!e.is_empty(), "{what}: an empty refusal");
            if std::env::var_os("HOSTILE_VERBOSE").is_some() {
                eprintln!("{what}: {e}");
            }
            cases.refused += 1;
        }
        Ok(duties) => {
            for d in &duties {
                assert!(
                    d.iter().all(|v| v.is_finite() && v.abs() <= 1.0),
                    "{what}: motor command {d:?}"
                );
            }
            cases.ran += 1;
        }
    }
}

#[derive(Default, Debug)]
struct Cases {
    refused: u32,
    ran: u32,
}

#[test]
fn every_robot_config_number_is_refused_or_drives_with_sane_motor_commands() {
    let text = std::fs::read_to_string(ROBOT).unwrap();
    let base: toml::Table = toml::from_str(&text).unwrap();
    let mut keys = Vec::new();
    numeric_keys(&base, "", &mut keys);
    assert!(keys.len() > 30, "{keys:?}");
    let dir = temp("robot");
    let mut cases = Cases::default();
    for key in &keys {
        for v in HOSTILE {
            let mut t = base.clone();
            set(&mut t, key, v);
            let file = dir.join("robot.toml");
            std::fs::write(&file, toml::to_string(&t).unwrap()).unwrap();
            let what = format!("robot {key} = {v}");
            let scenario = Scenario::load(Path::new(SCHEDULE), &file, 1).map_err(|e| {
                let e = e.to_string();
                // The refusal names the key that was wrong.
                let leaf = key.rsplit('.').next().unwrap();
                assert!(e.contains(leaf), "{what}: {e}");
                e
            });
            check_case(&what, scenario, &mut cases);
        }
    }
    eprintln!("robot config: {} keys, {cases:?}", keys.len());
    // Most hostile values are refused; the rest (a zero where zero is fine) ran.
    assert!(cases.refused > cases.ran, "{cases:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The shipped schedules whose parameters are driven through the hostile values: every one
/// that runs on the simulator by itself (`lcm_log` needs a log, `slam-alone` scans from
/// another process, `board` the BeagleBone's driver).
const SCHEDULES: &[&str] = &[
    "calibrate",
    "control",
    "demo",
    "explore",
    "localize",
    "navigate",
    "slam",
];

#[test]
fn every_schedule_parameter_number_is_refused_or_drives_with_sane_motor_commands() {
    let mut total = Cases::default();
    for name in SCHEDULES {
        let schedule = PathBuf::from(format!("../schedules/{name}.toml"));
        let base = Scenario::load(&schedule, Path::new(ROBOT), 1).unwrap();
        let mut keys = Vec::new();
        for (actor, params) in &base.schedule.params {
            numeric_keys(params, actor, &mut keys);
        }
        let mut cases = Cases::default();
        for key in &keys {
            let (actor, rest) = key.split_once('.').unwrap();
            for v in HOSTILE {
                let mut s = Scenario::load(&schedule, Path::new(ROBOT), 1).unwrap();
                set(s.schedule.params.get_mut(actor).unwrap(), rest, v);
                check_case(&format!("{name}: params.{key} = {v}"), Ok(s), &mut cases);
            }
        }
        eprintln!("{name}: {} keys, {cases:?}", keys.len());
        total.refused += cases.refused;
        total.ran += cases.ran;
    }
    assert!(total.refused > total.ran, "{total:?}");
}

#[test]
fn the_shipped_config_drives_to_the_goal_so_the_cases_above_exercise_the_motors() {
    let s = Scenario::load(Path::new(SCHEDULE), Path::new(ROBOT), 1).unwrap();
    let duties = run(s).unwrap();
    // 3 s at 50 Hz, and the wheels driven for part of it.
    assert!(duties.len() >= 140, "{} commands", duties.len());
    let driven = duties.iter().filter(|d| d[0] != 0.0 || d[1] != 0.0).count();
    assert!(driven > 20, "{driven} of {} commands drive", duties.len());
}
