//! `mbot hw check --motion --yes`: the first power-up's motion self-test. Each motor runs
//! alone (wheels off the ground), forward then back, and its encoder must count with it;
//! `--spin` (wheels on the floor) checks the gyro's yaw against the encoders' turn. Where
//! a sign is wrong, it names the file and key to flip.

use anyhow::{bail, Context};
use clap::Args;
use mbot_drivers::bbb::{
    BbbConfig, BbbDevices, BbbRobot, CdevLines, Clock, MonotonicClock, SteppedClock, SysRoot,
};
use mbot_drivers::selftest::{
    fix_for, Fix, MotionPlan, SelfTest, SpinRun, SpinVerdict, Turned, Wheel, WheelRun, WheelVerdict,
};
use mbot_drivers::sim::SimRobot;
use mbot_drivers::{DriverKind, Hardware};
use mbot_runtime::{shutdown, RobotConfig};
use std::io::{BufRead, IsTerminal, Write};
use std::path::Path;

#[derive(Debug, Args)]
pub struct MotionArgs {
    /// Run the motion self-test: each motor forward then back for 0.5 s, with the wheels
    /// off the ground. Needs --yes.
    #[arg(long)]
    pub motion: bool,
    /// Confirms that the wheels are off the ground (and, with --spin, that the robot stands
    /// on the floor with room to turn).
    #[arg(long, requires = "motion")]
    pub yes: bool,
    /// Then spin in place for at most 1 s at duty 0.3 or less (wheels on the floor) and
    /// check the gyro's yaw sign against the encoders' turn.
    #[arg(long, requires = "motion")]
    pub spin: bool,
    /// Which way a wheel turned whose encoder counted against it: `fwd` or `rev` for every
    /// such wheel, or `left=fwd`, `right=rev` for one (asked on a terminal otherwise).
    #[arg(long, requires = "motion", value_name = "[WHEEL=]fwd|rev")]
    pub observed: Vec<String>,
    /// The duty of the wheel steps (default: the config's largest deadband plus 0.1).
    #[arg(long, requires = "motion")]
    pub duty: Option<f32>,
    /// The hardware to test: the board (`bbb`), or the simulator (`sim`).
    #[arg(long, requires = "motion", default_value = "bbb", value_parser = ["bbb", "sim"])]
    pub driver: String,
}

/// The duty the test drives at: the robot config's largest calibration intercept (the
/// deadband) plus 0.1, unless `duty` is given.
pub fn plan_for(robot: &RobotConfig, duty: Option<f32>) -> anyhow::Result<MotionPlan> {
    let m = &robot.motors;
    let deadband = [m.left, m.right]
        .iter()
        .flat_map(|w| [w.intercept_fwd.abs(), w.intercept_rev.abs()])
        .fold(0.0, f64::max);
    let mut plan = MotionPlan::for_deadband(deadband);
    if let Some(d) = duty {
        if !(d > 0.0 && d <= 1.0) {
            bail!("--duty must be above 0 and at most 1, got {d}");
        }
        plan.duty = d;
        plan.spin_duty = d.min(mbot_drivers::selftest::SPIN_MAX_DUTY);
    }
    Ok(plan)
}

pub fn run(args: &MotionArgs, robot_path: &Path, root_given: bool) -> anyhow::Result<()> {
    if !args.yes {
        bail!(
            "the motion self-test turns the wheels: lift them off the ground, then run it \
             again with --yes"
        );
    }
    if root_given {
        bail!("--root checks a copy of a board's tree; --motion needs the board itself");
    }
    let robot = super::load_robot(robot_path)?;
    let plan = plan_for(&robot, args.duty)?;
    let observed = Observed::parse(&args.observed)?;
    shutdown::install_signal_handlers();
    let outcome = match args
        .driver
        .parse::<DriverKind>()
        .map_err(anyhow::Error::msg)?
    {
        DriverKind::Bbb => {
            let mut hw = open_board(&robot, robot_path)?;
            test(&mut hw, &MonotonicClock, &robot, &plan, args.spin)?
        }
        DriverKind::Sim => {
            let settings: toml::Table = toml::from_str("world = \"empty\"")?;
            let mut hw = SimRobot::open(&robot, &settings, 0)?;
            test(&mut hw, &SteppedClock::new(0), &robot, &plan, args.spin)?
        }
    };
    report(&outcome, &plan, &observed, robot_path)
}

/// The board without its LIDAR (the test needs none, and its motor would shake the robot).
pub fn open_board(robot: &RobotConfig, robot_path: &Path) -> anyhow::Result<BbbRobot> {
    let Some(mut bbb) = BbbConfig::from_robot(robot)? else {
        bail!(
            "{}: no [bbb] section: this robot config names no BeagleBone devices",
            robot_path.display()
        );
    };
    bbb.lidar.enabled = false;
    let root = SysRoot::real();
    let devices = BbbDevices::open(&bbb, &root)?;
    let mut lines = CdevLines::real(root.clone());
    Ok(BbbRobot::with_devices(&bbb, &root, devices, &mut lines)?)
}

