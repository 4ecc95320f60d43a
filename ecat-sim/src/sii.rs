//! The SII EEPROM image of an emulated SubDevice (ETG.1000.6 5.4 and ETG.2010): the fixed
//! header words 0x00-0x3F, then the categories General, Strings, FMMU, SyncManager, TxPDO,
//! RxPDO and the end marker.
//!
//! The SubDevices have no mailbox (words 0x18-0x1C are zero), so a MainDevice reads their
//! process data from the PDO categories, as it would for a fixed-PDO terminal.

use exo_rig::{SubDeviceConfig, SubDeviceIdentity, Terminal};

/// Word address of the first category (ETG.2010 Table 2).
pub const FIRST_CATEGORY_WORD: usize = 0x0040;

/// Physical address of the output (MainDevice write) sync manager's buffer.
pub const OUTPUTS_START: u16 = 0x1000;

/// Physical address of the input (MainDevice read) sync manager's buffer.
pub const INPUTS_START: u16 = 0x1100;

/// Category types (ETG.2010 Table 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u16)]
pub enum Category {
    /// Strings referenced by index from the other categories.
    Strings = 10,
    /// General information (names, CoE details, flags).
    General = 30,
    /// Use of each FMMU.
    Fmmu = 40,
    /// Sync manager layout.
    SyncManager = 41,
    /// PDOs the SubDevice transmits (MainDevice inputs).
    TxPdo = 50,
    /// PDOs the SubDevice receives (MainDevice outputs).
    RxPdo = 51,
    /// End of the category list.
    End = 0xFFFF,
}

/// Sync manager types in the SyncManager category (ETG.2010 Table 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum SyncManagerType {
    /// Process data the MainDevice writes (outputs).
    ProcessDataOutputs = 3,
    /// Process data the MainDevice reads (inputs).
    ProcessDataInputs = 4,
}

/// One process-data sync manager as the SII declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncManagerLayout {
    /// Physical start address of its buffer.
    pub start: u16,
    /// Length, bytes.
    pub length_bytes: u16,
    /// Control byte (ETG.1000.4 Table 58): mode, direction, interrupts, watchdog.
    pub control: u8,
    /// What it carries.
    pub kind: SyncManagerType,
}

/// The process-data sync managers of a terminal, in SM index order: the outputs first when
/// there are any, then the inputs. ethercrab picks the FMMU of the same index for each.
pub fn sync_managers(terminal: &Terminal) -> Vec<SyncManagerLayout> {
    let mut sms = Vec::new();
    if terminal.output_bytes() > 0 {
        sms.push(SyncManagerLayout {
            start: OUTPUTS_START,
            length_bytes: terminal.output_bytes() as u16,
            // Buffered, MainDevice writes, PDI interrupt, watchdog on: as an EL4104's SM2.
            control: 0x64,
            kind: SyncManagerType::ProcessDataOutputs,
        });
    }
    if terminal.input_bytes() > 0 {
        sms.push(SyncManagerLayout {
            start: INPUTS_START,
            length_bytes: terminal.input_bytes() as u16,
            // Buffered, MainDevice reads, PDI interrupt.
            control: 0x20,
            kind: SyncManagerType::ProcessDataInputs,
        });
    }
    sms
}

/// One PDO entry: object index, subindex, CoE data type, bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PdoEntry {
    index: u16,
    subindex: u8,
    data_type: u8,
    bits: u8,
}

/// CoE data types (ETG.1000.6 Table 64).
const BOOLEAN: u8 = 0x01;
const INTEGER16: u8 = 0x03;
const INTEGER32: u8 = 0x04;
const UNSIGNED16: u8 = 0x06;

