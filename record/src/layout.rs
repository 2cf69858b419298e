//! The raw channels: a wire type's bytes exactly as they lie in shared memory, and the
//! description of its layout that goes into the channel's schema, so a replay by a build
//! whose type differs is refused instead of publishing garbage.

use mbot_runtime::msg::*;
use serde_json::{json, Value};

/// Message encoding of the raw channels: the `#[repr(C)]` bytes of the wire type.
pub const RAW_ENCODING: &str = "mbot-raw";
/// Schema encoding of the raw channels: JSON describing the memory layout (see [`raw_schema`]).
pub const RAW_SCHEMA_ENCODING: &str = "mbot-raw-layout";
/// Version of the raw format as a whole; bump it when a field changes type but not size
/// (the one change that the field list below cannot see).
pub const LAYOUT_VERSION: u32 = 1;

/// One field of a wire type: where it lies and how many bytes it takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FieldLayout {
    pub name: &'static str,
    pub offset: usize,
    pub size: usize,
}

/// A wire type whose layout can be described field by field.
pub trait RawLayout: Message {
    fn fields() -> Vec<FieldLayout>;
}

/// The size of the field `f` picks out, without needing a value of `T`.
fn field_size<T, F>(_: fn(&T) -> &F) -> usize {
    core::mem::size_of::<F>()
}

macro_rules! raw_layout {
    ($( $ty:ty { $($field:ident),* $(,)? } )*) => {
        $( impl RawLayout for $ty {
            fn fields() -> Vec<FieldLayout> {
                vec![ $( FieldLayout {
                    name: stringify!($field),
                    offset: core::mem::offset_of!($ty, $field),
                    size: field_size(|v: &$ty| &v.$field),
                } ),* ]
            }
        } )*
    };
}

raw_layout! {
    EncoderTicks { stamp_ns, left_ticks, right_ticks, left_delta, right_delta, dt_ns }
    ImuSample { stamp_ns, gyro_radps, accel_mps2, yaw_rad, _reserved }
    LidarScan { stamp_ns, beam_count, _reserved, range_m, angle_rad, time_offset_ns, intensity }
    MotorPwm { stamp_ns, left_duty, right_duty }
    WheelSpeeds { stamp_ns, left_mps, right_mps }
    Twist { stamp_ns, v_mps, w_radps }
    TeleopTwist { stamp_ns, v_mps, w_radps, session, _reserved }
    Pose2D { stamp_ns, x_m, y_m, theta_rad, utime_ref_ns }
    Path { stamp_ns, pose_count, flags, poses, clearance_m }
    MapTile {
        stamp_ns, resolution_m, anchor_x_m, anchor_y_m, tile_x, tile_y, min_cell_x, min_cell_y,
        width, height, revision, _reserved, cells
    }
    ExplorationStatus {
        stamp_ns, state, frontiers, reachable_frontiers, too_small_frontiers,
        inside_clearance_frontiers, unreachable_frontiers, seen_from_there_frontiers,
        timed_out_frontiers, targets, target_x_m, target_y_m, paused
    }
    LocalizationStatus {
        stamp_ns, state, particles, spread_m, spread_rad, mean_log_likelihood, relocalizations,
        beams, wall_crossing_fraction, mean_pose, injected
    }
    Particles { stamp_ns, particle_count, filter_count, particles }
    SlamNode { stamp_ns, index, pose, delta, point_count, _reserved, points }
    SlamGraph {
        stamp_ns, optimizations, node_count, closure_count, last_score, closure_residual,
        rejected_closures, lost_nodes, nodes
    }
    SlamHealth {
        stamp_ns, match_score, closure_residual, closures, rejected_closures, corrections,
        map_trusted, reasons, _reserved
    }
    ExecutorStats {
        stamp_ns, name, trigger, fifo, core, actor_count, period_ns, total_ticks, total_missed,
        total_failures, total_restarts, window_ticks, window_ns, run_p50_ns, run_p99_ns,
        run_max_ns, late_p50_ns, late_p99_ns, late_max_ns, late_max_total_ns, run_total_ns
    }
    RuntimeEvent { stamp_ns, kind, _reserved, executor, actor, detail }
    Command { stamp_ns, kind, seq }
    CommandAck { stamp_ns, seq, kind, outcome, _reserved, actor }
}

