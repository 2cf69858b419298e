//! The `wander` actor: in the control chain, the latest scan in, a velocity command out.

use super::{Wander, WanderConfig};
use mbot_runtime::actor::{Actor, ActorError, BuildContext, TickContext};
use mbot_runtime::msg::{LidarScan, Twist};
use mbot_runtime::{topics, Publisher, Subscriber};

struct WanderActor {
    wander: Wander,
    scans: Subscriber<LidarScan>,
    /// The latest scan, copied in place (no allocation per tick), and when it arrived.
    latest: Box<LidarScan>,
    latest_at_ns: Option<u64>,
    out: Publisher<Twist>,
}

pub fn build_wander(ctx: &mut BuildContext) -> Result<Box<dyn Actor>, ActorError> {
    let config: WanderConfig = ctx.params()?;
    let wander = Wander::new(config, ctx.seed_for("wander")).map_err(|e| ActorError::Params {
        actor: ctx.actor.into(),
        reason: e.to_string(),
    })?;
    Ok(Box::new(WanderActor {
        wander,
        scans: ctx.bus.subscriber(topics::SCAN)?,
        latest: LidarScan::boxed_empty(),
        latest_at_ns: None,
        out: ctx.bus.publisher(topics::CMD_VEL)?,
    }))
}

impl Actor for WanderActor {
    fn name(&self) -> &str {
        "wander"
    }

    fn tick(&mut self, ctx: &TickContext) -> Result<(), ActorError> {
        let now = ctx.now_ns();
        if let Some(s) = self.scans.latest()? {
            *self.latest = *s;
            self.latest_at_ns = Some(now);
        }
        let scan = self.latest_at_ns.map(|at| (&*self.latest, at));
        let (v, w) = self.wander.step(now, scan);
        self.out.publish(&Twist {
            stamp_ns: now,
            v_mps: v as f32,
            w_radps: w as f32,
        })?;
        Ok(())
    }
}
