//! The emulated segment: the rig file's SubDevices in a line, each answering the datagrams
//! of a frame as it passes (ETG.1000.4 5.3, 5.4), the simulated plant behind their terminals.
//!
//! Addressing: auto-increment (APxx, ARMW) addresses the SubDevice that sees position 0, each
//! SubDevice incrementing the position on the way; configured (FPxx, FRMW) the one whose
//! station address (0x0010) matches; broadcast (Bxx) all, BRD ORing their data; logical
//! (Lxx) through each SubDevice's FMMUs.
//!
//! Working counter (ETG.1000.4 Table 16), per SubDevice that takes part: read +1, write +1,
//! read-write +1 for the read and +2 for the write. An LRW thus expects, per SubDevice, +1
//! when it has inputs and +2 when it has outputs ([`Segment::expected_lrw_wkc`]).
//!
//! Coupling to the plant: each frame with an LRW (a cyclic frame) while a SubDevice is in
//! SAFE-OP or OP takes the outputs from the frame into the SubDevices, decodes the outputs of
//! the SubDevices in OP into an [`OutputImage`] (the others hold their outputs at zero, their
//! safe state), steps the plant one period ([`Bus::send`]), reads its sensors
//! ([`Bus::receive`]), encodes the [`InputImage`] into the SubDevices' inputs and puts those
//! into the frame. The plant steps once per cyclic frame, on its first LRW.
//!
//! Time: a frame reaches the segment at the host's `CLOCK_MONOTONIC` when [`Segment::answer`]
//! is called, then takes [`HOP_NS`] through each SubDevice and its cable, out along the line
//! and back. The DC units ([`crate::dc`]) see the frame at those instants; every datagram of
//! a frame passes a SubDevice at the same instant.

use exo_drivers::{Bus, InputImage, OutputImage, VirtualBus};
use exo_rig::{BusConfig, Rig, SubDeviceConfig};
use exo_sim::SimError;

use crate::dc::{self, LocalClock, Passage};
use crate::esc::{AlState, Esc, al_status_code};
use crate::faults::{Fault, IdentityField};
use crate::frame::{self, Command, Datagram, FrameError};
use crate::sii::{self, SiiImage};
use crate::terminals;

/// A frame's delay through one SubDevice and the cable to the next, each way, ns.
pub const HOP_NS: u64 = 500;

/// Why a segment cannot be built from a rig.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SegmentError {
    /// The rig's `[bus]` is not `kind = "ethercat"`.
    #[error("the rig's [bus] is not kind = \"ethercat\": there is no segment to emulate")]
    NotEtherCat,
    /// The rig's segment has no SubDevices.
    #[error("the rig's segment has no [[bus.subdevices]]")]
    NoSubDevices,
    /// The plant of `[sim]` cannot be built.
    #[error("the plant behind the segment: {0}")]
    Sim(#[from] SimError),
}

/// One SubDevice of the segment: what the rig file says it is, and its controller.
#[derive(Debug, Clone)]
pub struct SubDevice {
    /// The rig file's entry.
    pub config: SubDeviceConfig,
    /// Its ESC.
    pub esc: Esc,
}

/// What became of a frame given to [`Segment::answer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Answer {
    /// The frame was processed in place: send it back.
    Reply,
    /// The frame is lost (an injected `drop`): send nothing.
    Lost,
    /// The link has just gone down (an injected `link-down`): send nothing, now or later.
    LinkDown,
    /// The link is down: send nothing.
    Silent,
}

/// Counts of what the segment did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Frames answered.
    pub frames_answered: u64,
    /// Cyclic frames (with an LRW) received, lost ones included.
    pub cyclic_frames: u64,
    /// Frames lost to an injected `drop` or to the link being down.
    pub frames_lost: u64,
    /// Frames answered with an injected low working counter.
    pub frames_low_wkc: u64,
    /// Injected faults that have taken effect (each `drop`/`wkc` once, at its first frame).
    pub faults_injected: u64,
}

/// The emulated segment and the plant behind it.
#[derive(Debug)]
pub struct Segment {
    subdevices: Vec<SubDevice>,
    bus: VirtualBus,
    input: InputImage,
    output: OutputImage,
    faults: Vec<Fault>,
    estop_open: bool,
    link_down: bool,
    stats: Stats,
}

