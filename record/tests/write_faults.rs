//! A disk that fills while the daemon records: the write error is reported at once (a
//! `recording_failed` event on the robot's `events` topic and a warning), the recorder goes
//! on draining so the robot never waits for it, and its counts still come back at the end.
//!
//! The disk is a real one: a 256 KiB tmpfs mounted for the test (Linux's tmpfs refuses a
//! write past its `size=` with ENOSPC, as a full SD card does). Mounting needs root; where
//! the test does not run as root, /dev/full stands in (every write to it fails with
//! ENOSPC, see the kernel's drivers/char/mem.c), which fails the recording as it starts.

use mbot_record::background::{BackgroundRecorder, QueueLimits};
use mbot_record::codec;
use mbot_record::writer::McapWriter;
use mbot_runtime::bus::{Bus, Transport};
use mbot_runtime::msg::{read_name, LidarScan, RuntimeEventKind};
use mbot_runtime::topics;
use mbot_testkit::disk::SmallDisk;
use std::path::Path;
use std::time::{Duration, Instant};

fn start(robot: &str, path: &Path) -> Result<BackgroundRecorder, mbot_record::error::RecordError> {
    let writer = McapWriter::create(path, Duration::from_millis(50))?;
    let scan = codec::find("scan").unwrap();
    BackgroundRecorder::start(
        Transport::Local,
        robot,
        &[scan],
        writer,
        QueueLimits::default(),
    )
}

#[test]
fn a_disk_that_fills_while_recording_is_reported_at_once_and_the_counts_still_come_back() {
    let robot = format!("full{}", std::process::id());
    let bus = Bus::new(Transport::Local, &robot, "robot").unwrap();
    let events = bus.subscriber(topics::EVENTS).unwrap();
    let scans = bus.publisher(topics::SCAN).unwrap();
    let Some(disk) = SmallDisk::mount("record", "256k") else {
        // Not root: the stand-in fails the recording as it starts, naming the file.
        let e = start(&robot, Path::new("/dev/full"))
            .err()
            .expect("/dev/full is full");
        assert!(e.to_string().contains("/dev/full"), "{e}");
        return;
    };
    let path = disk.path().join("run.mcap");
    let recorder = start(&robot, &path).unwrap();
    // Scans of 360 random-ish beams compress poorly: 256 KiB fill within a few hundred.
    let t0 = Instant::now();
    let mut published = 0u32;
    let failure = loop {
        scans
            .publish_with(|s: &mut LidarScan| {
                s.stamp_ns = u64::from(published);
                s.beam_count = 360;
                for (i, r) in s.range_m.iter_mut().take(360).enumerate() {
                    *r = ((published as usize * 7919 + i * 104_729) % 10_007) as f32 * 1e-3;
                }
            })
            .unwrap();
        published += 1;
        std::thread::sleep(Duration::from_millis(2));
        if let Some(f) = recorder.failure() {
            break f;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no failure after {published} scans"
        );
    };
    assert!(failure.contains("No space left on device"), "{failure}");
    // The event follows within 5 s, from the recorder, with the reason.
    let deadline = Instant::now() + Duration::from_secs(5);
    let event = loop {
        if let Some(e) = events.receive().unwrap() {
            if RuntimeEventKind::from_wire(e.kind) == Some(RuntimeEventKind::RecordingFailed) {
                break *e;
            }
        }
        assert!(Instant::now() < deadline, "no recording_failed event");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(read_name(&event.actor), "recorder");
    assert!(read_name(&event.detail).contains("No space left on device"));
    // Publishing goes on undisturbed, and the recorder drains what it can no longer write.
    for i in 0..200 {
        scans
            .publish_with(|s: &mut LidarScan| s.stamp_ns = 1_000_000 + i)
            .unwrap();
    }
    std::thread::sleep(Duration::from_millis(200));
    let counts = recorder
        .finish()
        .expect("the counts come back after a failed write");
    let c = &counts[0];
    assert!(c.recorded > 0 && c.dropped > 0, "{c:?}");
    assert!(
        u64::from(published) + 200 >= c.recorded + c.dropped,
        "{c:?}"
    );
}
