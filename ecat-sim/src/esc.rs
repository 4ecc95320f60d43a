//! One emulated SubDevice: an EtherCAT SubDevice Controller's (ESC) memory as the
//! MainDevice sees it (ETG.1000.4 6, register map after the ET1100 datasheet), the AL state
//! machine the SubDevice's application would run (ETG.1000.6 6.4), and the SII EEPROM
//! interface.
//!
//! Memory: registers 0x0000-0x0FFF, process RAM 0x1000-0x1FFF. Registers with behaviour:
//!
//! | address | register | here |
//! |---|---|---|
//! | 0x0000-0x0009 | type, revision, build, FMMU/SM count, RAM size, ports, features | read-only; DC with 64-bit time and SYNC |
//! | 0x0010 | configured station address | read-write |
//! | 0x0012 | configured station alias | read-only, from SII word 4 |
//! | 0x0110 | DL status | read-only: port 0 open, port 1 open unless last |
//! | 0x0120 | AL control | a write requests a state |
//! | 0x0130, 0x0134 | AL status, AL status code | read-only |
//! | 0x0500-0x050F | SII EEPROM interface | owner, control/status, address, 8-byte data |
//! | 0x0600-0x06FF | 16 FMMUs | byte-granular logical mapping |
//! | 0x0800-0x087F | 16 sync managers | a process-data SM gates its FMMU's access |
//! | 0x0900-0x09FF | distributed clocks | [`crate::dc`]: local clock, time control loop, SYNC0 registers |
//!
//! The AL state machine (ETG.1000.6 Figure 10), without Bootstrap:
//!
//! ```text
//!        +------+   PRE-OP   +--------+  SAFE-OP (SMs checked)  +---------+   OP   +----+
//!        | INIT | ---------> | PRE-OP | ----------------------> | SAFE-OP | -----> | OP |
//!        +------+ <--------- +--------+ <---------------------- +---------+ <----- +----+
//!           ^        INIT                       PRE-OP                     SAFE-OP    |
//!           +---------------------- INIT (from any state) ------------------------------+
//! ```
//!
//! A refused request leaves the state and sets the error flag (AL status bit 4) with a code
//! in 0x0134 (ETG.1000.6 Table 11); the error stays until a request with the acknowledge bit
//! (AL control bit 4).

use crate::dc::{self, DcUnit, LocalClock, Passage};
use crate::sii::{SiiImage, SyncManagerLayout, SyncManagerType};

/// Bytes of ESC memory: registers and process RAM.
pub const MEMORY_BYTES: usize = 0x2000;

/// ESC register addresses (ETG.1000.4 Table 31 onward).
pub mod register {
    /// ESC type (1 byte).
    pub const TYPE: u16 = 0x0000;
    /// FMMUs supported (1 byte).
    pub const FMMU_COUNT: u16 = 0x0004;
    /// Sync managers supported (1 byte).
    pub const SM_COUNT: u16 = 0x0005;
    /// Process RAM, KiB (1 byte).
    pub const RAM_SIZE: u16 = 0x0006;
    /// Port descriptor (1 byte).
    pub const PORT_DESCRIPTOR: u16 = 0x0007;
    /// ESC features supported (2 bytes).
    pub const FEATURES: u16 = 0x0008;
    /// Configured station address (2 bytes).
    pub const STATION_ADDRESS: u16 = 0x0010;
    /// Configured station alias (2 bytes).
    pub const STATION_ALIAS: u16 = 0x0012;
    /// DL status (2 bytes).
    pub const DL_STATUS: u16 = 0x0110;
    /// AL control (2 bytes).
    pub const AL_CONTROL: u16 = 0x0120;
    /// AL status (2 bytes).
    pub const AL_STATUS: u16 = 0x0130;
    /// AL status code (2 bytes).
    pub const AL_STATUS_CODE: u16 = 0x0134;
    /// SII EEPROM configuration: owner (1 byte) and PDI access state (1 byte).
    pub const SII_CONFIG: u16 = 0x0500;
    /// SII EEPROM control/status (2 bytes).
    pub const SII_CONTROL: u16 = 0x0502;
    /// SII EEPROM word address (4 bytes).
    pub const SII_ADDRESS: u16 = 0x0504;
    /// SII EEPROM data (8 bytes on read, 2 on write).
    pub const SII_DATA: u16 = 0x0508;
    /// First FMMU (16 bytes each).
    pub const FMMU_BASE: u16 = 0x0600;
    /// First sync manager (8 bytes each).
    pub const SM_BASE: u16 = 0x0800;
    /// First distributed-clock register.
    pub const DC_FIRST: u16 = 0x0900;
    /// Last distributed-clock register.
    pub const DC_LAST: u16 = 0x09FF;
    /// DC system time (8 bytes).
    pub const DC_SYSTEM_TIME: u16 = 0x0910;
    /// DC system time difference (4 bytes, sign and magnitude).
    pub const DC_SYSTEM_TIME_DIFFERENCE: u16 = 0x092C;
}