impl Segment {
    /// The segment of `rig`'s `[[bus.subdevices]]` with `rig`'s `[sim]` behind it, all
    /// SubDevices in INIT. `faults` are injected as their cycles come (`identity:` ones at
    /// once).
    ///
    /// # Errors
    /// [`SegmentError`] when the rig's bus is not EtherCAT, has no SubDevices, or its plant
    /// cannot be built.
    pub fn new(rig: &Rig, faults: &[Fault]) -> Result<Segment, SegmentError> {
        let BusConfig::EtherCat(bus) = &rig.bus else {
            return Err(SegmentError::NotEtherCat);
        };
        if bus.subdevices.is_empty() {
            return Err(SegmentError::NoSubDevices);
        }
        let count = bus.subdevices.len();
        let subdevices = bus
            .subdevices
            .iter()
            .enumerate()
            .map(|(index, config)| {
                let mut identity = config.identity;
                for fault in faults {
                    if let Fault::Identity {
                        position,
                        field,
                        value,
                    } = *fault
                        && position == config.position
                    {
                        match field {
                            IdentityField::Vendor => identity.vendor_id = value,
                            IdentityField::Product => identity.product_code = value,
                            IdentityField::Revision => identity.revision = value,
                        }
                    }
                }
                let esc = Esc::new(
                    SiiImage::new(config, identity),
                    sii::sync_managers(&config.terminal),
                    index + 1 == count,
                    LocalClock::of_position(config.position),
                );
                SubDevice {
                    config: config.clone(),
                    esc,
                }
            })
            .collect();
        let identity_faults = faults
            .iter()
            .filter(|f| matches!(f, Fault::Identity { .. }))
            .count() as u64;
        Ok(Segment {
            subdevices,
            bus: VirtualBus::new(rig)?,
            input: InputImage::default(),
            output: OutputImage::default(),
            faults: faults.to_vec(),
            estop_open: false,
            link_down: false,
            stats: Stats {
                faults_injected: identity_faults,
                ..Stats::default()
            },
        })
    }

    /// The SubDevices, index = position.
    pub fn subdevices(&self) -> &[SubDevice] {
        &self.subdevices
    }

    /// What the segment has done so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// The outputs last sent to the plant.
    pub fn output_image(&self) -> &OutputImage {
        &self.output
    }

    /// The inputs last read from the plant.
    pub fn input_image(&self) -> &InputImage {
        &self.input
    }

    /// The working counter a whole-segment LRW returns with every SubDevice in SAFE-OP or
    /// OP: per SubDevice +1 with inputs (read) and +2 with outputs (write).
    pub fn expected_lrw_wkc(&self) -> u16 {
        self.subdevices
            .iter()
            .map(|sd| {
                u16::from(sd.config.terminal.input_bytes() > 0)
                    + 2 * u16::from(sd.config.terminal.output_bytes() > 0)
            })
            .sum()
    }

    /// Processes `frame` (a whole Ethernet frame) as the segment would: each datagram
    /// answered by the SubDevices, working counters and auto-increment positions updated, the
    /// source MAC marked as returned. The caller sends the frame back on
    /// [`Answer::Reply`].
    ///
    /// # Errors
    /// [`FrameError`] when the frame is not an EtherCAT frame of datagrams; it is left as it
    /// was and should be dropped.
    pub fn answer(&mut self, frame: &mut [u8]) -> Result<Answer, FrameError> {
        self.answer_at(frame, dc::monotonic_ns())
    }

