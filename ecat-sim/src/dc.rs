//! The distributed-clock (DC) unit of one emulated ESC (ETG.1000.4 6.8 and Tables 60-61;
//! register behaviour after the ET1100 datasheet, registers 0x0900-0x09FF).
//!
//! Each SubDevice has a free-running local clock: the host's `CLOCK_MONOTONIC` plus a fixed
//! offset and a small drift, both deterministic from its position ([`LocalClock`]). Its local
//! copy of the system time is the local time plus the system time offset (0x0920) plus what
//! the time control loop has corrected.
//!
//! | address | register | here |
//! |---|---|---|
//! | 0x0900-0x090F | receive time ports 0-3 (32 bit) | latched by a write to 0x0900; closed ports 0 |
//! | 0x0910-0x0917 | system time (64 bit) | read: the local copy now; write: the control loop |
//! | 0x0918-0x091F | receive time of the processing unit | latched with 0x0900 (port 0's time) |
//! | 0x0920-0x0927 | system time offset | read-write |
//! | 0x0928-0x092B | system time delay | read-write |
//! | 0x092C-0x092F | system time difference | read-only, sign and magnitude |
//! | 0x0930-0x0931 | speed counter start | read-write; a write restarts the control loop |
//! | 0x0932-0x0933 | speed counter difference | read-only: the loop's rate correction, 0.1 ppm |
//! | 0x0934-0x0935 | filter depths | read-write, no effect |
//! | 0x0980, 0x0981 | cyclic unit control, SYNC0/1 activation | read-write |
//! | 0x0990-0x0997 | start time / next SYNC0 pulse | write: start; read: the next pulse once active |
//! | 0x09A0, 0x09A4 | SYNC0, SYNC1 cycle | read-write |
//!
//! The time control loop (ETG.1000.4 6.8.3): a write of the system time (the FRMW/ARMW the
//! MainDevice sends with the reference clock's time) compares the written time plus the
//! system time delay with the local copy, records the difference in 0x092C, and corrects the
//! local copy by a quarter of it (at most 10 us per write); from the difference left after
//! the previous write it also estimates the rate error and corrects a quarter of that (at most
//! 1000 ppm in all), so that a drifting clock converges too. A write of the offset or delay
//! restarts the rate estimate.

/// Largest correction of the local system time per write, ns.
const MAX_STEP_NS: i64 = 10_000;
/// Largest rate correction, parts per billion (1000 ppm).
const MAX_RATE_PPB: i64 = 1_000_000;

/// DC register offsets from [`crate::esc::register::DC_FIRST`].
mod offset {
    pub const RECEIVE_TIME_PORT0: usize = 0x00;
    pub const SYSTEM_TIME: usize = 0x10;
    pub const RECEIVE_TIME_UNIT: usize = 0x18;
    pub const SYSTEM_TIME_OFFSET: usize = 0x20;
    pub const SYSTEM_TIME_DELAY: usize = 0x28;
    pub const SYSTEM_TIME_DIFFERENCE: usize = 0x2C;
    pub const SPEED_COUNTER_START: usize = 0x30;
    pub const SPEED_COUNTER_DIFF: usize = 0x32;
    pub const SYNC_ACTIVATION: usize = 0x81;
    pub const START_TIME: usize = 0x90;
    pub const SYNC0_CYCLE: usize = 0xA0;
}

/// Bytes of the DC block.
pub const BLOCK_BYTES: usize = 0x100;

/// The host's `CLOCK_MONOTONIC`, ns: what every emulated local clock derives from.
pub fn monotonic_ns() -> u64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec for the call to fill; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &raw mut now) };
    now.tv_sec as u64 * 1_000_000_000 + now.tv_nsec as u64
}

/// When a frame passes one SubDevice (host `CLOCK_MONOTONIC`, ns): in at port 0 on its way
/// out, and back in at port 1 on its way back (`None` at the end of the line).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Passage {
    /// The frame enters port 0.
    pub port0_ns: u64,
    /// The frame comes back into port 1.
    pub port1_ns: Option<u64>,
}

/// A SubDevice's free-running local clock: `host + offset_ns + host * drift_ppb / 10^9`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LocalClock {
    /// Fixed offset from the host's clock, ns.
    pub offset_ns: i64,
    /// Rate error against the host's clock, parts per billion.
    pub drift_ppb: i64,
}