/// ESC features (0x0008, ETG.1000.4 Table 31): distributed clocks (bit 2) with 64-bit
/// system time (bit 3) and the enhanced DC SYNC activation 0x0981-0x0984 (bit 8).
const FEATURES_DC: u16 = (1 << 2) | (1 << 3) | (1 << 8);

/// Number of FMMUs and of sync managers.
pub const FMMUS: usize = 16;

/// AL states (ETG.1000.6 Table 9, AL control/status bits 0-3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum AlState {
    /// INIT.
    Init = 0x01,
    /// PRE-OPERATIONAL.
    PreOp = 0x02,
    /// BOOTSTRAP (not supported: a request is refused).
    Bootstrap = 0x03,
    /// SAFE-OPERATIONAL: inputs valid, outputs in their safe state.
    SafeOp = 0x04,
    /// OPERATIONAL.
    Op = 0x08,
}

impl AlState {
    /// The state of an AL control/status value's low nibble.
    pub fn from_code(code: u8) -> Option<AlState> {
        Some(match code & 0x0F {
            0x01 => AlState::Init,
            0x02 => AlState::PreOp,
            0x03 => AlState::Bootstrap,
            0x04 => AlState::SafeOp,
            0x08 => AlState::Op,
            _ => return None,
        })
    }
}

/// AL status codes (ETG.1000.6 Table 11) this emulation raises.
pub mod al_status_code {
    /// No error.
    pub const NO_ERROR: u16 = 0x0000;
    /// Invalid requested state change.
    pub const INVALID_STATE_CHANGE: u16 = 0x0011;
    /// Unknown requested state.
    pub const UNKNOWN_STATE: u16 = 0x0012;
    /// Bootstrap not supported.
    pub const BOOTSTRAP_NOT_SUPPORTED: u16 = 0x0013;
    /// Sync manager watchdog.
    pub const SM_WATCHDOG: u16 = 0x001B;
    /// Invalid output configuration.
    pub const INVALID_OUTPUT_CONFIGURATION: u16 = 0x001D;
    /// Invalid input configuration.
    pub const INVALID_INPUT_CONFIGURATION: u16 = 0x001E;
}

/// AL status/control error flag (bit 4): in status the error indication, in control the
/// acknowledge.
const AL_ERROR_BIT: u16 = 0x10;

/// SII control/status bits (ETG.1000.4 Table 49), as a u16 at 0x0502.
mod sii_bits {
    pub const WRITE_ENABLE: u16 = 1 << 0;
    pub const READ_SIZE_8_BYTES: u16 = 1 << 6;
    pub const READ: u16 = 1 << 8;
    pub const WRITE: u16 = 1 << 9;
    pub const RELOAD: u16 = 1 << 10;
    pub const COMMAND_ERROR: u16 = 1 << 13;
}

/// One emulated SubDevice's controller.
#[derive(Debug, Clone)]
pub struct Esc {
    memory: Vec<u8>,
    sii: SiiImage,
    process_sms: Vec<SyncManagerLayout>,
    dc: DcUnit,
    /// When the frame being processed passes this SubDevice.
    passage: Passage,
}