    /// [`Segment::answer`] for a frame reaching the segment at host time `host_ns`
    /// (`CLOCK_MONOTONIC`, ns).
    ///
    /// # Errors
    /// As [`Segment::answer`].
    pub fn answer_at(&mut self, frame: &mut [u8], host_ns: u64) -> Result<Answer, FrameError> {
        if self.link_down {
            self.stats.frames_lost += 1;
            return Ok(Answer::Silent);
        }
        let datagrams = frame::parse(frame)?;
        let cyclic = datagrams.iter().any(|d| d.command == Command::Lrw);
        let mut low_wkc = false;
        if cyclic {
            let cycle = self.stats.cyclic_frames;
            self.stats.cyclic_frames += 1;
            match self.apply_faults(cycle) {
                Some(answer) => {
                    self.stats.frames_lost += 1;
                    return Ok(answer);
                }
                None => low_wkc = self.low_wkc_at(cycle),
            }
        }
        self.set_passages(host_ns);
        let mut stepped = false;
        for datagram in &datagrams {
            let mut wkc = match datagram.command {
                Command::Nop => 0,
                Command::Lrd | Command::Lwr | Command::Lrw => {
                    let step = datagram.command == Command::Lrw && !stepped;
                    stepped |= step;
                    self.logical(frame, datagram, step)
                }
                _ => self.physical(frame, datagram),
            };
            if low_wkc && datagram.command == Command::Lrw {
                // As if one SubDevice had not taken part.
                wkc = wkc.saturating_sub(1);
            }
            let total = frame::wkc(frame, datagram).wrapping_add(wkc);
            frame::set_wkc(frame, datagram, total);
        }
        if low_wkc {
            self.stats.frames_low_wkc += 1;
        }
        frame::mark_returned(frame);
        self.stats.frames_answered += 1;
        Ok(Answer::Reply)
    }

    /// When the frame reaching the line at `host_ns` passes each SubDevice: position `i` at
    /// `i` hops on the way out, back into its port 1 at `2 (n - 1) - i` hops (n SubDevices).
    fn set_passages(&mut self, host_ns: u64) {
        let last = self.subdevices.len() as u64 - 1;
        for (i, sd) in self.subdevices.iter_mut().enumerate() {
            let i = i as u64;
            sd.esc.set_passage(Passage {
                port0_ns: host_ns + i * HOP_NS,
                port1_ns: (i < last).then(|| host_ns + (2 * last - i) * HOP_NS),
            });
        }
    }

    /// Faults taking effect at `cycle`; `Some` when the frame is not to be answered.
    fn apply_faults(&mut self, cycle: u64) -> Option<Answer> {
        let mut answer = None;
        for fault in self.faults.clone() {
            match fault {
                Fault::LinkDown { at_cycle } if at_cycle == cycle => {
                    self.link_down = true;
                    self.stats.faults_injected += 1;
                    answer = Some(Answer::LinkDown);
                }
                Fault::LeaveOp { at_cycle, position } if at_cycle == cycle => {
                    if let Some(sd) = self.subdevices.get_mut(usize::from(position)) {
                        sd.esc.fall_to(AlState::SafeOp, al_status_code::SM_WATCHDOG);
                    }
                    self.stats.faults_injected += 1;
                }
                Fault::EStop { at_cycle } if at_cycle == cycle => {
                    self.estop_open = true;
                    self.stats.faults_injected += 1;
                }
                Fault::Drop { at_cycle, frames }
                    if (at_cycle..at_cycle + frames).contains(&cycle) =>
                {
                    if cycle == at_cycle {
                        self.stats.faults_injected += 1;
                    }
                    answer = answer.or(Some(Answer::Lost));
                }
                _ => {}
            }
        }
        answer
    }

    fn low_wkc_at(&mut self, cycle: u64) -> bool {
        let mut low = false;
        for fault in &self.faults {
            if let Fault::WorkingCounter { at_cycle, frames } = *fault
                && (at_cycle..at_cycle + frames).contains(&cycle)
            {
                if cycle == at_cycle {
                    self.stats.faults_injected += 1;
                }
                low = true;
            }
        }
        low
    }