/// The raw channel's schema data: type name, size, byte order, layout version and fields.
pub fn raw_schema<T: RawLayout>(type_name: &str) -> Value {
    let fields: Vec<Value> = T::fields()
        .iter()
        .map(|f| json!({ "name": f.name, "offset": f.offset, "size": f.size }))
        .collect();
    json!({
        "type": type_name,
        "size": core::mem::size_of::<T>(),
        "byte_order": if cfg!(target_endian = "little") { "little" } else { "big" },
        "layout_version": LAYOUT_VERSION,
        "fields": fields,
    })
}

/// The bytes of a sample, as the topic carries them.
pub fn as_bytes<T: Message>(value: &T) -> &[u8] {
    // SAFETY: `Message` types are `#[repr(C)]` without padding (asserted at compile time in
    // `mbot_runtime::msg`), so every one of the `size_of::<T>()` bytes is initialized.
    unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

/// Overwrites `slot` with recorded bytes; false (and `slot` untouched) when the length is not
/// the type's size.
pub fn copy_from_bytes<T: Message>(slot: &mut T, bytes: &[u8]) -> bool {
    if bytes.len() != size_of::<T>() {
        return false;
    }
    // SAFETY: `Message` promises that every bit pattern is a valid `T` (integers, floats and
    // arrays of them only, no padding), so any `size_of::<T>()` bytes make a valid value.
    let dst =
        unsafe { core::slice::from_raw_parts_mut((slot as *mut T).cast::<u8>(), size_of::<T>()) };
    dst.copy_from_slice(bytes);
    true
}

/// The name of the field the byte at `offset` belongs to, for reports of a difference.
pub fn field_at<T: RawLayout>(offset: usize) -> Option<&'static str> {
    T::fields()
        .into_iter()
        .find(|f| (f.offset..f.offset + f.size).contains(&offset))
        .map(|f| f.name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn covers_every_byte<T: RawLayout>() {
        let mut fields = T::fields();
        fields.sort_by_key(|f| f.offset);
        let mut end = 0;
        for f in &fields {
            assert_eq!(f.offset, end, "gap or overlap before {}", f.name);
            end += f.size;
        }
        assert_eq!(end, size_of::<T>(), "a field is missing from the layout");
    }

    #[test]
    fn every_layout_lists_every_field() {
        covers_every_byte::<EncoderTicks>();
        covers_every_byte::<ImuSample>();
        covers_every_byte::<LidarScan>();
        covers_every_byte::<MotorPwm>();
        covers_every_byte::<WheelSpeeds>();
        covers_every_byte::<Twist>();
        covers_every_byte::<TeleopTwist>();
        covers_every_byte::<Pose2D>();
        covers_every_byte::<Path>();
        covers_every_byte::<MapTile>();
        covers_every_byte::<ExplorationStatus>();
        covers_every_byte::<LocalizationStatus>();
        covers_every_byte::<Particles>();
        covers_every_byte::<SlamNode>();
        covers_every_byte::<SlamGraph>();
        covers_every_byte::<SlamHealth>();
        covers_every_byte::<ExecutorStats>();
        covers_every_byte::<RuntimeEvent>();
        covers_every_byte::<Command>();
        covers_every_byte::<CommandAck>();
    }

    #[test]
    fn bytes_round_trip_and_a_wrong_length_is_refused() {
        let pose = Pose2D {
            stamp_ns: 7,
            x_m: 1.5,
            y_m: -2.25,
            theta_rad: 0.125,
            utime_ref_ns: 3,
        };
        let mut back = Pose2D::default();
        assert!(copy_from_bytes(&mut back, as_bytes(&pose)));
        assert_eq!(back, pose);
        assert!(!copy_from_bytes(&mut back, &as_bytes(&pose)[..39]));
        assert_eq!(field_at::<Pose2D>(8), Some("x_m"));
        assert_eq!(field_at::<Pose2D>(39), Some("utime_ref_ns"));
        assert_eq!(field_at::<Pose2D>(40), None);
        let schema = raw_schema::<Pose2D>("mbot::Pose2D");
        assert_eq!(schema["size"], 40);
        assert_eq!(schema["fields"][1]["name"], "x_m");
        assert_eq!(schema["fields"][1]["offset"], 8);
    }
}