impl Esc {
    /// A SubDevice in INIT whose EEPROM holds `sii` and whose process data uses the sync
    /// managers `process_sms` (the same the SII declares). `last` closes its port 1 (the end
    /// of the line). Its DC unit's local clock is `clock`.
    pub fn new(
        sii: SiiImage,
        process_sms: Vec<SyncManagerLayout>,
        last: bool,
        clock: LocalClock,
    ) -> Esc {
        let mut esc = Esc {
            memory: vec![0; MEMORY_BYTES],
            sii,
            process_sms,
            dc: DcUnit::new(clock),
            passage: Passage::default(),
        };
        esc.memory[usize::from(register::TYPE)] = 0x11; // as an ET1100
        esc.memory[usize::from(register::FMMU_COUNT)] = FMMUS as u8;
        esc.memory[usize::from(register::SM_COUNT)] = FMMUS as u8;
        esc.memory[usize::from(register::RAM_SIZE)] = ((MEMORY_BYTES - 0x1000) / 1024) as u8;
        // Ports 0 and 1 E-bus, 2 and 3 not implemented.
        esc.memory[usize::from(register::PORT_DESCRIPTOR)] = 0b0000_1010;
        // Features 0x0008: FMMUs are byte-oriented; a DC unit with 64-bit time and SYNC.
        esc.set_u16(register::FEATURES, FEATURES_DC);
        DcUnit::reset(esc.dc_block_mut());
        esc.set_u16(register::STATION_ALIAS, esc.sii.word(4));
        // DL status: PDI operational, PDI watchdog reloaded, link and communication on port 0;
        // port 1 the same unless last, then closed (loop-back); ports 2 and 3 closed.
        let mut dl_status: u16 = 0x0001 | 0x0002 | 0x0010 | (0x02 << 8) | (0x50 << 8);
        dl_status |= if last {
            0x04 << 8
        } else {
            0x0020 | (0x08 << 8)
        };
        esc.set_u16(register::DL_STATUS, dl_status);
        esc.set_u16(register::AL_STATUS, AlState::Init as u16);
        esc.set_u16(register::SII_CONTROL, sii_bits::READ_SIZE_8_BYTES);
        esc
    }

    fn u16_at(&self, address: u16) -> u16 {
        let a = usize::from(address);
        u16::from_le_bytes([self.memory[a], self.memory[a + 1]])
    }

    fn set_u16(&mut self, address: u16, value: u16) {
        let a = usize::from(address);
        self.memory[a..a + 2].copy_from_slice(&value.to_le_bytes());
    }

    /// The configured station address (0x0010).
    pub fn station_address(&self) -> u16 {
        self.u16_at(register::STATION_ADDRESS)
    }

    /// The AL state and whether the error flag is set.
    pub fn al_state(&self) -> (Option<AlState>, bool) {
        let status = self.u16_at(register::AL_STATUS);
        (AlState::from_code(status as u8), status & AL_ERROR_BIT != 0)
    }

    /// The AL status code (0x0134).
    pub fn al_status_code(&self) -> u16 {
        self.u16_at(register::AL_STATUS_CODE)
    }

    /// The SII EEPROM.
    pub fn sii(&self) -> &SiiImage {
        &self.sii
    }

    /// Sets when the frame being processed passes this SubDevice: the DC unit's latches, time
    /// reads and control loop take their time from it.
    pub fn set_passage(&mut self, passage: Passage) {
        self.passage = passage;
    }

    /// The DC unit's local clock.
    pub fn local_clock(&self) -> LocalClock {
        self.dc.clock()
    }

    /// The DC system time difference (0x092C) the control loop last recorded, ns (positive:
    /// the local copy of the system time was ahead).
    pub fn dc_system_time_difference(&self) -> i64 {
        let a = usize::from(register::DC_SYSTEM_TIME_DIFFERENCE);
        let raw = u32::from_le_bytes(self.memory[a..a + 4].try_into().expect("4 bytes"));
        dc::decode_difference(raw)
    }

    /// The local copy of the DC system time at host time `host_ns`.
    pub fn dc_system_time(&self, host_ns: u64) -> u64 {
        self.dc.system_time(self.dc_block(), host_ns)
    }