impl LocalClock {
    /// The clock of the SubDevice at `position`: offset `(position + 1) x 1.234567891 s`,
    /// drift `((7919 position + 13) mod 81 - 40)` ppm (-27, 35, 16, -3, -22, 40 ppm for
    /// positions 0-5).
    pub fn of_position(position: u16) -> LocalClock {
        let p = i64::from(position);
        LocalClock {
            offset_ns: (p + 1) * 1_234_567_891,
            drift_ppb: ((7919 * p + 13) % 81 - 40) * 1000,
        }
    }

    /// Local time at host time `host_ns`, ns.
    pub fn at(&self, host_ns: u64) -> u64 {
        let host = i128::from(host_ns);
        let local =
            host + i128::from(self.offset_ns) + host * i128::from(self.drift_ppb) / 1_000_000_000;
        local as u64
    }
}

/// The DC unit's state beyond its registers (which live in the ESC's memory).
#[derive(Debug, Clone)]
pub struct DcUnit {
    clock: LocalClock,
    /// The loop's correction of the local system time at `since_ns`, ns.
    correction_ns: i64,
    /// The loop's rate correction from `since_ns` on, parts per billion.
    rate_ppb: i64,
    since_ns: u64,
    /// The difference left after the last correction and when it was made.
    last: Option<(i64, u64)>,
}

fn u64_at(regs: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(regs[at..at + 8].try_into().expect("8 bytes"))
}

fn u32_at(regs: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(regs[at..at + 4].try_into().expect("4 bytes"))
}

impl DcUnit {
    /// The unit of a SubDevice whose local clock is `clock`, its loop at rest.
    pub fn new(clock: LocalClock) -> DcUnit {
        DcUnit {
            clock,
            correction_ns: 0,
            rate_ppb: 0,
            since_ns: 0,
            last: None,
        }
    }

    /// The local clock.
    pub fn clock(&self) -> LocalClock {
        self.clock
    }

    /// Initial register values: the speed counter start's reset value 0x1000.
    pub fn reset(regs: &mut [u8]) {
        regs[offset::SPEED_COUNTER_START..offset::SPEED_COUNTER_START + 2]
            .copy_from_slice(&0x1000u16.to_le_bytes());
    }

    /// Whether the MainDevice may store the byte at `offset` of the block (receive times,
    /// the system time itself, the difference and the speed counter difference are not).
    pub fn writable(offset: usize) -> bool {
        !matches!(offset, 0x00..=0x1F | 0x2C..=0x2F | 0x32..=0x33)
    }

    /// The local copy of the system time at host time `host_ns`, given the block `regs`.
    pub fn system_time(&self, regs: &[u8], host_ns: u64) -> u64 {
        let offset = u64_at(regs, offset::SYSTEM_TIME_OFFSET);
        let elapsed = i128::from(host_ns.saturating_sub(self.since_ns));
        let drifted = (elapsed * i128::from(self.rate_ppb) / 1_000_000_000) as i64;
        self.clock
            .at(host_ns)
            .wrapping_add(offset)
            .wrapping_add_signed(self.correction_ns + drifted)
    }

    /// The registers whose value is computed at the time of reading, over `buf` (a read of
    /// the block from `start`, already copied from `regs`): the system time, and the next
    /// SYNC0 pulse once SYNC0 is active.
    pub fn overlay_read(&self, regs: &[u8], start: usize, buf: &mut [u8], passage: Passage) {
        let system_time = self.system_time(regs, passage.port0_ns);
        put(buf, start, offset::SYSTEM_TIME, &system_time.to_le_bytes());
        let active = regs[offset::SYNC_ACTIVATION] & 0b11 == 0b11;
        let cycle = u64::from(u32_at(regs, offset::SYNC0_CYCLE));
        let start_time = u64_at(regs, offset::START_TIME);
        if active && cycle > 0 && system_time >= start_time {
            let next = start_time + ((system_time - start_time) / cycle + 1) * cycle;
            put(buf, start, offset::START_TIME, &next.to_le_bytes());
        }
    }

