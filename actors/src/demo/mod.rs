//! A repeating velocity pattern: what drives the demo schedule until real goals do.

use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::config::{Invalid, Validate};
use mbot_runtime::msg::Twist;
use mbot_runtime::{topics, Publisher};
use serde::Deserialize;

/// Segments of (v m/s, w rad/s, duration s), played in a loop.
#[derive(Debug, Clone, PartialEq)]
pub struct TwistPattern {
    segments: Vec<[f64; 3]>,
    cycle_s: f64,
}

impl TwistPattern {
    pub fn new(segments: Vec<[f64; 3]>) -> Result<Self, String> {
        if segments.is_empty()
            || segments
                .iter()
                .any(|s| !(s[2].is_finite() && s[2] > 0.0 && s[0].is_finite() && s[1].is_finite()))
        {
            return Err(
                "segments must be non-empty [v_mps, w_radps, duration_s] with duration > 0".into(),
            );
        }
        let cycle_s = segments.iter().map(|s| s[2]).sum();
        Ok(Self { segments, cycle_s })
    }

    /// The command at `t_s` into the pattern.
    pub fn at(&self, t_s: f64) -> (f64, f64) {
        let mut t = t_s.rem_euclid(self.cycle_s);
        for s in &self.segments {
            if t < s[2] {
                return (s[0], s[1]);
            }
            t -= s[2];
        }
        let last = self.segments[self.segments.len() - 1];
        (last[0], last[1])
    }
}

struct TwistPatternActor {
    pattern: TwistPattern,
    start_ns: Option<u64>,
    out: Publisher<Twist>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Params {
    segments: Vec<[f64; 3]>,
}

impl Validate for Params {
    fn validate(&self) -> Result<(), Invalid> {
        TwistPattern::new(self.segments.clone())
            .map(|_| ())
            .map_err(|message| Invalid::new("segments", message))
    }
}

pub fn build_twist_pattern(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let p: Params = ctx.params()?;
    let pattern = TwistPattern::new(p.segments).map_err(|reason| ActorError::Params {
        actor: ctx.actor.to_string(),
        reason,
    })?;
    Ok(Box::new(TwistPatternActor {
        pattern,
        start_ns: None,
        out: ctx.bus.publisher(topics::CMD_VEL)?,
    }))
}

impl Actor for TwistPatternActor {
    fn name(&self) -> &str {
        "twist_pattern"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        let start = *self.start_ns.get_or_insert(now);
        let (v, w) = self.pattern.at((now - start) as f64 * 1e-9);
        self.out.publish(&Twist {
            stamp_ns: now,
            v_mps: v as f32,
            w_radps: w as f32,
        })?;
        Ok(())
    }
}

#[cfg(test)]
mod actor_tests;
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pattern_loops_through_its_segments() {
        let p = TwistPattern::new(vec![[0.2, 0.0, 1.0], [0.0, 1.5, 0.5]]).unwrap();
        assert_eq!(p.at(0.0), (0.2, 0.0));
        assert_eq!(p.at(1.2), (0.0, 1.5));
        assert_eq!(p.at(1.6), (0.2, 0.0));
        assert!(TwistPattern::new(vec![]).is_err());
        assert!(TwistPattern::new(vec![[0.1, 0.0, 0.0]]).is_err());
    }
}