    fn dc_block(&self) -> &[u8] {
        let start = usize::from(register::DC_FIRST);
        &self.memory[start..start + dc::BLOCK_BYTES]
    }

    fn dc_block_mut(&mut self) -> &mut [u8] {
        let start = usize::from(register::DC_FIRST);
        &mut self.memory[start..start + dc::BLOCK_BYTES]
    }

    /// Whether the SubDevice's process data takes part in logical datagrams: in SAFE-OP or
    /// OP without a pending error (its application has enabled the process-data SMs).
    pub fn exchanges_process_data(&self) -> bool {
        matches!(
            self.al_state(),
            (Some(AlState::SafeOp | AlState::Op), false)
        )
    }

    /// Falls back to `state` with the error flag and `code`, as the application does on a
    /// local error (e.g. 0x001B when the outputs' sync manager watchdog expires).
    pub fn fall_to(&mut self, state: AlState, code: u16) {
        self.set_u16(register::AL_STATUS, state as u16 | AL_ERROR_BIT);
        self.set_u16(register::AL_STATUS_CODE, code);
    }

    /// Whether `[address, address + len)` lies in memory the ESC implements.
    fn implemented(address: u16, len: usize) -> bool {
        usize::from(address) + len <= MEMORY_BYTES
    }

    /// The part of `[start, end)` in the DC block, as block offsets, if any.
    fn dc_part(start: usize, end: usize) -> Option<(usize, usize)> {
        let first = usize::from(register::DC_FIRST);
        let (from, to) = (start.max(first), end.min(first + dc::BLOCK_BYTES));
        (from < to).then(|| (from - first, to - first))
    }

    /// Physical read of `buf.len()` bytes from `address`. `false` (nothing read, no working
    /// counter) outside implemented memory.
    pub fn read(&self, address: u16, buf: &mut [u8]) -> bool {
        if !Esc::implemented(address, buf.len()) {
            return false;
        }
        let a = usize::from(address);
        buf.copy_from_slice(&self.memory[a..a + buf.len()]);
        if let Some((from, to)) = Esc::dc_part(a, a + buf.len()) {
            let in_buf = from + usize::from(register::DC_FIRST) - a;
            let part = &mut buf[in_buf..in_buf + (to - from)];
            self.dc
                .overlay_read(self.dc_block(), from, part, self.passage);
        }
        true
    }

    /// Physical write of `data` at `address`, with the registers' side effects (AL control,
    /// SII commands). Read-only bytes keep their value. `false` (nothing written, no working
    /// counter) outside implemented memory.
    pub fn write(&mut self, address: u16, data: &[u8]) -> bool {
        if !Esc::implemented(address, data.len()) {
            return false;
        }
        let start = usize::from(address);
        let end = start + data.len();
        let sii_control_before = self.u16_at(register::SII_CONTROL);
        for (offset, byte) in data.iter().enumerate() {
            let a = start + offset;
            if Esc::writable(a) {
                self.memory[a] = *byte;
            }
        }
        let touches = |register: u16, len: usize| {
            let r = usize::from(register);
            start < r + len && r < end
        };
        if touches(register::SII_CONTROL, 2) {
            let written = self.u16_at(register::SII_CONTROL);
            self.sii_command(sii_control_before, written);
        }
        if touches(register::AL_CONTROL, 2) {
            let request = self.u16_at(register::AL_CONTROL);
            self.request_state(request);
        }
        if let Some((from, to)) = Esc::dc_part(start, end) {
            let in_data = from + usize::from(register::DC_FIRST) - start;
            let part = &data[in_data..in_data + (to - from)];
            let block = usize::from(register::DC_FIRST);
            let regs = &mut self.memory[block..block + dc::BLOCK_BYTES];
            self.dc.after_write(regs, from, part, self.passage);
        }
        true
    }