    /// The side effects of a write of `data` at block offset `start` (the writable bytes are
    /// already stored in `regs`).
    pub fn after_write(&mut self, regs: &mut [u8], start: usize, data: &[u8], passage: Passage) {
        let end = start + data.len();
        let touches = |at: usize, len: usize| start < at + len && at < end;
        if touches(offset::RECEIVE_TIME_PORT0, 4) {
            // ETG.1000.4 6.8.4: the frame's arrival at each port, in local time.
            let port0 = self.clock.at(passage.port0_ns);
            let port1 = passage.port1_ns.map_or(0, |t| self.clock.at(t));
            regs[0x00..0x04].copy_from_slice(&(port0 as u32).to_le_bytes());
            regs[0x04..0x08].copy_from_slice(&(port1 as u32).to_le_bytes());
            regs[0x08..0x10].fill(0);
            regs[offset::RECEIVE_TIME_UNIT..offset::RECEIVE_TIME_UNIT + 8]
                .copy_from_slice(&port0.to_le_bytes());
        }
        if touches(offset::SYSTEM_TIME_OFFSET, 8) || touches(offset::SYSTEM_TIME_DELAY, 4) {
            self.last = None;
        }
        if touches(offset::SPEED_COUNTER_START, 2) {
            self.correction_ns = 0;
            self.rate_ppb = 0;
            self.last = None;
            self.record(regs, 0);
        }
        if start == offset::SYSTEM_TIME && (data.len() == 8 || data.len() == 4) {
            self.control(regs, data, passage.port0_ns);
        }
    }

    /// ETG.1000.4 6.8.3: one step of the time control loop for a written system time.
    fn control(&mut self, regs: &mut [u8], data: &[u8], host_ns: u64) {
        let delay = u64::from(u32_at(regs, offset::SYSTEM_TIME_DELAY));
        let local = self.system_time(regs, host_ns);
        // The rate correction so far becomes part of the correction; the rate runs on from now.
        let elapsed = i128::from(host_ns.saturating_sub(self.since_ns));
        self.correction_ns += (elapsed * i128::from(self.rate_ppb) / 1_000_000_000) as i64;
        self.since_ns = host_ns;
        let difference = if data.len() == 8 {
            let received = u64::from_le_bytes(data.try_into().expect("8 bytes"));
            local.wrapping_sub(received.wrapping_add(delay)) as i64
        } else {
            // A 32-bit DC compares the low 32 bits.
            let received = u32::from_le_bytes(data.try_into().expect("4 bytes"));
            i64::from((local as u32).wrapping_sub(received.wrapping_add(delay as u32)) as i32)
        };
        if let Some((left, when)) = self.last
            && host_ns > when
        {
            let dt = i128::from(host_ns - when);
            let rate_error = (i128::from(difference - left) * 1_000_000_000 / dt)
                .clamp(-i128::from(MAX_RATE_PPB), i128::from(MAX_RATE_PPB))
                as i64;
            self.rate_ppb = (self.rate_ppb - rate_error / 4).clamp(-MAX_RATE_PPB, MAX_RATE_PPB);
        }
        // A quarter, rounded to the nearest ns (a truncated quarter would leave up to 3 ns).
        let step = ((difference + 2 * difference.signum()) / 4).clamp(-MAX_STEP_NS, MAX_STEP_NS);
        self.correction_ns -= step;
        self.last = Some((difference - step, host_ns));
        self.record(regs, difference);
    }

    /// Stores `difference` in 0x092C (bit 31: the local copy is smaller) and the rate
    /// correction in 0x0932.
    fn record(&self, regs: &mut [u8], difference: i64) {
        let magnitude = difference.unsigned_abs().min(0x7FFF_FFFF) as u32;
        let value = if difference < 0 {
            magnitude | 0x8000_0000
        } else {
            magnitude
        };
        regs[offset::SYSTEM_TIME_DIFFERENCE..offset::SYSTEM_TIME_DIFFERENCE + 4]
            .copy_from_slice(&value.to_le_bytes());
        let speed = (self.rate_ppb / 100).clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16;
        regs[offset::SPEED_COUNTER_DIFF..offset::SPEED_COUNTER_DIFF + 2]
            .copy_from_slice(&speed.to_le_bytes());
    }
}

/// Decodes a system time difference register (0x092C): bit 31 set means negative.
pub fn decode_difference(value: u32) -> i64 {
    let magnitude = i64::from(value & 0x7FFF_FFFF);
    if value & 0x8000_0000 != 0 {
        -magnitude
    } else {
        magnitude
    }
}