/// The PDOs of a terminal in one direction, each with its entries, following the object
/// numbering of the Beckhoff terminal each kind stands for (docs/ethercat.md).
fn pdos(terminal: &Terminal, outputs: bool) -> Vec<(u16, Vec<PdoEntry>)> {
    let per_channel = |count: usize, pdo_base: u16, data_type: u8, bits: u8, subindex: u8| {
        (0..count as u16)
            .map(|ch| {
                (
                    pdo_base + ch,
                    vec![PdoEntry {
                        index: 0x6000 + 0x10 * ch + if outputs { 0x1000 } else { 0 },
                        subindex,
                        data_type,
                        bits,
                    }],
                )
            })
            .collect()
    };
    match (terminal, outputs) {
        (Terminal::AnalogOutput { channels }, true) => {
            per_channel(channels.len(), 0x1600, INTEGER16, 16, 0x01)
        }
        (Terminal::AnalogInput { channels }, false) => {
            per_channel(channels.len(), 0x1A00, INTEGER16, 16, 0x11)
        }
        (Terminal::Encoder { channels }, false) => {
            per_channel(channels.len(), 0x1A00, UNSIGNED16, 16, 0x11)
        }
        (Terminal::StrainGauge { .. }, false) => per_channel(1, 0x1A00, INTEGER32, 32, 0x11),
        (Terminal::DigitalInput { .. }, false) => per_channel(8, 0x1A00, BOOLEAN, 1, 0x01),
        _ => Vec::new(),
    }
}