    /// Bytes the MainDevice may not change: the ESC information, alias, DL status, AL status
    /// and code, the PDI side of the SII configuration.
    fn writable(address: usize) -> bool {
        let dc = usize::from(register::DC_FIRST)..usize::from(register::DC_FIRST) + dc::BLOCK_BYTES;
        if dc.contains(&address) {
            return DcUnit::writable(address - dc.start);
        }
        !matches!(address, 0x0000..=0x000F | 0x0012..=0x0013 | 0x0110..=0x0111
            | 0x0130..=0x0135 | 0x0501)
    }

    /// ETG.1000.4 6.4.3: a read copies 4 words from the address register into the data
    /// register; a write stores the data register's first word; a reload refreshes the alias.
    /// Commands complete at once (never busy). Refused (command error) while the PDI owns the
    /// EEPROM or, for a write, without the write-enable bit.
    fn sii_command(&mut self, before: u16, written: u16) {
        let mut status = (before & !0x0001) | (written & sii_bits::WRITE_ENABLE);
        status &= !(sii_bits::READ | sii_bits::WRITE | sii_bits::RELOAD | sii_bits::COMMAND_ERROR);
        status |= sii_bits::READ_SIZE_8_BYTES;
        let pdi_owns = self.memory[usize::from(register::SII_CONFIG)] & 0x01 != 0;
        let word = usize::from(self.u16_at(register::SII_ADDRESS));
        let command = written & (sii_bits::READ | sii_bits::WRITE | sii_bits::RELOAD);
        if command != 0 && pdi_owns {
            status |= sii_bits::COMMAND_ERROR;
        } else if command == sii_bits::READ {
            for i in 0..4 {
                let value = self.sii.word(word + i);
                self.set_u16(register::SII_DATA + 2 * i as u16, value);
            }
        } else if command == sii_bits::WRITE {
            if written & sii_bits::WRITE_ENABLE != 0 {
                let value = self.u16_at(register::SII_DATA);
                self.sii.set_word(word, value);
            } else {
                status |= sii_bits::COMMAND_ERROR;
            }
        } else if command == sii_bits::RELOAD {
            let alias = self.sii.word(4);
            self.set_u16(register::STATION_ALIAS, alias);
        } else if command != 0 {
            // More than one command bit at once.
            status |= sii_bits::COMMAND_ERROR;
        }
        self.set_u16(register::SII_CONTROL, status);
    }

    /// ETG.1000.6 6.4.1: handles a write of AL control.
    fn request_state(&mut self, request: u16) {
        let (current, error) = self.al_state();
        let acknowledge = request & AL_ERROR_BIT != 0;
        if error && !acknowledge {
            // The error indication stays, and the state with it, until acknowledged.
            return;
        }
        let current = current.unwrap_or(AlState::Init);
        let refuse = |esc: &mut Esc, code: u16| esc.fall_to(current, code);
        let Some(target) = AlState::from_code(request as u8) else {
            return refuse(self, al_status_code::UNKNOWN_STATE);
        };
        use AlState::*;
        let allowed = match (current, target) {
            (_, Bootstrap) => return refuse(self, al_status_code::BOOTSTRAP_NOT_SUPPORTED),
            (from, to) if from == to => true,
            (_, Init) => true,
            (Init, PreOp) => true,
            (PreOp | SafeOp | Op, PreOp) => true,
            (PreOp | SafeOp | Op, SafeOp) => true,
            (SafeOp | Op, Op) => true,
            _ => false,
        };
        if !allowed {
            return refuse(self, al_status_code::INVALID_STATE_CHANGE);
        }
        if current == PreOp
            && target == SafeOp
            && let Some(code) = self.check_process_data_sms()
        {
            return refuse(self, code);
        }
        self.set_u16(register::AL_STATUS, target as u16);
        self.set_u16(register::AL_STATUS_CODE, al_status_code::NO_ERROR);
    }

