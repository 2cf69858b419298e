//! What a command sent into the robot must hold, whichever way it came in: the `mbot`
//! command line, the network bridge, or any later way in. Each way in calls the same check
//! before it publishes, so a NaN or an infinite speed never reaches the robot's topics
//! (the actors would refuse it too, but a topic others read should carry no such value).

use super::{Pose2D, TeleopTwist};
use crate::config::check::finite;
use crate::config::Invalid;

/// A teleop command: its speed and turn rate are numbers (the actor clamps them to the
/// robot's limits).
pub fn check_teleop(t: &TeleopTwist) -> Result<(), Invalid> {
    finite("v_mps", f64::from(t.v_mps))?;
    finite("w_radps", f64::from(t.w_radps))
}

/// A goal: a place that is numbers, and a heading that is a number or NaN (a goal of a
/// place only, to be reached on any heading).
pub fn check_goal(p: &Pose2D) -> Result<(), Invalid> {
    finite("x_m", p.x_m)?;
    finite("y_m", p.y_m)?;
    if p.theta_rad.is_nan() {
        return Ok(());
    }
    finite("theta_rad", p.theta_rad)
}

/// The message of type `T` that `raw` holds, if it is one's size: for a way in that
/// receives commands as bytes.
fn read<T: super::Message>(raw: &[u8]) -> Option<T> {
    (raw.len() == size_of::<T>()).then(|| {
        // SAFETY: the length is T's; T is a plain `repr(C)` message without padding whose
        // fields (integers and floats) are valid for every bit pattern; read_unaligned
        // asks nothing of the slice's alignment.
        unsafe { std::ptr::read_unaligned(raw.as_ptr().cast::<T>()) }
    })
}

/// The check of whatever command `raw` is, on the topic named `topic`: a goal or a teleop
/// command is read and checked; other topics carry no numbers to check.
pub fn check_raw(topic: &str, raw: &[u8]) -> Result<(), Invalid> {
    let wrong_size = || {
        Invalid::new(
            topic,
            format!(
                "a sample of {} bytes is no message of this topic",
                raw.len()
            ),
        )
    };
    if topic == crate::topics::GOAL.name {
        return check_goal(&read::<Pose2D>(raw).ok_or_else(wrong_size)?);
    }
    if topic == crate::topics::TELEOP.name {
        return check_teleop(&read::<TeleopTwist>(raw).ok_or_else(wrong_size)?);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes_of<T: Copy>(v: &T) -> Vec<u8> {
        // SAFETY: reading the bytes of a padding-free Copy value.
        unsafe { std::slice::from_raw_parts((v as *const T).cast::<u8>(), size_of::<T>()) }.to_vec()
    }

    #[test]
    fn bad_numbers_are_refused_by_field_and_a_goal_without_heading_is_nan() {
        let drive = TeleopTwist {
            v_mps: 0.2,
            w_radps: f32::NAN,
            ..TeleopTwist::default()
        };
        assert_eq!(check_teleop(&drive).unwrap_err().key, "w_radps");
        let goal = Pose2D {
            x_m: 1.0,
            y_m: f64::INFINITY,
            ..Pose2D::default()
        };
        assert_eq!(check_goal(&goal).unwrap_err().key, "y_m");
        assert!(check_goal(&Pose2D::default()).is_ok());
        // NaN is a goal of a place only; an infinite heading is no heading.
        let place = Pose2D {
            theta_rad: f64::NAN,
            ..Pose2D::default()
        };
        assert!(check_goal(&place).is_ok());
        let spun = Pose2D {
            theta_rad: f64::NEG_INFINITY,
            ..Pose2D::default()
        };
        assert_eq!(check_goal(&spun).unwrap_err().key, "theta_rad");
    }

    #[test]
    fn raw_samples_are_read_and_checked_as_their_topics_messages() {
        let drive = TeleopTwist {
            v_mps: f32::INFINITY,
            ..TeleopTwist::default()
        };
        let e = check_raw("teleop", &bytes_of(&drive)).unwrap_err();
        assert_eq!(e.key, "v_mps");
        let goal = Pose2D {
            theta_rad: f64::INFINITY,
            ..Pose2D::default()
        };
        assert_eq!(
            check_raw("goal", &bytes_of(&goal)).unwrap_err().key,
            "theta_rad"
        );
        assert!(check_raw("goal", &bytes_of(&Pose2D::default())).is_ok());
        assert!(check_raw("goal", &[0u8; 7])
            .unwrap_err()
            .message
            .contains("7 bytes"));
        assert!(check_raw("command", &[1, 2, 3]).is_ok());
    }
}