    /// A physical datagram passing every SubDevice in turn; returns the working counter it
    /// adds.
    fn physical(&mut self, frame: &mut [u8], datagram: &Datagram) -> u16 {
        let data_range = datagram.data_offset()..datagram.wkc_offset();
        let ado = datagram.ado();
        let mut adp = datagram.adp();
        let mut wkc = 0u16;
        for sd in &mut self.subdevices {
            let data = &mut frame[data_range.clone()];
            let addressed = match datagram.command {
                Command::Aprd | Command::Apwr | Command::Aprw | Command::Armw => adp == 0,
                Command::Fprd | Command::Fpwr | Command::Fprw | Command::Frmw => {
                    adp == sd.esc.station_address()
                }
                _ => true,
            };
            match (datagram.command, addressed) {
                (Command::Aprd | Command::Fprd, true) | (Command::Armw | Command::Frmw, true) => {
                    wkc += u16::from(sd.esc.read(ado, data));
                }
                (Command::Armw | Command::Frmw, false) => {
                    wkc += u16::from(sd.esc.write(ado, data));
                }
                (Command::Apwr | Command::Fpwr | Command::Bwr, true) => {
                    wkc += u16::from(sd.esc.write(ado, data));
                }
                (Command::Aprw | Command::Fprw, true) => {
                    let incoming = data.to_vec();
                    wkc += u16::from(sd.esc.read(ado, data));
                    wkc += 2 * u16::from(sd.esc.write(ado, &incoming));
                }
                (Command::Brd, _) => {
                    let mut own = vec![0u8; data.len()];
                    if sd.esc.read(ado, &mut own) {
                        data.iter_mut().zip(&own).for_each(|(d, o)| *d |= o);
                        wkc += 1;
                    }
                }
                (Command::Brw, _) => {
                    let incoming = data.to_vec();
                    let mut own = vec![0u8; data.len()];
                    if sd.esc.read(ado, &mut own) {
                        data.iter_mut().zip(&own).for_each(|(d, o)| *d |= o);
                        wkc += 1;
                    }
                    wkc += 2 * u16::from(sd.esc.write(ado, &incoming));
                }
                _ => {}
            }
            // Auto-increment and broadcast datagrams leave each SubDevice with ADP + 1.
            if matches!(
                datagram.command,
                Command::Aprd
                    | Command::Apwr
                    | Command::Aprw
                    | Command::Armw
                    | Command::Brd
                    | Command::Bwr
                    | Command::Brw
            ) {
                adp = adp.wrapping_add(1);
            }
        }
        frame::set_adp(frame, datagram, adp);
        wkc
    }

    /// A logical datagram: first every SubDevice takes its outputs, then (`step`) the plant
    /// runs one period, then every SubDevice gives its inputs. Returns the working counter it
    /// adds.
    fn logical(&mut self, frame: &mut [u8], datagram: &Datagram, step: bool) -> u16 {
        let data_range = datagram.data_offset()..datagram.wkc_offset();
        let address = datagram.logical_address();
        let (reads, writes) = match datagram.command {
            Command::Lrd => (true, false),
            Command::Lwr => (false, true),
            _ => (true, true),
        };
        let mut wkc = 0u16;
        if writes {
            // LWR counts +1, LRW +2 per SubDevice written.
            let per_write = if reads { 2 } else { 1 };
            for sd in &mut self.subdevices {
                if sd.esc.logical_write(address, &frame[data_range.clone()]) {
                    wkc += per_write;
                }
            }
        }
        if step {
            self.step_plant();
        }
        if reads {
            for sd in &self.subdevices {
                if sd.esc.logical_read(address, &mut frame[data_range.clone()]) {
                    wkc += 1;
                }
            }
        }
        wkc
    }