    /// PRE-OP -> SAFE-OP: every process-data sync manager must be where the SII says, as long
    /// as the PDOs, in the SII's direction, and enabled (ETG.1000.6 6.4.2.3).
    fn check_process_data_sms(&self) -> Option<u16> {
        for (index, layout) in self.process_sms.iter().enumerate() {
            let at = register::SM_BASE + 8 * index as u16;
            let start = self.u16_at(at);
            let length = self.u16_at(at + 2);
            let control = self.memory[usize::from(at) + 4];
            let enabled = self.memory[usize::from(at) + 6] & 0x01 != 0;
            let direction_ok = control & 0x0C == layout.control & 0x0C;
            if start != layout.start || length != layout.length_bytes || !enabled || !direction_ok {
                return Some(match layout.kind {
                    SyncManagerType::ProcessDataOutputs => {
                        al_status_code::INVALID_OUTPUT_CONFIGURATION
                    }
                    SyncManagerType::ProcessDataInputs => {
                        al_status_code::INVALID_INPUT_CONFIGURATION
                    }
                });
            }
        }
        None
    }

    /// Whether physical `address` lies in the buffer of an enabled sync manager.
    fn in_enabled_sm(&self, address: usize) -> bool {
        (0..FMMUS).any(|index| {
            let at = register::SM_BASE + 8 * index as u16;
            let start = usize::from(self.u16_at(at));
            let length = usize::from(self.u16_at(at + 2));
            let enabled = self.memory[usize::from(at) + 6] & 0x01 != 0;
            enabled && (start..start + length).contains(&address)
        })
    }

    /// The FMMU mappings overlapping `[logical, logical + len)`: (offset in the datagram,
    /// physical address, bytes, read, write) for each enabled FMMU (ETG.1000.4 Table 56).
    fn mappings(&self, logical: u32, len: usize) -> Vec<(usize, usize, usize, bool, bool)> {
        let mut found = Vec::new();
        for index in 0..FMMUS {
            let at = usize::from(register::FMMU_BASE) + 16 * index;
            let entry = &self.memory[at..at + 16];
            if entry[12] & 0x01 == 0 {
                continue;
            }
            let log_start = u64::from(u32::from_le_bytes([entry[0], entry[1], entry[2], entry[3]]));
            let length = u64::from(u16::from_le_bytes([entry[4], entry[5]]));
            let physical = usize::from(u16::from_le_bytes([entry[8], entry[9]]));
            let (read, write) = (entry[11] & 0x01 != 0, entry[11] & 0x02 != 0);
            let (dg_start, dg_end) = (u64::from(logical), u64::from(logical) + len as u64);
            let (from, to) = (log_start.max(dg_start), (log_start + length).min(dg_end));
            if from < to {
                found.push((
                    (from - dg_start) as usize,
                    physical + (from - log_start) as usize,
                    (to - from) as usize,
                    read,
                    write,
                ));
            }
        }
        found
    }

    /// The write half of a logical datagram (LWR, LRW): copies the datagram's bytes that
    /// write-enabled FMMUs map into enabled sync managers. `true` when any byte was taken.
    pub fn logical_write(&mut self, logical: u32, data: &[u8]) -> bool {
        if !self.exchanges_process_data() {
            return false;
        }
        let mut taken = false;
        for (offset, physical, len, _, write) in self.mappings(logical, data.len()) {
            for i in 0..len {
                if write && physical + i < MEMORY_BYTES && self.in_enabled_sm(physical + i) {
                    self.memory[physical + i] = data[offset + i];
                    taken = true;
                }
            }
        }
        taken
    }

    /// The read half of a logical datagram (LRD, LRW): puts the bytes that read-enabled FMMUs
    /// map from enabled sync managers into the datagram. `true` when any byte was given.
    pub fn logical_read(&self, logical: u32, data: &mut [u8]) -> bool {
        if !self.exchanges_process_data() {
            return false;
        }
        let mut given = false;
        for (offset, physical, len, read, _) in self.mappings(logical, data.len()) {
            for i in 0..len {
                if read && physical + i < MEMORY_BYTES && self.in_enabled_sm(physical + i) {
                    data[offset + i] = self.memory[physical + i];
                    given = true;
                }
            }
        }
        given
    }

    /// The process RAM of the outputs' sync manager (what the MainDevice last wrote), empty
    /// for a SubDevice without outputs.
    pub fn outputs(&self) -> &[u8] {
        self.buffer(SyncManagerType::ProcessDataOutputs)
            .map(|r| &self.memory[r])
            .unwrap_or(&[])
    }

