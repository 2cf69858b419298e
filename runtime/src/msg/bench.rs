//! Payloads of the latency benchmark: a pose-sized, a scan-sized and a map-sized one.

use super::{assert_no_padding, describe_fmt, Message};
use iceoryx2::prelude::ZeroCopySend;

/// What the latency benchmark needs of a payload: a sequence number and a send time.
pub trait BenchPayload: Message {
    const SIZE: usize = core::mem::size_of::<Self>();
    fn set_header(&mut self, seq: u64, sent_ns: u64);
    fn header(&self) -> (u64, u64);
}

macro_rules! bench_payload {
    ($name:ident, $type_name:literal, $bytes:expr) => {
        #[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
        #[repr(C)]
        #[type_name($type_name)]
        pub struct $name {
            pub seq: u64,
            pub sent_ns: u64,
            pub body: [u8; $bytes - 16],
        }
        assert_no_padding!($name, $bytes);

        unsafe impl Message for $name {
            fn describe(&self, out: &mut String) {
                describe_fmt(
                    out,
                    format_args!("seq={} sent_ns={}", self.seq, self.sent_ns),
                );
            }
            fn stamp_ns(&self) -> u64 {
                self.sent_ns
            }
        }

        impl BenchPayload for $name {
            fn set_header(&mut self, seq: u64, sent_ns: u64) {
                self.seq = seq;
                self.sent_ns = sent_ns;
            }
            fn header(&self) -> (u64, u64) {
                (self.seq, self.sent_ns)
            }
        }
    };
}

bench_payload!(BenchSmall, "mbot::BenchSmall", 64);
bench_payload!(BenchMedium, "mbot::BenchMedium", 16 * 1024);
bench_payload!(BenchLarge, "mbot::BenchLarge", 160 * 1024);