/// Copies `value` (a register at block offset `at`) into `buf`, a read from block offset
/// `start`, where they overlap.
fn put(buf: &mut [u8], start: usize, at: usize, value: &[u8]) {
    for (i, byte) in value.iter().enumerate() {
        if let Some(slot) = (at + i).checked_sub(start).and_then(|j| buf.get_mut(j)) {
            *slot = *byte;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn block() -> Vec<u8> {
        let mut regs = vec![0u8; BLOCK_BYTES];
        DcUnit::reset(&mut regs);
        regs
    }

    fn at(host_ns: u64) -> Passage {
        Passage {
            port0_ns: host_ns,
            port1_ns: None,
        }
    }

    #[test]
    fn local_clocks_differ_by_position() {
        let clocks: Vec<_> = (0..6).map(LocalClock::of_position).collect();
        let drifts: Vec<_> = clocks.iter().map(|c| c.drift_ppb / 1000).collect();
        assert_eq!(drifts, [-27, 35, 16, -3, -22, 40]);
        let one_second = 1_000_000_000;
        assert_eq!(
            clocks[1].at(one_second) - clocks[1].offset_ns as u64,
            one_second + 35_000
        );
    }

    #[test]
    fn the_latch_records_port_times_in_local_time() {
        let mut unit = DcUnit::new(LocalClock::of_position(1));
        let mut regs = block();
        let passage = Passage {
            port0_ns: 5_000,
            port1_ns: Some(7_000),
        };
        unit.after_write(&mut regs, 0, &[0; 4], passage);
        let clock = unit.clock();
        assert_eq!(u32_at(&regs, 0), clock.at(5_000) as u32);
        assert_eq!(u32_at(&regs, 4), clock.at(7_000) as u32);
        assert_eq!(u64_at(&regs, offset::RECEIVE_TIME_UNIT), clock.at(5_000));
    }

    #[test]
    fn the_control_loop_follows_a_drifting_reference() {
        // The follower's clock runs 75 ppm faster than the reference's.
        let reference = LocalClock {
            offset_ns: 0,
            drift_ppb: -35_000,
        };
        let mut unit = DcUnit::new(LocalClock {
            offset_ns: 3_000,
            drift_ppb: 40_000,
        });
        let mut regs = block();
        let mut host = 1_000_000_000u64;
        let mut differences = Vec::new();
        for _ in 0..400 {
            host += 100_000;
            let time = reference.at(host);
            unit.after_write(
                &mut regs,
                offset::SYSTEM_TIME,
                &time.to_le_bytes(),
                at(host),
            );
            differences.push(decode_difference(u32_at(
                &regs,
                offset::SYSTEM_TIME_DIFFERENCE,
            )));
        }
        assert!(differences[0] > 2_900, "{differences:?}");
        let last = &differences[differences.len() - 50..];
        assert!(last.iter().all(|d| d.abs() <= 2), "{last:?}");
        // The rate correction found the 75 ppm, to the 10 ppm that 1 ns in 100 us resolves.
        let speed = i16::from_le_bytes([regs[0x32], regs[0x33]]);
        assert!((speed + 750).abs() <= 100, "{speed}");
    }

    #[test]
    fn the_next_sync0_pulse_is_read_back_once_active() {
        let unit = DcUnit::new(LocalClock {
            offset_ns: 0,
            drift_ppb: 0,
        });
        let mut regs = block();
        regs[offset::START_TIME..offset::START_TIME + 8].copy_from_slice(&1_000u64.to_le_bytes());
        regs[offset::SYNC0_CYCLE..offset::SYNC0_CYCLE + 4].copy_from_slice(&300u32.to_le_bytes());
        let mut buf = [0u8; 8];
        buf.copy_from_slice(&regs[offset::START_TIME..offset::START_TIME + 8]);
        unit.overlay_read(&regs, offset::START_TIME, &mut buf, at(1_500));
        assert_eq!(
            u64::from_le_bytes(buf),
            1_000,
            "not active: the start time as written"
        );
        regs[offset::SYNC_ACTIVATION] = 0b11;
        unit.overlay_read(&regs, offset::START_TIME, &mut buf, at(1_500));
        assert_eq!(u64::from_le_bytes(buf), 1_600);
    }
}