    /// The process RAM of the inputs' sync manager (what the MainDevice reads next), empty
    /// for a SubDevice without inputs.
    pub fn inputs_mut(&mut self) -> &mut [u8] {
        match self.buffer(SyncManagerType::ProcessDataInputs) {
            Some(r) => &mut self.memory[r],
            None => &mut [],
        }
    }

    fn buffer(&self, kind: SyncManagerType) -> Option<std::ops::Range<usize>> {
        self.process_sms
            .iter()
            .find(|sm| sm.kind == kind)
            .map(|sm| {
                let start = usize::from(sm.start);
                start..start + usize::from(sm.length_bytes)
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sii;
    use exo_rig::{SubDeviceConfig, SubDeviceIdentity, Terminal};

    fn encoder() -> Esc {
        let config = SubDeviceConfig {
            name: "enc".into(),
            position: 0,
            identity: SubDeviceIdentity {
                vendor_id: 2,
                product_code: 0x1420_3052,
                revision: 0x0010_0000,
            },
            terminal: Terminal::Encoder {
                channels: vec![Some(0), None],
            },
        };
        Esc::new(
            SiiImage::new(&config, config.identity),
            sii::sync_managers(&config.terminal),
            true,
            LocalClock::of_position(0),
        )
    }

    fn request(esc: &mut Esc, value: u16) {
        assert!(esc.write(register::AL_CONTROL, &value.to_le_bytes()));
    }

    fn configure_input_sm(esc: &mut Esc) {
        // SM0: 0x1100, 4 bytes, MainDevice reads, enabled.
        let sm = [0x00, 0x11, 0x04, 0x00, 0x20, 0x00, 0x01, 0x00];
        assert!(esc.write(register::SM_BASE, &sm));
    }

    #[test]
    fn the_state_machine_walks_up_and_refuses_jumps() {
        let mut esc = encoder();
        assert_eq!(esc.al_state(), (Some(AlState::Init), false));
        request(&mut esc, AlState::Op as u16);
        assert_eq!(esc.al_state(), (Some(AlState::Init), true));
        assert_eq!(esc.al_status_code(), al_status_code::INVALID_STATE_CHANGE);
        // Without acknowledge the error stays.
        request(&mut esc, AlState::PreOp as u16);
        assert_eq!(esc.al_state(), (Some(AlState::Init), true));
        request(&mut esc, AlState::PreOp as u16 | AL_ERROR_BIT);
        assert_eq!(esc.al_state(), (Some(AlState::PreOp), false));
        assert_eq!(esc.al_status_code(), 0);
        // SAFE-OP needs the input SM configured.
        request(&mut esc, AlState::SafeOp as u16);
        assert_eq!(esc.al_state(), (Some(AlState::PreOp), true));
        assert_eq!(
            esc.al_status_code(),
            al_status_code::INVALID_INPUT_CONFIGURATION
        );
        configure_input_sm(&mut esc);
        request(&mut esc, AlState::SafeOp as u16 | AL_ERROR_BIT);
        assert_eq!(esc.al_state(), (Some(AlState::SafeOp), false));
        request(&mut esc, AlState::Op as u16);
        assert_eq!(esc.al_state(), (Some(AlState::Op), false));
        request(&mut esc, 0x05);
        assert_eq!(esc.al_status_code(), al_status_code::UNKNOWN_STATE);
        request(&mut esc, AlState::Init as u16 | AL_ERROR_BIT);
        assert_eq!(esc.al_state(), (Some(AlState::Init), false));
        request(&mut esc, AlState::Bootstrap as u16);
        assert_eq!(
            esc.al_status_code(),
            al_status_code::BOOTSTRAP_NOT_SUPPORTED
        );
    }

    #[test]
    fn sii_reads_return_four_words_and_need_the_eeprom() {
        let mut esc = encoder();
        // Control: read command; address word 0x0008.
        assert!(esc.write(register::SII_CONTROL, &[0x00, 0x01, 0x08, 0x00, 0x00, 0x00]));
        let mut data = [0u8; 8];
        assert!(esc.read(register::SII_DATA, &mut data));
        assert_eq!(&data[..4], &2u32.to_le_bytes(), "vendor");
        assert_eq!(&data[4..], &0x1420_3052u32.to_le_bytes(), "product");
        let mut control = [0u8; 2];
        esc.read(register::SII_CONTROL, &mut control);
        assert_eq!(control, [0x40, 0x00], "8-byte reads, idle, no error");
        // The PDI owns the EEPROM: refused.
        esc.write(register::SII_CONFIG, &[0x01]);
        esc.write(register::SII_CONTROL, &[0x00, 0x01, 0x0A, 0x00]);
        esc.read(register::SII_CONTROL, &mut control);
        assert_eq!(control[1] & 0x20, 0x20, "command error");
    }

    #[test]
    fn read_only_registers_keep_their_value_and_dc_registers_exist() {
        let mut esc = encoder();
        assert!(esc.write(register::AL_STATUS, &[0x08, 0x00]));
        assert_eq!(esc.al_state(), (Some(AlState::Init), false));
        assert!(esc.write(register::STATION_ADDRESS, &[0x03, 0x10]));
        assert_eq!(esc.station_address(), 0x1003);
        let mut features = [0u8; 2];
        esc.read(register::FEATURES, &mut features);
        assert_eq!(
            u16::from_le_bytes(features),
            0x010C,
            "DC, 64 bit, enhanced SYNC"
        );
        esc.set_passage(Passage {
            port0_ns: 1_000,
            port1_ns: Some(3_000),
        });
        assert!(
            esc.write(0x08F8, &[0; 16]),
            "straddling the DC block: latches"
        );
        let mut times = [0u8; 16];
        assert!(esc.read(0x0900, &mut times));
        let clock = esc.local_clock();
        assert_eq!(&times[..4], &(clock.at(1_000) as u32).to_le_bytes());
        assert_eq!(&times[4..8], &(clock.at(3_000) as u32).to_le_bytes());
        let mut system_time = [0u8; 8];
        assert!(esc.read(register::DC_SYSTEM_TIME, &mut system_time));
        assert_eq!(u64::from_le_bytes(system_time), clock.at(1_000));
        assert!(esc.write(0x0920, &1_000i64.to_le_bytes()), "the offset");
        assert!(esc.read(register::DC_SYSTEM_TIME, &mut system_time));
        assert_eq!(u64::from_le_bytes(system_time), clock.at(1_000) + 1_000);
        let mut dl = [0u8; 2];
        esc.read(register::DL_STATUS, &mut dl);
        assert_eq!(dl[0] & 0x30, 0x10, "last: only port 0 has a link");
    }

    #[test]
    fn logical_access_goes_through_fmmus_into_enabled_sms_only_in_safe_op_and_op() {
        let mut esc = encoder();
        configure_input_sm(&mut esc);
        // FMMU0: logical 0x100, 4 bytes, bits 0-7, physical 0x1100, read.
        let fmmu = [
            0x00, 0x01, 0, 0, 4, 0, 0, 7, 0x00, 0x11, 0, 0x01, 0x01, 0, 0, 0,
        ];
        esc.write(register::FMMU_BASE, &fmmu);
        esc.inputs_mut().copy_from_slice(&[1, 2, 3, 4]);
        let mut data = [0u8; 8];
        assert!(!esc.logical_read(0x0FE, &mut data), "INIT: no process data");
        request(&mut esc, AlState::PreOp as u16);
        request(&mut esc, AlState::SafeOp as u16);
        assert!(esc.logical_read(0x0FE, &mut data));
        assert_eq!(data, [0, 0, 1, 2, 3, 4, 0, 0]);
        assert!(!esc.logical_write(0x100, &[9; 4]), "the FMMU only reads");
        esc.fall_to(AlState::SafeOp, al_status_code::SM_WATCHDOG);
        assert!(
            !esc.logical_read(0x100, &mut data),
            "an error stops the exchange"
        );
    }
}