    /// One period of the plant, when any SubDevice is in SAFE-OP or OP.
    fn step_plant(&mut self) {
        let running = self
            .subdevices
            .iter()
            .any(|sd| matches!(sd.esc.al_state().0, Some(AlState::SafeOp | AlState::Op)));
        if !running {
            return;
        }
        let mut output = OutputImage::default();
        for sd in &self.subdevices {
            if sd.esc.al_state() == (Some(AlState::Op), false) {
                terminals::decode_outputs(&sd.config.terminal, sd.esc.outputs(), &mut output);
            }
        }
        self.output = output;
        // The virtual bus never fails (its errors exist for real buses).
        let _ = self.bus.send(&self.output);
        let _ = self.bus.receive(&mut self.input);
        let estop_closed = !self.estop_open;
        for sd in &mut self.subdevices {
            terminals::encode_inputs(
                &sd.config.terminal,
                &self.input,
                estop_closed,
                sd.esc.inputs_mut(),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::esc::register;

    fn segment(faults: &[Fault]) -> Segment {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../config/rigs/upper-limb-pam-3dof-ethercat.toml");
        let rig = Rig::load(&path, &[]).unwrap();
        Segment::new(&rig, faults).unwrap()
    }

    /// Sends one datagram through the segment, returns (data, working counter, ADP).
    fn one(
        segment: &mut Segment,
        command: Command,
        address: [u8; 4],
        data: &[u8],
    ) -> (Vec<u8>, u16, u16) {
        let mut frame = frame::build(&[(command, 0, address, data)]);
        assert_eq!(segment.answer(&mut frame), Ok(Answer::Reply));
        let datagram = frame::parse(&frame).unwrap()[0];
        let data = frame[datagram.data_offset()..datagram.wkc_offset()].to_vec();
        (data, frame::wkc(&frame, &datagram), datagram.adp())
    }

    fn physical(adp: u16, ado: u16) -> [u8; 4] {
        let [a, b] = adp.to_le_bytes();
        let [c, d] = ado.to_le_bytes();
        [a, b, c, d]
    }

    #[test]
    fn broadcasts_count_every_subdevice_and_or_their_data() {
        let mut segment = segment(&[]);
        let (data, wkc, adp) = one(
            &mut segment,
            Command::Brd,
            physical(0, register::TYPE),
            &[0],
        );
        assert_eq!((data[0], wkc, adp), (0x11, 6, 6));
        let (_, wkc, _) = one(&mut segment, Command::Bwr, physical(0, 0x0600), &[0; 16]);
        assert_eq!(wkc, 6);
        let (_, wkc, _) = one(&mut segment, Command::Bwr, physical(0, 0x0910), &[0; 8]);
        assert_eq!(wkc, 6, "every SubDevice has a DC unit");
    }

    #[test]
    fn auto_increment_addresses_by_position_and_configured_by_station_address() {
        let mut segment = segment(&[]);
        // Position 2 is addressed by ADP = -2; each SubDevice increments it on the way.
        let (_, wkc, adp) = one(
            &mut segment,
            Command::Apwr,
            physical(2u16.wrapping_neg(), register::STATION_ADDRESS),
            &0x1002u16.to_le_bytes(),
        );
        assert_eq!((wkc, adp), (1, 4));
        assert_eq!(segment.subdevices()[2].esc.station_address(), 0x1002);
        let (data, wkc, _) = one(
            &mut segment,
            Command::Fprd,
            physical(0x1002, register::AL_STATUS),
            &[0, 0],
        );
        assert_eq!((data, wkc), (vec![0x01, 0x00], 1));
        let (_, wkc, _) = one(
            &mut segment,
            Command::Fprd,
            physical(0x1009, register::AL_STATUS),
            &[0, 0],
        );
        assert_eq!(wkc, 0, "no such station");
        // Read-write: +1 read, +2 write.
        let (data, wkc, _) = one(
            &mut segment,
            Command::Fprw,
            physical(0x1002, register::STATION_ADDRESS),
            &0x1002u16.to_le_bytes(),
        );
        assert_eq!((data, wkc), (0x1002u16.to_le_bytes().to_vec(), 3));
        // ARMW: the addressed one reads (+1), the 5 others write (+1 each).
        let (data, wkc, _) = one(
            &mut segment,
            Command::Armw,
            physical(2u16.wrapping_neg(), register::STATION_ADDRESS),
            &[0, 0],
        );
        assert_eq!((data, wkc), (0x1002u16.to_le_bytes().to_vec(), 6));
    }

    #[test]
    fn logical_datagrams_count_nothing_before_safe_op() {
        let mut segment = segment(&[]);
        let (_, wkc, _) = one(&mut segment, Command::Lrw, [0; 4], &[0; 16]);
        assert_eq!(wkc, 0);
        assert_eq!(segment.stats().cyclic_frames, 1);
        assert_eq!(segment.expected_lrw_wkc(), 6);
    }

    #[test]
    fn a_dropped_cycle_is_not_answered() {
        let mut segment = segment(&[Fault::Drop {
            at_cycle: 1,
            frames: 1,
        }]);
        for (cycle, expected) in [Answer::Reply, Answer::Lost, Answer::Reply]
            .into_iter()
            .enumerate()
        {
            let mut frame = frame::build(&[(Command::Lrw, cycle as u8, [0; 4], &[0; 4])]);
            assert_eq!(segment.answer(&mut frame), Ok(expected), "cycle {cycle}");
        }
        // Acyclic frames do not count as cycles.
        let mut frame = frame::build(&[(Command::Brd, 9, [0; 4], &[0])]);
        assert_eq!(segment.answer(&mut frame), Ok(Answer::Reply));
        assert_eq!(segment.stats().cyclic_frames, 3);
    }
}