/// What the test measured.
pub struct Outcome {
    pub wheels: [WheelRun; 2],
    pub spin: Option<SpinRun>,
}

/// Runs both wheels (and the spin), the motors zeroed when it ends, however it ends.
pub fn test<H: Hardware>(
    hw: &mut H,
    clock: &dyn Clock,
    robot: &RobotConfig,
    plan: &MotionPlan,
    spin: bool,
) -> anyhow::Result<Outcome> {
    let stop = shutdown::requested;
    let mut t = SelfTest::new(hw, clock, &stop);
    let left = t.run_wheel(Wheel::Left, plan)?;
    let right = t.run_wheel(Wheel::Right, plan)?;
    let spin = if spin {
        let mpt = robot.geometry.meters_per_tick();
        Some(t.run_spin(plan, mpt, robot.geometry.wheelbase_m)?)
    } else {
        None
    };
    Ok(Outcome {
        wheels: [left, right],
        spin,
    })
}

/// `--observed`: one direction for every wheel, or one per wheel.
#[derive(Debug, Default)]
struct Observed {
    all: Option<Turned>,
    left: Option<Turned>,
    right: Option<Turned>,
}

impl Observed {
    fn parse(items: &[String]) -> anyhow::Result<Self> {
        let mut o = Observed::default();
        for item in items {
            let turned = |s: &str| {
                s.parse::<Turned>()
                    .map_err(|e| anyhow::anyhow!("--observed {item}: {e}"))
            };
            match item.split_once('=') {
                Some(("left", d)) => o.left = Some(turned(d)?),
                Some(("right", d)) => o.right = Some(turned(d)?),
                Some((w, _)) => bail!("--observed {item}: no wheel '{w}' (left or right)"),
                None => o.all = Some(turned(item)?),
            }
        }
        Ok(o)
    }

    /// What was seen of `wheel`: from the flags, else asked on a terminal.
    fn of(&self, wheel: Wheel) -> anyhow::Result<Turned> {
        let given = match wheel {
            Wheel::Left => self.left,
            Wheel::Right => self.right,
        };
        if let Some(t) = given.or(self.all) {
            return Ok(t);
        }
        if !std::io::stdin().is_terminal() {
            bail!(
                "the {0} encoder counted against the command; say which way the {0} wheel \
                 turned when driven forward with --observed {0}=fwd or --observed {0}=rev",
                wheel.name()
            );
        }
        loop {
            print!(
                "When driven forward, which way did the {} wheel turn? [f]orward/[r]everse: ",
                wheel.name()
            );
            std::io::stdout().flush()?;
            let mut line = String::new();
            if std::io::stdin().lock().read_line(&mut line)? == 0 {
                bail!("no answer on stdin");
            }
            if let Ok(t) = line.trim().parse::<Turned>() {
                return Ok(t);
            }
        }
    }
}

fn fix_text(fix: Fix, robot_path: &Path, current: Option<i64>) -> String {
    let text = std::fs::read_to_string(robot_path).unwrap_or_default();
    let line = mbot_runtime::config::find_key_line(&text, &fix.table(), fix.key());
    let now = current.unwrap_or(1);
    let place = if line > 0 {
        format!("{}:{line}", robot_path.display())
    } else {
        robot_path.display().to_string()
    };
    format!(
        "{place}: set [{}] {} = {} (it is {now})",
        fix.table(),
        fix.key(),
        -now
    )
}

fn current_value(robot_path: &Path, fix: Fix) -> Option<i64> {
    let robot = RobotConfig::load(robot_path).ok()?;
    let bbb = BbbConfig::from_robot(&robot).ok()??;
    let v = match fix {
        Fix::EncoderSign(Wheel::Left) => bbb.encoders.left.sign,
        Fix::EncoderSign(Wheel::Right) => bbb.encoders.right.sign,
        Fix::MotorPolarity(Wheel::Left) => bbb.motors.left.polarity,
        Fix::MotorPolarity(Wheel::Right) => bbb.motors.right.polarity,
    };
    Some(i64::from(v))
}

fn report(
    outcome: &Outcome,
    plan: &MotionPlan,
    observed: &Observed,
    robot_path: &Path,
) -> anyhow::Result<()> {
    let mut failures = Vec::new();
    for run in &outcome.wheels {
        let name = run.wheel.name();
        let (f, r) = (run.forward_ticks, run.reverse_ticks);
        let counted = format!("{f:+} ticks forward, {r:+} back at duty {:.2}", plan.duty);
        match run.verdict(plan.min_ticks) {
            WheelVerdict::Agrees => println!("ok    {name} wheel: {counted}"),
            WheelVerdict::CountsAgainst => {
                println!("FAIL  {name} wheel: {counted}: the encoder counts against the motor");
                let fix = fix_for(run.wheel, observed.of(run.wheel)?);
                let text = fix_text(fix, robot_path, current_value(robot_path, fix));
                println!("      fix: {text}");
                failures.push(format!("{name} wheel: {text}"));
            }
            WheelVerdict::Silent => {
                let why = "no count: the motor did not turn (battery, standby line, motor \
                           cable) or its encoder is unplugged";
                println!("FAIL  {name} wheel: {counted}: {why}");
                failures.push(format!("{name} wheel: {why}"));
            }
            WheelVerdict::OneWay => {
                let why = "counted one way only: a loose encoder cable, or a wheel that stalls";
                println!("FAIL  {name} wheel: {counted}: {why}");
                failures.push(format!("{name} wheel: {why}"));
            }
        }
    }
    if let Some(s) = &outcome.spin {
        if let Some(why) = report_spin(s, plan) {
            failures.push(format!("spin: {why}"));
        }
    }
    if failures.is_empty() {
        return Ok(());
    }
    Err(anyhow::anyhow!("{}", failures.join("; ")))
        .context(format!("motion self-test of {}", robot_path.display()))
}