/// ETG.1000.6 5.4: CRC-8 of SII words 0x00-0x06 (polynomial x^8 + x^2 + x + 1, initial
/// value 0xFF), stored in the low byte of word 0x07.
pub fn header_checksum(bytes: &[u8]) -> u8 {
    let mut crc = 0xFFu8;
    for byte in bytes {
        crc ^= byte;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// A SubDevice's SII EEPROM content, word-addressed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiiImage {
    words: Vec<u16>,
}

impl SiiImage {
    /// The image of the SubDevice `config`, showing `identity` (the rig file's, or another one
    /// injected as a fault). The serial number is the position + 1. The device name ethercrab
    /// shows (the General category's order string) is the rig file's `name`; the longer
    /// name string is the terminal kind.
    pub fn new(config: &SubDeviceConfig, identity: SubDeviceIdentity) -> SiiImage {
        let mut bytes = vec![0u8; FIRST_CATEGORY_WORD * 2];
        let put_u32 = |bytes: &mut [u8], word: usize, value: u32| {
            bytes[word * 2..word * 2 + 4].copy_from_slice(&value.to_le_bytes());
        };
        // Words 0x00-0x06 (PDI control, PDI configuration, sync impulse, PDI configuration 2,
        // station alias, reserved) stay zero: no PDI to configure, alias 0.
        bytes[0x07 * 2] = header_checksum(&bytes[..14]);
        put_u32(&mut bytes, 0x08, identity.vendor_id);
        put_u32(&mut bytes, 0x0A, identity.product_code);
        put_u32(&mut bytes, 0x0C, identity.revision);
        put_u32(&mut bytes, 0x0E, u32::from(config.position) + 1);
        // Words 0x14-0x1C (bootstrap and standard mailbox, mailbox protocols) zero: none.
        bytes[0x3F * 2] = 1; // SII version

        let strings: [&str; 2] = [&config.name, config.terminal.kind_name()];
        let category = |bytes: &mut Vec<u8>, kind: Category, mut data: Vec<u8>| {
            if data.len() % 2 == 1 {
                data.push(0);
            }
            bytes.extend_from_slice(&(kind as u16).to_le_bytes());
            bytes.extend_from_slice(&((data.len() / 2) as u16).to_le_bytes());
            bytes.extend_from_slice(&data);
        };

        let mut strings_data = vec![strings.len() as u8];
        for s in strings {
            let s = &s.as_bytes()[..s.len().min(255)];
            strings_data.push(s.len() as u8);
            strings_data.extend_from_slice(s);
        }
        category(&mut bytes, Category::Strings, strings_data);

        // ETG.2010 Table 4: group, image, order (device name), name (description), reserved,
        // CoE, FoE, EoE, SoE channels, DS402 channels, SysmanClass, flags, current on E-bus,
        // group (again), reserved, physical ports, physical memory address, reserved.
        let mut general = vec![0u8; 32];
        general[2] = 1; // order string: the rig's name
        general[3] = 2; // name string: the terminal kind
        general[12..14].copy_from_slice(&110i16.to_le_bytes()); // mA on the E-bus
        general[16..18].copy_from_slice(&0x0033u16.to_le_bytes()); // ports 0 and 1: E-bus
        category(&mut bytes, Category::General, general);

        let sms = sync_managers(&config.terminal);
        if !sms.is_empty() {
            // FMMU n serves SM n: outputs (1) or inputs (2).
            let fmmus = sms
                .iter()
                .map(|sm| match sm.kind {
                    SyncManagerType::ProcessDataOutputs => 1,
                    SyncManagerType::ProcessDataInputs => 2,
                })
                .collect();
            category(&mut bytes, Category::Fmmu, fmmus);
            let mut sm_data = Vec::new();
            for sm in &sms {
                sm_data.extend_from_slice(&sm.start.to_le_bytes());
                sm_data.extend_from_slice(&sm.length_bytes.to_le_bytes());
                sm_data.extend_from_slice(&[sm.control, 0, 0x01, sm.kind as u8]);
            }
            category(&mut bytes, Category::SyncManager, sm_data);
        }

        for (outputs, kind, sm_kind) in [
            (false, Category::TxPdo, SyncManagerType::ProcessDataInputs),
            (true, Category::RxPdo, SyncManagerType::ProcessDataOutputs),
        ] {
            let pdos = pdos(&config.terminal, outputs);
            if pdos.is_empty() {
                continue;
            }
            let sm_index = sms.iter().position(|sm| sm.kind == sm_kind).unwrap_or(0) as u8;
            let mut data = Vec::new();
            for (index, entries) in &pdos {
                // ETG.2010 Table 13: index, entries, SM, DC sync, name, flags.
                data.extend_from_slice(&index.to_le_bytes());
                data.extend_from_slice(&[entries.len() as u8, sm_index, 0, 0]);
                data.extend_from_slice(&0u16.to_le_bytes());
                for entry in entries {
                    // ETG.2010 Table 14: index, subindex, name, data type, bits, flags.
                    data.extend_from_slice(&entry.index.to_le_bytes());
                    data.extend_from_slice(&[entry.subindex, 0, entry.data_type, entry.bits]);
                    data.extend_from_slice(&0u16.to_le_bytes());
                }
            }
            category(&mut bytes, kind, data);
        }
        bytes.extend_from_slice(&(Category::End as u16).to_le_bytes());

        // Word 0x3E: size in Kibit - 1; round up to whole Kibit of unprogrammed (0xFF) cells.
        let kibit = bytes.len().div_ceil(128);
        bytes.resize(kibit * 128, 0xFF);
        bytes[0x3E * 2..0x3E * 2 + 2].copy_from_slice(&((kibit - 1) as u16).to_le_bytes());

        SiiImage {
            words: bytes
                .chunks_exact(2)
                .map(|w| u16::from_le_bytes([w[0], w[1]]))
                .collect(),
        }
    }

    /// The word at `address`; 0xFFFF (unprogrammed) past the end.
    pub fn word(&self, address: usize) -> u16 {
        self.words.get(address).copied().unwrap_or(0xFFFF)
    }

    /// Stores `value` at `address` (an SII write); ignored past the end.
    pub fn set_word(&mut self, address: usize, value: u16) {
        if let Some(word) = self.words.get_mut(address) {
            *word = value;
        }
    }

    /// Length of the image, words.
    pub fn len_words(&self) -> usize {
        self.words.len()
    }

    /// The data of the first category of type `kind`, `None` when there is none.
    pub fn category(&self, kind: Category) -> Option<&[u16]> {
        let mut at = FIRST_CATEGORY_WORD;
        while at + 1 < self.words.len() {
            let (found, len) = (self.words[at], usize::from(self.words[at + 1]));
            if found == Category::End as u16 {
                return None;
            }
            if found == kind as u16 {
                return self.words.get(at + 2..at + 2 + len);
            }
            at += 2 + len;
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn analog_output() -> SubDeviceConfig {
        SubDeviceConfig {
            name: "valve setpoints".into(),
            position: 1,
            identity: SubDeviceIdentity {
                vendor_id: 0x2,
                product_code: 0x1008_3052,
                revision: 0x0010_0000,
            },
            terminal: Terminal::AnalogOutput {
                channels: vec![Some(0), Some(1), Some(2), None],
            },
        }
    }

    #[test]
    fn the_identity_sits_in_words_8_to_15() {
        let config = analog_output();
        let sii = SiiImage::new(&config, config.identity);
        assert_eq!(sii.word(0x08), 0x0002);
        assert_eq!(sii.word(0x09), 0x0000);
        assert_eq!(sii.word(0x0A), 0x3052);
        assert_eq!(sii.word(0x0B), 0x1008);
        assert_eq!(sii.word(0x0C), 0x0000);
        assert_eq!(sii.word(0x0D), 0x0010);
        assert_eq!(sii.word(0x0E), 2, "serial = position + 1");
        for mailbox_word in 0x18..=0x1C {
            assert_eq!(sii.word(mailbox_word), 0, "no mailbox");
        }
        assert_eq!(sii.len_words() * 2, (usize::from(sii.word(0x3E)) + 1) * 128);
    }

    /// The same parameters as ethercrab 0.7.1's SII checksum (src/eeprom/mod.rs: poly 0x07,
    /// init 0xFF, no reflection), computed by the `crc` crate it uses. (Its declared `check`
    /// field, 0x80, is not what these parameters give over "123456789": 0xFB.)
    #[test]
    fn the_header_checksum_is_etgs_crc8() {
        const ALGORITHM: crc::Algorithm<u8> = crc::Algorithm {
            width: 8,
            poly: 0x07,
            init: 0xFF,
            refin: false,
            refout: false,
            xorout: 0x00,
            check: 0xFB,
            residue: 0x00,
        };
        let reference = crc::Crc::<u8>::new(&ALGORITHM);
        assert_eq!(header_checksum(b"123456789"), 0xFB);
        for header in [
            [0u8; 14],
            [0x0C, 0x08, 0, 0, 0, 0, 0, 0, 0x34, 0x12, 0, 0, 0, 0],
        ] {
            assert_eq!(header_checksum(&header), reference.checksum(&header));
        }
    }

    #[test]
    fn categories_carry_names_sync_managers_and_pdos() {
        let config = analog_output();
        let sii = SiiImage::new(&config, config.identity);
        let strings = sii.category(Category::Strings).unwrap();
        let bytes: Vec<u8> = strings.iter().flat_map(|w| w.to_le_bytes()).collect();
        assert_eq!(bytes[0], 2);
        assert_eq!(usize::from(bytes[1]), "valve setpoints".len());
        assert_eq!(&bytes[2..17], b"valve setpoints");
        let general = sii.category(Category::General).unwrap();
        assert_eq!(general.len(), 16);
        assert_eq!(general[1] & 0xFF, 1, "order string index");
        let sm = sii.category(Category::SyncManager).unwrap();
        assert_eq!(sm.len(), 4, "one SM of 8 bytes");
        assert_eq!(sm[0], OUTPUTS_START);
        assert_eq!(sm[1], 8, "4 x i16");
        assert_eq!(sm[3] >> 8, SyncManagerType::ProcessDataOutputs as u16);
        let rx = sii.category(Category::RxPdo).unwrap();
        // 4 PDOs of (8-byte header + one 8-byte entry)
        assert_eq!(rx.len(), 4 * 8);
        assert_eq!(rx[0], 0x1600);
        assert_eq!(rx[4], 0x7000, "first entry's object");
        assert_eq!(rx[6] >> 8, 16, "bits");
        assert!(sii.category(Category::TxPdo).is_none());
    }

    #[test]
    fn a_coupler_has_no_process_data_categories() {
        let config = SubDeviceConfig {
            name: "coupler".into(),
            position: 0,
            identity: SubDeviceIdentity {
                vendor_id: 2,
                product_code: 0x044c_2c52,
                revision: 0x0011_0000,
            },
            terminal: Terminal::Coupler,
        };
        let sii = SiiImage::new(&config, config.identity);
        assert!(sii.category(Category::General).is_some());
        assert!(sii.category(Category::SyncManager).is_none());
        assert!(sii.category(Category::Fmmu).is_none());
        assert!(sii.category(Category::TxPdo).is_none());
        assert!(sii.category(Category::RxPdo).is_none());
    }

    #[test]
    fn a_digital_input_declares_eight_one_bit_entries() {
        let config = SubDeviceConfig {
            name: "e-stop chain".into(),
            position: 5,
            identity: SubDeviceIdentity {
                vendor_id: 2,
                product_code: 0x03f0_3052,
                revision: 0x0010_0000,
            },
            terminal: Terminal::DigitalInput {
                estop_channel: Some(0),
            },
        };
        let sii = SiiImage::new(&config, config.identity);
        let tx = sii.category(Category::TxPdo).unwrap();
        let bits: u32 = tx.chunks(8).map(|pdo| u32::from(pdo[6] >> 8)).sum();
        assert_eq!(bits, 8);
        let sm = sii.category(Category::SyncManager).unwrap();
        assert_eq!(sm[0], INPUTS_START);
        assert_eq!(sm[1], 1);
    }
}