/// Prints the spin's verdict; the reason it failed, if it did.
fn report_spin(s: &SpinRun, plan: &MotionPlan) -> Option<&'static str> {
    let seen = format!(
        "gyro {:+.2} rad, encoders {:+.2} rad ({:+} left, {:+} right ticks)",
        s.gyro_yaw_rad, s.encoder_yaw_rad, s.left_ticks, s.right_ticks
    );
    let why = match s.verdict(plan.min_yaw_rad) {
        SpinVerdict::Agrees => None,
        SpinVerdict::Disagrees => Some(
            "gyro and encoders turned opposite ways: both wheels' motor and encoder are \
             flipped (flip all four keys), or the board is mounted upside down",
        ),
        SpinVerdict::GyroStill => Some(
            "the encoders saw a turn the gyro did not: one wheel's motor and encoder are \
             both flipped (the robot drove straight), or the wheels slipped",
        ),
        SpinVerdict::EncodersStill => Some("the encoders saw no turn: is it on the floor?"),
    };
    match why {
        None => println!("ok    spin: {seen}"),
        Some(why) => println!("FAIL  spin: {seen}: {why}"),
    }
    why
}

/// Whether both wheels count with their commands (what `calibrate --driver bbb` needs).
pub fn wheels_agree(outcome: &Outcome, plan: &MotionPlan) -> bool {
    outcome
        .wheels
        .iter()
        .all(|w| w.verdict(plan.min_ticks) == WheelVerdict::Agrees)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(left: (i64, i64), right: (i64, i64)) -> Outcome {
        let run = |wheel, (f, r)| WheelRun {
            wheel,
            forward_ticks: f,
            reverse_ticks: r,
        };
        Outcome {
            wheels: [run(Wheel::Left, left), run(Wheel::Right, right)],
            spin: None,
        }
    }

    #[test]
    fn calibration_is_allowed_only_when_both_wheels_count_with_their_commands() {
        let plan = MotionPlan::for_deadband(0.2);
        assert!(wheels_agree(&outcome((300, -300), (280, -290)), &plan));
        assert!(!wheels_agree(&outcome((-300, 300), (280, -290)), &plan));
        assert!(!wheels_agree(&outcome((300, -300), (3, -2)), &plan));
    }

    #[test]
    fn the_test_duty_is_the_configs_largest_deadband_plus_a_tenth() {
        let robot = RobotConfig::load(Path::new("configs/robots/mbot-bbb.toml")).unwrap();
        // Table I: intercepts 0.09117 and 0.08181.
        let plan = plan_for(&robot, None).unwrap();
        assert!((plan.duty - 0.19117).abs() < 1e-5, "{plan:?}");
        assert!((plan_for(&robot, Some(0.3)).unwrap().duty - 0.3).abs() < 1e-6);
        assert!(plan_for(&robot, Some(1.5)).is_err());
    }

    #[test]
    fn observed_directions_are_given_for_all_wheels_or_one() {
        let o = Observed::parse(&["rev".into(), "left=fwd".into()]).unwrap();
        assert_eq!(o.of(Wheel::Left).unwrap(), Turned::Forward);
        assert_eq!(o.of(Wheel::Right).unwrap(), Turned::Reverse);
        let e = Observed::parse(&["middle=fwd".into()]).unwrap_err();
        assert!(e.to_string().contains("no wheel 'middle'"), "{e}");
        assert!(Observed::parse(&["sideways".into()]).is_err());
    }

    #[test]
    fn a_fix_names_the_file_line_table_and_key_with_the_flipped_value() {
        let path = Path::new("configs/robots/mbot-bbb.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let line = text
            .lines()
            .position(|l| l.starts_with("sign = -1"))
            .unwrap()
            + 1;
        let fix = fix_for(Wheel::Left, Turned::Forward);
        assert_eq!(
            fix_text(fix, path, current_value(path, fix)),
            format!(
                "configs/robots/mbot-bbb.toml:{line}: set [bbb.encoders.left] sign = 1 (it is -1)"
            )
        );
        let fix = fix_for(Wheel::Right, Turned::Reverse);
        let text = fix_text(fix, path, current_value(path, fix));
        assert!(
            text.ends_with("set [bbb.motors.right] polarity = 1 (it is -1)"),
            "{text}"
        );
    }
}
